"""Closed-form response of the infinite *uniform* two-beam track (continuous slab, no joints).

For a moving harmonic load ``exp(i w0 t) delta(x - v t)`` on the rail, the steady response at a
distance r ahead of the load (r < 0 behind) is ``exp(i w0 t) g(r)`` with the wavenumber integral

    g(r) = 1/(2 pi) * integral over kappa of  N(kappa) / Delta(kappa) * exp(-i kappa r),
    Delta = (EI1 k^4 + K1 - m1 W^2)(EI2 k^4 + K1 + K2 - m2 W^2) - K1^2,   W = w0 + v kappa,

N = EI2 k^4 + K1 + K2 - m2 W^2 for the rail and N = K1 for the slab. N and Delta are
polynomials in kappa, so the integral is evaluated exactly by residues: for r >= 0 the contour
closes in the lower half-plane, for r < 0 in the upper one. This is the reference for the
Periodic-Fourier solver's continuous-slab option and for the stationary model (v = 0).
Units: m/N; displacement and load positive downward; time factor exp(+i w t).
"""
from __future__ import annotations

import numpy as np
from numpy.polynomial import Polynomial


def _polynomials(track, omega0, speed):
    """Numerators (rail, slab) and the denominator Delta as polynomials in kappa (rad/m)."""
    W = Polynomial([omega0, speed])
    K1 = track.k1 + 1j * track.c1 * W
    K2 = track.k2 + 1j * track.c2 * W
    k4 = Polynomial([0, 0, 0, 0, 1])
    d1 = track.EI1 * k4 + K1 - track.m1 * W ** 2
    d2 = track.EI2 * k4 + K1 + K2 - track.m2 * W ** 2
    delta = d1 * d2 - K1 ** 2
    return d2, K1, delta.trim()


def _roots(poly, scale):
    """Roots of a polynomial in kappa, found on the scaled variable kappa/scale and polished."""
    coef = poly.coef * scale ** np.arange(poly.coef.size)
    coef = coef / np.abs(coef).max()
    z = Polynomial(coef).roots() * scale
    dpoly = poly.deriv()
    for _ in range(3):  # Newton polish on the unscaled polynomial
        z = z - poly(z) / dpoly(z)
    return z


def point_receptance(track, r, *, omega0=0.0, speed=0.0, component='rail'):
    """Displacement g(r) (m/N, complex) at distance r (m) ahead of a unit moving harmonic load.

    ``component`` is 'rail' or 'slab'; omega0 in rad/s, speed in m/s (>= 0).
    """
    num_rail, num_slab, delta = _polynomials(track, float(omega0), float(speed))
    num = {'rail': num_rail, 'slab': num_slab}[component]
    num = num if isinstance(num, Polynomial) else Polynomial([num])
    scale = (track.k1 / track.EI1) ** 0.25
    kk = _roots(delta, scale)
    return residue_sum(kk, num(kk) / delta.deriv()(kk), r)


def residue_sum(kk, res, r):
    """The wavenumber integral (1/2 pi) int N/Delta exp(-i kappa r) dkappa by residues, at r
    (m): roots kk (rad/m) of Delta and residues ``res = N(kk) / Delta'(kk)``; for r >= 0 the
    contour closes below (Im kk < 0), for r < 0 above."""
    r = np.asarray(r, dtype=float)
    lower = kk.imag < 0.0
    rr = r[..., None]
    # exponents of the roots not used on a side are masked before exp (no overflow)
    e_ahead = np.exp(np.where(lower, -1j * kk * np.maximum(rr, 0.0), 0.0))
    e_behind = np.exp(np.where(~lower, -1j * kk * np.minimum(rr, 0.0), 0.0))
    g_ahead = -1j * np.sum(np.where(lower, res * e_ahead, 0.0), axis=-1)
    g_behind = 1j * np.sum(np.where(~lower, res * e_behind, 0.0), axis=-1)
    return np.where(r >= 0.0, g_ahead, g_behind)


def wavenumber_roots(track, *, omega0=0.0, speed=0.0):
    """Complex wavenumbers (rad/m) where Delta(kappa) = 0 for the moving harmonic load."""
    return _roots(_polynomials(track, float(omega0), float(speed))[2],
                  (track.k1 / track.EI1) ** 0.25)
