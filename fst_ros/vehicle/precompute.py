"""Build a precomputed harmonic table: ``fst-precompute [--out FILE] ...`` (progress bar).

The table holds H(v) on a speed grid with the track and vehicle parameters, their digests, S,
the quadrature, truncation and interpolation errors (see :mod:`fst_ros.vehicle.table`). The
speeds are computed in parallel on all cores. Without --out the table goes to the cache that
the predictor node reads (``$FST_ROS_CACHE`` or ``~/.cache/fst_ros/tables``), under a name
that changes with the fst_ros version and the quadrature settings; an existing --out file is
loaded as it is (its fst_ros version reported if it is another one; --force rebuilds it).
"""
from __future__ import annotations

from pathlib import Path

from fst_ros.vehicle.table import DEFAULT_CHECK_EVERY, HarmonicTable, TableError, build_table
from fst_ros.vehicle.table import cached_table_path, table_key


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
