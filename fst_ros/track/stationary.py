"""Stationary harmonic point load on the periodic floating-slab track (repeating-unit method).

Independent of the Periodic-Fourier solver: no wavenumber integral, no travelling load. At one
frequency omega (time factor exp(i omega t)):

1. the exact dynamic stiffness of one repeating unit (rail + slab beams over [0, L], slab ends
   free and condensed out, or joined for a continuous slab) relates the junction DOFs
   (rail displacement and slope at x = 0 and x = L) to the junction forces;
2. the semi-infinite track on either side is condensed onto its junction as an impedance
   (Z_R, Z_L) by cyclic reduction (repeated doubling of the chain of units) — the exact
   limit of the decaying Floquet waves, without an eigenvalue problem;
3. the loaded unit carries the Green's function of the uniform two-beam track for the point
   load plus 8 free waves fitted to the impedances at its ends and free slab ends.

Also: Floquet propagation constants of the periodic track, the cut-on (pass-band edge)
frequencies, and the phase-modification approximation of a moving load (Hussein & Hunt 2004,
Fig. 3): moving response at x0 ~ stationary response at x0 times exp(i omega0 x0 / v).
Conventions: displacement and load positive downward; receptances in m/N; x0 in m from a slab
joint (0 <= x0 <= L); forces applied to an element end are (transverse force, moment) in the
direction of (y, dy/dx).
"""
from __future__ import annotations

import math

import numpy as np

from fst_ros.track.waves import wave_reference, wave_roots

_MAX_DOUBLINGS = 80


# ---------------------------------------------------------------------------------------------
# end states of a wave expansion


def _beam_rows(track):
    """(bending stiffness, component index) of each beam with DOFs: rail, and slab if EI2 > 0."""
    rows = [(track.EI1, 0)]
    if track.EI2 > 0.0:
        rows.append((track.EI2, 1))
    return rows


def end_state(track, lam, u, xref, x):
    """Matrices (q, f) mapping wave amplitudes to end DOFs and end forces at abscissa x.

    q rows: (y, y') of each beam (rail, then slab when EI2 > 0); f rows: the force and moment
    applied to a segment *starting* at x (a left end): (EI y''', -EI y'') per beam. For a right
    end the applied forces are -f. Shapes (ndof, nw); lam, u (2, nw), xref (nw,) from
    :func:`fst_ros.track.waves.wave_roots` and wave_reference.
    """
    e = np.exp(lam * (x - xref))
    q, f = [], []
    for EI, c in _beam_rows(track):
        q += [u[c] * e, u[c] * lam * e]
        f += [EI * u[c] * lam ** 3 * e, -EI * u[c] * lam ** 2 * e]
    return np.array(q), np.array(f)


def _waves(track, omega, length):
    lam, u = wave_roots(track, np.array([omega], dtype=float))
    lam, u = lam[0], u[0]
    return lam, u, wave_reference(lam, length)


def element_stiffness(track, omega, length):
    """Exact dynamic stiffness (ndof*2 square, N/m etc.) of a two-beam segment of given length.

    DOF order: left end (y1, y1', y2, y2'), right end (same); rail only when EI2 == 0.
    Forces are those applied to the segment's ends.
    """
    lam, u, xref = _waves(track, omega, length)
    q0, f0 = end_state(track, lam, u, xref, 0.0)
    qL, fL = end_state(track, lam, u, xref, length)
    Bq = np.vstack([q0, qL])
    Bf = np.vstack([f0, -fL])
    return np.linalg.solve(Bq.T, Bf.T).T                            # Bf @ inv(Bq)


def unit_stiffness(track, omega):
    """Dynamic stiffness of one repeating unit on its junction DOFs, as blocks (A, B, C, D).

    Junction DOFs at each end: rail (y, y'), plus slab (y, y') for a continuous slab. With
    free slab ends the slab DOFs carry no external force and are condensed out. A = K_LL,
    B = K_LR, C = K_RL, D = K_RR.
    """
    K = element_stiffness(track, omega, track.L)
    nd = K.shape[0] // 2
    junction = _junction_dofs(track, nd)
    if len(junction) < K.shape[0]:
        inner = [i for i in range(K.shape[0]) if i not in junction]
        Kjj = K[np.ix_(junction, junction)]
        Kji = K[np.ix_(junction, inner)]
        Kij = K[np.ix_(inner, junction)]
        Kii = K[np.ix_(inner, inner)]
        K = Kjj - Kji @ np.linalg.solve(Kii, Kij)
    h = K.shape[0] // 2
    return K[:h, :h], K[:h, h:], K[h:, :h], K[h:, h:]


def _junction_dofs(track, nd):
    """Indices (into left+right end DOFs) of the DOFs shared between neighbouring units."""
    per_end = list(range(nd)) if (track.continuous or nd == 2) else [0, 1]
    return per_end + [nd + i for i in per_end]


def semi_infinite_impedances(track, omega, *, tol=1e-15):
    """Junction impedances (Z_L, Z_R) of the semi-infinite tracks left and right of a junction.

    Z_R maps the junction DOFs to the force needed to impose them on the track to the right
    (Z_L: to the left), by cyclic reduction of the chain of units. Raises RuntimeError when the
    chain does not converge (undamped propagating waves).
    """
    A, B, C, D = unit_stiffness(track, omega)
    scale = np.abs(A).max()
    for _ in range(_MAX_DOUBLINGS):
        S = D + A
        SB = np.linalg.solve(S, B)
        SC = np.linalg.solve(S, C)
        A, B, C, D = A - B @ SC, -B @ SB, -C @ SC, D - C @ SB
        if max(np.abs(B).max(), np.abs(C).max()) <= tol * scale:
            return D, A
    raise RuntimeError(f'semi-infinite impedance did not converge at omega={omega} rad/s '
                       '(is the track damped?)')


# ---------------------------------------------------------------------------------------------
# Green's function of the uniform track and the loaded unit


def _green_amplitudes(track, lam, u):
    """Amplitudes (nw,) of the uniform-track Green's function for a unit rail point load.

    Waves with Re lam < 0 form the solution ahead of the load (x > x0), the others behind it;
    jumps at the load: rail y''' jumps by 1/EI1, everything else continuous.
    """
    ahead = lam.real < 0.0
    sign = np.where(ahead, 1.0, -1.0)
    rows, rhs = [], []
    for EI, c in _beam_rows(track):
        for k in range(4):
            rows.append(sign * u[c] * lam ** k)
            rhs.append(1.0 / EI if (c == 0 and k == 3) else 0.0)
    if track.EI2 == 0.0:
        pass  # the slab is algebraic: no further conditions
    M = np.array(rows)
    scale = np.abs(M).max(axis=1, keepdims=True)
    return np.linalg.solve(M / scale, np.array(rhs, dtype=complex) / scale[:, 0]), ahead


def _green_state(track, lam, u, amp, ahead, r, right_end=False):
    """(q, f) end-state vectors of the Green's function at distance r from the load.

    At r == 0 the state is taken on the side of the unit the end belongs to (a load exactly at
    a joint is inside the loaded unit): behind the load at a left end, ahead at a right end.
    """
    use = ahead if (r > 0.0 or (r == 0.0 and right_end)) else ~ahead
    e = _masked_exp(lam * r, use) * amp
    q, f = [], []
    for EI, c in _beam_rows(track):
        q += [np.sum(u[c] * e), np.sum(u[c] * lam * e)]
        f += [EI * np.sum(u[c] * lam ** 3 * e), -EI * np.sum(u[c] * lam ** 2 * e)]
    return np.array(q), np.array(f)


class StationaryModel:
    """Stationary harmonic point load on the rail of the periodic track at one frequency.

    Builds the unit impedances once; :meth:`receptance` then solves a small system per load
    position. omega in rad/s.
    """

    def __init__(self, track, omega):
        self.track = track
        self.omega = float(omega)
        self.lam, self.u, self.xref = _waves(track, self.omega, track.L)
        self.Z_L, self.Z_R = semi_infinite_impedances(track, self.omega)
        self.green, self.ahead = _green_amplitudes(track, self.lam, self.u)
        self.nd = 2 * len(_beam_rows(track))              # DOFs per end
        self.junction = _junction_dofs(track, self.nd)[: len(self.Z_L)]

    def _fit(self, x0):
        """Free-wave amplitudes (nw,) in the loaded unit for a unit load at x0."""
        t = self.track
        L = t.L
        rows, rhs = [], []
        for x, Z, side in ((0.0, self.Z_L, -1.0), (L, self.Z_R, 1.0)):
            q, f = end_state(t, self.lam, self.u, self.xref, x)
            gq, gf = _green_state(t, self.lam, self.u, self.green, self.ahead, x - x0,
                                  right_end=side > 0)
            # force applied to the unit at this end: +f at the left end, -f at the right end
            fa, ga = (f, gf) if side < 0 else (-f, -gf)
            for i in range(self.nd):
                if i in self.junction:
                    j = self.junction.index(i)
                    rows.append(fa[i] + Z[j] @ q[: len(Z)])
                    rhs.append(-(ga[i] + Z[j] @ gq[: len(Z)]))
                else:  # free slab end: no force
                    rows.append(fa[i])
                    rhs.append(-ga[i])
        M = np.array(rows)
        scale = np.abs(M).max(axis=1, keepdims=True)
        return np.linalg.solve(M / scale, np.array(rhs) / scale[:, 0])

    def receptance(self, x0, x=None, component='rail'):
        """Displacement (m/N, complex) at x (default x0) in the loaded unit, unit load at x0.

        x0 and x in [0, L] (m from the unit's left joint); component 'rail' or 'slab'.
        """
        L = self.track.L
        x0 = float(x0)
        if not 0.0 <= x0 <= L:
            raise ValueError(f'load position must be in [0, L={L}] m, got {x0}')
        x = x0 if x is None else float(x)
        c = {'rail': 0, 'slab': 1}[component]
        b = self._fit(x0)
        r = x - x0
        use = self.ahead if r > 0.0 else ~self.ahead
        green = np.sum(_masked_exp(self.lam * r, use) * self.green * self.u[c])
        return complex(green + np.sum(b * self.u[c] * np.exp(self.lam * (x - self.xref))))

    def receptances(self, x0):
        """Rail displacement under the load (m/N) for an array of load positions x0 (m)."""
        return np.array([self.receptance(x) for x in np.atleast_1d(x0)])

    # -- whole-track integrals (equilibrium checks) ------------------------------------------
    def integrated_response(self, x0):
        """Integrals over the whole track (m^2/N) of rail and slab displacement, load at x0.

        Dynamic equilibrium of the track requires
        ``K2 * int(y2) - omega^2 (m1 int(y1) + m2 int(y2)) = 1`` (the unit load).
        """
        t = self.track
        L = t.L
        b = self._fit(x0)
        own = self._unit_integrals_green(x0) + self._unit_integrals_waves(b)
        # neighbouring units, from the junction states at x = 0 and x = L
        q0 = self._state_at(b, x0, 0.0)
        qL = self._state_at(b, x0, L)
        A, B, C, D = unit_stiffness(t, self.omega)
        T_R = -np.linalg.solve(D + self.Z_R, C)          # q_{m+1} = T_R q_m, m >= 1
        T_L = -np.linalg.solve(A + self.Z_L, B)          # q_{m-1} = T_L q_m, m <= 0
        eye = np.eye(len(q0))
        sum_R = np.linalg.solve(eye - T_R, qL)             # sum over m >= 1 of q_m
        sum_L = np.linalg.solve(eye - T_L, q0)             # sum over m <= 0 of q_m
        R = self._unit_integral_map()                    # integrals = R @ [q_left; q_right]
        right = R @ np.concatenate([sum_R, T_R @ sum_R])
        left = R @ np.concatenate([T_L @ sum_L, sum_L])
        return own + right + left

    def _state_at(self, b, x0, x):
        q, _ = end_state(self.track, self.lam, self.u, self.xref, x)
        gq, _ = _green_state(self.track, self.lam, self.u, self.green, self.ahead, x - x0,
                             right_end=x > 0.0)
        return (q @ b + gq)[: len(self.Z_L)]

    def _mean_weights(self, a, b):
        """int_a^b exp(lam (x - xref)) dx for every wave (m)."""
        lam, xref = self.lam, self.xref
        return np.array([_int_exp(lj, a - xr, b - xr) for lj, xr in zip(lam, xref)])

    def _unit_integrals_waves(self, amp):
        w = self._mean_weights(0.0, self.track.L)
        return np.array([np.sum(amp * self.u[c] * w) for c in (0, 1)])

    def _unit_integrals_green(self, x0):
        L = self.track.L
        out = np.zeros(2, dtype=complex)
        for j, (l, a) in enumerate(zip(self.lam, self.green)):
            span = (0.0, L - x0) if self.ahead[j] else (-x0, 0.0)
            out += a * self.u[:, j] * _int_exp(l, *span)
        return out

    def _unit_integral_map(self):
        """Matrix (2, 2*nj) from junction DOFs of an unloaded unit to its (int y1, int y2)."""
        t = self.track
        K = element_stiffness(t, self.omega, t.L)
        nd = K.shape[0] // 2
        junction = _junction_dofs(t, nd)
        inner = [i for i in range(K.shape[0]) if i not in junction]
        expand = np.zeros((K.shape[0], len(junction)), dtype=complex)
        expand[junction, np.arange(len(junction))] = 1.0
        if inner:
            expand[inner] = -np.linalg.solve(K[np.ix_(inner, inner)], K[np.ix_(inner, junction)])
        q0, _ = end_state(t, self.lam, self.u, self.xref, 0.0)
        qL, _ = end_state(t, self.lam, self.u, self.xref, t.L)
        amp = np.linalg.solve(np.vstack([q0, qL]), expand)     # (nw, nj)
        w = self._mean_weights(0.0, t.L)
        return np.array([(self.u[c] * w) @ amp for c in (0, 1)])


def _masked_exp(z, mask):
    """exp(z) where mask, 0 elsewhere, without evaluating (possibly overflowing) exp(z) there."""
    return np.where(mask, np.exp(np.where(mask, z, 0.0)), 0.0)


def _int_exp(lam, a, b):
    """int_a^b exp(lam x) dx for complex lam (stable for small lam and large Re lam < 0...)."""
    if abs(lam * (b - a)) < 1e-8:
        return np.exp(lam * a) * (b - a)
    return (np.exp(lam * b) - np.exp(lam * a)) / lam


def stationary_receptance(track, omega, x0):
    """Rail displacement under a stationary unit harmonic load (m/N) at positions x0 (m)."""
    return StationaryModel(track, omega).receptances(x0)


def phase_modified_response(track, speed, omega0, s):
    """Phase-modification approximation of w(s) (m/N) for a moving harmonic load.

    The moving-load response under the load is approximated by the stationary one at the
    load's position: ``y(t) = exp(i omega0 t) Y_st(v t)`` — i.e. the stationary receptance
    ``Y_st(x0)`` times the load phase ``exp(i omega0 x0 / v)`` reached at x0 (Hussein & Hunt
    2004, Fig. 3). Returns Y_st(s), directly comparable with the Periodic-Fourier w(s).
    Positions s in [0, L] m; speed (m/s) only enters through the phase and is unused here.
    """
    del speed
    return stationary_receptance(track, omega0, s)


# ---------------------------------------------------------------------------------------------
# Floquet waves and cut-on frequencies


def floquet_multipliers(track, omega):
    """Floquet multipliers exp(-i k L) (complex, sorted by modulus) of the free track waves.

    Eigenvalues of the unit's quadratic eigenproblem C q + lam (A + D) q + lam^2 B q = 0; for
    a damped track half have modulus < 1 (waves decaying in +x) and half > 1.
    """
    import scipy.linalg

    A, B, C, D = unit_stiffness(track, omega)
    n = A.shape[0]
    I, Z0 = np.eye(n), np.zeros((n, n))
    left = np.block([[Z0, I], [-C, -(A + D)]])
    right = np.block([[I, Z0], [Z0, B]])
    mult = scipy.linalg.eigvals(left, right)
    mult = mult[np.isfinite(mult)]
    return mult[np.argsort(np.abs(mult))]


def least_attenuation(track, omega):
    """Smallest attenuation per unit |ln|multiplier|| over the free waves (Np per slab)."""
    return float(np.abs(np.log(np.abs(floquet_multipliers(track, omega)))).min())


def cut_on_frequencies(track, f_max_hz, *, n_grid=2000):
    """Lower edges (Hz) of the pass bands of the undamped track up to f_max_hz.

    A pass band is where a Floquet wave of the undamped track propagates (|multiplier| = 1);
    damping is set to a negligible value so that the band edges are sharp. The edges are
    located on a frequency grid and refined by bisection.
    """
    light = track.replace(c1=track.c1 * 1e-9, c2=track.c2 * 1e-9)

    def propagates(f):
        return least_attenuation(light, 2.0 * math.pi * f) < 1e-4

    fs = np.linspace(f_max_hz / n_grid, f_max_hz, n_grid)
    flags = np.array([propagates(f) for f in fs])
    edges = []
    for i in np.flatnonzero(~flags[:-1] & flags[1:]):
        lo, hi = fs[i], fs[i + 1]
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if propagates(mid) else (mid, hi)
        edges.append(0.5 * (lo + hi))
    return edges
