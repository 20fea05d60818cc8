"""Closed forms on uniform (jointless) track: the continuous slab and direct fixation.

**Cross-section transmissibility.** Integrating the beam equations over the whole track (or
over one free slab: its end moments and shears vanish) leaves the rigid cross-section: the
total force on the invert per unit rail load at frequency w is

    floating slab:    T(w) = K1 K2 / ((K1 - m1 w^2)(K1 + K2 - m2 w^2) - K1^2)
    direct fixation:  T(w) = K1 / (K1 - m1 w^2)

(K1 = k1 + i w c1, K2 = k2 + i w c2): bending stiffness and slab joints drop out, so the
joints change the total force on the invert only through the contact force they produce
(:func:`fst_ros.invert.bearing.total_invert_transfer` confirms T[m, n] = delta_mn T(w_n)).

**Direct fixation** is the same rail (EI1, m1) on the same pads (k1, c1) fixed to the rigid
invert (no slab). Its moving-load receptance follows by residues like
:func:`fst_ros.track.continuous.point_receptance` with the quartic
``EI1 kappa^4 + K1 - m1 W^2`` (W = w0 + v kappa).

**Roughness force** of a vehicle on uniform track: ``F = (I - V (A + I/kH))^-1 V r`` with
``A_ij = alpha(a_i - a_j)`` the moving receptance between wheelsets and ``r_j = exp(i k a_j)``
(:func:`uniform_transfer_lines`), the closed form the Periodic-Fourier coupling reduces to.

Units: N, m, s; T dimensionless (N on the invert per N of rail load), alpha in m/N.
"""
from __future__ import annotations

import math

import numpy as np
from numpy.polynomial import Polynomial

from fst_ros.track import continuous
from fst_ros.vehicle.train import VehicleModel

KINDS = ('slab', 'direct')


def transmissibility(track, omega, kind='slab'):
    """Total force on the invert per unit rail load at omega (rad/s), complex (module doc).

    ``kind`` 'slab' (floating slab, discrete or continuous: the same) or 'direct' (direct
    fixation: the rail's pads on the invert).
    """
    omega = np.asarray(omega, dtype=float)
    K1 = track.k1 + 1j * omega * track.c1
    if kind == 'direct':
        return K1 / (K1 - track.m1 * omega ** 2)
    if kind != 'slab':
        raise ValueError(f'kind must be one of {KINDS}, got {kind!r}')
    K2 = track.k2 + 1j * omega * track.c2
    return K1 * K2 / ((K1 - track.m1 * omega ** 2) * (K1 + K2 - track.m2 * omega ** 2) - K1 ** 2)


def direct_fixation_receptance(track, r, *, omega0=0.0, speed=0.0):
    """Rail displacement g(r) (m/N, complex) at r (m) ahead of a unit moving harmonic load on
    direct fixation (rail EI1, m1 on pads k1, c1 on the rigid invert); omega0 rad/s, speed
    m/s (>= 0)."""
    W = Polynomial([float(omega0), float(speed)])
    K1 = track.k1 + 1j * track.c1 * W
    delta = (track.EI1 * Polynomial([0, 0, 0, 0, 1]) + K1 - track.m1 * W ** 2).trim()
    kk = continuous._roots(delta, (track.k1 / track.EI1) ** 0.25)
    return continuous.residue_sum(kk, 1.0 / delta.deriv()(kk), r)


def uniform_receptance(track, r, *, omega0=0.0, speed=0.0, kind='slab'):
    """Moving-load rail receptance (m/N) of the continuous slab ('slab': the closed form of
    :mod:`fst_ros.track.continuous`) or of direct fixation ('direct') at r (m)."""
    if kind == 'direct':
        return direct_fixation_receptance(track, r, omega0=omega0, speed=speed)
    if kind != 'slab':
        raise ValueError(f'kind must be one of {KINDS}, got {kind!r}')
    return continuous.point_receptance(track, r, omega0=omega0, speed=speed)


def uniform_transfer_lines(track, train, speed, k, *, kind='slab'):
    """Contact force per unit roughness amplitude on uniform track: (n_c, n_w) complex, N/m.

    A rail roughness ``Re exp(i k x)`` (m, k rad/m > 0) drives wheelset j's force
    ``Re F[c, j] exp(i k x_1)`` over wheelset 1's chainage x_1 (one line, no harmonics on
    uniform track), F = (I - V (A + I/kH))^-1 V r (module docstring).
    """
    model = VehicleModel.from_params(train)
    k = np.atleast_1d(np.asarray(k, dtype=float))
    speed = float(speed)
    a = model.offsets
    n = a.size
    out = np.zeros((k.size, n), dtype=complex)
    if speed <= 0.0:
        return out
    V = model.contact_stiffness(k * speed)                           # (n_c, n, n)
    d = a[:, None] - a[None, :]
    comp = 0.0 if model.kH is None else 1.0 / model.kH
    for c, kc in enumerate(k):
        A = uniform_receptance(track, d, omega0=kc * speed, speed=speed, kind=kind)
        A = A + comp * np.eye(n)
        r = np.exp(1j * kc * a)
        out[c] = np.linalg.solve(np.eye(n) - V[c] @ A, V[c] @ r)
    return out


def sdof_transmissibility(track, omega):
    """Force transmissibility (k2 + i w c2) / (k2 + i w c2 - (m1 + m2) w^2) of the track mass
    on its bearings (the stiff rail-and-slab limit); resonance sqrt(k2 / (m1 + m2)) / 2 pi Hz."""
    omega = np.asarray(omega, dtype=float)
    K2 = track.k2 + 1j * omega * track.c2
    return K2 / (K2 - (track.m1 + track.m2) * omega ** 2)


def track_on_bearings_hz(track):
    """sqrt(k2 / (m1 + m2)) / 2 pi: the resonance of the track mass on its bearings, Hz."""
    return math.sqrt(track.k2 / (track.m1 + track.m2)) / (2.0 * math.pi)
