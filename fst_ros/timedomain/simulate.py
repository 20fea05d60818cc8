"""Implicit time integration of the half vehicle moving over the FE floating-slab track.

Track: ``M a + C v + K q = N(x_w)^T R`` with the constant sparse matrices of
:func:`fst_ros.timedomain.mesh.build_mesh`, loaded by the contact force ``R`` [N] (positive
compressive: the wheel pushes the rail down) through the Hermite weights ``N`` of the rail
element under the wheel at ``x_w(t)``. Vehicle (displacements positive downward):

    M1 z1'' + cu (z1' - z2') + ku (z1 - z2) = M1 g
    M2 z2'' - cu (z1' - z2') - ku (z1 - z2) = M2 g - R

and the contact ``z2 = N q`` (rigid) or ``R = kH (z2 - N q)`` (linear Hertz spring; tension is
allowed, the model is linear like the frequency-domain one).

The displacement under the wheel adds to the Hermite interpolation ``N q`` the element bubble
``R h^3 xi^3 (1 - xi)^3 / (3 EI1)`` (exact deflection under a point force of a beam element with
its nodes held), which removes the O(h^3) interpolation roughness felt by the moving wheel.

Integrator: HHT-alpha (``alpha`` in [-1/3, 0], second order; ``alpha = 0`` is the Newmark
average-acceleration rule, which has no numerical damping and is unstable with the rigid moving
contact constraint, an index-3 algebraic condition). The effective track matrix
``M + (1 + alpha) (gamma dt C + beta dt^2 K)`` is constant: it is factorised once (banded
Cholesky, LAPACK pbtrf). Each step needs one solve for the free track response (no new contact
force) and the track response to a unit load at the wheel, the flexibility at the contact
point: precomputed once for the slab of the moving window the wheel runs on, or one extra solve
per step on a fixed mesh. The contact force then follows from a scalar equation that closes
the 2-DOF vehicle. Gravity acts on the vehicle only (track displacements are measured from its
own static equilibrium, as in the beam equations of the paper).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.linalg import lapack

from fst_ros.timedomain import elements
from fst_ros.timedomain import mesh as fe_mesh
from fst_ros.timedomain.profile import SpeedProfile
from fst_ros.timedomain.slab_force import SlabForces, slab_force_arrays, slab_history


@dataclass(frozen=True)
class FESettings:
    """Numerical settings of the time-domain finite-element simulation (SI units).

    elements_per_slab : cubic Hermite elements per slab length (element length h = L / n).
    steps_per_element : minimum number of time steps per element passage at the highest
        speed v of the run; the (constant) time step is dt = h / (v n) with the smallest
        integer n >= steps_per_element that gives dt <= dt_max [s], so an integer number of
        steps spans every element and every slab at constant speed.
    dt_max : largest time step [s] (governs low speeds and accelerations from rest).
    margin : free track [m] beyond the wheel path on each side (rounded up to slab joints).
    absorber_length : length [m] of the damped end zones outside the margins.
    absorber_rate : peak decay rate [1/s] of the end-zone dashpots (coefficient 2 m rate).
    alpha : HHT-alpha parameter in [-1/3, 0]; 0 is Newmark average acceleration (unstable
        with the rigid moving contact constraint: use alpha < 0 there).
    bubble : add the element bubble compliance under the wheel (exact local deflection of the
        rail element under a point force with its nodes held) to the contact; removes the
        O(h^3) interpolation roughness of the moving contact point.
    window : simulate a window of constant length (back + L + back, back = margin +
        absorber_length) that follows the wheel slab by slab (the mesh and hence the factorised
        matrix are identical after a one-slab shift; the entering slab starts at rest);
        False meshes the whole wheel path plus margins and absorbers at both ends.
    """

    elements_per_slab: int = 96
    steps_per_element: int = 12
    dt_max: float = 5.0e-4
    margin: float = 30.0
    absorber_length: float = 18.0
    absorber_rate: float = 500.0
    alpha: float = -0.1
    bubble: bool = True
    window: bool = True

    def __post_init__(self):
        if not -1.0 / 3.0 - 1e-12 <= self.alpha <= 0.0:
            raise ValueError(f'HHT alpha must lie in [-1/3, 0], got {self.alpha}')
        if self.elements_per_slab < 1 or self.steps_per_element < 1:
            raise ValueError('elements_per_slab and steps_per_element must be >= 1')
        if self.dt_max <= 0.0 or self.margin < 0.0 or self.absorber_length < 0.0:
            raise ValueError('dt_max must be > 0, margin and absorber_length >= 0')

    @property
    def integrator(self):
        """Name of the time integrator: 'newmark-average-acceleration' or 'hht-alpha=...'."""
        if self.alpha == 0.0:
            return 'newmark-average-acceleration'
        return f'hht-alpha={self.alpha:g}'


@dataclass
class FEResult:
    """Time histories of one run (SI units, displacements positive downward).

    t [s], x wheel position [m], v wheel speed [m/s], force contact force [N] (positive
    compressive), rail / slab displacement under the wheel [m] (the rail one including the
    element bubble under the wheel), z1 sprung and z2 unsprung displacement [m] (from the
    unloaded configuration: z1 includes the static suspension deflection M1 g / ku),
    roughness the rail roughness r(x) under the wheel [m] (positive downward; zeros without
    roughness).
    slab_force (n_slabs, nt) [N]: the force of the bearings of slab ``slab_index[i]`` on the
    invert, the integral over the slab (chainage [j L, (j + 1) L)) of k2 y2 + c2 dy2/dt
    (exact for the FE interpolation), positive downward (the slab pressing on the invert); the
    track's own weight is not included (track displacements are measured from its static
    equilibrium), nor the absorbers' dashpots of the end zones; NaN while slab j is outside
    the meshed stretch (the moving window: not yet entered, at rest far ahead of the wheel, or
    left behind). slab_index (n_slabs,) the consecutive slab numbers j of all the slabs
    meshed during the run (the window's slabs plus one per window shift: the array grows as
    run length times samples, thin long runs with ``record_every``).
    ``info`` holds the numerical settings: element_length h [m], dt [s], steps_per_element,
    n_steps, track_length (meshed length: the moving window, or the whole stretch) [m],
    x_min / x_max (track covered) [m], n_dof, bandwidth, integrator, alpha, margin,
    absorber_length [m], absorber_rate [1/s], contact, slab_joints, wall_time [s], ...
    """

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    force: np.ndarray
    rail: np.ndarray
    slab: np.ndarray
    z1: np.ndarray
    z2: np.ndarray
    weight: float
    slab_length: float
    profile: SpeedProfile
    info: dict = field(default_factory=dict)
    roughness: np.ndarray | None = None
    slab_force: np.ndarray | None = None
    slab_index: np.ndarray | None = None

    @property
    def phase(self):
        """Slab phase s = x mod L in m, in [0, L)."""
        return np.mod(self.x, self.slab_length)

    def slab_history(self, j):
        """Bearing force [N] (nt,) of slab j (chainage [j L, (j + 1) L)) on the invert,
        positive downward; NaN where slab j is not meshed."""
        return slab_history(self, j)

    def slab_force_arrays(self):
        """Column name -> array of the slab forces (for CSV output): t, x, then
        ``slab_force_<j>`` [N] for every slab j of ``slab_index`` (NaN where not meshed)."""
        return slab_force_arrays(self)

    def arrays(self):
        """Column name -> array of the recorded histories (for CSV output; 'roughness' only
        for a run with roughness)."""
        out = {'t': self.t, 'x': self.x, 'phase': self.phase, 'v': self.v,
               'force': self.force, 'rail': self.rail, 'slab': self.slab,
               'z1': self.z1, 'z2': self.z2}
        if self.info.get('roughness_components'):
            out['roughness'] = self.roughness
        return out


def choose_time_step(h, v_ref, settings):
    """Time step dt [s] and steps per element n at the reference speed v_ref [m/s]:
    dt = h / (v_ref n) <= dt_max with integer n >= steps_per_element (dt_max if v_ref = 0)."""
    if v_ref <= 0.0:
        return settings.dt_max, 0
    n = max(settings.steps_per_element, math.ceil(h / (v_ref * settings.dt_max) - 1e-9))
    return h / (v_ref * n), n


def settle_time(vehicle, tol=1.0e-4, t_max=20.0):
    """Time [s] for the slowest vehicle transient (sprung mass on the suspension, decay rate
    cu / (2 M1)) to decay by the factor ``tol``, capped at t_max."""
    rate = vehicle.cu / (2.0 * vehicle.M1)
    if rate <= 0.0:
        return t_max
    return min(math.log(1.0 / tol) / rate, t_max)


def default_duration(track, vehicle, profile, n_periods=4, tol=1.0e-4):
    """Run time [s]: constant speed: the settling time plus ``n_periods`` slab periods;
    accelerating/braking: the end of the acceleration phase (the stop when braking)."""
    if profile.constant:
        return settle_time(vehicle, tol) + n_periods * track.L / profile.v0
    end = profile.t_accel + profile.ramp_time()
    if not math.isfinite(end):
        raise ValueError('unbounded acceleration: give the duration explicitly')
    return end


def stretch_for(profile, duration, settings):
    """Meshed stretch (x_min, x_max) in m for the wheel path over [0, duration] s, margins and
    absorbing end zones included (rounded outward to slab joints by build_mesh)."""
    pad = settings.margin + settings.absorber_length
    return profile.position(0.0) - pad, profile.position(duration) + pad


def static_state(mesh, vehicle, x_w, solve=None, bubble=True, r0=0.0):
    """Static equilibrium of track + vehicle with the wheel at x_w [m] on the rail roughness
    r0 [m] (positive downward): returns (q [m, -], z1 [m], z2 [m]) under the weight
    (M1 + M2) g, displacements positive downward (the roughness lowers the whole vehicle)."""
    if solve is None:
        solve = spla.factorized(mesh.K.tocsc())
    q = solve(fe_mesh.point_load(mesh, x_w, vehicle.weight))
    z2 = fe_mesh.rail_under_load(mesh, q, x_w, vehicle.weight if bubble else 0.0)
    if vehicle.kH is not None:
        z2 += vehicle.weight / vehicle.kH
    z2 += r0
    z1 = z2 + vehicle.M1 * vehicle.g / vehicle.ku
    return q, z1, z2


def static_deflection(mesh, x_load, load=1.0, solve=None):
    """Static DOF vector [m, -] (positive downward) of the track under a downward point force
    ``load`` [N] on the rail at ``x_load`` [m]."""
    if solve is None:
        solve = spla.factorized(mesh.K.tocsc())
    return solve(fe_mesh.point_load(mesh, x_load, load))


class _BandedCholesky:
    """Banded Cholesky factor of a symmetric positive definite sparse matrix (LAPACK pbtrf)."""

    def __init__(self, A):
        ab, self.kd = fe_mesh.banded_upper(A)
        self.factor, info = lapack.dpbtrf(ab, lower=0)
        if info != 0:
            raise np.linalg.LinAlgError(f'effective matrix not positive definite (info {info})')

    def solve(self, b):
        """Solution of A x = b (b (n, k) Fortran-ordered, overwritten)."""
        x, info = lapack.dpbtrs(self.factor, b, lower=0, overwrite_b=1)
        if info != 0:
            raise np.linalg.LinAlgError(f'dpbtrs failed (info {info})')
        return x


def hht_coefficients(alpha):
    """Newmark (beta, gamma) of the HHT-alpha method for alpha in [-1/3, 0] (dimensionless):
    beta = (1 - alpha)^2 / 4, gamma = 1/2 - alpha."""
    return 0.25 * (1.0 - alpha) ** 2, 0.5 - alpha


def window_layout(track, settings):
    """Moving-window layout in m: (length, back) with the wheel kept in [back, back + L) from
    the window's left end; back = margin + absorber_length rounded up to slab joints."""
    L = track.L
    pad = settings.margin + settings.absorber_length
    back = math.ceil(pad / L - 1e-9) * L
    return back + L + back, back


def _mesh_for(track, profile, duration, settings):
    """Mesh and initial offset [m] (global x of the mesh's local x = 0) for a run."""
    if settings.window:
        length, back = window_layout(track, settings)
        mesh = fe_mesh.build_mesh(track, 0.0, length, settings.elements_per_slab,
                                  settings.absorber_length, settings.absorber_rate)
        x0 = profile.position(0.0)
        offset = math.floor((x0 - back) / track.L + 1e-9) * track.L
        return mesh, offset, back
    x_lo, x_hi = stretch_for(profile, duration, settings)
    mesh = fe_mesh.build_mesh(track, x_lo, x_hi, settings.elements_per_slab,
                              settings.absorber_length, settings.absorber_rate)
    return mesh, 0.0, None


def roughness_path(roughness, profile, dt, n_steps, offsets=None):
    """Roughness [m] under the wheel(s) at t = 0 and at the ends of the n_steps time steps:
    (r0, r_steps) with r0 (n_w,) and r_steps (n_steps, n_w) for wheelsets at chainage
    x_1(t) + offsets [m] (offsets default (0,)); evaluated once for the whole run (the
    positions are the ones the time loop uses; at constant speed the uniform grid
    x_1(0) + n v dt, equal to them to round-off)."""
    offsets = np.zeros(1) if offsets is None else np.asarray(offsets, dtype=float)
    if profile.constant and hasattr(roughness, 'evaluate_uniform'):
        r = roughness.evaluate_uniform(profile.position(0.0) + offsets, profile.v0 * dt,
                                       n_steps + 1)
        return r[0], r[1:]
    x = np.array([profile.position(0.0)]
                 + [profile.position((step + 1) * dt) for step in range(n_steps)])
    r = roughness.evaluate(x[:, None] + offsets[None, :])
    return r[0], r[1:]


def simulate(track, vehicle, profile, duration=None, settings=FESettings(), progress=False,
             record_every=1, roughness=None):
    """Run the vehicle over the FE track along ``profile`` (a SpeedProfile) for ``duration``
    [s] (default: :func:`default_duration`) on the rail ``roughness`` (a
    :class:`fst_ros.timedomain.roughness.HarmonicRoughness`, or None: smooth rail); returns an
    FEResult (SI units, displacements positive downward, contact force positive compressive).

    The roughness r(x_w(t)) enters the contact condition at the end of every step
    (``z2 = rail + r`` rigid, ``z2 = rail + r + R / kH`` Hertz) and the run starts from the
    static equilibrium with the roughness r(x_w(0)) under the wheel and zero velocities (the
    start-up transient then decays like the smooth run's: discard :func:`settle_time`)."""
    wall0 = time.perf_counter()
    if duration is None:
        duration = default_duration(track, vehicle, profile)
    mesh, offset, back = _mesh_for(track, profile, duration, settings)
    offset0 = offset
    L = track.L
    h = mesh.h
    dt, n_per_el = choose_time_step(h, profile.max_speed(duration), settings)
    n_steps = max(int(math.ceil(duration / dt - 1e-9)), 1)
    alpha = settings.alpha
    beta, gamma = hht_coefficients(alpha)
    a1 = 1.0 + alpha
    bdt2 = beta * dt * dt
    gdt = gamma * dt
    pdt2 = 0.5 * dt * dt - bdt2

    # track: constant effective matrix, factorised once; rhs = -[C K] @ y
    M, C, K = mesh.M, mesh.C, mesh.K
    chol = _BandedCholesky((M + a1 * gdt * C + a1 * bdt2 * K).tocsr())
    CK = sp.hstack([C, K]).tocsr()
    n = mesh.n_dof
    shift_dst, shift_src = fe_mesh.slab_shift_map(mesh)
    flex = _Flexibility(mesh, chol, back)

    # vehicle (DOFs z1, z2): effective matrix inverse and gravity
    M1, M2, ku, cu, g = vehicle.M1, vehicle.M2, vehicle.ku, vehicle.cu, vehicle.g
    Mv = np.diag([M1, M2])
    Kv = ku * np.array([[1.0, -1.0], [-1.0, 1.0]])
    Cv = cu * np.array([[1.0, -1.0], [-1.0, 1.0]])
    Sv_inv = np.linalg.inv(Mv + a1 * gdt * Cv + a1 * bdt2 * Kv)
    Sv_col = Sv_inv[:, 1].copy()
    psi = a1 * bdt2 * Sv_inv[1, 1]
    gravity = np.array([M1 * g, M2 * g])
    compliance = 0.0 if vehicle.kH is None else 1.0 / vehicle.kH
    bubble_coef = h**3 / (3.0 * track.EI1) if settings.bubble else 0.0

    # roughness under the wheel: at t = 0 and at the end of every step
    r_start, r_steps = 0.0, None
    if roughness is not None:
        r0s, r_all = roughness_path(roughness, profile, dt, n_steps)
        r_start, r_steps = float(r0s[0]), r_all[:, 0]

    # initial static equilibrium (zero velocities and accelerations)
    x0 = profile.position(0.0)
    q, z1, z2 = static_state(mesh, vehicle, x0 - offset, bubble=settings.bubble, r0=r_start)
    v = np.zeros(n)
    a = np.zeros(n)
    force = vehicle.weight
    z = np.array([z1, z2])
    zv = np.zeros(2)
    za = np.zeros(2)
    e_prev, xi_prev = fe_mesh.locate(mesh, x0 - offset)
    idx_prev = mesh.elem_rail[e_prev]
    n_prev = elements.hermite_shape(xi_prev, h)
    x_prev = x0

    n_rec = n_steps // record_every + 1
    rec = {k: np.empty(n_rec) for k in ('t', 'x', 'v', 'force', 'rail', 'slab', 'z1', 'z2')}
    rec['roughness'] = np.zeros(n_rec)
    slabs = SlabForces(mesh, track, offset, n_rec)

    def record(k, t, x, e, nw, xi, q, v, z, force, r=0.0):
        rec['t'][k] = t
        rec['x'][k] = x
        rec['v'][k] = profile.speed(t)
        rec['force'][k] = force
        rec['rail'][k] = nw @ q[mesh.elem_rail[e]] + force * bubble_coef * (xi * (1 - xi)) ** 3
        rec['slab'][k] = nw @ q[mesh.elem_slab[e]]
        rec['z1'][k] = z[0]
        rec['z2'][k] = z[1]
        rec['roughness'][k] = r
        slabs.record(k, q, v)

    record(0, 0.0, x0, e_prev, n_prev, xi_prev, q, v, z, force, r_start)
    y = np.empty(2 * n)
    yv, yq = y[:n], y[n:]
    n_shifts = 0
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=n_steps, unit='step', desc='time steps', mininterval=0.5)
    for step in range(n_steps):
        t1 = (step + 1) * dt
        x1 = profile.position(t1)
        if back is not None and x1 - offset >= back + L:
            # move the window one slab forward: the mesh is identical slab by slab
            offset += L
            n_shifts += 1
            slabs.shift()
            q, v, a = (_shifted(w, shift_dst, shift_src) for w in (q, v, a))
            e_prev, xi_prev = fe_mesh.locate(mesh, x_prev - offset)
            idx_prev = mesh.elem_rail[e_prev]
            n_prev = elements.hermite_shape(xi_prev, h)
        e, xi = fe_mesh.locate(mesh, x1 - offset)
        idx = mesh.elem_rail[e]
        nw = elements.hermite_shape(xi, h)
        # predictors; y = -[(1+a) vt - a v, (1+a) qt - a q] so that [C K] y is the HHT rhs
        vt = v + (dt - gdt) * a
        qt = q + dt * v + pdt2 * a
        np.multiply(vt, -a1, out=yv)
        np.multiply(qt, -a1, out=yq)
        if alpha != 0.0:
            yv += alpha * v
            yq += alpha * q
        rhs = CK @ y
        if alpha != 0.0:
            rhs[idx_prev] -= alpha * force * n_prev
        a0 = chol.solve(rhs.reshape(n, 1))[:, 0]
        u, flex_w = flex.at(e, nw)
        w_known = nw @ (qt[idx] + bdt2 * a0[idx])
        phi = a1 * bdt2 * flex_w
        # vehicle predictors and its response without the new contact force
        zt = z + dt * zv + pdt2 * za
        zvt = zv + (dt - gdt) * za
        rv = gravity - Cv @ (a1 * zvt - alpha * zv) - Kv @ (a1 * zt - alpha * z)
        rv[1] += alpha * force
        av0 = Sv_inv @ rv
        zk2 = zt[1] + bdt2 * av0[1]
        # contact: z2 = rail under the wheel (+ bubble R) (+ R / kH) (+ roughness)
        bub = bubble_coef * (xi * (1.0 - xi)) ** 3
        gap = zk2 - w_known
        r1 = 0.0
        if r_steps is not None:
            r1 = r_steps[step]
            gap -= r1
        new_force = gap / (phi + psi + compliance + bub)
        a = a0
        a += (a1 * new_force) * u
        qt += bdt2 * a
        vt += gdt * a
        q, v = qt, vt
        za = av0 - (a1 * new_force) * Sv_col
        z = zt + bdt2 * za
        zv = zvt + gdt * za
        force = new_force
        idx_prev, n_prev, x_prev = idx, nw, x1
        if (step + 1) % record_every == 0:
            record((step + 1) // record_every, t1, x1, e, nw, xi, q, v, z, force, r1)
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    slab_index, slab_force = slabs.result()
    info = dict(element_length=h, elements_per_slab=mesh.elements_per_slab, dt=dt,
                steps_per_element=n_per_el, n_steps=n_steps, duration=n_steps * dt,
                window=settings.window, track_length=mesh.length,
                x_min=mesh.x_min + offset0, x_max=mesh.x_max + offset,
                window_shifts=n_shifts, n_dof=n, bandwidth=chol.kd,
                integrator=settings.integrator, alpha=alpha, bubble=settings.bubble,
                margin=settings.margin, absorber_length=settings.absorber_length,
                absorber_rate=settings.absorber_rate, record_every=record_every,
                contact='rigid' if vehicle.kH is None else 'hertz',
                slab_joints=track.slab_joints,
                roughness_components=0 if roughness is None else roughness.n_components,
                wall_time=time.perf_counter() - wall0)
    return FEResult(**rec, weight=vehicle.weight, slab_length=L, profile=profile, info=info,
                    slab_force=slab_force, slab_index=slab_index)


class _Flexibility:
    """Track response u = S^-1 N^T to a unit load at the wheel and its value N u [m/s^2/N].

    In the moving window the wheel stays on one slab of the mesh: the responses to unit loads
    on the rail DOFs of that slab are computed once (one multi-rhs solve); otherwise one extra
    solve per step.
    """

    def __init__(self, mesh, chol, back):
        self.mesh = mesh
        self.chol = chol
        self.cols = None
        if back is not None:
            n_per = mesh.elements_per_slab
            self.e0 = int(round(back / mesh.h))
            dofs = mesh.rail_dof[self.e0:self.e0 + n_per + 1].ravel()
            rhs = np.zeros((mesh.n_dof, len(dofs)), order='F')
            rhs[dofs, np.arange(len(dofs))] = 1.0
            self.cols = chol.solve(rhs)
            self.dofs = dofs
        self.rhs = np.zeros((mesh.n_dof, 1), order='F')

    def at(self, e, nw):
        """(u, N u) for the wheel in element e with Hermite weights nw."""
        idx = self.mesh.elem_rail[e]
        if self.cols is not None:
            j = 2 * (e - self.e0)
            if 0 <= j and j + 4 <= self.cols.shape[1]:
                block = self.cols[:, j:j + 4]
                u = block @ nw
                return u, float(nw @ (block[idx] @ nw))
        self.rhs[:] = 0.0
        self.rhs[idx, 0] = nw
        u = self.chol.solve(self.rhs.copy(order='F'))[:, 0]
        return u, float(nw @ u[idx])


def _shifted(w, dst, src):
    """State vector moved one slab back in the window (new slab at rest)."""
    out = np.zeros_like(w)
    out[dst] = w[src]
    return out
