"""One simulated run: what defines it (:class:`RunSpec`) and what it gives (:class:`RunRecord`).

:func:`simulate` samples each topic on its sensor's clock, measures, adds the transport
latency (bag log time = header stamp + 0.5 to 3 ms; publish time = stamp), drops a few single
samples, injects the faults and merges the topics in log-time order.

Determinism: every random number comes from a :class:`random.Random` seeded per run and per
(topic, purpose) (:func:`_rng`), so a run is the same in every process and on every platform.
Stamps are int ns since the Unix epoch, counted from the run's ``start_utc``.
"""
from __future__ import annotations

import datetime
import random
from dataclasses import dataclass

from fst_ros.sim.faults import drop_samples, inject_faults, keep_out_windows
from fst_ros.sim.kinematics import KinematicProfile
from fst_ros.sim.sensors import (NS, ODOM_TOPIC, POSITION_TOPIC, SPEED_TOPIC, TRACK_FRAME,
                                 PositionSensor, Sample, SpeedSensor, Transport, latency_ns,
                                 measure_position, measure_speed, sample_times_ns)

__all__ = ['RunRecord', 'RunSpec', 'simulate', 'start_time_ns']

#: the random streams of one topic, in the order of their seeds
_PURPOSES = ('clock', 'speed', 'position', 'latency', 'dropout')


@dataclass(frozen=True)
class RunSpec:
    """Everything that defines one bag: truth, sensors, layout, faults, epoch and seed.

    ``start_utc``: ISO 8601 time of t = 0 (the stamps' epoch); ``sections``:
    :class:`fst_ros.track.layout.Section` s of floating slab; ``odometry``: one ``/odom``
    topic on the position sensor's clock (speed read there with the speed sensor's noise
    model) instead of ``/speed`` + ``/position``; ``faults``:
    :class:`fst_ros.sim.faults.FaultSpec` s; ``layout_name``: layout file to share (default:
    the run's name).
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
        """Return the layout file name, relative to the bag collection (``tracks/<x>.yaml``)."""
        return f'tracks/{self.layout_name or self.name}.yaml'

    @property
    def faults_file(self):
        """Return the faults file name relative to the bag collection ('' without faults)."""
        return f'tracks/{self.name}_faults.yaml' if self.faults else ''

    @property
    def topics(self):
        """Return the topic names of the run, in bag order."""
        return (ODOM_TOPIC,) if self.odometry else (SPEED_TOPIC, POSITION_TOPIC)


@dataclass(frozen=True)
class RunRecord:
    """A simulated run: its spec, start stamp (ns), samples in log-time order, faults, dropouts.

    ``faults``: the :class:`fst_ros.sim.faults.Fault` s applied; ``dropped``: {topic: stamps
    (ns) of the samples that dropped out}; ``counts``: {topic: messages}.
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
    """Return an ISO 8601 UTC time as int ns since the Unix epoch.

    Parameters
    ----------
    iso_utc : str
        With a time zone, e.g. '2026-03-02T07:30:00Z'.

    Returns
    -------
    int
    """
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
    latency = latency_ns(spec.transport, len(t), rngs['latency', topic])
    stamps = (start_ns + t).tolist()
    logs = (start_ns + t + latency).tolist()
    return [Sample(topic, s, lg, TRACK_FRAME, v, x)
            for s, lg, v, x in zip(stamps, logs, speed, chainage)]


def simulate(spec):
    """Simulate one run.

    Parameters
    ----------
    spec : RunSpec

    Returns
    -------
    RunRecord
        Its samples in log-time order (ties: topic order, then stamp), faults and dropouts.
    """
    start_ns = start_time_ns(spec.start_utc)
    order = {t: k for k, t in enumerate(spec.topics)}
    rngs = {}
    for k, topic in enumerate(spec.topics):
        for m, purpose in enumerate(_PURPOSES):
            rngs[purpose, topic] = _rng(spec.seed, 10 * k + m)
    streams = {topic: _stream(spec, topic, start_ns, rngs) for topic in spec.topics}
    keep_out = keep_out_windows(spec.faults, start_ns)
    dropped = {}
    for topic in spec.topics:
        count = (spec.position if topic != SPEED_TOPIC else spec.speed).dropouts
        streams[topic], dropped[topic] = drop_samples(streams[topic], count, start_ns,
                                                      spec.profile.duration_s, keep_out,
                                                      rngs['dropout', topic])
    faults = inject_faults(streams, spec.faults, start_ns, spec.position.ticks_per_m)
    samples = sorted((s for topic in spec.topics for s in streams[topic]),
                     key=lambda s: (s.log_ns, order[s.topic], s.stamp_ns))
    counts = {topic: len(streams[topic]) for topic in spec.topics}
    return RunRecord(spec, start_ns, tuple(samples), faults, dropped, counts)
