"""Speed profiles of the moving wheel: constant speed, then optional constant acceleration.

The wheel position is integrated in closed form from the profile, so it is exact at every time
step (no accumulation of integration error).
"""
from __future__ import annotations

import math
from dataclasses import dataclass


def kmh(speed_kmh):
    """Speed in m/s for a speed in km/h."""
    return speed_kmh / 3.6


@dataclass(frozen=True)
class SpeedProfile:
    """Wheel speed profile, SI units.

    Constant speed ``v0`` [m/s] until ``t_accel`` [s], then constant acceleration ``accel``
    [m/s^2] (negative: braking) until the speed reaches ``v_final`` [m/s] (default: 0 when
    braking, unbounded when accelerating), then constant speed again. The wheel starts at
    ``x0`` [m] at t = 0 and moves in +x.
    """

    v0: float
    accel: float = 0.0
    t_accel: float = 0.0
    v_final: float | None = None
    x0: float = 0.0

    def __post_init__(self):
        if self.v0 < 0.0:
            raise ValueError(f'v0 must be >= 0 m/s, got {self.v0}')
        if self.v_final is not None and self.v_final < 0.0:
            raise ValueError(f'v_final must be >= 0 m/s, got {self.v_final}')
        if self.t_accel < 0.0:
            raise ValueError(f't_accel must be >= 0 s, got {self.t_accel}')
        if self.accel == 0.0 and self.v0 == 0.0:
            raise ValueError('the wheel never moves (v0 = 0 and accel = 0)')

    @property
    def constant(self):
        """True for a constant-speed profile."""
        return self.accel == 0.0 or self.ramp_time() == 0.0

    def end_speed(self):
        """Speed in m/s at the end of the acceleration phase (inf when unbounded)."""
        if self.accel < 0.0:
            return 0.0 if self.v_final is None else min(self.v_final, self.v0)
        if self.accel > 0.0:
            return math.inf if self.v_final is None else max(self.v_final, self.v0)
        return self.v0

    def ramp_time(self):
        """Duration in s of the acceleration phase (0 without one, inf when unbounded)."""
        if self.accel == 0.0:
            return 0.0
        return (self.end_speed() - self.v0) / self.accel

    def speed(self, t):
        """Wheel speed in m/s at time ``t`` [s]."""
        if self.accel == 0.0 or t <= self.t_accel:
            return self.v0
        tau = min(t - self.t_accel, self.ramp_time())
        return self.v0 + self.accel * tau

    def acceleration(self, t):
        """Wheel acceleration in m/s^2 at time ``t`` [s] (negative when braking)."""
        if self.accel == 0.0 or t <= self.t_accel:
            return 0.0
        return self.accel if t - self.t_accel < self.ramp_time() else 0.0

    def position(self, t):
        """Wheel position x in m at time ``t`` [s] (exact integral of the speed)."""
        if self.accel == 0.0 or t <= self.t_accel:
            return self.x0 + self.v0 * t
        x = self.x0 + self.v0 * self.t_accel
        tau = t - self.t_accel
        ramp = self.ramp_time()
        if tau <= ramp:
            return x + self.v0 * tau + 0.5 * self.accel * tau * tau
        x += self.v0 * ramp + 0.5 * self.accel * ramp * ramp
        return x + self.end_speed() * (tau - ramp)

    def stop_time(self):
        """Time in s at which the wheel stops (inf when it never does)."""
        if self.end_speed() == 0.0 and self.accel < 0.0:
            return self.t_accel + self.ramp_time()
        return math.inf

    def max_speed(self, t_end):
        """Highest speed in m/s over [0, t_end] s (the speed is monotonic)."""
        return max(self.speed(0.0), self.speed(t_end))
