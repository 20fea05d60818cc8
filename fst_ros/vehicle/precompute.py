"""Build a precomputed harmonic table: ``fst-precompute [--out FILE] ...`` (progress bar).

The table holds H(v) on a speed grid with the track and vehicle parameters, their digests, S,
the quadrature, truncation and interpolation errors (see :mod:`fst_ros.vehicle.table`). The
speeds are computed in parallel on all cores. Without --out the table goes to the cache that
the predictor node reads (``$FST_ROS_CACHE`` or ``~/.cache/fst_ros/tables``).
"""
from __future__ import annotations

import argparse
import sys

from fst_ros.paramset import ParameterError
from fst_ros.vehicle.params import load_track_vehicle
from fst_ros.vehicle.table import HarmonicTable, TableError, build_table, cached_table_path
from fst_ros.vehicle.table import speed_grid


def parse_S(text):
    """'auto' or a positive integer number of harmonics."""
    if text == 'auto':
        return text
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError('S must be auto or an integer >= 1')
    return value


def get_or_build(track, vehicle, speeds, *, S='auto', tol=1e-4, path=None, workers=None,
                 progress=None, log=print):
    """Load the table at ``path`` (default: the cache) or build and save it; returns it."""
    path = path or cached_table_path(track, vehicle, speeds, S, tol)
    try:
        table = HarmonicTable.load(path, track=track, vehicle=vehicle)
        log(f'loaded {path}: {table.describe()}')
        return table, path
    except TableError as exc:
        if path.exists():
            log(f'rebuilding {path}: {exc}')
    table = build_table(track, vehicle, speeds, S=S, tol=tol, workers=workers,
                        progress=progress)
    table.save(path)
    log(f'built {path} in {table.meta["build_seconds"]:.1f} s: {table.describe()}')
    return table, path


def main(args=None):
    """Build (or refresh) a harmonic table; returns the exit code."""
    parser = argparse.ArgumentParser(prog='fst-precompute', description=__doc__.split('\n')[0])
    parser.add_argument('--out', help='table file (.npz); default: the cache path')
    parser.add_argument('--max-kmh', type=float, default=120.0, help='highest speed, km/h')
    parser.add_argument('--step-kmh', type=float, default=1.0, help='speed step, km/h')
    parser.add_argument('--S', type=parse_S, default='auto',
                        help='harmonics |n| <= S, or auto (default) for --tol')
    parser.add_argument('--tol', type=float, default=1e-4,
                        help='contact-force truncation tolerance, fraction of (M1+M2) g')
    parser.add_argument('--workers', type=int, help='processes (default: all CPUs)')
    parser.add_argument('--track', help='track parameter YAML (default: reference)')
    parser.add_argument('--vehicle', help='vehicle parameter YAML (default: reference)')
    parser.add_argument('--force', action='store_true', help='rebuild even if it exists')
    parser.add_argument('--no-progress', action='store_true')
    opts = parser.parse_args(args)
    try:
        track, vehicle = load_track_vehicle(opts.track, opts.vehicle)
        speeds = speed_grid(opts.max_kmh / 3.6, opts.step_kmh / 3.6)
    except (ParameterError, ValueError) as exc:
        print(f'fst-precompute: {exc}', file=sys.stderr)
        return 2
    from pathlib import Path
    path = Path(opts.out) if opts.out else cached_table_path(track, vehicle, speeds, opts.S,
                                                             opts.tol)
    if opts.force and path.exists():
        path.unlink()
    from tqdm import tqdm
    bar = tqdm(desc='H(v)', unit='speed', disable=opts.no_progress)

    def progress(done, total):
        bar.total = total
        bar.update(done - bar.n)

    table, path = get_or_build(track, vehicle, speeds, S=opts.S, tol=opts.tol, path=path,
                               workers=opts.workers, progress=progress,
                               log=lambda m: bar.write(m) if not opts.no_progress else print(m))
    bar.close()
    print(path)
    return 0


if __name__ == '__main__':
    sys.exit(main())
