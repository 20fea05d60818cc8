"""Benchmark of the harmonic receptance matrix H(v) (issue 3).

Prints, measured side by side in one run:
  * H(v) for S = 32 at one speed (median of repeats, one BLAS thread);
  * the 121-speed table 0-120 km/h for S = 32 on all cores (target: under 60 s on 2 cores);
  * the ratio against solving each of the 2S+1 harmonics separately (no shared unit matrices);
  * the cost of starting the workers by forkserver (the default: safe inside a ROS node) against
    fork: a small sweep (4 speeds, S = 4; forkserver cold = its first use in the process, which
    starts the server, warm = later sweeps) and the 121-speed table at --method-S (the default
    table's S), fork and forkserver alternated (fork, forkserver, forkserver, fork);
  * the default table build (``build_table``: 0-120 km/h every 1 km/h, S auto, every interval
    checked) in this process (workers = 1, one BLAS thread): receptance solves and CPU time,
    and the part of it spent choosing S (the pilot speeds at S_pilot).

``--parts`` selects sections (default all): h (H at one speed, harmonics alone), small (4-speed
sweep), methods (fork/forkserver tables), table (121 speeds at S), build.
"""
import argparse
import statistics
import time

import numpy as np
from threadpoolctl import threadpool_limits

from fst_ros.track import periodic_fourier as pf
from fst_ros.track.params import TrackParams
from fst_ros.track.sweep import default_workers, receptance_sweep
from fst_ros.vehicle.params import VehicleParams
from fst_ros.vehicle.table import build_table, choose_S, speed_grid

PARTS = ('h', 'small', 'methods', 'table', 'build')


def _timed(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _cpu(fn):
    t0 = time.process_time()
    out = fn()
    return time.process_time() - t0, out


def bench_build():
    """Default table build in this process: (solves, CPU s, pilot speeds, pilot CPU s, table)."""
    track, vehicle = TrackParams.reference(), VehicleParams.reference()
    speeds = speed_grid(120 / 3.6, 1 / 3.6)
    t_build, table = _cpu(lambda: build_table(track, vehicle, speeds, workers=1))
    t_pilot, (_, report) = _cpu(lambda: choose_S(track, vehicle, speeds, 1e-4, workers=1))
    attempts = 1 + len(table.meta['s_selection'].get('raised', []))
    n_pilot = len(report['pilot_speeds'])
    n_solves = attempts * (speeds.size + table.interpolation_checks.size) + n_pilot
    return n_solves, t_build, n_pilot, t_pilot, table


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--S', type=int, default=32)
    parser.add_argument('--speed-kmh', type=float, default=80.0)
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('--workers', type=int, default=default_workers())
    parser.add_argument('--method-S', type=int, default=11,
                        help='S of the fork/forkserver table comparison (0: skip it)')
    parser.add_argument('--parts', default=','.join(PARTS),
                        help=f'comma-separated sections to run, of {",".join(PARTS)}')
    opts = parser.parse_args()
    parts = set(opts.parts.split(','))
    if parts - set(PARTS):
        parser.error(f'unknown parts {sorted(parts - set(PARTS))}')
    track = TrackParams.reference()
    S, v = opts.S, opts.speed_kmh / 3.6

    if 'h' in parts:
        h_part(track, S, v, opts)
    if 'small' in parts:
        small_part(track, opts)
    if 'methods' in parts and opts.method_S:
        methods_part(track, opts)
    if 'table' in parts:
        table_part(track, S, opts)
    if 'build' in parts:
        n, t_build, n_pilot, t_pilot, table = bench_build()
        print(f'default table build (121 speeds, S = {table.S}, workers = 1): {n} receptance '
              f'solves, {t_build:.1f} s CPU; of these choosing S: {n_pilot} pilot speeds at '
              f'S = {table.meta["s_selection"]["S_pilot"]}, {t_pilot:.1f} s CPU; stated '
              f'interpolation error {table.interpolation_error:.2e} W')


def h_part(track, S, v, opts):
    with threadpool_limits(limits=1):
        t_shared = _timed(lambda: pf.harmonic_receptance(track, v, S), opts.repeats)
        cols = range(-S, S + 1)
        t_separate = _timed(lambda: [pf.harmonic_receptance(track, v, S, columns=[n])
                                     for n in cols], 1)
        shared = pf.harmonic_receptance(track, v, S).value[0]
        separate = np.stack([pf.harmonic_receptance(track, v, S, columns=[n]).value[0][:, 0]
                             for n in (-S, 0, S)], axis=1)
    same = np.abs(shared[:, [0, S, 2 * S]] - separate).max() / np.abs(shared).max()
    print(f'H(v), S = {S}, {opts.speed_kmh:g} km/h, one thread  : {t_shared:8.3f} s (median of '
          f'{opts.repeats})')
    print(f'same, each of the {2 * S + 1} harmonics solved alone : {t_separate:8.3f} s')
    print(f'  ratio separate / shared                   : {t_separate / t_shared:8.1f} x'
          f'   (results agree to {same:.1e})')


def small_part(track, opts):
    small = np.array([0.0, 5.0, 10.0, 20.0])
    t_small = {}
    for label, method in (('fork', 'fork'), ('forkserver cold', 'forkserver'),
                          ('forkserver warm', 'forkserver')):
        t_small[label] = _timed(lambda: receptance_sweep(track, small, 4, workers=opts.workers,
                                                         start_method=method), 1)
    t_small['fork'] = min(t_small['fork'], _timed(
        lambda: receptance_sweep(track, small, 4, workers=opts.workers, start_method='fork'), 1))
    print(f'4-speed sweep S = 4, {opts.workers} workers: fork {t_small["fork"]:.2f} s, '
          f'forkserver cold {t_small["forkserver cold"]:.2f} s '
          f'({t_small["forkserver cold"] / t_small["fork"]:.1f} x), warm '
          f'{t_small["forkserver warm"]:.2f} s ({t_small["forkserver warm"] / t_small["fork"]:.1f}'
          f' x)')


def methods_part(track, opts):
    speeds = np.linspace(0.0, 120.0 / 3.6, 121)
    t_method = {'fork': [], 'forkserver': []}
    for method in ('fork', 'forkserver', 'forkserver', 'fork'):
        t_method[method].append(_timed(lambda: receptance_sweep(
            track, speeds, opts.method_S, workers=opts.workers, start_method=method), 1))
    f, fs = (statistics.mean(t_method[m]) for m in ('fork', 'forkserver'))
    print(f'121-speed table S = {opts.method_S}, {opts.workers} workers: fork {f:.2f} s, '
          f'forkserver {fs:.2f} s ({fs / f:.3f} x; each the mean of 2, alternated)')


def table_part(track, S, opts):
    speeds = np.linspace(0.0, 120.0 / 3.6, 121)
    t0 = time.perf_counter()
    _, errs, nodes, ok = receptance_sweep(track, speeds, S, workers=opts.workers)
    t_table = time.perf_counter() - t0

    print(f'121-speed table 0-120 km/h, {opts.workers} workers      : {t_table:8.2f} s '
          f'(target < 60 s; {t_table / 121 * opts.workers:.2f} s per speed per worker)')
    print(f'  quadrature: {int(nodes.sum())} nodes, max estimated rel. error {errs.max():.1e}, '
          f'all converged: {bool(ok.all())}')


if __name__ == '__main__':
    main()
