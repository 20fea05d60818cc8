"""Precomputed harmonic tables: H(v) on a speed grid, with parameters, hashes and error records.

A table holds the rail receptance matrices H(v) (m/N) under the moving wheel for |p|, |n| <= S
on a strictly increasing speed grid (m/s) starting at 0, together with everything needed to
trust it: the track and vehicle parameters and their digests, S and how it was chosen, the
quadrature error of every H, the estimated truncation error of the contact force at every
speed, and the measured error of interpolating H between grid speeds (against direct solves at
off-grid speeds).

**Interpolation and its stated error.** Between grid speeds H is the cubic Hermite interpolant
with fourth-order finite-difference tangents (:func:`hermite_tangents`: five-point stencils on
the grid as it is, non-uniform allowed, centred inside it and shifted inwards at the two first
and the two last speeds). Its error inside a grid interval, u = (v - v_i) / h in [0, 1], is to
leading order the Hermite remainder u^2 (1 - u)^2 h^4 / 24 d4H/dv4, largest at the midpoint;
the tangent errors, ~ h^5 d5H/dv5 times u (1 - u)^2 and u^2 (1 - u), are an order smaller and
move the maximum off the midpoint only a little, except in intervals where d4H/dv4 changes
sign and the error is small anyway.
Every grid interval (``check_every=1``, the default), the last included, is therefore checked
by one direct solve at its midpoint (:data:`CHECK_POINTS`). The stated ``interpolation_error``
(|dF| / W, W = (M1+M2) g) and ``interpolation_displacement_error`` (|dy| / max|y|) are the
largest midpoint errors (over the interval and the slab phase) times :data:`CHECK_MARGIN` =
2.4: the worst ratio of an interval's maximum to its midpoint error, 2.16, times 1.1, rounded
up. That ratio was measured in dense scans against direct solves (u = 0.1, 0.2, ..., 0.9, and
0.05 ... 0.95 in steps of 0.025 in the worst intervals; reference parameters; intervals whose
maximum is above 1e-3 of the table's largest), both quantities:

=========================================  ====  =======================  =====================
table                                      S     worst ratio (interval)   table max / max mid
=========================================  ====  =======================  =====================
0-120 km/h, 1 km/h (the default)           11    1.52 (30-31 km/h)        1.11 (119-120 km/h)
0-320 km/h, 1 km/h (all 320 intervals)     12    2.06 (26-27 km/h)        1.00 (120-121 km/h)
0-90 km/h, 2 km/h (the tests' table)       10    2.16 (30-32 km/h)        1.06 (88-90 km/h)
=========================================  ====  =======================  =====================

The large ratios are at 26-32 km/h, where the errors are below 3e-3 of the table's largest
(the midpoint is near a zero of the leading term); where the error is largest the ratio is
close to 1. In the default table the largest error is 5.0e-7 W (at 119.65 km/h: the last
interval, whose tangents are one-sided), 4.5e-7 W at its midpoint, and the stated error
1.1e-6 W; in the interval before it 2.6e-7 W, elsewhere below 1.2e-7 W. With
``check_every`` > 1 only every check_every-th interval and the last one are checked, and the
stated errors bound those intervals only.

Files are ``.npz`` (numpy zip, CRC-checked members, no pickles); loading
refuses another format version, a digest mismatch with the expected parameters, a
non-monotonic speed grid, or a truncated/corrupt file, with a clear :class:`TableError`.

**Provenance and the cache.** A table records in its ``meta`` the fst_ros version that built it
(``fst_ros_version``), every field of the :class:`QuadratureSettings` of its receptances
(``quadrature``), its interpolation checks (``check_every``) and the cache key of the request
(``table_key``). The cache key (:func:`table_key`, the name of the file under
:func:`cache_dir`) covers all of these, the parameters, the grid, S (or 'auto' and the
tolerance), the file format and the code (:func:`fst_ros.vehicle.grid.code_version`: the
version and the digest of the physics sources), so other code or other quadrature settings never
reuse a cached table: :func:`fst_ros.vehicle.cache.get_or_build` builds a new one, and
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
from dataclasses import dataclass, field

import numpy as np

from fst_ros.track.params import TrackParams
from fst_ros.track.periodic_fourier import QuadratureSettings, harmonic_receptance
from fst_ros.track.sweep import receptance_sweep
from fst_ros.vehicle.coupling import solve_periodic, truncation_errors
from fst_ros.vehicle.grid import (SpeedGridTable, TableError, check_grid, code_version,
                                  read_table_file, running_version, sha256_of, write_table_file)
from fst_ros.vehicle.params import VehicleParams

FORMAT_VERSION = 1
DEFAULT_CHECK_EVERY = 1      #: default spacing (in grid intervals) of the interpolation checks
#: order of accuracy of the finite-difference tangents (five-point stencils)
TANGENT_ORDER = 4
#: positions u in [0, 1] inside a grid interval of the direct interpolation checks
CHECK_POINTS = (0.5,)
#: stated interpolation error / largest midpoint error: the worst ratio of an interval's dense
#: maximum to its midpoint error measured in dense scans, with a margin (module docstring)
CHECK_MARGIN = 2.4
#: version of the interpolant (tangents) and of its checks: part of the cache key
INTERPOLANT_VERSION = 3


def speed_grid(max_speed, step):
    """Speeds 0, step, ..., >= max_speed (m/s) as a float array (the last point covers max)."""
    if not (math.isfinite(max_speed) and max_speed > 0 and math.isfinite(step) and step > 0):
        raise ValueError(f'max speed and step must be positive and finite, got {max_speed}, '
                         f'{step}')
    n = int(math.ceil(max_speed / step - 1e-9))
    return np.arange(n + 1, dtype=float) * step


def derivative_weights(speeds, order=TANGENT_ORDER):
    """Finite-difference weights of dH/dv at every grid speed, exact for polynomials of degree
    ``order`` (or of the highest degree the points allow).

    Parameters
    ----------
    speeds : ndarray, shape (n,)
        Strictly increasing grid speeds, m/s (any spacing).
    order : int
        Order of accuracy: stencils of m = min(order + 1, n) consecutive points, centred
        (m odd; one point further left for m even) and shifted inwards near the ends.

    Returns
    -------
    index, weights : ndarray, shape (n, m)
        dH/dv at speeds[j] = sum_k weights[j, k] H[index[j, k]] (weights in 1/(m/s)). The
        weights solve the Vandermonde system sum_k w_k (v_k - v_j)^p = delta_p1,
        p = 0 .. m-1, solved in units of the distance to the farthest stencil point (all points
        at once). One speed: the weight zero.
    """
    v = np.asarray(speeds, dtype=float)
    n = v.size
    m = max(1, min(int(order) + 1, n))
    start = np.clip(np.arange(n) - m // 2, 0, n - m)
    index = start[:, None] + np.arange(m)[None, :]
    if m == 1:
        return index, np.zeros((n, 1))
    dx = v[index] - v[:, None]                                  # (n, m)
    scale = np.abs(dx).max(axis=1, keepdims=True)
    A = (dx / scale)[:, None, :] ** np.arange(m)[None, :, None]  # (n, power, point)
    rhs = np.zeros((n, m, 1))
    rhs[:, 1] = 1.0
    return index, np.linalg.solve(A, rhs)[..., 0] / scale


def hermite_tangents(speeds, H, order=TANGENT_ORDER):
    """dH/dv (m/N per m/s) at the grid speeds by finite differences (:func:`derivative_weights`).

    Parameters
    ----------
    speeds : ndarray, shape (n,)
        Strictly increasing grid speeds, m/s (any spacing).
    H : ndarray, shape (n, ...)
        Values at the grid speeds (receptances, m/N).
    order : int
        Order of accuracy, default :data:`TANGENT_ORDER` = 4: five-point differences, central
        inside the grid, shifted by one and two points at the two first and the two last
        speeds. Grids of fewer than order + 1 speeds: all of them (four speeds: third order,
        three: second order, two: the divided difference, one: zero).

    Returns
    -------
    ndarray, shape of H
    """
    H = np.asarray(H)
    index, w = derivative_weights(speeds, order)
    T = np.zeros(H.shape, dtype=np.result_type(H, float))
    shape = (-1,) + (1,) * (H.ndim - 1)
    for k in range(w.shape[1]):
        T += w[:, k].reshape(shape) * H[index[:, k]]
    return T


@dataclass
class HarmonicTable(SpeedGridTable):
    """H(v) on a speed grid plus parameters and error records (see the module docstring)."""

    speeds: np.ndarray                 #: grid speeds, m/s, strictly increasing, speeds[0] = 0
    H: np.ndarray                      #: (n_speeds, 2S+1, 2S+1) complex, m/N
    track: TrackParams
    vehicle: VehicleParams
    quadrature_errors: np.ndarray      #: relative quadrature error estimate of each H
    truncation_errors: np.ndarray      #: estimated force truncation error / W at each speed
    interpolation_error: float         #: bound on |dF| / W of interpolated H (module docstring)
    interpolation_displacement_error: float   #: bound on |dy| / max|y| of the same
    interpolation_checks: np.ndarray   #: off-grid speeds (m/s) of the direct checks
    meta: dict = field(default_factory=dict)
    tangents: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        self.speeds = np.asarray(self.speeds, dtype=float)
        self.H = self._checked('H', self.H, (self.speeds.size,))
        self.tangents = hermite_tangents(self.speeds, self.H)
        self._speed_list = self.speeds.tolist()

    # -- identity ---------------------------------------------------------------------------
    @property
    def S(self):
        """Highest harmonic index of the table."""
        return (self.H.shape[1] - 1) // 2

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
        return text + self.version_note()

    # -- interpolation ----------------------------------------------------------------------
    def receptance(self, speed):
        """H(v) (m/N) by cubic Hermite interpolation in speed (clamped to the grid)."""
        return self.interpolate(self.H, speed)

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
        """Write the table to ``path`` (.npz, atomically); returns the path."""
        header = dict(format_version=FORMAT_VERSION,
                      fst_ros_version=self.fst_ros_version or running_version(),
                      track=self.track.to_dict(), vehicle=self.vehicle.to_dict(),
                      track_digest=self.track.digest(), vehicle_digest=self.vehicle.digest(),
                      S=self.S, interpolation_error=self.interpolation_error,
                      interpolation_displacement_error=self.interpolation_displacement_error,
                      h_sha256=sha256_of(self.H), meta=self.meta)
        return write_table_file(path, header, speeds=self.speeds, H=self.H,
                                quadrature_errors=self.quadrature_errors,
                                truncation_errors=self.truncation_errors,
                                interpolation_checks=self.interpolation_checks)

    @classmethod
    def load(cls, path, *, track=None, vehicle=None):
        """Read and validate a table file; optionally verify it against parameters."""
        arrays, header = read_table_file(path, ('speeds', 'H', 'quadrature_errors',
                                                'truncation_errors', 'interpolation_checks'))
        if header.get('format_version') != FORMAT_VERSION:
            raise TableError(f'{path}: format version {header.get("format_version")}, this '
                             f'fst_ros reads version {FORMAT_VERSION}; rebuild the table')
        if sha256_of(arrays['H']) != header.get('h_sha256'):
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


def _interpolation_deviations(table, speed, H_direct):
    """Interpolated minus direct contact force / W and rail displacement / max|y| over the slab
    phase grid at one speed (m/s), H_direct (m/N) computed there without interpolation."""
    direct = solve_periodic(table.vehicle, H_direct, speed, table.track.L)
    interp = solve_periodic(table.vehicle, table.receptance(speed), speed, table.track.L)
    s = direct.phase_grid()
    y = direct.rail_displacement(s)
    return ((interp.contact_force(s) - direct.contact_force(s)) / direct.weight,
            (interp.rail_displacement(s) - y) / np.abs(y).max())


def interpolation_check(table, speeds, H_direct):
    """Max |dF|/W and |dy|/max|y| of online (interpolated H) vs direct solves at given speeds.

    ``speeds`` in m/s, ``H_direct`` the directly computed receptances there (m/N); only these
    speeds are compared (see :func:`interval_error_bounds` for a bound in between).
    """
    ferr, yerr = 0.0, 0.0
    for v, Hd in zip(speeds, H_direct):
        df, dy = _interpolation_deviations(table, v, Hd)
        ferr = max(ferr, float(np.abs(df).max()))
        yerr = max(yerr, float(np.abs(dy).max()))
    return ferr, yerr


def check_speeds(speeds, check_every=DEFAULT_CHECK_EVERY):
    """(intervals, speeds): the checked grid intervals and their check speeds (m/s).

    Every ``check_every``-th interval from the first, and always the last, each at the
    positions :data:`CHECK_POINTS`; the speeds have shape (n_intervals, len(CHECK_POINTS)).
    """
    v = np.asarray(speeds, dtype=float)
    n = v.size - 1
    if n < 1:
        return np.zeros(0, dtype=int), np.zeros((0, len(CHECK_POINTS)))
    intervals = np.union1d(np.arange(0, n, max(1, int(check_every))), [n - 1])
    u = np.asarray(CHECK_POINTS)
    return intervals, v[intervals, None] + u[None, :] * np.diff(v)[intervals, None]


def interval_error_bounds(table, intervals, H_checks):
    """Per grid interval: the stated bound of the interpolation error, from its check.

    Parameters
    ----------
    table : HarmonicTable
    intervals : array_like of int
        Grid intervals i (between speeds[i] and speeds[i + 1]).
    H_checks : ndarray, shape (len(intervals), len(CHECK_POINTS), 2S+1, 2S+1)
        Directly computed receptances (m/N) at the positions :data:`CHECK_POINTS` (the
        midpoint).

    Returns
    -------
    force, displacement : ndarray, shape (len(intervals),)
        :data:`CHECK_MARGIN` times the largest |dF| / W and |dy| / max|y| over the slab phase at
        the check points, dF, dy = interpolated minus direct. Their maximum bounds the errors
        anywhere on the checked intervals; each one bounds its own interval wherever the error
        is above 1e-3 of the table's largest (the module docstring gives the measurement; in
        intervals of smaller error the maximum can be further off the midpoint).
    """
    force, disp = [], []
    for i, Hc in zip(intervals, H_checks):
        v0, h = table.speeds[i], table.speeds[i + 1] - table.speeds[i]
        dev = [_interpolation_deviations(table, v0 + x * h, H)
               for x, H in zip(CHECK_POINTS, Hc)]
        force.append(max(float(np.abs(d[0]).max()) for d in dev))
        disp.append(max(float(np.abs(d[1]).max()) for d in dev))
    return CHECK_MARGIN * np.array(force), CHECK_MARGIN * np.array(disp)


def build_table(track, vehicle, speeds, *, S='auto', tol=1e-4,
                check_every=DEFAULT_CHECK_EVERY, settings=None, workers=None, progress=None):
    """Compute a :class:`HarmonicTable` on the speed grid ``speeds`` (m/s, from 0).

    ``S='auto'`` picks the smallest S meeting ``tol`` (force truncation error / W) by
    :func:`choose_S` (the grid is computed first, the checks once S is final). Every
    ``check_every``-th grid interval (and the last) is checked by a direct solve at its
    midpoint (:data:`CHECK_POINTS`); the stated interpolation errors are the largest midpoint
    errors times :data:`CHECK_MARGIN` (see the module docstring); with ``check_every=1`` that
    is one receptance computation per grid interval.
    ``progress`` is called as progress(done, total) over all receptance computations.
    """
    t0 = time.time()
    speeds = np.asarray(speeds, dtype=float)
    check_grid(speeds)
    settings = settings or QuadratureSettings()
    key = table_key(track, vehicle, speeds, S, tol, settings=settings, check_every=check_every)
    auto = S == 'auto'
    if auto:
        S, s_report = choose_S(track, vehicle, speeds, tol, settings=settings, workers=workers)
    else:
        S, s_report = int(S), dict(chosen='fixed')
    intervals, checks = check_speeds(speeds, check_every)
    checks_v = checks.ravel()
    count = dict(done=0)

    def sweep(v, remaining):
        """Receptances at speeds v (m/s); ``remaining`` computations follow these."""
        offset, total = count['done'], count['done'] + v.size + remaining

        def tick(done):
            if progress:
                progress(offset + done, total)

        H, qerr, _, conv = receptance_sweep(track, v, S, settings=settings, workers=workers,
                                            progress=tick)
        if not conv.all():
            raise RuntimeError(f'receptance quadrature did not converge at {v[~conv] * 3.6} '
                               f'km/h')
        count['done'] += v.size
        return H[:, 0], qerr

    # S='auto': the grid first, the checks once S is final (a raised S does not redo them)
    together = not auto
    for attempt in range(4):
        if together:
            H, qerr = sweep(np.concatenate([speeds, checks_v]), 0)
            Hg, Hc = H[:speeds.size], H[speeds.size:]
        else:
            Hg, qerr = sweep(speeds, checks_v.size)
        trunc = _truncation_estimates(vehicle, Hg, speeds, track.L)
        if not auto or trunc.max() <= tol:
            break
        # pilot speeds missed a harder one: more harmonics, and record why
        s_report.setdefault('raised', []).append(dict(S=S, worst=float(trunc.max()),
                                                      at_kmh=float(speeds[trunc.argmax()]
                                                                   * 3.6)))
        S = S + max(2, S // 4)
    if not together:
        Hc = sweep(checks_v, 0)[0] if checks_v.size else np.zeros((0,) + Hg.shape[1:], complex)
    meta = dict(created_unix=time.time(), build_seconds=None, tol=tol, s_selection=s_report,
                fst_ros_version=running_version(), quadrature=dataclasses.asdict(settings),
                check_every=int(check_every), interpolant_version=INTERPOLANT_VERSION,
                tangent_order=TANGENT_ORDER, check_points=list(CHECK_POINTS),
                check_margin=CHECK_MARGIN, table_key=key)
    table = HarmonicTable(speeds=speeds, H=Hg, track=track, vehicle=vehicle,
                          quadrature_errors=qerr[:speeds.size], truncation_errors=trunc,
                          interpolation_error=0.0, interpolation_displacement_error=0.0,
                          interpolation_checks=checks_v, meta=meta)
    if intervals.size:
        force, disp = interval_error_bounds(table, intervals,
                                            Hc.reshape(checks.shape + Hc.shape[1:]))
        table.interpolation_error = float(force.max())
        table.interpolation_displacement_error = float(disp.max())
        meta.update(checked_intervals=intervals.tolist(),
                    interval_force_errors=force.tolist(),
                    interval_displacement_errors=disp.tolist())
    table.meta['build_seconds'] = time.time() - t0
    return table


def table_key(track, vehicle, speeds, S='auto', tol=1e-4, *, settings=None,
              check_every=DEFAULT_CHECK_EVERY):
    """Cache key (SHA-256 hex) of a table request: everything that changes the table's content.

    That is the track and vehicle parameters, the speed grid (m/s), S (or 'auto' and the
    force tolerance ``tol``, a fraction of (M1+M2) g), every field of the quadrature
    ``settings`` (default :class:`QuadratureSettings`), the interpolation checks
    ``check_every`` (and the check scheme), the file format and the running code
    (:func:`fst_ros.vehicle.grid.code_version`).
    """
    settings = settings or QuadratureSettings()
    request = dict(format_version=FORMAT_VERSION, code=code_version(),
                   interpolant_version=INTERPOLANT_VERSION, tangent_order=TANGENT_ORDER,
                   check_points=list(CHECK_POINTS), check_margin=CHECK_MARGIN,
                   track=track.digest(), vehicle=vehicle.digest(), S=str(S), tol=repr(tol),
                   quadrature={k: repr(v) for k, v in dataclasses.asdict(settings).items()},
                   check_every=int(check_every))
    h = hashlib.sha256(json.dumps(request, sort_keys=True).encode())
    h.update(np.ascontiguousarray(np.asarray(speeds, dtype=float)).tobytes())
    return h.hexdigest()


def direct_receptance(table, speed, settings=None):
    """H at an arbitrary speed computed directly (no interpolation), for checks (m/N)."""
    return harmonic_receptance(table.track, speed, table.S, settings=settings).value[0]


__all__ = ['CHECK_MARGIN', 'CHECK_POINTS', 'DEFAULT_CHECK_EVERY', 'FORMAT_VERSION',
           'HarmonicTable', 'INTERPOLANT_VERSION', 'TANGENT_ORDER', 'TableError', 'build_table',
           'check_speeds', 'choose_S', 'derivative_weights',
           'direct_receptance', 'hermite_tangents', 'interpolation_check', 'interval_error_bounds',
           'running_version', 'speed_grid', 'table_key']
