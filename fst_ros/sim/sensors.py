"""What the train's sensors report: clocks, noise, quantisation, transport and the samples.

Each sensor samples on its own clock (rate, phase, timing jitter), so the topics are never
aligned.  The tachometer (:class:`SpeedSensor`) has a wheel-diameter (scale) error, Gaussian
noise (clipped at 4 sigma) and quantisation to encoder ticks, and reads exactly 0 below its
minimum detectable speed (no pulses at standstill).  The position (:class:`PositionSensor`,
odometry + balise fusion) carries the same scale error as a drift growing with the distance
run since the last balise, reset to zero when the train passes a balise (a small step), plus
Gaussian noise and 1 cm quantisation.  :class:`Transport` adds the receive latency.

Every random number is drawn with ``random.Random.random()`` only (its sequence is guaranteed
across Python versions; numpy's Generator streams may change between numpy versions).  Times
are int ns (from the run start for sample times, since the Unix epoch for stamps); everything
else is SI.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fst_ros.msgs.topics import CHILD_FRAME, TOPICS, TRACK_FRAME

__all__ = ['CHILD_FRAME', 'NS', 'ODOM_TOPIC', 'POSITION_TOPIC', 'PositionSensor',
           'SPEED_TOPIC', 'Sample', 'SpeedSensor', 'TRACK_FRAME', 'Transport', 'gaussian',
           'latency_ns', 'measure_position', 'measure_speed', 'quantise', 'sample_times_ns',
           'uniform']

NS = 1_000_000_000
#: the topics of the bags, as recorded (under the root namespace)
SPEED_TOPIC = TOPICS['speed'].absolute
POSITION_TOPIC = TOPICS['position'].absolute
ODOM_TOPIC = TOPICS['odometry'].absolute
_CLIP_SIGMA = 4.0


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
    counts as one); ``balises_m`` are chainages (m) where the drift resets to zero;
    ``dropouts`` samples go missing.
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


@dataclass(frozen=True)
class Sample:
    """One message: topic, stamps (int ns since the epoch), frame, speed m/s, chainage m.

    ``stamp_ns`` is the header stamp (the sample time), ``log_ns`` the bag log (receive) time;
    ``speed_mps`` is set for ``/speed`` and ``/odom``, ``chainage_m`` for ``/position`` and
    ``/odom`` (else None).
    """

    topic: str
    stamp_ns: int
    log_ns: int
    frame_id: str = TRACK_FRAME
    speed_mps: float | None = None
    chainage_m: float | None = None


def gaussian(rng, n, clip=_CLIP_SIGMA):
    """Return standard normal numbers drawn with ``rng.random()`` only (Box-Muller).

    Parameters
    ----------
    rng : random.Random
        The stream to draw from (two draws per pair of numbers).
    n : int
        How many numbers.
    clip : float
        Clip at +-``clip`` (standard deviations).

    Returns
    -------
    numpy.ndarray
        ``n`` floats.
    """
    out = np.empty(n)
    for i in range(0, n, 2):
        u1, u2 = 1.0 - rng.random(), rng.random()
        r = math.sqrt(-2.0 * math.log(u1))
        out[i] = r * math.cos(2 * math.pi * u2)
        if i + 1 < n:
            out[i + 1] = r * math.sin(2 * math.pi * u2)
    return np.clip(out, -clip, clip)


def uniform(rng, n, low, high):
    """Return ``n`` uniform numbers in [low, high) drawn with ``rng.random()`` (numpy array)."""
    return low + (high - low) * np.array([rng.random() for _ in range(n)])


def quantise(values, ticks_per_unit):
    """Return ``values`` rounded to the nearest 1/``ticks_per_unit`` (same unit; -0 -> 0).

    Parameters
    ----------
    values : float or array_like
        The readings (m/s, m, ...).
    ticks_per_unit : float
        Encoder ticks per unit of ``values`` (100 per m: 1 cm steps).

    Returns
    -------
    numpy.ndarray
    """
    return np.round(np.asarray(values, dtype=float) * ticks_per_unit) / ticks_per_unit + 0.0


def sample_times_ns(duration_s, rate_hz, phase_s, jitter_s, rng):
    """Return the sample times of one sensor clock.

    Parameters
    ----------
    duration_s : float
        Length of the run, s; times outside [0, duration] are left out.
    rate_hz : float
        Nominal sample rate, Hz.
    phase_s : float
        Time of the first nominal sample after the run start, s.
    jitter_s : float
        Standard deviation of the timing jitter, s (Gaussian, clipped at 3 sigma).
    rng : random.Random
        The stream of this clock's jitter.

    Returns
    -------
    numpy.ndarray of int64
        Strictly increasing sample times in ns from the run start.
    """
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
    """Return the tachometer readings at given times.

    Parameters
    ----------
    profile : fst_ros.sim.kinematics.KinematicProfile
        The true motion.
    t_ns : array_like of int
        Sample times in ns from the run start.
    sensor : SpeedSensor
        Scale error, noise, quantisation and minimum detectable speed.
    rng : random.Random
        The stream of the noise.

    Returns
    -------
    numpy.ndarray
        Speeds in m/s, signed along increasing chainage; exactly 0 where the true speed is
        below ``sensor.min_speed_mps``.
    """
    _, v, _, _ = profile.state(np.asarray(t_ns) / NS)
    noisy = v * (1.0 + sensor.scale_error) + sensor.noise_mps * gaussian(rng, len(v))
    out = quantise(noisy, sensor.ticks_per_mps)
    return np.where(np.abs(v) < sensor.min_speed_mps, 0.0, out)


def measure_position(profile, t_ns, sensor, rng):
    """Return the measured chainages at given times (drift reset at balises, noise, ticks).

    Parameters
    ----------
    profile : fst_ros.sim.kinematics.KinematicProfile
        The true motion.
    t_ns : array_like of int
        Sample times in ns from the run start.
    sensor : PositionSensor
        Drift (scale error), balises, noise and quantisation.
    rng : random.Random
        The stream of the noise.

    Returns
    -------
    numpy.ndarray
        Chainages in m.
    """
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


def latency_ns(transport, n, rng):
    """Return ``n`` receive latencies (int64 ns) of ``transport`` drawn from ``rng``."""
    return np.round(uniform(rng, n, transport.latency_min_s, transport.latency_max_s)
                    * NS).astype(np.int64)
