"""Incremental online solver: contact force and rail displacement for (speed, position) samples.

The engine behind the ROS node, with the shape of a stateless step function over an explicit
state (:func:`step`), wrapped by :class:`OnlineSolver` for convenience. Per update it

1. validates the input (NaN/inf -> flagged, nothing computed), mirrors the slab phase for
   travel in -x (the repeating unit is mirror symmetric), clamps |v| to the table and flags it;
2. re-solves the harmonic balance only when |v| moved more than ``speed_tol`` since the last
   solve. H(v) is the table's cubic Hermite interpolant; the solve starts from the previous
   solutions extrapolated linearly in speed and is refined with the LU factors of the last
   factorised speed (a refinement step costs one small stacked matrix-vector product and two
   triangular solves); A(v) is factorised afresh only when refinement would converge too
   slowly (see :func:`_solve`);
3. evaluates the Fourier series of force and rail displacement at the current slab phase.

At v = 0 the same equations give the static solution at the current position (V(0) = 0): a
stopped train still loads the rail. Units: N, m, m/s; force compressive positive, displacement
downward positive; ``position`` is the chainage (m) along the track axis.
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import get_lapack_funcs

from fst_ros import hermite
from fst_ros.vehicle.coupling import harmonic_frequencies


class Flags(enum.IntFlag):
    """Validity flags of a prediction (combine with |)."""

    OK = 0
    INVALID_INPUT = 1        #: speed or position NaN/inf: no prediction
    SPEED_CLAMPED = 2        #: |v| beyond the table: solved at the table's maximum speed
    REVERSED = 4             #: travel in -x: slab phase mirrored
    STATIONARY = 8           #: |v| below stationary_speed: static solution at the position
    LOSS_OF_CONTACT = 16     #: predicted force <= 0 somewhere on the slab: model invalid
    NOT_QUASI_STEADY = 32    #: estimated quasi-steady error above quasi_steady_tol
    ABSURD_SPEED = 64        #: |v| above absurd_speed: rejected, no prediction


_REVERSED, _SPEED_CLAMPED, _STATIONARY = int(Flags.REVERSED), int(Flags.SPEED_CLAMPED), \
    int(Flags.STATIONARY)
_LOSS_OF_CONTACT, _NOT_QUASI_STEADY = int(Flags.LOSS_OF_CONTACT), int(Flags.NOT_QUASI_STEADY)


@dataclass(frozen=True)
class Prediction:
    """Output of one update. force/rail_displacement are NaN when no prediction was made."""

    force: float                 #: contact force, N (compressive positive)
    rail_displacement: float     #: rail displacement under the wheel, m (downward positive)
    phase: float                 #: slab phase used, m from the slab joint behind the wheel
    speed: float                 #: |speed| the solution belongs to, m/s
    flags: Flags
    resolved: bool               #: the coupling was solved (not reused) in this update
    min_force: float             #: minimum force over the slab period at this speed, N
    quasi_steady_error: float = 0.0  #: estimated error of the steady-state assumption, x W

    @property
    def valid(self):
        """True when a prediction was made (no INVALID_INPUT / ABSURD_SPEED)."""
        return not self.flags & (Flags.INVALID_INPUT | Flags.ABSURD_SPEED)


@dataclass(frozen=True)
class SolverConfig:
    """Settings of the online solver (SI units)."""

    speed_tol: float = 0.01          #: m/s: re-solve when |v| moved more than this
    joint_chainage: float = 0.0      #: m: chainage of one slab joint (phase origin)
    stationary_speed: float = 1e-3   #: m/s: below this the train is reported stationary
    absurd_speed: float = 200.0      #: m/s: larger |v| is rejected as a sensor fault
    refine_tol: float = 1e-7         #: harmonic-balance residual target (x W; ~10 mN)
    max_refine: int = 4              #: refinement steps before a fresh factorisation
    max_rho: float = 0.3             #: renew the LU when a step would contract less than this
    quasi_steady_tol: float = math.inf   #: x W: estimated error above this sets the flag
    accel_smoothing_s: float = 0.5   #: s: time constant of the acceleration filter


@dataclass
class SolverState:
    """Explicit state carried between updates (see :func:`step`, which updates it in place)."""

    speed: float | None = None       #: |v| of the current solution (m/s)
    force_h: np.ndarray | None = None    #: force harmonics (N)
    prev_speed: float | None = None  #: |v| of the solution before (for extrapolation)
    prev_force_h: np.ndarray | None = None
    rail_h: np.ndarray | None = None     #: rail displacement harmonics (m)
    min_force: float = math.nan
    lu: tuple | None = None          #: LAPACK (lu, piv) of A at lu_speed
    lu_speed: float | None = None
    rho: float = 0.0                 #: measured refinement contraction factor ...
    rho_dist: float = 0.0            #: ... at this distance |v - lu_speed| (m/s)
    n_solves: int = 0
    n_factorisations: int = 0
    n_refinements: int = 0
    last_speed: float | None = None  #: signed input speed of the previous valid update
    last_time: float | None = None   #: time (s) of the previous valid update
    accel: float = 0.0               #: filtered acceleration d|v|/dt (m/s^2)
    speed_sensitivity: float = 0.0   #: sum over n != 0 of |dF_n/dv| (N per m/s)
    stats: dict = field(default_factory=dict)


class _Kernel:
    """Per-table precomputation shared by all updates (harmonic indices, LAPACK routines)."""

    def __init__(self, table):
        self.table = table
        self.S = table.S
        self.n = np.arange(-self.S, self.S + 1)
        self.L = table.track.L
        self.W = table.vehicle.weight
        self.W_ref = self.W             # force scale of the refinement tolerance (N)
        self.kH = table.vehicle.kH
        # Hermite blocks side by side per interval, (n_int, m, 4m): H(v) x = B (w kron x)
        # is one matrix-vector product of m x 4m
        if table.speeds.size > 1:
            parts = [table.H[:-1], table.tangents[:-1], table.H[1:], table.tangents[1:]]
        else:
            parts = [table.H, table.tangents, table.H, table.tangents]
        self.blocks = np.ascontiguousarray(np.concatenate(parts, axis=2))
        self.rhs = np.zeros(2 * self.S + 1, dtype=complex)
        self.rhs[self.S] = self.W
        self.getrf, self.getrs = get_lapack_funcs(('getrf', 'getrs'), (self.blocks,))
        self.eye = np.eye(2 * self.S + 1, dtype=complex)
        self.speeds = table.speeds.tolist()
        self.omega_per_speed = harmonic_frequencies(1.0, self.L, self.S)   # w_n / v
        self.phase_per_m = 2j * math.pi * self.n / self.L
        veh = table.vehicle
        self.M1, self.M2, self.ku, self.cu = veh.M1, veh.M2, veh.ku, veh.cu
        #: decay time (s) of the sprung mass on the suspension, the slowest vehicle mode
        self.tau = 2.0 * veh.M1 / veh.cu if veh.cu > 0 else math.inf

    def hermite(self, speed):
        """(interval i, weights (4,)) of the cubic Hermite interpolant at speed (m/s)."""
        if len(self.speeds) == 1:
            return 0, np.array([1.0, 0.0, 0.0, 0.0])
        i, u, h = hermite.locate(self.speeds, speed)
        return i, hermite.basis(float(u), h)

    def dynamic_stiffness(self, speed):
        """V(w_n) (N/m) at the harmonics of this speed (same as coupling's function)."""
        w = self.omega_per_speed * speed
        w2 = w * w
        Ks = self.ku + 1j * self.cu * w
        return w2 * (self.M2 + self.M1 * Ks / (Ks - self.M1 * w2))

    def operators(self, speed):
        """(blocks (m, 4m), weights (4,), V (m,)) defining H(v) and V(w_n) at speed."""
        i, w = self.hermite(speed)
        return self.blocks[i], w, self.dynamic_stiffness(speed)

    def apply_H(self, B, w, x):
        """H(v) x for the interpolated receptance (m)."""
        return B @ np.outer(w, x).ravel()

    def receptance(self, B, w):
        """The interpolated H(v) itself (m/N)."""
        m = B.shape[0]
        return B.reshape(m, 4, m).transpose(0, 2, 1) @ w

    def factor(self, B, w, V):
        """LAPACK LU of A = I - diag(V)(H + I/kH)."""
        G = self.receptance(B, w)
        if self.kH is not None:
            G = G + self.eye / self.kH
        lu, piv, info = self.getrf(self.eye - V[:, None] * G)
        if info != 0:
            raise np.linalg.LinAlgError(f'singular harmonic-balance matrix (info={info})')
        return lu, piv

    def solve_lu(self, lu, r):
        x, info = self.getrs(lu[0], lu[1], r)
        return x

    def residual(self, ops, F):
        """(W e0 - A F, H F) at the operators ``ops`` = (B, w, V) (see :func:`refine`)."""
        return _residual(self, *ops, F)

    def rail(self, ops, F):
        """H F (m): the rail displacement harmonics of the force harmonics F."""
        return self.apply_H(ops[0], ops[1], F)


def _phase(config, L, position, speed):
    s = math.fmod(position - config.joint_chainage, L)
    if s < 0.0:
        s += L
    if speed < 0.0:
        s = math.fmod(L - s, L)
    return s


def _min_force(kern, F):
    """Minimum force over the slab period (N): cheap bound first, grid only if needed."""
    bound = kern.W - float(np.abs(F).sum() - abs(F[kern.S]))
    if bound > 0.0:
        return bound   # a lower bound, > 0: no loss of contact
    s = np.linspace(0.0, kern.L, 8 * F.size, endpoint=False)
    return float((np.exp(2j * math.pi * np.outer(s, kern.n) / kern.L) @ F).real.min())


def _initial_guess(kern, state, speed):
    """Previous solution, extrapolated linearly in speed from the last two solutions."""
    if state.force_h is None:
        return kern.rhs.copy()
    if state.prev_force_h is None or state.prev_speed == state.speed:
        return state.force_h
    slope = (state.force_h - state.prev_force_h) / (state.speed - state.prev_speed)
    return state.force_h + slope * (speed - state.speed)


def _residual(kern, B, w, V, F):
    """Harmonic-balance residual W e0 - A F and the rail harmonics H F of the guess F."""
    HF = kern.apply_H(B, w, F)
    GF = HF if kern.kH is None else HF + F / kern.kH
    return kern.rhs - F + V * GF, HF


def refine(kern, state, config, speed, ops):
    """Solve A(v) F = W e0 at |speed| (m/s) by refinement; returns (F, H F), state in place.

    Iterative refinement with the LU factors of A at ``lu_speed``: every step computes the
    residual from H F (needed anyway for the rail harmonics), so the result always meets the
    residual tolerance. The contraction factor rho of a step grows in proportion to
    |v - lu_speed| and is measured whenever two residuals are computed; the factors are
    renewed when rho would reach ``max_rho`` or refinement does not converge. Shared by the
    single wheel and the train (:mod:`fst_ros.vehicle.train_online`): ``kern`` provides
    ``residual(ops, F) -> (r, HF)``, ``factor(*ops)``, ``solve_lu(lu, r)``, ``rail(ops, F)``,
    ``rhs`` and the force scale ``W_ref`` (N) of the tolerance; ``ops`` are its operators at
    this speed.
    """
    F = _initial_guess(kern, state, speed)
    tol = config.refine_tol * kern.W_ref
    done = False
    iters = 0
    if state.lu is not None:
        dist = abs(speed - state.lu_speed)
        rho = state.rho * dist / state.rho_dist if state.rho_dist else 0.0
        if rho < config.max_rho:
            r, HF = kern.residual(ops, F)
            iters, err = 1, np.abs(r).max()
            done = err <= tol
            while not done and iters <= config.max_refine:
                F = F + kern.solve_lu(state.lu, r)
                r, HF = kern.residual(ops, F)
                iters += 1
                new = np.abs(r).max()
                if dist > 0.0 and err > 0.0:
                    state.rho, state.rho_dist = new / err, dist
                done = new <= tol
                if new >= config.max_rho * err:
                    break                      # converging too slowly: refactorise
                err = new
    state.n_refinements += iters
    if not done:
        state.lu = kern.factor(*ops)
        state.lu_speed = speed
        state.rho, state.rho_dist = 0.0, 0.0
        state.n_factorisations += 1
        F = kern.solve_lu(state.lu, kern.rhs)
        HF = kern.rail(ops, F)
    return F, HF


def _solve(kern, state, config, speed):
    """Re-solve the coupling at |speed| (m/s), updating ``state`` in place (:func:`refine`)."""
    F, HF = refine(kern, state, config, speed, kern.operators(speed))
    if state.force_h is not None and state.speed != speed:
        slope = np.abs((F - state.force_h) / (speed - state.speed))
        state.speed_sensitivity = float(slope.sum() - slope[kern.S])
    state.prev_speed, state.prev_force_h = state.speed, state.force_h
    state.speed, state.force_h, state.rail_h = speed, F, HF
    state.min_force = _min_force(kern, F)
    state.n_solves += 1


def motion_flags(config, max_speed, speed):
    """(flags, |v| to solve at): REVERSED, SPEED_CLAMPED (to ``max_speed``, m/s), STATIONARY
    as plain ints, for a finite, not absurd, signed speed (m/s)."""
    flags = 0                     # plain int on the hot path; Flags() once at the end
    if speed < 0.0:
        flags |= _REVERSED
    v = abs(speed)
    if v > max_speed:
        flags |= _SPEED_CLAMPED
        v = max_speed
    if v < config.stationary_speed:
        flags |= _STATIONARY
    return flags, v


def update_acceleration(state, config, speed, time):
    """Filter the train's acceleration d|v|/dt (m/s^2) into ``state.accel`` from the measured
    (unclamped) speeds of this sample and the previous one (time in s, or None)."""
    if time is not None and state.last_time is not None and time > state.last_time:
        dt = time - state.last_time
        raw = (abs(speed) - abs(state.last_speed)) / dt
        state.accel += (raw - state.accel) * dt / (config.accel_smoothing_s + dt)


def step(kernel, state, config, speed, position, time=None):
    """One update: returns the Prediction and updates the explicit ``state`` in place.

    speed (m/s, signed along the chainage axis), position (chainage, m), time (s, optional:
    used only for the acceleration check).
    """
    nan = math.nan
    if not (math.isfinite(speed) and math.isfinite(position)):
        return Prediction(nan, nan, nan, nan, Flags.INVALID_INPUT, False, nan)
    if abs(speed) > config.absurd_speed:
        return Prediction(nan, nan, nan, abs(speed), Flags.ABSURD_SPEED, False, nan)
    flags, v = motion_flags(config, kernel.speeds[-1], speed)
    update_acceleration(state, config, speed, time)
    resolved = state.speed is None or abs(v - state.speed) > config.speed_tol
    if resolved:
        _solve(kernel, state, config, v)
    s = _phase(config, kernel.L, position, speed)
    e = np.exp(kernel.phase_per_m * s)
    force = float((e @ state.force_h).real)
    rail = float((e @ state.rail_h).real)
    if state.min_force <= 0.0:
        flags |= _LOSS_OF_CONTACT
    # quasi-steady error: the vehicle's slowest mode (decay time tau) lags the speed by about
    # |a| tau, so the force is that of a speed |a| tau earlier (tested against the FE model)
    qs = abs(state.accel) * kernel.tau * state.speed_sensitivity / kernel.W
    if qs > config.quasi_steady_tol:
        flags |= _NOT_QUASI_STEADY
    state.last_speed = speed
    if time is not None:
        state.last_time = time
    return Prediction(force, rail, s, state.speed, Flags(flags), resolved, state.min_force,
                      qs)


class OnlineSolver:
    """Stateful wrapper of :func:`step` around one :class:`HarmonicTable`."""

    _kernel_class = _Kernel
    _state_class = SolverState
    _step = staticmethod(step)

    def __init__(self, table, config=None):
        self.table = table
        self.config = config or SolverConfig()
        self.kernel = self._kernel_class(table)
        self.state = self._state_class()

    def update(self, speed, position, time=None):
        """Prediction for a (speed m/s, chainage m, optional time s) sample."""
        return self._step(self.kernel, self.state, self.config, float(speed), float(position),
                          None if time is None else float(time))

    def reset(self):
        """Forget the current solution (next update re-solves from scratch)."""
        self.state = self._state_class()

    def reset_motion(self):
        """Forget the motion history (previous time and speed, filtered acceleration), e.g.
        after the input stamps re-anchored; the current solution is kept."""
        st = self.state
        st.last_speed, st.last_time, st.accel = None, None, 0.0
