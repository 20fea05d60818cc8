"""Bearing force on the invert per unit moving harmonic load, by the Periodic-Fourier method.

The load ``exp(i (w0 + w_n) t) delta(x - v t)`` (w_n = 2 pi n v / L) has the unit solution
``Y_n(x; xi)`` of :func:`fst_ros.track.periodic_fourier.solve_nodes` (Floquet:
``Y_n(x + L) = exp(-i xi L) Y_n(x)``) and the displacement

    y(x, t) = exp(i w0 t) / (2 pi) * integral of Y_n(x; xi) exp(i xi v t) dxi,

Omega = w0 + v xi at the node xi. The bearings' force on the invert is
``q = (k2 + i c2 Omega) y2`` per node, so slab 0 (``0 <= x < L`` from a joint) carries

    F_0(t) = exp(i (w0 + w_n) t) G_n(s),   s = v t (the load's position from the joint),
    G_n(s) = exp(-2 pi i n s / L) / (2 pi) * integral of B_n(xi) exp(i xi s) dxi,
    B_n(xi) = (k2 + i c2 Omega) * integral over the slab of Y_n(x; xi) dx,

and slab j the same with ``s - j L`` (the track is periodic). A load at ``v t + a`` gives
``G_n(v t + a)``: a time shift. B_n is exact (the slab integral of exponentials), G_n one
xi-integral per position, summed Filon-fashion for all positions on shared nodes
(:func:`fst_ros.track.cross.filon_sums`); it never divides by v (v = 0 is the stationary load).

**The whole invert.** Summed over all slabs, ``sum_j exp(-i xi j L) = (2 pi / L) sum_m
delta(xi - 2 pi m / L)`` (Poisson), so the total force on the invert has the lines

    sum_j F_j(t) = sum_m T[m, n] exp(i (w0 + w_m) t),   T[m, n] = B_n(2 pi m / L) / L,

exact, without quadrature (:func:`total_invert_transfer`): the unit problem at a periodic
(Floquet factor 1) node. A load at ``v t + a`` multiplies T[m, n] by ``exp(2 pi i (m - n) a /
L)``. On the continuous slab only m = n remains; at w0 = 0, v = 0 ``T[0, 0] = 1`` (statics).

Units: G and T are N of bearing force per N of load (dimensionless), q in N/m per N; the
bearing force is downward on the invert (positive when the slab presses on it).
"""
from __future__ import annotations

import math

import numpy as np

from fst_ros.track import periodic_fourier as pf
from fst_ros.track.cross import filon_sums
from fst_ros.track.quadrature import integrate_real_line, relative_max_norm
from fst_ros.track.waves import layer_impedances, wave_reference

#: load positions closer than this (m) to 0 take the plain Gauss-Kronrod sums
POSITION_RESOLUTION = 1e-9


def bearing_impedance(track, omega):
    """Bearing stiffness ``k2 + i c2 omega`` (N/m^2, complex) at omega (rad/s)."""
    return layer_impedances(track, omega)[1]


def mean_exp(z):
    """(exp(z) - 1) / z with the limit 1 at z = 0 (complex, elementwise)."""
    z = np.asarray(z, dtype=complex)
    small = np.abs(z) < 1e-12
    return np.where(small, 1.0 + 0.5 * z, np.expm1(z) / np.where(small, 1.0, z))


def slab_integrals(track, sol):
    """Integral over one slab (0 <= x < L) of the slab displacement Y2_n(x; xi): (N, Nn) m.

    ``sol`` is a node solution of :func:`~fst_ros.track.periodic_fourier.solve_nodes` (unit
    travelling rail load exp(-i kappa x) N/m). Exact: the particular part is
    ``p exp(-i kappa x)``, each free wave ``u exp(lam (x - x_ref))``.
    """
    L = track.L
    out = sol.part[:, 1, :] * L * mean_exp(-1j * sol.kappa * L)
    if sol.coef is not None:
        xref = wave_reference(sol.lam, L)                         # (N, nw): 0 or L
        # decaying waves (x_ref = 0): L (e^{lam L} - 1)/(lam L); growing (x_ref = L): the same
        # with -lam; both bounded by L
        sign = np.where(xref > 0.0, -1.0, 1.0)
        waves = sol.u[:, 1, :] * L * mean_exp(sign * sol.lam * L)   # (N, nw)
        out = out + np.matmul(waves[:, None, :], sol.coef)[:, 0, :]
    return out


def slab_force_density(track, sol, speed, omega0):
    """B_n(xi) (N, Nn): bearing force of the slab per unit travelling load (module docstring)."""
    omega = omega0 + speed * sol.xi
    return bearing_impedance(track, omega)[:, None] * slab_integrals(track, sol)


def slab_force_receptance(track, speed, s, *, omega0=0.0, harmonics=(0,), settings=None,
                          progress=None):
    """Total bearing force of one slab against the position of a moving harmonic load.

    Parameters
    ----------
    track : TrackParams
    speed : float
        Load speed v, m/s (>= 0; 0 is a stationary load).
    s : array_like, shape (Q,)
        Positions of the load from the left joint of the slab, m (negative: before the slab).
    omega0 : float
        Load frequency w0, rad/s.
    harmonics : sequence of int, length Nn
        Load harmonics n: the load ``exp(i (w0 + 2 pi n v / L) t) delta(x - v t)``.
    settings : QuadratureSettings, optional
    progress : callable, optional
        Called with the number of nodes evaluated.

    Returns
    -------
    PFResult
        value (Q, Nn) complex, dimensionless: ``G_n(s)``, the slab's bearing force (N,
        downward on the invert) per N of load is ``Re G_n(s) exp(i (w0 + w_n) t)``.

    Notes
    -----
    All positions share one adaptive quadrature, which keeps the sums of every panel,
    position and harmonic: memory grows as panels x Q x Nn (about 32 bytes each, estimated by
    :func:`fst_ros.invert.history.pass_bytes`); many positions go in several calls (as
    :func:`~fst_ros.invert.history.slab_force_history` does). Harmonics centred on 0 (the
    shift identity: harmonic n at w0 is harmonic n - c at w0 + 2 pi c v / L) keep the
    quadrature's core, and so its panels, smallest.
    """
    speed = pf._check_speed(speed)
    settings = settings or pf.QuadratureSettings()
    s = np.atleast_1d(np.asarray(s, dtype=float))
    harm = np.atleast_1d(np.asarray(harmonics, dtype=int))
    nmax = int(np.abs(harm).max(initial=0))
    X, breaks = pf.quadrature_layout(track, speed, float(omega0), nmax, settings)
    zero = np.abs(s) < POSITION_RESOLUTION
    iz, nz = np.flatnonzero(zero), np.flatnonzero(~zero)
    d = -s                                           # filon_sums integrates exp(-i xi d)
    dmax = float(np.abs(d).max()) if d.size else 0.0

    def panel_func(xi, wk, wg):
        n_pan, nq = xi.shape
        sol = pf.solve_nodes(track, xi.ravel(), float(omega0), speed, harm)
        B = slab_force_density(track, sol, speed, float(omega0)).reshape(n_pan, nq, harm.size)
        kron = np.zeros((n_pan, s.size, harm.size), dtype=complex)
        gauss = np.zeros_like(kron)
        if iz.size:
            kron[:, iz] = np.einsum('pk,pkx->px', wk, B)[:, None]
            gauss[:, iz] = np.einsum('pk,pkx->px', wg, B)[:, None]
        if nz.size:
            filon_sums(xi, wk, B, d[nz], dmax, X, kron, gauss, nz)
        return kron, gauss

    res = integrate_real_line(panel_func, breaks, scale=X, tol=settings.rtol,
                              error_norm=relative_max_norm,
                              max_nodes=settings.max_nodes, progress=progress)
    value = res.value / (2.0 * math.pi)
    value = value * np.exp(-2j * math.pi * np.outer(s, harm) / track.L)
    ref = float(np.abs(value).max()) or 1.0
    return pf.PFResult(value=value, error=res.error * ref, rel_error=res.error,
                       n_nodes=res.n_nodes, converged=res.converged,
                       info=dict(core_half_width=X, final_panels=res.n_panels))


def bearing_force_density(track, speed, s, x, *, omega0=0.0, harmonics=(0,), settings=None):
    """Distributed bearing force q (N/m per N of load) at x when a moving load is at s.

    Parameters
    ----------
    track : TrackParams
    speed, omega0 : float
        m/s (>= 0) and rad/s.
    s, x : array_like (broadcast together)
        Load position and observed point, m from a slab joint (x may be on any slab).
    harmonics : sequence of int, length Nn
        Load harmonics n (load ``exp(i (w0 + w_n) t) delta(x - v t)``).

    Returns
    -------
    PFResult
        value (shape of s and x broadcast + (Nn,)) complex: ``q = Re value exp(i (w0 + w_n)
        t)`` N/m downward on the invert, ``(k2 + i c2 Omega) y2`` node by node.
    """
    speed = pf._check_speed(speed)
    settings = settings or pf.QuadratureSettings()
    s, x = np.broadcast_arrays(np.asarray(s, dtype=float), np.asarray(x, dtype=float))
    shape = s.shape
    s, x = s.ravel(), x.ravel()

    def projections(sol):
        pr = pf.field_projection(track, sol, s, 'slab', x - s)
        K2 = bearing_impedance(track, float(omega0) + speed * sol.xi)       # (N,)
        pr.D = pr.D * K2.reshape((-1,) + (1,) * (pr.D.ndim - 1))
        if pr.F is not None:
            pr.F = pr.F * K2[:, None, None]
        return [pr]

    harm = np.atleast_1d(np.asarray(harmonics, dtype=int))
    res = pf._integrate(track, speed, float(omega0), harm, int(np.abs(harm).max(initial=0)),
                        settings, projections)
    res.value = res.value[0].reshape(shape + (harm.size,))
    return res


def total_invert_transfer(track, speed, S, *, omega0=0.0, harmonics=None):
    """Lines of the total force on the whole invert per unit moving harmonic load (exact).

    Parameters
    ----------
    track : TrackParams
    speed, omega0 : float
        m/s (>= 0) and rad/s.
    S : int
        Output lines m = -S..S (frequencies ``w0 + 2 pi m v / L``).
    harmonics : sequence of int, optional
        Load harmonics n (default -S..S).

    Returns
    -------
    ndarray (2S+1, Nn) complex, dimensionless
        ``T[m + S, j]``: the total bearing force on the invert is ``Re sum_m T[m, n]
        exp(i (w0 + w_m) t)`` per N of the load ``exp(i (w0 + w_n) t) delta(x - v t)``.
    """
    speed = pf._check_speed(speed)
    S = int(S)
    harm = np.arange(-S, S + 1) if harmonics is None else np.atleast_1d(harmonics).astype(int)
    m = np.arange(-S, S + 1)
    xi = 2.0 * math.pi * m / track.L
    sol = pf.solve_nodes(track, xi, float(omega0), speed, harm)
    return slab_force_density(track, sol, speed, float(omega0)) / track.L
