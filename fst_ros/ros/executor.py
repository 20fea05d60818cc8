"""The predictor's executor: single-threaded for everything but the lifecycle transitions."""
from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor, wait

from rclpy.executors import (ConditionReachedException, ShutdownException,
                             SingleThreadedExecutor, TimeoutException)


class TransitionsInAThreadExecutor(SingleThreadedExecutor):
    """Runs every callback in the spinning thread, as ``SingleThreadedExecutor`` does, except
    those of one callback group (the node's lifecycle transitions), which run in one worker
    thread.

    Why not ``MultiThreadedExecutor``: it skips a ready callback whose mutually exclusive
    group is busy and finds it again at the next wait, behind newer messages of the topics
    before it, so the order in which the speed and position inputs are handled would change
    with the load; here it stays the single-threaded executor's. The transitions still run
    aside, so a configure that builds a table for minutes leaves the parameter services, the
    timers and /diagnostics answering. Use :meth:`spin_once` in a loop (``spin()`` is the
    base class's and would run everything inline).
    """

    def __init__(self, transitions_group, *, context=None):
        super().__init__(context=context)
        self._group = transitions_group
        self._worker = ThreadPoolExecutor(max_workers=1, thread_name_prefix='transitions')
        self._pending = []

    def spin_once(self, timeout_sec=None):
        """Wait up to ``timeout_sec`` (s) for one ready callback and run it (inline, or in the
        worker for the transitions group); re-raises an exception of a finished one."""
        try:
            handler, entity, _node = self.wait_for_ready_callbacks(timeout_sec=timeout_sec)
        except (ShutdownException, TimeoutException, ConditionReachedException):
            return
        if getattr(entity, 'callback_group', None) is self._group:
            self._pending.append(self._worker.submit(handler))
        else:
            handler()
            if handler.exception() is not None:
                raise handler.exception()
        for done in [f for f in self._pending if f.done()]:
            self._pending.remove(done)
            done.result()

    def shutdown(self, timeout_sec=None):
        """Shut down as the base class does, after waiting up to ``timeout_sec`` (s) for a
        transition still running in the worker (a start-up build stops at its next progress
        report once the node's ``stop`` is set), so the node is not destroyed under it."""
        wait(self._pending, timeout=timeout_sec)
        result = super().shutdown(timeout_sec)
        self._worker.shutdown(wait=False, cancel_futures=True)
        return result
