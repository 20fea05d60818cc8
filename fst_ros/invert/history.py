"""Every slab's force on the invert as a half vehicle or a train runs over it, smooth or rough.

Wheelset w runs at chainage ``x_1 + a_w`` (wheelset 1 at x_1, offsets a_w <= 0 behind) and
puts the contact force ``P_w`` into the rail. The steady response is linear in the contact
forces, so slab j (chainage ``[joint + j L, joint + (j + 1) L)``) carries

    F_j(x_1) = sum_w sum_lines  Re  P_w,line exp(i (w0 + w_n) t)  G_n^(w0)(x_1 + a_w - joint - j L)

with ``v t = x_1 - joint`` and G the slab-force receptance of :mod:`.bearing`:

* the **smooth part**, from the harmonic balance (:func:`fst_ros.vehicle.train_coupling.
  steady_response`): ``P_w,n`` the contact force harmonics at ``w_n = 2 pi n v / L`` (static
  load and slab-joint excitation), w0 = 0;
* the **roughness part**, from the Bloch coupling (:func:`fst_ros.roughness.response.
  solve_lines`): a roughness line at ``k = 2 pi (mu + m) / L`` drives the force harmonics
  ``(mu + m + q) 2 pi v / L``, i.e. ``w0 = mu 2 pi v / L`` and n = m + q.

The total force on the whole invert is exact per line (:func:`.uniform.transmissibility`):
``sum_j F_j = Re sum T(w) P_w`` (:meth:`SlabForceHistory.total_invert`). The same sum with the
distributed force per unit load (:func:`.bearing.bearing_force_density`) gives q(x, t) at
fixed points of the invert (:func:`bearing_force_field`); :func:`vehicle_sum` is the sum for
any such output.

Memory: the receptances G_n of a Bloch group are computed at the harmonics centred on the
group (exact, the shift identity), in passes over the load positions of at most
:data:`PASS_BYTES` each (:func:`pass_bytes`), so a long history takes more passes, not more
memory.

Units: N (forces, downward on the invert / compressive contact positive), m, m/s.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fst_ros.invert.bearing import bearing_force_density, slab_force_receptance
from fst_ros.invert.uniform import transmissibility
from fst_ros.roughness import response as rr
from fst_ros.track import cross
from fst_ros.track.periodic_fourier import QuadratureSettings, quadrature_layout
from fst_ros.vehicle.train import VehicleModel
from fst_ros.vehicle.train_coupling import steady_response

#: memory budget (bytes) of one quadrature pass of the slab-force receptances: the load
#: positions go to :func:`~fst_ros.invert.bearing.slab_force_receptance` in chunks whose
#: estimated memory (:func:`pass_bytes`) fits in it
PASS_BYTES = 512 * 2 ** 20
#: final / initial panels assumed for the first pass (measured 2.1-3.5 on the reference track);
#: later passes take the most panels a pass has needed so far, times :data:`PANEL_MARGIN`
PANEL_GROWTH = 4.0
PANEL_MARGIN = 1.25
#: complex values per node and harmonic held while a batch of nodes is solved (the free-wave
#: fit and the slab integrals; measured 14-37 with the sums taken out)
NODE_ARRAYS = 40
#: quadrature tolerance of the slab-force receptances
DEFAULT_RTOL = 1e-7


@dataclass
class SlabForceHistory:
    """The force of slabs on the invert against wheelset 1's chainage, at one speed.

    ``smooth`` / ``roughness`` (n_slabs, n_x) N: the smooth-rail part (static loads and the
    slab joints) and the roughness part; ``total`` their sum. ``invert_smooth`` /
    ``invert_roughness`` (n_x,) N: the total force on the whole invert, exact per line.
    """

    speed: float                 #: m/s
    L: float                     #: slab length, m
    joint: float                 #: chainage of the joint starting slab 0, m
    slabs: np.ndarray            #: (n_slabs,) slab indices j
    x: np.ndarray                #: (n_x,) chainage of wheelset 1, m
    offsets: np.ndarray          #: (n_w,) m from wheelset 1
    static_loads: np.ndarray     #: (n_w,) N
    smooth: np.ndarray           #: (n_slabs, n_x) N
    roughness: np.ndarray        #: (n_slabs, n_x) N
    invert_smooth: np.ndarray    #: (n_x,) N, all slabs
    invert_roughness: np.ndarray  #: (n_x,) N, all slabs
    info: dict = field(default_factory=dict)

    @property
    def total(self):
        """(n_slabs, n_x) N: smooth + roughness force of each slab."""
        return self.smooth + self.roughness

    @property
    def total_invert(self):
        """(n_x,) N: the total force on the whole invert (all slabs)."""
        return self.invert_smooth + self.invert_roughness

    def slab_joints(self):
        """(n_slabs, 2) chainages (m) of the two joints of each slab."""
        start = self.joint + self.slabs * self.L
        return np.stack([start, start + self.L], axis=1)

    def time(self):
        """(n_x,) s: the time of each sample (0 when wheelset 1 passes chainage ``joint``)."""
        return (self.x - self.joint) / self.speed if self.speed > 0 else np.zeros_like(self.x)


def pass_bytes(n_positions, n_harmonics, n_panels, batch_panels=64):
    """Estimated peak memory (bytes) of one slab-force receptance pass.

    The quadrature keeps the complex Kronrod sums of every panel, position and harmonic
    (16 bytes each), twice at a refinement step (the old and the new panel set,
    :mod:`fst_ros.track.quadrature`), and one batch of ``batch_panels`` panels holds about five
    such arrays (Kronrod and Gauss sums, their difference); independent of the positions, the
    node solutions of a batch (15 nodes a panel) hold :data:`NODE_ARRAYS` complex values per
    node and harmonic and the Filon phase factors at most
    :data:`fst_ros.track.cross.FILON_BYTES`.

    Parameters
    ----------
    n_positions, n_harmonics : int
        Load positions and harmonics of the pass.
    n_panels : float
        Panels of the final quadrature.
    batch_panels : int
        Panels evaluated at once.

    Returns
    -------
    float
        Bytes.
    """
    return (n_positions * _bytes_per_position(n_harmonics, n_panels, batch_panels)
            + 16.0 * NODE_ARRAYS * 15 * batch_panels * n_harmonics + cross.FILON_BYTES)


def _bytes_per_position(n_harmonics, n_panels, batch_panels=64):
    return 16.0 * n_harmonics * (2.0 * n_panels + 5.0 * batch_panels)


def _positions_per_pass(n_harmonics, n_panels):
    """Most positions whose pass stays within :data:`PASS_BYTES` (at least 1)."""
    free = PASS_BYTES - pass_bytes(0, n_harmonics, n_panels)
    return max(1, int(free // _bytes_per_position(n_harmonics, n_panels)))


def _receptance_at(track, speed, positions, omega0, harmonics, settings, progress):
    """G_n(s) (positions.shape + (Nn,)) at positions (m), and the worst quadrature error
    estimate; the unique positions in passes of at most :data:`PASS_BYTES` (estimated, with
    the panels of the layout times :data:`PANEL_GROWTH` for the first pass and the largest
    final panel count so far times :data:`PANEL_MARGIN` after it)."""
    key = np.round(np.asarray(positions, dtype=float) * 1e9).astype(np.int64)
    uniq, inv = np.unique(key, return_inverse=True)
    s = uniq / 1e9
    harm = np.asarray(harmonics, dtype=int)
    out = np.empty((s.size, harm.size), dtype=complex)
    _, breaks = quadrature_layout(track, speed, float(omega0), int(np.abs(harm).max(initial=0)),
                                  settings or QuadratureSettings())
    panels = PANEL_GROWTH * (breaks.size - 1 + 8)                   # + the 2 x 4 tail panels
    seen = 0
    worst = 0.0
    c = 0
    while c < s.size:
        n = _positions_per_pass(harm.size, panels)
        res = slab_force_receptance(track, speed, s[c:c + n], omega0=omega0,
                                    harmonics=harm, settings=settings)
        out[c:c + n] = res.value
        worst = max(worst, res.rel_error)
        seen = max(seen, res.info['final_panels'])
        panels = PANEL_MARGIN * seen
        c = min(s.size, c + n)
        if progress is not None:
            progress(c, s.size)
    return out[inv.ravel()].reshape(np.shape(positions) + (harm.size,)), worst


def slab_kernel(track, slabs, settings=None, progress=None):
    """Kernel of :func:`vehicle_sum` for the force of slabs j (N per N of load): loads at
    positions p (n_w, n_x) from joint 0 -> (n_slabs, n_w, n_x, Nn), error."""
    L = track.L

    def kernel(speed, pos, omega0, harm):
        rel = pos[None] - (np.asarray(slabs) * L)[:, None, None]
        return _receptance_at(track, speed, rel, omega0, harm, settings, progress)
    return kernel


def density_kernel(track, points, settings=None):
    """Kernel of :func:`vehicle_sum` for the distributed bearing force (N/m per N) at the
    invert points (m from joint 0): -> (n_points, n_w, n_x, Nn), error."""
    pts = np.asarray(points, dtype=float)

    def kernel(speed, pos, omega0, harm):
        res = bearing_force_density(track, speed, pos[None], pts[:, None, None],
                                    omega0=omega0, harmonics=harm, settings=settings)
        return res.value, res.rel_error
    return kernel


def vehicle_sum(track, model, speed, x, joint, kernel, *, exc=None, band=rr.DEFAULT_BAND,
                S=None, settings=None):
    """A linear output of the contact forces (module docstring), smooth part and roughness.

    ``kernel(speed, positions (n_w, n_x) m from the joint, omega0, harmonics)`` returns the
    output per unit moving load harmonic, (n_out, n_w, n_x, Nn), and its error estimate.
    Returns (smooth (n_out, n_x), roughness (n_out, n_x), invert total smooth (n_x,), invert
    total roughness (n_x,), info); the invert totals are exact per line.
    """
    L = track.L
    x = np.asarray(x, dtype=float)
    pos = (x - joint)[None, :] + model.offsets[:, None]                     # (n_w, n_x)
    sol = steady_response(track, model, speed, S=S)
    harm = np.arange(-sol.S, sol.S + 1)
    K, err = kernel(speed, pos, 0.0, harm)
    ph = np.exp(2j * math.pi * np.outer(x - joint, harm) / L)              # (n_x, Nn)
    smooth = np.einsum('wn,jwxn,xn->jx', sol.force, K, ph).real
    T = transmissibility(track, 2.0 * math.pi * harm * speed / L)
    total_s = (ph @ (T * sol.force.sum(axis=0))).real
    rough = np.zeros_like(smooth)
    total_r = np.zeros(x.size)
    info = dict(S=sol.S, smooth_rel_error=err)
    if exc is None or speed <= 0.0 or exc.k.size == 0:
        return smooth, rough, total_s, total_r, info
    amp = rr.solve_lines(track, model, speed, exc, band=band, settings=settings)[0]
    q = np.arange(-band, band + 1)
    omega_L = 2.0 * math.pi * speed / L
    worst = 0.0
    for mu, idx, m in rr.group_by_mu(exc.k, L):
        hg = np.unique((m[:, None] + q[None, :]).ravel())
        # centred as in solve_lines: the load (mu + hg) Omega_L is the harmonic hg - c of
        # omega0 = (mu + c) Omega_L (exact, the shift identity), so that the quadrature's core
        # (2 pi max|hg - c| / L) stays narrow and omega0 is not near 0 for a small mu
        c = (int(hg.min()) + int(hg.max())) // 2
        K, err = kernel(speed, pos, (mu + c) * omega_L, hg - c)
        worst = max(worst, err)
        col = np.searchsorted(hg, m[:, None] + q[None, :])                  # (n_i, nb)
        A = np.zeros((model.n_wheelsets, hg.size), dtype=complex)       # per (w, harmonic)
        for i, ci in zip(idx, col):
            np.add.at(A, (slice(None), ci), amp[i])
        ph = np.exp(2j * math.pi * np.outer(x - joint, mu + hg) / L)       # (n_x, Nn)
        rough += np.einsum('wn,jwxn,xn->jx', A, K, ph).real
        T = transmissibility(track, (mu + hg) * omega_L)
        total_r += (ph @ (T * A.sum(axis=0))).real
    info.update(n_lines=int(exc.k.size), roughness_rel_error=worst)
    return smooth, rough, total_s, total_r, info


def _excitation(track, model, speed, profile, joint, lambda_min, lambda_max, f_max, periodic,
                pad, x, lead_in=0.0):
    """The roughness lines of a profile in the band, in chainage from the joint (or None):
    :func:`fst_ros.roughness.response.band_excitation`, the band logic of the roughness
    response (the Nyquist check included), and the chainages ``x`` (m) of wheelset 1
    checked to lie where the lines hold (:func:`~fst_ros.roughness.response.check_chainages`:
    a ValueError where a zero-outside record's answer would be wrapped)."""
    if profile is None:
        return None
    exc = rr.band_excitation(model, profile, track.L, speed, lambda_min=lambda_min,
                             lambda_max=lambda_max, f_max=f_max, periodic=periodic, pad=pad,
                             lead_in=lead_in, joint=joint)[0]
    rr.check_chainages(x, exc)
    return exc


def _check(speed, x):
    speed = float(speed)
    if not (math.isfinite(speed) and speed >= 0.0):
        raise ValueError(f'speed must be finite and >= 0 m/s, got {speed}')
    return speed, np.atleast_1d(np.asarray(x, dtype=float))


def slab_force_history(track, train, speed, x, *, slabs=(0,), joint=0.0, profile=None,
                       lambda_min=None, lambda_max=rr.DEFAULT_LAMBDA_MAX, f_max=None,
                       band=rr.DEFAULT_BAND, periodic=None, pad=rr.DEFAULT_PAD, lead_in=0.0,
                       S=None, settings=None, progress=None):
    """The force each slab puts on the invert as the vehicle passes, at one constant speed.

    Parameters
    ----------
    track : TrackParams
    train : TrainParams, VehicleParams or VehicleModel
    speed : float
        m/s (>= 0).
    x : array_like (n_x,)
        Chainages of wheelset 1, m.
    slabs : sequence of int
        Slab indices j: slab j spans chainage ``[joint + j L, joint + (j + 1) L)``.
    joint : float
        Chainage of a slab joint, m.
    profile : HarmonicComponents, RoughnessProfile or (x, r), optional
        Rail roughness (m, downward positive), as for
        :func:`fst_ros.roughness.response.roughness_response` (with ``lambda_min``,
        ``lambda_max``, ``f_max``, ``band``, ``periodic``, ``pad``, ``lead_in``; the same
        band logic and checks: a ``lambda_min`` below the profile's Nyquist wavelength, and
        for a record zero outside its span chainages ``x`` outside ``[start - lead_in,
        end + pad]``, are a ValueError); None: smooth rail.
    S : int, optional
        Harmonics of the smooth solution (default: chosen by its truncation estimate).
    settings : QuadratureSettings, optional
        Of the slab-force receptances (default rtol :data:`DEFAULT_RTOL`).
    progress : callable, optional
        Called as ``progress(done, total)`` positions after each quadrature pass.

    Returns
    -------
    SlabForceHistory
        Forces in N, downward on the invert (the static part sums to the wheel loads).
    """
    model = VehicleModel.from_params(train)
    speed, x = _check(speed, x)
    slabs = np.atleast_1d(np.asarray(slabs, dtype=int))
    settings = settings or QuadratureSettings(rtol=DEFAULT_RTOL)
    exc = _excitation(track, model, speed, profile, joint, lambda_min, lambda_max, f_max,
                      periodic, pad, x, lead_in)
    Fs, Fr, Ts, Tr, info = vehicle_sum(track, model, speed, x, float(joint),
                                       slab_kernel(track, slabs, settings, progress), exc=exc,
                                       band=band, S=S, settings=settings)
    return SlabForceHistory(speed=speed, L=track.L, joint=float(joint), slabs=slabs, x=x,
                            offsets=model.offsets.copy(), static_loads=model.static_loads.copy(),
                            smooth=Fs, roughness=Fr, invert_smooth=Ts, invert_roughness=Tr,
                            info=info)


def bearing_force_field(track, train, speed, x, points, *, joint=0.0, profile=None,
                        lambda_min=None, lambda_max=rr.DEFAULT_LAMBDA_MAX, f_max=None,
                        band=rr.DEFAULT_BAND, periodic=None, pad=rr.DEFAULT_PAD, lead_in=0.0,
                        S=None, settings=None):
    """The distributed force q = k2 y2 + c2 dy2/dt on the invert at fixed points, N/m.

    Parameters as :func:`slab_force_history`; ``points`` (n_p,) chainages on the invert (m).

    Returns
    -------
    smooth, roughness : ndarray (n_p, n_x)
        N/m downward on the invert at each point against wheelset 1's chainage x.
    """
    model = VehicleModel.from_params(train)
    speed, x = _check(speed, x)
    settings = settings or QuadratureSettings(rtol=DEFAULT_RTOL)
    exc = _excitation(track, model, speed, profile, joint, lambda_min, lambda_max, f_max,
                      periodic, pad, x, lead_in)
    pts = np.atleast_1d(np.asarray(points, dtype=float)) - float(joint)
    qs, qr = vehicle_sum(track, model, speed, x, float(joint),
                         density_kernel(track, pts, settings), exc=exc, band=band, S=S,
                         settings=settings)[:2]
    return qs, qr
