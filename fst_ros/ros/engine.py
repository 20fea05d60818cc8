"""The predictor's logic, free of rclpy: input checks, track layout, online solve, diagnostics.

Both the live node (:mod:`fst_ros.ros.predictor`) and the offline replay
(:mod:`fst_ros.ros.replay`) feed the same :class:`PredictorEngine` with the same values, so
they produce the same outputs. Times are integer nanoseconds: ``stamp`` is the message's
header stamp, ``recv`` the receive time on the node's clock (sim time under use_sim_time,
the bag's log time in replay).
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fst_ros.paramset import ParameterError, read_yaml
from fst_ros.ros import cdr
from fst_ros.vehicle.online import Flags, OnlineSolver, SolverConfig

OK, WARN, ERROR, STALE = 0, 1, 2, 3
NS = 1_000_000_000


# ---------------------------------------------------------------------------------------------
# track layout


@dataclass(frozen=True)
class Section:
    """A floating-slab section [start_m, end_m) of chainage with one slab joint at joint_m."""

    name: str
    start_m: float
    end_m: float
    joint_m: float


@dataclass(frozen=True)
class TrackLayout:
    """Floating-slab sections along the line; ``None`` sections = floating slab everywhere."""

    sections: tuple | None
    default_joint_m: float = 0.0

    def locate(self, chainage):
        """The section containing chainage (m), or None outside every section."""
        if self.sections is None:
            return Section('everywhere', -math.inf, math.inf, self.default_joint_m)
        for sec in self.sections:
            if sec.start_m <= chainage < sec.end_m:
                return sec
        return None

    @classmethod
    def everywhere(cls, joint_m=0.0):
        """Floating slab along the whole line, one joint at joint_m (m)."""
        return cls(None, float(joint_m))

    @classmethod
    def from_yaml(cls, path):
        """Load ``sections: [{name, start_m, end_m, joint_m (default start_m)}, ...]``."""
        path = Path(path)
        doc = read_yaml(path, 'track layout')
        if not isinstance(doc, dict) or not isinstance(doc.get('sections'), list):
            raise ParameterError(f'{path}: expected a top-level "sections:" list')
        out = []
        for i, item in enumerate(doc['sections']):
            try:
                start, end = float(item['start_m']), float(item['end_m'])
                joint = float(item.get('joint_m', start))
                name = str(item.get('name', f'section {i}'))
            except (KeyError, TypeError, ValueError) as exc:
                raise ParameterError(f'{path}: section {i}: needs numeric start_m and end_m '
                                     f'({exc})') from None
            if not (math.isfinite(start) and math.isfinite(end) and end > start and
                    math.isfinite(joint)):
                raise ParameterError(f'{path}: section {i} ({name}): need finite '
                                     f'start_m < end_m, got {start}, {end}')
            out.append(Section(name, start, end, joint))
        out.sort(key=lambda s: s.start_m)
        for a, b in zip(out, out[1:]):
            if b.start_m < a.end_m:
                raise ParameterError(f'{path}: sections {a.name!r} and {b.name!r} overlap')
        return cls(tuple(out))


# ---------------------------------------------------------------------------------------------
# input monitoring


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


@dataclass
class Output:
    """One prediction, in the units and sign conventions of the core (N, m, downward +)."""

    stamp: int                   #: header stamp of the position sample (ns)
    chainage: float              #: m
    speed: float                 #: signed speed used, m/s
    force: float                 #: contact force, N, compressive positive
    rail_displacement: float     #: m, downward positive (NaN outside floating slab)
    phase: float                 #: slab phase, m (NaN outside floating slab)
    flags: int                   #: online solver Flags
    section: str                 #: floating-slab section name, '' outside
    quasi_steady_error: float = 0.0   #: estimated error of the steady-state assumption, x W


@dataclass
class EngineConfig:
    """Settings of the engine (SI units)."""

    track_frame: str = 'track'
    stale_timeout_s: float = 0.5
    max_position_jump_m: float = 5.0
    backwards_tolerance_m: float = 0.5
    max_abs_chainage_m: float = 1e9      #: |chainage| beyond this is an invalid sample
    reanchor_after: int = 5              #: agreeing bad stamps that re-anchor an input
    loss_warn_fraction: float = 0.01     #: suspected loss (per window) that sets WARN
    layout: TrackLayout = field(default_factory=TrackLayout.everywhere)
    solver: SolverConfig = field(default_factory=SolverConfig)


def engine_config(params):
    """EngineConfig from the node's parameter values (dict name -> value, see parameters.py)."""
    layout = (TrackLayout.from_yaml(params['layout_file']) if params['layout_file']
              else TrackLayout.everywhere(params['joint_chainage_m']))
    return EngineConfig(
        track_frame=params['track_frame'], stale_timeout_s=params['stale_timeout_s'],
        max_position_jump_m=params['max_position_jump_m'], layout=layout,
        solver=SolverConfig(speed_tol=params['speed_tol_mps'],
                            quasi_steady_tol=params['quasi_steady_tol'] or math.inf))


class PredictorEngine:
    """Turns speed and position samples into predictions; keeps the diagnostics."""

    def __init__(self, table, config=None, table_path=''):
        self.table = table
        self.table_path = str(table_path)
        self.config = config or EngineConfig()
        self.solver = OnlineSolver(table, self.config.solver)
        self.weight = table.vehicle.weight
        monitor = dict(tolerance_s=self.config.stale_timeout_s,
                       reanchor_after=self.config.reanchor_after)
        self.speed_in = InputMonitor('speed', **monitor)
        self.position_in = InputMonitor('position', **monitor)
        # recent valid speeds (stamp, m/s) in stamp order: each position uses the latest one
        # sampled at or before it, whatever order the two topics arrived in
        self.speeds = deque(maxlen=64)
        self.last_position = None    # (stamp, chainage) of the latest valid position
        self.last_recv = None        # latest receive time (ns): a jump back resets the inputs
        self.latencies = deque(maxlen=2000)
        self.totals = dict(outputs=0, no_speed=0, stale_speed=0, jumps=0, backwards=0,
                           clamped=0, loss_of_contact=0, reversed=0, off_slab=0,
                           not_quasi_steady=0, absurd=0, clock_resets=0)
        self.window = dict.fromkeys(self.totals, 0)
        self.last_output = None
        self.last_clock_jump_s = 0.0

    # -- inputs ---------------------------------------------------------------------------
    def _frame_ok(self, monitor, stamp, frame, recv):
        """True for the track frame (or none); a message in another frame is counted (its stamp
        still joins the sequence, so it is not mistaken for a lost sample)."""
        if frame in ('', self.config.track_frame):
            return True
        monitor.accept(stamp, recv)
        monitor.wrong_frame_seen(frame)
        return False

    def _count(self, key):
        self.totals[key] += 1
        self.window[key] += 1

    def feed(self, kind, data, recv):
        """Decode a serialized input of ``kind`` ('speed', 'position' or 'odometry') and process
        it; returns an Output or None. Undecodable bytes are counted as invalid input."""
        self._check_clock(recv)
        try:
            if kind == 'speed':
                return self.on_speed(*cdr.read_twist_stamped(data), recv)
            if kind == 'position':
                return self.on_position(*cdr.read_point_stamped(data), recv)
            return self.on_odometry(*cdr.read_odometry(data), recv)
        except cdr.CdrError:
            mon = self.speed_in if kind == 'speed' else self.position_in
            mon.count('messages')
            mon.count('invalid')
            return None

    def _check_clock(self, recv):
        """Reset the inputs when the receive clock went back by more than the stale timeout
        (a simulation restart under use_sim_time, or a replayed bag starting over)."""
        last = self.last_recv
        self.last_recv = recv if last is None else max(last, recv)
        if last is not None and last - recv > self.config.stale_timeout_s * NS:
            self.clock_jumped((recv - last) / NS)
            self.last_recv = recv

    def clock_jumped(self, delta_s):
        """The node's clock jumped by delta_s (s, negative = back): forget every stamp, speed
        and position seen before (counters stay), and report it in /diagnostics."""
        for mon in (self.speed_in, self.position_in):
            mon.reset()
            mon.last_recv = None
        self.speeds.clear()
        self.last_position = None
        self.last_recv = None
        self.solver.reset_motion()
        self.last_clock_jump_s = float(delta_s)
        self._count('clock_resets')

    def on_speed(self, stamp, frame, value, recv):
        """A speed sample (m/s along increasing chainage). Returns None (no output)."""
        mon = self.speed_in
        if not self._frame_ok(mon, stamp, frame, recv):
            return None
        verdict = mon.accept(stamp, recv, value)
        if not math.isfinite(value):
            mon.count('invalid')
            return None
        if abs(value) > self.config.solver.absurd_speed:
            self._count('absurd')
            mon.count('invalid')
            return None
        if verdict == ACCEPT:
            self.speeds.append((stamp, float(value)))
        elif verdict == OLD:                     # a reordered sample: put it in its place
            k = len(self.speeds)
            while k and self.speeds[k - 1][0] > stamp:
                k -= 1
            if k and len(self.speeds) == self.speeds.maxlen:
                self.speeds.popleft()                # full: the oldest one makes room
                k -= 1
            if k or len(self.speeds) < self.speeds.maxlen:
                self.speeds.insert(k, (stamp, float(value)))
        elif verdict == REANCHOR:               # the source's clock changed: its new samples
            self.speeds.clear()
            self.speeds.extend((st, float(v)) for st, v in mon.anchored
                               if math.isfinite(v) and abs(v) <= self.config.solver.absurd_speed)
        return None                              # BAD: kept out of the stamp history

    def on_position(self, stamp, frame, chainage, recv):
        """A chainage sample (m); returns an :class:`Output` or None (see diagnostics)."""
        mon = self.position_in
        if not self._frame_ok(mon, stamp, frame, recv):
            return None
        verdict = mon.accept(stamp, recv)
        if not (math.isfinite(chainage) and abs(chainage) <= self.config.max_abs_chainage_m):
            mon.count('invalid')
            return None
        if not self.speeds:
            self._count('no_speed')
            return None
        if verdict == BAD:              # the stamp says nothing: the latest speed, no checks
            speed = self.speeds[-1][1]
            return self._predict(stamp, chainage, speed, False)
        speed_stamp, speed = self.speed_at(stamp)
        if abs(stamp - speed_stamp) > self.config.stale_timeout_s * NS:
            self._count('stale_speed')
        in_order = verdict != OLD
        if verdict == REANCHOR:
            self.last_position = None
            self.solver.reset_motion()
        if in_order:
            self._check_motion(stamp, chainage, speed)
            self.last_position = (stamp, chainage)
        return self._predict(stamp, chainage, speed, in_order)

    def speed_at(self, stamp):
        """(stamp, speed m/s) of the latest valid speed sampled at or before ``stamp`` (ns);
        the oldest one kept if all are newer."""
        for sample in reversed(self.speeds):
            if sample[0] <= stamp:
                return sample
        return self.speeds[0]

    def on_odometry(self, stamp, frame, chainage, speed, recv):
        """A combined sample (chainage m, speed m/s); returns an Output or None."""
        self.on_speed(stamp, frame, speed, recv)
        if frame not in ('', self.config.track_frame):
            return self.on_position(stamp, frame, chainage, recv)   # counted as wrong frame
        if not (math.isfinite(speed) and abs(speed) <= self.config.solver.absurd_speed):
            self.position_in.accept(stamp, recv)
            self.position_in.count('invalid')      # the sample is unusable as a whole
            return None
        return self.on_position(stamp, frame, chainage, recv)

    def _check_motion(self, stamp, chainage, speed):
        if self.last_position is None:
            return
        t0, x0 = self.last_position
        dt = (stamp - t0) / NS
        dx = chainage - x0
        if abs(dx - speed * dt) > self.config.max_position_jump_m:
            self._count('jumps')
        elif speed * dx < 0.0 and abs(dx) > self.config.backwards_tolerance_m:
            self._count('backwards')

    def _predict(self, stamp, chainage, speed, in_order):
        section = self.config.layout.locate(chainage)
        t = stamp / NS if in_order else None
        if section is None:
            self._count('off_slab')
            out = Output(stamp, chainage, speed, self.weight, math.nan, math.nan,
                         int(Flags.OK), '')
        else:
            pred = self.solver.update(speed, chainage - section.joint_m, t)
            flags = pred.flags
            for flag, key in ((Flags.SPEED_CLAMPED, 'clamped'),
                              (Flags.LOSS_OF_CONTACT, 'loss_of_contact'),
                              (Flags.REVERSED, 'reversed'),
                              (Flags.NOT_QUASI_STEADY, 'not_quasi_steady')):
                if flags & flag:
                    self._count(key)
            out = Output(stamp, chainage, speed, pred.force, pred.rail_displacement,
                         pred.phase, int(flags), section.name, pred.quasi_steady_error)
        self._count('outputs')
        self.last_output = out
        return out

    # -- diagnostics ----------------------------------------------------------------------
    def record_latency(self, seconds):
        """Store one processing latency (s) for the performance status."""
        self.latencies.append(seconds)

    def diagnostics(self, now):
        """Statuses (name, level, message, [(key, value), ...]) for /diagnostics at now (ns)."""
        statuses = [self._input_status(now), self._prediction_status(),
                    self._table_status(), self._performance_status()]
        self.speed_in.new_window(now)
        self.position_in.new_window(now)
        self.window = dict.fromkeys(self.totals, 0)
        return statuses

    def _input_status(self, now):
        """Level from this window's counts (one glitch warns once, then the status recovers);
        the values carry the run totals."""
        sp, po = self.speed_in, self.position_in
        problems, level = [], OK
        for mon in (sp, po):
            w = mon.window
            if mon.totals['messages'] == 0:
                problems.append(f'no {mon.name} received yet')
                level = max(level, WARN)
            elif mon.age(now) > self.config.stale_timeout_s:
                problems.append(f'{mon.name} stale ({mon.age(now):.2f} s)')
                level = max(level, STALE)
            for key, text in (
                    ('wrong_frame', f'{mon.name} message(s) in frame {mon.last_wrong_frame!r} '
                                    f'(expected {self.config.track_frame!r}) rejected'),
                    ('invalid', f'invalid {mon.name} message(s) (NaN/inf/absurd value, bad '
                                f'stamp field or undecodable)'),
                    ('out_of_order', f'out-of-order {mon.name} stamp(s)'),
                    ('bad_stamp', f'{mon.name} stamp(s) far from the node clock or behind the '
                                  f'previous ones, not used for timing'),
                    ('reanchored', f'{mon.name} stamp re-anchoring(s): the source clock '
                                   f'jumped'),
                    ('gaps', f'gap(s) in the {mon.name} samples')):
                if w[key]:
                    problems.append(f'{w[key]} {text}')
                    level = max(level, WARN)
            lost = w['lost'] / max(1, w['lost'] + w['messages'])
            if w['lost'] and lost >= self.config.loss_warn_fraction:
                problems.append(f'{w["lost"]} {mon.name} sample(s) missing from the stamp '
                                f'sequence ({100 * lost:.1f} %): suspected loss in transport or '
                                f'in the best-effort input queue; input_reliability:=reliable '
                                f'loses none')
                level = max(level, WARN)
        for key, text in (('jumps', 'position jump(s)'), ('backwards', 'backward step(s)'),
                          ('stale_speed', 'prediction(s) with a stale speed'),
                          ('no_speed', 'position(s) before any speed')):
            if self.window[key]:
                problems.append(f'{self.window[key]} {text}')
                level = max(level, WARN)
        if self.window['clock_resets']:
            problems.append(f'the node clock jumped by {self.last_clock_jump_s:.3f} s: inputs '
                            f'reset')
            level = max(level, WARN)
        values = [('speed_rate_hz', f'{sp.rate(now):.2f}'),
                  ('position_rate_hz', f'{po.rate(now):.2f}'),
                  ('speed_stamp_rate_hz', f'{sp.stamp_rate():.2f}'),
                  ('position_stamp_rate_hz', f'{po.stamp_rate():.2f}'),
                  ('speed_age_s', f'{sp.age(now):.3f}'), ('position_age_s', f'{po.age(now):.3f}'),
                  ('speed_messages', str(sp.totals['messages'])),
                  ('position_messages', str(po.totals['messages']))]
        for key in ('invalid', 'out_of_order', 'wrong_frame', 'bad_stamp', 'reanchored',
                    'lost', 'gaps'):
            values += [(f'{key}_speed', str(sp.totals[key])),
                       (f'{key}_position', str(po.totals[key]))]
        values += [('position_jumps', str(self.totals['jumps'])),
                   ('backward_steps', str(self.totals['backwards'])),
                   ('stale_speed_predictions', str(self.totals['stale_speed'])),
                   ('clock_resets', str(self.totals['clock_resets']))]
        return ('fst_ros predictor: inputs', level, '; '.join(problems) or 'inputs OK', values)

    def _prediction_status(self):
        out, w = self.last_output, self.window
        level, notes = OK, []
        if w['loss_of_contact']:
            level = ERROR
            notes.append('predicted loss of contact (force <= 0 on this slab): the linear '
                         'contact model is invalid there')
        if w['clamped']:
            level = max(level, WARN)
            notes.append(f'speed beyond the table ({self.table.max_speed * 3.6:.1f} km/h): '
                         f'solved at the table maximum')
        if w['not_quasi_steady']:
            level = max(level, WARN)
            notes.append('accelerating or braking too fast for the quasi-steady prediction '
                         f'(estimated error above {self.config.solver.quasi_steady_tol:g} W)')
        if w['off_slab']:
            notes.append('outside floating-slab sections: static wheel load published, no '
                         'rail displacement')
        if w['absurd']:
            level = max(level, ERROR)
            notes.append(f'{w["absurd"]} absurd speed(s) rejected')
        if w['reversed']:
            notes.append('travelling towards decreasing chainage (slab phase mirrored)')
        values = [('outputs', str(self.totals['outputs']))]
        if out is not None:
            values += [('speed_kmh', f'{out.speed * 3.6:.3f}'),
                       ('contact_force_N', f'{out.force:.1f}'),
                       ('dmf', f'{out.force / self.weight:.5f}'),
                       ('rail_displacement_mm', f'{out.rail_displacement * 1e3:.4f}'),
                       ('slab_phase_m', f'{out.phase:.3f}'),
                       ('quasi_steady_error_W', f'{out.quasi_steady_error:.2e}'),
                       ('section', out.section or 'none (not floating slab)')]
        values += [(k, str(self.totals[k])) for k in ('clamped', 'loss_of_contact',
                                                       'off_slab', 'not_quasi_steady',
                                                       'absurd')]
        return ('fst_ros predictor: prediction', level, '; '.join(notes) or 'prediction OK',
                values)

    def _table_status(self):
        if getattr(self, '_table_status_cache', None) is None:   # static: build it once
            self._table_status_cache = self._build_table_status()
        return self._table_status_cache

    def _build_table_status(self):
        t = self.table
        values = [('digest', t.digest()), ('path', self.table_path), ('S', str(t.S)),
                  ('speeds', str(t.speeds.size)),
                  ('max_speed_kmh', f'{t.max_speed * 3.6:.2f}'),
                  ('truncation_error_W', f'{t.truncation_errors.max():.2e}'),
                  ('interpolation_error_W', f'{t.interpolation_error:.2e}'),
                  ('track_digest', t.track.digest()), ('vehicle_digest', t.vehicle.digest())]
        return ('fst_ros predictor: table', OK, t.describe(), values)

    def _performance_status(self):
        st = self.solver.state
        if self.latencies:
            lat = np.array(self.latencies)
            med, p99 = f'{np.median(lat) * 1e6:.1f}', f'{np.percentile(lat, 99) * 1e6:.1f}'
        else:                                   # offline replay: nothing measured
            med = p99 = 'n/a'
        values = [('latency_median_us', med), ('latency_p99_us', p99),
                  ('solves', str(st.n_solves)), ('factorisations', str(st.n_factorisations))]
        return ('fst_ros predictor: performance', OK, 'solve latency', values)
