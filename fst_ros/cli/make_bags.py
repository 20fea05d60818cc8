"""``fst-make-bags``: write the bundled simulated train runs (``bags/``) as rosbag2 MCAP bags.

The runs are :func:`fst_ros.sim.bundled.run_specs`, written by
:func:`fst_ros.sim.bagfiles.make_bags`; the bags, track layouts (``tracks/``) and fault lists
are byte-identical every time.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from fst_ros.outputs import out_dir
from fst_ros.paramset import ParameterError
from fst_ros.sim.bagfiles import make_bags, summary_line
from fst_ros.sim.bundled import run_specs


def main(args=None):
    """Command line: write the bundled bags (``--out DIR``, ``--only NAME``); returns the exit
    code (2: the output directory cannot be written)."""
    names = list(run_specs())
    parser = argparse.ArgumentParser(
        prog='fst-make-bags',
        description='Write the bundled simulated train runs as rosbag2 MCAP bags, with their '
                    'track layouts (and fault lists) under OUT/tracks/. Deterministic: the '
                    'same command writes byte-identical files.')
    parser.add_argument('--out', default='bags', help='output directory (default: bags)')
    parser.add_argument('--only', action='append', choices=names, metavar='NAME',
                        help=f'write only this run (repeatable): {", ".join(names)}')
    parser.add_argument('--no-progress', action='store_true', help='no progress bars')
    opts = parser.parse_args(args)
    try:
        out_dir(opts.out)
    except ParameterError as exc:
        print(f'fst-make-bags: {exc}', file=sys.stderr)
        return 2
    records = make_bags(opts.out, opts.only, progress=not opts.no_progress)
    for record in records.values():
        size = sum(p.stat().st_size for p in (Path(opts.out) / record.spec.name).iterdir())
        print(f'{Path(opts.out) / record.spec.name}: {size / 1e6:.2f} MB')
        print(summary_line(record))
    return 0


if __name__ == '__main__':
    sys.exit(main())
