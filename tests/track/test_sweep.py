"""receptance_sweep: parallel workers that are safe to start from a multi-threaded process."""
import _thread
import multiprocessing
import os
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from fst_ros.compute import backends
from fst_ros.track import sweep
from fst_ros.track.params import TrackParams

SPEEDS = np.array([0.0, 5.0, 10.0, 20.0])        # m/s
S = 3


@pytest.fixture
def asked(monkeypatch):
    """Start methods that receptance_sweep asks multiprocessing for."""
    methods = []
    real = multiprocessing.get_context

    def get_context(method=None):
        methods.append(method)
        return real(method)

    monkeypatch.setattr(backends.multiprocessing, 'get_context', get_context)
    return methods


def _os_threads():
    return len(os.listdir('/proc/self/task'))


def test_never_forks_while_a_native_thread_runs(asked, monkeypatch):
    """A thread that ``threading`` does not see (as DDS or BLAS threads) must not be forked."""
    # as in a node's process: no other Python thread (other tests may leave e.g. tqdm's)
    monkeypatch.setattr(threading, 'active_count', lambda: 1)
    stop = threading.Event()
    started = threading.Event()

    def native():                    # _thread: not registered in threading.active_count()
        started.set()
        while not stop.is_set():
            time.sleep(0.01)

    _thread.start_new_thread(native, ())
    try:
        started.wait(5)
        assert _os_threads() >= 2
        track = TrackParams.reference()
        H, err, nodes, ok = sweep.receptance_sweep(track, SPEEDS, S, workers=2)
    finally:
        stop.set()
    assert asked and 'fork' not in asked and asked[-1] == 'forkserver'
    assert ok.all() and H.shape == (SPEEDS.size, 1, 2 * S + 1, 2 * S + 1)
    # the same numbers as in this process (each speed is an independent computation)
    H1, *_ = sweep.receptance_sweep(track, SPEEDS, S, workers=1)
    assert np.array_equal(H, H1)


def test_one_worker_runs_in_this_process(asked):
    progress = []
    sweep.receptance_sweep(TrackParams.reference(), SPEEDS[:2], S, workers=1,
                           progress=progress.append)
    assert asked == [] and progress == [1, 2]


def test_unguarded_script_fails_clearly_instead_of_hanging(tmp_path):
    """Workers import the main script: one without a __main__ guard gets an error, not a hang."""
    script = tmp_path / 'unguarded.py'
    script.write_text('from fst_ros.track.params import TrackParams\n'
                      'from fst_ros.track.sweep import receptance_sweep\n'
                      'receptance_sweep(TrackParams.reference(), [0.0, 5.0], 2, workers=2)\n')
    run = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                         timeout=120)
    assert run.returncode != 0
    last = [line for line in run.stderr.splitlines() if line.startswith('RuntimeError: a')]
    assert last and "if __name__ == '__main__'" in last[-1]
