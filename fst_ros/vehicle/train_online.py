"""Incremental online solver of a whole train: every wheelset's force and rail displacement.

The train's counterpart of :mod:`fst_ros.vehicle.online` (read its docstring: the same flags,
settings, refinement with the LU factors of the last factorised speed, quasi-steady estimate),
on a :class:`~fst_ros.vehicle.train_table.TrainTable`. The unknowns are the force harmonics of
all wheelsets, n_w (2S+1) of them; H(v) is the cubic Hermite interpolant of the assembled
cross-receptance matrix, V(w_n) the vehicle's contact stiffness at the harmonics of the
current speed.

**Position and direction.** ``position`` is the chainage of wheelset 1 (the wheelset at the
front when the train moves towards increasing chainage). The wheelset numbering belongs to the
vehicle: in travel towards decreasing chainage wheelset n leads and wheelset 1 trails, and
``forces[j]`` is still the force on wheelset j + 1. Such a run is solved as the mirrored
problem (the slab unit is mirror symmetric, and so is every train of identical symmetric cars,
:meth:`~fst_ros.vehicle.train.VehicleModel.reversed_order`): the vehicle moving in +x with its
wheelsets in the reverse order, wheelset n first, whose mirrored slab phase is
:attr:`TrainPrediction.phase`. Units: N, m, m/s; force compressive positive, displacement
downward positive.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import get_lapack_funcs

from fst_ros import hermite
from fst_ros.paramset import ParameterError
from fst_ros.track.cross import assemble
from fst_ros.vehicle.coupling import harmonic_frequencies
from fst_ros.vehicle.multibody import ModalContactStiffness
from fst_ros.vehicle.online import (Flags, OnlineSolver, _phase, motion_flags, refine,
                                    update_acceleration)
from fst_ros.vehicle.train_coupling import block_matrix

#: largest memory (bytes) the dense interpolation blocks of a train kernel may take: they grow
#: as (speeds x wheelsets x harmonics)^2 (the reference car on 0-120 km/h: 54 MB; three cars:
#: 0.5 GB); beyond it the kernel refuses the table with a ParameterError
MAX_KERNEL_BYTES = 2 ** 31

_REVERSED, _SPEED_CLAMPED, _STATIONARY = int(Flags.REVERSED), int(Flags.SPEED_CLAMPED), \
    int(Flags.STATIONARY)
_LOSS_OF_CONTACT, _NOT_QUASI_STEADY = int(Flags.LOSS_OF_CONTACT), int(Flags.NOT_QUASI_STEADY)


@dataclass(frozen=True)
class TrainPrediction:
    """One update for every wheelset (NaN arrays when no prediction was made)."""

    forces: np.ndarray              #: (n_w,) contact force of wheelset j + 1, N (compressive +)
    rail_displacements: np.ndarray  #: (n_w,) rail displacement under each wheelset, m (down +)
    phase: float                    #: slab phase (m) of the leading wheelset's solved problem
    speed: float                    #: |speed| of the solution, m/s
    flags: Flags
    resolved: bool                  #: the coupling was solved (not reused) in this update
    min_forces: np.ndarray          #: (n_w,) minimum force over the slab period, N
    quasi_steady_error: float = 0.0  #: estimated steady-state error, x the static load (max)

    @property
    def force(self):
        """Force on wheelset 1 (N): the single-wheel field name."""
        return float(self.forces[0])

    @property
    def rail_displacement(self):
        """Rail displacement under wheelset 1 (m)."""
        return float(self.rail_displacements[0])

    @property
    def min_force(self):
        """Smallest minimum force over the wheelsets (N)."""
        return float(np.min(self.min_forces))

    @property
    def valid(self):
        """True when a prediction was made."""
        return not self.flags & (Flags.INVALID_INPUT | Flags.ABSURD_SPEED)


@dataclass
class TrainSolverState:
    """Explicit state carried between updates (as :class:`~fst_ros.vehicle.online.SolverState`;
    the harmonics are (n_w, 2S+1) arrays, wheelsets in the forward order)."""

    speed: float | None = None
    force_h: np.ndarray | None = None
    prev_speed: float | None = None
    prev_force_h: np.ndarray | None = None
    rail_h: np.ndarray | None = None
    min_force: np.ndarray | None = None
    lu: tuple | None = None
    lu_speed: float | None = None
    rho: float = 0.0
    rho_dist: float = 0.0
    n_solves: int = 0
    n_factorisations: int = 0
    n_refinements: int = 0
    last_speed: float | None = None
    last_time: float | None = None
    accel: float = 0.0
    speed_sensitivity: np.ndarray | None = None   #: (n_w,) sum_n!=0 |dF_n/dv|, N per m/s
    series: np.ndarray | None = None     #: (2 n_w, 2S+1): force_h and rail_h stacked
    stats: dict = field(default_factory=dict)


def slowest_decay_time(model):
    """Decay time (s) of the slowest vehicle mode on held wheelsets, 1 / min(-Re lambda)."""
    asm = model.assembly
    i = asm.internal_dofs
    if i.size == 0:
        return math.inf
    M, C, K = (X[np.ix_(i, i)] for X in (asm.M, asm.C, asm.K))
    n = i.size
    A = np.block([[np.zeros((n, n)), np.eye(n)],
                  [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]])
    rate = -np.linalg.eigvals(A).real
    rate = rate[rate > 0.0]
    return 1.0 / rate.min() if rate.size else math.inf


class TrainKernel:
    """Per-table precomputation (assembled matrices, Hermite blocks, LAPACK routines)."""

    def __init__(self, table):
        self.table = table
        self.model = table.model
        self.n = table.n_wheelsets
        self.S = table.S
        self.m = 2 * self.S + 1
        self.N = self.n * self.m
        self.L = table.track.L
        self.kH = self.model.kH
        L = self.L
        need = 4 * max(1, table.speeds.size - 1) * self.N ** 2 * 16 * 1.5   # + assembly
        if need > MAX_KERNEL_BYTES:
            raise ParameterError(
                f'the online solver of {self.n} wheelsets at S={self.S} on {table.speeds.size} '
                f'speeds would need {need / 2 ** 30:.1f} GiB (limit '
                f'{MAX_KERNEL_BYTES / 2 ** 30:.1f} GiB): use fewer cars, fewer table speeds '
                f'(table_step_kmh, table_max_speed_kmh) or a larger table_tolerance')
        big = np.stack([block_matrix(assemble(H, table.index, self.model.offsets, L))
                        for H in table.H_d])
        tan = np.stack([block_matrix(assemble(T, table.index, self.model.offsets, L))
                        for T in table.tangents])
        if table.speeds.size > 1:
            parts = [big[:-1], tan[:-1], big[1:], tan[1:]]
        else:
            parts = [big, tan, big, tan]
        # (n_int, 4, N*N): H(v) = w @ blocks[i] is one pass over the interval's four matrices
        self.blocks = np.ascontiguousarray(np.stack(parts, axis=1).reshape(
            len(parts[0]), 4, self.N * self.N))
        self.W = self.model.static_loads.astype(float)
        self.Wmax = float(self.W.max())
        self.W_ref = self.Wmax          # force scale of the refinement tolerance (N)
        self.rhs = np.zeros((self.n, self.m), dtype=complex)
        self.rhs[:, self.S] = self.W
        self.rhs = self.rhs.ravel()
        self.getrf, self.getrs = get_lapack_funcs(('getrf', 'getrs'), (self.blocks,))
        self.eye = np.eye(self.N, dtype=complex)
        self.speeds = table.speeds.tolist()
        self.omega_per_speed = harmonic_frequencies(1.0, L, self.S)
        self.phase_per_m = 2j * math.pi * np.arange(-self.S, self.S + 1) / L
        self.offsets = self.model.offsets
        try:                      # every train of identical symmetric cars is mirror symmetric
            self.perm = self.model.reversed_order()
        except ValueError:        # a custom asymmetric vehicle: forward travel only
            self.perm = None
        self.tau = slowest_decay_time(self.model)
        self.zero = self.S
        # V(w_n) by the modal form (powers n^k precomputed), checked against the direct
        # condensation once below; the direct one if they disagree
        modal = ModalContactStiffness(self.model.assembly)
        idx = np.arange(1, self.S + 1, dtype=float)[:, None]               # n = 1..S
        nc = self.n
        poly = -np.stack([modal.Kcc, modal.Ccc, modal.Mcc]).reshape(3, nc * nc)
        V0 = modal(np.zeros(1))                    # the static condensed stiffness, n = 0
        V0[np.abs(V0) < 1e-9] = 0.0                # (0 for a statically determinate vehicle)
        self._modal = (modal.lam[None, :], np.concatenate([modal.T, poly]), idx ** np.arange(5),
                       idx, V0)
        self.V = modal
        v_top = max(self.speeds[-1], 1.0)
        for v in (v_top, v_top / 97.0):
            direct = self.model.contact_stiffness(self.omega_per_speed * v)
            if direct.size and np.abs(self.contact_stiffness(v) - direct).max() > \
                    1e-9 * np.abs(direct).max():
                self._modal, self.V = None, self.model.contact_stiffness
                break

    def hermite(self, speed):
        """(interval i, weights (4,)) of the Hermite interpolant at speed (m/s)."""
        if len(self.speeds) == 1:
            return 0, np.array([1.0, 0.0, 0.0, 0.0])
        i, u, h = hermite.locate(self.speeds, speed)
        return i, hermite.basis(float(u), h)

    def contact_stiffness(self, speed):
        """V(w_n) (N/m), (2S+1, n, n); at w = 0 the static condensed stiffness (0 for a
        statically determinate vehicle, round-off below 1e-9 N/m set to 0).

        The modal form of :class:`~fst_ros.vehicle.multibody.ModalContactStiffness` at the
        harmonics w_n = n w_1 (n = 0..S; V(-w) = conj V(w)), with the powers n^k precomputed.
        """
        if speed == 0.0:                     # every harmonic at w = 0: the static stiffness
            V0 = self.V(np.zeros(1)) if self._modal is None else self._modal[-1]
            V0 = np.where(np.abs(V0) < 1e-9, 0.0, V0)
            return np.repeat(V0, self.m, axis=0)
        if self._modal is None:
            half = self.V(self.omega_per_speed[self.zero:] * speed)
            half[0][np.abs(half[0]) < 1e-9] = 0.0
        else:
            lam, T, nk, idx, V0 = self._modal
            iw1 = 1j * self.omega_per_speed[self.zero + 1] * speed
            powers = nk * iw1 ** np.arange(5)                          # (S, 5): s_n^k
            g = 1.0 / (iw1 * idx - lam)                                 # (S, r)
            E = np.concatenate([(powers[:, :, None] * g[:, None, :]).reshape(idx.size, -1),
                                powers[:, :3]], axis=1)
            half = np.concatenate([V0, (E @ T).reshape(idx.size, self.n, self.n)])
        return np.concatenate([half[:0:-1].conj(), half])               # V(-w) = conj V(w)

    def operators(self, speed):
        """(H(v) (N, N) m/N, V (m, n, n) N/m) at speed (m/s): the interpolated receptance
        formed once per solve (one pass over the interval's blocks)."""
        i, w = self.hermite(speed)
        Hv = (w @ self.blocks[i]).reshape(self.N, self.N)
        return Hv, self.contact_stiffness(speed)

    def apply_V(self, V, y):
        """Block-diagonal V times y (N), y wheelset-major (N,)."""
        return np.einsum('pjk,kp->jp', V, y.reshape(self.n, self.m)).ravel()

    def factor(self, Hv, V):
        """LAPACK LU of A = I - V (H + I/kH)."""
        G = Hv if self.kH is None else Hv + self.eye / self.kH
        VG = np.einsum('pjk,kpx->jpx', V, G.reshape(self.n, self.m, self.N))
        lu, piv, info = self.getrf(self.eye - VG.reshape(self.N, self.N))
        if info != 0:
            raise np.linalg.LinAlgError(f'singular harmonic-balance matrix (info={info})')
        return lu, piv

    def solve_lu(self, lu, r):
        x, info = self.getrs(lu[0], lu[1], r)
        return x

    def residual(self, ops, F):
        """(W_s e0 - A F, H F) at the operators ``ops`` = (H(v), V) (online.refine)."""
        return _residual(self, *ops, F)

    def rail(self, ops, F):
        """H F (m): the rail displacement harmonics under every wheelset."""
        return ops[0] @ F


def _residual(kern, Hv, V, F):
    HF = Hv @ F
    GF = HF if kern.kH is None else HF + F / kern.kH
    return kern.rhs - F + kern.apply_V(V, GF), HF


def _min_forces(kern, F):
    """(n,) minimum force over the slab period (N): cheap bound first, grid if needed."""
    Fh = F.reshape(kern.n, kern.m)
    a = np.abs(Fh)
    bound = kern.W - a.sum(axis=1) + a[:, kern.zero]
    if (bound > 0.0).all():
        return bound
    s = np.linspace(0.0, kern.L, 8 * kern.m, endpoint=False)
    vals = (Fh @ np.exp(np.outer(kern.phase_per_m, s))).real.min(axis=1)
    return np.where(bound > 0.0, bound, vals)


def _solve(kern, state, config, speed):
    """Re-solve the coupling at |speed| (m/s): :func:`fst_ros.vehicle.online.refine`."""
    F, HF = refine(kern, state, config, speed, kern.operators(speed))
    if state.force_h is not None and state.speed != speed:
        slope = np.abs((F - state.force_h) / (speed - state.speed)).reshape(kern.n, kern.m)
        state.speed_sensitivity = slope.sum(axis=1) - slope[:, kern.zero]
    state.prev_speed, state.prev_force_h = state.speed, state.force_h
    state.speed, state.force_h, state.rail_h = speed, F, HF
    # force and rail harmonics stacked (2n, m): one product per update evaluates both
    state.series = np.concatenate([F, HF]).reshape(2 * kern.n, kern.m)
    state.min_force = _min_forces(kern, F)
    state.n_solves += 1


def train_step(kernel, state, config, speed, position, time=None):
    """One update of the whole train: returns a :class:`TrainPrediction` (state in place).

    speed (m/s, signed along the chainage), position (chainage of wheelset 1, m), time (s,
    optional: the acceleration estimate of the quasi-steady check).
    """
    n = kernel.n
    if not (math.isfinite(speed) and math.isfinite(position)):
        nan = np.full(n, math.nan)
        return TrainPrediction(nan, nan, math.nan, math.nan, Flags.INVALID_INPUT, False, nan)
    if abs(speed) > config.absurd_speed:
        nan = np.full(n, math.nan)
        return TrainPrediction(nan, nan, math.nan, abs(speed), Flags.ABSURD_SPEED, False, nan)
    flags, v = motion_flags(config, kernel.speeds[-1], speed)
    update_acceleration(state, config, speed, time)
    resolved = state.speed is None or abs(v - state.speed) > config.speed_tol
    if resolved:
        _solve(kernel, state, config, v)
    if speed < 0.0:
        if kernel.perm is None:
            raise ValueError('the vehicle is not mirror symmetric: travel towards decreasing '
                             'chainage is not defined for it')
        lead = position + kernel.offsets[kernel.perm[0]]
        s = _phase(config, kernel.L, lead, speed)
    else:
        s = _phase(config, kernel.L, position, speed)
    values = (state.series @ np.exp(kernel.phase_per_m * s)).real
    forces, rails = values[:n], values[n:]
    mins = state.min_force
    if speed < 0.0:                      # forward order m is physical wheelset perm[m]
        out = np.empty((3, n))
        out[:, kernel.perm] = np.stack([forces, rails, mins])
        forces, rails, mins = out
    if (state.min_force <= 0.0).any():
        flags |= _LOSS_OF_CONTACT
    qs = 0.0
    if state.speed_sensitivity is not None:
        qs = float(abs(state.accel) * kernel.tau * (state.speed_sensitivity / kernel.W).max())
    if qs > config.quasi_steady_tol:
        flags |= _NOT_QUASI_STEADY
    state.last_speed = speed
    if time is not None:
        state.last_time = time
    return TrainPrediction(forces, rails, s, state.speed, Flags(flags), resolved, mins, qs)


class TrainOnlineSolver(OnlineSolver):
    """Stateful wrapper of :func:`train_step` around one TrainTable (as OnlineSolver):
    ``update(speed m/s, chainage of wheelset 1 m, optional time s)`` returns a
    :class:`TrainPrediction`."""

    _kernel_class = TrainKernel
    _state_class = TrainSolverState
    _step = staticmethod(train_step)
