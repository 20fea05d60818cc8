"""Half vehicle on the periodic track by harmonic balance (Hussein & Hunt 2004, eqs. 7-12).

The sprung mass M1 rides on the suspension (ku, cu) over the unsprung mass M2, which is in
contact with the rail (rigidly, or through a linearised Hertzian spring kH). Wheel and rail are
smooth: the only excitation is the slab-periodic track stiffness under the moving wheel, so at
constant speed v every quantity is periodic with the slab-passing frequency and is written as
a Fourier series over w_n = 2 pi n v / L, |n| <= S.

Conventions: displacements positive downward; the contact force F is the force of the wheel on
the rail, positive when compressive (downward), in N; time factor exp(+i w t); slab phase s in
[0, L) is the wheel position measured from a slab joint (s = v t).

Per harmonic, eliminating the sprung mass gives the force the unsprung mass needs to follow a
displacement Z2: ``F_n = W delta_n0 + V(w_n) Z2_n`` with W = (M1 + M2) g and the vehicle's
dynamic stiffness ``V(w) = w^2 [M2 + M1 Ks / (Ks - M1 w^2)]``, ``Ks = ku + i w cu``. The rail
displacement harmonics under the moving wheel are ``Y = H(v) F`` (harmonic receptance of the
track) and contact closes the loop: ``Z2 = Y`` (rigid) or ``Z2 = Y + F / kH``:

    (I - diag(V) (H + I / kH)) F = W e_0.

V(0) = 0, so the mean contact force is exactly the weight W: static equilibrium is built in.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def harmonic_frequencies(speed, L, S):
    """Angular frequencies w_n = 2 pi n v / L (rad/s) for n = -S..S."""
    return 2.0 * math.pi * np.arange(-S, S + 1) * float(speed) / L


def suspension_stiffness(vehicle, omega):
    """Complex suspension stiffness Ks = ku + i w cu (N/m) at omega (rad/s)."""
    return vehicle.ku + 1j * np.asarray(omega, dtype=float) * vehicle.cu


def vehicle_dynamic_stiffness(vehicle, omega):
    """V(w) (N/m): wheel force per unit unsprung displacement harmonic, excluding the weight.

    ``V = w^2 (M2 + M1 Ks / (Ks - M1 w^2))``; positive real part = mass-like (inertia resists).
    """
    omega = np.asarray(omega, dtype=float)
    Ks = suspension_stiffness(vehicle, omega)
    return omega ** 2 * (vehicle.M2 + vehicle.M1 * Ks / (Ks - vehicle.M1 * omega ** 2))


def sprung_transfer(vehicle, omega):
    """Z1 / Z2 (dimensionless): sprung-mass displacement per unsprung displacement harmonic."""
    Ks = suspension_stiffness(vehicle, omega)
    return Ks / (Ks - vehicle.M1 * np.asarray(omega, dtype=float) ** 2)


@dataclass
class PeriodicSolution:
    """Steady periodic response of the half vehicle at one speed (harmonics n = -S..S).

    Arrays are complex Fourier coefficients over the slab phase: ``x(s) = sum_n X_n
    exp(2 pi i n s / L)``. Units: N (force), m (displacements).
    """

    speed: float               #: m/s (>= 0)
    L: float                   #: slab length, m
    weight: float              #: (M1 + M2) g, N
    force: np.ndarray          #: contact force harmonics F_n, N
    rail: np.ndarray           #: rail displacement under the wheel Y_n, m
    unsprung: np.ndarray       #: unsprung displacement Z2_n, m
    sprung: np.ndarray         #: sprung displacement Z1_n, m
    residual: float            #: harmonic-balance residual |A F - W e0|_inf / W

    @property
    def S(self):
        """Highest harmonic index."""
        return (self.force.size - 1) // 2

    def _series(self, coef, s):
        s = np.asarray(s, dtype=float)
        n = np.arange(-self.S, self.S + 1)
        return (np.exp(2j * math.pi * np.multiply.outer(s, n) / self.L) @ coef).real

    def contact_force(self, s):
        """Contact force (N, compressive positive) at slab phase s (m)."""
        return self._series(self.force, s)

    def rail_displacement(self, s):
        """Rail displacement under the wheel (m, downward positive) at slab phase s (m)."""
        return self._series(self.rail, s)

    def unsprung_displacement(self, s):
        """Unsprung-mass displacement (m, downward positive) at slab phase s (m)."""
        return self._series(self.unsprung, s)

    def sprung_displacement(self, s):
        """Sprung-mass displacement (m, downward positive) at slab phase s (m)."""
        return self._series(self.sprung, s)

    def phase_grid(self, oversample=16):
        """Slab phases (m) resolving every harmonic ``oversample`` times."""
        n = max(64, oversample * (2 * self.S + 1))
        return np.linspace(0.0, self.L, n, endpoint=False)

    def force_extrema(self):
        """(max, min) contact force over one slab period (N), on a fine phase grid."""
        f = self.contact_force(self.phase_grid())
        return float(f.max()), float(f.min())

    def dmf(self):
        """Dynamic magnification factors (max force / W, min force / W), dimensionless."""
        fmax, fmin = self.force_extrema()
        return fmax / self.weight, fmin / self.weight

    @property
    def loss_of_contact(self):
        """True when the predicted force drops to zero or below somewhere on the slab.

        The linear contact model is then invalid (the wheel would lift off); results must not
        be trusted there.
        """
        return self.force_extrema()[1] <= 0.0

    def truncated(self, S):
        """The same coefficients kept only for |n| <= S (for truncation studies)."""
        k = self.S - S
        sl = slice(k, k + 2 * S + 1)
        return PeriodicSolution(self.speed, self.L, self.weight, self.force[sl], self.rail[sl],
                                self.unsprung[sl], self.sprung[sl], self.residual)


def coupling_matrix(vehicle, H, speed, L):
    """Matrix A = I - diag(V)(H + I/kH) of the harmonic balance (dimensionless).

    H (2S+1 square, m/N) is the rail receptance under the moving load at this speed.
    """
    S = (H.shape[0] - 1) // 2
    V = vehicle_dynamic_stiffness(vehicle, harmonic_frequencies(speed, L, S))
    G = H if vehicle.kH is None else H + np.eye(H.shape[0]) / vehicle.kH
    return np.eye(H.shape[0]) - V[:, None] * G


def solve_periodic(vehicle, H, speed, L):
    """Solve the harmonic balance at one speed; returns a :class:`PeriodicSolution`.

    H is the (2S+1)x(2S+1) rail receptance (m/N) at ``speed`` (m/s); L the slab length (m).
    """
    S = (H.shape[0] - 1) // 2
    W = vehicle.weight
    A = coupling_matrix(vehicle, H, speed, L)
    rhs = np.zeros(2 * S + 1, dtype=complex)
    rhs[S] = W
    F = np.linalg.solve(A, rhs)
    residual = float(np.abs(A @ F - rhs).max() / W)
    Y = H @ F
    Z2 = Y if vehicle.kH is None else Y + F / vehicle.kH
    Z1 = sprung_transfer(vehicle, harmonic_frequencies(speed, L, S)) * Z2
    # n = 0: the sprung mass sits statically on the suspension
    Z1[S] = Z2[S] + vehicle.M1 * vehicle.g / vehicle.ku
    return PeriodicSolution(float(speed), float(L), W, F, Y, Z2, Z1, residual)


def central_block(H, S):
    """Leading block of H for harmonics |p|, |n| <= S (H for the larger S keeps these entries)."""
    k = (H.shape[-1] - 1) // 2 - S
    if k < 0:
        raise ValueError(f'H has only {(H.shape[-1] - 1) // 2} harmonics, {S} requested')
    return H[..., k:k + 2 * S + 1, k:k + 2 * S + 1]


def truncation_errors(vehicle, H, speed, L, S_values):
    """Measured truncation error of the contact force for each S in S_values (dimensionless).

    Solves the coupling with the leading block of H for every S and returns
    ``max_s |F_S(s) - F_Smax(s)| / W`` against the solution with all harmonics of H.
    """
    full = solve_periodic(vehicle, H, speed, L)
    s = full.phase_grid()
    ref = full.contact_force(s)
    return np.array([np.abs(solve_periodic(vehicle, central_block(H, S), speed, L)
                            .contact_force(s) - ref).max() / full.weight for S in S_values])
