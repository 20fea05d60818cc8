"""Executor independence: the same tables, bit for bit, from this process, the local pool and a
2-worker Dask LocalCluster, whatever the batching; tasks, progress and errors in every backend."""
import math

import numpy as np
import pytest

from fst_ros.compute import (DaskBackend, PoolBackend, SerialBackend, ShardStore, batch_size,
                             run_jobs, using)
from fst_ros.roughness.table import build_roughness_table
from fst_ros.track.params import TrackParams
from fst_ros.track.sweep import parallel_map
from fst_ros.vehicle.params import VehicleParams
from fst_ros.vehicle.table import build_table, speed_grid

pytestmark = pytest.mark.usefixtures('restore_environment')

TRACK = TrackParams.reference()
#: a small roughness table: 3 speeds x 4 mu (12 rows) and ~330 phase-modification jobs
ROUGH = dict(speeds=np.array([20.0, 40.0, 60.0]) / 3.6, n_mu=4, band=2, lambda_min=0.5,
             f_max=60.0)


def _rough():
    return build_roughness_table(TRACK, [0.0, 2.5], **ROUGH)


def _harmonic():
    return build_table(TRACK, VehicleParams.reference(), speed_grid(60 / 3.6, 10 / 3.6), S=6)


def _same_rough(a, b):
    assert len(a.rows) == len(b.rows)
    for r, s in zip(a.rows, b.rows):
        assert r.shape == s.shape and r.tobytes() == s.tobytes()
    assert a.pm.tobytes() == b.pm.tobytes()
    assert a.meta['table_key'] == b.meta['table_key']


def _same_harmonic(a, b):
    assert a.H.tobytes() == b.H.tobytes() and a.tangents.tobytes() == b.tangents.tobytes()
    assert a.S == b.S


@pytest.fixture(scope='module')
def serial():
    with using(SerialBackend()) as ctx:
        rough, harmonic = _rough(), _harmonic()
    assert ctx.stats.tasks == ctx.stats.computed == ctx.stats.jobs     # one job per task
    return rough, harmonic


@pytest.mark.slow
def test_local_pool_and_dask_localcluster_give_the_serial_tables_bit_for_bit(serial, tmp_path):
    rough, harmonic = serial
    pool = PoolBackend(2)
    with using(pool, close=True) as ctx:
        _same_rough(rough, _rough())
        _same_harmonic(harmonic, _harmonic())
    assert ctx.stats.computed == ctx.stats.jobs and ctx.stats.restarts == 0
    assert ctx.stats.tasks < ctx.stats.jobs / 4          # batched: ~8 tasks per worker
    dask = DaskBackend(local_workers=2)
    try:
        assert len(dask.pids()) == 2 and dask.workers == 2
        with using(dask, store=ShardStore(tmp_path)) as ctx:
            _same_rough(rough, _rough())
            _same_harmonic(harmonic, _harmonic())
        assert ctx.stats.computed == ctx.stats.jobs
        with using(dask, store=ShardStore(tmp_path)) as ctx:   # read back from the shards
            _same_rough(rough, _rough())
        assert ctx.stats.from_shards == ctx.stats.jobs and ctx.stats.tasks == 0
    finally:
        dask.close()


def _twice(job):
    return job * 2.0


def _fails(job):
    if job == 3:
        raise ArithmeticError(f'job {job} failed')
    return job


@pytest.mark.parametrize('backend', ['serial', 'pool'])
def test_batches_progress_and_errors(backend):
    be = SerialBackend() if backend == 'serial' else PoolBackend(2)
    try:
        ticks = []
        out = run_jobs(_twice, [float(i) for i in range(40)], backend=be, progress=ticks.append,
                       batch=None if backend == 'pool' else 1)
        assert out == [2.0 * i for i in range(40)]
        assert ticks[-1] == 40 and ticks == sorted(ticks)
        if backend == 'pool':
            assert len(ticks) == math.ceil(40 / batch_size(40, 2))   # one tick per task
        with pytest.raises(ArithmeticError, match='job 3 failed'):   # the job's own error
            run_jobs(_fails, list(range(8)), backend=be)
    finally:
        be.close()


def test_batch_size_gives_about_eight_tasks_per_worker():
    assert batch_size(16, 2) == 1 and batch_size(512, 2) == 32 and batch_size(512, 64) == 1
    assert batch_size(1, 8) == 1 and batch_size(0, 2) == 1


@pytest.mark.noble_smoke
def test_workers_one_stays_in_this_process_even_inside_a_context():
    import os
    with using(PoolBackend(2), close=True) as ctx:
        pids = parallel_map(_pid, [0, 1, 2], workers=1)
    assert set(pids) == {os.getpid()} and ctx.stats.tasks == 3


def _pid(job):
    import os
    return os.getpid()
