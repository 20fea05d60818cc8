"""Benchmark of the incremental online solver (issue 4).

Per-update latency (median, p99) at S = 32 with the speed unchanged, changing at every update
(a braking run at 1 m/s^2 sampled at 50 Hz: 0.02 m/s per update, above the 0.01 m/s re-solve
tolerance) and jumping randomly over the table; and the ratio against re-solving from scratch
(Periodic-Fourier H(v) at that speed + the coupling solve). One BLAS thread throughout.
"""
import argparse
import time

import numpy as np
from threadpoolctl import threadpool_limits

from fst_ros.track import periodic_fourier as pf
from fst_ros.track.params import TrackParams
from fst_ros.vehicle.coupling import solve_periodic
from fst_ros.vehicle.online import OnlineSolver
from fst_ros.vehicle.params import VehicleParams
from fst_ros.vehicle.cache import get_or_build
from fst_ros.vehicle.table import speed_grid


def latencies(table, speeds):
    """Per-update wall times (s) of OnlineSolver.update over the speed sequence."""
    solver = OnlineSolver(table)
    solver.update(speeds[0], 0.0)
    out = np.empty(speeds.size)
    x = 0.0
    for k, v in enumerate(speeds):
        x += abs(v) * 0.02
        t0 = time.perf_counter()
        solver.update(v, x)
        out[k] = time.perf_counter() - t0
    return out, solver.state


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--updates', type=int, default=20000)
    parser.add_argument('--S', type=int, default=32)
    opts = parser.parse_args()
    track, vehicle = TrackParams.reference(), VehicleParams.reference()
    table, path = get_or_build(track, vehicle, speed_grid(120 / 3.6, 1 / 3.6), S=opts.S,
                               log=lambda m: print(m.split(':')[0]))
    n = opts.updates
    rng = np.random.default_rng(1)
    cases = {
        'unchanged speed': np.full(n, 15.0),
        'braking 1 m/s^2 @ 50 Hz': np.maximum(33.0 - 0.02 * np.arange(n) % 33.0, 0.0),
        'random jumps': rng.uniform(0.0, table.max_speed, n),
    }
    with threadpool_limits(limits=1):
        rows = []
        for name, speeds in cases.items():
            lat, st = latencies(table, speeds)
            rows.append((name, np.median(lat) * 1e6, np.percentile(lat, 99) * 1e6,
                         st.n_solves, st.n_factorisations))
        t0 = time.perf_counter()
        for v in (5.0, 15.0, 30.0):
            H = pf.harmonic_receptance(track, v, opts.S).value[0]
            solve_periodic(vehicle, H, v, track.L)
        scratch = (time.perf_counter() - t0) / 3
    print(f'table: {table.describe()}')
    print(f'{"case":28s} {"median":>10s} {"p99":>10s} {"solves":>8s} {"LU":>7s}')
    for name, med, p99, ns, nf in rows:
        print(f'{name:28s} {med:8.1f}us {p99:8.1f}us {ns:8d} {nf:7d}')
    print(f'from scratch (PF H + solve)  {scratch * 1e6:10.0f}us')
    print(f'ratio scratch / online (changing speed, median): {scratch * 1e6 / rows[1][1]:.0f} x'
          f'   target: changing median < 50 us, p99 < 200 us')


if __name__ == '__main__':
    main()
