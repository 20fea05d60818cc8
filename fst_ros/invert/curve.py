"""One slab's passage curve at one speed: the force it puts on the invert against the position
of the vehicle, by one combined Periodic-Fourier integral (see :mod:`.online` for the table
and the reasoning).

    Phi(s) = Re sum_w sum_n P[w, n] exp(2 pi i n s / L) G_n(s + a_w)
           = Re 1/(2 pi) sum_w integral of D_w(xi) exp(i xi (s + a_w)) dxi,
    D_w(xi) = sum_n P[w, n] exp(-2 pi i n a_w / L) B_n(xi)

(B_n: :func:`.bearing.slab_force_density`; s: wheelset 1 from the slab's left joint). The
xi-integral is adaptive (Gauss-Kronrod panels, refined for Phi itself), each panel summed
Filon-fashion as :func:`fst_ros.track.cross.filon_sums`: D_w interpolated through the
Kronrod nodes, the exponential exact on a fine Gauss rule. On a uniform s grid
``exp(i xi s) = exp(i xi (s0 + m B ds)) exp(i xi r ds)``, so every panel's sums at all
positions are one matrix product (about 35 times fewer exponentials for ~1000 positions);
the Gauss estimate (for the refinement) is taken at every B-th position. The first two
s-derivatives come with it (the integrand times i xi and -xi^2).

Units: N (down on the invert +), m, m/s.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fst_ros.invert.bearing import slab_force_density
from fst_ros.invert.uniform import transmissibility
from fst_ros.track import periodic_fourier as pf
from fst_ros.track.cross import _GAUSS, SPAN_CAP, _lagrange, assemble
from fst_ros.track.quadrature import (NODES, W_KRONROD, PanelNorm, integrate_real_line, t_of_xi,
                                      xi_of_t)

#: quadrature tolerance of a passage curve, relative to its largest value
DEFAULT_RTOL = 1e-6
#: at most this many complex entries per batch of the Filon products (32 MB)
_BATCH = 2_000_000


def force_harmonics(table, k):
    """(P (n_w, 2S+1) N, offsets (n_w,) m, static loads (n_w,) N) at grid speed ``k`` of a
    HarmonicTable or TrainTable: the coupling solved with the table's receptance there."""
    v, L = float(table.speeds[k]), table.track.L
    if hasattr(table, 'H_d'):
        from fst_ros.vehicle.train_coupling import solve_train
        m = table.model
        sol = solve_train(m, assemble(table.H_d[k], table.index, m.offsets, L), v, L)
        return sol.force, m.offsets.astype(float), m.static_loads.astype(float)
    from fst_ros.vehicle.coupling import solve_periodic
    sol = solve_periodic(table.vehicle, table.H[k], v, L)
    return sol.force[None, :], np.zeros(1), np.array([table.vehicle.weight])


def total_harmonics(track, speed, force):
    """(2S+1,) complex N: ``T(w_n) sum_w P[w, n]``, the total force on the whole invert is
    ``Re sum_n Q_n exp(2 pi i n s_1 / L)`` (s_1: slab phase of wheelset 1)."""
    force = np.atleast_2d(force)
    S = (force.shape[1] - 1) // 2
    omega = 2.0 * math.pi * np.arange(-S, S + 1) * float(speed) / track.L
    return transmissibility(track, omega) * force.sum(axis=0)


@dataclass
class PassageCurve:
    """Phi, dPhi/ds, d2Phi/ds2 (3, n_s) at ``s0 + k ds`` (N, N/m, N/m^2) with its record."""

    values: np.ndarray
    rel_error: float
    n_nodes: int
    converged: bool


def passage_curve(track, speed, force, offsets, s0, ds, n_s, settings=None):
    """The passage curve of one slab (module docstring) on a uniform s grid.

    Parameters
    ----------
    track : TrackParams
    speed : float
        m/s (>= 0).
    force : array_like, shape (n_w, 2S+1)
        Contact-force harmonics P[w, n] (N) over the slab phase of wheelset 1.
    offsets : array_like, shape (n_w,)
        Wheelset positions from wheelset 1, m (<= 0 behind).
    s0, ds : float
        First position and spacing of the grid, m (position of wheelset 1 from the slab's
        left joint; negative: before the slab).
    n_s : int
        Number of positions.
    settings : QuadratureSettings, optional
        rtol relative to max |Phi| (default :data:`DEFAULT_RTOL`).

    Returns
    -------
    PassageCurve
    """
    speed = pf._check_speed(speed)
    settings = settings or pf.QuadratureSettings(rtol=DEFAULT_RTOL)
    P = np.atleast_2d(np.asarray(force, dtype=complex))
    a = np.asarray(offsets, dtype=float)
    L = track.L
    S = (P.shape[1] - 1) // 2
    harm = np.arange(-S, S + 1)
    weights = (P * np.exp(-2j * math.pi * np.outer(a, harm) / L)).T      # (Nn, n_w)
    X, breaks = pf.quadrature_layout(track, speed, 0.0, S, settings)
    ends = np.array([s0, s0 + ds * (n_s - 1)])
    dmax = float(np.abs(ends[:, None] + a[None, :]).max())
    nb = int(math.ceil(math.sqrt(n_s)))
    nm = -(-n_s // nb)
    coarse = s0 + ds * nb * np.arange(nm)
    fine = ds * np.arange(nb)
    at = nb * np.arange(nm)                      # grid indices of the coarse positions
    shifted = bool(np.any(a != 0.0))

    def sums(xf, fk, fg, wf):
        """Kronrod sums (3, n_s) of Phi, Phi', Phi'' and the Gauss sums of Phi at the coarse
        positions (nm,) of panels c (rows): the error estimate of the adaptive refinement."""
        if shifted:
            ea = np.exp(1j * xf[:, :, None] * a[None, None, :])
            gk, gg = (fk * ea).sum(axis=-1) * wf, (fg * ea).sum(axis=-1) * wf
        else:
            gk, gg = fk[..., 0] * wf, fg[..., 0] * wf
        cols = np.stack([gk, 1j * xf * gk, -xf * xf * gk], axis=-1)         # (nc, nf, 3)
        A = np.exp(1j * coarse[None, :, None] * xf[:, None, :])              # (nc, nm, nf)
        R = np.exp(1j * xf[:, :, None] * fine[None, None, :])                # (nc, nf, nb)
        G = (cols[:, :, :, None] * R[:, :, None, :]).reshape(xf.shape[0], xf.shape[1], -1)
        out = np.matmul(A, G).reshape(xf.shape[0], nm, 3, nb)                # BLAS per panel
        out = out.transpose(0, 2, 1, 3).reshape(xf.shape[0], 3, nm * nb)[:, :, :n_s]
        return out, np.matmul(A, gg[:, :, None])[:, :, 0]

    def panel_func(xi, wk, wg):
        n_pan, nq = xi.shape
        sol = pf.solve_nodes(track, xi.ravel(), 0.0, speed, harm)
        D = slab_force_density(track, sol, speed, 0.0).reshape(n_pan, nq, harm.size) @ weights
        f = D * (wk / W_KRONROD[None, :])[:, :, None]                       # D dxi/dtau
        t = t_of_xi(xi, X)
        centre, half = t[:, 7], (t[:, -1] - t[:, 0]) / (2.0 * NODES[-1])
        with np.errstate(divide='ignore', invalid='ignore'):
            width = np.abs(xi_of_t(np.minimum(centre + half, 1.0), X) -
                           xi_of_t(np.maximum(centre - half, -1.0), X))
        span = np.where(np.isfinite(width), width, np.inf) * dmax
        core = span <= SPAN_CAP
        need = np.where(core, 24.0 + 0.75 * np.where(core, span, 0.0), 0.0)
        bucket = np.where(core, 2 ** np.ceil(np.log2(np.maximum(need, 32.0))), 0).astype(int)
        kron = np.zeros((n_pan, 3, n_s), dtype=complex)
        gauss = np.zeros((n_pan, 3, n_s), dtype=complex)   # Phi at the coarse positions only
        for n_fine in np.unique(bucket[core]):
            tau, wf, LK, LG = _lagrange(int(n_fine))
            rows = np.flatnonzero(bucket == n_fine)
            step = max(1, _BATCH // (3 * nb * int(n_fine)))
            for c in np.array_split(rows, -(-rows.size // step)):
                xf = xi_of_t(centre[c, None] + half[c, None] * tau[None, :], X)
                out, g = sums(xf, np.matmul(LK, f[c]), np.matmul(LG, f[c][:, _GAUSS]), wf)
                kron[c], gauss[c] = out, out
                gauss[c[:, None], 0, at[None, :]] = g
        tail = np.flatnonzero(~core)             # phase beyond SPAN_CAP: left out, bounded
        if tail.size:
            bound = np.einsum('k,pkw->p', W_KRONROD, np.abs(f[tail]))
            gauss[tail[:, None], 0, at[None, :]] = bound[:, None]
        return kron, gauss

    # the largest error of Phi per panel relative to max |Phi| (one number kept per panel)
    norm = PanelNorm(reduce=lambda abs_err: abs_err[:, 0].max(axis=1),
                     scale=lambda value: float(np.abs(value[0]).max()) or 1.0)

    res = integrate_real_line(panel_func, breaks, scale=X, tol=settings.rtol, error_norm=norm,
                              max_nodes=settings.max_nodes)
    return PassageCurve(values=res.value.real / (2.0 * math.pi), rel_error=float(res.error),
                        n_nodes=int(res.n_nodes), converged=bool(res.converged))


def curve_job(job):
    """One grid speed in a worker: (curve values, total harmonics, rel error, nodes, ok)."""
    track, speed, force, offsets, s0, ds, n_s, settings = job
    c = passage_curve(track, speed, force, offsets, s0, ds, n_s, settings)   # one BLAS thread
    return (c.values, total_harmonics(track, speed, force), c.rel_error, c.n_nodes,
            c.converged)


__all__ = ['DEFAULT_RTOL', 'PassageCurve', 'curve_job', 'force_harmonics', 'passage_curve',
           'total_harmonics']
