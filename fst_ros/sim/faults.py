"""What goes wrong on the way: single dropouts and deliberately injected faults.

A few samples of each topic drop out at random (:func:`drop_samples`), never near the ends of
the run nor near a fault (:func:`keep_out_windows`).  Faults (:class:`FaultSpec`, applied ones
reported as :class:`Fault`, :func:`inject_faults`): NaN samples, an absurd speed, a wrong
frame_id, a persistent position jump, an outage gap on every topic, and out-of-order stamps
(a sample delivered late, after newer ones, as a delayed retransmission).  Stamps are int ns
since the epoch; the other quantities SI.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from fst_ros.sim.sensors import NS, SPEED_TOPIC, quantise

__all__ = ['DROPOUT_GUARD_S', 'FAULT_KINDS', 'Fault', 'FaultSpec', 'drop_samples',
           'inject_faults', 'keep_out_windows']

FAULT_KINDS = ('nan', 'absurd_speed', 'wrong_frame', 'position_jump', 'out_of_order', 'gap')
#: no dropout within this many s of the run's ends or of a fault
DROPOUT_GUARD_S = 1.0
#: an out-of-order sample arrives this long after the newer sample it was held behind, ns
_LATE_NS = 700_000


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


def keep_out_windows(specs, start_ns):
    """Return the stamp windows in which no sample may drop out: 0.5 s around each fault.

    Parameters
    ----------
    specs : sequence of FaultSpec
        The faults of the run (a gap's window covers the whole gap).
    start_ns : int
        Stamp of the run start, ns since the epoch.

    Returns
    -------
    list of (int, int)
        Closed windows (first, last stamp), ns since the epoch.
    """
    windows = []
    for f in specs:
        lo = start_ns + round((f.t_s - 0.5) * NS)
        hi = start_ns + round((f.t_s + 0.5 + (f.value if f.kind == 'gap' else 0.0)) * NS)
        windows.append((lo, hi))
    return windows


def drop_samples(samples, count, start_ns, duration_s, keep_out, rng):
    """Remove single samples at random, away from the run's ends and the ``keep_out`` windows.

    Parameters
    ----------
    samples : list of fst_ros.sim.sensors.Sample
        One topic's samples in stamp order.
    count : int
        How many to drop (fewer if not enough are eligible); never two neighbours.
    start_ns : int
        Stamp of the run start, ns since the epoch.
    duration_s : float
        Length of the run, s.
    keep_out : sequence of (int, int)
        Stamp windows (ns) to leave alone, see :func:`keep_out_windows`.
    rng : random.Random
        The stream of this topic's dropouts.

    Returns
    -------
    kept : list of Sample
    dropped : tuple of int
        Stamps (ns) of the samples dropped, increasing.
    """
    guard = round(DROPOUT_GUARD_S * NS)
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


def inject_faults(streams, specs, start_ns, ticks_per_m):
    """Apply faults to the samples of every topic, in place.

    Gaps go first (they remove samples); every other fault hits the first sample of its
    topic stamped at or after its time, and no sample is hit twice.

    Parameters
    ----------
    streams : dict of str to list of fst_ros.sim.sensors.Sample
        {topic: samples in stamp order}; the lists are replaced or changed.
    specs : sequence of FaultSpec
        The faults to inject.
    start_ns : int
        Stamp of the run start, ns since the epoch.
    ticks_per_m : float
        Quantisation of the position sensor (a jumped chainage stays on its ticks).

    Returns
    -------
    tuple of Fault
        The faults applied, in (stamp, topic, kind) order.
    """
    faults = []
    for f in specs:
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
        if f.kind not in FAULT_KINDS:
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
            samples[i] = dataclasses.replace(s, log_ns=later.log_ns + _LATE_NS)
            value = (samples[i].log_ns - s.stamp_ns) / NS
        faults.append(Fault(f.kind, f.topic, (s.stamp_ns - start_ns) / NS, s.stamp_ns, value,
                            f.note))
    return tuple(sorted(faults, key=lambda x: (x.stamp_ns, x.topic, x.kind)))
