"""Benchmark of the offline replay (issue 6): messages per second and multiple of real time.

Each bundled bag is replayed `--repeats` times through the predictor engine into a fresh
output bag (table loaded from the cache, built once if missing); the median loop time gives
the throughput. Target: >= 20 000 msg/s.
"""
import argparse
import shutil
import statistics
import tempfile
from pathlib import Path

from fst_ros.predict.parameters import resolve_parameters
from fst_ros.predict.replay import replay

BAGS = Path(__file__).resolve().parents[1] / 'bags'
CASES = [('underground_run', {}), ('underground_run_odom', {'input_mode': 'odometry'}),
         ('faulty_run', {}), ('high_speed_run', {'table_max_speed_kmh': 320.0})]


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--repeats', type=int, default=5)
    opts = parser.parse_args()
    tmp = Path(tempfile.mkdtemp())
    print(f'{"bag":24s} {"messages":>9s} {"msg/s":>9s} {"x real time":>12s}  (median of '
          f'{opts.repeats}; target >= 20000 msg/s)')
    try:
        for name, extra in CASES:
            layout = BAGS / 'layouts' / f'{name.replace("_odom", "")}.yaml'
            params = resolve_parameters(dict(extra, layout_file=str(layout)))
            times = []
            for k in range(opts.repeats + 1):
                out = tmp / f'{name}_{k}'
                res = replay(BAGS / name, out, params, log=lambda m: None)
                shutil.rmtree(out)
                if k:                      # the first run may build or load the table
                    times.append(res.seconds)
            n = sum(res.inputs.values())
            t = statistics.median(times)
            print(f'{name:24s} {n:9d} {n / t:9.0f} {res.bag_seconds / t:12.0f}')
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == '__main__':
    main()
