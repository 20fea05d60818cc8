"""Cross-receptance tables of a train: H^(d)(v) at every wheelset offset on a speed grid.

The train's counterpart of :mod:`fst_ros.vehicle.table` (same grid, interpolant, checks and
file policy; read its docstring): a table holds, for every distinct difference d = a_j - a_k
of the wheelset offsets (:func:`fst_ros.track.cross.offset_differences`), the harmonic
receptance of the rail at d ahead of the load, ``H_d`` (m/N), at the grid speeds (m/s, from
0), each speed from one quadrature pass for all offsets (:func:`offset_receptances`, in
parallel over speeds). The wheelsets' blocks H_jk follow from them and each wheel's slab phase
(:func:`fst_ros.track.cross.assemble`), so a table depends on the track and on the train's
geometry; it is keyed (:func:`train_table_key`) and verified by both parameter sets.

Errors recorded as in the single-wheel table: the quadrature error of every speed, the force
truncation error (max over wheelsets and slab phase of |F_S - F_(S-dS)| / max W_s) at every
speed, and the interpolation error (force / max W_s, displacement / max|y|) from one direct
solve at the midpoint of every grid interval, times :data:`~fst_ros.vehicle.table.CHECK_MARGIN`.
Files are ``.npz`` (no pickles), written atomically; loading refuses another format, a corrupt
or truncated file, or a digest mismatch with the expected parameters (:class:`TableError`).
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fst_ros.track.cross import assemble, offset_differences
from fst_ros.track.params import TrackParams
from fst_ros.track.periodic_fourier import QuadratureSettings
from fst_ros.track.sweep import receptance_sweep
from fst_ros.vehicle.grid import (SpeedGridTable, TableError, check_grid, code_version,
                                  load_or_build, read_table_file, running_version, sha256_of,
                                  write_table_file)
from fst_ros.vehicle.params import TrainParams, VehicleParams
from fst_ros.vehicle.table import (CHECK_MARGIN, CHECK_POINTS, DEFAULT_CHECK_EVERY,
                                   INTERPOLANT_VERSION, TANGENT_ORDER, check_speeds,
                                   hermite_tangents)
from fst_ros.vehicle.train import VehicleModel
from fst_ros.vehicle.train_coupling import delta_S, solve_train, truncation_errors

FORMAT_VERSION = 1
#: file kind recorded in the header (a single-wheel table file is refused, and vice versa)
KIND = 'fst_ros.train_table'
_PARAMS = {'train': TrainParams, 'half_vehicle': VehicleParams}


@dataclass
class TrainTable(SpeedGridTable):
    """Offset receptances H_d(v) of a vehicle on a speed grid plus parameters and errors."""

    speeds: np.ndarray                 #: grid speeds, m/s, strictly increasing, from 0
    H_d: np.ndarray                    #: (n_speeds, n_d, 2S+1, 2S+1) complex, m/N
    track: TrackParams
    model: VehicleModel
    quadrature_errors: np.ndarray      #: relative quadrature error estimate of each speed
    truncation_errors: np.ndarray      #: force truncation error / max W_s at each speed
    interpolation_error: float         #: bound on |dF| / max W_s of interpolated H
    interpolation_displacement_error: float   #: bound on |dy| / max|y|
    interpolation_checks: np.ndarray   #: off-grid speeds (m/s) of the direct checks
    meta: dict = field(default_factory=dict)
    tangents: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        self.speeds = np.asarray(self.speeds, dtype=float)
        self.model = VehicleModel.from_params(self.model)
        self.differences, self.index = offset_differences(self.model.offsets)
        self.H_d = self._checked('H_d', self.H_d, (self.speeds.size, self.differences.size))
        self.tangents = hermite_tangents(self.speeds, self.H_d)
        self._speed_list = self.speeds.tolist()

    # -- identity ---------------------------------------------------------------------------
    @property
    def S(self):
        """Highest harmonic index."""
        return (self.H_d.shape[-1] - 1) // 2

    @property
    def vehicle(self):
        """The vehicle parameters (TrainParams or VehicleParams)."""
        return self.model.params

    @property
    def n_wheelsets(self):
        """Number of wheelsets."""
        return self.model.n_wheelsets

    def digest(self):
        """SHA-256 of the parameters, the grid, S and the data (cached)."""
        cached = self.__dict__.get('_digest')
        if cached is None:
            h = hashlib.sha256()
            h.update(self.track.digest().encode())
            h.update(self.model.digest().encode())
            h.update(np.ascontiguousarray(self.speeds).tobytes())
            h.update(np.ascontiguousarray(self.H_d).tobytes())
            cached = self.__dict__['_digest'] = h.hexdigest()
        return cached

    def describe(self):
        """One line: grid, wheelsets, offsets, S, digest prefix and stated errors."""
        text = (f'train table {self.digest()[:12]}: {self.n_wheelsets} wheelset(s), '
                f'{self.differences.size} offsets, {self.speeds.size} speeds 0-'
                f'{self.max_speed * 3.6:.1f} km/h, S={self.S}, truncation <= '
                f'{self.truncation_errors.max():.1e} W, interpolation <= '
                f'{self.interpolation_error:.1e} W')
        return text + self.version_note()

    # -- interpolation ----------------------------------------------------------------------
    def offset_receptances(self, speed):
        """H_d(v) (m/N) by cubic Hermite interpolation in speed (clamped to the grid)."""
        return self.interpolate(self.H_d, speed)

    def cross(self, speed):
        """Interpolated cross-receptance blocks H_jk(v), (n, n, 2S+1, 2S+1) m/N."""
        return assemble(self.offset_receptances(speed), self.index, self.model.offsets,
                        self.track.L)

    # -- checks -----------------------------------------------------------------------------
    def verify(self, track=None, vehicle=None):
        """Raise TableError unless built for these parameters (None: skip that check)."""
        for name, want, have in (('track', track, self.track),
                                 ('vehicle', vehicle, self.vehicle)):
            if want is None:
                continue
            want = want.params if isinstance(want, VehicleModel) else want
            if type(want) is not type(have) or want.digest() != have.digest():
                diff = ({k: (v, have.to_dict()[k]) for k, v in want.to_dict().items()
                         if have.to_dict()[k] != v} if type(want) is type(have) else
                        f'{type(want).__name__} expected, {type(have).__name__} in table')
                raise TableError(f'table was built for other {name} parameters: '
                                 f'{{name: (expected, in table)}} = {diff}; rebuild it with '
                                 f'fst-precompute --train')

    # -- files ------------------------------------------------------------------------------
    def save(self, path):
        """Write the table to ``path`` (.npz, atomically); returns the path."""
        header = dict(kind=KIND, format_version=FORMAT_VERSION,
                      fst_ros_version=self.fst_ros_version or running_version(),
                      track=self.track.to_dict(), vehicle_kind=self.model.kind,
                      vehicle=self.vehicle.to_dict(), track_digest=self.track.digest(),
                      vehicle_digest=self.vehicle.digest(), S=self.S,
                      interpolation_error=self.interpolation_error,
                      interpolation_displacement_error=self.interpolation_displacement_error,
                      h_sha256=sha256_of(self.H_d), meta=self.meta)
        return write_table_file(path, header, speeds=self.speeds, H_d=self.H_d,
                                quadrature_errors=self.quadrature_errors,
                                truncation_errors=self.truncation_errors,
                                interpolation_checks=self.interpolation_checks)

    @classmethod
    def load(cls, path, *, track=None, vehicle=None):
        """Read and validate a train table file; optionally verify it against parameters."""
        arrays, header = read_table_file(path, ())
        if header.get('kind') != KIND:
            raise TableError(f'{path}: not a train table (a single-wheel table? use it with '
                             f'the half vehicle, or build one with fst-precompute --train)')
        if header.get('format_version') != FORMAT_VERSION:
            raise TableError(f'{path}: format version {header.get("format_version")}, this '
                             f'fst_ros reads version {FORMAT_VERSION}; rebuild the table')
        missing = {'speeds', 'H_d', 'quadrature_errors', 'truncation_errors',
                   'interpolation_checks'} - set(arrays)
        if missing:
            raise TableError(f'{path}: missing arrays {sorted(missing)}')
        if sha256_of(arrays['H_d']) != header.get('h_sha256'):
            raise TableError(f'{path}: H data does not match its checksum (corrupt file)')
        try:
            tr = TrackParams.from_dict(header['track'], source=f'{path} header')
            ve = _PARAMS[header['vehicle_kind']].from_dict(header['vehicle'],
                                                           source=f'{path} header')
            table = cls(speeds=arrays['speeds'], H_d=arrays['H_d'], track=tr,
                        model=VehicleModel.from_params(ve),
                        quadrature_errors=arrays['quadrature_errors'],
                        truncation_errors=arrays['truncation_errors'],
                        interpolation_error=float(header['interpolation_error']),
                        interpolation_displacement_error=float(
                            header['interpolation_displacement_error']),
                        interpolation_checks=arrays['interpolation_checks'],
                        meta=header.get('meta', {}))
        except (KeyError, ValueError) as exc:
            raise TableError(f'{path}: bad table contents: {exc}') from None
        if tr.digest() != header.get('track_digest') or \
                ve.digest() != header.get('vehicle_digest'):
            raise TableError(f'{path}: parameter digests do not match the stored parameters')
        table.verify(track, vehicle)
        return table


# ---------------------------------------------------------------------------------------------
# building

#: highest S of the pilot solves that choose S, and their number
S_PILOT = 20
N_PILOT = 4


def _deviations(table, speed, Hd_direct):
    """(dF / max W_s, dy / max|y|) over wheelsets and slab phase, interpolated minus direct."""
    L = table.track.L
    direct = solve_train(table.model, assemble(Hd_direct, table.index, table.model.offsets, L),
                         speed, L)
    interp = solve_train(table.model, table.cross(speed), speed, L)
    s = direct.phase_grid()
    y = direct.rail_displacement(s)
    W = float(table.model.static_loads.max())
    return (float(np.abs(interp.contact_force(s) - direct.contact_force(s)).max() / W),
            float(np.abs(interp.rail_displacement(s) - y).max() / np.abs(y).max()))


def choose_S(track, model, speeds, tol, *, settings=None, workers=None):
    """Smallest S whose conservative truncation estimate is within tol at the pilot speeds.

    Pilot solves at S_PILOT (N_PILOT speeds up to the grid's maximum) measure the force
    error of every smaller S; the chosen S is the smallest for which S - dS is within tol
    (as in :func:`fst_ros.vehicle.table.choose_S`). Returns (S, report).
    """
    v = np.asarray(speeds, dtype=float)
    pilots = np.linspace(v[-1] / N_PILOT, v[-1], N_PILOT)
    pilots = pilots[pilots > 0]
    if pilots.size == 0:
        return 2, dict(pilot_speeds=[])
    diffs, index = offset_differences(model.offsets)
    Hd, *_ = receptance_sweep(track, pilots, S_PILOT, settings=settings, workers=workers,
                              differences=diffs)
    cands = list(range(1, S_PILOT))
    errs = np.array([truncation_errors(model, assemble(Hd[k], index, model.offsets, track.L),
                                       v_k, track.L, cands) for k, v_k in enumerate(pilots)])
    worst = errs.max(axis=0)
    S = S_PILOT
    for cand in range(2, S_PILOT):
        if worst[cand - delta_S(cand) - 1] <= tol:
            S = cand
            break
    return S, dict(pilot_speeds=pilots.tolist(), S_pilot=S_PILOT, tolerance=tol,
                   errors_by_S={int(c): float(e) for c, e in zip(cands, worst)})


def build_train_table(track, vehicle, speeds, *, S='auto', tol=1e-4,
                      check_every=DEFAULT_CHECK_EVERY, settings=None, workers=None,
                      progress=None):
    """Compute a :class:`TrainTable` on the speed grid ``speeds`` (m/s, from 0).

    ``vehicle``: TrainParams, VehicleParams or VehicleModel. As
    :func:`fst_ros.vehicle.table.build_table`: ``S='auto'`` chooses S for ``tol`` (force
    truncation error / max W_s), every ``check_every``-th interval and the last are checked
    at their midpoint, ``progress(done, total)`` counts speed solves, ``workers`` processes.
    """
    t0 = time.time()
    model = VehicleModel.from_params(vehicle)
    speeds = np.asarray(speeds, dtype=float)
    check_grid(speeds)
    settings = settings or QuadratureSettings()
    key = train_table_key(track, model, speeds, S, tol, settings=settings,
                          check_every=check_every)
    if S == 'auto':
        S, report = choose_S(track, model, speeds, tol, settings=settings, workers=workers)
    else:
        S, report = int(S), dict(chosen='fixed')
    diffs, index = offset_differences(model.offsets)
    intervals, checks = check_speeds(speeds, check_every)
    allv = np.concatenate([speeds, checks.ravel()])

    def tick(done):
        if progress:
            progress(done, allv.size)

    L = track.L
    auto = report.get('chosen') != 'fixed'
    for attempt in range(4):
        H, qerr, _, conv = receptance_sweep(track, allv, S, settings=settings, workers=workers,
                                            progress=tick, differences=diffs)
        if not conv.all():
            raise RuntimeError(f'receptance quadrature did not converge at '
                               f'{allv[~conv] * 3.6} km/h')
        Hg, Hc = H[:speeds.size], H[speeds.size:]
        trunc = np.array([float(truncation_errors(model, assemble(Hg[k], index, model.offsets,
                                                                  L), v, L,
                                                  [S - delta_S(S)])[0]) if S > 1 else 0.0
                          for k, v in enumerate(speeds)])
        if not auto or trunc.max() <= tol:
            break
        # the pilot speeds missed a harder one: more harmonics, and record why
        report.setdefault('raised', []).append(dict(S=S, worst=float(trunc.max()),
                                                    at_kmh=float(speeds[trunc.argmax()] * 3.6)))
        S = S + max(2, S // 4)
    meta = dict(created_unix=time.time(), tol=tol, s_selection=report,
                fst_ros_version=running_version(), quadrature=dataclasses.asdict(settings),
                check_every=int(check_every), interpolant_version=INTERPOLANT_VERSION,
                tangent_order=TANGENT_ORDER, check_points=list(CHECK_POINTS),
                check_margin=CHECK_MARGIN, table_key=key, offsets=model.offsets.tolist(),
                differences=diffs.tolist())
    table = TrainTable(speeds=speeds, H_d=Hg, track=track, model=model,
                       quadrature_errors=qerr[:speeds.size], truncation_errors=trunc,
                       interpolation_error=0.0, interpolation_displacement_error=0.0,
                       interpolation_checks=checks.ravel(), meta=meta)
    if intervals.size:
        dev = np.array([_deviations(table, v, Hd) for v, Hd in zip(checks.ravel(), Hc)])
        dev = CHECK_MARGIN * dev.reshape(intervals.size, -1, 2).max(axis=1)
        table.interpolation_error = float(dev[:, 0].max())
        table.interpolation_displacement_error = float(dev[:, 1].max())
        meta.update(checked_intervals=intervals.tolist(),
                    interval_force_errors=dev[:, 0].tolist(),
                    interval_displacement_errors=dev[:, 1].tolist())
    meta['build_seconds'] = time.time() - t0
    return table


def train_table_key(track, vehicle, speeds, S='auto', tol=1e-4, *, settings=None,
                    check_every=DEFAULT_CHECK_EVERY):
    """Cache key (SHA-256 hex) of a train table request (all that changes its content)."""
    model = VehicleModel.from_params(vehicle)
    settings = settings or QuadratureSettings()
    request = dict(kind=KIND, format_version=FORMAT_VERSION, code=code_version(),
                   interpolant_version=INTERPOLANT_VERSION, tangent_order=TANGENT_ORDER,
                   check_points=list(CHECK_POINTS), check_margin=CHECK_MARGIN,
                   track=track.digest(), vehicle=model.digest(), S=str(S), tol=repr(tol),
                   S_pilot=S_PILOT, n_pilot=N_PILOT,
                   quadrature={k: repr(v) for k, v in dataclasses.asdict(settings).items()},
                   check_every=int(check_every))
    h = hashlib.sha256(json.dumps(request, sort_keys=True).encode())
    h.update(np.ascontiguousarray(np.asarray(speeds, dtype=float)).tobytes())
    return h.hexdigest()


def cached_train_table_path(track, vehicle, speeds, S='auto', tol=1e-4, *, settings=None,
                            check_every=DEFAULT_CHECK_EVERY):
    """Path where the train table of this request is cached (it may not exist yet); the name
    is a prefix of :func:`train_table_key` (same arguments)."""
    from fst_ros.vehicle.cache import cache_dir
    key = train_table_key(track, vehicle, speeds, S, tol, settings=settings,
                          check_every=check_every)
    return cache_dir() / f't_{key[:20]}.npz'


def get_or_build_train_table(track, vehicle, speeds, *, S='auto', tol=1e-4, path=None,
                             settings=None, check_every=DEFAULT_CHECK_EVERY, workers=None,
                             progress=None, log=print):
    """Load a train table or build and save it (the cache policy of
    :func:`fst_ros.vehicle.cache.get_or_build`); returns (table, path)."""
    key = train_table_key(track, vehicle, speeds, S, tol, settings=settings,
                          check_every=check_every)
    cached = path is None
    path = cached_train_table_path(track, vehicle, speeds, S, tol, settings=settings,
                                   check_every=check_every) if cached else Path(path)
    model = VehicleModel.from_params(vehicle)
    return load_or_build(
        path, cached=cached, key=key, log=log,
        load=lambda p: TrainTable.load(p, track=track, vehicle=model),
        build=lambda: build_train_table(track, vehicle, speeds, S=S, tol=tol, settings=settings,
                                        check_every=check_every, workers=workers,
                                        progress=progress))


__all__ = ['FORMAT_VERSION', 'KIND', 'TrainTable', 'build_train_table', 'cached_train_table_path',
           'choose_S', 'get_or_build_train_table', 'train_table_key']
