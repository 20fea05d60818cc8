"""A small vertical multibody assembly: rigid bodies in bounce (and pitch) joined by springs.

A vehicle is a set of rigid bodies, each with a bounce DOF ``z`` (m, downward positive) and,
when it has a pitch inertia, a pitch DOF ``theta`` (rad): the downward displacement of the body
at chainage ``x`` is ``z + theta (x - x_c)`` (x_c its centre; x increases towards the front of
the vehicle). Spring-dashpot links (k in N/m, c in N*s/m) join a point of one body to a point
of another. Contact bodies (the wheelsets) carry the contact forces: the rail pushes each one
up by its contact force F_j (the wheel's force on the rail, positive compressive). Gravity acts
downward on every body. The equations of motion are

    M q'' + C q' + K q = G - B F,     B[:, j] = the bounce DOF of contact body j.

For harmonic motion ``exp(i w t)`` the dynamic stiffness is ``D(w) = K + i w C - w^2 M``;
condensing the other DOFs onto the contact DOFs gives the vehicle's dynamic stiffness at the
contact points, ``V(w) = -(D_cc - D_ci D_ii^-1 D_ic)`` (N/m, n_contact x n_contact): the contact
force harmonics needed to move the contact points by Z, excluding the weight,
``F = W_s delta_w0 + V(w) Z``. ``W_s`` (N) are the static contact loads on level rigid supports
(:meth:`Assembly.static_contact_loads`). For a statically determinate vehicle (each body resting
on two supports, e.g. a car on two two-axle bogies, or the half vehicle) V(0) = 0: the mean
contact forces are the static loads whatever the track does.

This is the general form of the half vehicle's ``V = w^2 (M2 + M1 Ks / (Ks - M1 w^2))``
(:func:`fst_ros.vehicle.coupling.vehicle_dynamic_stiffness`), which it reproduces.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Body:
    """A rigid body: mass (kg), centre chainage x (m), pitch inertia (kg*m^2; None: no pitch)."""

    name: str
    mass: float
    x: float = 0.0
    pitch_inertia: float | None = None


@dataclass(frozen=True)
class Link:
    """A spring-dashpot between point x (m) of body ``upper`` and the same point of ``lower``.

    ``k`` in N/m, ``c`` in N*s/m; bodies are given by name. The link force compresses when the
    upper body moves down relative to the lower one.
    """

    upper: str
    lower: str
    x: float
    k: float
    c: float = 0.0


class Assembly:
    """Mass, damping and stiffness matrices of bodies and links, and their condensation.

    Parameters
    ----------
    bodies : sequence of Body
    links : sequence of Link
    contacts : sequence of str
        Names of the contact bodies, in wheelset order (each needs no pitch DOF).
    g : float
        Gravitational acceleration, m/s^2.
    """

    def __init__(self, bodies, links, contacts, g):
        self.bodies = tuple(bodies)
        self.links = tuple(links)
        self.g = float(g)
        names = [b.name for b in self.bodies]
        if len(set(names)) != len(names):
            raise ValueError(f'body names must be unique, got {names}')
        self._body = {b.name: b for b in self.bodies}
        dofs = []
        for b in self.bodies:
            dofs.append((b.name, 'bounce'))
            if b.pitch_inertia is not None:
                dofs.append((b.name, 'pitch'))
        self.dofs = tuple(dofs)
        self._index = {d: i for i, d in enumerate(self.dofs)}
        for c in contacts:
            if c not in self._body or self._body[c].pitch_inertia is not None:
                raise ValueError(f'contact body {c!r} must be a body without a pitch DOF')
        self.contacts = tuple(contacts)
        self.contact_dofs = np.array([self._index[(c, 'bounce')] for c in self.contacts])
        other = np.setdiff1d(np.arange(len(self.dofs)), self.contact_dofs)
        self.internal_dofs = other
        self.M, self.C, self.K = self._matrices()
        self.G = np.array([self._body[name].mass * self.g if kind == 'bounce' else 0.0
                           for name, kind in self.dofs])

    @property
    def n_dof(self):
        """Number of DOFs."""
        return len(self.dofs)

    def point_vector(self, body, x):
        """Row vector u (n_dof,): the downward displacement of ``body`` at chainage x is u q."""
        b = self._body[body]
        u = np.zeros(self.n_dof)
        u[self._index[(body, 'bounce')]] = 1.0
        if b.pitch_inertia is not None:
            u[self._index[(body, 'pitch')]] = x - b.x
        return u

    def _matrices(self):
        n = self.n_dof
        M = np.zeros((n, n))
        for b in self.bodies:
            i = self._index[(b.name, 'bounce')]
            M[i, i] = b.mass
            if b.pitch_inertia is not None:
                j = self._index[(b.name, 'pitch')]
                M[j, j] = b.pitch_inertia
        K = np.zeros((n, n))
        C = np.zeros((n, n))
        for ln in self.links:
            e = self.point_vector(ln.upper, ln.x) - self.point_vector(ln.lower, ln.x)
            K += ln.k * np.outer(e, e)
            C += ln.c * np.outer(e, e)
        return M, C, K

    def dynamic_stiffness(self, omega):
        """D(w) = K + i w C - w^2 M (N/m, N, N*m per DOF), shape (len(omega), n, n)."""
        w = np.atleast_1d(np.asarray(omega, dtype=float))[:, None, None]
        return self.K + 1j * w * self.C - w * w * self.M

    def contact_stiffness(self, omega):
        """V(w) (N/m) at the contact points, shape (len(omega), n_c, n_c) (module docstring).

        ``F = V Z`` are the contact force harmonics (compressive positive) that move the contact
        points by Z (downward positive), with the internal DOFs free.
        """
        D = self.dynamic_stiffness(omega)
        c, i = self.contact_dofs, self.internal_dofs
        Dcc = D[:, c[:, None], c[None, :]]
        if i.size == 0:
            return -Dcc
        Dci = D[:, c[:, None], i[None, :]]
        Dii = D[:, i[:, None], i[None, :]]
        Dic = D[:, i[:, None], c[None, :]]
        return -(Dcc - Dci @ np.linalg.solve(Dii, Dic))

    def contact_receptance(self, omega):
        """Dynamic receptance (m/N) of the vehicle at its contact points, (len(omega), n_c, n_c):
        the contact points' displacement harmonics (downward) per harmonic force applied to
        the vehicle there (downward), ``B^T D(w)^-1 B`` (w != 0: a free vehicle has rigid-body
        modes, so it is unbounded at w = 0). Equals ``-inv(V(w))`` (:meth:`contact_stiffness`,
        computed the other way round).
        """
        D = self.dynamic_stiffness(omega)
        c = self.contact_dofs
        n = self.n_dof
        B = np.zeros((n, c.size))
        B[c, np.arange(c.size)] = 1.0
        return B.T @ np.linalg.solve(D, np.broadcast_to(B, D.shape[:1] + B.shape))

    def static_contact_loads(self):
        """Contact forces W_s (N, compressive positive) on level rigid supports (z_c = 0)."""
        c, i = self.contact_dofs, self.internal_dofs
        Gc = self.G[c]
        if i.size == 0:
            return Gc.copy()
        Kci = self.K[np.ix_(c, i)]
        Kii = self.K[np.ix_(i, i)]
        return Gc - Kci @ np.linalg.solve(Kii, self.G[i])

    def static_displacements(self, contact_displacement):
        """All DOFs (m, rad) in static equilibrium over contact displacements z_c (m)."""
        zc = np.asarray(contact_displacement, dtype=float)
        c, i = self.contact_dofs, self.internal_dofs
        q = np.zeros(self.n_dof)
        q[c] = zc
        if i.size:
            Kii = self.K[np.ix_(i, i)]
            q[i] = np.linalg.solve(Kii, self.G[i] - self.K[np.ix_(i, c)] @ zc)
        return q

    def internal_transfer(self, omega):
        """Internal DOF harmonics per contact displacement harmonic, (len(omega), n_i, n_c)."""
        D = self.dynamic_stiffness(omega)
        c, i = self.contact_dofs, self.internal_dofs
        return -np.linalg.solve(D[:, i[:, None], i[None, :]], D[:, i[:, None], c[None, :]])

    def fixed_contact_frequencies(self):
        """Undamped natural frequencies (Hz) of the vehicle with its contact points held."""
        i = self.internal_dofs
        if i.size == 0:
            return np.zeros(0)
        Kii = self.K[np.ix_(i, i)]
        Mii = self.M[np.ix_(i, i)]
        lam = np.linalg.eigvals(np.linalg.solve(Mii, Kii)).real
        return np.sort(np.sqrt(np.maximum(lam, 0.0)) / (2.0 * math.pi))

    def fixed_contact_modes(self):
        """(frequencies Hz, mode shapes (n_i, n_modes)) with the contact points held."""
        i = self.internal_dofs
        Kii = self.K[np.ix_(i, i)]
        Mii = self.M[np.ix_(i, i)]
        lam, vec = np.linalg.eig(np.linalg.solve(Mii, Kii))
        order = np.argsort(lam.real)
        return np.sqrt(np.maximum(lam.real[order], 0.0)) / (2.0 * math.pi), vec[:, order].real


class ModalContactStiffness:
    """Fast evaluation of :meth:`Assembly.contact_stiffness` for many frequencies.

    The internal dynamic stiffness is inverted once, by the eigenvalues lambda_r of its
    first-order (state-space) form: ``D_ii(s)^-1 = sum_r z_r y_r / (s - lambda_r)``, s = i w, so
    ``V(w) = -D_cc(s) + sum_r g_r(s) (T0_r + s T1_r + s^2 T2_r)`` with g_r = 1 / (s - lambda_r)
    and rank-one n_c x n_c matrices T precomputed from the coupling blocks. One call costs a
    few small matrix products instead of a batched linear solve (the online solver evaluates
    V at every harmonic of every new speed). :meth:`max_deviation` compares it with the direct
    condensation.
    """

    def __init__(self, assembly):
        self.assembly = asm = assembly
        c, i = asm.contact_dofs, asm.internal_dofs
        self.Kcc, self.Ccc, self.Mcc = (X[np.ix_(c, c)] for X in (asm.K, asm.C, asm.M))
        n = i.size
        self.n_modes = 2 * n
        if n == 0:
            self.T = np.zeros((0, c.size * c.size), dtype=complex)
            self.lam = np.zeros(0, dtype=complex)
            return
        M, C, K = (X[np.ix_(i, i)] for X in (asm.M, asm.C, asm.K))
        Minv = np.linalg.inv(M)
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -Minv @ C]])
        lam, Z = np.linalg.eig(A)
        Zi = np.linalg.inv(Z)
        left = Z[:n, :]                                   # (n, 2n)
        right = Zi[:, n:] @ Minv                          # (2n, n)
        Kci, Cci, Mci = (X[np.ix_(c, i)] for X in (asm.K, asm.C, asm.M))
        Kic, Cic, Mic = (X[np.ix_(i, c)] for X in (asm.K, asm.C, asm.M))
        P = [X @ left for X in (Kci, Cci, Mci)]           # (n_c, 2n) each, powers s^0..2
        Q = [right @ X for X in (Kic, Cic, Mic)]          # (2n, n_c)
        T = np.zeros((5, 2 * n, c.size, c.size), dtype=complex)   # by power of s
        for a in range(3):
            for b in range(3):
                T[a + b] += np.einsum('jr,rk->rjk', P[a], Q[b])
        self.lam = lam
        self.T = np.ascontiguousarray(T.reshape(5 * 2 * n, -1))          # (5 r, n_c^2)

    def __call__(self, omega):
        """V(w) (N/m), shape (len(omega), n_c, n_c), as Assembly.contact_stiffness."""
        s = 1j * np.atleast_1d(np.asarray(omega, dtype=float))
        s2 = s * s
        out = -(self.Kcc + s[:, None, None] * self.Ccc + s2[:, None, None] * self.Mcc)
        if self.lam.size:
            g = 1.0 / (s[:, None] - self.lam[None, :])                    # (w, r)
            powers = np.stack([np.ones_like(s), s, s2, s2 * s, s2 * s2], axis=1)   # (w, 5)
            E = (powers[:, :, None] * g[:, None, :]).reshape(s.size, -1)  # (w, 5 r)
            out += (E @ self.T).reshape(out.shape)
        return out

    def max_deviation(self, omega):
        """max |V_modal - V_direct| / max |V_direct| at the frequencies omega (rad/s)."""
        direct = self.assembly.contact_stiffness(omega)
        scale = np.abs(direct).max() or 1.0
        return float(np.abs(self(omega) - direct).max() / scale)
