"""The predictor's logic, free of rclpy: input checks, track layout, online solve, diagnostics.

Both the live node (:mod:`fst_ros.ros.predictor`) and the offline replay
(:mod:`fst_ros.predict.replay`) feed the same :class:`PredictorEngine` with the same values, so
they produce the same outputs. Times are integer nanoseconds: ``stamp`` is the message's
header stamp, ``recv`` the receive time on the node's clock (sim time under use_sim_time,
the bag's log time in replay).

**Trains.** With a :class:`~fst_ros.vehicle.train_table.TrainTable` the engine predicts every
wheelset with the :class:`~fst_ros.vehicle.train_online.TrainOnlineSolver`; the position input
is the chainage of wheelset 1, or of the centre of car 1 (``position_reference``
``car_centre``: wheelset 1 = position - car_centre_offset). :class:`Output` keeps wheelset 1
in its single-wheel fields and carries every wheelset in :attr:`Output.wheelsets`, numbered
as the vehicle (wheelset 1 is the front one in travel towards increasing chainage, and stays
wheelset 1 in reverse travel). Across sections of the layout:

* a wheelset outside every floating-slab section gets its static load and a NaN rail
  displacement (as the single wheel off slab);
* the coupled train is solved on one periodic floating-slab track: the *reference section*,
  the section holding most wheelsets (a tie goes to the one of the wheelset nearest the front
  in the direction of travel), whose joint sets the slab phase of every wheelset. A wheelset
  on another section whose joints are not in phase with it (joint difference not a multiple
  of the slab length) is predicted with the reference section's phase: counted as
  ``mixed_joints`` and a WARN while it lasts (a section change under the train);
* with no wheelset on floating slab the solver is not called (every wheelset static).
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field, replace

import numpy as np

from fst_ros.msgs import cdr
from fst_ros.msgs.topics import TRACK_FRAME
from fst_ros.predict.monitor import ACCEPT, BAD, OLD, REANCHOR, InputMonitor
from fst_ros.predict.results import Output, Wheelsets
from fst_ros.predict.roughness import parts_text
from fst_ros.predict.statuses import performance_status, table_status
from fst_ros.track.layout import TrackLayout
from fst_ros.vehicle.online import Flags, OnlineSolver, SolverConfig
from fst_ros.vehicle.train_online import TrainOnlineSolver
from fst_ros.vehicle.train_table import TrainTable

OK, WARN, ERROR, STALE = 0, 1, 2, 3
NS = 1_000_000_000
#: status name prefix of the node under its default name and namespace (diagnostic_updater's
#: ``use_fqn`` form: ``<fully qualified node name>: <task>``); the replay uses it too
DEFAULT_STATUS_PREFIX = '/fst_predictor'


@dataclass
class EngineConfig:
    """Settings of the engine (SI units)."""

    track_frame: str = TRACK_FRAME
    stale_timeout_s: float = 0.5
    max_position_jump_m: float = 5.0
    backwards_tolerance_m: float = 0.5
    max_abs_chainage_m: float = 1e9      #: |chainage| beyond this is an invalid sample
    reanchor_after: int = 5              #: agreeing bad stamps that re-anchor an input
    loss_warn_fraction: float = 0.01     #: suspected loss (per window) that sets WARN
    #: separate inputs: a position waits (node clock) for a speed stamped at or after it at
    #: most this long (s); 0 = no wait (pairs with the speeds received so far)
    reorder_timeout_s: float = 0.2
    #: a train's position input: 'leading_wheelset' (wheelset 1) or 'car_centre' (car 1)
    position_reference: str = 'leading_wheelset'
    layout: TrackLayout = field(default_factory=TrackLayout.everywhere)
    solver: SolverConfig = field(default_factory=SolverConfig)


def engine_config(params):
    """EngineConfig from the node's parameter values (dict name -> value, see parameters.py)."""
    layout = (TrackLayout.from_yaml(params['layout_file']) if params['layout_file']
              else TrackLayout.everywhere(params['joint_chainage_m']))
    return EngineConfig(
        track_frame=params['track_frame'], stale_timeout_s=params['stale_timeout_s'],
        max_position_jump_m=params['max_position_jump_m'], layout=layout,
        reorder_timeout_s=params.get('reorder_timeout_s', EngineConfig.reorder_timeout_s),
        position_reference=params.get('position_reference', 'leading_wheelset'),
        solver=SolverConfig(speed_tol=params['speed_tol_mps'],
                            quasi_steady_tol=params['quasi_steady_tol'] or math.inf))


class PredictorEngine:
    """Turns speed and position samples into predictions; keeps the diagnostics."""

    def __init__(self, table, config=None, table_path='', roughness=None, invert=None,
                 status_prefix=DEFAULT_STATUS_PREFIX):
        self.table = table
        #: statuses are named ``<status_prefix>: <task>`` (the node passes its fully
        #: qualified name, as diagnostic_updater with use_fqn does)
        self.status_prefix = status_prefix
        self.table_path = str(table_path)
        self.config = config or EngineConfig()
        self.train = isinstance(table, TrainTable)
        if self.train:
            self.solver = TrainOnlineSolver(table, self.config.solver)
            self.model = table.model
            self.static_loads = self.model.static_loads.astype(float)
            self.weight = float(self.static_loads[0])
            zeros = np.zeros(self.model.n_wheelsets, dtype=int)
            self.ws_totals = {k: zeros.copy() for k in ('loss_of_contact', 'off_slab')}
            self.ws_window = {k: zeros.copy() for k in self.ws_totals}
        else:
            self.solver = OnlineSolver(table, self.config.solver)
            self.weight = table.vehicle.weight
        monitor = dict(tolerance_s=self.config.stale_timeout_s,
                       reanchor_after=self.config.reanchor_after)
        self.speed_in = InputMonitor('speed', **monitor)
        self.position_in = InputMonitor('position', **monitor)
        # recent valid speeds (stamp, m/s, arrival number) in stamp order: each position uses
        # the latest one sampled at or before it, whatever order the two topics arrived in
        self.speeds = deque(maxlen=64)
        self.speed_count = 0            # speed messages received (their arrival numbers)
        # (speed stamp sequence reached, arrival number of the speed message that reached it)
        self.crossings = deque(maxlen=256)
        # positions waiting for the speed that decides them (see feed):
        # [stamp, chainage, verdict, recv, arrival number of the deciding speed or None]
        self.held = deque()
        self.ready = []                 # outputs released by clock_jumped, not yet returned
        self.reorder_waits = deque(maxlen=2000)   # how long released positions waited (ns)
        self.last_position = None    # (stamp, chainage) of the latest valid position
        self.last_recv = None        # latest receive time (ns): a jump back resets the inputs
        self.latencies = deque(maxlen=2000)
        self.totals = dict(outputs=0, no_speed=0, stale_speed=0, jumps=0, backwards=0,
                           clamped=0, loss_of_contact=0, reversed=0, off_slab=0,
                           not_quasi_steady=0, absurd=0, clock_resets=0, reorder_timeouts=0)
        if self.train:
            self.totals['mixed_joints'] = 0
        self.window = dict.fromkeys(self.totals, 0)
        self.last_output = None
        self.last_clock_jump_s = 0.0
        #: rail roughness (fst_ros.predict.roughness.Roughness), None = not configured
        self.roughness = roughness
        self.invert = invert        #: the invert (fst_ros.predict.invert.Invert) or None

    def set_thresholds(self, *, stale_timeout_s=None, max_position_jump_m=None,
                       quasi_steady_tol=None):
        """Change the monitoring thresholds at run time; the next message uses them.

        Parameters
        ----------
        stale_timeout_s : float, optional
            Input age (s) above which an input is stale; also the out-of-order tolerance of the
            stamp checks and the clock-jump threshold.
        max_position_jump_m : float, optional
            abs(dx - v dt) (m) above which a position step counts as a jump.
        quasi_steady_tol : float, optional
            Estimated quasi-steady error (fraction of the static load) above which a
            prediction is flagged; 0 = no check.
        """
        if stale_timeout_s is not None:
            self.config.stale_timeout_s = float(stale_timeout_s)
            for mon in (self.speed_in, self.position_in):
                mon.tolerance = int(float(stale_timeout_s) * NS)
        if max_position_jump_m is not None:
            self.config.max_position_jump_m = float(max_position_jump_m)
        if quasi_steady_tol is not None:
            tol = float(quasi_steady_tol) or math.inf
            self.config.solver = replace(self.config.solver, quasi_steady_tol=tol)
            self.solver.config = replace(self.solver.config, quasi_steady_tol=tol)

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
        """Decode a serialized input of ``kind`` ('speed', 'position' or 'odometry') received at
        ``recv`` (ns, node clock) and process it; returns the list of :class:`Output` it
        releases (possibly empty). Undecodable bytes are counted as invalid input.

        **Order across topics.** With separate inputs a position is held until its speed is
        decided: until a speed stamped at or after the position's stamp has been received
        (speeds of one topic arrive in stamp order, so no speed sampled at or before the
        position can still come), and it is then paired with the latest speed sampled at or
        before it among the speeds received up to that one. Every output is so a function of
        the two topics' own message sequences (stamps and values), never of how they
        interleaved. A position whose speed is not decided within ``reorder_timeout_s`` of its
        receive time is released with the speeds received so far and counted
        (``reorder_timeouts``: a later speed could have changed it). Positions are released in
        their arrival order. Odometry (one topic) is answered at once.
        """
        self._check_clock(recv)
        outs = self._take_ready() + self._release(recv)
        try:
            if kind == 'speed':
                self.on_speed(*cdr.read_twist_stamped(data), recv)
                outs += self._release(recv)
            elif kind == 'position':
                self._hold(*cdr.read_point_stamped(data), recv)
                outs += self._release(recv)
            else:
                out = self.on_odometry(*cdr.read_odometry(data), recv)
                outs += [out] if out is not None else []
        except cdr.CdrError:
            mon = self.speed_in if kind == 'speed' else self.position_in
            mon.count('messages')
            mon.count('invalid')
        return outs

    def flush(self, now=None):
        """Release the held positions whose ``reorder_timeout_s`` has run out at ``now`` (ns,
        node clock), or every held position with ``now=None`` (end of input, shutdown); returns
        the released outputs (list, in arrival order). The node calls it from a timer, the
        replay before each /diagnostics and at the end of the bag."""
        return self._take_ready() + self._release(now, everything=now is None)

    def _take_ready(self):
        ready, self.ready = self.ready, []
        return ready

    def _hold(self, stamp, frame, chainage, recv):
        """Queue a position (checked now, predicted when its speed is decided)."""
        verdict = self._position_verdict(stamp, frame, chainage, recv)
        if verdict is None:
            return
        # a bad stamp says nothing to wait for, and no wait at all with a zero timeout: the
        # speeds received so far
        now = verdict == BAD or self.config.reorder_timeout_s <= 0.0
        self.held.append([stamp, chainage, verdict, recv, self.speed_count if now else None])

    def _decided_by(self, stamp):
        """Arrival number of the first speed message whose stamp reached ``stamp`` (ns), or
        None while no speed stamped at or after it has been received."""
        seq = None
        for reached, number in reversed(self.crossings):
            if reached < stamp:
                break
            seq = number
        return seq

    def _release(self, now, everything=False):
        """Outputs of the held positions that are decided, or timed out at ``now`` (ns)."""
        outs, timeout = [], self.config.reorder_timeout_s * NS
        while self.held:
            stamp, chainage, verdict, recv, upto = self.held[0]
            if upto is None:
                upto = self._decided_by(stamp)
            if upto is None:
                if not (everything or (now is not None and now - recv >= timeout)):
                    break
                self._count('reorder_timeouts')
                upto = self.speed_count
            self.held.popleft()
            if now is not None:
                self.reorder_waits.append(max(0, now - recv))
            out = self._position_output(stamp, chainage, verdict, upto)
            if out is not None:
                outs.append(out)
        return outs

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
        and position seen before (counters stay), and report it in /diagnostics. Held
        positions are released first, with the speeds received before the jump (the next
        feed or flush returns them)."""
        self.ready += self._release(None, everything=True)
        for mon in (self.speed_in, self.position_in):
            mon.reset()
            mon.last_recv = None
        self.speeds.clear()
        self.crossings.clear()
        self.last_position = None
        self.last_recv = None
        self.solver.reset_motion()
        self.last_clock_jump_s = float(delta_s)
        self._count('clock_resets')

    def on_speed(self, stamp, frame, value, recv):
        """A speed sample (m/s along increasing chainage). Returns None (no output)."""
        self.speed_count += 1
        before = self.speed_in.last_stamp
        self._speed_sample(stamp, frame, value, recv)
        reached = self.speed_in.last_stamp       # the stamp sequence (valid or not) so far
        if reached is not None and reached != before:
            if before is not None and reached < before:     # re-anchored on an older clock
                self.crossings.clear()
            self.crossings.append((reached, self.speed_count))
        return None

    def _speed_sample(self, stamp, frame, value, recv):
        mon = self.speed_in
        seq = self.speed_count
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
            self.speeds.append((stamp, float(value), seq))
        elif verdict == OLD:                     # a reordered sample: put it in its place
            k = len(self.speeds)
            while k and self.speeds[k - 1][0] > stamp:
                k -= 1
            if k and len(self.speeds) == self.speeds.maxlen:
                self.speeds.popleft()                # full: the oldest one makes room
                k -= 1
            if k or len(self.speeds) < self.speeds.maxlen:
                self.speeds.insert(k, (stamp, float(value), seq))
        elif verdict == REANCHOR:               # the source's clock changed: its new samples
            self.speeds.clear()
            self.speeds.extend((st, float(v), seq) for st, v in mon.anchored
                               if math.isfinite(v) and abs(v) <= self.config.solver.absurd_speed)
        return None                              # BAD: kept out of the stamp history

    def on_position(self, stamp, frame, chainage, recv):
        """A chainage sample (m) paired at once with the speeds received so far (no wait:
        :meth:`feed` holds a position until its speed is decided); returns an
        :class:`Output` or None (see diagnostics)."""
        verdict = self._position_verdict(stamp, frame, chainage, recv)
        if verdict is None:
            return None
        return self._position_output(stamp, chainage, verdict)

    def _position_verdict(self, stamp, frame, chainage, recv):
        """The stamp verdict of a position sample, or None if it is unusable (counted)."""
        mon = self.position_in
        if not self._frame_ok(mon, stamp, frame, recv):
            return None
        verdict = mon.accept(stamp, recv)
        if not (math.isfinite(chainage) and abs(chainage) <= self.config.max_abs_chainage_m):
            mon.count('invalid')
            return None
        return verdict

    def _position_output(self, stamp, chainage, verdict, upto=None):
        """The prediction of a checked position, with the speeds of arrival number <= upto
        (all with None)."""
        latest = self.speed_at(math.inf, upto)
        if latest is None:
            self._count('no_speed')
            return None
        if verdict == BAD:              # the stamp says nothing: the latest speed, no checks
            return self._predict(stamp, chainage, latest[1], False)
        speed_stamp, speed = self.speed_at(stamp, upto)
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

    def speed_at(self, stamp, upto=None):
        """(stamp, speed m/s) of the latest valid speed sampled at or before ``stamp`` (ns);
        the oldest one kept if all are newer; None if there is none. ``upto``: only the
        speeds of arrival number <= upto (the speed topic's messages, counted from 1)."""
        oldest = None
        for sample in reversed(self.speeds):
            if upto is not None and sample[2] > upto:
                continue
            if sample[0] <= stamp:
                return sample[:2]
            oldest = sample
        return None if oldest is None else oldest[:2]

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

    def _count_flags(self, flags):
        for flag, key in ((Flags.SPEED_CLAMPED, 'clamped'),
                          (Flags.LOSS_OF_CONTACT, 'loss_of_contact'),
                          (Flags.REVERSED, 'reversed'),
                          (Flags.NOT_QUASI_STEADY, 'not_quasi_steady')):
            if flags & flag:
                self._count(key)

    def _predict(self, stamp, chainage, speed, in_order):
        if self.train:
            return self._predict_train(stamp, chainage, speed, in_order)
        section = self.config.layout.locate(chainage)
        t = stamp / NS if in_order else None
        if section is None:
            self._count('off_slab')
            out = Output(stamp, chainage, speed, self.weight, math.nan, math.nan,
                         int(Flags.OK), '')
        else:
            pred = self.solver.update(speed, chainage - section.joint_m, t)
            force, rail, flags, qs = (pred.force, pred.rail_displacement, int(pred.flags),
                                      pred.quasi_steady_error)
            part = self._roughness_part(chainage, speed)
            if part is not None:
                force, rail = force + float(part.force[0]), rail + float(part.rail[0])
                flags, qs = self._roughness_flags(flags, qs, part, force <= 0.0)
            self._count_flags(flags)
            out = Output(stamp, chainage, speed, force, rail, pred.phase, int(flags),
                         section.name, qs, invert=self._invert_part(chainage, speed, pred))
            if part is not None:
                out.roughness_force, out.roughness_section = float(part.force[0]), part.section
        self._count('outputs')
        self.last_output = out
        return out

    def wheelset_chainages(self, position):
        """Chainage (m) of every wheelset for a position input (see position_reference)."""
        first = position - (self.model.car_centre_offset
                            if self.config.position_reference == 'car_centre' else 0.0)
        return first + self.model.offsets

    def reference_section(self, sections, speed):
        """The section setting the slab phase: the one holding most wheelsets, a tie going to
        the one nearest the front in the direction of travel; None if all are off slab."""
        counts = {}
        for sec in sections:
            if sec is not None:
                counts[sec] = counts.get(sec, 0) + 1
        order = sections if speed >= 0.0 else sections[::-1]
        best = None
        for sec in order:
            if sec is not None and (best is None or counts[sec] > counts[best]):
                best = sec
        return best

    def _predict_train(self, stamp, chainage, speed, in_order):
        xs = self.wheelset_chainages(chainage)
        secs = [self.config.layout.locate(float(x)) for x in xs]
        on = np.array([sec is not None for sec in secs])
        ref = self.reference_section(secs, speed)
        W, nan = self.static_loads, np.full(xs.size, math.nan)
        r_forces, r_name, inv = None, '', None
        if ref is None:
            forces, rails, mins, phase, flags, qs = W.copy(), nan, nan, math.nan, 0, 0.0
        else:
            t = stamp / NS if in_order else None
            pred = self.solver.update(speed, float(xs[0]) - ref.joint_m, t)
            forces = np.where(on, pred.forces, W)
            rails = np.where(on, pred.rail_displacements, math.nan)
            mins = np.where(on, pred.min_forces, math.nan)
            loss = on & (pred.min_forces <= 0.0)
            flags = (int(pred.flags) & ~int(Flags.LOSS_OF_CONTACT)) | \
                (int(Flags.LOSS_OF_CONTACT) if loss.any() else 0)
            phase, qs = pred.phase, pred.quasi_steady_error
            inv = self._invert_part(float(xs[0]), speed, pred)
            part = self._roughness_part(float(xs[0]), speed)
            if part is not None:          # on floating slab only (the precompute's track)
                r_forces, r_name = np.where(on, part.force, 0.0), part.section
                forces = forces + r_forces
                rails = rails + np.where(on, part.rail, 0.0)
                loss = loss | (on & (forces <= 0.0))
                flags, qs = self._roughness_flags(flags, qs, part, loss.any())
            self._count_flags(flags)
            self.ws_window['loss_of_contact'] += loss
            self.ws_totals['loss_of_contact'] += loss
            L = self.table.track.L
            if any(sec is not None and abs((sec.joint_m - ref.joint_m + 0.5 * L) % L - 0.5 * L)
                   > 1e-6 for sec in secs):
                self._count('mixed_joints')
        if not on.all():
            self._count('off_slab')
        self.ws_window['off_slab'] += ~on
        self.ws_totals['off_slab'] += ~on
        names = tuple(sec.name if sec is not None else '' for sec in secs)
        ws = Wheelsets(self.model.names, xs, forces, rails, mins, W, names,
                       ref.name if ref is not None else '', r_forces)
        out = Output(stamp, float(xs[0]), speed, float(forces[0]), float(rails[0]), phase,
                     int(flags), names[0], qs, ws,
                     float(r_forces[0]) if r_forces is not None else 0.0, r_name, inv)
        self._count('outputs')
        self.last_output = out
        return out

    def _roughness_part(self, x1, speed):
        """The roughness part (fst_ros.predict.roughness.RoughnessTotal) or None."""
        if self.roughness is None:
            return None
        return self.roughness.evaluate(x1, speed, self.solver.state.accel)

    def _invert_part(self, x1, speed, pred):
        """The loaded slabs at the solver's speed (fst_ros.predict.invert) or None."""
        if self.invert is not None and self.invert.state == 'on' and math.isfinite(pred.speed):
            return self.invert.evaluate(self.config.layout, x1, speed, pred.speed)
        return None

    def _roughness_flags(self, flags, qs, part, loss):
        """Flags and quasi-steady error (x W) with the roughness part's (N) added."""
        W = float(self.static_loads.min()) if self.train else self.weight
        qs = qs + part.quasi_steady_error / W
        if qs > self.config.solver.quasi_steady_tol:
            flags |= int(Flags.NOT_QUASI_STEADY)
        if loss:
            flags |= int(Flags.LOSS_OF_CONTACT)
        return flags, qs

    # -- diagnostics ----------------------------------------------------------------------
    def record_latency(self, seconds):
        """Store one processing latency (s) for the performance status."""
        self.latencies.append(seconds)

    def diagnostics(self, now):
        """Statuses (name, level, message, [(key, value), ...]) for /diagnostics at now (ns).

        Names are ``<status_prefix>: <task>``, tasks ``inputs``, ``prediction``,
        ``wheelset <j>`` (trains), ``table``, ``performance``, ``roughness``, ``invert``.
        """
        statuses = [self._input_status(now), self._prediction_status()]
        if self.train:
            statuses += [self._wheelset_status(j) for j in range(self.model.n_wheelsets)]
            for counts in self.ws_window.values():
                counts[:] = 0
        statuses += [table_status(self), performance_status(self)]
        if self.roughness is not None:
            statuses.append(self.roughness.status(self.weight, self.last_output))
        if self.invert is not None:
            statuses.append(self.invert.status())
        statuses = [(f'{self.status_prefix}: {task}', *rest) for task, *rest in statuses]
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
                # ERROR, not STALE: for diagnostic tools STALE means "the publisher of
                # this status is gone", while this node is alive and reports it
                problems.append(f'{mon.name} stale ({mon.age(now):.2f} s)')
                level = max(level, ERROR)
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
                          ('no_speed', 'position(s) before any speed'),
                          ('reorder_timeouts', 'position(s) released after reorder_timeout_s '
                                               'without a speed stamped at or after them (a '
                                               'later speed could have changed them)')):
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
                   ('clock_resets', str(self.totals['clock_resets'])),
                   ('reorder_timeouts', str(self.totals['reorder_timeouts'])),
                   ('positions_held', str(len(self.held))),
                   ('reorder_wait_p99_ms', f'{np.percentile(self.reorder_waits, 99) / 1e6:.1f}'
                    if self.reorder_waits else 'n/a')]
        return ('inputs', level, '; '.join(problems) or 'inputs OK', values)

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
        if w['off_slab'] and self.train:
            notes.append('wheelset(s) outside floating-slab sections: their static load '
                         'published, no rail displacement')
        elif w['off_slab']:
            notes.append('outside floating-slab sections: static wheel load published, no '
                         'rail displacement')
        if w.get('mixed_joints'):
            level = max(level, WARN)
            notes.append('wheelsets on sections with slab joints out of phase: predicted with '
                         'the slab phase of the section holding most wheelsets')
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
                       ('section', out.section or 'none (not floating slab)'),
                       ('parts', parts_text(out, self.roughness))]
        values += [(k, str(self.totals[k])) for k in ('clamped', 'loss_of_contact',
                                                       'off_slab', 'not_quasi_steady',
                                                       'absurd')]
        if self.train:
            ref = out.wheelsets.reference_section if out is not None else ''
            values += [('mixed_joints', str(self.totals['mixed_joints'])),
                       ('wheelsets', str(self.model.n_wheelsets)),
                       ('reference_section', ref or 'none')]
        return ('prediction', level, '; '.join(notes) or 'prediction OK',
                values)

    def _wheelset_status(self, j):
        """Status of wheelset j + 1 of a train: its force, DMF against its own static load,
        minimum force over the slab, loss of contact (ERROR), rail displacement, section."""
        out, W = self.last_output, float(self.static_loads[j])
        level, notes = OK, []
        if self.ws_window['loss_of_contact'][j]:
            level = ERROR
            notes.append('predicted loss of contact (minimum force over the slab <= 0): the '
                         'linear contact model is invalid there')
        if self.ws_window['off_slab'][j]:
            notes.append('outside floating-slab sections: static load published, no rail '
                         'displacement')
        values = [('static_load_N', f'{W:.1f}')]
        if out is not None:
            ws = out.wheelsets
            values += [('chainage_m', f'{ws.chainages[j]:.3f}'),
                       ('contact_force_N', f'{ws.forces[j]:.1f}'),
                       ('dmf', f'{ws.forces[j] / W:.5f}'),
                       ('min_force_N', f'{ws.min_forces[j]:.1f}'),
                       ('rail_displacement_mm', f'{ws.rail_displacements[j] * 1e3:.4f}'),
                       ('section', ws.sections[j] or 'none (not floating slab)')]
        values += [(k, str(int(self.ws_totals[k][j]))) for k in ('loss_of_contact',
                                                                 'off_slab')]
        return (f'wheelset {j + 1}', level,
                '; '.join(notes) or 'wheelset OK', values)
