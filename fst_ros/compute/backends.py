"""Where the tasks of a build run: this process, a local process pool, or a Dask cluster.

Each backend offers the :class:`concurrent.futures.Executor` interface (``submit`` returning a
:class:`concurrent.futures.Future`) and how many tasks it runs at once (``workers``):

- :class:`SerialBackend`: in this process, one task after the other (``workers=1``);
- :class:`PoolBackend`: a :class:`concurrent.futures.ProcessPoolExecutor` whose workers are
  started by a *forkserver* (the default; safe inside a ROS node: the calling process is never
  forked, see :mod:`fst_ros.track.sweep`); when a worker dies (killed, out of memory) the pool
  is broken, and :meth:`PoolBackend.restart` starts a new one so that the unfinished tasks run
  again (:func:`fst_ros.compute.tasks.run_jobs`). When the process that started the pool dies
  (even by SIGKILL of its pid alone) its workers die with it, and then its forkserver and
  resource tracker: each worker holds a lifeline to it (:mod:`fst_ros.compute.lifeline`);
- :class:`DaskBackend`: ``dask.distributed.Client.get_executor()`` on an existing scheduler
  (``address``: ``tcp://host:8786``, a scheduler file's address, anything ``Client`` takes) or on
  a :class:`dask.distributed.LocalCluster` it starts (``local_workers``). A worker that dies is
  replaced by its nanny and the scheduler runs its tasks elsewhere. ``dask-jobqueue`` clusters
  (SLURM, PBS, ...) are used through their scheduler address. Dask is the optional extra
  ``pip install 'fst_ros[dask]'``; it is imported only here and only when asked for. The
  worker processes of a LocalCluster die with the process that started it: distributed starts
  each (``distributed.process.AsyncProcess``, the ``spawn`` method) with a thread reading a
  pipe whose write end only that process holds, and ``os._exit(-1)`` at its EOF (measured: all
  gone 0.1 s after a SIGKILL of the CLI; ``tests/compute/test_faults.py``). The workers of an
  existing scheduler are not ours and stay; the scheduler drops a dead client's tasks.

The numerics are the same in every backend: each task limits BLAS to one thread in its process
(:func:`single_blas_thread`), so the same job gives the same bits wherever it runs.
"""
from __future__ import annotations

import logging
import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor

from threadpoolctl import threadpool_limits

from fst_ros.compute import lifeline

#: start method of the local pool's workers (never 'fork': see fst_ros.track.sweep)
START_METHOD = 'forkserver'
#: imported once by the forkserver so that each worker starts without imports
FORKSERVER_PRELOAD = ('numpy', 'threadpoolctl', 'fst_ros.track.params',
                      'fst_ros.track.periodic_fourier', 'fst_ros.track.cross',
                      'fst_ros.track.sweep', 'fst_ros.roughness.table', 'fst_ros.compute.tasks')
#: seconds to wait for a Dask scheduler before giving up
CONNECT_TIMEOUT = 10.0
_LIMITED = [False]


def _restore_environ(saved):
    """Make ``os.environ`` equal to ``saved`` again (added variables removed)."""
    for key in set(os.environ) - set(saved):
        del os.environ[key]
    for key, value in saved.items():
        if os.environ.get(key) != value:
            os.environ[key] = value


def _worker_digest():
    from fst_ros.compute.shards import code_digest
    return code_digest()


def _pool_worker(owner):
    """Initializer of a local pool's workers: die with ``owner`` (the process that started
    the pool, :func:`fst_ros.compute.lifeline.watch`); BLAS on one thread."""
    lifeline.watch(owner)
    single_blas_thread()


class ComputeError(RuntimeError):
    """A backend that cannot be used (no Dask, an unreachable scheduler, a bad option)."""


def default_workers():
    """Number of worker processes of the local pool: the CPUs this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def single_blas_thread():
    """Limit BLAS to one thread in this process (once): one task per core, and the same
    summation order, hence the same bits, in every backend."""
    if not _LIMITED[0]:
        threadpool_limits(limits=1)
        _LIMITED[0] = True


class SerialBackend:
    """Tasks in this process, one after the other (run by the caller: ``inline``)."""

    inline = True
    workers = 1
    name = 'serial'

    def describe(self):
        return 'in this process'

    def close(self):
        pass


class PoolBackend:
    """A local process pool of ``workers`` processes (``start_method``, default forkserver)."""

    inline = False
    name = 'local'

    def __init__(self, workers=None, *, start_method=START_METHOD):
        self.workers = default_workers() if workers is None else max(1, int(workers))
        self.start_method = start_method
        self._pool = None
        self.restarts = 0

    def _context(self):
        ctx = multiprocessing.get_context(self.start_method)
        if self.start_method == 'forkserver':
            ctx.set_forkserver_preload(list(FORKSERVER_PRELOAD))   # no effect once it runs
        return ctx

    @property
    def pool(self):
        """The running :class:`ProcessPoolExecutor` (started on first use)."""
        if self._pool is None:
            self._pool = ProcessPoolExecutor(self.workers, mp_context=self._context(),
                                             initializer=_pool_worker,
                                             initargs=(lifeline.owner(),))
        return self._pool

    def submit(self, fn, *args):
        """``fn(*args)`` in a worker: a :class:`concurrent.futures.Future`."""
        return self.pool.submit(fn, *args)

    def pids(self):
        """Process ids of the running workers (empty before the first task)."""
        procs = getattr(self._pool, '_processes', None) or {}
        return sorted(procs)

    def restart(self):
        """Replace a broken pool by a new one (its unfinished tasks must be submitted again)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
        self._pool = None
        self.restarts += 1

    def describe(self):
        return f'local process pool, {self.workers} workers ({self.start_method})'

    def close(self):
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


def _import_distributed():
    try:
        import distributed
    except ImportError as exc:
        raise ComputeError("a Dask cluster needs the optional extra: pip install "
                           "'fst_ros[dask]' (dask.distributed is not installed)") from exc
    return distributed


class DaskBackend:
    """Tasks on a Dask distributed cluster (module docstring).

    Parameters
    ----------
    address : str, optional
        Scheduler address of an existing cluster (``tcp://host:8786``).
    local_workers : int, optional
        Without ``address``: start a LocalCluster of this many single-threaded worker
        processes (default: all CPUs).
    timeout : float
        Seconds to wait for the scheduler (ComputeError after that, not a hang).
    """

    inline = False
    name = 'dask'

    def __init__(self, address=None, *, local_workers=None, timeout=CONNECT_TIMEOUT):
        distributed = _import_distributed()
        self.address, self.cluster = address, None
        # a LocalCluster's nannies write their workers' variables (OMP_NUM_THREADS=1,
        # OPENBLAS_NUM_THREADS=1, PYTHONHASHSEED, MALLOC_TRIM_THRESHOLD_) into this process's
        # environment at every spawn: every later subprocess would inherit them (and compute
        # other bits than this process); restored after the start and at close()
        self._environ = dict(os.environ)
        quiet = logging.ERROR
        try:
            if address is None:
                n = default_workers() if local_workers is None else max(1, int(local_workers))
                self.cluster = distributed.LocalCluster(
                    n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                    silence_logs=quiet)
                self.client = distributed.Client(self.cluster, timeout=timeout)
            else:
                self.client = distributed.Client(address, timeout=timeout)
        except (OSError, TimeoutError, ValueError, TypeError) as exc:
            if self.cluster is not None:
                self.cluster.close()
            _restore_environ(self._environ)
            where = address or 'a new LocalCluster'
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise ComputeError(f'cannot reach the Dask scheduler at {where} within '
                               f'{timeout:g} s: {first}') from None
        _restore_environ(self._environ)
        self._check_workers()
        self.executor = self.client.get_executor(pure=False)

    def _check_workers(self):
        """ComputeError unless every connected worker imports fst_ros and runs this code
        (:func:`fst_ros.compute.shards.code_digest`): other code would give other bits."""
        from fst_ros.compute.shards import code_digest
        try:
            theirs = self.client.run(_worker_digest)
        except Exception as exc:   # noqa: BLE001 - whatever the workers raised, one line
            self.close()
            raise ComputeError(f'the Dask workers cannot run fst_ros ({type(exc).__name__}: '
                               f'{str(exc).splitlines()[0] if str(exc) else ""}); install '
                               f'this fst_ros on them') from None
        other = sorted(w for w, d in theirs.items() if d != code_digest())
        if other:
            self.close()
            raise ComputeError(f'{len(other)} Dask worker(s) run other fst_ros code than this '
                               f'process (first: {other[0]}); install the same version on '
                               f'the workers')

    @property
    def workers(self):
        """Threads of the cluster's workers now (at least 1)."""
        try:
            return max(1, sum(self.client.nthreads().values()))
        except Exception:   # pragma: no cover - scheduler gone: counted as one
            return 1

    def submit(self, fn, *args):
        """``fn(*args)`` on the cluster: a :class:`concurrent.futures.Future`."""
        return self.executor.submit(fn, *args)

    def pids(self):
        """Process ids of the cluster's workers (``Client.run(os.getpid)``)."""
        return sorted(self.client.run(os.getpid).values())

    def restart(self):   # pragma: no cover - the scheduler reschedules by itself
        raise ComputeError('a Dask cluster is not restarted by fst_ros')

    def describe(self):
        where = self.address or f'LocalCluster {self.client.scheduler.address}'
        return f'Dask {where}, {self.workers} worker threads'

    def close(self):
        try:
            if getattr(self, 'executor', None) is not None:
                self.executor.shutdown(wait=False)
            self.client.close()
        finally:
            if self.cluster is not None:
                self.cluster.close()
            _restore_environ(self._environ)

