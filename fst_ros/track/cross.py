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
of one adaptive xi-integral, their solutions and factorised unit matrices. Per node the
integrand ``Z(xi)[p, n]`` of ``H^(0)`` (free waves plus the particular part on p = n) is
formed once; ``H^(d)`` is ``exp(2 pi i p d / L)`` times the integral of ``Z(xi) exp(-i xi d)``,
since the offset phase ``exp(-i (xi - 2 pi p / L) d)`` factors. d = 0 takes the plain
Gauss-Kronrod sums (a single wheelset gets exactly the single-wheel integral). For d != 0 the
factor exp(-i xi d) oscillates over a panel, so each panel is summed Filon-fashion
(:func:`filon_sums`): the smooth Z dxi/dtau is interpolated through the 15 Kronrod nodes (and
through the 7 Gauss nodes for the error estimate) and integrated against the exponential
exactly, by a Gauss-Legendre rule fine enough for its phase. The adaptive refinement then
follows the smoothness of Z, as for one wheel, not the oscillation: the car's nine offsets
take about 1.0-1.2 times the nodes of the single-wheel integral (``benchmarks/bench_cross.py``).
Outer tail panels over which the phase turns by more than :data:`SPAN_CAP` are left out for
d != 0 and their integral of |Z| is counted as error (refined until it is within tolerance).

Conventions as in :mod:`fst_ros.track.periodic_fourier`: time factor exp(+i w t), displacement
and load positive downward, s measured from a slab joint.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fst_ros.track import periodic_fourier as pf
from fst_ros.track.quadrature import (NODES, W_GAUSS, W_KRONROD, integrate_real_line,
                                      relative_max_norm, t_of_xi, xi_of_t)

#: offsets closer than this (m) are the same offset
OFFSET_RESOLUTION = 1e-9
#: a panel over which exp(-i xi d) turns by more than this (rad) is not integrated for that
#: d: its contribution is bounded by the integral of |integrand| (the tails), or it is split
SPAN_CAP = 1000.0
#: bytes of the phase factors exp(-i xi d) of one Filon product (two complex arrays of panels
#: x offsets x fine points at a time): more offsets are taken in blocks (:func:`filon_sums`)
FILON_BYTES = 32 * 2 ** 20
_GAUSS = np.flatnonzero(W_GAUSS)            # the 7 Gauss nodes among the 15 Kronrod nodes
_LAGRANGE = {}


def _lagrange(n_fine):
    """(Gauss-Legendre points tau, weights, Lagrange bases at tau of the 15 Kronrod nodes
    (n, 15) and of the 7 Gauss nodes (n, 7)) for n_fine (even: tau never hits a node)."""
    if n_fine not in _LAGRANGE:
        tau, w = np.polynomial.legendre.leggauss(n_fine)
        bases = []
        for nodes in (NODES, NODES[_GAUSS]):
            bw = 1.0 / np.prod(nodes[:, None] - nodes[None, :] + np.eye(nodes.size), axis=1)
            r = bw[None, :] / (tau[:, None] - nodes[None, :])
            bases.append(r / r.sum(axis=1, keepdims=True))
        _LAGRANGE[n_fine] = (tau, w, bases[0], bases[1])
    return _LAGRANGE[n_fine]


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


def filon_sums(xi, wk, Y, d, dmax, X, kron, gauss, rows):
    """Filon-type panel sums of Y(xi) exp(-i xi d) for offsets d != 0 (into kron/gauss rows).

    On each panel the smooth integrand f = Y dxi/dtau (known at the 15 Kronrod nodes) is
    replaced by its interpolating polynomial (degree 14; degree 6 through the 7 Gauss nodes for
    the error estimate) and multiplied by exp(-i xi(tau) d) exactly, by Gauss-Legendre
    quadrature fine enough for the phase: the oscillation no longer needs more panels, only
    the smoothness of Y does. Panels over which the phase turns by more than SPAN_CAP (the
    outer tails) are left out for that offset, and the integral of |f| over them is their error.
    The phase factors are formed for blocks of offsets of at most :data:`FILON_BYTES` (one
    block for a vehicle's offsets; a block per few tens of load positions for many of them).
    """
    t = t_of_xi(xi, X)
    centre = t[:, 7]
    half = (t[:, -1] - t[:, 0]) / (2.0 * NODES[-1])
    f = Y * (wk / W_KRONROD[None, :])[:, :, None]                  # (np, 15, x): Y dxi/dtau
    with np.errstate(divide='ignore', invalid='ignore'):
        width = np.abs(xi_of_t(np.minimum(centre + half, 1.0), X) -
                       xi_of_t(np.maximum(centre - half, -1.0), X))
    span = np.where(np.isfinite(width), width, np.inf) * dmax
    core = span <= SPAN_CAP
    # fine points per panel: 24 + 0.75 rad^-1 of phase, rounded up to a power of two
    need = np.where(core, 24.0 + 0.75 * np.where(core, span, 0.0), 0.0)
    bucket = np.where(core, 2 ** np.ceil(np.log2(np.maximum(need, 32.0))), 0).astype(int)
    for n_fine in np.unique(bucket[core]):
        tau, wf, LK, LG = _lagrange(int(n_fine))
        c = np.flatnonzero(bucket == n_fine)
        xf = xi_of_t(centre[c, None] + half[c, None] * tau[None, :], X)   # (nc, n_f)
        fc, fg = f[c], f[c][:, _GAUSS]
        step = max(1, FILON_BYTES // (32 * c.size * int(n_fine)))
        for j in range(0, d.size, step):
            dj, rj = d[j:j + step], rows[j:j + step]
            E = np.exp(-1j * xf[:, None, :] * dj[None, :, None]) * wf     # (nc, n_d, n_f)
            kron[c[:, None], rj[None, :]] = np.matmul(E @ LK, fc)
            gauss[c[:, None], rj[None, :]] = np.matmul(E @ LG, fg)
            del E
    tail = np.flatnonzero(~core)
    if tail.size:
        bound = np.einsum('k,pkx->px', W_KRONROD, np.abs(f[tail]))
        gauss[tail[:, None], rows[None, :]] = bound[:, None, :]


def offset_receptances(track, speed, S, differences, *, omega0=0.0, settings=None,
                       progress=None, band=None):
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
    band : int, optional
        Compute only the band |p - n| <= band (rows p = n + q, q = -band..band, also beyond
        |p| <= S), at a cost per node proportional to (2 band + 1)(2S + 1) instead of
        (2S + 1)^2: the coupling between harmonics decays fast with |p - n| (to about 2e-5 of
        max |H| at 8 and 2e-6 at 12 on the reference track).

    Returns
    -------
    PFResult
        value of shape (n_d, 2S+1, 2S+1), as ``harmonic_receptance(...).value[0]`` at each d;
        with ``band``, of shape (n_d, 2 band + 1, 2S+1): ``value[i, q + band, n + S] =
        H^(d_i)[n + q, n]`` (:func:`band_to_dense`). ``error``/``rel_error`` the quadrature
        estimate over all offsets (relative to the largest modulus, that of d = 0).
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
    diag = np.arange(m)
    nz = np.flatnonzero(~zero)
    dmax = float(np.abs(d).max()) if d.size else 0.0

    if band is None:
        rows_p = p[:, None]                                            # (m, 1): p for every n
    else:
        q = np.arange(-int(band), int(band) + 1)
        rows_p = p[None, :] + q[:, None]                               # (nb, m): p = n + q
    n_row = rows_p.shape[0]

    def integrand(sol):
        """Z(xi) (N, n_row, m): [p, n] (dense) or [q, n] (banded) of the d = 0 integrand."""
        if band is None:
            Z = np.zeros((sol.xi.size, m, m), dtype=complex)
            if sol.coef is not None:
                Fm = pf.wave_means(sol.lam, sol.xi, p, L) * sol.u[:, 0, None, :]
                Z += np.matmul(Fm, sol.coef)
            Z[:, diag, diag] += sol.part[:, 0, :]
            return Z
        Z = np.zeros((sol.xi.size, n_row, m), dtype=complex)
        if sol.coef is not None:
            pp = np.arange(-S - int(band), S + int(band) + 1)
            Fm = pf.wave_means(sol.lam, sol.xi, pp, L) * sol.u[:, 0, None, :]  # (N, P, nw)
            win = np.lib.stride_tricks.sliding_window_view(Fm, n_row, axis=1)  # (N,m,nw,nb)
            Z += np.einsum('Nnwq,Nwn->Nqn', win, sol.coef)
        Z[:, int(band), :] += sol.part[:, 0, :]
        return Z

    def panel_func(xi, wk, wg):
        n_pan, nq = xi.shape
        sol = pf.solve_nodes(track, xi.ravel(), float(omega0), speed, p)
        Z = integrand(sol).reshape(n_pan, nq, n_row * m)
        kron = np.zeros((n_pan, d.size, n_row * m), dtype=complex)
        gauss = np.zeros_like(kron)
        if iz is not None:
            kron[:, iz] = np.einsum('pk,pkx->px', wk, Z)
            gauss[:, iz] = np.einsum('pk,pkx->px', wg, Z)
        if nz.size:
            filon_sums(xi, wk, Z, d[nz], dmax, X, kron, gauss, nz)
        return (kron.reshape(n_pan, d.size, n_row, m),
                gauss.reshape(n_pan, d.size, n_row, m))

    res = integrate_real_line(panel_func, breaks, scale=X, tol=settings.rtol,
                              error_norm=relative_max_norm,
                              max_nodes=settings.max_nodes, progress=progress)
    value = res.value / (2.0 * math.pi)
    value = value * np.exp(2j * math.pi * d[:, None, None] * rows_p[None] / L)
    ref = float(np.abs(value).max()) or 1.0
    return pf.PFResult(value=value, error=res.error * ref, rel_error=res.error,
                       n_nodes=res.n_nodes, converged=res.converged,
                       info=dict(core_half_width=X, initial_panels=breaks.size - 1,
                                 final_panels=res.n_panels, differences=d.tolist()))


def band_to_dense(H_band, S):
    """Dense (..., 2S+1, 2S+1) matrices from bands (..., 2B+1, 2S+1) of
    ``offset_receptances(..., band=B)`` (entries with |p - n| > B are 0; rows p beyond
    |p| <= S are dropped)."""
    H_band = np.asarray(H_band)
    nb, m = H_band.shape[-2:]
    B = (nb - 1) // 2
    out = np.zeros(H_band.shape[:-2] + (m, m), dtype=H_band.dtype)
    n = np.arange(m)
    for iq, q in enumerate(range(-B, B + 1)):
        ok = (n + q >= 0) & (n + q < m)
        out[..., n[ok] + q, n[ok]] = H_band[..., iq, n[ok]]
    return out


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


def cross_receptance(track, speed, S, offsets, *, omega0=0.0, settings=None, progress=None,
                     band=None):
    """H_jk(v) (m/N) for wheelsets at ``offsets`` (m from wheelset 1): a :class:`CrossReceptance`.

    One quadrature pass for all distinct offset differences (:func:`offset_receptances`),
    assembled with each wheelset's slab phase (:func:`assemble`). A single wheelset
    (offsets = [0]) gives exactly :func:`~fst_ros.track.periodic_fourier.harmonic_receptance`.
    ``band``: only |p - n| <= band is computed (:func:`offset_receptances`), the rest is 0.
    """
    offsets = np.asarray(offsets, dtype=float)
    diffs, index = offset_differences(offsets)
    res = offset_receptances(track, speed, S, diffs, omega0=omega0, settings=settings,
                             progress=progress, band=band)
    if band is not None:
        res.value = band_to_dense(res.value, int(S))
    return CrossReceptance(speed=float(speed), offsets=offsets, differences=diffs,
                           index=index, H_d=res.value,
                           value=assemble(res.value, index, offsets, track.L),
                           rel_error=res.rel_error, n_nodes=res.n_nodes,
                           converged=res.converged, info=res.info)
