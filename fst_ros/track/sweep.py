"""Harmonic receptance matrices over many speeds, in parallel over processes, with progress.

Worker processes are started by a *forkserver*: a fresh, single-threaded Python process, started
once per session with the modules the workers need already imported, that forks the workers.
The calling process itself is never forked, so this is safe inside a ROS node, whose DDS
threads (and the BLAS thread pools) are native threads that :func:`threading.active_count`
does not see and that a fork would copy in an unknown state. The forkserver's only threads are
BLAS pools, which OpenBLAS shuts down around a fork. As with 'spawn', each worker imports the
main script (not as ``__main__``): a script that sweeps with several workers must keep its
top-level work under ``if __name__ == '__main__':``; without it the workers die and the sweep
raises RuntimeError (it does not hang). The pool, the other backends (a Dask cluster), the
shards that make a killed build resume and the batching of jobs into tasks are
:mod:`fst_ros.compute`; :func:`parallel_map` is every table builder's way into it.
"""
from __future__ import annotations

import numpy as np

from fst_ros.compute.backends import (FORKSERVER_PRELOAD, START_METHOD, PoolBackend,
                                      SerialBackend, default_workers)
from fst_ros.compute.tasks import current, run_jobs
from fst_ros.track.cross import offset_receptances
from fst_ros.track.periodic_fourier import QuadratureSettings, harmonic_receptance


__all__ = ['FORKSERVER_PRELOAD', 'START_METHOD', 'default_workers', 'parallel_map',
           'receptance_sweep']


def _one(job):
    track, speed, S, outputs, settings, differences = job
    if differences is not None:
        res = offset_receptances(track, speed, S, differences, settings=settings)
    else:
        res = harmonic_receptance(track, speed, S, outputs=outputs, settings=settings)
    return res.value, res.rel_error, res.n_nodes, res.converged


def parallel_map(func, jobs, *, workers=None, progress=None, start_method=START_METHOD):
    """[func(job) for job in jobs], in order, through :func:`fst_ros.compute.tasks.run_jobs`.

    ``workers=1``: in this process. Otherwise the backend of the active
    :func:`fst_ros.compute.using` context (a Dask cluster, a shared local pool), else a local
    pool of ``workers`` processes (default: all CPUs) started by ``start_method`` for this call
    (module docstring). Finished jobs are read from, and new ones written to, the context's
    shard store if it has one. ``func`` must be a module-level function (picklable);
    ``progress`` is called with the number of finished jobs.
    """
    jobs = list(jobs)
    ctx = current()
    if workers is not None and int(workers) <= 1:
        backend = SerialBackend()
    elif ctx is not None and ctx.backend is not None:
        backend = ctx.backend
    elif len(jobs) <= 1:
        backend = SerialBackend()
    else:
        n = default_workers() if workers is None else int(workers)
        backend = PoolBackend(min(n, len(jobs)), start_method=start_method)
    try:
        return run_jobs(func, jobs, backend=backend, progress=progress)
    finally:
        if ctx is None or backend is not ctx.backend:
            backend.close()


def receptance_sweep(track, speeds, S, *, outputs=(('rail', 0.0),), settings=None,
                     workers=None, progress=None, start_method=START_METHOD,
                     differences=None):
    """H(v) for every speed (m/s): returns (H, rel_errors, n_nodes, converged) arrays.

    ``H`` has shape (n_speeds, n_outputs, 2S+1, 2S+1) in m/N (see harmonic_receptance).
    ``workers`` processes (default: all CPUs; 1 = in this process, no worker processes);
    ``progress`` is called with the number of finished speeds. ``start_method`` of the worker
    processes: 'forkserver' (default, safe in a multi-threaded process such as a ROS node) or
    'spawn'; 'fork' is accepted for benchmarks of single-threaded scripts only.
    ``differences`` (m, offsets of the rail point ahead of the load) replaces ``outputs`` by
    the rail at those offsets, all in one quadrature pass per speed
    (:func:`fst_ros.track.cross.offset_receptances`); H then has shape
    (n_speeds, len(differences), 2S+1, 2S+1).
    """
    speeds = np.asarray(speeds, dtype=float)
    settings = settings or QuadratureSettings()
    diffs = None if differences is None else tuple(float(d) for d in differences)
    jobs = [(track, float(v), int(S), tuple(outputs), settings, diffs) for v in speeds]
    results = parallel_map(_one, jobs, workers=workers, progress=progress,
                           start_method=start_method)
    H = np.stack([r[0] for r in results])
    return (H, np.array([r[1] for r in results]), np.array([r[2] for r in results]),
            np.array([r[3] for r in results]))
