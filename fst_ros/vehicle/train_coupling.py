"""A whole train on the periodic track by harmonic balance: every wheelset, coupled through it.

The vehicle (:class:`~fst_ros.vehicle.train.VehicleModel`: a train of cars, or the half
vehicle as its one-wheelset case) runs at constant speed v over the slab track. All its
quantities are periodic in the slab phase ``s = v t`` of wheelset 1 (0 <= s < L from a slab
joint) and are written as Fourier series over ``w_n = 2 pi n v / L``, |n| <= S. Per harmonic
the vehicle's dynamic stiffness at the contact points, V(w_n) (n_w x n_w,
:meth:`~fst_ros.vehicle.multibody.Assembly.contact_stiffness`), gives the contact forces
``F_n = W_s delta_n0 + V(w_n) Z_n`` (W_s: static wheelset loads, Z: wheelset displacements);
the rail under wheelset j moves by ``Y_j = sum_k H_jk F_k`` (cross-receptances,
:mod:`fst_ros.track.cross`), and contact closes the loop, ``Z = Y + F / kH`` (kH: None for
rigid contact):

    (I - V (H + I / kH)) F = W_s e_0,

one linear system of n_w (2S + 1) unknowns, ordered wheelset-major (index j (2S+1) + n + S).
For one wheelset it is the half vehicle's equation (:mod:`fst_ros.vehicle.coupling`). For a
statically determinate vehicle V(0) = 0 and every wheelset's mean force is its static load.

Conventions: N, m, m/s; contact force compressive positive; displacements downward positive;
time factor exp(+i w t); wheelset j at chainage ``x_1 + offsets[j]``.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from fst_ros import ConvergenceWarning
from fst_ros.blas import one_blas_thread
from fst_ros.track.cross import cross_receptance
from fst_ros.vehicle.coupling import harmonic_frequencies
from fst_ros.vehicle.train import VehicleModel


def contact_stiffness_harmonics(model, speed, L, S):
    """V(w_n) (N/m) for n = -S..S, shape (2S+1, n_w, n_w). At w = 0 (n = 0, and every n at
    v = 0) it is the static condensed stiffness, exactly 0 for a statically determinate
    vehicle: entries below 1e-9 N/m there are round-off and set to 0."""
    V = model.contact_stiffness(harmonic_frequencies(speed, L, S))
    static = [S] if speed > 0.0 else slice(None)
    Vs = V[static]
    Vs[np.abs(Vs) < 1e-9] = 0.0
    V[static] = Vs
    return V


def block_matrix(H):
    """(n, n, m, m) blocks -> one (n m) x (n m) matrix, wheelset-major."""
    n, _, m, _ = H.shape
    return H.transpose(0, 2, 1, 3).reshape(n * m, n * m)


def coupling_matrix(model, H, speed, L):
    """A = I - V (H + I/kH) (dimensionless, (n m) square), H of shape (n, n, m, m) in m/N."""
    n, _, m, _ = H.shape
    S = (m - 1) // 2
    V = contact_stiffness_harmonics(model, speed, L, S)              # (m, n, n)
    G = block_matrix(H)
    if model.kH is not None:
        G = G + np.eye(n * m) / model.kH
    Vb = np.einsum('pjk,pq->jpkq', V, np.eye(m)).reshape(n * m, n * m)
    return np.eye(n * m) - Vb @ G


@dataclass
class TrainSolution:
    """Steady periodic response of every wheelset at one speed.

    Arrays are complex Fourier coefficients over the slab phase s of wheelset 1:
    ``x_j(s) = sum_n X[j, n + S] exp(2 pi i n s / L)``. Units: N (forces), m (displacements).
    """

    speed: float                 #: m/s (>= 0)
    L: float                     #: slab length, m
    offsets: np.ndarray          #: (n_w,) m from wheelset 1
    static_loads: np.ndarray     #: (n_w,) N
    force: np.ndarray            #: (n_w, 2S+1) contact force harmonics, N
    rail: np.ndarray             #: (n_w, 2S+1) rail displacement under each wheelset, m
    wheelset: np.ndarray         #: (n_w, 2S+1) wheelset displacement, m
    residual: float              #: |A F - W_s e0|_inf / max W_s
    truncation_error: float = math.nan   #: estimated force truncation error / max W_s
    #: truncation_error <= tol (:func:`steady_response`; None: not assessed)
    converged: bool | None = None
    tol: float = math.nan                #: the truncation tolerance it was assessed against

    @property
    def S(self):
        """Highest harmonic index."""
        return (self.force.shape[-1] - 1) // 2

    @property
    def n_wheelsets(self):
        """Number of wheelsets."""
        return self.force.shape[0]

    def _series(self, coef, s):
        s = np.asarray(s, dtype=float)
        n = np.arange(-self.S, self.S + 1)
        e = np.exp(2j * math.pi * np.multiply.outer(s, n) / self.L)     # (..., m)
        return np.moveaxis((e @ coef.T).real, -1, 0)

    def contact_force(self, s):
        """Contact force (N, compressive positive) of every wheelset, shape (n_w,) + s.shape,
        at slab phase s (m) of wheelset 1."""
        return self._series(self.force, s)

    def rail_displacement(self, s):
        """Rail displacement under every wheelset (m, downward), shape (n_w,) + s.shape."""
        return self._series(self.rail, s)

    def wheelset_displacement(self, s):
        """Wheelset displacement (m, downward, dynamic part plus the rail's mean), (n_w,) +
        s.shape."""
        return self._series(self.wheelset, s)

    def wheelset_phases(self, s):
        """Slab phase (m) of every wheelset when wheelset 1 is at phase s, (n_w,) + s.shape."""
        s = np.asarray(s, dtype=float)
        return np.mod(np.add.outer(self.offsets, s), self.L)

    def phase_grid(self, oversample=16):
        """Slab phases (m) resolving every harmonic ``oversample`` times."""
        n = max(64, oversample * (2 * self.S + 1))
        return np.linspace(0.0, self.L, n, endpoint=False)

    def force_extrema(self):
        """(n_w, 2): max and min contact force of each wheelset over one slab period, N."""
        f = self.contact_force(self.phase_grid())
        return np.stack([f.max(axis=1), f.min(axis=1)], axis=1)

    def dmf(self):
        """(n_w, 2): max and min force over each wheelset's static load (dimensionless)."""
        return self.force_extrema() / self.static_loads[:, None]

    @property
    def loss_of_contact(self):
        """(n_w,) bool: the force drops to zero or below somewhere (linear model invalid)."""
        return self.force_extrema()[:, 1] <= 0.0

    def truncated(self, S):
        """The same coefficients kept only for |n| <= S."""
        k = self.S - S
        sl = slice(k, k + 2 * S + 1)
        return TrainSolution(self.speed, self.L, self.offsets, self.static_loads,
                             self.force[:, sl], self.rail[:, sl], self.wheelset[:, sl],
                             self.residual, self.truncation_error, self.converged, self.tol)


@one_blas_thread
def solve_train(model, H, speed, L):
    """Solve the harmonic balance of the whole vehicle at one speed: a :class:`TrainSolution`.

    Parameters
    ----------
    model : VehicleModel, TrainParams or VehicleParams
    H : ndarray, shape (n_w, n_w, 2S+1, 2S+1)
        Cross-receptances (m/N) at ``speed`` (:func:`fst_ros.track.cross.cross_receptance`).
    speed : float
        m/s.
    L : float
        Slab length, m.
    """
    model = VehicleModel.from_params(model)
    n, _, m, _ = H.shape
    if n != model.n_wheelsets:
        raise ValueError(f'H is for {n} wheelsets, the vehicle has {model.n_wheelsets}')
    S = (m - 1) // 2
    A = coupling_matrix(model, H, speed, L)
    rhs = np.zeros((n, m), dtype=complex)
    rhs[:, S] = model.static_loads
    rhs = rhs.ravel()
    F = np.linalg.solve(A, rhs)
    W = float(model.static_loads.max())
    residual = float(np.abs(A @ F - rhs).max() / W)
    Y = block_matrix(H) @ F
    Z = Y if model.kH is None else Y + F / model.kH
    return TrainSolution(float(speed), float(L), model.offsets.copy(), model.static_loads.copy(),
                         F.reshape(n, m), Y.reshape(n, m), Z.reshape(n, m), residual)


def central_blocks(H, S):
    """H restricted to the harmonics |p|, |n| <= S (the last two axes)."""
    k = (H.shape[-1] - 1) // 2 - S
    if k < 0:
        raise ValueError(f'H has only {(H.shape[-1] - 1) // 2} harmonics, {S} requested')
    return H[..., k:k + 2 * S + 1, k:k + 2 * S + 1]


def truncation_errors(model, H, speed, L, S_values):
    """max over wheelsets and slab phase of |F_S - F_Smax| / max W_s, for each S in S_values."""
    model = VehicleModel.from_params(model)
    full = solve_train(model, H, speed, L)
    s = full.phase_grid()
    ref = full.contact_force(s)
    W = float(model.static_loads.max())
    return np.array([np.abs(solve_train(model, central_blocks(H, S), speed, L)
                            .contact_force(s) - ref).max() / W for S in S_values])


def delta_S(S):
    """Harmonics dropped for the conservative truncation estimate of an S solution."""
    return max(1, S // 4)


def steady_response(track, train, speed, *, S=None, tol=1e-5, settings=None, S_start=12,
                    S_max=64):
    """Steady periodic contact force and rail displacement of every wheelset at one speed.

    The public entry point: for a track (TrackParams), a train (TrainParams, VehicleParams or
    VehicleModel) and a speed (m/s, >= 0) it returns a :class:`TrainSolution` whose
    ``contact_force(s)`` and ``rail_displacement(s)`` (shape (n_w, len(s)); N compressive, m
    downward) are functions of wheelset 1's slab phase s (m from a joint).

    Parameters
    ----------
    S : int, optional
        Highest harmonic. None: raised from ``S_start`` by half (at most to ``S_max``) until
        the truncation estimate (the change of the forces when the top quarter of the
        harmonics is dropped, :func:`truncation_errors`) is within ``tol``.
    tol : float
        Truncation tolerance, a fraction of the largest static load (-).
    S_start, S_max : int
        First and largest S of the search (S None).

    Returns
    -------
    TrainSolution
        ``truncation_error`` the estimate (/ max static load), ``tol``, and ``converged``:
        whether the estimate is within ``tol`` (also recorded for an explicit S).

    Warns
    -----
    fst_ros.ConvergenceWarning
        With S None, when S reached ``S_max`` with the estimate still above ``tol``: the
        solution at ``S_max`` is returned (``converged`` False), as the callers (the smooth
        part of the roughness response, the invert force, the design sweeps) can use it at
        the recorded accuracy. An explicit S is the caller's choice: recorded, not warned.
    """
    model = VehicleModel.from_params(train)
    S_cur = int(S) if S is not None else int(S_start)
    while True:
        H = cross_receptance(track, speed, S_cur, model.offsets, settings=settings).value
        sol = solve_train(model, H, speed, track.L)
        err = (float(truncation_errors(model, H, speed, track.L, [S_cur - delta_S(S_cur)])[0])
               if S_cur > 1 else 0.0)
        sol.truncation_error = err
        sol.tol = float(tol)
        sol.converged = bool(err <= tol)
        if S is not None or err <= tol:
            return sol
        if S_cur >= S_max:
            warnings.warn(f'steady_response at {float(speed):g} m/s: truncation estimate '
                          f'{err:.3g} of the largest static load above tol {tol:g} at S_max = '
                          f'{S_cur}: returning the unconverged solution (raise S_max or tol)',
                          ConvergenceWarning, stacklevel=2)
            return sol
        S_cur = min(S_max, S_cur + max(2, S_cur // 2))
