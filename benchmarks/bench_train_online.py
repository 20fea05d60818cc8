"""Benchmark of the online solver of the reference car against the single wheel (issue 12).

Per-update latency (median, p99) of :class:`~fst_ros.vehicle.train_online.TrainOnlineSolver`
on the reference car's table (0-120 km/h, 1 km/h, S auto) with the speed unchanged and
changing at every update (braking at 1 m/s^2 sampled at 50 Hz: 0.02 m/s per update, above
the 0.01 m/s re-solve tolerance), and the same for the single-wheel
:class:`~fst_ros.vehicle.online.OnlineSolver` on its own table at the same S, in the same
run. One BLAS thread (as in bench_online.py). Targets (car, braking): median <= 100 us,
p99 <= 400 us. The tables come from the cache (built on first use, a few minutes).
"""
import argparse
import time

import numpy as np
from threadpoolctl import threadpool_limits

from fst_ros.track.params import TrackParams
from fst_ros.vehicle.cache import get_or_build
from fst_ros.vehicle.online import OnlineSolver
from fst_ros.vehicle.params import TrainParams, VehicleParams
from fst_ros.vehicle.table import speed_grid
from fst_ros.vehicle.train_online import TrainOnlineSolver
from fst_ros.vehicle.train_table import get_or_build_train_table


def latencies(solver, speeds):
    """Per-update wall times (s) over the speed sequence (sampled at 50 Hz)."""
    solver.update(speeds[0], 0.0, 0.0)
    out = np.empty(speeds.size)
    x = 0.0
    for k, v in enumerate(speeds):
        x += abs(v) * 0.02
        t0 = time.perf_counter()
        solver.update(v, x, 0.02 * (k + 1))
        out[k] = time.perf_counter() - t0
    return out, solver.state


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--updates', type=int, default=20000)
    opts = parser.parse_args()
    track = TrackParams.reference()
    grid = speed_grid(120 / 3.6, 1 / 3.6)
    car, _ = get_or_build_train_table(track, TrainParams.reference(), grid, workers=2,
                                      log=lambda m: print(m.split(':')[0]))
    single, _ = get_or_build(track, VehicleParams.reference(), grid, S=car.S, workers=2,
                             log=lambda m: print(m.split(':')[0]))
    n = opts.updates
    cases = {'unchanged speed': np.full(n, 15.0),
             'braking 1 m/s^2 @ 50 Hz': np.maximum(33.0 - 0.02 * np.arange(n) % 33.0, 0.0)}
    rows = []
    with threadpool_limits(limits=1):
        for name, speeds in cases.items():
            for label, make in (('car', lambda: TrainOnlineSolver(car)),
                                ('single', lambda: OnlineSolver(single))):
                lat, st = latencies(make(), speeds)
                rows.append((name, label, np.median(lat) * 1e6, np.percentile(lat, 99) * 1e6,
                             st.n_solves, st.n_factorisations))
    print(f'car table: {car.describe()}')
    print(f'{"case":26s} {"solver":7s} {"median":>10s} {"p99":>10s} {"solves":>7s} {"LU":>6s}')
    for name, label, med, p99, ns, nf in rows:
        print(f'{name:26s} {label:7s} {med:8.1f}us {p99:8.1f}us {ns:7d} {nf:6d}')
    brake = [r for r in rows if r[0].startswith('braking')]
    print(f'braking, car / single: median {brake[0][2] / brake[1][2]:.2f}x, p99 '
          f'{brake[0][3] / brake[1][3]:.2f}x   target (car): median <= 100 us, p99 <= 400 us')


if __name__ == '__main__':
    main()
