"""Harmonic receptance matrices over many speeds, in parallel over processes, with progress."""
from __future__ import annotations

import multiprocessing
import os
import threading

import numpy as np
from threadpoolctl import threadpool_limits

from fst_ros.track.periodic_fourier import QuadratureSettings, harmonic_receptance


def default_workers():
    """Number of worker processes: the CPUs this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _one(job):
    track, speed, S, outputs, settings = job
    res = harmonic_receptance(track, speed, S, outputs=outputs, settings=settings)
    return res.value, res.rel_error, res.n_nodes, res.converged


def _single_blas_thread():
    """Limit BLAS to one thread in this process: one worker per core, no oversubscription."""
    threadpool_limits(limits=1)


def receptance_sweep(track, speeds, S, *, outputs=(('rail', 0.0),), settings=None,
                     workers=None, progress=None):
    """H(v) for every speed (m/s): returns (H, rel_errors, n_nodes, converged) arrays.

    ``H`` has shape (n_speeds, n_outputs, 2S+1, 2S+1) in m/N (see harmonic_receptance).
    ``workers`` processes (default: all CPUs; 1 = in this process); ``progress`` is called with
    the number of finished speeds. Workers are forked when this process runs a single thread,
    and spawned otherwise (e.g. inside a ROS node, whose DDS threads must not be forked).
    """
    speeds = np.asarray(speeds, dtype=float)
    settings = settings or QuadratureSettings()
    workers = default_workers() if workers is None else max(1, int(workers))
    jobs = [(track, float(v), int(S), tuple(outputs), settings) for v in speeds]
    results = []
    if workers == 1 or len(jobs) == 1:
        with threadpool_limits(limits=1):
            for job in jobs:
                results.append(_one(job))
                if progress:
                    progress(len(results))
    else:
        method = 'fork' if threading.active_count() == 1 else 'spawn'
        ctx = multiprocessing.get_context(method)
        pool = ctx.Pool(min(workers, len(jobs)), initializer=_single_blas_thread)
        try:
            for res in pool.imap(_one, jobs):
                results.append(res)
                if progress:
                    progress(len(results))
        finally:
            pool.terminate()
            pool.join()
    H = np.stack([r[0] for r in results])
    return (H, np.array([r[1] for r in results]), np.array([r[2] for r in results]),
            np.array([r[3] for r in results]))
