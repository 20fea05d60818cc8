"""Vertical vehicle models of the FE time-domain simulator, written out by hand.

This is the time-domain side's own statement of the vehicle equations, the independent check of
the frequency-domain multibody assembly (:mod:`fst_ros.vehicle.multibody`, which this module
does not use). Two vehicles:

* the paper's half vehicle (a VehicleParams): DOFs ``(z1, z2)``, sprung mass on the
  suspension over the unsprung mass (one wheelset);
* a train of ``n_cars`` identical, vertically uncoupled cars (a TrainParams): per car the DOFs
  ``(body z, body pitch, bogie 1 z, bogie 1 pitch, bogie 2 z, bogie 2 pitch, wheelset 1..4 z)``.

Conventions (SI units): displacements positive downward from the unloaded, unsprung
configuration; pitch ``theta`` such that a body's downward displacement at chainage ``x`` is
``z + theta (x - x_centre)``; the train moves towards +x; wheelsets are numbered 1..n from the
front; wheelset j rides at chainage ``x_1 + offsets[j-1]`` (offsets 0, -2 a, -2 b, -2 (a + b) for
one car with bogie centres +-b and axles +-a from their centres); car c (1-based) is centred
at ``-(c - 1) car_length - (b + a)`` from wheelset 1. Each car satisfies

    body:   m_b zb''  = m_b g - sum_k S_k,           I_b thb''  = -sum_k S_k xb_k
    bogie:  m_g zk''  = m_g g + S_k - sum_j P_j,     I_g thk''  = -sum_j P_j xa_j
    wheel:  m_w zj''  = m_w g + P_j - R_j

with the secondary force ``S_k = ks dk + cs dk'``, ``dk = zb + thb xb_k - zk`` (compression of
the secondary suspension above bogie k, at ``xb_k = +-b`` from the car centre) and the primary
force ``P_j = kp pj + cp pj'``, ``pj = zk + thk xa_j - zj`` (compression above wheelset j,
``xa_j = +-a`` from its bogie centre), ``R_j`` the contact force (wheel on rail, compressive
positive). The matrices ``M``, ``C``, ``K`` follow from these force expressions (which are
linear) column by column.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: DOF names of one car, in their order within the car's block
CAR_DOFS = ('body_z', 'body_pitch', 'bogie1_z', 'bogie1_pitch', 'bogie2_z', 'bogie2_pitch',
            'wheelset1_z', 'wheelset2_z', 'wheelset3_z', 'wheelset4_z')


def car_suspension_forces(p, z, zd):
    """Generalised suspension forces [N, N m] on the 10 DOFs of one car (order CAR_DOFS) of
    the TrainParams ``p`` at displacements ``z`` [m, rad] and velocities ``zd`` [m/s, rad/s]:
    spring plus damper forces of the two secondary and four primary suspensions, without
    gravity and contact."""
    b, a = p.bogie_half_distance, p.axle_half_distance
    ks, cs = p.secondary_stiffness, p.secondary_damping
    kp, cp = p.primary_stiffness, p.primary_damping
    f = np.zeros(10)
    for k, xb in enumerate((+b, -b)):          # bogie 1 in front (+b), bogie 2 behind
        ib = 2 + 2 * k
        d = z[0] + z[1] * xb - z[ib]            # secondary compression
        dd = zd[0] + zd[1] * xb - zd[ib]
        s = ks * d + cs * dd                    # pushes the body up, the bogie down
        f[0] -= s
        f[1] -= s * xb
        f[ib] += s
        for m, xa in enumerate((+a, -a)):       # leading axle of the bogie first
            iw = 6 + 2 * k + m
            pj = z[ib] + z[ib + 1] * xa - z[iw]  # primary compression
            pd = zd[ib] + zd[ib + 1] * xa - zd[iw]
            fp = kp * pj + cp * pd               # pushes the bogie up, the wheelset down
            f[ib] -= fp
            f[ib + 1] -= fp * xa
            f[iw] += fp
    return f


def half_vehicle_suspension_forces(p, z, zd):
    """Generalised suspension forces [N] on (z1, z2) of the VehicleParams ``p``: the spring
    ``ku (z1 - z2)`` and damper ``cu (z1' - z2')`` between sprung and unsprung mass."""
    s = p.ku * (z[0] - z[1]) + p.cu * (zd[0] - zd[1])
    return np.array([-s, s])


def _linear_matrices(forces, n):
    """(K, C) of linear generalised forces f(z, zd) = -K z - C zd, column by column."""
    zero = np.zeros(n)
    eye = np.eye(n)
    K = -np.column_stack([forces(eye[k], zero) for k in range(n)])
    C = -np.column_stack([forces(zero, eye[k]) for k in range(n)])
    return K, C


@dataclass(frozen=True)
class VehicleEquations:
    """Linear vehicle equations ``M z'' + C z' + K z = gravity - B R`` (SI units).

    M, C, K : (n_v, n_v) matrices; gravity : (n_v,) [N]; wheel_dofs : (n_w,) index of each
    wheelset's bounce DOF (B selects them); offsets : (n_w,) wheelset chainage relative to
    wheelset 1 [m] (0, then negative); kH : linearised Hertz stiffness per wheelset [N/m] or
    None (rigid); dof_names : (n_v,) names; kind : 'train' or 'half_vehicle'; params : the
    parameter set; car_centres : (n_cars,) car centre chainages relative to wheelset 1 [m].
    """

    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    gravity: np.ndarray
    wheel_dofs: np.ndarray
    offsets: np.ndarray
    kH: float | None
    dof_names: tuple
    kind: str
    params: object
    car_centres: np.ndarray

    @property
    def n_dof(self):
        """Number of vehicle DOFs."""
        return len(self.gravity)

    @property
    def n_wheelsets(self):
        """Number of wheelsets (contact points)."""
        return len(self.wheel_dofs)

    @property
    def length(self):
        """Distance from the first to the last wheelset [m]."""
        return float(-self.offsets[-1])

    def partition(self):
        """Index arrays (other DOFs, wheelset DOFs)."""
        other = np.setdiff1d(np.arange(self.n_dof), self.wheel_dofs)
        return other, self.wheel_dofs

    def static_loads(self):
        """Static contact forces [N] (n_w,) on held wheelsets: gravity of the whole vehicle
        carried to the wheelsets (statically determinate vehicles: independent of the
        wheelsets' displacements)."""
        return self.static_state(np.zeros(self.n_wheelsets))[1]

    def static_state(self, z_wheels):
        """Vehicle displacements (n_v,) in static equilibrium with the wheelsets held at
        ``z_wheels`` [m], and the contact forces then needed [N] (n_w,)."""
        o, w = self.partition()
        z = np.zeros(self.n_dof)
        z[w] = z_wheels
        if len(o):
            z[o] = np.linalg.solve(self.K[np.ix_(o, o)],
                                   self.gravity[o] - self.K[np.ix_(o, w)] @ z[w])
        return z, self.gravity[w] - self.K[w] @ z

    def held_wheelset_modes(self):
        """(natural frequencies [Hz] undamped, decay rates [1/s] damped) of the vehicle on
        held wheelsets, ascending; the decay rate is -Re(lambda) of each damped mode."""
        o, _ = self.partition()
        M, C, K = (A[np.ix_(o, o)] for A in (self.M, self.C, self.K))
        Minv = np.linalg.inv(M)
        f = np.sqrt(np.sort(np.linalg.eigvals(Minv @ K).real)) / (2.0 * math.pi)
        n = len(o)
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -Minv @ C]])
        rates = np.sort(-np.linalg.eigvals(A).real)
        return f, rates

    def slowest_decay_rate(self):
        """Smallest decay rate [1/s] of the vehicle's modes on held wheelsets."""
        return float(self.held_wheelset_modes()[1].min())


def train_equations(p):
    """VehicleEquations of a TrainParams (``p.n_cars`` uncoupled cars, 10 DOFs each)."""
    n_cars = int(p.n_cars)
    b, a = p.bogie_half_distance, p.axle_half_distance
    K1, C1 = _linear_matrices(lambda z, zd: car_suspension_forces(p, z, zd), 10)
    M1 = np.diag([p.body_mass, p.body_pitch_inertia, p.bogie_mass, p.bogie_pitch_inertia,
                  p.bogie_mass, p.bogie_pitch_inertia] + [p.wheelset_mass] * 4)
    g1 = p.g * np.array([p.body_mass, 0.0, p.bogie_mass, 0.0, p.bogie_mass, 0.0]
                        + [p.wheelset_mass] * 4)
    n = 10 * n_cars
    M, C, K = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n))
    for c in range(n_cars):
        s = slice(10 * c, 10 * c + 10)
        M[s, s], C[s, s], K[s, s] = M1, C1, K1
    centres = -(b + a) - p.car_length * np.arange(n_cars)
    offsets = np.concatenate([xc + np.array([b + a, b - a, -b + a, -b - a]) for xc in centres])
    wheel_dofs = np.concatenate([10 * c + np.arange(6, 10) for c in range(n_cars)])
    names = tuple(f'car{c + 1}_{d}' for c in range(n_cars) for d in CAR_DOFS)
    return VehicleEquations(M=M, C=C, K=K, gravity=np.tile(g1, n_cars), wheel_dofs=wheel_dofs,
                            offsets=offsets, kH=p.kH, dof_names=names, kind='train', params=p,
                            car_centres=centres)


def half_vehicle_equations(p):
    """VehicleEquations of the half vehicle (VehicleParams): DOFs (z1, z2), one wheelset."""
    K, C = _linear_matrices(lambda z, zd: half_vehicle_suspension_forces(p, z, zd), 2)
    return VehicleEquations(M=np.diag([p.M1, p.M2]), C=C, K=K,
                            gravity=p.g * np.array([p.M1, p.M2]), wheel_dofs=np.array([1]),
                            offsets=np.zeros(1), kH=p.kH, dof_names=('z1', 'z2'),
                            kind='half_vehicle', params=p, car_centres=np.zeros(1))


def vehicle_equations(params):
    """VehicleEquations of a TrainParams or VehicleParams (duck-typed on their fields), or
    ``params`` itself when it already is one."""
    if isinstance(params, VehicleEquations):
        return params
    if hasattr(params, 'n_cars') and hasattr(params, 'primary_stiffness'):
        return train_equations(params)
    if hasattr(params, 'M1') and hasattr(params, 'ku'):
        return half_vehicle_equations(params)
    raise TypeError(f'expected TrainParams or VehicleParams, got {type(params).__name__}')
