"""The table cache: where a harmonic table for a request lives, and load-or-build.

A request (track, vehicle, speed grid, S, tolerance, quadrature settings, interpolation
checks) has a key (:func:`table_key`) that also covers the file format, the interpolant and
the running code (:func:`fst_ros.vehicle.grid.code_version`: version and source digest), so a
cached table is never reused by other code or settings. The
cache directory is ``$FST_ROS_CACHE`` or ``~/.cache/fst_ros/tables``. The node, the replay and
``fst-precompute`` (:mod:`fst_ros.cli.precompute`) all go through :func:`get_or_build`.
"""
from __future__ import annotations

import os
from pathlib import Path

from fst_ros.vehicle.grid import load_or_build
from fst_ros.vehicle.table import DEFAULT_CHECK_EVERY, HarmonicTable, build_table, table_key


def cache_dir():
    """Directory of cached tables: $FST_ROS_CACHE or ~/.cache/fst_ros/tables."""
    base = os.environ.get('FST_ROS_CACHE')
    return Path(base) if base else Path.home() / '.cache' / 'fst_ros' / 'tables'


def cached_table_path(track, vehicle, speeds, S='auto', tol=1e-4, *, settings=None,
                      check_every=DEFAULT_CHECK_EVERY):
    """Path where the table for this request is cached (it may not exist yet).

    The name is a prefix of :func:`table_key` (same arguments).
    """
    key = table_key(track, vehicle, speeds, S, tol, settings=settings, check_every=check_every)
    return cache_dir() / f'h_{key[:20]}.npz'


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
        whose name covers the code, the quadrature settings and the checks; a cached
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
    return load_or_build(
        path, cached=cached, key=key, log=log,
        load=lambda p: HarmonicTable.load(p, track=track, vehicle=vehicle),
        build=lambda: build_table(track, vehicle, speeds, S=S, tol=tol, settings=settings,
                                  check_every=check_every, workers=workers,
                                  progress=progress))
