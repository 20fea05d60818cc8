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


@dataclass
class InputMonitor:
    """Counters and rates of one input topic (reset per diagnostics window where noted)."""

    name: str
    count: int = 0
    window_count: int = 0
    last_stamp: int | None = None
    last_recv: int | None = None
    window_start: int | None = None
    invalid: int = 0
    out_of_order: int = 0
    wrong_frame: int = 0
    last_wrong_frame: str = ''

    def accept(self, stamp, recv):
        """Record a message; returns False if its stamp is older than the previous one."""
        in_order = self.last_stamp is None or stamp >= self.last_stamp
        if not in_order:
            self.out_of_order += 1
        else:
            self.last_stamp = stamp
        self.count += 1
        self.window_count += 1
        self.last_recv = recv
        if self.window_start is None:
            self.window_start = recv
        return in_order

    def rate(self, now):
        """Messages per second over the current window (Hz)."""
        if self.window_start is None or now <= self.window_start:
            return 0.0
        return self.window_count * NS / (now - self.window_start)

    def age(self, now):
        """Seconds since the last message (inf if none)."""
        return math.inf if self.last_recv is None else (now - self.last_recv) / NS

    def new_window(self, now):
        """Start a new rate window at now (ns)."""
        self.window_count = 0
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
        self.speed_in = InputMonitor('speed')
        self.position_in = InputMonitor('position')
        # recent valid speeds (stamp, m/s) in stamp order: each position uses the latest one
        # sampled at or before it, whatever order the two topics arrived in
        self.speeds = deque(maxlen=64)
        self.last_position = None    # (stamp, chainage) of the latest valid position
        self.latencies = deque(maxlen=2000)
        self.totals = dict(outputs=0, no_speed=0, stale_speed=0, jumps=0, backwards=0,
                           clamped=0, loss_of_contact=0, reversed=0, off_slab=0,
                           not_quasi_steady=0, absurd=0)
        self.window = dict.fromkeys(self.totals, 0)
        self.last_output = None

    # -- inputs ---------------------------------------------------------------------------
    def _frame_ok(self, monitor, frame):
        if frame in ('', self.config.track_frame):
            return True
        monitor.wrong_frame += 1
        monitor.last_wrong_frame = frame
        return False

    def _count(self, key):
        self.totals[key] += 1
        self.window[key] += 1

    def feed(self, kind, data, recv):
        """Decode a serialized input of ``kind`` ('speed', 'position' or 'odometry') and process
        it; returns an Output or None. Undecodable bytes are counted as invalid input."""
        try:
            if kind == 'speed':
                return self.on_speed(*cdr.read_twist_stamped(data), recv)
            if kind == 'position':
                return self.on_position(*cdr.read_point_stamped(data), recv)
            return self.on_odometry(*cdr.read_odometry(data), recv)
        except cdr.CdrError:
            (self.speed_in if kind == 'speed' else self.position_in).invalid += 1
            return None

    def on_speed(self, stamp, frame, value, recv):
        """A speed sample (m/s along increasing chainage). Returns None (no output)."""
        mon = self.speed_in
        if not self._frame_ok(mon, frame):
            return None
        if not math.isfinite(value):
            mon.invalid += 1
            return None
        if abs(value) > self.config.solver.absurd_speed:
            self._count('absurd')
            mon.invalid += 1
            return None
        if mon.accept(stamp, recv):
            self.speeds.append((stamp, float(value)))
        return None

    def on_position(self, stamp, frame, chainage, recv):
        """A chainage sample (m); returns an :class:`Output` or None (see diagnostics)."""
        mon = self.position_in
        if not self._frame_ok(mon, frame):
            return None
        if not math.isfinite(chainage):
            mon.invalid += 1
            return None
        in_order = mon.accept(stamp, recv)
        if not self.speeds:
            self._count('no_speed')
            return None
        speed_stamp, speed = self.speed_at(stamp)
        if abs(stamp - speed_stamp) > self.config.stale_timeout_s * NS:
            self._count('stale_speed')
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
        if not (math.isfinite(speed) and abs(speed) <= self.config.solver.absurd_speed):
            self.position_in.invalid += 1       # the sample is unusable as a whole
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
        sp, po = self.speed_in, self.position_in
        problems, level = [], OK
        for mon in (sp, po):
            if mon.count == 0:
                problems.append(f'no {mon.name} received yet')
                level = max(level, WARN)
            elif mon.age(now) > self.config.stale_timeout_s:
                problems.append(f'{mon.name} stale ({mon.age(now):.2f} s)')
                level = max(level, STALE)
            if mon.wrong_frame:
                problems.append(f'{mon.wrong_frame} {mon.name} message(s) in frame '
                                f'{mon.last_wrong_frame!r} (expected {self.config.track_frame!r})'
                                f' rejected')
                level = max(level, WARN)
            if mon.invalid:
                problems.append(f'{mon.invalid} invalid {mon.name} value(s) (NaN/inf/absurd)')
                level = max(level, WARN)
            if mon.out_of_order:
                problems.append(f'{mon.out_of_order} out-of-order {mon.name} stamp(s)')
                level = max(level, WARN)
        for key, text in (('jumps', 'position jump(s)'), ('backwards', 'backward step(s)'),
                          ('stale_speed', 'prediction(s) with a stale speed'),
                          ('no_speed', 'position(s) before any speed')):
            if self.window[key]:
                problems.append(f'{self.window[key]} {text}')
                level = max(level, WARN)
        values = [('speed_rate_hz', f'{sp.rate(now):.2f}'),
                  ('position_rate_hz', f'{po.rate(now):.2f}'),
                  ('speed_age_s', f'{sp.age(now):.3f}'), ('position_age_s', f'{po.age(now):.3f}'),
                  ('speed_messages', str(sp.count)), ('position_messages', str(po.count)),
                  ('invalid_speed', str(sp.invalid)), ('invalid_position', str(po.invalid)),
                  ('out_of_order_speed', str(sp.out_of_order)),
                  ('out_of_order_position', str(po.out_of_order)),
                  ('wrong_frame_speed', str(sp.wrong_frame)),
                  ('wrong_frame_position', str(po.wrong_frame)),
                  ('position_jumps', str(self.totals['jumps'])),
                  ('backward_steps', str(self.totals['backwards'])),
                  ('stale_speed_predictions', str(self.totals['stale_speed']))]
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
