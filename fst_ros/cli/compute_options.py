"""The options every building CLI shares: where its builds run and where their shards live.

``--workers N`` (local processes; 1 = in this process), ``--scheduler ADDRESS`` (an existing
Dask cluster), ``--cluster local`` (a Dask LocalCluster of ``--workers`` workers),
``--connect-timeout S``, ``--shards DIR`` (default ``<table cache>/shards``) and
``--no-shards``. :func:`compute_session` turns them into the :func:`fst_ros.compute.using`
context of the build and prints one line of what it did at the end (jobs read from shards,
computed, tasks, pool restarts).
"""
from __future__ import annotations

import math
from contextlib import contextmanager
from pathlib import Path

from fst_ros.compute import (CONNECT_TIMEOUT, DaskBackend, PoolBackend, SerialBackend,
                             ShardStore, using)

SHARDS_SUBDIR = 'shards'


def default_shard_dir():
    """``<table cache>/shards`` (:func:`fst_ros.vehicle.cache.cache_dir`)."""
    from fst_ros.vehicle.cache import cache_dir
    return cache_dir() / SHARDS_SUBDIR


def add_compute_options(parser):
    """Add the options of the module docstring to ``parser`` (an argument group)."""
    g = parser.add_argument_group('where the builds run (fst_ros.compute)')
    g.add_argument('--workers', type=int,
                   help='local worker processes (default: all CPUs; 1 = in this process); '
                        'with --cluster local: its workers')
    g.add_argument('--scheduler', metavar='ADDRESS',
                   help='run the builds on this Dask scheduler (e.g. tcp://host:8786; needs '
                        "pip install 'fst_ros[dask]')")
    g.add_argument('--cluster', choices=['local'],
                   help='start a Dask LocalCluster (of --workers workers) for the builds')
    g.add_argument('--connect-timeout', type=float, default=CONNECT_TIMEOUT, metavar='S',
                   help=f'seconds to wait for the scheduler (default {CONNECT_TIMEOUT:g})')
    g.add_argument('--shards', metavar='DIR',
                   help='store of finished jobs, so that a killed build resumes (default: '
                        '<table cache>/shards)')
    g.add_argument('--no-shards', action='store_true', help='keep no shards')
    return g


def check_compute_options(opts):
    """ValueError (one line) for contradictory or bad values."""
    if opts.workers is not None and opts.workers < 1:
        raise ValueError(f'--workers must be >= 1, got {opts.workers}')
    if opts.scheduler is not None and opts.cluster is not None:
        raise ValueError('give --scheduler ADDRESS or --cluster local, not both')
    if opts.scheduler is not None and opts.workers is not None:
        raise ValueError('--workers sizes the local pool or --cluster local; the workers of '
                         '--scheduler are the cluster\'s')
    if opts.scheduler is not None and not opts.scheduler.strip():
        raise ValueError('--scheduler needs an address, e.g. tcp://host:8786')
    if not (math.isfinite(opts.connect_timeout) and opts.connect_timeout > 0):
        raise ValueError(f'--connect-timeout must be finite and > 0 s, got '
                         f'{opts.connect_timeout:g}')
    if opts.shards is not None and opts.no_shards:
        raise ValueError('give --shards DIR or --no-shards, not both')
    if opts.shards is not None and Path(opts.shards).exists() and \
            not Path(opts.shards).is_dir():
        raise ValueError(f'--shards {opts.shards}: not a directory')


def make_backend(opts):
    """The backend the options ask for (ComputeError if Dask is missing or unreachable)."""
    if opts.scheduler is not None:
        return DaskBackend(opts.scheduler.strip(), timeout=opts.connect_timeout)
    if opts.cluster == 'local':
        return DaskBackend(local_workers=opts.workers, timeout=opts.connect_timeout)
    if opts.workers == 1:
        return SerialBackend()
    return PoolBackend(opts.workers)


def compute_session(opts, *, log=print, prog=''):
    """The :func:`fst_ros.compute.using` context of the options, to enter with ``with``.

    The options are checked and the backend is started here, before the build (ValueError or
    :class:`~fst_ros.compute.ComputeError`, one line each: the caller's exit 2); the context
    logs a Dask backend at the start and :meth:`RunStats.describe` at the end, and closes the
    backend."""
    check_compute_options(opts)
    store = None if opts.no_shards else ShardStore(opts.shards or default_shard_dir())
    backend = make_backend(opts)
    prefix = f'{prog}: ' if prog else ''
    if not isinstance(backend, (SerialBackend, PoolBackend)):
        log(f'{prefix}builds on {backend.describe()}')
    return _session(backend, store, log, prefix)


@contextmanager
def _session(backend, store, log, prefix):
    with using(backend, store=store, close=True) as ctx:
        yield ctx
        if ctx.stats.calls:
            where = f' (shards in {store.root})' if store is not None else ''
            log(f'{prefix}{ctx.stats.describe()}{where}')
