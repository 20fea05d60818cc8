"""Scale-out of the heavy builds: one executor seam, resumable content-addressed shards.

Every table build and design sweep runs its jobs through :func:`run_jobs` (via
:func:`fst_ros.track.sweep.parallel_map`): in this process, on a local process pool (the
default), or on a Dask cluster (``pip install 'fst_ros[dask]'``), all with the
:class:`concurrent.futures.Executor` interface; results are written as content-addressed
shards so that a killed build resumes and two builds share what they have in common.

- :mod:`.backends`: :class:`SerialBackend`, :class:`PoolBackend`, :class:`DaskBackend`;
- :mod:`.shards`: :class:`ShardStore`, :func:`job_key`, :func:`code_digest`;
- :mod:`.tasks`: :func:`run_jobs`, :func:`using` (the context of the builders' calls),
  :class:`RunStats`;
- :mod:`.lifeline`: no local pool worker outlives the process that started the pool.

Plain Python, numpy and threadpoolctl; Dask is imported only by :class:`DaskBackend`.
"""
from fst_ros.compute.backends import (CONNECT_TIMEOUT, ComputeError, DaskBackend, PoolBackend,
                                      SerialBackend, default_workers)
from fst_ros.compute.shards import ShardError, ShardStore, code_digest, job_key
from fst_ros.compute.tasks import RunStats, batch_size, current, run_jobs, using

__all__ = ['CONNECT_TIMEOUT', 'ComputeError', 'DaskBackend', 'PoolBackend', 'RunStats',
           'SerialBackend', 'ShardError', 'ShardStore', 'batch_size', 'code_digest', 'current',
           'default_workers', 'job_key', 'run_jobs', 'using']
