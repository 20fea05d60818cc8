"""Benchmark of the offline replay (issues 6, 11): messages per second and multiple of real time.

Each bundled bag is replayed `--repeats` times through the predictor engine into a fresh
output bag (table loaded from the cache, built once if missing); the best time of a whole
`replay()` call (opening the bag, the loop, finishing the output bag) gives the throughput.
Target: >= 20 000 msg/s.

`--against REV` also replays with the code of git revision REV (e.g. the commit before a
change), in another process, taking turns with this tree `--rounds` times, and prints the
ratio this/REV of the median of the best times (> 1: this tree is faster). Same run, same
machine load: the ratio is the figure to quote on a noisy machine.
"""
import argparse
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CASES = [('underground_run', {}), ('underground_run_odom', {'input_mode': 'odometry'}),
         ('faulty_run', {}), ('high_speed_run', {'table_max_speed_kmh': 320.0})]

#: one measurement in a fresh process: best wall time of `repeats` replays of one bag
_CODE = r'''
import shutil, sys, tempfile, time
from pathlib import Path
try:
    from fst_ros.predict.parameters import resolve_parameters
except ImportError:                      # revisions before issue 11
    from fst_ros.predict.replay import resolve_parameters
try:
    from fst_ros.predict.replay import replay
except ImportError:
    from fst_ros.ros.replay import replay
bags, name, extra, repeats = Path(sys.argv[1]), sys.argv[2], eval(sys.argv[3]), int(sys.argv[4])
layout = bags / 'tracks' / (name.replace('_odom', '') + '.yaml')
params = resolve_parameters(dict(extra, layout_file=str(layout)))
tmp = Path(tempfile.mkdtemp())
best = float('inf')
for k in range(repeats + 1):
    t = time.perf_counter()
    res = replay(bags / name, tmp / str(k), params, log=lambda m: None)
    if k:                                # the first run may build or load the table
        best = min(best, time.perf_counter() - t)
    shutil.rmtree(tmp / str(k))
print(sum(res.inputs.values()), res.bag_seconds, best)
'''


def _measure(root, name, extra, repeats):
    """(input messages, bag seconds, best seconds) with the code under ``root``."""
    env = dict(os.environ, PYTHONPATH=str(root))
    out = subprocess.run([sys.executable, '-c', _CODE, str(REPO / 'bags'), name, repr(extra),
                          str(repeats)], cwd=root, env=env, capture_output=True, text=True,
                         check=True)
    n, bag_s, best = out.stdout.split()
    return int(n), float(bag_s), float(best)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--repeats', type=int, default=5, help='replays per measurement')
    parser.add_argument('--against', metavar='REV', help='also time git revision REV')
    parser.add_argument('--rounds', type=int, default=3, help='turns with --against')
    opts = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        other = None
        if opts.against:
            other = Path(tmp) / 'other'
            other.mkdir()
            archive = subprocess.run(['git', 'archive', opts.against, 'fst_ros', 'config'],
                                     cwd=REPO, check=True, capture_output=True).stdout
            subprocess.run(['tar', '-x', '-C', str(other)], input=archive, check=True)
        head = f'{"bag":24s} {"messages":>9s} {"msg/s":>9s} {"x real time":>12s}'
        if other:
            head += f' {opts.against + " msg/s":>16s} {"this/" + opts.against:>14s}'
        print(head + f'  (best of {opts.repeats}; target >= 20000 msg/s)')
        for name, extra in CASES:
            mine, theirs = [], []
            for _ in range(opts.rounds if other else 1):
                n, bag_s, best = _measure(REPO, name, extra, opts.repeats)
                mine.append(best)
                if other:
                    theirs.append(_measure(other, name, extra, opts.repeats)[2])
            t = statistics.median(mine)
            line = f'{name:24s} {n:9d} {n / t:9.0f} {bag_s / t:12.0f}'
            if other:
                t_other = statistics.median(theirs)
                line += f' {n / t_other:16.0f} {t_other / t:14.2f}'
            print(line, flush=True)


if __name__ == '__main__':
    main()
