"""Online roughness force: precomputed per section and speed, interpolated at every update.

At constant speed the roughness-induced force and rail displacement of every wheelset are
functions of the chainage of wheelset 1 alone (:func:`fst_ros.roughness.response`). For a
section with a measured profile they are computed once, for every speed of a grid, along the
section (and the length of the train after it, while the last wheelsets are still on it), from
a :class:`~fst_ros.roughness.table.RoughnessTable` (one inverse FFT per speed), and stored as
float32 on a uniform chainage grid (:class:`SectionRoughness`). An update then only
interpolates: quintic Lagrange in chainage (six samples, :data:`SAMPLES_PER_WAVELENGTH` per
shortest wavelength) and cubic Lagrange in speed over the four nearest grid speeds, for every
wheelset at once, a few tens of microseconds.

**Error.** At constant speed the error against the offline answer is that of the table
(interpolation in v and mu at fixed frequency), of the speed grid (at fixed chainage the force
of a roughness line sweeps through the resonances as v changes) and of the chainage grid;
:meth:`SectionRoughness.check` measures it against direct solves at off-grid speeds and
docs/roughness.md states it. Under acceleration the steady response is that of the
instantaneous speed: like the smooth-rail prediction (:mod:`fst_ros.vehicle.online`), a lightly
damped mode (decay time tau) makes the true force that of a speed about ``|a| tau`` earlier, so
the quasi-steady error is estimated as ``|a| tau |dF/dv|`` with dF/dv from the speed grid at
the current chainage (:meth:`SectionRoughness.evaluate`). For roughness tau is that of the
modes the band excites (:mod:`fst_ros.roughness.quasi_steady`: the slab on its bearings, 0.14 s
on the reference track), not the vehicle's slowest mode, which lies below the band.

Memory: ``4 n_v n_w N`` bytes per quantity (force and rail), N = (section + train length) /
dx; e.g. 700 m at 1.25 cm, 33 speeds, the car: 2 x 30 MB.
Units: N, m, m/s; force compressive positive; displacements downward positive.
"""
from __future__ import annotations

import hashlib
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.fft import next_fast_len

from fst_ros.blas import one_blas_thread
from fst_ros.roughness import response as rr
from fst_ros.roughness.profile import RoughnessProfile
from fst_ros.vehicle.grid import TableError, code_version, read_table_file, write_table_file
from fst_ros.vehicle.train import VehicleModel

SAMPLES_PER_WAVELENGTH = 6          #: chainage samples per shortest wavelength kept
#: grid speed ratio: at fixed chainage the force of a roughness line sweeps through the
#: resonances as v changes; measured max error / rms force at 23-86 km/h: 1.3-4e-3 at 1.01,
#: 4-7e-3 at 1.015, 1.0-1.3e-2 at 1.02, 3-4.5e-2 at 1.03
SPEED_RATIO = 1.015
LOW_SPEED_KMH = 5.0                 #: lowest grid speed; below it the force scales as v^2
STORE_DTYPE = np.float16            #: storage of the series (scaled per speed to +-1e4)
STORE_RANGE = 1.0e4
SECTION_FORMAT = 1
LEAD_IN = 2.0                       #: longest wavelengths computed ahead of the record
TAIL = 30.0                          #: m of smooth rail after the train has left, computed


def section_speeds(max_speed, ratio=SPEED_RATIO, low=LOW_SPEED_KMH / 3.6):
    """The section speed grid (m/s): ``low`` growing by ``ratio`` up to max_speed."""
    n = int(math.ceil(math.log(max_speed / low) / math.log(ratio)))
    v = low * ratio ** np.arange(n + 1)
    v[-1] = max_speed
    return v


def _w6_uniform(t):
    """Quintic Lagrange weights of the nodes -2..3 at t in [0, 1] (floats): for a sinusoid
    with 6 samples per wavelength the error is at most 5.4e-3 of its amplitude."""
    d = [t + 2.0, t + 1.0, t, t - 1.0, t - 2.0, t - 3.0]
    den = (-120.0, 24.0, -12.0, 12.0, -24.0, 120.0)
    out = []
    for i in range(6):
        p = 1.0
        for j in range(6):
            if j != i:
                p *= d[j]
        out.append(p / den[i])
    return out


def _w4(t, n):
    """Cubic Lagrange weights and their derivatives in t of the nodes n[0..3] (floats)."""
    w, dw = [], []
    for i in range(4):
        num, den, der = 1.0, 1.0, 0.0
        others = [n[j] for j in range(4) if j != i]
        for j, x in enumerate(others):
            den *= n[i] - x
            num *= t - x
            p = 1.0
            for m, y in enumerate(others):
                if m != j:
                    p *= t - y
            der += p
        w.append(num / den)
        dw.append(der / den)
    return np.array(w), np.array(dw)


@dataclass
class SectionRoughness:
    """The roughness force and rail displacement of every wheelset along one section.

    Speed i holds samples at chainages ``x0 + dx[i] j`` of wheelset 1 (its own spacing:
    :data:`SAMPLES_PER_WAVELENGTH` per shortest wavelength kept at that speed).
    """

    name: str
    joint: float                     #: chainage of a slab joint of the section, m
    span: tuple                      #: (start, end) of the profile, m
    x0: float                        #: chainage of wheelset 1 at sample 0, m
    x_end: float                     #: chainage of wheelset 1 at the end of the stretch, m
    speeds: np.ndarray               #: (n_v,) m/s, from 0, increasing
    dx: np.ndarray                   #: (n_v,) sample spacing, m
    force: list                      #: n_v arrays (n_w, N_i) float16, scaled by force_scale
    rail: list                       #: n_v arrays (n_w, N_i) float16, scaled by rail_scale
    force_scale: np.ndarray          #: (n_v,) N per stored unit
    rail_scale: np.ndarray           #: (n_v,) m per stored unit
    rms: np.ndarray                  #: (n_v, n_w) rms roughness force over the span, N
    meta: dict = field(default_factory=dict)

    @property
    def nbytes(self):
        """Memory of the stored series, bytes."""
        return sum(f.nbytes + r.nbytes for f, r in zip(self.force, self.rail))

    def covers(self, x1):
        """True when wheelset 1 at x1 (m) is inside the precomputed stretch."""
        return self.x0 <= x1 <= self.x_end

    def _at(self, i, x1):
        u = (x1 - self.x0) / self.dx[i]
        j = min(max(int(u), 2), self.force[i].shape[-1] - 4)
        w = np.array(_w6_uniform(u - j))
        return (self.force[i][:, j - 2:j + 4] @ w * self.force_scale[i],
                self.rail[i][:, j - 2:j + 4] @ w * self.rail_scale[i])

    def evaluate(self, x1, speed):
        """Roughness part at wheelset 1's chainage x1 (m) and speed (m/s, >= 0).

        Returns (force (n_w,) N, rail (n_w,) m, dF/dv (n_w,) N s/m), or None outside the
        stretch or above the speed grid. Below the lowest grid speed the series of that speed
        is scaled by (v / v_low)^2 (the roughness force of a slow train is that of the
        wheelset's inertia, ~ omega^2; dF/dv follows).
        """
        if not self.covers(x1) or not (0.0 <= speed <= self.speeds[-1]):
            return None
        v = self.speeds
        if speed < v[0]:
            F, Y = self._at(0, x1)
            g = (speed / v[0]) ** 2
            return F * g, Y * g, F * (2.0 * speed / v[0] ** 2)
        j = min(max(int(np.searchsorted(v, speed)) - 2, 0), v.size - 4)
        wv, dwv = _w4(speed, v[j:j + 4])
        vals = [self._at(j + a, x1) for a in range(4)]
        F = np.stack([a[0] for a in vals])                               # (4, n_w)
        Y = np.stack([a[1] for a in vals])
        return wv @ F, wv @ Y, dwv @ F


# many small dense solves: a multi-threaded BLAS only oversubscribes shared cores (measured:
# the car's section 78 s with the default threads, 3.3 s with one, 2 cores shared with another
# job; :mod:`fst_ros.blas`)
@one_blas_thread
def build_section(track, train, profile, table, *, name='section', joint=0.0, speeds=None,
                  lambda_max=rr.DEFAULT_LAMBDA_MAX, progress=None):
    """Precompute a :class:`SectionRoughness` from a sampled profile and a roughness table.

    Parameters
    ----------
    track : TrackParams
    train : TrainParams, VehicleParams or VehicleModel
    profile : RoughnessProfile
        The section's rail profile (chainage in m; zero outside its span).
    table : RoughnessTable
        Built for this track and the vehicle's wheelset offsets.
    joint : float
        Chainage of a slab joint of the section, m.
    speeds : array_like, optional
        Speed grid, m/s, > 0 (default :func:`section_speeds` up to the table's top speed).
    progress : callable, optional
        Called with (done, total) speeds.
    """
    t0 = time.perf_counter()
    model = VehicleModel.from_params(train)
    rr.check_table(table, track, model)
    L = track.L
    speeds = section_speeds(table.speeds[-1]) if speeds is None else np.asarray(speeds, float)
    if speeds.size < 4 or speeds[0] <= 0.0 or np.any(np.diff(speeds) <= 0):
        raise ValueError('section speeds must be > 0, increase and number at least 4')
    lam_min = max(table.lambda_min, profile.nyquist_wavelength)
    pad = model.length + TAIL + rr.DEFAULT_PAD
    exc0, span = rr.excitation_from_samples(model, profile, L, pad=pad)
    period = exc0.period
    # the band-limited (brick-wall) record rings ahead of its first sample over a few
    # lambda_max: the stretch starts LEAD_IN wavelengths earlier so entering it is smooth
    x0 = span[0] - LEAD_IN * float(lambda_max)
    x_end = span[1] + model.length + TAIL
    n_w = model.n_wheelsets
    forces, rails, dxs, f_scale, y_scale = [], [], [], [], []
    rms = np.zeros((speeds.size, n_w))
    for iv, v in enumerate(speeds):
        k_top = 2.0 * math.pi / lam_min
        if table.f_max is not None and v > 0.0:
            k_top = min(k_top, 2.0 * math.pi * table.f_max / v)
        k_top += 2.0 * math.pi * (table.band + 1) / L
        n = next_fast_len(int(math.ceil(period * k_top * SAMPLES_PER_WAVELENGTH
                                        / (2.0 * math.pi))))
        dx = period / n
        count = int(math.ceil((x_end - x0) / dx)) + 4
        exc = rr.select_band(exc0, v, lam_min, lambda_max, table.f_max)
        exc.R = exc.R * np.exp(1j * exc.k * float(joint))[:, None]
        F, Y, _, _ = rr.solve_lines(track, model, v, exc, band=table.band,
                                    receptance=rr.table_receptance(table, v))
        _, fv = rr.line_series_uniform(exc.k, F, L, period, x0, n, joint)
        _, yv = rr.line_series_uniform(exc.k, Y, L, period, x0, n, joint)
        fv, yv = fv[:, :count], yv[:, :count]
        sel = slice(int((span[0] - x0) / dx), int((span[1] - x0) / dx))
        seg = fv[:, sel]
        rms[iv] = np.sqrt(np.mean((seg - seg.mean(axis=1, keepdims=True)) ** 2, axis=1))
        for series, out, scales in ((fv, forces, f_scale), (yv, rails, y_scale)):
            sc = float(np.abs(series).max()) / STORE_RANGE or 1.0
            out.append((series / sc).astype(STORE_DTYPE))
            scales.append(sc)
        dxs.append(dx)
        if progress:
            progress(iv + 1, speeds.size)
    digest = hashlib.sha256(np.ascontiguousarray(profile.r).tobytes()).hexdigest()
    meta = dict(build_seconds=time.perf_counter() - t0, profile_sha256=digest,
                lambda_min=lam_min, lambda_max=float(lambda_max), f_max=table.f_max,
                band=table.band, table_key=table.meta.get('table_key'), period=period)
    return SectionRoughness(name=name, joint=float(joint), span=span, x0=x0, x_end=x_end,
                            speeds=speeds, dx=np.array(dxs), force=forces, rail=rails,
                            force_scale=np.array(f_scale), rail_scale=np.array(y_scale),
                            rms=rms, meta=meta)


def mirrored_profile(profile):
    """The profile seen by a train moving towards decreasing chainage, in the mirrored
    chainage x' = -x (a train moving in +x' over it): reversed samples, x0' = -(x_last)."""
    x_last = profile.x0 + profile.dx * (profile.r.size - 1)
    return RoughnessProfile(x0=-x_last, dx=profile.dx, r=np.ascontiguousarray(profile.r[::-1]),
                            name=profile.name)


@dataclass
class RoughnessPart:
    """The roughness part of one update, every wheelset (numbered as the vehicle's)."""

    force: np.ndarray             #: (n_w,) N (compressive), 0 where not on a rough stretch
    rail: np.ndarray              #: (n_w,) m (downward)
    on: np.ndarray                #: (n_w,) bool: wheelset on a precomputed stretch
    section: str                  #: name of the section ('' none)
    quasi_steady_error: float     #: estimated |a| tau max|dF/dv|, N
    below_grid: bool              #: speed below the lowest grid speed (v^2 scaling)


class RoughnessMap:
    """Precomputed sections for both directions of travel, looked up per update.

    ``sections`` maps a name to (forward, backward): the :class:`SectionRoughness` of travel
    towards increasing chainage and that of the mirrored problem (or None). ``perm`` is the
    vehicle's :meth:`~fst_ros.vehicle.train.VehicleModel.reversed_order`, ``offsets`` its
    wheelset offsets (m), ``tau`` (s) the decay time of the quasi-steady error: a float, or a
    function of the speed such as :class:`fst_ros.roughness.quasi_steady.RoughnessDecayTime`
    (the longest decay time of the modes the roughness band excites at that speed; measured
    against the FE under braking at 1 m/s^2: actual / estimated error 0.84-1.02 with it,
    0.17-0.21 with the vehicle's slowest mode, tests/timedomain/test_fe_roughness_braking.py).
    """

    def __init__(self, sections, offsets, perm, tau):
        self.sections = dict(sections)
        self.offsets = np.asarray(offsets, dtype=float)
        self.perm = np.asarray(perm)
        self.tau = tau if callable(tau) else float(tau)

    @property
    def nbytes(self):
        """Memory of all stored series, bytes."""
        return sum(s.nbytes for pair in self.sections.values() for s in pair if s is not None)

    def evaluate(self, x1, speed, accel=0.0):
        """:class:`RoughnessPart` for wheelset 1 at chainage x1 (m), signed speed (m/s) and
        filtered acceleration d|v|/dt (m/s^2); None when no section covers the vehicle."""
        n = self.offsets.size
        for name, (fwd, bwd) in self.sections.items():
            if speed >= 0.0:
                sec, x_lead, perm = fwd, x1, None
            else:
                # mirrored problem: x' = -x, its wheelset 1 is this vehicle's last one
                sec, x_lead, perm = bwd, -(x1 + self.offsets[-1]), self.perm
            if sec is None or not sec.covers(x_lead):
                continue
            res = sec.evaluate(x_lead, abs(speed))
            if res is None:
                return None
            F, Y, dF = res
            if perm is not None:
                back = np.empty(n, dtype=int)
                back[perm] = np.arange(n)
                F, Y, dF = F[back], Y[back], dF[back]
            tau = self.tau(abs(speed)) if callable(self.tau) else self.tau
            qs = abs(accel) * tau * float(np.abs(dF).max())
            return RoughnessPart(force=F, rail=Y, on=np.ones(n, dtype=bool), section=name,
                                 quasi_steady_error=qs, below_grid=abs(speed) < sec.speeds[0])
        return None


def section_key(track, train, table, profile, joint, speeds, lambda_max):
    """SHA-256 (hex) of a section request: everything its forces depend on.

    The track and the vehicle's digest (masses, suspension, kH and offsets: the table key
    covers only the track and the offsets), the table's key, the profile samples, the joint,
    the speed grid (m/s), ``lambda_max`` (m), the section format and the code
    (:func:`fst_ros.vehicle.grid.code_version`: a physics fix gives new keys).
    """
    h = hashlib.sha256()
    vehicle = VehicleModel.from_params(train).digest()
    h.update(json.dumps(dict(track=track.digest(), vehicle=vehicle,
                             table=table.meta.get('table_key'), x0=profile.x0, dx=profile.dx,
                             joint=float(joint), speeds=[round(float(v), 9) for v in speeds],
                             lambda_max=float(lambda_max), code=code_version(),
                             format=SECTION_FORMAT), sort_keys=True).encode())
    h.update(np.ascontiguousarray(profile.r, dtype=float).tobytes())
    return h.hexdigest()


def save_section(sec, path):
    """Write a :class:`SectionRoughness` (.npz with a JSON header), atomically."""
    header = dict(kind='roughness_section', format=SECTION_FORMAT, name=sec.name,
                  joint=sec.joint, span=list(sec.span), x0=sec.x0, x_end=sec.x_end,
                  meta=sec.meta)
    arrays = dict(speeds=sec.speeds, dx=sec.dx, force_scale=sec.force_scale,
                  rail_scale=sec.rail_scale, rms=sec.rms)
    for i, (f, r) in enumerate(zip(sec.force, sec.rail)):
        arrays[f'force_{i}'] = f
        arrays[f'rail_{i}'] = r
    return write_table_file(path, header, **arrays)


def load_section(path):
    """Read a :class:`SectionRoughness` (TableError if unreadable or of another kind)."""
    arrays, h = read_table_file(path, ['speeds', 'dx', 'force_scale', 'rail_scale', 'rms'])
    if h.get('kind') != 'roughness_section' or h.get('format') != SECTION_FORMAT:
        raise TableError(f'{path}: not a roughness section of format {SECTION_FORMAT}')
    n = arrays['speeds'].size
    try:
        force = [arrays[f'force_{i}'] for i in range(n)]
        rail = [arrays[f'rail_{i}'] for i in range(n)]
    except KeyError as exc:
        raise TableError(f'{path}: missing {exc}') from None
    return SectionRoughness(name=h['name'], joint=h['joint'], span=tuple(h['span']),
                            x0=h['x0'], x_end=h['x_end'], speeds=arrays['speeds'],
                            dx=arrays['dx'], force=force, rail=rail,
                            force_scale=arrays['force_scale'], rail_scale=arrays['rail_scale'],
                            rms=arrays['rms'], meta=h['meta'])


def get_or_build_section(track, train, profile, table, *, name, joint, cache, speeds=None,
                         lambda_max=rr.DEFAULT_LAMBDA_MAX, progress=None, log=print):
    """Load the cached section for this request from directory ``cache`` or build and save it;
    returns the :class:`SectionRoughness`."""
    speeds = section_speeds(table.speeds[-1]) if speeds is None else np.asarray(speeds, float)
    key = section_key(track, train, table, profile, joint, speeds, lambda_max)
    path = Path(cache) / f'r_{key[:20]}.npz'
    if path.is_file():
        try:
            sec = load_section(path)
            if sec.meta.get('section_key') == key:
                log(f'loaded roughness section {name!r} from {path}')
                sec.name = name
                return sec
        except TableError as exc:
            log(f'rebuilding {path}: {exc}')
    sec = build_section(track, train, profile, table, name=name, joint=joint, speeds=speeds,
                        lambda_max=lambda_max, progress=progress)
    sec.meta['section_key'] = key
    save_section(sec, path)
    log(f'built roughness section {name!r} in {sec.meta["build_seconds"]:.1f} s '
        f'({sec.nbytes / 1e6:.1f} MB) into {path}')
    return sec
