"""Figures 2 and 4 of Hussein & Hunt (2004) as CSV + PNG: ``fst-track-figures --out DIR``.

Fig. 2: rail displacement under a constant moving load over one slab at 1, 80, 150, 300 km/h.
Fig. 4: rail displacement under a harmonic moving load at 40 km/h, 5/10/20/30 Hz, by the
Periodic-Fourier method and by phase modification of the stationary-load model.
Displacements are per unit load (nm/N = 1e-9 m/N), positive downward, against the position of
the load measured from a slab joint.
"""
from __future__ import annotations

import math

import numpy as np

from fst_ros.track import periodic_fourier as pf
from fst_ros.track import stationary

FIG2_SPEEDS_KMH = (1.0, 80.0, 150.0, 300.0)
FIG4_SPEED_KMH = 40.0
FIG4_FREQS_HZ = (5.0, 10.0, 20.0, 30.0)
NM = 1e9


def constant_load_profiles(track, speeds_kmh=FIG2_SPEEDS_KMH, n=121, progress=None):
    """Positions s (m) over one slab and rail displacement (m/N) under a unit constant load."""
    s = np.linspace(0.0, track.L, n)
    rows = []
    for v in speeds_kmh:
        rows.append(pf.moving_load_response(track, v / 3.6, 0.0, s).value.real)
        if progress:
            progress()
    return s, np.array(rows)


def harmonic_load_histories(track, speed_kmh=FIG4_SPEED_KMH, freqs_hz=FIG4_FREQS_HZ,
                            n_slabs=2, n=1201, progress=None):
    """Position x (m) of the load and rail displacement (m/N) under it, both methods.

    Returns x and two arrays (n_freqs, n): Re[exp(i w0 t) w(v t)] by the Periodic-Fourier
    method and the same with the stationary receptance (phase modification).
    """
    v = speed_kmh / 3.6
    x = np.linspace(0.0, n_slabs * track.L, n)
    s = np.mod(x, track.L)
    moving, modified = [], []
    for f in freqs_hz:
        w0 = 2.0 * math.pi * f
        phase = np.exp(1j * w0 * x / v)
        moving.append((phase * pf.moving_load_response(track, v, w0, s).value).real)
        modified.append((phase * stationary.phase_modified_response(track, v, w0, s)).real)
        if progress:
            progress()
    return x, np.array(moving), np.array(modified)
