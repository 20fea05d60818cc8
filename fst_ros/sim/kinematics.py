"""The true motion of a train: piecewise-constant jerk, evaluated exactly.

Jerk is constant on each segment, so acceleration is piecewise linear (jerk-limited), speed
piecewise quadratic and chainage piecewise cubic; chainage is the exact integral of speed.
:func:`speed_change` gives the classic jerk-limited trapezoid (or triangle) of acceleration;
:class:`ProfileBuilder` chains dwells, speed changes, cruises and stops placed exactly at a
chainage into a :class:`KinematicProfile`.  SI units: s, m, m/s, m/s^2, m/s^3.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ['KinematicProfile', 'ProfileBuilder', 'Trajectory', 'speed_change',
           'speed_change_distance']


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
        # one row per segment start and one for the end: t s, distance m, v m/s, a m/s^2, j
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
        """Return the exact state at given times.

        Parameters
        ----------
        t_s : float or array_like
            Times in s from the start of the profile (before 0: the initial speed, no
            acceleration; after the end: the final speed).

        Returns
        -------
        x, v, a, j : numpy.ndarray
            Chainage m, speed m/s, acceleration m/s^2 and jerk m/s^3, signed along increasing
            chainage, one value per time.
        """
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
        """Return the true :class:`Trajectory` every ``dt_s`` s over the whole profile.

        Parameters
        ----------
        dt_s : float
            Time step in s; the end of the profile is always included.

        Returns
        -------
        Trajectory
        """
        n = int(math.floor(self.duration_s / dt_s + 1e-9)) + 1
        t = np.arange(n) * dt_s
        if t[-1] < self.duration_s:
            t = np.append(t, self.duration_s)
        return Trajectory(t, *self.state(t))


def speed_change(v_from_mps, v_to_mps, accel_mps2, jerk_mps3):
    """Return the segments of a jerk-limited speed change.

    The acceleration ramps at ``jerk_mps3`` to at most ``accel_mps2``, holds, and ramps back to
    zero (a trapezoid; a triangle when the change is too small to reach ``accel_mps2``).

    Parameters
    ----------
    v_from_mps, v_to_mps : float
        Speed magnitudes before and after, m/s.
    accel_mps2 : float
        Acceleration (or deceleration) limit, m/s^2, > 0.
    jerk_mps3 : float
        Jerk limit, m/s^3, > 0.

    Returns
    -------
    tuple of (float, float)
        ((duration s, jerk m/s^3), ...) as :class:`KinematicProfile` takes them; () when the
        speeds are equal.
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
    """Return the distance in m run during :func:`speed_change` (mean speed x duration).

    Parameters are those of :func:`speed_change`.
    """
    duration = sum(d for d, _ in speed_change(v_from_mps, v_to_mps, accel_mps2, jerk_mps3))
    return (float(v_from_mps) + float(v_to_mps)) / 2 * duration


class ProfileBuilder:
    """Build a :class:`KinematicProfile` phase by phase (dwell, speed changes, cruise, stop).

    Every phase starts and ends with zero acceleration; speeds are magnitudes along the
    direction of travel (m/s), chainages in m.  Each phase method returns the builder, so
    phases chain: ``ProfileBuilder(120.0).hold(20.0).change_speed(20.0, 1.0, 0.8)...``.

    Parameters
    ----------
    x0_m : float
        Chainage at the start, m.
    v0_mps : float
        Speed at the start, m/s (>= 0).
    direction : int
        +1 towards increasing chainage, -1 towards decreasing.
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
