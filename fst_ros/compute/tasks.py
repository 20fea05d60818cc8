"""Run the jobs of a build on a backend, resumably: the one executor seam of fst_ros.

:func:`run_jobs` is ``[func(job) for job in jobs]``, in order, with

- **shards** (a :class:`~fst_ros.compute.shards.ShardStore`): jobs whose shard exists are read,
  not computed; every computed job is written as a shard the moment its task returns, by this
  process (workers only return results); the first call on a store removes the temporary
  files of writers that are gone (:meth:`~fst_ros.compute.shards.ShardStore.clean`);
- **tasks**: the jobs left are cut into contiguous batches (:func:`batch_size`: about
  :data:`TASKS_PER_WORKER` tasks per worker, so a task is coarse enough to amortise scheduling
  and the last tasks still balance the load), one task per batch;
- **faults**: a local pool broken by a dead worker is restarted and the unfinished tasks are
  submitted again (:data:`MAX_RESTARTS` times); Dask reschedules by itself;
- **progress**: ``progress(done)`` (jobs finished, read or computed) in this process as each
  task returns: one progress bar however many machines compute.

:func:`using` makes a backend and a store the context of every :func:`run_jobs` that does not
name its own, so that the table builders keep their signatures: ``with using(DaskBackend(
'tcp://sched:8786'), store=ShardStore(dir)): build_roughness_table(...)``. What a context ran
is totalled in its :class:`RunStats`.
"""
from __future__ import annotations

import contextvars
import math
import queue
import time
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass, field

from threadpoolctl import threadpool_limits

from fst_ros.compute.backends import PoolBackend, SerialBackend, single_blas_thread
from fst_ros.compute.shards import job_key

#: target number of tasks per worker (coarse tasks, yet a balanced end of the build)
TASKS_PER_WORKER = 8
#: restarts of a broken local pool before the build fails
MAX_RESTARTS = 3


@dataclass
class RunStats:
    """What :func:`run_jobs` did (summed over the calls of a :func:`using` context)."""

    jobs: int = 0          #: jobs asked for
    from_shards: int = 0   #: read from shards (not computed)
    computed: int = 0      #: computed (and written as shards when a store is used)
    tasks: int = 0         #: tasks submitted (batches of jobs), resubmissions included
    restarts: int = 0      #: local pools restarted after a worker died
    corrupt: int = 0       #: unreadable shards found (deleted and recomputed)
    seconds: float = 0.0   #: wall time in run_jobs
    calls: int = 0         #: run_jobs calls

    def add(self, other):
        for f in ('jobs', 'from_shards', 'computed', 'tasks', 'restarts', 'corrupt', 'seconds',
                  'calls'):
            setattr(self, f, getattr(self, f) + getattr(other, f))

    def describe(self):
        """One line: jobs, shards read, computed, tasks, restarts."""
        return (f'{self.jobs} jobs: {self.from_shards} read from shards, {self.computed} '
                f'computed in {self.tasks} tasks' +
                (f', {self.restarts} pool restarts' if self.restarts else '') +
                (f', {self.corrupt} corrupt shards recomputed' if self.corrupt else ''))


@dataclass
class Context:
    """The backend and shard store of the :func:`run_jobs` calls inside :func:`using`."""

    backend: object = None
    store: object = None
    stats: RunStats = field(default_factory=RunStats)


_CONTEXT = contextvars.ContextVar('fst_ros_compute', default=None)


def current():
    """The active :class:`Context` (None outside :func:`using`)."""
    return _CONTEXT.get()


@contextmanager
def using(backend=None, *, store=None, close=False):
    """Make ``backend`` (None: each call's own local pool) and ``store`` (a ShardStore, or
    None: no shards) the context of :func:`run_jobs`; yields the :class:`Context`. With
    ``close`` the backend is closed at the end."""
    ctx = Context(backend=backend, store=store)
    token = _CONTEXT.set(ctx)
    try:
        yield ctx
    finally:
        _CONTEXT.reset(token)
        if close and backend is not None:
            backend.close()


def batch_size(n_jobs, workers, tasks_per_worker=TASKS_PER_WORKER):
    """Jobs per task: about ``tasks_per_worker`` tasks per worker, at least one job."""
    return max(1, math.ceil(n_jobs / (max(1, workers) * tasks_per_worker)))


def run_batch(func, jobs):
    """``[func(job) for job in jobs]`` with BLAS on one thread (the task run by a backend)."""
    single_blas_thread()
    return [func(job) for job in jobs]


def _died_message(backend):
    return (f'a worker process died {MAX_RESTARTS + 1} times ({backend.describe()}): killed '
            '(out of memory?), or started from a script without `if __name__ == '
            "'__main__':` around its top-level code (its workers import the main script; or "
            'use workers=1)')


def run_jobs(func, jobs, *, backend=None, store=None, progress=None, batch=None):
    """``[func(job) for job in jobs]`` on ``backend`` (module docstring), in order.

    Parameters
    ----------
    func : callable
        Module-level function (picklable by reference); its results must be storable in a
        shard when a store is used (:func:`fst_ros.compute.shards.pack`).
    jobs : iterable
        Its arguments (canonically describable when a store is used).
    backend : SerialBackend, PoolBackend or DaskBackend, optional
        Default: the context's (:func:`using`), else a local pool of all CPUs for this call.
    store : ShardStore, optional
        Default: the context's; None = no shards.
    progress : callable, optional
        ``progress(done)`` with the number of finished jobs.
    batch : int, optional
        Jobs per task (default :func:`batch_size`).

    Returns
    -------
    list
        The results, in the order of ``jobs``, the same bits from every backend.
    """
    t0 = time.perf_counter()
    jobs = list(jobs)
    ctx = current()
    if backend is None and ctx is not None:
        backend = ctx.backend
    if store is None and ctx is not None:
        store = ctx.store
    stats = RunStats(jobs=len(jobs), calls=1)
    if store is not None and store.cleaned is None:
        store.clean()                 # what a killed writer left (never a live writer's)
    results = [None] * len(jobs)
    keys = [job_key(func, j) for j in jobs] if store is not None else None
    todo = []
    corrupt0 = store.corrupt if store is not None else 0
    for i in range(len(jobs)):
        found, value = store.get(keys[i]) if store is not None else (False, None)
        if found:
            results[i] = value
        else:
            todo.append(i)
    stats.from_shards = len(jobs) - len(todo)
    done = [stats.from_shards]
    if progress and done[0]:
        progress(done[0])

    def finish(indices, values):
        for i, value in zip(indices, values):
            results[i] = value
            if store is not None:
                store.put(keys[i], value)
        stats.computed += len(indices)
        done[0] += len(indices)
        if progress:
            progress(done[0])

    own = None
    if todo and backend is None:
        backend = own = PoolBackend() if len(todo) > 1 else SerialBackend()
    try:
        if todo and (backend.inline or len(todo) == 1 and own is not None):
            with threadpool_limits(limits=1):
                for i in todo:
                    stats.tasks += 1
                    finish([i], [func(jobs[i])])
        elif todo:
            _distribute(func, jobs, todo, backend, batch, stats, finish)
    finally:
        if own is not None:
            own.close()
    if store is not None:
        stats.corrupt = store.corrupt - corrupt0
    stats.seconds = time.perf_counter() - t0
    if ctx is not None:
        ctx.stats.add(stats)
    return results


def _distribute(func, jobs, todo, backend, batch, stats, finish):
    """Submit the batches of ``todo`` and record them as they return (a queue fed by the
    futures' callbacks: constant work per task); after a broken pool, once all its tasks are
    in, restart it and resubmit the unfinished ones (at most MAX_RESTARTS restarts)."""
    size = batch or batch_size(len(todo), backend.workers)
    returned = queue.SimpleQueue()
    pending, lost = {}, []

    def submit(b):
        f = backend.submit(run_batch, func, [jobs[i] for i in b])
        pending[f] = b
        stats.tasks += 1
        f.add_done_callback(returned.put)
    try:
        for a in range(0, len(todo), size):
            submit(todo[a:a + size])
        while pending:
            try:
                f = returned.get(timeout=0.5)      # a timeout keeps Ctrl-C responsive
            except queue.Empty:
                continue
            b = pending.pop(f)
            try:
                values = f.result()
            except BrokenProcessPool:
                lost.append(b)
            else:
                finish(b, values)
            if lost and not pending:        # every task of the broken pool is in
                if stats.restarts >= MAX_RESTARTS:
                    raise RuntimeError(_died_message(backend))
                stats.restarts += 1
                backend.restart()
                for b in lost:
                    submit(b)
                lost = []
    finally:
        for f in pending:
            f.cancel()
