"""Simulated recorded train runs: kinematic profile, sensor models and rosbag2 bags.

A run is what the train's own sensors report while it runs along the line, written as a
rosbag2 MCAP bag (:class:`fst_ros.bag.bagio.BagWriter`) with the topics the predictor reads:

- ``/speed`` (``geometry_msgs/msg/TwistStamped``, frame ``track``): ``twist.linear.x`` = the
  measured speed along increasing chainage in m/s (negative towards decreasing chainage);
  every other field 0.
- ``/position`` (``geometry_msgs/msg/PointStamped``, frame ``track``): ``point.x`` = the
  measured chainage in m; y = z = 0.
- or, for the odometry variant, one ``/odom`` (``nav_msgs/msg/Odometry``, frame ``track``,
  child frame ``base_link``): ``pose.pose.position.x`` = chainage, ``twist.twist.linear.x`` =
  speed, identity orientation, the x variances in the covariance diagonals.

The model, in SI units throughout:

1. **Truth** (:class:`KinematicProfile`, built with :class:`ProfileBuilder`): piecewise-constant
   jerk, so acceleration is piecewise linear (jerk-limited), speed piecewise quadratic and
   chainage piecewise cubic, evaluated exactly; chainage is the exact integral of speed.  Speed
   changes are the classic jerk-limited trapezoid (or triangle) of acceleration; a stop is
   placed exactly at a given chainage.
2. **Sensors** (:class:`SpeedSensor`, :class:`PositionSensor`): each samples on its own clock
   (rate, phase, timing jitter), so the topics are never aligned.  The tachometer has a wheel
   diameter (scale) error, Gaussian noise (clipped at 4 sigma) and quantisation to encoder
   ticks, and reads exactly 0 below its minimum detectable speed (no pulses at standstill).
   The position (odometry + balise fusion) carries the same scale error as a drift growing with
   the distance run since the last balise, reset to zero when the train passes a balise (a
   small step), plus Gaussian noise and 1 cm quantisation.  A few samples of each topic drop
   out (never near a fault).
3. **Transport**: header stamp = sample time (int ns from a fixed epoch per run); bag log time
   (receive time) = stamp + a uniform random latency (0.5 to 3 ms); publish time = stamp.
   QoS offered on both topics: reliable, keep-last 10, volatile (:data:`PUBLISHER_QOS`).
4. **Faults** (:class:`FaultSpec`, applied faults returned as :class:`Fault`): NaN samples,
   an absurd speed, a wrong frame_id, a persistent position jump, an outage gap on every topic,
   and out-of-order stamps (a sample delivered late, after newer ones, as a delayed
   retransmission).

Determinism.  The same command writes byte-identical files: every random number comes from
:class:`random.Random` seeded per run and per purpose, drawing only ``random()`` (whose
sequence Python guarantees across versions; numpy's Generator streams may change between
numpy versions); no wall-clock time is used (the writer's wall-time chunk flush is off,
ros_distro is fixed).  Messages are encoded to CDR here with zero padding
(:func:`encode_sample`), because ``rclpy.serialization.serialize_message`` leaves CDR
alignment padding uninitialised (it differs between processes).

The bundled bags are written by ``python -m fst_ros.sim.trainrun --out bags``
(:func:`make_bags`, :func:`run_specs`); each track layout goes to
``<out>/layouts/<run>.yaml`` (``sections: [{name, start_m, end_m, joint_m}]``, slab length
6 m) and the faults of a faulty run to ``<out>/layouts/<run>_faults.yaml``.
"""
from __future__ import annotations

import argparse
import dataclasses
import datetime
import math
import random
import struct
import sys
import textwrap
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from fst_ros.bag import BagError, BagWriter, type_description_hash

__all__ = [
    'Fault', 'FaultSpec', 'KinematicProfile', 'LayoutSection', 'PositionSensor',
    'ProfileBuilder', 'RunRecord', 'RunSpec', 'Sample', 'SpeedSensor', 'Trajectory',
    'Transport', 'encode_sample', 'faults_yaml', 'gaussian', 'layout_yaml', 'main', 'make_bags',
    'measure_position', 'measure_speed', 'quantise', 'run_specs', 'sample_times_ns',
    'simulate', 'speed_change', 'speed_change_distance', 'start_time_ns', 'summary_line',
    'write_run',
]

NS = 1_000_000_000
TRACK_FRAME = 'track'
CHILD_FRAME = 'base_link'
SPEED_TOPIC = '/speed'
POSITION_TOPIC = '/position'
ODOM_TOPIC = '/odom'
#: message type of each topic
TOPIC_TYPES = {
    SPEED_TOPIC: 'geometry_msgs/msg/TwistStamped',
    POSITION_TOPIC: 'geometry_msgs/msg/PointStamped',
    ODOM_TOPIC: 'nav_msgs/msg/Odometry',
}
#: offered QoS of every topic: a reliable keep-last-10 publisher (rosbag2 metadata v9 form)
PUBLISHER_QOS = [{
    'history': 'keep_last', 'depth': 10, 'reliability': 'reliable', 'durability': 'volatile',
    'deadline': {'sec': 0, 'nsec': 0}, 'lifespan': {'sec': 0, 'nsec': 0},
    'liveliness': 'automatic', 'liveliness_lease_duration': {'sec': 0, 'nsec': 0},
    'avoid_ros_namespace_conventions': False,
}]
SLAB_LENGTH_M = 6.0
ROS_DISTRO = 'jazzy'
#: files a bag directory may hold when make_bags replaces it
_BAG_FILES = ('metadata.yaml', 'metadata.yaml.tmp')
_CLIP_SIGMA = 4.0
_FAULT_KINDS = ('nan', 'absurd_speed', 'wrong_frame', 'position_jump', 'out_of_order', 'gap')
_DROPOUT_GUARD_S = 1.0


# ---------------------------------------------------------------------------------------------
# truth: the kinematic profile


@dataclass(frozen=True)
class Trajectory:
    """True motion sampled in time (arrays): t s from the run start, x m, v m/s, a m/s^2, j m/s^3.

    x is the chainage; v, a, j are signed along increasing chainage.
    """

    t_s: np.ndarray
    x_m: np.ndarray
    v_mps: np.ndarray
    a_mps2: np.ndarray
    j_mps3: np.ndarray


@dataclass(frozen=True)
class KinematicProfile:
    """Piecewise-constant-jerk motion of a train along the chainage, evaluated exactly.

    ``segments``: ((duration s, jerk m/s^3), ...) along the direction of travel, starting at
    chainage ``x0_m`` with speed ``v0_mps`` (>= 0, along the travel direction) and zero
    acceleration; ``direction`` +1 travels towards increasing chainage, -1 towards decreasing.
    The acceleration must return to zero at the end; after the end the train keeps its final
    speed.  Build one with :class:`ProfileBuilder`.
    """

    x0_m: float
    segments: tuple
    direction: int = 1
    v0_mps: float = 0.0

    def __post_init__(self):
        if self.direction not in (1, -1):
            raise ValueError(f'direction must be +1 or -1, got {self.direction!r}')
        segs = tuple((float(d), float(j)) for d, j in self.segments)
        if any(not (d > 0 and math.isfinite(d) and math.isfinite(j)) for d, j in segs):
            raise ValueError('segments need finite durations > 0 and finite jerks')
        object.__setattr__(self, 'segments', segs)
        t = s = a = 0.0
        v = float(self.v0_mps)
        knots = []
        for d, j in segs:
            knots.append((t, s, v, a, j))
            s += v * d + a * d * d / 2 + j * d ** 3 / 6
            v += a * d + j * d * d / 2
            a += j * d
            t += d
            a = 0.0 if abs(a) < 1e-9 else a
            v = 0.0 if abs(v) < 1e-9 else v
            if v < 0:
                raise ValueError(f'the speed turns negative ({v:.3g} m/s) at t = {t:.3f} s')
        if a != 0.0:
            raise ValueError(f'the acceleration ends at {a:.3g} m/s^2, not 0')
        knots.append((t, s, v, 0.0, 0.0))
        object.__setattr__(self, '_knots', np.array(knots, dtype=float).reshape(-1, 5))

    @property
    def duration_s(self):
        """Return the duration of the profile in s."""
        return float(self._knots[-1, 0])

    @property
    def distance_m(self):
        """Return the distance travelled over the profile in m (>= 0)."""
        return float(self._knots[-1, 1])

    @property
    def end_x_m(self):
        """Return the chainage at the end of the profile in m."""
        return self.x0_m + self.direction * self.distance_m

    @property
    def max_speed_mps(self):
        """Return the highest speed magnitude in m/s (exact, from the segment knots)."""
        k = self._knots
        peaks = [abs(v) for v in k[:, 2]]
        for t0, s0, v0, a0, j in k[:-1]:
            if j != 0.0 and 0.0 < -a0 / j:     # a = 0 inside a segment: a speed extremum
                tau = -a0 / j
                peaks.append(abs(v0 + a0 * tau + j * tau * tau / 2))
        return float(max(peaks))

    @property
    def max_accel_mps2(self):
        """Return the highest |acceleration| in m/s^2 (exact: a is piecewise linear)."""
        return float(np.max(np.abs(self._knots[:, 3])))

    @property
    def max_jerk_mps3(self):
        """Return the highest |jerk| in m/s^3."""
        return float(np.max(np.abs(self._knots[:, 4])))

    def state(self, t_s):
        """Return (x m, v m/s, a m/s^2, j m/s^3) arrays at times ``t_s`` (s from the start)."""
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        k = self._knots
        i = np.clip(np.searchsorted(k[:, 0], t, side='right') - 1, 0, len(k) - 1)
        tau = np.maximum(t - k[i, 0], 0.0)
        s0, v0, a0, j = k[i, 1], k[i, 2], k[i, 3], k[i, 4]
        s = s0 + v0 * tau + a0 * tau * tau / 2 + j * tau ** 3 / 6
        v = np.maximum(v0 + a0 * tau + j * tau * tau / 2, 0.0)
        a = a0 + j * tau
        before = t < 0.0
        if before.any():
            s = np.where(before, self.v0_mps * t, s)
            v = np.where(before, self.v0_mps, v)
            a = np.where(before, 0.0, a)
            j = np.where(before, 0.0, j)
        d = self.direction
        return self.x0_m + d * s, d * v, d * a, d * j

    def sample(self, dt_s=0.01):
        """Return the true :class:`Trajectory` every ``dt_s`` s over the whole profile."""
        n = int(math.floor(self.duration_s / dt_s + 1e-9)) + 1
        t = np.arange(n) * dt_s
        if t[-1] < self.duration_s:
            t = np.append(t, self.duration_s)
        return Trajectory(t, *self.state(t))


def speed_change(v_from_mps, v_to_mps, accel_mps2, jerk_mps3):
    """Return the ((duration s, jerk m/s^3), ...) segments of a jerk-limited speed change.

    The acceleration ramps at ``jerk_mps3`` to at most ``accel_mps2``, holds, and ramps back to
    zero (a trapezoid; a triangle when the change is too small to reach ``accel_mps2``).
    """
    if not (accel_mps2 > 0 and jerk_mps3 > 0):
        raise ValueError('accel_mps2 and jerk_mps3 must be > 0')
    dv = float(v_to_mps) - float(v_from_mps)
    if dv == 0.0:
        return ()
    sign = 1.0 if dv > 0 else -1.0
    dv = abs(dv)
    if dv >= accel_mps2 ** 2 / jerk_mps3:
        t_jerk = accel_mps2 / jerk_mps3
        t_hold = dv / accel_mps2 - t_jerk
    else:
        t_jerk = math.sqrt(dv / jerk_mps3)
        t_hold = 0.0
    segs = [(t_jerk, sign * jerk_mps3), (t_hold, 0.0), (t_jerk, -sign * jerk_mps3)]
    return tuple(s for s in segs if s[0] > 1e-12)


def speed_change_distance(v_from_mps, v_to_mps, accel_mps2, jerk_mps3):
    """Return the distance in m run during :func:`speed_change` (mean speed x duration)."""
    duration = sum(d for d, _ in speed_change(v_from_mps, v_to_mps, accel_mps2, jerk_mps3))
    return (float(v_from_mps) + float(v_to_mps)) / 2 * duration


class ProfileBuilder:
    """Build a :class:`KinematicProfile` phase by phase (dwell, speed changes, cruise, stop).

    Every phase starts and ends with zero acceleration; speeds are magnitudes along the
    direction of travel (m/s), chainages in m.
    """

    def __init__(self, x0_m, v0_mps=0.0, direction=1):
        self.x0_m = float(x0_m)
        self.v0_mps = float(v0_mps)
        self.direction = int(direction)
        self._segments = []
        self._s = 0.0
        self._v = float(v0_mps)

    @property
    def x_m(self):
        """Return the chainage reached so far in m."""
        return self.x0_m + self.direction * self._s

    @property
    def t_s(self):
        """Return the duration built so far in s."""
        return sum(d for d, _ in self._segments)

    @property
    def v_mps(self):
        """Return the current speed magnitude in m/s."""
        return self._v

    def hold(self, duration_s):
        """Keep the current speed for ``duration_s`` s (a dwell when stopped); returns self."""
        if duration_s > 0:
            self._segments.append((float(duration_s), 0.0))
            self._s += self._v * duration_s
        return self

    def change_speed(self, v_mps, accel_mps2, jerk_mps3):
        """Change speed to ``v_mps`` jerk-limited (:func:`speed_change`); returns self."""
        self._s += speed_change_distance(self._v, v_mps, accel_mps2, jerk_mps3)
        self._segments.extend(speed_change(self._v, v_mps, accel_mps2, jerk_mps3))
        self._v = float(v_mps)
        return self

    def cruise_to(self, x_m):
        """Run at the current speed (> 0) to chainage ``x_m``; returns self."""
        distance = self.direction * (float(x_m) - self.x_m)
        if distance < 0 or (distance > 0 and self._v <= 0):
            raise ValueError(f'cannot cruise from {self.x_m:.3f} m to {x_m} m at '
                             f'{self._v} m/s')
        return self.hold(distance / self._v if distance else 0.0)

    def stop_at(self, x_m, decel_mps2, jerk_mps3):
        """Cruise, then brake jerk-limited to stand exactly at chainage ``x_m`` m; returns self."""
        brake = speed_change_distance(self._v, 0.0, decel_mps2, jerk_mps3)
        self.cruise_to(float(x_m) - self.direction * brake)
        self.change_speed(0.0, decel_mps2, jerk_mps3)
        return self

    def build(self):
        """Return the :class:`KinematicProfile` built so far."""
        return KinematicProfile(self.x0_m, tuple(self._segments), self.direction, self.v0_mps)


# ---------------------------------------------------------------------------------------------
# sensors


@dataclass(frozen=True)
class SpeedSensor:
    """Tachometer: rate Hz, clock phase and jitter s, noise m/s, ticks per m/s, scale error.

    ``ticks_per_mps`` sets the quantisation (100: 0.01 m/s; 36: 0.1 km/h); below
    ``min_speed_mps`` it reads exactly 0; ``scale_error`` is the relative wheel-diameter error;
    ``dropouts`` samples go missing.
    """

    rate_hz: float = 20.0
    phase_s: float = 0.0137
    jitter_s: float = 0.0002
    noise_mps: float = 0.03
    ticks_per_mps: float = 100.0
    min_speed_mps: float = 0.05
    scale_error: float = -0.0015
    dropouts: int = 3


@dataclass(frozen=True)
class PositionSensor:
    """Odometry + balise fusion: rate Hz, phase/jitter s, noise m, ticks per m, drift, balises.

    The drift is ``scale_error`` x the distance run since the last balise passed (the start
    counts as one); ``balises_m`` are chainages (m) where the drift resets to zero.
    """

    rate_hz: float = 25.0
    phase_s: float = 0.0311
    jitter_s: float = 0.0002
    noise_m: float = 0.05
    ticks_per_m: float = 100.0
    scale_error: float = -0.0015
    balises_m: tuple = ()
    dropouts: int = 3


@dataclass(frozen=True)
class Transport:
    """Receive latency of every message: uniform in [latency_min_s, latency_max_s] s."""

    latency_min_s: float = 0.0005
    latency_max_s: float = 0.003


def gaussian(rng, n, clip=_CLIP_SIGMA):
    """Return ``n`` standard normal numbers (clipped at +-``clip``) from ``rng.random()`` only."""
    out = np.empty(n)
    for i in range(0, n, 2):
        u1, u2 = 1.0 - rng.random(), rng.random()
        r = math.sqrt(-2.0 * math.log(u1))
        out[i] = r * math.cos(2 * math.pi * u2)
        if i + 1 < n:
            out[i + 1] = r * math.sin(2 * math.pi * u2)
    return np.clip(out, -clip, clip)


def _uniform(rng, n, low, high):
    """Return ``n`` uniform numbers in [low, high) from ``rng.random()``."""
    return low + (high - low) * np.array([rng.random() for _ in range(n)])


def quantise(values, ticks_per_unit):
    """Return ``values`` rounded to the nearest 1/``ticks_per_unit`` (same unit; -0 -> 0)."""
    return np.round(np.asarray(values, dtype=float) * ticks_per_unit) / ticks_per_unit + 0.0


def sample_times_ns(duration_s, rate_hz, phase_s, jitter_s, rng):
    """Return the sample times of one sensor clock in int ns from the run start (increasing)."""
    period_ns = round(NS / rate_hz)
    phase_ns = round(phase_s * NS)
    n = int((duration_s * NS - phase_ns) // period_ns) + 1
    jitter = np.round(gaussian(rng, n, 3.0) * jitter_s * NS).astype(np.int64)
    t = phase_ns + np.arange(n, dtype=np.int64) * period_ns + jitter
    t = t[(t >= 0) & (t <= round(duration_s * NS))]
    if np.any(np.diff(t) <= 0):
        raise ValueError('sensor clock jitter too large for its rate')
    return t


def measure_speed(profile, t_ns, sensor, rng):
    """Return the tachometer readings in m/s (signed along chainage) at times ``t_ns``."""
    _, v, _, _ = profile.state(np.asarray(t_ns) / NS)
    noisy = v * (1.0 + sensor.scale_error) + sensor.noise_mps * gaussian(rng, len(v))
    out = quantise(noisy, sensor.ticks_per_mps)
    return np.where(np.abs(v) < sensor.min_speed_mps, 0.0, out)


def measure_position(profile, t_ns, sensor, rng):
    """Return the measured chainages in m (drift reset at balises, noise, 1 cm) at ``t_ns``."""
    x, _, _, _ = profile.state(np.asarray(t_ns) / NS)
    d = profile.direction
    run = d * (x - profile.x0_m)                          # distance run since the start
    marks = np.sort([d * (b - profile.x0_m) for b in sensor.balises_m])
    marks = marks[marks > 0.0]
    last = np.zeros_like(run)
    if len(marks):
        k = np.searchsorted(marks, run, side='right')
        last = np.where(k > 0, marks[np.maximum(k - 1, 0)], 0.0)
    drift = d * sensor.scale_error * (run - last)
    return quantise(x + drift + sensor.noise_m * gaussian(rng, len(x)), sensor.ticks_per_m)


# ---------------------------------------------------------------------------------------------
# samples and their CDR encoding


@dataclass(frozen=True)
class Sample:
    """One message: topic, stamps (int ns since the epoch), frame, speed m/s, chainage m.

    ``stamp_ns`` is the header stamp, ``log_ns`` the bag log (receive) time; ``speed_mps`` is
    set for ``/speed`` and ``/odom``, ``chainage_m`` for ``/position`` and ``/odom`` (else None).
    """

    topic: str
    stamp_ns: int
    log_ns: int
    frame_id: str = TRACK_FRAME
    speed_mps: float | None = None
    chainage_m: float | None = None


_ENCAPSULATION = b'\x00\x01\x00\x00'  # CDR little endian
_ZEROS_36 = struct.pack('<36d', *([0.0] * 36))


def _cdr_string(buf, text):
    """Append a CDR string (4-aligned uint32 length incl. NUL, bytes, NUL) to ``buf``."""
    buf += bytes(-(len(buf) - 4) % 4)
    data = text.encode('utf-8') + b'\0'
    buf += struct.pack('<I', len(data)) + data


def _cdr_doubles(buf, values):
    """Append float64 values (8-aligned, zero padding) to ``buf``."""
    buf += bytes(-(len(buf) - 4) % 8)
    buf += struct.pack(f'<{len(values)}d', *values)


def encode_sample(sample, speed_var=0.0, position_var=0.0):
    """Return the CDR bytes of a sample's message (zero padding, as rclpy decodes them).

    ``speed_var`` m^2/s^2 and ``position_var`` m^2 go into the Odometry covariance diagonals.
    """
    sec, nanosec = divmod(int(sample.stamp_ns), NS)
    buf = bytearray(_ENCAPSULATION)
    buf += struct.pack('<iI', sec, nanosec)
    _cdr_string(buf, sample.frame_id)
    if sample.topic == SPEED_TOPIC:
        _cdr_doubles(buf, (sample.speed_mps, 0.0, 0.0, 0.0, 0.0, 0.0))
    elif sample.topic == POSITION_TOPIC:
        _cdr_doubles(buf, (sample.chainage_m, 0.0, 0.0))
    elif sample.topic == ODOM_TOPIC:
        _cdr_string(buf, CHILD_FRAME)
        pose_cov = [0.0] * 36
        pose_cov[0] = position_var
        twist_cov = [0.0] * 36
        twist_cov[0] = speed_var
        _cdr_doubles(buf, (sample.chainage_m, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, *pose_cov,
                           sample.speed_mps, 0.0, 0.0, 0.0, 0.0, 0.0, *twist_cov))
    else:
        raise BagError(f'no encoder for topic {sample.topic!r}')
    return bytes(buf)


# ---------------------------------------------------------------------------------------------
# runs and faults


@dataclass(frozen=True)
class LayoutSection:
    """A floating-slab section [start_m, end_m) of chainage with one slab joint at joint_m."""

    name: str
    start_m: float
    end_m: float
    joint_m: float


@dataclass(frozen=True)
class FaultSpec:
    """A fault to inject at ``t_s`` s after the run start into ``topic`` ('*': every topic).

    ``kind`` and ``value``: 'nan' (-), 'absurd_speed' (the speed, m/s), 'wrong_frame' (-, the
    frame in ``note``), 'position_jump' (the step, m, kept to the end), 'out_of_order' (how many
    newer samples arrive before the delayed one), 'gap' (its length, s; no message on any topic
    stamped inside it).  The sample hit is the first one stamped at or after ``t_s``.
    """

    kind: str
    topic: str
    t_s: float
    value: float = 0.0
    note: str = ''


@dataclass(frozen=True)
class Fault:
    """An injected fault: kind, topic, time (s after the start, int ns stamp), value, note.

    ``t_s`` and ``stamp_ns`` are those of the sample hit (gap: its start); ``value`` as in
    :class:`FaultSpec`, except out_of_order: the delivery delay, s.
    """

    kind: str
    topic: str
    t_s: float
    stamp_ns: int
    value: float
    note: str

    def as_dict(self):
        """Return the fault as a plain dict (YAML-ready; times in s and int ns)."""
        return {'kind': self.kind, 'topic': self.topic, 't_s': round(self.t_s, 9),
                'stamp_ns': int(self.stamp_ns), 'value': float(self.value), 'note': self.note}


@dataclass(frozen=True)
class RunSpec:
    """Everything that defines one bag: truth, sensors, layout, faults, epoch and seed.

    ``start_utc``: ISO 8601 time of t = 0 (the stamps' epoch); ``sections``: LayoutSections;
    ``odometry``: one ``/odom`` topic on the position sensor's clock (speed read there with the
    speed sensor's noise model) instead of ``/speed`` + ``/position``; ``layout_name``: layout
    file to share (default: the run's name).
    """

    name: str
    description: str
    start_utc: str
    profile: KinematicProfile
    sections: tuple
    speed: SpeedSensor
    position: PositionSensor
    transport: Transport = Transport()
    faults: tuple = ()
    odometry: bool = False
    layout_name: str = ''
    seed: int = 0

    @property
    def layout_file(self):
        """Return the layout file name, relative to the bag collection (``layouts/<x>.yaml``)."""
        return f'layouts/{self.layout_name or self.name}.yaml'

    @property
    def faults_file(self):
        """Return the faults file name relative to the bag collection ('' without faults)."""
        return f'layouts/{self.name}_faults.yaml' if self.faults else ''

    @property
    def topics(self):
        """Return the topic names of the run, in bag order."""
        return (ODOM_TOPIC,) if self.odometry else (SPEED_TOPIC, POSITION_TOPIC)


@dataclass(frozen=True)
class RunRecord:
    """A simulated run: its spec, start stamp (ns), samples in log-time order, faults, dropouts.

    ``dropped``: {topic: stamps (ns) of the samples that dropped out}; ``counts``: {topic:
    messages}.
    """

    spec: RunSpec
    start_ns: int
    samples: tuple
    faults: tuple
    dropped: dict
    counts: dict

    @property
    def duration_s(self):
        """Return the run's duration in s (the profile's)."""
        return self.spec.profile.duration_s


def start_time_ns(iso_utc):
    """Return an ISO 8601 UTC time ('2026-03-02T07:30:00Z') as int ns since the epoch."""
    when = datetime.datetime.fromisoformat(iso_utc.replace('Z', '+00:00'))
    if when.tzinfo is None:
        raise ValueError(f'{iso_utc!r} has no time zone')
    delta = when - datetime.datetime(1970, 1, 1, tzinfo=datetime.timezone.utc)
    return (delta.days * 86400 + delta.seconds) * NS + delta.microseconds * 1000


def _rng(seed, purpose):
    """Return the random.Random stream of one run seed and one purpose (int)."""
    return random.Random(seed * 1000 + purpose)


def _stream(spec, topic, start_ns, rngs):
    """Return the samples of one topic in stamp order (before dropouts and faults)."""
    clock = spec.speed if topic == SPEED_TOPIC else spec.position
    t = sample_times_ns(spec.profile.duration_s, clock.rate_hz, clock.phase_s, clock.jitter_s,
                        rngs['clock', topic])
    speed = chainage = [None] * len(t)
    if topic in (SPEED_TOPIC, ODOM_TOPIC):
        speed = measure_speed(spec.profile, t, spec.speed, rngs['speed', topic]).tolist()
    if topic in (POSITION_TOPIC, ODOM_TOPIC):
        chainage = measure_position(spec.profile, t, spec.position,
                                    rngs['position', topic]).tolist()
    tr = spec.transport
    latency = np.round(_uniform(rngs['latency', topic], len(t), tr.latency_min_s,
                                tr.latency_max_s) * NS).astype(np.int64)
    stamps = (start_ns + t).tolist()
    logs = (start_ns + t + latency).tolist()
    return [Sample(topic, s, lg, TRACK_FRAME, v, x)
            for s, lg, v, x in zip(stamps, logs, speed, chainage)]


def _drop(samples, count, start_ns, duration_s, keep_out, rng):
    """Remove ``count`` random samples away from the ends and from ``keep_out`` windows (ns).

    Returns (kept samples, dropped stamps).
    """
    guard = round(_DROPOUT_GUARD_S * NS)
    end_ns = start_ns + round(duration_s * NS)
    eligible = [i for i, s in enumerate(samples)
                if start_ns + guard <= s.stamp_ns <= end_ns - guard
                and not any(lo <= s.stamp_ns <= hi for lo, hi in keep_out)]
    chosen = set()
    for _ in range(100 * count):
        if len(chosen) >= min(count, len(eligible)):
            break
        i = eligible[int(rng.random() * len(eligible))]
        if i - 1 not in chosen and i + 1 not in chosen:   # single missing samples
            chosen.add(i)
    kept = [s for i, s in enumerate(samples) if i not in chosen]
    return kept, tuple(samples[i].stamp_ns for i in sorted(chosen))


def _first_at(samples, stamp_ns, used):
    """Return the index of the first sample stamped at or after ``stamp_ns`` (not yet used)."""
    for i, s in enumerate(samples):
        if s.stamp_ns >= stamp_ns:
            if i in used:
                raise ValueError(f'two faults hit the sample stamped {s.stamp_ns}')
            used.add(i)
            return i
    raise ValueError(f'no sample at or after {stamp_ns} ns')


def _inject(streams, specs, start_ns, ticks_per_m):
    """Apply fault ``specs`` to ``streams`` ({topic: [Sample]}) in place; returns the Faults."""
    faults = []
    for f in specs:                                        # gaps first: they remove samples
        if f.kind != 'gap':
            continue
        lo = start_ns + round(f.t_s * NS)
        hi = lo + round(f.value * NS)
        for topic in streams:
            streams[topic] = [s for s in streams[topic] if not lo <= s.stamp_ns < hi]
        faults.append(Fault('gap', f.topic, f.t_s, lo, float(f.value), f.note))
    used = {topic: set() for topic in streams}
    for f in specs:
        if f.kind == 'gap':
            continue
        if f.kind not in _FAULT_KINDS:
            raise ValueError(f'unknown fault kind {f.kind!r}')
        samples = streams[f.topic]
        i = _first_at(samples, start_ns + round(f.t_s * NS), used[f.topic])
        s = samples[i]
        value = float(f.value)
        if f.kind == 'nan':
            field = 'speed_mps' if f.topic == SPEED_TOPIC else 'chainage_m'
            samples[i] = dataclasses.replace(s, **{field: math.nan})
        elif f.kind == 'absurd_speed':
            samples[i] = dataclasses.replace(s, speed_mps=value)
        elif f.kind == 'wrong_frame':
            samples[i] = dataclasses.replace(s, frame_id=f.note)
        elif f.kind == 'position_jump':
            for k in range(i, len(samples)):
                moved = float(quantise(samples[k].chainage_m + value, ticks_per_m))
                samples[k] = dataclasses.replace(samples[k], chainage_m=moved)
        elif f.kind == 'out_of_order':
            later = samples[i + int(value)]
            samples[i] = dataclasses.replace(s, log_ns=later.log_ns + 700_000)
            value = (samples[i].log_ns - s.stamp_ns) / NS
        faults.append(Fault(f.kind, f.topic, (s.stamp_ns - start_ns) / NS, s.stamp_ns, value,
                            f.note))
    return tuple(sorted(faults, key=lambda x: (x.stamp_ns, x.topic, x.kind)))


def simulate(spec):
    """Return the :class:`RunRecord` of one run: its samples in log-time order and its faults."""
    start_ns = start_time_ns(spec.start_utc)
    order = {t: k for k, t in enumerate(spec.topics)}
    rngs = {}
    for k, topic in enumerate(spec.topics):
        for m, purpose in enumerate(('clock', 'speed', 'position', 'latency', 'dropout')):
            rngs[purpose, topic] = _rng(spec.seed, 10 * k + m)
    streams = {topic: _stream(spec, topic, start_ns, rngs) for topic in spec.topics}
    keep_out = []
    for f in spec.faults:
        lo = start_ns + round((f.t_s - 0.5) * NS)
        hi = start_ns + round((f.t_s + 0.5 + (f.value if f.kind == 'gap' else 0.0)) * NS)
        keep_out.append((lo, hi))
    dropped = {}
    for topic in spec.topics:
        count = (spec.position if topic != SPEED_TOPIC else spec.speed).dropouts
        streams[topic], dropped[topic] = _drop(streams[topic], count, start_ns,
                                               spec.profile.duration_s, keep_out,
                                               rngs['dropout', topic])
    faults = _inject(streams, spec.faults, start_ns, spec.position.ticks_per_m)
    samples = sorted((s for topic in spec.topics for s in streams[topic]),
                     key=lambda s: (s.log_ns, order[s.topic], s.stamp_ns))
    counts = {topic: len(streams[topic]) for topic in spec.topics}
    return RunRecord(spec, start_ns, tuple(samples), faults, dropped, counts)


# ---------------------------------------------------------------------------------------------
# writing


def _prepare_bag_dir(bag_dir):
    """Empty an existing bag directory (only metadata.yaml and .mcap files); returns nothing."""
    bag = Path(bag_dir)
    if not bag.exists():
        return
    if not bag.is_dir():
        raise BagError(f'{bag}: exists and is not a directory')
    files = list(bag.iterdir())
    foreign = [p.name for p in files if not (p.is_file() and (p.name in _BAG_FILES
                                                               or p.suffix == '.mcap'))]
    if foreign:
        raise BagError(f'{bag}: not a bag directory (holds {", ".join(sorted(foreign))}), '
                       'not overwriting')
    for p in files:
        p.unlink()


def write_run(bag_dir, samples, *, speed_var=0.0, position_var=0.0, custom_data=None,
              progress=False, desc=None):
    """Write ``samples`` (log-time order) as a rosbag2 MCAP bag; returns {topic: messages}.

    An existing bag directory is replaced; ``speed_var`` (m^2/s^2) and ``position_var`` (m^2)
    fill the /odom covariances.  The file is deterministic (no wall-clock time).
    """
    samples = list(samples)
    topics = [t for t in TOPIC_TYPES if any(s.topic == t for s in samples)]
    _prepare_bag_dir(bag_dir)
    counts = dict.fromkeys(topics, 0)
    writer = BagWriter(bag_dir, flush_period_s=None, ros_distro=ROS_DISTRO,
                       custom_data=custom_data)
    with writer:
        for topic in topics:
            type_name = TOPIC_TYPES[topic]
            writer.add_topic(topic, type_name, PUBLISHER_QOS, type_description_hash(type_name))
        iterator = samples
        if progress:
            from tqdm import tqdm
            iterator = tqdm(samples, desc=desc or Path(bag_dir).name, unit='msg', leave=False)
        for s in iterator:
            writer.write(s.topic, encode_sample(s, speed_var, position_var), s.log_ns,
                         s.stamp_ns)
            counts[s.topic] += 1
    return counts


def layout_yaml(spec):
    """Return the track layout YAML text of a run (floating-slab sections, chainage in m).

    Format: ``sections: [{name, start_m, end_m, joint_m}]``, as the predictor's layout_file.
    """
    lines = [f'# Track layout of the bag {spec.name} (written by fst_ros.sim.trainrun).',
             f'# Floating-slab sections, chainage in m; slab length {SLAB_LENGTH_M:g} m; joint_m '
             '= chainage of one slab joint.',
             'sections:']
    for sec in spec.sections:
        lines += [f'- name: {sec.name}', f'  start_m: {float(sec.start_m)!r}',
                  f'  end_m: {float(sec.end_m)!r}', f'  joint_m: {float(sec.joint_m)!r}']
    return '\n'.join(lines) + '\n'


def faults_yaml(record):
    """Return the YAML text listing a run's injected faults (times in s and int ns)."""
    head = (f'# Faults injected into the bag {record.spec.name} (fst_ros.sim.trainrun).\n'
            '# t_s: seconds after start_ns of the sample hit (gap: its start); value: nan -,\n'
            '# absurd_speed m/s, position_jump m (kept to the end), gap length s,\n'
            '# out_of_order delivery delay s; note: the wrong frame_id.\n')
    doc = {'run': record.spec.name, 'start_ns': record.start_ns,
           'faults': [f.as_dict() for f in record.faults]}
    return head + yaml.safe_dump(doc, sort_keys=False, default_flow_style=False)


def _rate_text(hz):
    """Return a rate as '20 Hz'."""
    return f'{hz:g} Hz'


def _fault_label(fault):
    """Return a short description of a fault's kind, topic and size (for the README)."""
    kind, value = fault.kind, fault.value
    text = {'nan': 'NaN', 'absurd_speed': f'speed {value:g} m/s',
            'wrong_frame': f"frame_id '{fault.note}'", 'position_jump': f'{value:+g} m jump',
            'out_of_order': 'out-of-order stamp', 'gap': f'{value:g} s gap'}[kind]
    return f'{text} on {fault.topic}' if fault.topic != '*' else f'{text} on every topic'


def summary_line(record):
    """Return the README bullet (wrapped at 99 columns) describing one bag."""
    spec, prof = record.spec, record.spec.profile
    parts = [f'`{spec.name}/`: {spec.description}; {record.duration_s:.1f} s, chainage '
             f'{prof.x0_m:.0f} to {prof.end_x_m:.0f} m ({prof.distance_m:.0f} m), max '
             f'{prof.max_speed_mps * 3.6:.1f} km/h, |a| <= {prof.max_accel_mps2:.2f} m/s^2, '
             f'jerk <= {prof.max_jerk_mps3:.2f} m/s^3']
    if spec.odometry:
        parts.append(f'`/odom` Odometry {_rate_text(spec.position.rate_hz)} '
                     f'({record.counts[ODOM_TOPIC]} msgs)')
    else:
        parts.append(f'`/speed` TwistStamped {_rate_text(spec.speed.rate_hz)} '
                     f'({record.counts[SPEED_TOPIC]} msgs), `/position` PointStamped '
                     f'{_rate_text(spec.position.rate_hz)} ({record.counts[POSITION_TOPIC]} '
                     'msgs)')
    drops = sum(len(v) for v in record.dropped.values())
    parts.append(f'{sum(record.counts.values())} messages, {drops} single dropouts')
    slabs = ', '.join(f'{s.name} {s.start_m:.0f}-{s.end_m:.0f} m' for s in spec.sections)
    parts.append(f'floating slab {slabs} (`{spec.layout_file}`)')
    if record.faults:
        groups = {}
        for f in record.faults:
            groups.setdefault(_fault_label(f), []).append(f'{f.t_s:.2f}')
        listed = '; '.join(f'{label} at {", ".join(times)} s' for label, times in groups.items())
        parts.append(f'faults (`{spec.faults_file}`): {listed}')
    text = '- ' + '; '.join(parts) + '.'
    return textwrap.fill(text, width=99, subsequent_indent='  ', break_on_hyphens=False,
                         break_long_words=False)


# ---------------------------------------------------------------------------------------------
# the bundled runs


def _underground():
    """Return the metro station-to-station run (stations at 120 m and 1620 m)."""
    profile = (ProfileBuilder(120.0).hold(20.0).change_speed(20.0, 1.0, 0.8)
               .stop_at(1620.0, 1.0, 0.8).hold(20.0).build())
    sections = (LayoutSection('fst_underground', 450.0, 1152.0, 450.0),)
    return profile, sections


def run_specs():
    """Return the bundled runs as {name: RunSpec} (in writing order)."""
    metro, metro_sections = _underground()
    metro_balises = (120.0, 620.0, 1120.0, 1605.0)
    hs = (ProfileBuilder(20000.0, 290 / 3.6).hold(2.0).change_speed(300 / 3.6, 0.2, 0.3)
          .cruise_to(24800.0).build())
    faulty = (ProfileBuilder(5000.0).hold(10.0).change_speed(60 / 3.6, 1.1, 0.9)
              .stop_at(5900.0, 1.0, 0.9).hold(10.0).build())
    specs = [
        RunSpec('underground_run',
                'metro station-to-station run, 20 s dwell, 0 to 72 km/h, cruise, service '
                'braking (1.0 m/s^2) to the next station, 20 s dwell',
                '2026-03-02T07:30:00Z', metro, metro_sections,
                SpeedSensor(rate_hz=20.0, phase_s=0.0137),
                PositionSensor(rate_hz=25.0, phase_s=0.0311, balises_m=metro_balises),
                seed=1),
        RunSpec('underground_run_odom',
                'the underground run (same profile) as one odometry topic',
                '2026-03-02T07:30:00Z', metro, metro_sections,
                SpeedSensor(rate_hz=10.0),
                PositionSensor(rate_hz=10.0, phase_s=0.0213, balises_m=metro_balises),
                odometry=True, layout_name='underground_run', seed=2),
        RunSpec('high_speed_run',
                'high-speed run entering at 290 km/h, 0.2 m/s^2 to 300 km/h, cruising over '
                '3 km of floating slab',
                '2026-03-02T09:12:00Z', hs,
                (LayoutSection('fst_high_speed', 21500.0, 24500.0, 21500.0),),
                SpeedSensor(rate_hz=20.0, phase_s=0.0071, noise_mps=0.05, ticks_per_mps=36.0,
                            scale_error=-0.0003, min_speed_mps=0.1),
                PositionSensor(rate_hz=50.0, phase_s=0.0093, noise_m=0.1, scale_error=-0.0003,
                               balises_m=(21000.0, 22000.0, 23000.0, 24000.0)),
                seed=3),
        RunSpec('faulty_run',
                'short metro run with deliberate faults, 10 s dwell, 0 to 60 km/h, braking '
                'to a stop, 10 s dwell',
                '2026-03-02T16:45:00Z', faulty,
                (LayoutSection('fst_faulty', 5030.0, 5870.0, 5030.0),),
                SpeedSensor(rate_hz=20.0, phase_s=0.0137),
                PositionSensor(rate_hz=10.0, phase_s=0.0289, balises_m=(5000.0, 5450.0,
                                                                         5890.0)),
                faults=(
                    FaultSpec('nan', SPEED_TOPIC, 14.0),
                    FaultSpec('nan', SPEED_TOPIC, 14.04),
                    FaultSpec('wrong_frame', SPEED_TOPIC, 18.0, note='map'),
                    FaultSpec('nan', POSITION_TOPIC, 22.0),
                    FaultSpec('out_of_order', SPEED_TOPIC, 30.0, 3),
                    FaultSpec('wrong_frame', POSITION_TOPIC, 33.0, note='map'),
                    FaultSpec('position_jump', POSITION_TOPIC, 36.0, 25.0),
                    FaultSpec('absurd_speed', SPEED_TOPIC, 39.0, 900.0),
                    FaultSpec('nan', SPEED_TOPIC, 41.0),
                    FaultSpec('out_of_order', POSITION_TOPIC, 44.0, 2),
                    FaultSpec('nan', POSITION_TOPIC, 47.5),
                    FaultSpec('gap', '*', 52.0, 2.0),
                    FaultSpec('out_of_order', SPEED_TOPIC, 58.0, 3),
                ),
                seed=4),
    ]
    return {s.name: s for s in specs}


def make_bags(out_dir='bags', only=None, progress=False):
    """Write the bundled bags, layouts and faults under ``out_dir``; returns {name: RunRecord}.

    ``only``: names to write (default all of :func:`run_specs`).
    """
    specs = run_specs()
    names = list(specs) if not only else list(only)
    unknown = sorted(set(names) - set(specs))
    if unknown:
        raise ValueError(f'unknown runs {unknown} (known: {", ".join(specs)})')
    out = Path(out_dir)
    (out / 'layouts').mkdir(parents=True, exist_ok=True)
    records = {}
    for name in names:
        spec = specs[name]
        record = simulate(spec)
        custom = {'generator': 'fst_ros.sim.trainrun', 'run': name, 'seed': str(spec.seed),
                  'layout': spec.layout_file}
        counts = write_run(out / name, record.samples, speed_var=spec.speed.noise_mps ** 2,
                           position_var=spec.position.noise_m ** 2, custom_data=custom,
                           progress=progress, desc=name)
        if counts != record.counts:
            raise BagError(f'{name}: wrote {counts}, simulated {record.counts}')
        (out / spec.layout_file).write_text(layout_yaml(spec))
        if spec.faults:
            (out / spec.faults_file).write_text(faults_yaml(record))
        records[name] = record
    return records


def main(args=None):
    """Command line: write the bundled bags (``--out DIR``, ``--only NAME``); returns the exit
    code (2: the output directory cannot be written)."""
    names = list(run_specs())
    parser = argparse.ArgumentParser(
        prog='fst-make-bags',
        description='Write the bundled simulated train runs as rosbag2 MCAP bags, with their '
                    'track layouts (and fault lists) under OUT/layouts/. Deterministic: the '
                    'same command writes byte-identical files.')
    parser.add_argument('--out', default='bags', help='output directory (default: bags)')
    parser.add_argument('--only', action='append', choices=names, metavar='NAME',
                        help=f'write only this run (repeatable): {", ".join(names)}')
    parser.add_argument('--no-progress', action='store_true', help='no progress bars')
    opts = parser.parse_args(args)
    from fst_ros.outputs import out_dir
    from fst_ros.paramset import ParameterError
    try:
        out_dir(opts.out)
    except ParameterError as exc:
        print(f'fst-make-bags: {exc}', file=sys.stderr)
        return 2
    records = make_bags(opts.out, opts.only, progress=not opts.no_progress)
    for record in records.values():
        size = sum(p.stat().st_size for p in (Path(opts.out) / record.spec.name).iterdir())
        print(f'{Path(opts.out) / record.spec.name}: {size / 1e6:.2f} MB')
        print(summary_line(record))
    return 0


if __name__ == '__main__':
    sys.exit(main())
