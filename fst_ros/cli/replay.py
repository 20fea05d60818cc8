"""``fst-replay BAG --out OUTBAG`` (offline) or ``--rate R`` (over DDS): the replay command.

The replay itself is :func:`fst_ros.predict.replay.replay`; ``--rate`` plays the bag with
:func:`fst_ros.ros.player.play`.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

from fst_ros.bag import BagError
from fst_ros.paramset import ParameterError
from fst_ros.predict.parameters import resolve_parameters
from fst_ros.predict.replay import plot, replay, summarize, summary_text



def main(args=None):
    """Command line of fst-replay; returns the exit code."""
    parser = argparse.ArgumentParser(prog='fst-replay', description=__doc__.split('\n')[0])
    parser.add_argument('bag', help='input bag directory (or .mcap)')
    parser.add_argument('--out', help='output bag directory (offline replay)')
    parser.add_argument('--rate', type=float,
                        help='real-time mode: publish /clock and the topics at this rate')
    parser.add_argument('--until-s', type=float,
                        help='real-time mode: stop after this much bag time (s)')
    parser.add_argument('--layout', help='floating-slab layout YAML (layout_file)')
    parser.add_argument('--table', help='harmonic table file (table_file)')
    parser.add_argument('--params-file', help='ROS 2 parameters file for fst_predictor')
    parser.add_argument('--namespace', default='/',
                        help='the node namespace the parameters file is matched for, as '
                        '-r __ns:=NAMESPACE of the node (default /)')
    parser.add_argument('-p', '--param', action='append', default=[], metavar='NAME:=VALUE',
                        help='override a node parameter (as --ros-args -p)')
    parser.add_argument('--no-progress', action='store_true')
    parser.add_argument('--no-plot', action='store_true')
    opts = parser.parse_args(args)
    if opts.rate is not None:
        from fst_ros.ros.player import play
        return play(opts.bag, rate=opts.rate, until_s=opts.until_s,
                    progress=not opts.no_progress)
    if not opts.out:
        parser.error('--out OUTBAG is required for the offline replay (or give --rate)')
    try:
        overrides = dict(_parse_param(p) for p in opts.param)
        if opts.layout:
            overrides['layout_file'] = opts.layout
        if opts.table:
            overrides['table_file'] = opts.table
        params = resolve_parameters(overrides, opts.params_file, opts.namespace)
    except (ParameterError, ValueError, OSError) as exc:
        print(f'fst-replay: {exc}', file=sys.stderr)
        return 2
    from tqdm import tqdm
    tqdm.monitor_interval = 0     # no monitor thread: the bag writer process is then forked
    bar = tqdm(desc='replay', unit='msg', disable=opts.no_progress)

    def progress(done, total):
        bar.total = total
        bar.update(done - bar.n)

    t0 = time.perf_counter()
    try:
        result = replay(opts.bag, opts.out, params, progress=progress,
                        log=lambda msg: bar.write(msg))
    except (BagError, ParameterError) as exc:
        bar.close()
        print(f'fst-replay: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        bar.close()
        print(f'fst-replay: interrupted; {opts.out} is a finished bag of what was replayed',
              file=sys.stderr)
        return 130
    elapsed = time.perf_counter() - t0
    bar.close()
    out = Path(opts.out)
    summary = summarize(result)
    n_in = sum(result.inputs.values())
    summary['replay'] = dict(
        seconds_total=elapsed, seconds_loop=result.seconds,
        messages_per_second=n_in / result.seconds if result.seconds else math.inf,
        times_real_time=result.bag_seconds / result.seconds if result.seconds else math.inf)
    (out / 'summary.json').write_text(json.dumps(summary, indent=2, sort_keys=True))
    text = summary_text(summary)
    (out / 'summary.txt').write_text(text + '\n')
    if not opts.no_plot and result.force:
        plot(result, out / 'prediction.png', f'{Path(opts.bag).name}: predicted wheel-rail force')
    print(text)
    rep = summary['replay']
    print(f'wrote {out}/ (bag, summary.json, summary.txt'
          f'{", prediction.png" if not opts.no_plot else ""}); {n_in} input messages, '
          f'{rep["messages_per_second"]:.0f} msg/s ({rep["times_real_time"]:.0f} x real time;'
          f' {elapsed:.2f} s in all)')
    return 0


def _parse_param(text):
    name, sep, value = text.partition(':=')
    if not sep:
        name, sep, value = text.partition('=')
    if not sep or not name:
        raise ValueError(f'parameter override must be NAME:=VALUE, got {text!r}')
    import yaml
    return name.strip(), yaml.safe_load(value)


if __name__ == '__main__':
    sys.exit(main())
