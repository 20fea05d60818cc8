"""Content-addressed shards: exact round trip, keys that name exactly what was computed,
corrupt shards recomputed, atomic writes (a writer killed mid-write leaves no shard, and its
temporary file is neither counted nor kept), resumption and sharing between builds."""
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from fst_ros.compute import (SerialBackend, ShardError, ShardStore, code_digest, job_key,
                             run_jobs, using)
from fst_ros.compute import shards as sh
from fst_ros.track.params import TrackParams
from fst_ros.track.periodic_fourier import QuadratureSettings
from fst_ros.track.sweep import _one

TRACK = TrackParams.reference()


def _square(job):
    return {'x2': np.array(job[1]) ** 2, 'n': job[0], 'ok': True}


def _odd(job):
    return job


def test_a_shard_reads_back_the_result_bit_for_bit(tmp_path):
    value = (np.array([1.0, -0.0, np.nan, np.inf, 5e-324]), np.float64(0.1),
             np.complex128(1 + 2j), [np.arange(6, dtype=np.int32).reshape(2, 3), None],
             {'b': True, 'a': 'text', 'z': 0.1 + 0.2, 'c': 1e-300 + 3j, 'i': 2 ** 70},
             np.zeros((0, 3), dtype=complex), np.array(3 + 4j))
    store = ShardStore(tmp_path)
    store.put('ab' + '0' * 62, value)
    found, back = store.get('ab' + '0' * 62)
    assert found
    assert type(back) is tuple and type(back[3]) is list and back[3][1] is None
    for a, b in [(value[0], back[0]), (value[3][0], back[3][0]), (value[5], back[5]),
                 (value[6], back[6])]:
        assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
    assert type(back[1]) is np.float64 and back[1] == value[1]
    assert type(back[2]) is np.complex128 and back[2] == value[2]
    assert back[4] == value[4] and list(back[4]) == list(value[4])   # values and key order
    assert type(back[4]['i']) is int


def test_keys_name_function_job_and_code(tmp_path):
    s = QuadratureSettings()
    base = job_key(_square, (TRACK, 1.5, s, np.arange(3.0)))
    assert base == job_key(_square, (TrackParams.reference(), 1.5, QuadratureSettings(),
                                     np.arange(3.0)))
    others = [job_key(_odd, (TRACK, 1.5, s, np.arange(3.0))),
              job_key(_square, (TRACK, np.nextafter(1.5, 2.0), s, np.arange(3.0))),
              job_key(_square, (TRACK.replace(k2=TRACK.k2 * (1 + 1e-15)), 1.5, s,
                                np.arange(3.0))),
              job_key(_square, (TRACK, 1.5, QuadratureSettings(rtol=1e-7), np.arange(3.0))),
              job_key(_square, (TRACK, 1.5, s, np.arange(3.0, dtype=np.float32))),
              job_key(_square, [TRACK, 1.5, s, np.arange(3.0)])]
    assert len({base, *others}) == len(others) + 1
    assert len(code_digest()) == 64
    # another process (another hash seed, fresh imports) names the job the same
    code = ('import numpy as np\nfrom fst_ros.compute import job_key\n'
            'from fst_ros.track.params import TrackParams\n'
            'from fst_ros.track.periodic_fourier import QuadratureSettings\n'
            'from fst_ros.track.sweep import _one\n'
            'print(job_key(_one, (TrackParams.reference(), 1.5, QuadratureSettings(), '
            'np.arange(3.0))))')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True, env={**os.environ, 'PYTHONHASHSEED': '7'})
    assert out.stdout.strip() == job_key(_one, (TRACK, 1.5, s, np.arange(3.0)))


def test_what_cannot_be_described_is_refused(tmp_path):
    with pytest.raises(ShardError, match='object'):
        job_key(_odd, np.array([object()]))
    with pytest.raises(ShardError, match='set'):
        job_key(_odd, {1, 2})
    with pytest.raises(ShardError, match='keys must be str'):
        job_key(_odd, {1: 2})
    with pytest.raises(ShardError, match='cannot store'):
        ShardStore(tmp_path).put('cd' + '0' * 62, object())


def test_corrupt_or_foreign_shards_are_recomputed(tmp_path):
    store = ShardStore(tmp_path)
    jobs = [(i, [0.5 * i, 1.0]) for i in range(4)]
    first = run_jobs(_square, jobs, backend=SerialBackend(), store=store)
    keys = [job_key(_square, j) for j in jobs]
    raw = store.path(keys[0]).read_bytes()
    store.path(keys[0]).write_bytes(raw[: len(raw) // 2])            # truncated
    store.path(keys[1]).write_bytes(store.path(keys[2]).read_bytes())  # another job's shard
    with using(SerialBackend(), store=store) as ctx:
        again = run_jobs(_square, jobs)
    assert ctx.stats.corrupt == 2 and ctx.stats.computed == 2 and ctx.stats.from_shards == 2
    for a, b in zip(first, again):
        assert a['x2'].tobytes() == b['x2'].tobytes() and a['n'] == b['n']
    assert store.get(keys[0])[0] and store.get(keys[1])[1]['n'] == 1


def test_a_write_that_fails_leaves_no_shard(tmp_path, monkeypatch):
    store = ShardStore(tmp_path)

    def broken(f, **arrays):
        f.write(b'PK partial')
        raise KeyboardInterrupt
    monkeypatch.setattr(sh.np, 'savez', broken)
    with pytest.raises(KeyboardInterrupt):
        store.put('ef' + '0' * 62, (1.0,))
    assert store.count() == 0 and not list(tmp_path.rglob('*.npz')) and \
        not list(tmp_path.rglob('.tmp-*'))


#: a writer that stops in the middle of a shard's bytes (killed there by the test)
_STALLED_WRITER = """
import sys, time
import numpy as np
from fst_ros.compute import shards

def stalled(f, **arrays):
    f.write(b'PK\\x03\\x04' + bytes(4096))
    f.flush()
    print('writing', flush=True)
    time.sleep(120)
shards.np.savez = stalled
shards.ShardStore(sys.argv[1]).put(sys.argv[2], (np.arange(1000.0),))
"""


def _stalled_writer(root, key):
    """A process writing the shard ``key`` into ``root``, stopped mid-write."""
    proc = subprocess.Popen([sys.executable, '-c', _STALLED_WRITER, str(root), key],
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == 'writing'
    return proc


def test_a_writer_killed_mid_write_leaves_no_shard_and_its_temporary_is_removed(tmp_path):
    """SIGKILL leaves the writer's temporary file (no handler runs): it is not a shard (not
    counted, not read) and the next build removes it; a live writer's temporary is kept."""
    store = ShardStore(tmp_path)
    jobs = [(i, [float(i)]) for i in range(3)]
    keys = [job_key(_square, j) for j in jobs]
    store.put(keys[0], _square(jobs[0]))
    killed = _stalled_writer(tmp_path, keys[1])
    killed.kill()
    killed.wait()
    killed.stdout.close()
    temporaries = [p for p in tmp_path.rglob('*') if p.is_file() and
                   p != store.path(keys[0])]
    assert len(temporaries) == 1                      # what the killed writer left
    assert store.count() == 1 and keys[1] not in store and store.get(keys[1]) == (False, None)
    live = _stalled_writer(tmp_path, keys[2])
    try:
        with using(SerialBackend(), store=store) as ctx:
            run_jobs(_square, jobs[:2])
        assert ctx.stats.from_shards == 1 and ctx.stats.computed == 1 and ctx.stats.corrupt == 0
        assert not temporaries[0].exists()           # removed: its writer is gone
        left = {p for p in tmp_path.rglob('*') if p.is_file()} - {store.path(k) for k in keys}
        assert len(left) == 1                         # the live writer's, kept
        assert store.count() == 2
    finally:
        live.send_signal(signal.SIGKILL)
        live.wait()
        live.stdout.close()


def test_a_temporary_of_another_host_is_removed_only_when_stale(tmp_path):
    """Its writer's pid means nothing here (a store shared over a network file system): kept
    until it is older than any write takes."""
    store = ShardStore(tmp_path)
    (tmp_path / 'ab').mkdir()
    other = tmp_path / 'ab' / '.tmp-1-000000000000-x1y2z3.npz'
    other.write_bytes(b'PK')
    assert store.clean() == 0 and other.exists() and store.count() == 0
    assert store.clean(now=time.time() + sh.STALE_TEMPORARY_SECONDS + 60) == 1
    assert not other.exists()


def test_resumed_and_shared_jobs_are_read_not_computed(tmp_path):
    store = ShardStore(tmp_path)
    jobs = [(i, [float(i)]) for i in range(10)]
    with using(SerialBackend(), store=store) as ctx:
        run_jobs(_square, jobs[:6])                       # a build killed after six jobs
        ticks = []
        run_jobs(_square, jobs, progress=ticks.append)    # ... restarted
        run_jobs(_square, jobs[3:] + [(10, [10.0])])      # another build sharing 7 jobs
    assert ctx.stats.jobs == 6 + 10 + 8 and ctx.stats.computed == 6 + 4 + 1
    assert ctx.stats.from_shards == 6 + 7 and store.count() == 11
    assert ticks == [6, 7, 8, 9, 10]                      # the read ones count as done
