"""Cross-receptances of the moving wheelsets of a train: rail under wheelset j per load at k.

Wheelset k runs at chainage ``v t + a_k`` (offsets a_k in m from wheelset 1, the others behind:
a_k < 0), and all Fourier series are written over the slab phase ``s = v t`` of wheelset 1
(frequencies w_n = 2 pi n v / L). In its own time ``tau = t + a_k / v`` load k is the standard
moving load of :func:`fst_ros.track.periodic_fourier.harmonic_receptance`, so

    H_jk[p, n] = exp(2 pi i p a_k / L) H^(a_j - a_k)[p, n] exp(-2 pi i n a_k / L)     (m/N)

with ``H^(d)`` the harmonic receptance of the rail at the distance d ahead of the load (d < 0
behind): the displacement harmonic p under wheelset j per unit load harmonic n at wheelset k.
The phases carry each wheel's own slab phase; they hold at v = 0 as well (a_k / v cancels).

**One quadrature pass for every offset.** The distinct differences d = a_j - a_k share the nodes
of one adaptive xi-integral, their solutions and factorised unit matrices: per node the
free-wave part ``Y(xi)[p, n]`` (a Q x 8 by 8 x Nn product) is formed once, and the output at
offset d is ``exp(2 pi i p d / L) * sum over nodes of w exp(-i xi d) Y(xi)`` (one batched
matrix product for all offsets). The particular part of the integrand (the load on the
uniform two-beam track) sits on the diagonal p = n; at d = 0 it is integrated with the rest
(so a single wheelset gets exactly the single-wheel integral), at d != 0 it is taken in closed
form, by residues (:func:`fst_ros.track.continuous.point_receptance` at w0 + w_n): its
integrand decays only like xi^-4 and oscillates like exp(-i xi d), which would need many more
nodes, while the free-wave part decays fast. The pass still refines where exp(-i xi d)
oscillates over a panel, so it needs more nodes than a single-wheel integral (see
``benchmarks/bench_cross.py`` for the cost against one solve per offset).

Conventions as in :mod:`fst_ros.track.periodic_fourier`: time factor exp(+i w t), displacement
and load positive downward, s measured from a slab joint.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fst_ros.track import periodic_fourier as pf
from fst_ros.track.continuous import point_receptance
from fst_ros.track.quadrature import integrate_real_line

#: offsets closer than this (m) are the same offset
OFFSET_RESOLUTION = 1e-9
#: initial panels per radian of the phase xi * max|d| over the core (0: the single-wheel layout)
PANELS_PER_RADIAN = 0.25


def offset_differences(offsets):
    """Distinct differences of the offsets and where each pair finds its own.

    Parameters
    ----------
    offsets : array_like, shape (n,)
        Wheelset chainages relative to wheelset 1, m.

    Returns
    -------
    differences : ndarray, shape (n_d,)
        Sorted distinct values of a_j - a_k (m), 0 included.
    index : ndarray of int, shape (n, n)
        ``differences[index[j, k]] == a_j - a_k`` (within :data:`OFFSET_RESOLUTION`).
    """
    a = np.asarray(offsets, dtype=float)
    d = a[:, None] - a[None, :]
    key = np.round(d / OFFSET_RESOLUTION).astype(np.int64)
    uniq, first, inv = np.unique(key, return_index=True, return_inverse=True)
    return d.ravel()[first], inv.reshape(d.shape)


def assemble(H_d, index, offsets, L):
    """Cross-receptance blocks H_jk (m/N) from the offset receptances (module docstring).

    Parameters
    ----------
    H_d : ndarray, shape (..., n_d, 2S+1, 2S+1)
        Harmonic receptances at the offsets ``differences`` of :func:`offset_differences`.
    index : ndarray of int, shape (n, n)
    offsets : array_like, shape (n,)
        m from wheelset 1.
    L : float
        Slab length, m.

    Returns
    -------
    ndarray, shape (..., n, n, 2S+1, 2S+1)
        ``[..., j, k, p + S, n + S]``: displacement harmonic p under wheelset j per unit load
        harmonic n at wheelset k.
    """
    H_d = np.asarray(H_d)
    m = H_d.shape[-1]
    S = (m - 1) // 2
    harm = np.arange(-S, S + 1)
    ph = np.exp(2j * math.pi * np.outer(np.asarray(offsets, dtype=float), harm) / L)  # (n, m)
    blocks = H_d[..., index, :, :]                                  # (..., n, n, m, m)
    return blocks * ph[None, :, :, None] * ph.conj()[None, :, None, :]


def _closed_form_diagonal(track, speed, omega0, S, d):
    """Particular (uniform-track) part of H^(d) on its diagonal, (len(d), 2S+1) m/N, d != 0."""
    w = omega0 + 2.0 * math.pi * np.arange(-S, S + 1) * speed / track.L
    return np.stack([point_receptance(track, d, omega0=wn, speed=speed) for wn in w], axis=-1)


def offset_receptances(track, speed, S, differences, *, omega0=0.0, settings=None,
                       progress=None):
    """Harmonic receptances H^(d) (m/N) of the rail at every offset d, in one quadrature pass.

    Parameters
    ----------
    track : TrackParams
    speed : float
        m/s, >= 0.
    S : int
        Highest harmonic.
    differences : array_like, shape (n_d,)
        Offsets d (m) of the observed point ahead of the load (negative behind).
    omega0 : float
        Load frequency, rad/s.
    settings : QuadratureSettings, optional
    progress : callable, optional
        Called with the number of nodes evaluated.

    Returns
    -------
    PFResult
        value of shape (n_d, 2S+1, 2S+1), as ``harmonic_receptance(...).value[0]`` at each d;
        ``error``/``rel_error`` the quadrature estimate over all offsets (relative to the
        largest modulus, that of d = 0).
    """
    speed = pf._check_speed(speed)
    settings = settings or pf.QuadratureSettings()
    S = int(S)
    d = np.asarray(differences, dtype=float)
    L = track.L
    p = np.arange(-S, S + 1)
    m = p.size
    zero = np.abs(d) < OFFSET_RESOLUTION
    if zero.sum() > 1:
        raise ValueError('differences must be distinct')
    iz = int(np.flatnonzero(zero)[0]) if zero.any() else None
    X, breaks = pf.quadrature_layout(track, speed, float(omega0), S, settings)
    if d.size and PANELS_PER_RADIAN and np.abs(d).max() > 0:
        # start with panels that resolve exp(-i xi d) at the largest offset
        h = 1.0 / (PANELS_PER_RADIAN * np.abs(d).max())
        if h < breaks[1] - breaks[0]:
            breaks = np.linspace(-X, X, int(math.ceil(2.0 * X / h)) + 1)
    diag = np.arange(m)

    def panel_func(xi, wk, wg):
        n_pan, nq = xi.shape
        sol = pf.solve_nodes(track, xi.ravel(), float(omega0), speed, p)
        out = []
        if sol.coef is not None:
            Fm = pf.wave_means(sol.lam, sol.xi, p, L) * sol.u[:, 0, None, :]   # (N, Q, nw)
            Y = np.matmul(Fm, sol.coef).reshape(n_pan, nq, m * m)          # (np, nq, Q*Nn)
        for w in (wk, wg):
            ph = np.exp(-1j * xi[:, None, :] * d[None, :, None])          # (np, n_d, nq)
            tot = np.zeros((n_pan, d.size, m, m), dtype=complex)
            if sol.coef is not None:
                tot += np.matmul(ph * w[:, None, :], Y).reshape(n_pan, d.size, m, m)
            if iz is not None:
                part = sol.part[:, 0, :].reshape(n_pan, nq, m)
                tot[:, iz, diag, diag] += np.einsum('pk,pkn->pn', w, part)
            out.append(tot)
        return out[0], out[1]

    def norm(abs_err, value):
        ref = np.abs(value).max()
        return abs_err.reshape(abs_err.shape[0], -1).max(axis=1) / (ref if ref > 0 else 1.0)

    res = integrate_real_line(panel_func, breaks, scale=X, tol=settings.rtol, error_norm=norm,
                              max_nodes=settings.max_nodes, progress=progress)
    value = res.value / (2.0 * math.pi)
    value = value * np.exp(2j * math.pi * np.outer(d, p) / L)[:, :, None]
    nonzero = np.flatnonzero(~zero)
    if nonzero.size:
        value[nonzero[:, None], diag, diag] += _closed_form_diagonal(track, speed, float(omega0),
                                                                    S, d[nonzero])
    ref = float(np.abs(value).max()) or 1.0
    return pf.PFResult(value=value, error=res.error * ref, rel_error=res.error,
                       n_nodes=res.n_nodes, converged=res.converged,
                       info=dict(core_half_width=X, initial_panels=breaks.size - 1,
                                 final_panels=res.n_panels, differences=d.tolist()))


@dataclass
class CrossReceptance:
    """Cross-receptances of a set of wheelsets at one speed (see the module docstring)."""

    speed: float                  #: m/s
    offsets: np.ndarray           #: (n,) m from wheelset 1
    differences: np.ndarray       #: (n_d,) distinct a_j - a_k, m
    index: np.ndarray             #: (n, n) into differences
    H_d: np.ndarray               #: (n_d, 2S+1, 2S+1) m/N, receptance at each difference
    value: np.ndarray             #: (n, n, 2S+1, 2S+1) m/N, H_jk
    rel_error: float              #: quadrature error estimate / max |H|
    n_nodes: int
    converged: bool
    info: dict = field(default_factory=dict)

    @property
    def S(self):
        """Highest harmonic."""
        return (self.H_d.shape[-1] - 1) // 2

    def matrix(self):
        """H as one (n (2S+1)) square matrix, wheelset-major: row j (2S+1) + p + S."""
        n, m = self.offsets.size, self.H_d.shape[-1]
        return self.value.transpose(0, 2, 1, 3).reshape(n * m, n * m)


def cross_receptance(track, speed, S, offsets, *, omega0=0.0, settings=None, progress=None):
    """H_jk(v) (m/N) for wheelsets at ``offsets`` (m from wheelset 1): a :class:`CrossReceptance`.

    One quadrature pass for all distinct offset differences (:func:`offset_receptances`),
    assembled with each wheelset's slab phase (:func:`assemble`). A single wheelset
    (offsets = [0]) gives exactly :func:`~fst_ros.track.periodic_fourier.harmonic_receptance`.
    """
    offsets = np.asarray(offsets, dtype=float)
    diffs, index = offset_differences(offsets)
    res = offset_receptances(track, speed, S, diffs, omega0=omega0, settings=settings,
                             progress=progress)
    return CrossReceptance(speed=float(speed), offsets=offsets, differences=diffs,
                           index=index, H_d=res.value,
                           value=assemble(res.value, index, offsets, track.L),
                           rel_error=res.rel_error, n_nodes=res.n_nodes,
                           converged=res.converged, info=res.info)
