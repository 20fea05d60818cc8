"""Benchmark of the harmonic receptance matrix H(v) (issue 3).

Prints, measured side by side in one run:
  * H(v) for S = 32 at one speed (median of repeats, one BLAS thread);
  * the 121-speed table 0-120 km/h for S = 32 on all cores (target: under 60 s on 2 cores);
  * the ratio against solving each of the 2S+1 harmonics separately (no shared unit matrices);
  * the cost of starting the workers by forkserver (the default: safe inside a ROS node) against
    fork: a small sweep (4 speeds, S = 4; forkserver cold = its first use in the process, which
    starts the server, warm = later sweeps) and the 121-speed table at --method-S (the default
    table's S), fork and forkserver alternated (fork, forkserver, forkserver, fork).
"""
import argparse
import statistics
import time

import numpy as np
from threadpoolctl import threadpool_limits

from fst_ros.track import periodic_fourier as pf
from fst_ros.track.params import TrackParams
from fst_ros.track.sweep import default_workers, receptance_sweep


def _timed(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--S', type=int, default=32)
    parser.add_argument('--speed-kmh', type=float, default=80.0)
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('--workers', type=int, default=default_workers())
    parser.add_argument('--method-S', type=int, default=11,
                        help='S of the fork/forkserver table comparison (0: skip it)')
    opts = parser.parse_args()
    track = TrackParams.reference()
    S, v = opts.S, opts.speed_kmh / 3.6

    with threadpool_limits(limits=1):
        t_shared = _timed(lambda: pf.harmonic_receptance(track, v, S), opts.repeats)
        cols = range(-S, S + 1)
        t_separate = _timed(lambda: [pf.harmonic_receptance(track, v, S, columns=[n])
                                     for n in cols], 1)
        shared = pf.harmonic_receptance(track, v, S).value[0]
        separate = np.stack([pf.harmonic_receptance(track, v, S, columns=[n]).value[0][:, 0]
                             for n in (-S, 0, S)], axis=1)
    same = np.abs(shared[:, [0, S, 2 * S]] - separate).max() / np.abs(shared).max()

    small = np.array([0.0, 5.0, 10.0, 20.0])
    t_small = {}
    for label, method in (('fork', 'fork'), ('forkserver cold', 'forkserver'),
                          ('forkserver warm', 'forkserver')):
        t_small[label] = _timed(lambda: receptance_sweep(track, small, 4, workers=opts.workers,
                                                         start_method=method), 1)
    t_small['fork'] = min(t_small['fork'], _timed(
        lambda: receptance_sweep(track, small, 4, workers=opts.workers, start_method='fork'), 1))

    speeds = np.linspace(0.0, 120.0 / 3.6, 121)
    t_method = {'fork': [], 'forkserver': []}
    if opts.method_S:
        for method in ('fork', 'forkserver', 'forkserver', 'fork'):
            t_method[method].append(_timed(lambda: receptance_sweep(
                track, speeds, opts.method_S, workers=opts.workers, start_method=method), 1))

    t0 = time.perf_counter()
    _, errs, nodes, ok = receptance_sweep(track, speeds, S, workers=opts.workers)
    t_table = time.perf_counter() - t0

    print(f'H(v), S = {S}, {opts.speed_kmh:g} km/h, one thread  : {t_shared:8.3f} s (median of '
          f'{opts.repeats})')
    print(f'same, each of the {2 * S + 1} harmonics solved alone : {t_separate:8.3f} s')
    print(f'  ratio separate / shared                   : {t_separate / t_shared:8.1f} x'
          f'   (results agree to {same:.1e})')
    print(f'121-speed table 0-120 km/h, {opts.workers} workers      : {t_table:8.2f} s '
          f'(target < 60 s; {t_table / 121 * opts.workers:.2f} s per speed per worker)')
    print(f'  quadrature: {int(nodes.sum())} nodes, max estimated rel. error {errs.max():.1e}, '
          f'all converged: {bool(ok.all())}')
    print(f'4-speed sweep S = 4, {opts.workers} workers: fork {t_small["fork"]:.2f} s, '
          f'forkserver cold {t_small["forkserver cold"]:.2f} s '
          f'({t_small["forkserver cold"] / t_small["fork"]:.1f} x), warm '
          f'{t_small["forkserver warm"]:.2f} s ({t_small["forkserver warm"] / t_small["fork"]:.1f}'
          f' x)')
    if opts.method_S:
        f, fs = (statistics.mean(t_method[m]) for m in ('fork', 'forkserver'))
        print(f'121-speed table S = {opts.method_S}, {opts.workers} workers: fork {f:.2f} s, '
              f'forkserver {fs:.2f} s ({fs / f:.3f} x; each the mean of 2, alternated)')


if __name__ == '__main__':
    main()
