"""Precomputed harmonic tables: H(v) on a speed grid, with parameters, hashes and error records.

A table holds the rail receptance matrices H(v) (m/N) under the moving wheel for |p|, |n| <= S
on a strictly increasing speed grid (m/s) starting at 0, together with everything needed to
trust it: the track and vehicle parameters and their digests, S and how it was chosen, the
quadrature error of every H, the estimated truncation error of the contact force at every
speed, and the measured error of interpolating H between grid speeds (against direct solves at
off-grid speeds). Files are ``.npz`` (numpy zip, CRC-checked members, no pickles); loading
refuses another format version, a digest mismatch with the expected parameters, a
non-monotonic speed grid, or a truncated/corrupt file, with a clear :class:`TableError`.

**Provenance and the cache.** A table records in its ``meta`` the fst_ros version that built it
(``fst_ros_version``), every field of the :class:`QuadratureSettings` of its receptances
(``quadrature``), its interpolation checks (``check_every``) and the cache key of the request
(``table_key``). The cache key (:func:`table_key`, the name of the file under
:func:`cache_dir`) covers all of these, the parameters, the grid, S (or 'auto' and the
tolerance) and the file format, so a new fst_ros version or other quadrature settings never
reuse a cached table: :func:`fst_ros.vehicle.precompute.get_or_build` builds a new one, and
rebuilds a cached file whose recorded key is not the requested one. A table file named by the
user is loaded as it is: a version other than the running one is not refused, only reported
(:meth:`HarmonicTable.describe`), since the file is the user's to keep or rebuild.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import time
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import fst_ros
from fst_ros.track.params import TrackParams
from fst_ros.track.periodic_fourier import QuadratureSettings, harmonic_receptance
from fst_ros.track.sweep import receptance_sweep
from fst_ros.vehicle.coupling import solve_periodic, truncation_errors
from fst_ros.vehicle.params import VehicleParams

FORMAT_VERSION = 1
DEFAULT_CHECK_EVERY = 4      #: default spacing (in grid intervals) of the interpolation checks


def running_version():
    """Version of the running fst_ros (``fst_ros.__version__``)."""
    return fst_ros.__version__


class TableError(ValueError):
    """A harmonic table file is missing, corrupt, or does not match the expected parameters."""


def speed_grid(max_speed, step):
    """Speeds 0, step, ..., >= max_speed (m/s) as a float array (the last point covers max)."""
    if not (math.isfinite(max_speed) and max_speed > 0 and math.isfinite(step) and step > 0):
        raise ValueError(f'max speed and step must be positive and finite, got {max_speed}, '
                         f'{step}')
    n = int(math.ceil(max_speed / step - 1e-9))
    return np.arange(n + 1, dtype=float) * step


def hermite_tangents(speeds, H):
    """dH/dv (m/N per m/s) at the grid speeds by three-point finite differences (non-uniform)."""
    v = speeds
    T = np.empty_like(H)
    if v.size == 1:
        T[:] = 0.0
        return T
    d = np.diff(H, axis=0) / np.diff(v)[:, None, None]
    T[0], T[-1] = d[0], d[-1]
    if v.size > 2:
        h0 = np.diff(v)[:-1, None, None]
        h1 = np.diff(v)[1:, None, None]
        T[1:-1] = (h1 * d[:-1] + h0 * d[1:]) / (h0 + h1)
    return T


@dataclass
class HarmonicTable:
    """H(v) on a speed grid plus parameters and error records (see the module docstring)."""

    speeds: np.ndarray                 #: grid speeds, m/s, strictly increasing, speeds[0] = 0
    H: np.ndarray                      #: (n_speeds, 2S+1, 2S+1) complex, m/N
    track: TrackParams
    vehicle: VehicleParams
    quadrature_errors: np.ndarray      #: relative quadrature error estimate of each H
    truncation_errors: np.ndarray      #: estimated force truncation error / W at each speed
    interpolation_error: float         #: max measured |dF| / W of interpolated H (off-grid)
    interpolation_displacement_error: float   #: max |dy| / max|y| of the same checks
    interpolation_checks: np.ndarray   #: off-grid speeds (m/s) where it was measured
    meta: dict = field(default_factory=dict)
    tangents: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        self.speeds = np.asarray(self.speeds, dtype=float)
        self.H = np.asarray(self.H, dtype=complex)
        _check_grid(self.speeds)
        if self.H.ndim != 3 or self.H.shape[0] != self.speeds.size or \
                self.H.shape[1] != self.H.shape[2] or self.H.shape[1] % 2 != 1:
            raise TableError(f'H has shape {self.H.shape}, expected ({self.speeds.size}, 2S+1, '
                             f'2S+1)')
        if not np.isfinite(self.H).all():
            raise TableError('H contains NaN or inf')
        self.tangents = hermite_tangents(self.speeds, self.H)

    # -- identity ---------------------------------------------------------------------------
    @property
    def S(self):
        """Highest harmonic index of the table."""
        return (self.H.shape[1] - 1) // 2

    @property
    def fst_ros_version(self):
        """fst_ros version that built the table (None if not recorded)."""
        return self.meta.get('fst_ros_version')

    @property
    def max_speed(self):
        """Highest grid speed (m/s)."""
        return float(self.speeds[-1])

    def digest(self):
        """SHA-256 identifying this table: parameters, grid, S and the H data (cached)."""
        cached = self.__dict__.get('_digest')
        if cached is not None:
            return cached
        h = hashlib.sha256()
        h.update(self.track.digest().encode())
        h.update(self.vehicle.digest().encode())
        h.update(np.ascontiguousarray(self.speeds).tobytes())
        h.update(np.ascontiguousarray(self.H).tobytes())
        self.__dict__['_digest'] = h.hexdigest()
        return self.__dict__['_digest']

    def describe(self):
        """One-line human description: grid, S, digest prefix, stated errors, and the fst_ros
        version that built it when that is not the running one."""
        text = (f'H table {self.digest()[:12]}: {self.speeds.size} speeds 0-'
                f'{self.max_speed * 3.6:.1f} km/h, S={self.S}, truncation <= '
                f'{self.truncation_errors.max():.1e} W, interpolation <= '
                f'{self.interpolation_error:.1e} W')
        if self.fst_ros_version is not None and self.fst_ros_version != running_version():
            text += (f' (built by fst_ros {self.fst_ros_version}, running '
                     f'{running_version()})')
        return text

    # -- interpolation ----------------------------------------------------------------------
    def bracket(self, speed):
        """(i, u, h): grid interval i, position u in [0, 1] in it, its width h (m/s)."""
        v = min(max(float(speed), 0.0), self.max_speed)
        if self.speeds.size == 1:
            return 0, 0.0, 0.0
        i = int(np.searchsorted(self.speeds, v, side='right') - 1)
        i = min(max(i, 0), self.speeds.size - 2)
        h = self.speeds[i + 1] - self.speeds[i]
        return i, (v - self.speeds[i]) / h, h

    def hermite_weights(self, speed):
        """Indices and weights: H(v) = sum_k w_k B_k with B = (H_i, T_i, H_i+1, T_i+1)."""
        i, u, h = self.bracket(speed)
        if self.speeds.size == 1:
            return i, np.array([1.0, 0.0, 0.0, 0.0])
        u2, u3 = u * u, u * u * u
        return i, np.array([2 * u3 - 3 * u2 + 1, (u3 - 2 * u2 + u) * h, -2 * u3 + 3 * u2,
                            (u3 - u2) * h])

    def receptance(self, speed):
        """H(v) (m/N) by cubic Hermite interpolation in speed (clamped to the grid)."""
        i, w = self.hermite_weights(speed)
        if self.speeds.size == 1:
            return self.H[0].copy()
        return (w[0] * self.H[i] + w[1] * self.tangents[i] + w[2] * self.H[i + 1] +
                w[3] * self.tangents[i + 1])

    # -- checks -----------------------------------------------------------------------------
    def verify(self, track=None, vehicle=None):
        """Raise TableError unless the table was built for these parameters (None: skip)."""
        for name, want, have in (('track', track, self.track), ('vehicle', vehicle,
                                                                  self.vehicle)):
            if want is not None and want.digest() != have.digest():
                diff = {k: (v, have.to_dict()[k]) for k, v in want.to_dict().items()
                        if have.to_dict()[k] != v}
                raise TableError(f'table was built for other {name} parameters: '
                                 f'{{name: (expected, in table)}} = {diff}; rebuild it with '
                                 f'fst-precompute')

    # -- files ------------------------------------------------------------------------------
    def save(self, path):
        """Write the table to ``path`` (.npz); returns the path."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        header = dict(format_version=FORMAT_VERSION,
                      fst_ros_version=self.fst_ros_version or running_version(),
                      track=self.track.to_dict(), vehicle=self.vehicle.to_dict(),
                      track_digest=self.track.digest(), vehicle_digest=self.vehicle.digest(),
                      S=self.S, interpolation_error=self.interpolation_error,
                      interpolation_displacement_error=self.interpolation_displacement_error,
                      h_sha256=hashlib.sha256(np.ascontiguousarray(self.H).tobytes())
                      .hexdigest(), meta=self.meta)
        tmp = path.with_name(path.name + '.partial')
        with open(tmp, 'wb') as fh:
            np.savez(fh, header=np.array(json.dumps(header, sort_keys=True)),
                     speeds=self.speeds, H=self.H, quadrature_errors=self.quadrature_errors,
                     truncation_errors=self.truncation_errors,
                     interpolation_checks=self.interpolation_checks)
        tmp.replace(path)           # atomic: a crash never leaves a half-written table
        return path

    @classmethod
    def load(cls, path, *, track=None, vehicle=None):
        """Read and validate a table file; optionally verify it against parameters."""
        path = Path(path)
        if not path.is_file():
            raise TableError(f'{path}: no such table file')
        try:
            with np.load(path, allow_pickle=False) as z:
                arrays = {k: z[k] for k in z.files}
        except (zipfile.BadZipFile, ValueError, OSError, EOFError, KeyError) as exc:
            raise TableError(f'{path}: not a readable table (truncated or corrupt?): '
                             f'{exc}') from None
        missing = {'header', 'speeds', 'H', 'quadrature_errors', 'truncation_errors',
                   'interpolation_checks'} - set(arrays)
        if missing:
            raise TableError(f'{path}: missing arrays {sorted(missing)}')
        try:
            header = json.loads(str(arrays['header']))
        except json.JSONDecodeError as exc:
            raise TableError(f'{path}: corrupt header: {exc}') from None
        if header.get('format_version') != FORMAT_VERSION:
            raise TableError(f'{path}: format version {header.get("format_version")}, this '
                             f'fst_ros reads version {FORMAT_VERSION}; rebuild the table')
        if hashlib.sha256(np.ascontiguousarray(arrays['H']).tobytes()).hexdigest() != \
                header.get('h_sha256'):
            raise TableError(f'{path}: H data does not match its checksum (corrupt file)')
        try:
            tr = TrackParams.from_dict(header['track'], source=f'{path} header')
            ve = VehicleParams.from_dict(header['vehicle'], source=f'{path} header')
        except (KeyError, ValueError) as exc:
            raise TableError(f'{path}: bad parameters in header: {exc}') from None
        if tr.digest() != header.get('track_digest') or \
                ve.digest() != header.get('vehicle_digest'):
            raise TableError(f'{path}: parameter digests do not match the stored parameters')
        try:
            table = cls(speeds=arrays['speeds'], H=arrays['H'], track=tr, vehicle=ve,
                        quadrature_errors=arrays['quadrature_errors'],
                        truncation_errors=arrays['truncation_errors'],
                        interpolation_error=float(header['interpolation_error']),
                        interpolation_displacement_error=float(
                            header['interpolation_displacement_error']),
                        interpolation_checks=arrays['interpolation_checks'],
                        meta=header.get('meta', {}))
        except TableError as exc:
            raise TableError(f'{path}: {exc}') from None
        if header.get('fst_ros_version') is not None:
            table.meta['fst_ros_version'] = header['fst_ros_version']
        table.verify(track, vehicle)
        return table


def _check_grid(speeds):
    if speeds.ndim != 1 or speeds.size < 1:
        raise TableError('the speed grid must be a non-empty 1-D array')
    if not np.isfinite(speeds).all():
        raise TableError('the speed grid contains NaN or inf')
    if speeds[0] != 0.0:
        raise TableError(f'the speed grid must start at 0 m/s (a stopped train), starts at '
                         f'{speeds[0]}')
    if speeds.size > 1 and not np.all(np.diff(speeds) > 0):
        bad = int(np.flatnonzero(np.diff(speeds) <= 0)[0])
        raise TableError(f'the speed grid is not strictly increasing at index {bad + 1} '
                         f'({speeds[bad]} -> {speeds[bad + 1]} m/s)')


# ---------------------------------------------------------------------------------------------
# building


def _delta_S(S):
    """Harmonics dropped for the conservative per-speed truncation estimate of an S table."""
    return max(1, S // 4)


def choose_S(track, vehicle, speeds, tol, *, S_pilot=48, n_pilot=8, settings=None,
             workers=None):
    """Smallest S meeting ``tol`` (force truncation error / W) with the table's own estimate.

    At pilot speeds spanning the grid (always including its maximum) the coupling is solved
    with every S < S_pilot and compared with the S_pilot solution (measured errors). The
    chosen S is the smallest whose *conservative* per-speed estimate, the error of the
    S - dS solution (see :func:`_truncation_estimates`), is within tol, so the estimates the
    table reports are within tol too. Returns (S, report dict with the measured errors).
    """
    v = np.asarray(speeds, dtype=float)
    pilots = np.linspace(v[-1] / n_pilot, v[-1], n_pilot)
    pilots = pilots[pilots > 0]
    cands = list(range(1, S_pilot))
    if pilots.size == 0:
        return 2, dict(pilot_speeds=[], candidates=[], errors=[])
    H, *_ = receptance_sweep(track, pilots, S_pilot, settings=settings, workers=workers)
    errs = np.array([truncation_errors(vehicle, H[k, 0], v_k, track.L, cands)
                     for k, v_k in enumerate(pilots)])          # (n_pilot, n_cands)
    worst = errs.max(axis=0)
    S = S_pilot
    for cand in range(2, S_pilot):
        if worst[cand - _delta_S(cand) - 1] <= tol:
            S = cand
            break
    return S, dict(pilot_speeds=pilots.tolist(), S_pilot=S_pilot, tolerance=tol,
                   measured_error_at_S=float(worst[S - 1]) if S < S_pilot else 0.0,
                   errors_by_S={int(c): float(e) for c, e in zip(cands, worst)})


def _truncation_estimates(vehicle, H, speeds, L):
    """Per speed: max |F_S - F_(S-dS)| / W, a conservative estimate of the error of F_S."""
    S = (H.shape[-1] - 1) // 2
    dS = _delta_S(S)
    out = []
    for k, v in enumerate(speeds):
        if S - dS < 1:
            out.append(0.0)
            continue
        out.append(float(truncation_errors(vehicle, H[k], v, L, [S - dS])[0]))
    return np.array(out)


def interpolation_check(table, check_speeds, H_direct):
    """Max |dF|/W and |dy|/max|y| of online (interpolated H) vs direct solves at given speeds."""
    ferr, yerr = 0.0, 0.0
    for v, Hd in zip(check_speeds, H_direct):
        direct = solve_periodic(table.vehicle, Hd, v, table.track.L)
        interp = solve_periodic(table.vehicle, table.receptance(v), v, table.track.L)
        s = direct.phase_grid()
        ferr = max(ferr, float(np.abs(interp.contact_force(s) - direct.contact_force(s)).max()
                               / direct.weight))
        y = direct.rail_displacement(s)
        yerr = max(yerr, float(np.abs(interp.rail_displacement(s) - y).max() / np.abs(y).max()))
    return ferr, yerr


def build_table(track, vehicle, speeds, *, S='auto', tol=1e-4,
                check_every=DEFAULT_CHECK_EVERY, settings=None, workers=None, progress=None):
    """Compute a :class:`HarmonicTable` on the speed grid ``speeds`` (m/s, from 0).

    ``S='auto'`` picks the smallest S meeting ``tol`` (force truncation error / W) by
    :func:`choose_S`. Every ``check_every``-th grid interval is checked at its midpoint by a
    direct solve: the worst error is the table's stated interpolation error. ``progress`` is
    called as progress(done, total) over all receptance computations.
    """
    t0 = time.time()
    speeds = np.asarray(speeds, dtype=float)
    _check_grid(speeds)
    settings = settings or QuadratureSettings()
    key = table_key(track, vehicle, speeds, S, tol, settings=settings, check_every=check_every)
    auto = S == 'auto'
    if auto:
        S, s_report = choose_S(track, vehicle, speeds, tol, settings=settings, workers=workers)
    else:
        S, s_report = int(S), dict(chosen='fixed')
    mids = 0.5 * (speeds[:-1] + speeds[1:])[::max(1, int(check_every))] if speeds.size > 1 \
        else np.array([])
    allv = np.concatenate([speeds, mids])
    for attempt in range(4):
        def tick(done, total=allv.size, offset=attempt * allv.size):
            if progress:
                progress(offset + done, (attempt + 1) * allv.size)

        H, qerr, _, conv = receptance_sweep(track, allv, S, settings=settings,
                                            workers=workers, progress=tick)
        if not conv.all():
            bad = allv[~conv] * 3.6
            raise RuntimeError(f'receptance quadrature did not converge at {bad} km/h')
        Hg, Hm = H[:speeds.size, 0], H[speeds.size:, 0]
        trunc = _truncation_estimates(vehicle, Hg, speeds, track.L)
        if not auto or trunc.max() <= tol:
            break
        # pilot speeds missed a harder one: more harmonics, and record why
        s_report.setdefault('raised', []).append(dict(S=S, worst=float(trunc.max()),
                                                      at_kmh=float(speeds[trunc.argmax()]
                                                                   * 3.6)))
        S = S + max(2, S // 4)
    meta = dict(created_unix=time.time(), build_seconds=None, tol=tol, s_selection=s_report,
                fst_ros_version=running_version(), quadrature=dataclasses.asdict(settings),
                check_every=int(check_every), table_key=key)
    table = HarmonicTable(speeds=speeds, H=Hg, track=track, vehicle=vehicle,
                          quadrature_errors=qerr[:speeds.size], truncation_errors=trunc,
                          interpolation_error=0.0, interpolation_displacement_error=0.0,
                          interpolation_checks=mids, meta=meta)
    if mids.size:
        table.interpolation_error, table.interpolation_displacement_error = \
            interpolation_check(table, mids, Hm)
    table.meta['build_seconds'] = time.time() - t0
    return table


def table_key(track, vehicle, speeds, S='auto', tol=1e-4, *, settings=None,
              check_every=DEFAULT_CHECK_EVERY):
    """Cache key (SHA-256 hex) of a table request: everything that changes the table's content.

    That is the track and vehicle parameters, the speed grid (m/s), S (or 'auto' and the
    force tolerance ``tol``, a fraction of (M1+M2) g), every field of the quadrature
    ``settings`` (default :class:`QuadratureSettings`), the interpolation checks
    ``check_every``, the file format and the running fst_ros version.
    """
    settings = settings or QuadratureSettings()
    request = dict(format_version=FORMAT_VERSION, fst_ros_version=running_version(),
                   track=track.digest(), vehicle=vehicle.digest(), S=str(S), tol=repr(tol),
                   quadrature={k: repr(v) for k, v in dataclasses.asdict(settings).items()},
                   check_every=int(check_every))
    h = hashlib.sha256(json.dumps(request, sort_keys=True).encode())
    h.update(np.ascontiguousarray(np.asarray(speeds, dtype=float)).tobytes())
    return h.hexdigest()


def cache_dir():
    """Directory of cached tables: $FST_ROS_CACHE or ~/.cache/fst_ros/tables."""
    import os
    base = os.environ.get('FST_ROS_CACHE')
    return Path(base) if base else Path.home() / '.cache' / 'fst_ros' / 'tables'


def cached_table_path(track, vehicle, speeds, S='auto', tol=1e-4, *, settings=None,
                      check_every=DEFAULT_CHECK_EVERY):
    """Path where the table for this request is cached (it may not exist yet).

    The name is a prefix of :func:`table_key` (same arguments).
    """
    key = table_key(track, vehicle, speeds, S, tol, settings=settings, check_every=check_every)
    return cache_dir() / f'h_{key[:20]}.npz'


def direct_receptance(table, speed, settings=None):
    """H at an arbitrary speed computed directly (no interpolation), for checks (m/N)."""
    return harmonic_receptance(table.track, speed, table.S, settings=settings).value[0]


__all__ = ['DEFAULT_CHECK_EVERY', 'FORMAT_VERSION', 'HarmonicTable', 'TableError',
           'build_table', 'cache_dir', 'cached_table_path', 'choose_S', 'direct_receptance',
           'hermite_tangents', 'interpolation_check', 'running_version', 'speed_grid',
           'table_key']
