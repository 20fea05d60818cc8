"""Free waves of the two-beam track (rail on pads on slab on bearings) at one frequency.

Both beams are Euler-Bernoulli beams; in the frequency domain (time factor exp(i*omega*t)) the
homogeneous equations

    EI1 y1'''' + (K1 - m1 w^2) y1 - K1 y2 = 0
    EI2 y2'''' + (K1 + K2 - m2 w^2) y2 - K1 y1 = 0,   K1 = k1 + i w c1,  K2 = k2 + i w c2,

have solutions y = u exp(lam x) with lam^4 = mu a root of a quadratic: 8 waves (4 when the slab
has no bending stiffness, EI2 = 0, and the slab equation is algebraic). To keep every wave
bounded on an interval [0, ell], waves are *scaled*: a wave growing with x (Re lam > 0) is
referred to the right end, ``exp(lam (x - ell))``, a decaying one to the left end,
``exp(lam x)``. All functions are vectorised over arrays of frequency.
"""
from __future__ import annotations

import numpy as np


def layer_impedances(track, omega):
    """Complex pad and bearing stiffnesses K1, K2 per unit length (N/m^2) at omega (rad/s)."""
    omega = np.asarray(omega, dtype=float)
    K1 = track.k1 + 1j * omega * track.c1
    K2 = track.k2 + 1j * omega * track.c2
    return K1, K2


def diagonal_terms(track, omega):
    """Terms a1 = K1 - m1 w^2 and a2 = K1 + K2 - m2 w^2 of the beam equations (N/m^2)."""
    K1, K2 = layer_impedances(track, omega)
    omega = np.asarray(omega, dtype=float)
    return K1, K1 - track.m1 * omega ** 2, K1 + K2 - track.m2 * omega ** 2


def n_waves(track):
    """Number of free waves of the track cross-section: 8, or 4 when EI2 == 0."""
    return 8 if track.EI2 > 0.0 else 4


def wave_roots(track, omega):
    """Free-wave exponents and mode shapes of the two-beam track at frequency omega (rad/s).

    Returns
    -------
    lam : complex ndarray, shape omega.shape + (nw,)
        Exponents (1/m) of the waves exp(lam x), nw = :func:`n_waves`.
    u : complex ndarray, shape omega.shape + (2, nw)
        Mode shapes: u[..., 0, j] rail and u[..., 1, j] slab amplitude of wave j, scaled so
        that the larger of the two has modulus 1.
    """
    K1, a1, a2 = diagonal_terms(track, omega)
    if track.EI2 > 0.0:
        p = a1 / track.EI1
        q = a2 / track.EI2
        r = K1 ** 2 / (track.EI1 * track.EI2)
        mid = -0.5 * (p + q)
        disc = np.sqrt((0.5 * (p - q)) ** 2 + r)
        big = np.where(np.abs(mid + disc) >= np.abs(mid - disc), mid + disc, mid - disc)
        small = (p * q - r) / big          # product of the roots: avoids cancellation
        mu = np.stack([big, small], axis=-1)                      # (..., 2)
    else:
        mu = (-(a1 - K1 ** 2 / a2) / track.EI1)[..., None]      # rail on the slab layer
    root = np.power(mu.astype(complex), 0.25)                       # (..., nmu)
    turns = np.array([1.0, 1j, -1.0, -1j])
    lam = (root[..., :, None] * turns).reshape(root.shape[:-1] + (-1,))
    mu_w = np.repeat(mu, 4, axis=-1)
    u = _mode_shapes(track, K1[..., None], a1[..., None], a2[..., None], mu_w)
    return lam, u


def _mode_shapes(track, K1, a1, a2, mu):
    """Rail/slab amplitudes (..., 2, nw) of the waves with lam^4 = mu, max modulus 1."""
    if track.EI2 > 0.0:
        # null vector of [[EI1 mu + a1, -K1], [-K1, EI2 mu + a2]] from either row
        v_rail_row = np.stack([K1 * np.ones_like(mu), track.EI1 * mu + a1], axis=-2)
        v_slab_row = np.stack([track.EI2 * mu + a2, K1 * np.ones_like(mu)], axis=-2)
        n1 = np.abs(v_rail_row).max(axis=-2)
        n2 = np.abs(v_slab_row).max(axis=-2)
        v = np.where((n1 >= n2)[..., None, :], v_rail_row, v_slab_row)
    else:
        v = np.stack([np.ones_like(mu), K1 / a2 * np.ones_like(mu)], axis=-2)
    return v / np.abs(v).max(axis=-2, keepdims=True)


def wave_reference(lam, length):
    """Reference abscissa (m) of each scaled wave on [0, length]: length if Re lam > 0 else 0."""
    return np.where(lam.real > 0.0, length, 0.0)


def scaled_wave(lam, x, x_ref):
    """Values exp(lam (x - x_ref)) of scaled waves, broadcast over lam, x and x_ref."""
    return np.exp(lam * (x - x_ref))
