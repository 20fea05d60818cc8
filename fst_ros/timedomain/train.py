"""Implicit time integration of a train of vertical cars (or the half vehicle) over the FE track.

The track is the FE floating-slab track of :func:`fst_ros.timedomain.simulate.simulate` (same
mesh, moving window, HHT-alpha integrator on a constant, once-factorised matrix); the vehicle is
the hand-written linear model of :mod:`fst_ros.timedomain.car`,

    M z'' + C z' + K z = gravity - B R,

loaded by the wheelsets' contact forces ``R`` (n_w,) [N] (wheel on rail, compressive positive),
which act on the rail at ``x_j(t) = x_1(t) + offsets[j]`` through the Hermite weights ``N_j`` of
the rail element under wheelset j. Contact: ``z_wj = N_j q + bubble_j R_j (+ R_j / kH)`` for
every wheelset. All contact forces of a step follow from one n_w x n_w linear system

    (Phi + Psi + diag(bubble + 1 / kH)) R = z_known - w_known

with ``Phi_ij = (1 + alpha) beta dt^2 N_i S^-1 N_j^T`` (track flexibility between the
contacts; S the effective track matrix) and ``Psi = (1 + alpha) beta dt^2 B^T Sv^-1 B`` (the
vehicle's). In the moving window the window holds the whole train plus the margins and
absorbers at both ends and moves slab by slab with the leading wheelset; the rows and columns of
S^-1 at the rail DOFs under the train's span are precomputed once, so a step costs two banded
solves (the free track response and the response to the new contact forces) whatever the
number of wheelsets.

Rail roughness r(x) (positive downward, optional) enters every wheelset's contact at its own
chainage: ``z_wj = N_j q + bubble_j R_j (+ R_j / kH) + r(x_j)``.

The run starts from static equilibrium: the track statically deflected under the static
wheelset loads, the vehicle in equilibrium on it (on the roughness under the wheelsets at
t = 0; zero velocities and accelerations). Gravity
acts on the vehicle only; track displacements are measured from the track's own static
equilibrium. Units: SI; displacements positive downward; chainage x [m] with slab joints at
x = j L; the slab phase of the leading wheelset s = x_1 mod L in [0, L).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.integrate import trapezoid

from fst_ros.timedomain import elements
from fst_ros.timedomain import mesh as fe_mesh
from fst_ros.timedomain.car import vehicle_equations
from fst_ros.timedomain.simulate import (FESettings, _BandedCholesky, _shifted,
                                         choose_time_step, hht_coefficients, roughness_path)
from fst_ros.timedomain.slab_force import SlabForces, slab_force_arrays, slab_history

#: largest number of rail DOFs under the train for which the flexibility rows/columns are
#: precomputed in the moving window (beyond: n_w extra solves per step)
MAX_SPAN_DOFS = 4000


@dataclass
class FETrainResult:
    """Time histories of a train run (SI units, displacements positive downward).

    t (nt,) [s]; x leading wheelset chainage (nt,) [m]; v speed (nt,) [m/s]; force contact
    force per wheelset (n_w, nt) [N] (compressive positive); rail / slab displacement under
    each wheelset (n_w, nt) [m] (rail including the element bubble under the wheel); z the
    vehicle DOFs (n_v, nt) [m, rad] (from the unloaded configuration), named by
    ``dof_names``; offsets (n_w,) [m] wheelset chainage relative to wheelset 1;
    static_loads (n_w,) [N]; ``info`` the numerical settings (as FEResult.info) and
    ``settings`` the FESettings of the run; roughness (n_w, nt) the rail roughness under each
    wheelset [m] (positive downward; zeros without roughness); slab_force (n_slabs, nt) [N]
    the bearing force of slab ``slab_index[i]`` (chainage [j L, (j + 1) L)) on the invert
    under the whole train, positive downward, NaN while the slab is not meshed (as
    FEResult.slab_force); slab_index (n_slabs,) the slab numbers j.
    """

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    force: np.ndarray
    rail: np.ndarray
    slab: np.ndarray
    z: np.ndarray
    dof_names: tuple
    offsets: np.ndarray
    static_loads: np.ndarray
    slab_length: float
    profile: object
    settings: FESettings
    kind: str
    info: dict = field(default_factory=dict)
    roughness: np.ndarray | None = None
    slab_force: np.ndarray | None = None
    slab_index: np.ndarray | None = None

    @property
    def n_wheelsets(self):
        """Number of wheelsets."""
        return len(self.offsets)

    @property
    def phase(self):
        """Slab phase s = x_1 mod L [m] of the leading wheelset, in [0, L)."""
        return np.mod(self.x, self.slab_length)

    def wheelset_position(self, j):
        """Chainage [m] (nt,) of wheelset j (0-based)."""
        return self.x + self.offsets[j]

    def dof(self, name):
        """History (nt,) of the vehicle DOF ``name`` (e.g. 'car1_body_z', 'car1_bogie2_pitch';
        half vehicle: 'z1', 'z2') [m or rad]."""
        return self.z[self.dof_names.index(name)]

    def body(self, car=1):
        """(bounce [m], pitch [rad]) histories of the body of car ``car`` (1-based); the
        sprung mass z1 and zeros for the half vehicle."""
        if self.kind == 'half_vehicle':
            return self.z[0], np.zeros_like(self.t)
        return self.dof(f'car{car}_body_z'), self.dof(f'car{car}_body_pitch')

    def bogie(self, car=1, bogie=1):
        """(bounce [m], pitch [rad]) histories of bogie ``bogie`` (1 front, 2 rear) of car
        ``car`` (1-based)."""
        return self.dof(f'car{car}_bogie{bogie}_z'), self.dof(f'car{car}_bogie{bogie}_pitch')

    def arrays(self):
        """Column name -> array (for CSV output): t, x, phase, v, then per wheelset j
        force_j, rail_j, slab_j (1-based; roughness_j for a run with roughness), then the
        vehicle DOFs by name."""
        out = {'t': self.t, 'x': self.x, 'phase': self.phase, 'v': self.v}
        rough = bool(self.info.get('roughness_components'))
        for j in range(self.n_wheelsets):
            out[f'force_{j + 1}'] = self.force[j]
            out[f'rail_{j + 1}'] = self.rail[j]
            out[f'slab_{j + 1}'] = self.slab[j]
            if rough:
                out[f'roughness_{j + 1}'] = self.roughness[j]
        for k, name in enumerate(self.dof_names):
            out[name] = self.z[k]
        return out

    def slab_history(self, j):
        """Bearing force [N] (nt,) of slab j on the invert (NaN where not meshed)."""
        return slab_history(self, j)

    def slab_force_arrays(self):
        """Column name -> array (for CSV output): t, x, slab_force_<j> [N] per slab j."""
        return slab_force_arrays(self)


#: default decay factor of the slowest vehicle mode within the settling time: the half vehicle
#: (sprung mass directly on the excited wheelset) as
#: :func:`fst_ros.timedomain.simulate.settle_time`;
#: a car, started from static equilibrium, excites its body modes only weakly through two
#: suspension stages (measured, reference car at 80 and 120 km/h: body-mode transient about
#: 2e-5 of the wheelset load at the start, decaying at 0.75-0.94 1/s; bogie modes up to 0.15 of
#: the load, decaying at 13.6 1/s), so a decay by 1e-2 leaves a transient of about 1e-7 of the
#: wheelset load (measured: 1e-7 after 6 s, 1e-5 after 1.1 s).
SETTLE_TOL = {'half_vehicle': 1.0e-4, 'train': 1.0e-2}


def settle_time(vehicle, tol=None, t_max=30.0):
    """Time [s] for the slowest transient of the vehicle on held wheelsets (the smallest decay
    rate of its damped modes; car: body bounce/pitch) to decay by ``tol`` (default
    SETTLE_TOL of the vehicle's kind), capped at t_max. For the half vehicle it equals
    :func:`fst_ros.timedomain.simulate.settle_time`."""
    eq = vehicle_equations(vehicle)
    if tol is None:
        tol = SETTLE_TOL[eq.kind]
    rate = eq.slowest_decay_rate()
    if rate <= 0.0:
        return t_max
    return min(math.log(1.0 / tol) / rate, t_max)


def default_duration(track, vehicle, profile, n_periods=4, tol=None):
    """Run time [s]: constant speed: :func:`settle_time` plus ``n_periods`` slab periods;
    otherwise the end of the acceleration phase."""
    if profile.constant:
        return settle_time(vehicle, tol) + n_periods * track.L / profile.v0
    end = profile.t_accel + profile.ramp_time()
    if not math.isfinite(end):
        raise ValueError('unbounded acceleration: give the duration explicitly')
    return end


def train_window_layout(track, settings, length):
    """Moving-window layout [m] for a train of wheelbase ``length`` (first to last wheelset):
    (window length, lead): the leading wheelset is kept in [lead, lead + L) from the window's
    left end, lead = back + span, back = margin + absorber_length and span = length, both
    rounded up to slab joints; window = back + span + L + back."""
    L = track.L
    back = math.ceil((settings.margin + settings.absorber_length) / L - 1e-9) * L
    span = math.ceil(length / L - 1e-9) * L
    return back + span + L + back, back + span


def _mesh_for(track, eq, profile, duration, settings):
    """(mesh, offset [m], lead [m] or None): the mesh's local x = 0 is at global x = offset."""
    L = track.L
    x0 = profile.position(0.0)
    if settings.window:
        length, lead = train_window_layout(track, settings, eq.length)
        mesh = fe_mesh.build_mesh(track, 0.0, length, settings.elements_per_slab,
                                  settings.absorber_length, settings.absorber_rate)
        offset = math.floor((x0 - lead) / L + 1e-9) * L
        return mesh, offset, lead
    pad = settings.margin + settings.absorber_length
    mesh = fe_mesh.build_mesh(track, x0 - eq.length - pad, profile.position(duration) + pad,
                              settings.elements_per_slab, settings.absorber_length,
                              settings.absorber_rate)
    return mesh, 0.0, None


class _Contacts:
    """Element indices, local coordinates and Hermite weights of all wheelsets at once."""

    def __init__(self, mesh, offsets):
        self.mesh = mesh
        self.offsets = offsets
        n_el = mesh.n_elements
        self.n_el = n_el

    def at(self, x_lead_local):
        """(e (n_w,), xi (n_w,), nw (n_w, 4), idx (n_w, 4)) for the leading wheelset at the
        mesh's local x."""
        mesh = self.mesh
        u = (x_lead_local + self.offsets - mesh.x_min) / mesh.h
        e = np.floor(u + 1e-12).astype(np.int64)
        if e.min() < 0 or e.max() > self.n_el or np.any((e == self.n_el) & (u > e + 1e-9)):
            raise ValueError('a wheelset left the meshed stretch')
        e = np.minimum(e, self.n_el - 1)
        xi = np.clip(u - e, 0.0, 1.0)
        if len(xi) == 1:  # the scalar path of simulate(): identical arithmetic
            nw = elements.hermite_shape(float(xi[0]), mesh.h)[None, :]
        else:
            nw = elements.hermite_shape(xi, mesh.h)
        return e, xi, nw, mesh.elem_rail[e]


class _TrainFlexibility:
    """Rows and columns of S^-1 at the rail DOFs under the train (moving window), or a
    multi-rhs solve per step; gives Phi_ij / (a1 beta dt^2) = N_i S^-1 N_j^T."""

    def __init__(self, mesh, chol, lead, length):
        self.mesh, self.chol = mesh, chol
        self.G = None
        if lead is None:
            return
        n_per = mesh.elements_per_slab
        i_hi = int(round(lead / mesh.h)) + n_per            # last node the lead can reach
        i_lo = max(int(round((lead - math.ceil(length / mesh.slab_length - 1e-9)
                              * mesh.slab_length) / mesh.h)), 0)
        dofs = mesh.rail_dof[i_lo:i_hi + 1].ravel()
        if len(dofs) > MAX_SPAN_DOFS:
            return
        self.i_lo = i_lo
        G = np.empty((len(dofs), len(dofs)))
        chunk = 256
        for k0 in range(0, len(dofs), chunk):
            cols = dofs[k0:k0 + chunk]
            rhs = np.zeros((mesh.n_dof, len(cols)), order='F')
            rhs[cols, np.arange(len(cols))] = 1.0
            G[:, k0:k0 + len(cols)] = chol.solve(rhs)[dofs]
        self.G = G

    def matrix(self, e, nw, idx):
        """(N_i S^-1 N_j^T (n_w, n_w), u (n, n_w) or None): in the window from the stored
        G, else with the columns u_j = S^-1 N_j^T solved here."""
        n_w = len(e)
        if self.G is not None:
            rows = (2 * (e - self.i_lo))[:, None] + np.arange(4)
            if rows.min() >= 0 and rows.max() < self.G.shape[0]:
                r = rows.ravel()
                Gs = self.G[np.ix_(r, r)].reshape(n_w, 4, n_w, 4)
                return np.einsum('ia,iajb,jb->ij', nw, Gs, nw), None
        rhs = np.zeros((self.mesh.n_dof, n_w), order='F')
        for j in range(n_w):
            rhs[idx[j], j] = nw[j]
        u = self.chol.solve(rhs)
        return np.einsum('ia,aij->ij', nw, u[idx.T]) if n_w else np.zeros((0, 0)), u


def static_train_state(mesh, eq, x_local, bubble=True, solve=None, r0=None):
    """Static equilibrium of track + vehicle with the wheelsets at the mesh's local chainages
    ``x_local`` (n_w,) [m] on the rail roughness ``r0`` (n_w,) [m] (positive downward; None:
    smooth): (q [m, -], z vehicle (n_v,) [m, rad], R contact forces (n_w,) [N]). The contact
    forces and the rail deflections are solved together (track flexibility at the contacts,
    vehicle static stiffness at the wheelsets): ``z_w = F R + r0``, ``R = R0 - Kc z_w``."""
    if solve is None:
        solve = spla.factorized(mesh.K.tocsc())
    n_w = eq.n_wheelsets
    cols = [solve(fe_mesh.point_load(mesh, x, 1.0)) for x in x_local]
    shapes = [fe_mesh.rail_shape(mesh, x) for x in x_local]
    F = np.array([[n @ cols[j][idx] for j in range(n_w)] for idx, n in shapes])
    if bubble:
        F += np.diag([fe_mesh.contact_compliance(mesh, x) for x in x_local])
    if eq.kH is not None:
        F += np.eye(n_w) / eq.kH
    # vehicle: R = R0 - Kc z_w (R0 on held wheelsets, Kc the static contact stiffness)
    _, R0 = eq.static_state(np.zeros(n_w))
    Kc = np.column_stack([R0 - eq.static_state(np.eye(n_w)[j])[1] for j in range(n_w)])
    if r0 is None:
        R = np.linalg.solve(np.eye(n_w) + Kc @ F, R0)
        zw = F @ R
    else:
        r0 = np.asarray(r0, dtype=float)
        R = np.linalg.solve(np.eye(n_w) + Kc @ F, R0 - Kc @ r0)
        zw = F @ R + r0
    z, _ = eq.static_state(zw)
    q = sum(R[j] * cols[j] for j in range(n_w))
    return q, z, R


def simulate_train(track, train, profile, duration=None, settings=FESettings(),
                   progress=False, record_every=1, roughness=None):
    """Run ``train`` (TrainParams, or VehicleParams as the one-wheelset vehicle) over the FE
    ``track`` with the leading wheelset following ``profile`` (SpeedProfile) for ``duration``
    [s] (default :func:`default_duration`) on the rail ``roughness`` (a
    :class:`fst_ros.timedomain.roughness.HarmonicRoughness` seen by every wheelset at its own
    chainage, or None: smooth rail); returns an FETrainResult (SI units). With roughness the
    run starts from the static equilibrium on the roughness under the wheelsets at t = 0
    (discard :func:`settle_time` of start-up transient)."""
    wall0 = time.perf_counter()
    eq = vehicle_equations(train)
    if duration is None:
        duration = default_duration(track, eq, profile)
    mesh, offset, lead = _mesh_for(track, eq, profile, duration, settings)
    offset0 = offset
    L, h = track.L, mesh.h
    dt, n_per_el = choose_time_step(h, profile.max_speed(duration), settings)
    n_steps = max(int(math.ceil(duration / dt - 1e-9)), 1)
    alpha = settings.alpha
    beta, gamma = hht_coefficients(alpha)
    a1 = 1.0 + alpha
    bdt2, gdt = beta * dt * dt, gamma * dt
    pdt2 = 0.5 * dt * dt - bdt2

    M, C, K = mesh.M, mesh.C, mesh.K
    chol = _BandedCholesky((M + a1 * gdt * C + a1 * bdt2 * K).tocsr())
    CK = sp.hstack([C, K]).tocsr()
    n = mesh.n_dof
    shift_dst, shift_src = fe_mesh.slab_shift_map(mesh)
    flex = _TrainFlexibility(mesh, chol, lead, eq.length)
    contacts = _Contacts(mesh, eq.offsets)

    # vehicle: effective matrix inverse, its columns at the wheelsets
    wd = eq.wheel_dofs
    n_w = eq.n_wheelsets
    Sv_inv = np.linalg.inv(eq.M + a1 * gdt * eq.C + a1 * bdt2 * eq.K)
    SvB = Sv_inv[:, wd].copy()
    Psi = a1 * bdt2 * SvB[wd]
    Cv, Kv, gravity = eq.C, eq.K, eq.gravity
    compliance = 0.0 if eq.kH is None else 1.0 / eq.kH
    bubble_coef = h**3 / (3.0 * track.EI1) if settings.bubble else 0.0

    # roughness under the wheelsets: at t = 0 and at the end of every step
    r_start, r_steps = None, None
    if roughness is not None:
        r_start, r_steps = roughness_path(roughness, profile, dt, n_steps, eq.offsets)

    # static equilibrium (zero velocities and accelerations)
    x0 = profile.position(0.0)
    q, z, force = static_train_state(mesh, eq, x0 - offset + eq.offsets, bubble=settings.bubble,
                                     r0=r_start)
    v, a = np.zeros(n), np.zeros(n)
    zv, za = np.zeros(eq.n_dof), np.zeros(eq.n_dof)
    e_p, xi_p, n_prev, idx_prev = contacts.at(x0 - offset)
    x_prev = x0

    n_rec = n_steps // record_every + 1
    rec = dict(t=np.empty(n_rec), x=np.empty(n_rec), v=np.empty(n_rec),
               force=np.empty((n_w, n_rec)), rail=np.empty((n_w, n_rec)),
               slab=np.empty((n_w, n_rec)), z=np.empty((eq.n_dof, n_rec)),
               roughness=np.zeros((n_w, n_rec)))
    slabs = SlabForces(mesh, track, offset, n_rec)

    def record(k, t, x, e, nw, xi, idx, q, v, z, force, r=None):
        rec['t'][k], rec['x'][k], rec['v'][k] = t, x, profile.speed(t)
        rec['force'][:, k] = force
        rec['rail'][:, k] = (np.einsum('ia,ia->i', nw, q[idx])
                             + force * bubble_coef * (xi * (1 - xi)) ** 3)
        rec['slab'][:, k] = np.einsum('ia,ia->i', nw, q[mesh.elem_slab[e]])
        rec['z'][:, k] = z
        slabs.record(k, q, v)
        if r is not None:
            rec['roughness'][:, k] = r

    record(0, 0.0, x0, e_p, n_prev, xi_p, idx_prev, q, v, z, force, r_start)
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
        if lead is not None and x1 - offset >= lead + L:
            offset += L
            n_shifts += 1
            slabs.shift()
            q, v, a = (_shifted(w, shift_dst, shift_src) for w in (q, v, a))
            _, _, n_prev, idx_prev = contacts.at(x_prev - offset)
        e, xi, nw, idx = contacts.at(x1 - offset)
        vt = v + (dt - gdt) * a
        qt = q + dt * v + pdt2 * a
        np.multiply(vt, -a1, out=yv)
        np.multiply(qt, -a1, out=yq)
        if alpha != 0.0:
            yv += alpha * v
            yq += alpha * q
        rhs = CK @ y
        if alpha != 0.0:
            for j in range(n_w):
                rhs[idx_prev[j]] -= alpha * force[j] * n_prev[j]
        a0 = chol.solve(rhs.reshape(n, 1))[:, 0]
        G, u = flex.matrix(e, nw, idx)
        w_known = np.einsum('ia,ia->i', nw, qt[idx] + bdt2 * a0[idx])
        # vehicle predictors and its response without the new contact forces
        zt = z + dt * zv + pdt2 * za
        zvt = zv + (dt - gdt) * za
        rv = gravity - Cv @ (a1 * zvt - alpha * zv) - Kv @ (a1 * zt - alpha * z)
        rv[wd] += alpha * force
        av0 = Sv_inv @ rv
        zk = zt[wd] + bdt2 * av0[wd]
        bub = bubble_coef * (xi * (1.0 - xi)) ** 3
        A = a1 * bdt2 * G + Psi
        A[np.diag_indices(n_w)] += compliance + bub
        gap = zk - w_known
        r1 = None
        if r_steps is not None:
            r1 = r_steps[step]
            gap -= r1
        new_force = np.linalg.solve(A, gap) if n_w > 1 else gap / A[0]
        if u is None:     # the track response to the new contact forces: a second solve
            f = np.zeros((n, 1))
            for j in range(n_w):
                f[idx[j], 0] += (a1 * new_force[j]) * nw[j]
            a = a0 + chol.solve(f)[:, 0]
        else:
            a = a0 + u @ (a1 * new_force)
        qt += bdt2 * a
        vt += gdt * a
        q, v = qt, vt
        za = av0 - SvB @ (a1 * new_force)
        z = zt + bdt2 * za
        zv = zvt + gdt * za
        force = new_force
        idx_prev, n_prev, x_prev = idx, nw, x1
        if (step + 1) % record_every == 0:
            record((step + 1) // record_every, t1, x1, e, nw, xi, idx, q, v, z, force, r1)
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
                flexibility='precomputed' if flex.G is not None else 'solved per step',
                integrator=settings.integrator, alpha=alpha, bubble=settings.bubble,
                margin=settings.margin, absorber_length=settings.absorber_length,
                absorber_rate=settings.absorber_rate, record_every=record_every,
                contact='rigid' if eq.kH is None else 'hertz', n_wheelsets=n_w,
                vehicle_dofs=eq.n_dof, slab_joints=track.slab_joints,
                roughness_components=0 if roughness is None else roughness.n_components,
                wall_time=time.perf_counter() - wall0)
    return FETrainResult(**rec, dof_names=eq.dof_names, offsets=eq.offsets.copy(),
                         static_loads=eq.static_loads(), slab_length=L, profile=profile,
                         settings=settings, kind=eq.kind, info=info, slab_force=slab_force,
                         slab_index=slab_index)


@dataclass
class TrainSteadyCycle:
    """Periodic steady state of a train run against the LEADING wheelset's slab phase.

    phase (n_s,) [m]: s = x_1 mod L in [0, L) (joints at x = j L), the exact sample phases
    with the default binning; force / rail / slab (n_w, n_s): each wheelset's contact force
    [N] and rail / slab displacement under it [m] as functions of s (bin means over the used
    periods); z (n_v, n_s) the vehicle DOFs; periodicity (n_w,): max over s of |force(last
    period) - force(period before)| / static load [-] (the transient residual; NaN when the
    run covers fewer than two periods); static_loads (n_w,) [N]; x_start / x_end [m]: the
    leading wheelset's window.
    """

    phase: np.ndarray
    force: np.ndarray
    rail: np.ndarray
    slab: np.ndarray
    z: np.ndarray
    n_periods: int
    periodicity: np.ndarray
    speed: float
    static_loads: np.ndarray
    slab_length: float
    x_start: float
    x_end: float

    def dmf(self):
        """(n_w, 2) array: each wheelset's (max force, min force) / static load [-]."""
        return np.column_stack([self.force.max(axis=1), self.force.min(axis=1)]) \
            / self.static_loads[:, None]

    def mean_force(self):
        """(n_w,) mean contact force over the cycle [N] (= the static loads in a periodic
        steady state of a statically determinate vehicle)."""
        return self.force.mean(axis=1)


def _period_window(result, n_periods):
    L = result.slab_length
    j_end = math.floor(result.x[-1] / L + 1e-9)
    j_start = j_end - int(n_periods)
    if n_periods < 1 or j_start * L < result.x[0] - 1e-9:
        raise ValueError(f'the run covers fewer than {n_periods} complete slab periods')
    x_start, x_end = j_start * L, j_end * L
    tol = 1e-9 * L
    return (result.x >= x_start - tol) & (result.x < x_end - tol), x_start, x_end


def train_steady_cycle(result, n_periods=1, n_bins=None, speed_tol=1e-9):
    """Steady cycle of a constant-speed FETrainResult over the last ``n_periods`` complete
    slab periods of the leading wheelset (from joint to joint), on ``n_bins`` equal phase bins
    (default: the samples of one period); returns a TrainSteadyCycle."""
    mask, x_start, x_end = _period_window(result, n_periods)
    speed = result.v[mask]
    if np.ptp(speed) > speed_tol * max(abs(speed.max()), 1.0):
        raise ValueError('the speed is not constant over the steady-state window')
    L = result.slab_length
    xs = result.x[mask]
    period = np.clip(np.floor((xs - x_start) / L + 1e-9).astype(int), 0, n_periods - 1)
    phase = xs - x_start - period * L
    if n_bins is None:
        n_bins = max(int(np.sum(period == n_periods - 1)), 1)
    bins = np.clip(np.floor(phase / (L / n_bins) + 1e-6).astype(int), 0, n_bins - 1)
    counts = np.bincount(bins, minlength=n_bins)
    if np.any(counts == 0):
        raise ValueError(f'{n_bins} phase bins are finer than the samples of the run')

    def binned(values, sel=None):
        b = bins if sel is None else bins[sel]
        c = counts if sel is None else np.maximum(np.bincount(b, minlength=n_bins), 1)
        return np.array([np.bincount(b, weights=row if sel is None else row[sel],
                                     minlength=n_bins) / c for row in values])

    means = {name: binned(getattr(result, name)[:, mask])
             for name in ('force', 'rail', 'slab', 'z')}
    periodicity = np.full(result.n_wheelsets, np.nan)
    try:
        m2, s2, _ = _period_window(result, 2)
    except ValueError:
        pass
    else:
        x2 = result.x[m2]
        p2 = np.floor((x2 - s2) / L + 1e-9).astype(int)
        ph2 = x2 - s2 - np.clip(p2, 0, 1) * L
        b2 = np.clip(np.floor(ph2 / (L / n_bins) + 1e-6).astype(int), 0, n_bins - 1)
        f2 = result.force[:, m2]
        per = []
        for k in (0, 1):
            sel = p2 == k
            c = np.maximum(np.bincount(b2[sel], minlength=n_bins), 1)
            per.append(np.array([np.bincount(b2[sel], weights=row[sel], minlength=n_bins) / c
                                 for row in f2]))
        periodicity = np.abs(per[1] - per[0]).max(axis=1) / result.static_loads
    bin_phase = np.bincount(bins, weights=phase, minlength=n_bins) / counts
    return TrainSteadyCycle(phase=bin_phase, n_periods=int(n_periods), periodicity=periodicity,
                            speed=float(speed.mean()), static_loads=result.static_loads.copy(),
                            slab_length=L, x_start=x_start, x_end=x_end, **means)


def train_mean_force(result, n_periods=2):
    """(n_w,) trapezoidal time means of the contact forces [N] over the last ``n_periods``
    complete slab periods of the leading wheelset."""
    mask, _, _ = _period_window(result, n_periods)
    idx = np.flatnonzero(mask)
    if idx[-1] + 1 < len(result.t):
        idx = np.append(idx, idx[-1] + 1)
    t = result.t[idx]
    return trapezoid(result.force[:, idx], t, axis=1) / (t[-1] - t[0])
