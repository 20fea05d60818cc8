"""Dynamic magnification factor against speed (Hussein & Hunt 2004, Fig. 6): ``fst-dmf``.

For each speed the rail receptance H(v) is computed once and the half vehicle is coupled for
every requested suspension damping ratio (H does not depend on the vehicle). Writes
``dmf_vs_speed.csv`` (speed, damping ratio, max and min contact force over (M1+M2) g, the
estimated truncation error) and ``dmf_vs_speed.png`` with the speeds where a multiple of the
slab-passing frequency v/L meets a natural frequency of the vehicle on the track.
"""
from __future__ import annotations

import math

import numpy as np

from fst_ros.track import stationary
from fst_ros.track.sweep import receptance_sweep
from fst_ros.vehicle.coupling import solve_periodic, truncation_errors
from fst_ros.vehicle.coupling import vehicle_dynamic_stiffness
from fst_ros.vehicle.table import choose_S



def vehicle_track_resonances(track, vehicle, *, f_max_hz=60.0, n=1200, position=None):
    """Natural frequencies (Hz) of the vehicle on the track, as peaks of the contact-force
    transfer |1 / (1 - V(w) alpha(w))| with alpha the stationary point receptance of the track
    at ``position`` (m from a joint; default mid-slab)."""
    x0 = track.L / 2 if position is None else position
    f = np.linspace(f_max_hz / n, f_max_hz, n)
    alpha = np.array([stationary.StationaryModel(track, 2 * math.pi * fi).receptance(x0)
                      for fi in f])
    T = np.abs(1.0 / (1.0 - vehicle_dynamic_stiffness(vehicle, 2 * math.pi * f) * alpha))
    peaks = [i for i in range(1, n - 1) if T[i] > T[i - 1] and T[i] >= T[i + 1]]
    return [float(f[i]) for i in peaks]


def resonance_speeds(frequencies_hz, L, v_max, n_max=6):
    """(speed m/s, harmonic n, f Hz) where n v / L = f, for speeds up to v_max."""
    out = []
    for f in frequencies_hz:
        for n in range(1, n_max + 1):
            v = f * L / n
            if v <= v_max:
                out.append((v, n, f))
    return sorted(out)


def dmf_curves(track, vehicle, speeds, zetas, *, S=None, tol=1e-4, workers=None,
               progress=None):
    """DMF (max, min) for every speed (m/s) and damping ratio; returns a dict of arrays.

    Keys: 'speeds', 'zetas', 'dmf_max', 'dmf_min' (shape (n_zeta, n_speed)),
    'truncation' (same shape, estimated force truncation error / W), 'S'.
    """
    speeds = np.asarray(speeds, dtype=float)
    if S is None:
        S = max(choose_S(track, vehicle.replace(zeta=z), speeds, tol, workers=workers)[0]
                for z in zetas)
    H, *_ = receptance_sweep(track, speeds, S, workers=workers, progress=progress)
    out = {k: np.zeros((len(zetas), speeds.size)) for k in ('dmf_max', 'dmf_min',
                                                              'truncation')}
    dS = max(1, S // 4)
    for iz, z in enumerate(zetas):
        veh = vehicle.replace(zeta=z)
        for k, v in enumerate(speeds):
            sol = solve_periodic(veh, H[k, 0], v, track.L)
            out['dmf_max'][iz, k], out['dmf_min'][iz, k] = sol.dmf()
            out['truncation'][iz, k] = truncation_errors(veh, H[k, 0], v, track.L,
                                                         [S - dS])[0]
    out.update(speeds=speeds, zetas=np.asarray(zetas, dtype=float), S=S)
    return out
