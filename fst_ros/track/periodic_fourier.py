"""Periodic-Fourier method: harmonic moving loads on floating-slab track with discrete slabs.

A load ``P0 exp(i w0 t) delta(x - v t)`` moves over the rail of the periodic track (period L).
The periodicity condition ``y(x + L, t + L/v) = exp(i w0 L / v) y(x, t)`` (Hussein & Hunt 2004,
eq. 1) becomes, after a Fourier transform in time, a Floquet condition on one repeating unit
for every frequency, and the load becomes a travelling wave load. With ``Omega = w0 + v xi`` and
load wavenumber ``kappa = xi`` the unit problem at the integration variable ``xi`` is

    rail and slab beam equations with rail load exp(-i kappa x) on 0 < x < L,
    rail:  y1^(k)(L) = exp(-i xi L) y1^(k)(0),  k = 0..3        (Floquet, rail continuous)
    slab:  y2''(0) = y2'''(0) = y2''(L) = y2'''(L) = 0          (free slab ends)
           (or the Floquet condition as for the rail: ``slab_joints='continuous'``)

solved exactly: particular solution ``D(kappa, Omega)^-1 exp(-i kappa x)`` plus the 8 free
waves (scaled exponentials) fitted to the boundary conditions. The rail displacement under the
load is then ``P0 exp(i w0 t) w(v t)`` with the slab-periodic function

    w(s) = 1/(2 pi) * integral over xi of  Y(s; xi) exp(i xi s),

which never divides by v: v = 0 gives the stationary harmonic load at position s.

**Harmonics.** A load harmonic ``exp(i (w0 + w_n) t)``, ``w_n = 2 pi n v / L``, has the node
problem ``(kappa_n = xi - 2 pi n / L, Omega = w0 + v xi)``: for one xi every harmonic shares
Omega and the Floquet factor ``exp(-i xi L)``, so the free waves and the 8x8 boundary matrix are
built and factorised once per node for all harmonics. The Fourier coefficients over one slab
period are exact integrals of exponentials, so the receptance matrix

    H[p, n] = amplitude of the displacement harmonic exp(i (w0 + w_p) t) per unit amplitude of
              the load harmonic exp(i (w0 + w_n) t)

is one xi-integral of small matrix products. A point a distance d ahead of the load (d < 0
behind) only adds the phase ``exp(-i (xi - 2 pi p / L) d)`` to the free-wave part and
``exp(-i kappa_n d)`` to the particular part.

Conventions: time factor exp(+i w t); displacement positive downward, load positive downward
(compressive wheel force); s = position of the load in the unit measured from a slab joint.
Units: receptances in m/N, xi and kappa in rad/m, frequencies in rad/s, speeds in m/s.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fst_ros.track.quadrature import integrate_real_line, relative_max_norm
from fst_ros.track.waves import diagonal_terms, n_waves, scaled_wave, wave_reference, wave_roots

COMPONENTS = ('rail', 'slab')
DEFAULT_RTOL = 1e-6
#: smallest initial panel width of the xi-integral, relative to its core half-width X
MIN_PANEL_FRACTION = 1e-4


@dataclass
class _NodeSolution:
    """Per-node unit solution for a set of load harmonics (all arrays lead with the node axis)."""

    xi: np.ndarray            # (N,) integration variable, rad/m
    n: np.ndarray             # (Nn,) load harmonic indices
    kappa: np.ndarray         # (N, Nn) load wavenumbers
    lam: np.ndarray           # (N, nw) free-wave exponents
    u: np.ndarray             # (N, 2, nw) mode shapes (rail, slab)
    coef: np.ndarray | None   # (N, nw, Nn) free-wave amplitudes, None when they vanish
    part: np.ndarray          # (N, 2, Nn) particular amplitudes (rail, slab)


def particular_amplitudes(track, kappa, omega):
    """Rail and slab amplitudes (m^2/N, shape (2,)+broadcast) under a unit travelling load.

    The load is ``exp(-i kappa x)`` N/m on the rail of the uniform two-beam track at frequency
    omega (rad/s); kappa in rad/m.
    """
    K1, a1, a2 = diagonal_terms(track, omega)
    k4 = np.asarray(kappa) ** 4
    d1 = track.EI1 * k4 + a1
    d2 = track.EI2 * k4 + a2
    det = d1 * d2 - K1 ** 2
    return np.stack(np.broadcast_arrays(d2 / det, K1 / det))


def solve_nodes(track, xi, omega0, speed, harmonics):
    """Solve the unit problem at nodes xi (rad/m) for load harmonics ``harmonics`` (ints).

    Returns a :class:`_NodeSolution`; the free-wave part is fitted to the Floquet rail
    conditions and the free (or continuous) slab ends with row/column equilibration.
    """
    L = track.L
    xi = np.asarray(xi, dtype=float)
    n = np.asarray(harmonics, dtype=float)
    omega = omega0 + speed * xi                                      # (N,)
    kappa = xi[:, None] - 2.0 * math.pi * n[None, :] / L            # (N, Nn)
    lam, u = wave_roots(track, omega)
    part = particular_amplitudes(track, kappa, omega[:, None])        # (2, N, Nn)
    part = np.moveaxis(part, 0, 1)                                    # (N, 2, Nn)
    coef = None
    if n_waves(track) == 8 and not track.continuous:
        coef = _fit_free_waves(track, xi, lam, u, kappa, part[:, 1, :])
    return _NodeSolution(xi=xi, n=np.asarray(harmonics, dtype=int), kappa=kappa, lam=lam,
                         u=u, coef=coef, part=part)


def _fit_free_waves(track, xi, lam, u, kappa, p_slab):
    """Amplitudes (N, 8, Nn) of the free waves cancelling the particular slab moment/shear."""
    L = track.L
    xref = wave_reference(lam, L)
    e0 = scaled_wave(lam, 0.0, xref)                                  # (N, 8)
    eL = scaled_wave(lam, L, xref)
    floq = np.exp(-1j * xi * L)[:, None]                              # (N, 1)
    rail, slab = u[:, 0, :], u[:, 1, :]
    rows = [rail * lam ** k * (eL - floq * e0) for k in range(4)]
    rows += [slab * lam ** k * e0 for k in (2, 3)]
    rows += [slab * lam ** k * eL for k in (2, 3)]
    M = np.stack(rows, axis=1)                                        # (N, 8, 8)
    mk = -1j * kappa                                                  # d/dx of exp(-i k x)
    zeros = np.zeros_like(p_slab)
    rhs = np.stack([zeros] * 4 + [-p_slab * mk ** 2, -p_slab * mk ** 3,
                                  -p_slab * mk ** 2 * floq, -p_slab * mk ** 3 * floq], axis=1)
    row_scale = np.abs(M).max(axis=2, keepdims=True)                  # (N, 8, 1)
    M = M / row_scale
    rhs = rhs / row_scale
    col_scale = np.abs(M).max(axis=1, keepdims=True)                  # (N, 1, 8)
    sol = np.linalg.solve(M / col_scale, rhs)
    return sol / np.swapaxes(col_scale, 1, 2)


def _component(name):
    if name not in COMPONENTS:
        raise ValueError(f'component must be one of {COMPONENTS}, got {name!r}')
    return COMPONENTS.index(name)


def wave_means(lam, xi, p, L):
    """Means E (N, P, nw) over one unit of exp(lam (x - x_ref)) exp(i (xi - 2 pi p / L) x).

    lam (N, nw) in 1/m, xi (N,) in rad/m, p (P,) integers; dimensionless. The numerator does
    not depend on p, and is formed with expm1 of the exponent reduced modulo 2 pi i, so the
    removable singularity lam + i gamma -> 0 keeps full relative accuracy.
    """
    w = (lam + 1j * xi[:, None]) * L                                   # (N, nw)
    grow = lam.real > 0.0
    w_eff = np.where(grow, -w, w)                                     # Re w_eff <= 0
    w_red = w_eff - 2j * math.pi * np.round(w_eff.imag / (2.0 * math.pi))
    num = np.expm1(w_red)
    num = np.where(grow, -np.exp(1j * xi * L)[:, None] * num, num)
    z = w[:, None, :] - 2j * math.pi * np.asarray(p, dtype=float)[None, :, None]
    tiny = np.abs(z) < 1e-300
    limit = np.where(grow, np.exp(1j * xi * L)[:, None], 1.0)[:, None, :]
    return np.where(tiny, limit, num[:, None, :] / np.where(tiny, 1.0, z))


@dataclass
class _Projection:
    """An output linear in the node solution: out[q, n] = D[q, n] + sum_j F[q, j] coef[j, n].

    ``D`` (N, Nn) sits on the pairs ``(rows, cols)`` of the (Q, Nn) output when ``rows`` is
    given (harmonic matrices: p == n) or on every row otherwise (fields at points s); a
    ``D`` of shape (N, Q, Nn) is the full particular part.
    ``post`` (Q, Nn) multiplies the integrated output (node-independent phase factors).
    """

    D: np.ndarray
    F: np.ndarray | None
    Q: int
    rows: np.ndarray | None = None
    cols: np.ndarray | None = None
    post: np.ndarray | None = None


def harmonic_projection(track, sol, p_out, component='rail', offset=0.0):
    """Projection giving the integrand of H[p, n] (m^2/N) for output harmonics p_out.

    ``offset`` is the distance (m) of the observed point ahead of the load (negative behind).
    """
    c = _component(component)
    p_out = np.asarray(p_out, dtype=int)
    col = {int(n): j for j, n in enumerate(sol.n)}
    pairs = np.array([(i, col[int(p)]) for i, p in enumerate(p_out) if int(p) in col],
                     dtype=int).reshape(-1, 2)
    rows, cols = pairs[:, 0], pairs[:, 1]
    D = sol.part[:, c, cols] * np.exp(-1j * sol.kappa[:, cols] * offset)
    F = None
    if sol.coef is not None:
        F = wave_means(sol.lam, sol.xi, p_out, track.L) * sol.u[:, c, None, :]
        if offset:
            gamma = sol.xi[:, None] - 2.0 * math.pi * p_out[None, :] / track.L
            F = F * np.exp(-1j * gamma * offset)[:, :, None]
    return _Projection(D=D, F=F, Q=p_out.size, rows=rows, cols=cols)


def field_projection(track, sol, s, component='rail', offset=0.0):
    """Projection giving the integrand of w_n(s) (m^2/N) at load positions s (m).

    w_n(s) is the displacement at ``s + offset`` when the load harmonic n is at position s of
    the unit (times exp(-i (w0 + w_n) t)). ``offset`` (m, ahead of the load) is a scalar or
    an array paired with s.
    """
    c = _component(component)
    L = track.L
    s, offset = np.broadcast_arrays(np.asarray(s, dtype=float),
                                    np.asarray(offset, dtype=float))
    part = sol.part[:, c, :]
    if np.all(offset == offset.flat[0]):
        D = part * np.exp(-1j * sol.kappa * offset.flat[0])
    else:
        D = part[:, None, :] * np.exp(-1j * sol.kappa[:, None, :] * offset[None, :, None])
    F = None
    post = None
    if sol.coef is not None:
        x = s + offset
        m = np.floor(x / L)
        xloc = x - m * L
        xref = wave_reference(sol.lam, L)                                 # (N, nw)
        F = (sol.u[:, c, None, :] *
             scaled_wave(sol.lam[:, None, :], xloc[None, :, None], xref[:, None, :]) *
             np.exp(1j * sol.xi[:, None] * (s - m * L)[None, :])[:, :, None])
        post = np.exp(-2j * math.pi * sol.n[None, :] * s[:, None] / L)
        if np.any(sol.n != 0):
            # the particular part needs no phase: undo the post factor on it
            if D.ndim == 2:
                D = D[:, None, :]
            D = D * post.conj()[None]
    return _Projection(D=D, F=F, Q=s.size, post=post)


def _panel_sums(projections, sol, weights, n_panels):
    """Weighted node sums (n_out, np, Q, Nn) of the projections for node weights (np, 15)."""
    nq = weights.shape[1]
    out = []
    for pr in projections:
        Nn = pr.D.shape[-1]
        w = weights
        if pr.D.ndim == 3:
            Dw = np.einsum('pk,pkqn->pqn', w, pr.D.reshape(n_panels, nq, pr.Q, Nn))
        else:
            Dw = np.einsum('pk,pkn->pn', w, pr.D.reshape(n_panels, nq, Nn))
        if pr.F is not None:
            nw = pr.F.shape[-1]
            Fw = (pr.F.reshape(n_panels, nq, pr.Q, nw) * w[:, :, None, None])
            Fw = Fw.transpose(0, 2, 1, 3).reshape(n_panels, pr.Q, nq * nw)
            A = sol.coef.reshape(n_panels, nq * nw, Nn)
            total = np.matmul(Fw, A)
        else:
            total = np.zeros((n_panels, pr.Q, Nn), dtype=complex)
        if pr.rows is not None:
            total[:, pr.rows, pr.cols] += Dw
        elif Dw.ndim == 3:
            total += Dw
        else:
            total += Dw[:, None, :]
        out.append(total)
    return np.stack(out)


# ---------------------------------------------------------------------------------------------
# quadrature set-up


def _characteristic_wavenumbers(track, omega0):
    """Wavenumber scales (rad/m) at omega0: (those setting the core width, the feature scales).

    The core: static and dynamic wavenumbers of rail and slab (a slab much more flexible than
    the rail, EI2 < 1e-4 EI1, only adds boundary layers that barely load the rail, so its
    large wavenumbers do not widen the core). The feature scales, the finest structure of the
    integrand near xi = 0 at omega0: the static wavenumbers and the smallest free-wave |lam|.
    A dynamic wavenumber ``(m w^2 / EI)^(1/4)`` is not one: below the static one the inertia
    only perturbs the stiffness and |lam| stays near the static scale (the dynamic wavenumber
    goes to 0 with omega0: on the reference track at 80 km/h it asked for 1029 initial panels
    at 0.39 rad/s and 20000 at 1e-3 rad/s, against 59 at omega0 = 0, for the same answer);
    where the inertia matters the free waves carry it (the smallest |lam| is then at most
    about the dynamic wavenumber: within 1 % above 200 rad/s on the reference track, smaller
    near the resonances).
    """
    w2 = abs(omega0) ** 2
    rail = [(track.k1 / track.EI1) ** 0.25, (w2 * track.m1 / track.EI1) ** 0.25]
    slab = []
    if track.EI2 > 0.0:
        slab = [(track.k2 / track.EI2) ** 0.25, (w2 * track.m2 / track.EI2) ** 0.25]
    lam, _ = wave_roots(track, np.array([omega0]))
    features = [k for k in rail[:1] + slab[:1] + [float(np.abs(lam).min())] if k > 0.0]
    core = rail + (slab if track.EI2 >= 1e-4 * track.EI1 else [])
    return [k for k in core if k > 0.0], features


def decay_rates(track):
    """Modal decay rates c/(2m) (1/s) of rail on pads and slab on bearings."""
    return track.c1 / (2.0 * track.m1), (track.c1 + track.c2) / (2.0 * track.m2)


@dataclass
class QuadratureSettings:
    """Numerical settings of the xi-integral (all refined by the convergence tests)."""

    rtol: float = DEFAULT_RTOL      #: target error relative to the largest output modulus
    core_factor: float = 6.0        #: core half-width X = 2 pi (nmax + 1)/L + core_factor k_c
    step_factor: float = 1.0        #: initial panel width = step_factor * finest feature scale
    max_nodes: int = 400_000        #: node budget of the adaptive refinement


def quadrature_layout(track, speed, omega0, nmax, settings):
    """Map scale X (rad/m) and initial breakpoints (rad/m) of the xi-integral.

    X covers the load harmonics |n| <= nmax and the core wavenumbers; the initial panel width
    is the finest feature scale (:func:`_characteristic_wavenumbers`, pi / L and, when moving,
    ten times the xi-width c / (2 m v) of the lightest-damped resonance), floored at
    MIN_PANEL_FRACTION of X.
    """
    core, features = _characteristic_wavenumbers(track, omega0)
    L = track.L
    X = 2.0 * math.pi * (nmax + 1) / L + settings.core_factor * max(core)
    widths = [math.pi / L, min(features)]
    if speed > 0.0:
        widths.append(10.0 * min(decay_rates(track)) / speed)
    # a free wave with |lam| -> 0 (at isolated frequencies) would ask for ever finer panels:
    # the initial width is floored at MIN_PANEL_FRACTION of X, the refinement does the rest
    h0 = max(settings.step_factor * min(widths), MIN_PANEL_FRACTION * X)
    n_pan = max(8, int(math.ceil(2.0 * X / h0)))
    return X, np.linspace(-X, X, n_pan + 1)


@dataclass
class PFResult:
    """An xi-integral of the Periodic-Fourier method with its numerical record."""

    value: np.ndarray               #: integrated outputs (see the producing function)
    error: float                    #: estimated absolute error (same unit as value)
    rel_error: float                #: error relative to max |value|
    n_nodes: int
    converged: bool
    info: dict = field(default_factory=dict)


def _integrate(track, speed, omega0, harmonics, nmax, settings, make_projections,
               progress=None):
    """xi-integral / (2 pi) of projections, shape (n_out, Q, Nn), as a :class:`PFResult`."""
    X, breaks = quadrature_layout(track, speed, omega0, nmax, settings)
    posts = []

    def panel_func(xi, wk, wg):
        sol = solve_nodes(track, xi.ravel(), omega0, speed, harmonics)
        projections = make_projections(sol)
        if not posts:
            posts.extend(pr.post for pr in projections)
        return (_panel_sums(projections, sol, wk, xi.shape[0]).swapaxes(0, 1),
                _panel_sums(projections, sol, wg, xi.shape[0]).swapaxes(0, 1))

    res = integrate_real_line(panel_func, breaks, scale=X, tol=settings.rtol,
                              error_norm=relative_max_norm,
                              max_nodes=settings.max_nodes, progress=progress)
    value = res.value / (2.0 * math.pi)
    value = np.stack([v if post is None else v * post for v, post in zip(value, posts)])
    ref = float(np.abs(value).max()) or 1.0
    return PFResult(value=value, error=res.error * ref, rel_error=res.error,
                    n_nodes=res.n_nodes, converged=res.converged,
                    info=dict(core_half_width=X, initial_panels=breaks.size - 1,
                              final_panels=res.n_panels))


def _check_speed(speed):
    speed = float(speed)
    if not math.isfinite(speed) or speed < 0.0:
        raise ValueError(f'speed must be finite and >= 0 m/s (use the mirrored phase for '
                         f'travel in -x), got {speed}')
    return speed


def moving_load_response(track, speed, omega0, s, *, component='rail', offset=0.0,
                         settings=None):
    """Periodic part w(s) (m/N) of the response to a harmonic moving load at positions s (m).

    The displacement (positive downward) at ``s + offset`` of ``component`` ('rail' or
    'slab') when a unit downward load ``exp(i omega0 t) delta(x - v t)`` is at position s of the
    unit is ``exp(i omega0 t) w(s)``; at v = 0 this is the stationary harmonic receptance.
    Returns a :class:`PFResult` whose value has the shape of s.
    """
    speed = _check_speed(speed)
    settings = settings or QuadratureSettings()
    s = np.atleast_1d(np.asarray(s, dtype=float))
    res = _integrate(track, speed, float(omega0), [0], 0, settings,
                     lambda sol: [field_projection(track, sol, s, component, offset)])
    res.value = res.value[0, :, 0]
    return res


def harmonic_receptance(track, speed, S, *, omega0=0.0, outputs=(('rail', 0.0),),
                        columns=None, settings=None, progress=None):
    """Harmonic receptance matrices H (m/N) at speed v (m/s) for harmonics |p|, |n| <= S.

    Returns a :class:`PFResult` whose value has shape ``(len(outputs), 2S+1, 2S+1)``:
    ``value[k, p + S, n + S]`` is the amplitude of the displacement harmonic
    ``exp(i (omega0 + w_p) t)`` of output k (component, offset ahead of the load in m) per
    unit amplitude of the moving load harmonic ``exp(i (omega0 + w_n) t)``, w_n = 2 pi n v / L.
    ``columns`` restricts the load harmonics n (the last axis then follows ``columns``); all
    requested columns share the free waves and the factorised unit matrix of every node.
    """
    speed = _check_speed(speed)
    settings = settings or QuadratureSettings()
    S = int(S)
    if S < 0:
        raise ValueError(f'S must be >= 0, got {S}')
    p_out = np.arange(-S, S + 1)
    harmonics = p_out if columns is None else np.asarray(columns, dtype=int)
    if np.abs(harmonics).max(initial=0) > S:
        raise ValueError(f'columns must lie in [-S, S] = [{-S}, {S}]')

    def projections(sol):
        return [harmonic_projection(track, sol, p_out, comp, d) for comp, d in outputs]

    return _integrate(track, speed, float(omega0), harmonics, S, settings, projections,
                      progress=progress)
