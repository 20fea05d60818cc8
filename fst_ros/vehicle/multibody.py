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
