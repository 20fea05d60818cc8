"""No pool worker outlives the process that started the pool: a lifeline from each worker to it.

Why. When the process that owns a :class:`~fst_ros.compute.backends.PoolBackend` (a CLI, a
node) dies without shutting the pool down -- SIGKILL or SIGTERM of its pid alone, the OOM
killer, a supervisor -- nothing tells the pool's processes, and they never exit: each worker
holds the write end of the forkserver's "alive" pipe and both ends of the pool's call and
result pipes (multiprocessing pickles both ends of a queue into every worker), so no pipe ever
reaches EOF. Measured (``/proc``): the workers finish the task they were computing, then block
for good writing its result into a pipe nobody reads or waiting for the call queue's lock; the
forkserver waits on its alive pipe and the resource tracker on its pipe, both held open by the
workers. Four processes left per killed build, holding memory (and, had they been started with
more queued work, computing for nobody). Killing the process group takes them all (they share
it), but a kill of the pid alone is the common case.

How. The owner passes its identity (pid and start time, :func:`owner`) to each worker's
initializer, which calls :func:`watch`: it opens a pidfd on the owner (``os.pidfd_open``,
Linux >= 5.3), then checks that the pid still names the owner (its start time in
``/proc/<pid>/stat``), which closes the race of an owner that died before the worker got
there (a pid reused since is not the owner; an owner already gone or a zombie: the worker dies
at once). A daemon thread then waits in ``poll()`` for the pidfd to become readable -- the
kernel makes it so when the owner exits, by whatever signal -- and SIGKILLs its own process
(no cleanup: its current task's result has nobody to go to). Once the workers are gone, the
resource tracker sees EOF on its pipe and exits (after unlinking what the dead processes
leaked), and the forkserver sees EOF on its alive pipe and exits. Measured on a loaded 2-core
machine, after a SIGKILL of the CLI's pid mid-build: the workers gone 25-60 ms later, the
tracker 70-110 ms, the forkserver (finalising an interpreter with numpy and scipy loaded)
320-370 ms (``tests/compute/test_faults.py`` allows 15 s). Without pidfds (an older kernel,
not Linux) the thread checks the owner's identity every :data:`POLL_SECONDS` instead.

Why not ``PR_SET_PDEATHSIG``: it is tied to the *thread* that forked the child, not to its
process (prctl(2)). The forkserver is one per process, started by whichever thread first
submits a task (a build thread of a ROS node) and shared by every later pool: with a death
signal it would die with that thread and break the builds still running; and a worker's
parent is the forkserver, not the owner, so a death signal there only fires once the
forkserver is gone, which is what has to be brought about. The forkserver itself stays
CPython's, single-threaded (:mod:`fst_ros.track.sweep`); the lifeline lives in the workers.

Limit: the thread needs the GIL to act; a worker running Python hands it over within
``sys.getswitchinterval()`` (5 ms), a C call holding it releases it when it returns.
"""
from __future__ import annotations

import os
import select
import signal
import threading
import time

#: seconds between two checks of the owner where there are no pidfds
POLL_SECONDS = 0.5
_PROC = os.path.isdir('/proc/self')


def _identity(pid):
    """(pid, start time in clock ticks after boot) of the running process ``pid`` (start time
    None without /proc); ProcessLookupError if it does not run (gone or a zombie)."""
    if not _PROC:                                       # pragma: no cover - not Linux
        os.kill(pid, 0)
        return pid, None
    try:
        with open(f'/proc/{pid}/stat', 'rb') as f:
            stat = f.read()
    except FileNotFoundError:
        raise ProcessLookupError(pid) from None
    fields = stat[stat.rindex(b')') + 2:].split()      # after the command, which may hold ')'
    if fields[0] in (b'Z', b'X'):                       # exited, not yet reaped
        raise ProcessLookupError(pid)
    return pid, int(fields[19])                         # field 22 of proc(5): starttime


def owner():
    """The identity of this process, for :func:`watch` in the processes it starts."""
    return _identity(os.getpid())


def _is_running(identity):
    try:
        return _identity(identity[0]) == tuple(identity)
    except ProcessLookupError:
        return False
    except PermissionError:                             # pragma: no cover - cannot be told
        return True


def _die():
    os.kill(os.getpid(), signal.SIGKILL)


def _wait_and_die(pidfd, identity):
    if pidfd is not None:
        p = select.poll()
        p.register(pidfd, select.POLLIN)
        while not p.poll():                             # readable: the owner has exited
            pass
    else:                                               # pragma: no cover - no pidfds
        while _is_running(identity):
            time.sleep(POLL_SECONDS)
    _die()


def watch(identity):
    """Kill this process (SIGKILL) when the process ``identity`` (:func:`owner` there) exits,
    or now if it is gone already (module docstring). Returns the watching thread (None in the
    owner itself)."""
    pid = identity[0]
    if pid == os.getpid():
        return None
    pidfd = None
    try:
        pidfd = os.pidfd_open(pid)
    except ProcessLookupError:
        _die()
    except (AttributeError, OSError):                   # pragma: no cover - no pidfds: poll
        pidfd = None
    if not _is_running(identity):                       # died, or the pid names another now
        _die()
    thread = threading.Thread(target=_wait_and_die, args=(pidfd, tuple(identity)),
                              name='fst_ros-lifeline', daemon=True)
    thread.start()
    return thread
