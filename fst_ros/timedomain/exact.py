"""Closed-form and quadrature reference solutions of the UNIFORM (continuous-slab) track.

These are the exact solutions the FE simulator is checked against; they are derived here
independently of any other solver of the package.

Static point load P (downward) on the rail of the infinite two-beam track: Fourier transform
in x (``y = 1/(2 pi) int Y(xi) exp(i xi x) d xi``) turns the beam equations into

    (EI1 xi^4 + k1) Y1 - k1 Y2 = P,    -k1 Y1 + (EI2 xi^4 + k1 + k2) Y2 = 0,

so ``Y1 = P (EI2 s + k1 + k2) / D(s)``, ``Y2 = P k1 / D(s)`` with ``s = xi^4`` and
``D(s) = EI1 EI2 s^2 + (EI1 (k1 + k2) + EI2 k1) s + k1 k2``. The discriminant of D is positive,
so D has two negative roots ``s_j = -4 beta_j^4``; partial fractions in s and the residue
integral

    1/(2 pi) int exp(i xi x) / (xi^4 + 4 beta^4) d xi
        = exp(-beta |x|) (cos(beta x) + sin(beta |x|)) / (8 beta^3)

(the beam-on-elastic-foundation Green's function) give the deflections in closed form. For
``EI2 = 0`` D is linear in s and the rail sits on the series stiffness k1 k2 / (k1 + k2).

Moving constant load P at speed v (steady state, moving coordinate ``r = x - v t``): d/dt ->
``-i xi v`` in the same transform, and the deflection under the load is a wavenumber integral
evaluated by adaptive quadrature (:func:`moving_load_deflection`).
"""
from __future__ import annotations

import math

import numpy as np
from scipy import integrate


def bef_green(x, beta):
    """Green's function of EI y'''' + 4 EI beta^4 y = EI delta(x) in 1/m^3 (per unit EI):
    exp(-beta |x|) (cos(beta x) + sin(beta |x|)) / (8 beta^3) at ``x`` [m], beta [1/m]."""
    ax = np.abs(np.asarray(x, dtype=float))
    return np.exp(-beta * ax) * (np.cos(beta * ax) + np.sin(beta * ax)) / (8.0 * beta**3)


def _static_terms(track):
    """Partial-fraction terms [(A1, A2, beta)] with y1 = P sum A1 G, y2 = P sum A2 G."""
    EI1, EI2, k1, k2 = track.EI1, track.EI2, track.k1, track.k2
    if EI2 == 0.0:
        keff = k1 * k2 / (k1 + k2)
        beta = (keff / (4.0 * EI1)) ** 0.25
        return [(1.0 / EI1, k1 / ((k1 + k2) * EI1), beta)]
    a = EI1 * EI2
    b = EI1 * (k1 + k2) + EI2 * k1
    c = k1 * k2
    disc = math.sqrt(b * b - 4.0 * a * c)
    roots = ((-b + disc) / (2.0 * a), (-b - disc) / (2.0 * a))
    terms = []
    for j, s in enumerate(roots):
        other = roots[1 - j]
        A1 = (EI2 * s + k1 + k2) / (a * (s - other))
        A2 = k1 / (a * (s - other))
        terms.append((A1, A2, (-s / 4.0) ** 0.25))
    return terms


def static_rail_deflection(track, x, load=1.0):
    """Static rail deflection [m] (positive downward) of the infinite continuous-slab track at
    ``x`` [m] from a downward point force ``load`` [N] on the rail at x = 0."""
    return load * sum(A1 * bef_green(x, beta) for A1, _, beta in _static_terms(track))


def static_slab_deflection(track, x, load=1.0):
    """Static slab deflection [m] (positive downward) of the infinite continuous-slab track at
    ``x`` [m] from a downward point force ``load`` [N] on the rail at x = 0."""
    return load * sum(A2 * bef_green(x, beta) for _, A2, beta in _static_terms(track))


def static_symbol(track, xi):
    """Wavenumber-domain static rail deflection Y1(xi) [m^2] per unit load (for checks)."""
    s = np.asarray(xi, dtype=float) ** 4
    d = ((track.EI1 * s + track.k1) * (track.EI2 * s + track.k1 + track.k2) - track.k1**2)
    return (track.EI2 * s + track.k1 + track.k2) / d


def moving_load_symbol(track, xi, speed):
    """Wavenumber-domain rail and slab deflections (Y1, Y2) [m^2] per unit load of a constant
    load moving at ``speed`` [m/s] on the infinite continuous-slab track (complex arrays)."""
    xi = np.asarray(xi, dtype=float)
    iw = -1j * xi * speed  # d/dt in the moving frame
    pad = track.k1 + track.c1 * iw
    a11 = track.EI1 * xi**4 + track.m1 * iw**2 + pad
    a22 = track.EI2 * xi**4 + track.m2 * iw**2 + pad + track.k2 + track.c2 * iw
    det = a11 * a22 - pad * pad
    return a22 / det, pad / det


def moving_load_deflection(track, speed, r=0.0, load=1.0, which='rail'):
    """Steady-state deflection [m] (positive downward) of the rail or slab at distance ``r``
    [m] ahead of a downward constant point force ``load`` [N] moving at ``speed`` [m/s] on the
    infinite continuous-slab track (wavenumber integral by adaptive quadrature; about 1e-12
    relative under the load, r = 0, and 1e-7 of the peak elsewhere)."""
    k = 0 if which == 'rail' else 1
    scale = max((track.k1 / track.EI1) ** 0.25, 1e-3)

    def part(xi, name):
        y = moving_load_symbol(track, xi, speed)[k]
        return y.real if name == 'real' else y.imag

    def integrand(xi):
        return (moving_load_symbol(track, xi, speed)[k] * np.exp(1j * xi * r)).real

    # Y(-xi) = conj(Y(xi)): y = (1/pi) int_0^inf Re(Y e^{i xi r}) d xi
    breaks = scale * np.array([0.0, 0.1, 0.3, 1.0, 3.0, 10.0, 30.0, 100.0])
    tiny = 1e-14 * scale * abs(moving_load_symbol(track, 0.0, speed)[k])
    total = 0.0
    for lo, hi in zip(breaks[:-1], breaks[1:]):
        total += integrate.quad(integrand, lo, hi, limit=400, epsabs=tiny, epsrel=1e-12)[0]
    if r == 0.0:
        total += integrate.quad(part, breaks[-1], np.inf, args=('real',), limit=400,
                                epsabs=0.0, epsrel=1e-10)[0]
    else:  # oscillatory tail: Fourier-weighted quadrature (QAWF)
        total += integrate.quad(part, breaks[-1], np.inf, args=('real',), weight='cos',
                                wvar=abs(r))[0]
        total -= math.copysign(1.0, r) * integrate.quad(
            part, breaks[-1], np.inf, args=('imag',), weight='sin', wvar=abs(r))[0]
    return load * total / math.pi
