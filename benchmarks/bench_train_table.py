"""Benchmark of the train table build against the single-wheel table build (issue target).

Builds, in one run and on the same grid (0-120 km/h every 1 km/h by default, S auto, tol
1e-4, every interval checked, ``--workers`` processes), the single-wheel table of the
reference half vehicle (:func:`fst_ros.vehicle.table.build_table`) and the train table of the
reference car (:func:`fst_ros.vehicle.train_table.build_train_table`), alternating them
``--rounds`` times (the machines are noisy), and prints the wall times, the chosen S, the
offsets, and the same-run ratio train / single wheel (target: <= 2). ``--cpu`` instead builds
both in this process (workers = 1, one BLAS thread) and compares CPU time, which a busy
machine disturbs much less than wall time.
"""
import argparse
import statistics
import time

from fst_ros.track.params import TrackParams
from fst_ros.vehicle.params import TrainParams, VehicleParams
from fst_ros.vehicle.table import build_table, speed_grid
from fst_ros.vehicle.train_table import build_train_table


def _wall(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def _cpu(fn):
    t0 = time.process_time()
    out = fn()
    return time.process_time() - t0, out


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--max-kmh', type=float, default=120.0)
    parser.add_argument('--step-kmh', type=float, default=1.0)
    parser.add_argument('--workers', type=int, default=2)
    parser.add_argument('--rounds', type=int, default=1)
    parser.add_argument('--cpu', action='store_true',
                        help='CPU time in this process (workers = 1) instead of wall time')
    opts = parser.parse_args()
    clock, what = (_cpu, 'CPU') if opts.cpu else (_wall, 'wall')
    if opts.cpu:
        from threadpoolctl import threadpool_limits
        threadpool_limits(limits=1)
        opts.workers = 1
    track = TrackParams.reference()
    half, train = VehicleParams.reference(), TrainParams.reference()
    speeds = speed_grid(opts.max_kmh / 3.6, opts.step_kmh / 3.6)
    single, multi = [], []
    for r in range(opts.rounds):
        t1, t_single = clock(lambda: build_table(track, half, speeds, workers=opts.workers))
        t2, t_train = clock(lambda: build_train_table(track, train, speeds,
                                                      workers=opts.workers))
        single.append(t1)
        multi.append(t2)
        print(f'round {r + 1}: single wheel {t1:.1f} s (S={t_single.S}), train {t2:.1f} s '
              f'(S={t_train.S}, {t_train.n_wheelsets} wheelsets, {t_train.differences.size} '
              f'offsets), ratio {t2 / t1:.2f}', flush=True)
    s1, s2 = statistics.median(single), statistics.median(multi)
    print(f'{speeds.size} speeds 0-{opts.max_kmh:g} km/h, workers={opts.workers}, {what} time: '
          f'single-wheel table {s1:.1f} s, train table {s2:.1f} s; train / single = '
          f'{s2 / s1:.2f} (target <= 2)')
    print(t_single.describe())
    print(t_train.describe())


if __name__ == '__main__':
    main()
