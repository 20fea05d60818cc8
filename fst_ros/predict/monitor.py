"""Stamps, counters and rates of one input topic of the predictor (ROS-free).

The stamp rule, loss detection and the counters published on /diagnostics are documented in
``msg_docs/diagnostics.md``. Times are integer nanoseconds.
"""
from __future__ import annotations

import math
from collections import deque

NS = 1_000_000_000


ACCEPT, OLD, BAD, REANCHOR = 'accept', 'old', 'bad', 'reanchor'
MAX_FRAME_ECHO = 64             #: characters of a rejected frame_id echoed in /diagnostics
COUNTERS = ('messages', 'invalid', 'out_of_order', 'wrong_frame', 'bad_stamp', 'reanchored',
            'lost', 'gaps')


def _short(text, n=MAX_FRAME_ECHO):
    """text cut to n characters (with the full length said) for echoing in diagnostics."""
    return text if len(text) <= n else f'{text[:n]}... ({len(text)} characters)'


class InputMonitor:
    """Stamps, counters and rates of one input topic.

    **Stamp rule.** A stamp is judged against the previous accepted stamp and the receive
    clock (``recv``, the node's clock). In order and not ahead of the clock relation of the
    previous sample by more than ``tolerance_s``: accepted (a late sample, e.g. from a
    backlog, is fine). Older than the previous one by at most ``tolerance_s``: out of order
    (a reordering; used, counted). Otherwise -- a stamp far in the future, or far in the past --
    the sample is a *bad stamp*: counted, and kept from the stamp history, so one bad stamp
    never freezes an input. ``reanchor_after`` consecutive bad stamps that agree with each
    other (in order, one clock relation) mean the source's clock itself changed (a simulation
    reset, a restarted publisher, a far-future first sample): the monitor re-anchors on them.

    **Loss rule.** Accepted stamps give the source's sample interval (see
    :meth:`sample_interval`). A gap of k intervals (k >= 2) misses k - 1 samples: they are
    counted as *lost* (best-effort drops in DDS or in the node's input queue) when the gap is
    short (at most ``max_loss_run`` samples) or the sample after it arrived later after its
    stamp than the one before, by more than two intervals (it waited in a queue: the node was
    overloaded and the queue overflowed); a longer gap with no growth of the lateness is a
    *gap* of the source (a pause, which also shows as a stale input).

    Counters are kept as run totals (``totals``) and per diagnostics window (``window``).
    """

    def __init__(self, name, *, tolerance_s=0.5, reanchor_after=5, max_loss_run=10):
        self.name = name
        self.tolerance = int(tolerance_s * NS)
        self.reanchor_after = int(reanchor_after)
        self.max_loss_run = int(max_loss_run)
        self.totals = dict.fromkeys(COUNTERS, 0)
        self.window = dict.fromkeys(COUNTERS, 0)
        self.window_start = None
        self.last_recv = None
        self.last_wrong_frame = ''
        self.reset()

    def reset(self):
        """Forget the stamp history (after a clock jump); counters stay."""
        self.last_stamp = None       # latest accepted stamp (ns)
        self.last_accept_recv = None  # its receive time (ns)
        self.pending = []            # consecutive agreeing bad stamps: [(stamp, recv, value)]
        self.anchored = []
        self.intervals = deque(maxlen=128)  # recent accepted stamp intervals (ns)
        self._nominal, self._since_estimate = None, 0

    # -- counters --------------------------------------------------------------------------
    def count(self, key, n=1):
        """Add n to counter key (total and window)."""
        self.totals[key] += n
        self.window[key] += n

    def wrong_frame_seen(self, frame):
        """Count a message in a wrong frame (the frame is echoed, shortened)."""
        self.count('wrong_frame')
        self.last_wrong_frame = _short(frame)

    # -- stamps ----------------------------------------------------------------------------
    def accept(self, stamp, recv, value=None):
        """Judge a message's stamp (ns) received at recv (ns): ACCEPT, OLD, BAD or REANCHOR.

        After REANCHOR, ``anchored`` holds the (stamp, value) of the samples re-anchored on
        (the agreeing bad stamps and this one), oldest first.
        """
        self.count('messages')
        self.last_recv = recv
        if self.window_start is None:
            self.window_start = recv
        if self.last_stamp is None:
            return self._anchor(stamp, recv, ACCEPT)
        offset = stamp - recv
        if stamp >= self.last_stamp:       # not far ahead of the previous clock relation?
            if offset - (self.last_stamp - self.last_accept_recv) <= self.tolerance:
                self._in_order(stamp, recv)
                return ACCEPT
        elif self.last_stamp - stamp <= self.tolerance:
            self.count('out_of_order')
            for counts in (self.totals, self.window):   # it was counted missing: it came late
                if counts['lost'] > 0:
                    counts['lost'] -= 1
            return OLD
        # far ahead of the receive clock, or far behind the previous stamp
        if self.pending and (stamp < self.pending[-1][0] or
                             abs(offset - (self.pending[-1][0] - self.pending[-1][1])) >
                             self.tolerance):
            self.pending = []
        self.pending.append((stamp, recv, value))
        if len(self.pending) >= self.reanchor_after:
            anchored = [(st, val) for st, _, val in self.pending]
            self.count('reanchored')
            self._anchor(stamp, recv, REANCHOR)
            self.anchored = anchored
            return REANCHOR
        self.count('bad_stamp')
        return BAD

    def _anchor(self, stamp, recv, verdict):
        self.reset()
        self.last_stamp, self.last_accept_recv = stamp, recv
        return verdict

    def _in_order(self, stamp, recv):
        interval = stamp - self.last_stamp
        nominal = self.sample_interval()
        if nominal and interval >= 1.75 * nominal:
            missing = round(interval / nominal) - 1
            later = (recv - self.last_accept_recv) - interval    # growth of the lateness (ns)
            if missing <= self.max_loss_run or later > 2 * nominal:
                self.count('lost', missing)
            else:
                self.count('gaps')
        if interval > 0:
            self.intervals.append(interval)
            self._since_estimate += 1
        self.pending = []
        self.last_stamp, self.last_accept_recv = stamp, recv

    def sample_interval(self):
        """The source's sample interval (ns): the 20th percentile of the last 128 stamp
        intervals (robust to jitter and to up to 80 % of them spanning lost samples), or None
        before 8 intervals were seen."""
        if len(self.intervals) < 8:
            return None
        if self._nominal is None or self._since_estimate >= 16:   # not on every sample
            self._nominal = sorted(self.intervals)[len(self.intervals) // 5]
            self._since_estimate = 0
        return self._nominal

    # -- rates -----------------------------------------------------------------------------
    def rate(self, now):
        """Messages per second over the current window (Hz)."""
        if self.window_start is None or now <= self.window_start:
            return 0.0
        return self.window['messages'] * NS / (now - self.window_start)

    def stamp_rate(self):
        """Samples per second the source stamps (Hz; 0 before it is known)."""
        nominal = self.sample_interval()
        return NS / nominal if nominal else 0.0

    def age(self, now):
        """Seconds since the last message (inf if none)."""
        return math.inf if self.last_recv is None else (now - self.last_recv) / NS

    def new_window(self, now):
        """Start a new counter and rate window at now (ns)."""
        self.window = dict.fromkeys(COUNTERS, 0)
        self.window_start = now
