"""Faults: a worker killed by its pid mid-build (local pool and Dask) still gives the identical
table; a build killed as a whole and restarted recomputes exactly the missing shards; a CLI
killed by its own pid alone (SIGKILL, SIGTERM) leaves no process behind; an unreachable
scheduler or a missing Dask is one line and exit 2, within the timeout.

Process checks scan ``/proc`` for the CLI's process group (the CLIs are started in a session of
their own; the forkserver, its workers, the resource tracker and Dask's worker processes
inherit the group): "gone" means no live (non-zombie) process of the group is left, waited for
within a generous bound rather than after a fixed sleep.
"""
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
                             ShardStore, lifeline, using)
from fst_ros.track.params import TrackParams
from fst_ros.vehicle.params import VehicleParams
from fst_ros.vehicle.table import HarmonicTable, build_table, speed_grid

pytestmark = pytest.mark.usefixtures('restore_environment')

TRACK, VEHICLE = TrackParams.reference(), VehicleParams.reference()
MAX_KMH, STEP_KMH, S = 120.0, 2.0, 6          # 61 speeds + midpoint checks: ~120 jobs
#: seconds within which every process of a killed CLI's group must be gone (generous: a loaded
#: machine; measured well under one second)
GONE_WITHIN = 15.0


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


def _precompute(out, shards, *extra, log=None):
    """The CLI building the test table in a session (and process group) of its own; its
    output in pipes, or in the file ``log`` (when processes it leaves behind could hold the
    pipes open)."""
    cmd = [sys.executable, '-m', 'fst_ros.cli.precompute', '--out', str(out), '--max-kmh',
           f'{MAX_KMH:g}', '--step-kmh', f'{STEP_KMH:g}', '--S', str(S), '--workers', '2',
           '--shards', str(shards), '--no-progress', *extra]
    if log is None:
        return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                start_new_session=True)
    with open(log, 'w') as f:
        return subprocess.Popen(cmd, stdout=f, stderr=subprocess.STDOUT, start_new_session=True)


def _group(pgid):
    """{pid: command line} of the live processes of the process group ``pgid`` (zombies are
    dead: they run nothing and hold no file)."""
    found = {}
    for entry in os.listdir('/proc'):
        if not entry.isdigit():
            continue
        try:
            with open(f'/proc/{entry}/stat') as f:
                stat = f.read()
            with open(f'/proc/{entry}/cmdline', 'rb') as f:
                cmd = f.read().replace(b'\0', b' ').decode(errors='replace').strip()
        except OSError:                    # gone meanwhile
            continue
        state, _ppid, group = stat[stat.rindex(')') + 2:].split()[:3]
        if int(group) == pgid and state not in 'ZX':
            found[int(entry)] = cmd
    return found


def _wait_gone(pgid, within=GONE_WITHIN):
    """Wait until no live process of the group ``pgid`` is left (at most ``within`` s);
    returns those still alive then (empty: all gone)."""
    end = time.monotonic() + within
    while (alive := _group(pgid)) and time.monotonic() < end:
        time.sleep(0.02)
    return alive


def _kill_group(pgid):
    """SIGKILL whatever is left of the group (a failed test leaves no orphan behind)."""
    try:
        os.killpg(pgid, signal.SIGKILL)
    except ProcessLookupError:
        pass


def _wait_shards(store, proc, n, timeout=120):
    t0 = time.monotonic()
    while store.count() < n and proc.poll() is None and time.monotonic() - t0 < timeout:
        time.sleep(0.01)
    assert proc.poll() is None and store.count() >= n, 'the build did not get going'


def _files(root):
    """{relative path: (size, mtime_ns)} of every file under ``root``."""
    return {str(p.relative_to(root)): (p.stat().st_size, p.stat().st_mtime_ns)
            for p in root.rglob('*') if p.is_file()}


@pytest.mark.slow
def test_a_killed_build_resumes_and_recomputes_only_the_missing_shards(reference, tmp_path):
    """The whole group killed mid-build, then the build again: it reads exactly the shards the
    store holds once every process of the group is gone, computes the rest, removes what the
    killed writer left half-written, and gives the table of an uninterrupted build."""
    store = ShardStore(tmp_path / 'shards')
    first = _precompute(tmp_path / 'h.npz', store.root)
    try:
        _wait_shards(store, first, 30)
        os.killpg(first.pid, signal.SIGKILL)           # the CLI, its forkserver, its workers
        first.communicate()
        assert first.returncode == -signal.SIGKILL and not (tmp_path / 'h.npz').exists()
        left = _wait_gone(first.pid)
        assert not left, f'alive {GONE_WITHIN:g} s after the kill: {left}'
    finally:
        _kill_group(first.pid)
    have = store.count()
    assert have >= 30
    second = _precompute(tmp_path / 'h.npz', store.root)
    out, err = second.communicate(timeout=300)
    assert second.returncode == 0, err
    jobs, read, computed, tasks = map(int, STATS.search(out).groups())
    assert read == have and computed == jobs - have and jobs > have
    assert store.count() == jobs and len(_files(store.root)) == jobs     # no temporary left
    _same(reference, HarmonicTable.load(tmp_path / 'h.npz', track=TRACK, vehicle=VEHICLE))


@pytest.mark.parametrize('backend', [
    pytest.param((), id='local-pool'),
    pytest.param(('--cluster', 'local'), id='dask-localcluster', marks=pytest.mark.slow)])
@pytest.mark.parametrize('sig', [signal.SIGKILL, signal.SIGTERM], ids=['SIGKILL', 'SIGTERM'])
def test_a_cli_killed_by_its_own_pid_leaves_no_process_behind(tmp_path, sig, backend):
    """Only the CLI is signalled (its pid, not its group: what a supervisor, the OOM killer or
    ``kill PID`` does), mid-build: every process it started (forkserver, resource tracker,
    pool workers; Dask's worker processes) is gone within GONE_WITHIN s, and nothing is
    written into the store after the CLI died (an orphan computing for a store that a
    later build uses)."""
    store = ShardStore(tmp_path / 'shards')
    cli = _precompute(tmp_path / 'h.npz', store.root, *backend, log=tmp_path / 'cli.log')
    try:
        _wait_shards(store, cli, 1)                     # its workers are computing
        started = _group(cli.pid)
        assert len(started) >= 4, started              # CLI, workers, forkserver/tracker
        os.kill(cli.pid, sig)
        assert cli.wait(timeout=60) == -sig
        at_death = _files(store.root)
        left = _wait_gone(cli.pid)
        assert not left, f'alive {GONE_WITHIN:g} s after the CLI: {left}'
        assert _files(store.root) == at_death
    finally:
        _kill_group(cli.pid)
    assert not (tmp_path / 'h.npz').exists()


_WATCHER = ('import sys, time\n'
            'from fst_ros.compute import lifeline\n'
            'lifeline.watch((int(sys.argv[1]), int(sys.argv[2])))\n'
            'print("watching", flush=True)\n'
            'time.sleep(120)\n')


def _watcher(identity):
    return subprocess.Popen([sys.executable, '-c', _WATCHER, *map(str, identity)],
                            stdout=subprocess.PIPE, text=True)


def test_a_lifeline_kills_its_process_when_the_owner_exits_or_is_already_gone():
    """The mechanism alone (fst_ros.compute.lifeline): a process watching a live owner runs
    until the owner exits (here: killed, and left a zombie), then is SIGKILLed; one whose owner
    died before it started watching -- the pid names nothing, or another process since (not
    the owner's start time) -- is SIGKILLed at once."""
    owner = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(120)'])
    try:
        identity = lifeline._identity(owner.pid)
        watcher = _watcher(identity)
        assert watcher.stdout.readline().strip() == 'watching'
        assert watcher.poll() is None
        owner.kill()                                  # not reaped: a zombie until wait()
        assert watcher.wait(timeout=GONE_WITHIN) == -signal.SIGKILL
        watcher.stdout.close()
    finally:
        owner.kill()
        owner.wait()
    for gone in (identity, (os.getpid(), lifeline.owner()[1] + 1)):
        watcher = _watcher(gone)
        out, _ = watcher.communicate(timeout=60)
        assert watcher.returncode == -signal.SIGKILL and out == ''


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
