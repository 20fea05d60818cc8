"""Build a precomputed harmonic table: ``fst-precompute [--out FILE] ...`` (progress bar).

The table holds H(v) on a speed grid with the track and vehicle parameters, their digests, S,
the quadrature, truncation and interpolation errors (see :mod:`fst_ros.vehicle.table`). The
speeds are computed in parallel on all cores. Without --out the table goes to the cache that
the predictor node reads (``$FST_ROS_CACHE`` or ``~/.cache/fst_ros/tables``), under a name
that changes with the fst_ros version and the quadrature settings; an existing --out file is
loaded as it is (its fst_ros version reported if it is another one; --force rebuilds it).
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from fst_ros.cli.common import out_dir
from fst_ros.paramset import ParameterError
from fst_ros.vehicle.params import load_track_vehicle
from fst_ros.vehicle.table import DEFAULT_CHECK_EVERY, HarmonicTable, TableError, build_table
from fst_ros.vehicle.table import cached_table_path, speed_grid, table_key


def parse_S(text):
    """'auto' or a positive integer number of harmonics."""
    if text == 'auto':
        return text
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError('S must be auto or an integer >= 1')
    return value


def get_or_build(track, vehicle, speeds, *, S='auto', tol=1e-4, path=None, settings=None,
                 check_every=DEFAULT_CHECK_EVERY, workers=None, progress=None, log=print):
    """Load a table or build and save it; returns (table, path).

    Parameters
    ----------
    track, vehicle : TrackParams, VehicleParams
    speeds : array_like
        Speed grid, m/s, from 0 (see :func:`fst_ros.vehicle.table.speed_grid`).
    S, tol, settings, check_every
        As for :func:`fst_ros.vehicle.table.build_table` (tol: force / (M1+M2) g).
    path : str or Path, optional
        Table file. Default: the cache path of this request (:func:`cached_table_path`),
        whose name covers the fst_ros version, the quadrature settings and the checks; a cached
        file recording another request is rebuilt. A file given here is loaded as it is if it
        matches track and vehicle (another fst_ros version is reported in the log); one that
        cannot be loaded is rebuilt in its place.
    workers, progress
        As for :func:`fst_ros.track.sweep.receptance_sweep`.
    log : callable
        Receives one line per load / build.
    """
    key = table_key(track, vehicle, speeds, S, tol, settings=settings, check_every=check_every)
    cached = path is None
    path = cached_table_path(track, vehicle, speeds, S, tol, settings=settings,
                             check_every=check_every) if cached else Path(path)
    try:
        table = HarmonicTable.load(path, track=track, vehicle=vehicle)
        if cached and table.meta.get('table_key') != key:
            raise TableError(f'the cached table was built for another request (fst_ros '
                             f'{table.fst_ros_version}, quadrature '
                             f'{table.meta.get("quadrature")}, check_every '
                             f'{table.meta.get("check_every")})')
        log(f'loaded {path}: {table.describe()}')
        return table, path
    except TableError as exc:
        if path.exists():
            log(f'rebuilding {path}: {exc}')
    table = build_table(track, vehicle, speeds, S=S, tol=tol, settings=settings,
                        check_every=check_every, workers=workers, progress=progress)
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
        if not (opts.max_kmh > 0 and opts.step_kmh > 0 and
                math.isfinite(opts.max_kmh + opts.step_kmh)):
            raise ValueError(f'--max-kmh and --step-kmh must be positive and finite, got '
                             f'{opts.max_kmh:g} and {opts.step_kmh:g} km/h')
        speeds = speed_grid(opts.max_kmh / 3.6, opts.step_kmh / 3.6)
    except (ParameterError, ValueError) as exc:
        print(f'fst-precompute: {exc}', file=sys.stderr)
        return 2
    path = Path(opts.out) if opts.out else None
    target = path or cached_table_path(track, vehicle, speeds, opts.S, opts.tol)
    if target.is_dir():
        print(f'fst-precompute: {target}: is a directory (give the table file, .npz)',
              file=sys.stderr)
        return 2
    try:                                    # refuse an unwritable place before the build
        out_dir(target.parent)
    except ParameterError as exc:
        print(f'fst-precompute: {exc}', file=sys.stderr)
        return 2
    if opts.force and target.exists():
        target.unlink()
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
