"""Post-processing of FE runs: periodic steady state on the slab phase, dynamic magnification.

At constant speed the response after the transient is periodic in the slab phase
``s = x mod L`` (joints at x = j L). :func:`steady_state_cycle` takes the last complete slab
periods of a run, averages them bin by bin on the phase and reports how much consecutive
periods still differ (the transient residual).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import trapezoid

FIELDS = ('force', 'rail', 'slab', 'z1', 'z2')


@dataclass
class SteadyCycle:
    """Periodic steady state against the slab phase (SI units, displacements positive
    downward, force positive compressive).

    phase : mean slab phase s [m] in [0, L) of the samples in each bin (with the default
    binning, one sample per period, the exact sample phases); force [N], rail / slab
    displacement under the wheel [m], z1 / z2 sprung / unsprung displacement [m]: per-bin means
    over the used periods.
    periodicity : max over bins of |force(last period) - force(previous period)| / weight [-]
    (transient residual; 0 when only one period is used). x_start / x_end [m]: the window.
    """

    phase: np.ndarray
    force: np.ndarray
    rail: np.ndarray
    slab: np.ndarray
    z1: np.ndarray
    z2: np.ndarray
    n_periods: int
    periodicity: float
    speed: float
    weight: float
    slab_length: float
    x_start: float
    x_end: float

    def dmf(self):
        """(max force, min force) / weight of the binned cycle [-]."""
        return float(self.force.max() / self.weight), float(self.force.min() / self.weight)


def steady_window(result, n_periods=2):
    """Boolean mask of the samples in the last ``n_periods`` complete slab periods of a run
    (from joint to joint) and the window (x_start, x_end) in m."""
    L = result.slab_length
    j_end = math.floor(result.x[-1] / L + 1e-9)
    j_start = j_end - int(n_periods)
    if j_start * L < result.x[0] - 1e-9 or n_periods < 1:
        raise ValueError(f'the run covers fewer than {n_periods} complete slab periods')
    x_start, x_end = j_start * L, j_end * L
    tol = 1e-9 * L
    mask = (result.x >= x_start - tol) & (result.x < x_end - tol)
    return mask, x_start, x_end


def steady_state_cycle(result, n_periods=2, n_bins=None, speed_tol=1e-9):
    """Periodic steady state of a constant-speed run: per-bin means over the last
    ``n_periods`` complete slab periods on ``n_bins`` equal phase bins (default: the samples
    of one period, i.e. no averaging within a period); returns a SteadyCycle."""
    mask, x_start, x_end = steady_window(result, n_periods)
    speed = result.v[mask]
    if np.ptp(speed) > speed_tol * max(abs(speed.max()), 1.0):
        raise ValueError('the speed is not constant over the steady-state window')
    L = result.slab_length
    period = np.floor((result.x[mask] - x_start) / L + 1e-9).astype(int)
    period = np.clip(period, 0, n_periods - 1)
    phase = result.x[mask] - x_start - period * L
    if n_bins is None:
        n_bins = max(int(np.sum(period == n_periods - 1)), 1)
    width = L / n_bins
    bins = np.clip(np.floor(phase / width + 1e-6).astype(int), 0, n_bins - 1)
    counts = np.bincount(bins, minlength=n_bins)
    if np.any(counts == 0):
        raise ValueError(f'{n_bins} phase bins are finer than the samples of the run')
    means = {}
    for name in FIELDS:
        values = getattr(result, name)[mask]
        means[name] = np.bincount(bins, weights=values, minlength=n_bins) / counts
    periodicity = 0.0
    if n_periods >= 2:
        per = []
        for k in (n_periods - 2, n_periods - 1):
            sel = period == k
            c = np.bincount(bins[sel], minlength=n_bins)
            f = np.bincount(bins[sel], weights=result.force[mask][sel], minlength=n_bins)
            per.append(f / np.maximum(c, 1))
        periodicity = float(np.max(np.abs(per[1] - per[0])) / result.weight)
    bin_phase = np.bincount(bins, weights=phase, minlength=n_bins) / counts
    return SteadyCycle(phase=bin_phase, n_periods=int(n_periods),
                       periodicity=periodicity, speed=float(speed.mean()),
                       weight=result.weight, slab_length=L, x_start=x_start, x_end=x_end,
                       **means)


def dmf(result, n_periods=2):
    """Dynamic magnification factors (max force, min force) / ((M1 + M2) g) [-] over the
    samples of the last ``n_periods`` complete slab periods (the steady-state part)."""
    mask, _, _ = steady_window(result, n_periods)
    f = result.force[mask]
    return float(f.max() / result.weight), float(f.min() / result.weight)


def mean_force(result, n_periods=2):
    """Trapezoidal time mean of the contact force [N] over the last ``n_periods`` complete
    slab periods (equals (M1 + M2) g in a periodic steady state)."""
    mask, _, _ = steady_window(result, n_periods)
    idx = np.flatnonzero(mask)
    idx = np.append(idx, idx[-1] + 1) if idx[-1] + 1 < len(result.t) else idx
    t, f = result.t[idx], result.force[idx]
    return float(trapezoid(f, t) / (t[-1] - t[0]))
