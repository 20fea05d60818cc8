"""Faults: a worker killed by its pid mid-build (local pool and Dask) still gives the identical
table; a build killed as a whole and restarted recomputes exactly the missing shards; an
unreachable scheduler or a missing Dask is one line and exit 2, within the timeout."""
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time

import pytest

from fst_ros.compute import (ComputeError, DaskBackend, PoolBackend, SerialBackend,
                             ShardStore, using)
from fst_ros.track.params import TrackParams
from fst_ros.vehicle.params import VehicleParams
from fst_ros.vehicle.table import HarmonicTable, build_table, speed_grid

pytestmark = pytest.mark.usefixtures('restore_environment')

TRACK, VEHICLE = TrackParams.reference(), VehicleParams.reference()
MAX_KMH, STEP_KMH, S = 120.0, 2.0, 6          # 61 speeds + midpoint checks: ~120 jobs


def _table():
    return build_table(TRACK, VEHICLE, speed_grid(MAX_KMH / 3.6, STEP_KMH / 3.6), S=S)


@pytest.fixture(scope='module')
def reference():
    with using(SerialBackend()):
        return _table()


class Killer(threading.Thread):
    """Kills one worker of ``backend`` by its pid (SIGKILL) once ``store`` holds ``after``
    shards: in the middle of the build."""

    def __init__(self, backend, store, after=5):
        super().__init__(daemon=True)
        self.backend, self.store, self.after = backend, store, after
        self.killed, self.stop = None, threading.Event()

    def run(self):
        while not self.stop.is_set():
            pids = self.backend.pids()
            if pids and self.store.count() >= self.after:
                os.kill(pids[0], signal.SIGKILL)
                self.killed = pids[0]
                return
            time.sleep(0.01)


def _same(a, b):
    assert a.H.tobytes() == b.H.tobytes() and a.tangents.tobytes() == b.tangents.tobytes()


@pytest.mark.slow
def test_a_killed_local_worker_is_replaced_and_the_table_is_identical(reference, tmp_path):
    pool, store = PoolBackend(2), ShardStore(tmp_path)
    killer = Killer(pool, store)
    with using(pool, store=store, close=True) as ctx:
        killer.start()
        table = _table()
        killer.stop.set()
    assert killer.killed is not None and ctx.stats.restarts == 1
    assert ctx.stats.computed == ctx.stats.jobs > 100 and store.count() == ctx.stats.jobs
    _same(reference, table)


@pytest.mark.slow
def test_a_killed_dask_worker_is_replaced_and_the_table_is_identical(reference, tmp_path):
    dask, store = DaskBackend(local_workers=2), ShardStore(tmp_path)
    killer = Killer(dask, store)
    try:
        with using(dask, store=store) as ctx:
            killer.start()
            table = _table()
            killer.stop.set()
        assert killer.killed is not None and killer.killed not in dask.pids()
    finally:
        dask.close()
    assert ctx.stats.computed == ctx.stats.jobs > 100
    _same(reference, table)


STATS = re.compile(r'fst-precompute: (\d+) jobs: (\d+) read from shards, (\d+) computed in '
                   r'(\d+) tasks')


def _precompute(out, shards, **kw):
    cmd = [sys.executable, '-m', 'fst_ros.cli.precompute', '--out', str(out), '--max-kmh',
           f'{MAX_KMH:g}', '--step-kmh', f'{STEP_KMH:g}', '--S', str(S), '--workers', '2',
           '--shards', str(shards), '--no-progress']
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, **kw)


@pytest.mark.slow
def test_a_killed_build_resumes_and_recomputes_only_the_missing_shards(reference, tmp_path):
    store = ShardStore(tmp_path / 'shards')
    first = _precompute(tmp_path / 'h.npz', store.root)
    t0 = time.monotonic()
    while store.count() < 30 and first.poll() is None and time.monotonic() - t0 < 120:
        time.sleep(0.01)
    os.killpg(first.pid, signal.SIGKILL)               # the CLI, its forkserver, its workers
    first.communicate()
    assert first.returncode == -signal.SIGKILL and not (tmp_path / 'h.npz').exists()
    time.sleep(0.2)
    have = store.count()
    assert have >= 30
    second = _precompute(tmp_path / 'h.npz', store.root)
    out, err = second.communicate(timeout=300)
    assert second.returncode == 0, err
    jobs, read, computed, tasks = map(int, STATS.search(out).groups())
    assert read == have and computed == jobs - have and jobs > have
    _same(reference, HarmonicTable.load(tmp_path / 'h.npz', track=TRACK, vehicle=VEHICLE))


def _free_port():
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def test_an_unreachable_scheduler_is_one_line_within_the_timeout(tmp_path):
    address = f'tcp://127.0.0.1:{_free_port()}'
    t0 = time.monotonic()
    run = subprocess.run([sys.executable, '-m', 'fst_ros.cli.precompute', '--out',
                          str(tmp_path / 'h.npz'), '--max-kmh', '10', '--scheduler', address,
                          '--connect-timeout', '2', '--no-progress'],
                         capture_output=True, text=True, timeout=60)
    elapsed = time.monotonic() - t0
    assert run.returncode == 2 and elapsed < 2 + 15
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(
        f'fst-precompute: cannot reach the Dask scheduler at {address} within 2 s')
    assert not (tmp_path / 'h.npz').exists()


def test_dask_missing_is_a_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, 'distributed', None)       # import distributed fails
    with pytest.raises(ComputeError, match=r"pip install 'fst_ros\[dask\]'"):
        DaskBackend('tcp://127.0.0.1:8786')


def test_a_malformed_address_is_one_line():
    with pytest.raises(ComputeError, match='cannot reach the Dask scheduler at nonsense'):
        DaskBackend('nonsense://nowhere', timeout=2)


def _other_code():
    from fst_ros.compute import shards
    shards.code_digest = lambda: 'other'


@pytest.mark.slow
def test_workers_running_other_code_are_refused():
    """A worker whose fst_ros differs (another version, edited sources) would compute other
    bits into the same shards: refused at connection."""
    from distributed import Client, LocalCluster
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        DaskBackend(cluster.scheduler_address).close()            # the same code: accepted
        client.run(_other_code)
        with pytest.raises(ComputeError, match=r'1 Dask worker\(s\) run other fst_ros code'):
            DaskBackend(cluster.scheduler_address)


def test_a_local_cluster_leaves_this_process_environment_as_it_was():
    """Its nannies write OMP_NUM_THREADS=1, OPENBLAS_NUM_THREADS=1, PYTHONHASHSEED, ... into
    the caller's environment; a node or a replay started later would inherit them and compute
    other bits than this process (seen: the live node against the offline replay)."""
    before = dict(os.environ)
    dask = DaskBackend(local_workers=1)
    try:
        assert dict(os.environ) == before
    finally:
        dask.close()
    assert dict(os.environ) == before
