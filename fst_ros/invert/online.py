"""The force on the invert online: one slab's passage curve per speed, tabulated.

At constant speed v every slab sees the same passage of the vehicle, shifted by a slab
length. With the contact-force harmonics ``P[w, n]`` of the steady state (over the slab phase
of wheelset 1, :mod:`fst_ros.vehicle.train_coupling`) and the slab-force receptance G of
:mod:`.bearing`, slab j (chainage ``[joint + j L, joint + (j + 1) L)``) carries

    F_j(x_1) = Phi(x_1 - joint - j L; v),
    Phi(s; v) = Re sum_w sum_n P[w, n] exp(2 pi i n s / L) G_n(s + a_w)        (N, down +)

(:func:`fst_ros.invert.history.smooth_history`): the **passage curve** Phi of one slab
against the position s of wheelset 1 from the slab's left joint. The whole invert carries
``Re sum_n T(w_n) sum_w P[w, n] exp(2 pi i n s_1 / L)`` exactly (:func:`.uniform.
transmissibility`), a periodic function of the slab phase s_1 of wheelset 1.

**The table** (:class:`InvertTable`) holds, on the speed grid of the node's harmonic or train
table, Phi and its first two derivatives in s on a uniform s grid (spacing L / 40, from
:data:`AHEAD_M` before the slab to :func:`behind_m` behind it, beyond the last wheelset) and
the total's harmonics; P is the coupling solved with the table's own receptance at each grid
speed, the solution the online solver publishes there. Online, a slab's force is quintic
Hermite in s (value, slope, curvature: measured 1.1e-7 W at L / 48, 1.5e-6 W at L / 24;
cubic Hermite would give 5e-6 W at L / 48) and cubic Hermite in v with the tables'
five-point tangents (measured 3.7e-6 W at the 1 km/h grid, 6e-5 W at 2 km/h: the curve
needs the table's grid, not a coarser one). A slab is *loaded* where ``|Phi| >= REACH_TOL``
(1e-5 of the largest static wheelset load) at the bracketing grid speeds: about 20 m before
wheelset 1 to 35-60 m behind the last wheelset at 60-120 km/h, 150 m at 300 km/h (the
dynamic part's wake); farther slabs are left out.

**One combined integral per speed** (:mod:`.curve`): the harmonics and wheelsets are
summed node by node before the xi-integral, which is refined for Phi itself (rtol 1e-6 of
max |Phi|), not for every harmonic of G, and every panel's Filon sums at all ~1000 positions
are one matrix product. A speed costs 0.1-0.2 s CPU, about 2-3 times one receptance of the
harmonic table (its quadrature noise, ~1e-6 W, is uniform in s). **Closure:** at every grid
speed the table checks ``sum_j Phi(s_1 - j L)`` against the exact total (``errors[:, 3]``,
in :meth:`~InvertTable.describe`).

**Lazily or at once.** A table may be partial: :meth:`InvertTable.ensure` computes (in this
process) the grid speeds an interpolation needs, the two bracketing speeds and their tangent
stencils, at most six; :meth:`InvertTable.fill` computes any set in parallel. The node
builds its table completely at start-up, so that no update waits on a quadrature (a
complete 0-120 km/h table costs 0.4-0.5 times the harmonic table's build); the offline
replay fills in lazily only the speeds its bag needs (a run at constant speed: 6-7, a
second or two); :mod:`fst_ros.predict.invert`, ``invert.build``. Files and the cache as the
other tables (:mod:`fst_ros.vehicle.grid`): a header with the parameters, the source
table's digest, the fst_ros version and checksums; a mismatch is refused; a partial cache
entry grows as speeds are computed (:func:`save_merged`).

Units: N (down on the invert positive), m, m/s.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fst_ros import hermite
from fst_ros.invert.curve import DEFAULT_RTOL, curve_job, force_harmonics
from fst_ros.track import periodic_fourier as pf
from fst_ros.track.params import TrackParams
from fst_ros.track.sweep import parallel_map
from fst_ros.vehicle.grid import (TableError, code_version, read_table_file, running_version,
                                  sha256_of, write_table_file)
from fst_ros.vehicle.table import derivative_weights

FORMAT_VERSION = 1
KIND = 'fst_ros.invert_table'
#: version of the curve computation and of the interpolants: part of the cache key
CURVE_VERSION = 1
#: a slab is loaded where |Phi| reaches this fraction of the largest static wheelset load
REACH_TOL = 1e-5
#: s grid points per slab length (spacing L / 40: 0.15 m on 6 m slabs)
POINTS_PER_SLAB = 40
#: the s grid starts this far before the slab (wheelset 1 ahead of it), m: the measured 1e-5
#: reach ahead of the vehicle is 18-21 m, 26 m for the half vehicle near 120 km/h
AHEAD_M = 35.0


def s_grid_start(L):
    """First position s of an invert table's s grid (m, negative: wheelset 1 ahead of the
    slab) for slab length ``L`` (m): AHEAD_M rounded up to whole grid steps of L /
    POINTS_PER_SLAB."""
    ds = L / POINTS_PER_SLAB
    return -ds * math.ceil(AHEAD_M / ds)


def behind_m(max_speed):
    """How far the s grid reaches behind the slab, beyond the last wheelset (m): 30 m + 0.45 m
    per km/h of the top speed (the wake of the dynamic part grows with speed; the measured
    1e-5 reach was 35-60 m at 60-120 km/h, 125 m at 200 km/h, 150-157 m at 300 km/h)."""
    return 30.0 + 0.45 * float(max_speed) * 3.6


# ---------------------------------------------------------------------------------------------
# the table


def _quintic(u, h):
    """Quintic Hermite weights (6, ...) of (f0, f0', f0'', f1, f1', f1'') at u in [0, 1]
    (a float or an array)."""
    if isinstance(u, float):
        return np.array(_quintic_list(u, h))
    u2 = u * u
    u3 = u2 * u
    u4, u5 = u3 * u, u3 * u2
    return np.stack([1 - 10 * u3 + 15 * u4 - 6 * u5, (u - 6 * u3 + 8 * u4 - 3 * u5) * h,
                     0.5 * (u2 - 3 * u3 + 3 * u4 - u5) * h * h, 10 * u3 - 15 * u4 + 6 * u5,
                     (-4 * u3 + 7 * u4 - 3 * u5) * h, 0.5 * (u3 - 2 * u4 + u5) * h * h])


def _quintic_list(u, h):
    u2 = u * u
    u3 = u2 * u
    u4, u5 = u3 * u, u3 * u2
    return [1 - 10 * u3 + 15 * u4 - 6 * u5, (u - 6 * u3 + 8 * u4 - 3 * u5) * h,
            0.5 * (u2 - 3 * u3 + 3 * u4 - u5) * h * h, 10 * u3 - 15 * u4 + 6 * u5,
            (-4 * u3 + 7 * u4 - 3 * u5) * h, 0.5 * (u3 - 2 * u4 + u5) * h * h]


@dataclass
class InvertTable:
    """Passage curves and total-invert harmonics on a speed grid (module docstring)."""

    source: str                    #: digest of the harmonic / train table it comes from
    track: TrackParams
    vehicle: dict                  #: {'kind', 'params', 'digest'} of the source's vehicle
    offsets: np.ndarray            #: (n_w,) m
    static_loads: np.ndarray       #: (n_w,) N
    speeds: np.ndarray             #: (n_v,) m/s, the source's grid
    s0: float                      #: first position of the s grid, m
    ds: float                      #: its spacing, m
    curves: np.ndarray             #: (n_v, 3, n_s) Phi, Phi', Phi'' (N, N/m, N/m^2)
    total: np.ndarray              #: (n_v, 2S+1) complex N, total-invert harmonics
    computed: np.ndarray           #: (n_v,) bool
    errors: np.ndarray             #: (n_v, 4): quadrature rel error, nodes, edge / W, closure / W
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        self.speeds = np.asarray(self.speeds, dtype=float)
        self.computed = np.asarray(self.computed, dtype=bool)
        self._speed_list = self.speeds.tolist()
        self._stencil = derivative_weights(self.speeds)
        self.W = float(np.max(self.static_loads))
        self._tan = np.zeros_like(self.curves)
        self._tan_total = np.zeros_like(self.total)
        self._tan_ok = np.zeros(self.speeds.size, dtype=bool)
        self._support = np.full((self.speeds.size, 2), np.nan)
        self._last = None           # (speed, curves, total, support) of the last evaluation
        self._per = int(round(self.track.L / self.ds))
        S = (self.total.shape[1] - 1) // 2
        self._phase = 2j * math.pi * np.arange(-S, S + 1) / self.track.L
        for k in np.flatnonzero(self.computed):
            self._support[k] = self._support_of(k)
        self._update_tangents()

    # -- identity -------------------------------------------------------------------------
    @property
    def n_s(self):
        """Number of s grid points."""
        return self.curves.shape[-1]

    @property
    def complete(self):
        """True when every grid speed is computed."""
        return bool(self.computed.all())

    def describe(self):
        """One line: grid, range, state and the stated errors."""
        done = self.computed
        err = self.errors[done]
        worst = (f', closure <= {err[:, 3].max():.1e} W, range edge <= {err[:, 2].max():.1e} W'
                 if done.any() else '')
        return (f'invert table {self.source[:12]}: {int(done.sum())}/{done.size} speeds 0-'
                f'{self.speeds[-1] * 3.6:.1f} km/h, s {self.s0:g} .. '
                f'{self.s0 + self.ds * (self.n_s - 1):g} m step {self.ds:g} m, '
                f'{self.offsets.size} wheelset(s){worst}')

    # -- filling --------------------------------------------------------------------------
    def stencil(self, speed):
        """Grid indices an interpolation at ``speed`` (m/s, clamped) needs: the two
        bracketing speeds and their tangents' stencils."""
        i = self._interval(speed)[0]
        idx = self._stencil[0]
        nodes = {i, min(i + 1, self.speeds.size - 1)}
        return sorted({int(j) for n in nodes for j in idx[n]} | nodes)

    def ready(self, speed):
        """True when the interpolation at ``speed`` can be evaluated (its stencil computed)."""
        if self._last is not None and self._last[0] == float(speed):
            return True
        i = self._interval(speed)[0]
        return bool(self._tan_ok[i] and self._tan_ok[min(i + 1, self.speeds.size - 1)])

    def ensure(self, speed, source, *, progress=None):
        """Compute (in this process) the missing speeds of the stencil at ``speed``; returns
        how many were computed."""
        missing = [k for k in self.stencil(speed) if not self.computed[k]]
        if missing:
            self.fill(source, missing, workers=1, progress=progress)
        return len(missing)

    def fill(self, source, indices=None, *, workers=None, progress=None, settings=None):
        """Compute the grid speeds ``indices`` (default: every missing one) from the source
        harmonic or train table, in ``workers`` processes; ``progress(done, total)``."""
        self.verify_source(source)
        todo = [int(k) for k in (np.flatnonzero(~self.computed) if indices is None
                                 else indices) if not self.computed[k]]
        if not todo:
            return self
        settings = settings or pf.QuadratureSettings(**self.meta['quadrature'])
        jobs = []
        for k in todo:
            force = force_harmonics(source, k)[0]
            jobs.append((self.track, float(self.speeds[k]), force, self.offsets, self.s0,
                         self.ds, self.n_s, settings))
        t0 = time.perf_counter()
        results = parallel_map(curve_job, jobs, workers=workers,
                               progress=(lambda n: progress(n, len(jobs))) if progress else None)
        for k, (values, total, rel, nodes, ok) in zip(todo, results):
            if not ok:
                raise RuntimeError(f'invert passage curve did not converge at '
                                   f'{self.speeds[k] * 3.6:.2f} km/h')
            if self.total.shape[1] != total.size:
                raise TableError(f'{total.size} total harmonics, the table has '
                                 f'{self.total.shape[1]}')
            self.curves[k], self.total[k], self.computed[k] = values, total, True
            self.errors[k, :2] = rel, nodes
            self._after_fill(k)
        self._update_tangents()
        self._last = None
        self.meta['fill_seconds'] = self.meta.get('fill_seconds', 0.0) + \
            time.perf_counter() - t0
        return self

    def _support_of(self, k):
        """(lo, hi) m: where |Phi| >= REACH_TOL W at grid speed k, one grid step wider."""
        big = np.flatnonzero(np.abs(self.curves[k, 0]) >= REACH_TOL * self.W)
        if not big.size:
            return 0.0, 0.0
        return self.s0 + self.ds * (big[0] - 1), self.s0 + self.ds * (big[-1] + 1)

    def _after_fill(self, k):
        """Support, range-edge and closure errors of the newly computed speed k."""
        phi = self.curves[k, 0]
        self._support[k] = self._support_of(k)
        self.errors[k, 2] = max(np.abs(phi[:8]).max(), np.abs(phi[-8:]).max()) / self.W
        self.errors[k, 3] = self._closure(k)

    def _update_tangents(self):
        """Hermite tangents in v (five-point stencils) of every node whose stencil is in."""
        idx, w = self._stencil
        for n in np.flatnonzero(~self._tan_ok):
            if self.computed[idx[n]].all():
                self._tan[n] = np.tensordot(w[n], self.curves[idx[n]], axes=1)
                self._tan_total[n] = w[n] @ self.total[idx[n]]
                self._tan_ok[n] = True

    def _closure(self, k):
        """max over s_1 of |sum_j Phi(s_1 - j L) - total(s_1)| / W at grid speed k (the
        grid holds every s_1 - j L: L is a whole number of steps)."""
        per = int(round(self.track.L / self.ds))
        off = int(round(-self.s0 / self.ds)) % per          # grid index of s = 0 mod L
        phi = self.curves[k, 0]
        sums = np.array([phi[(off + r) % per::per].sum() for r in range(per)])
        S = (self.total.shape[1] - 1) // 2
        e = np.exp(2j * math.pi * np.outer(self.ds * np.arange(per), np.arange(-S, S + 1))
                   / self.track.L)
        return float(np.abs(sums - (e @ self.total[k]).real).max() / self.W)

    # -- evaluation -----------------------------------------------------------------------
    def _interval(self, speed):
        v = min(max(float(speed), 0.0), float(self.speeds[-1]))
        if self.speeds.size == 1:
            return 0, np.array([1.0, 0.0, 0.0, 0.0])
        i, u, h = hermite.locate(self._speed_list, v)
        return i, hermite.basis(float(u), h)

    def support(self, speed):
        """(lo, hi) m: the positions s where a slab is loaded at ``speed`` (either bracketing
        grid speed's ``|Phi| >= REACH_TOL W``), inside the s grid."""
        return self.at_speed(speed)[2]

    def at_speed(self, speed):
        """(curves (3, n_s), total harmonics (2S+1,), support (lo, hi) m) at ``speed`` (m/s,
        clamped), cubic Hermite in v; cached for the last speed (the online solver keeps its
        speed between re-solves). The stencil must be computed (:meth:`ensure`)."""
        speed = float(speed)
        if self._last is not None and self._last[0] == speed:
            return self._last[1:]
        i, w = self._interval(speed)
        j = min(i + 1, self.speeds.size - 1)
        if not self._tan_ok[[i, j]].all():
            raise ValueError(f'invert table: speeds around {speed * 3.6:.2f} km/h not '
                             f'computed (ensure them first)')
        c = (w[0] * self.curves[i] + w[1] * self._tan[i] + w[2] * self.curves[j] +
             w[3] * self._tan[j])
        Q = (w[0] * self.total[i] + w[1] * self._tan_total[i] + w[2] * self.total[j] +
             w[3] * self._tan_total[j])
        sup = self._support[[i, j]]
        end = self.s0 + self.ds * (self.n_s - 2)
        support = (min(max(float(sup[:, 0].min()), self.s0 + self.ds), end),
                   min(max(float(sup[:, 1].max()), self.s0 + self.ds), end))
        self._last = (speed, c, Q, support)
        return self._last[1:]

    def slab_forces(self, speed, s):
        """Force (N, down on the invert +) of slabs with wheelset 1 at s (m, array) from their
        left joint, at speed (m/s, clamped to the grid): quintic Hermite in s, cubic in v; 0
        outside the s grid."""
        c = self.at_speed(speed)[0]
        t = (np.asarray(s, dtype=float) - self.s0) / self.ds
        k = np.clip(np.floor(t).astype(int), 0, self.n_s - 2)
        q = _quintic(t - k, self.ds)
        F = (q[0] * c[0, k] + q[1] * c[1, k] + q[2] * c[2, k] + q[3] * c[0, k + 1] +
             q[4] * c[1, k + 1] + q[5] * c[2, k + 1])
        return np.where((t >= 0.0) & (t <= self.n_s - 1), F, 0.0)

    def slab_series(self, speed, s_first, count):
        """Forces (count,) N of slabs one slab length apart, at s = s_first + j L (m, j = 0 ..
        count - 1, inside the s grid): the online path (one set of s weights for all: L is a
        whole number of grid steps)."""
        c = self.at_speed(speed)[0]
        t = (float(s_first) - self.s0) / self.ds
        k = min(int(math.floor(t)), self.n_s - 2)
        per = self._per
        last = k + per * (int(count) - 1)
        if t < 0.0 or last + 1 >= self.n_s:
            raise ValueError(f'slabs at s = {s_first:g} m (+ {count} x L) outside the s grid')
        q = _quintic(t - k, self.ds)
        return q[:3] @ c[:, k:last + 1:per] + q[3:] @ c[:, k + 1:last + 2:per]

    def total_force(self, speed, phase):
        """Force (N, down +) on the whole (unbounded) invert at ``speed`` (m/s) with wheelset 1
        at slab phase ``phase`` (m): exact per harmonic, cubic Hermite in v."""
        Q = self.at_speed(speed)[1]
        return float((Q @ np.exp(self._phase * float(phase))).real)

    # -- checks and files -----------------------------------------------------------------
    def verify_source(self, source):
        """TableError unless ``source`` is the harmonic / train table this one was built for."""
        if source.digest() != self.source:
            raise TableError(f'invert table built for harmonic table {self.source[:12]}, not '
                             f'for {source.digest()[:12]} (other parameters or grid); '
                             f'rebuild it')

    def header(self):
        return dict(kind=KIND, format_version=FORMAT_VERSION,
                    fst_ros_version=self.meta.get('fst_ros_version', running_version()),
                    source=self.source, track=self.track.to_dict(),
                    track_digest=self.track.digest(), vehicle=self.vehicle,
                    offsets=self.offsets.tolist(), static_loads=self.static_loads.tolist(),
                    s0=self.s0, ds=self.ds, curves_sha256=sha256_of(self.curves),
                    total_sha256=sha256_of(self.total), meta=self.meta)

    def save(self, path):
        """Write the table (.npz, atomically); returns the path."""
        return write_table_file(path, self.header(), speeds=self.speeds, curves=self.curves,
                                total=self.total, computed=self.computed, errors=self.errors)

    @classmethod
    def load(cls, path, *, source=None):
        """Read and check a table file; with ``source`` verify it was built from it."""
        arrays, h = read_table_file(path, ())
        if h.get('kind') != KIND or h.get('format_version') != FORMAT_VERSION:
            raise TableError(f'{path}: not an invert table of format {FORMAT_VERSION} (kind '
                             f'{h.get("kind")!r}, format {h.get("format_version")})')
        missing = {'speeds', 'curves', 'total', 'computed', 'errors'} - set(arrays)
        if missing:
            raise TableError(f'{path}: missing arrays {sorted(missing)}')
        if sha256_of(arrays['curves']) != h.get('curves_sha256') or \
                sha256_of(arrays['total']) != h.get('total_sha256'):
            raise TableError(f'{path}: data does not match its checksum (corrupt file)')
        try:
            tr = TrackParams.from_dict(h['track'], source=f'{path} header')
            if tr.digest() != h['track_digest']:
                raise TableError(f'{path}: the track parameters do not match their digest')
            table = cls(source=h['source'], track=tr, vehicle=h['vehicle'],
                        offsets=np.array(h['offsets'], dtype=float),
                        static_loads=np.array(h['static_loads'], dtype=float),
                        speeds=arrays['speeds'], s0=float(h['s0']), ds=float(h['ds']),
                        curves=arrays['curves'], total=arrays['total'],
                        computed=arrays['computed'], errors=arrays['errors'], meta=h['meta'])
        except (KeyError, ValueError, IndexError) as exc:
            raise TableError(f'{path}: bad table contents: {exc}') from None
        if source is not None:
            try:
                table.verify_source(source)
            except TableError as exc:
                raise TableError(f'{path}: {exc}') from None
        return table


def _vehicle_record(source):
    params = source.vehicle
    return dict(kind=type(params).__name__, params=params.to_dict(), digest=params.digest())


def empty_table(source, settings=None):
    """An InvertTable for the harmonic / train table ``source`` with nothing computed yet."""
    settings = settings or pf.QuadratureSettings(rtol=DEFAULT_RTOL)
    _, offsets, loads = force_harmonics(source, 0)
    L = source.track.L
    ds = L / POINTS_PER_SLAB
    s0 = s_grid_start(L)
    n_s = int(math.ceil((L - offsets.min() + behind_m(source.speeds[-1]) - s0) / ds)) + 1
    n_v, m = source.speeds.size, 2 * source.S + 1
    meta = dict(fst_ros_version=running_version(), quadrature=dataclasses.asdict(settings),
                reach_tol=REACH_TOL, curve_version=CURVE_VERSION,
                table_key=invert_table_key(source, settings),
                source_describe=source.describe())
    return InvertTable(source=source.digest(), track=source.track,
                       vehicle=_vehicle_record(source), offsets=offsets, static_loads=loads,
                       speeds=source.speeds.copy(), s0=float(s0), ds=float(ds),
                       curves=np.zeros((n_v, 3, n_s)), total=np.zeros((n_v, m), complex),
                       computed=np.zeros(n_v, bool), errors=np.zeros((n_v, 4)), meta=meta)


def invert_table_key(source, settings=None):
    """Cache key (SHA-256 hex): the source table's digest, the quadrature settings, the grid
    constants, the curve and file versions and the running code
    (:func:`fst_ros.vehicle.grid.code_version`)."""
    settings = settings or pf.QuadratureSettings(rtol=DEFAULT_RTOL)
    doc = dict(kind=KIND, format=FORMAT_VERSION, curve=CURVE_VERSION, code=code_version(),
               source=source.digest(), reach_tol=REACH_TOL, points=POINTS_PER_SLAB,
               ahead=AHEAD_M, quadrature={k: repr(v) for k, v in
                                          dataclasses.asdict(settings).items()})
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


def cached_invert_table_path(source, settings=None):
    """Where the invert table of ``source`` lives in the table cache (``i_<key>.npz``)."""
    from fst_ros.vehicle.cache import cache_dir
    return cache_dir() / f'i_{invert_table_key(source, settings)[:20]}.npz'


def get_or_build_invert_table(source, *, path=None, complete=True, workers=None,
                              progress=None, log=print):
    """(InvertTable, path) for the harmonic / train table ``source``.

    ``path`` (a user's file) is loaded as it is or refused (TableError: missing, corrupt,
    another source table) and never written; missing speeds are then computed in memory
    (``complete``) or left to :meth:`InvertTable.ensure`. Without ``path`` the cache entry is
    loaded (one of another request is replaced), and with ``complete`` its missing speeds are
    built (``workers`` processes, ``progress(done, total)``) and saved there.
    """
    cached = path is None
    if not cached:
        table = InvertTable.load(path, source=source)
        log(f'loaded {path}: {table.describe()}')
    else:
        path = cached_invert_table_path(source)
        table = None
        if Path(path).exists():
            try:
                table = InvertTable.load(path, source=source)
                if table.meta.get('table_key') != invert_table_key(source):
                    raise TableError('built for another request (code or settings)')
                log(f'loaded {path}: {table.describe()}')
            except TableError as exc:
                log(f'rebuilding {path}: {exc}')
                table = None
        if table is None:
            table = empty_table(source)
    if complete and not table.complete:
        t0 = time.perf_counter()
        n = int((~table.computed).sum())
        table.fill(source, workers=workers, progress=progress)
        log(f'built {n} invert speed(s) in {time.perf_counter() - t0:.1f} s: '
            f'{table.describe()}')
        if cached:
            save_merged(table, path)
    return table, Path(path)


def save_merged(table, path):
    """Save ``table`` to the cache file ``path``, keeping speeds another process added there
    meanwhile (same request); returns the path."""
    path = Path(path)
    if path.exists():
        try:
            other = InvertTable.load(path)
            same = (other.source == table.source and other.meta.get('table_key') ==
                    table.meta.get('table_key') and other.curves.shape == table.curves.shape)
        except TableError:
            same = False
        if same:
            for k in np.flatnonzero(other.computed & ~table.computed):
                table.curves[k], table.total[k] = other.curves[k], other.total[k]
                table.errors[k], table.computed[k] = other.errors[k], True
                table._after_fill(k)
            table._update_tangents()
    return table.save(path)


__all__ = ['AHEAD_M', 'InvertTable', 'POINTS_PER_SLAB', 'REACH_TOL', 'behind_m',
           'cached_invert_table_path', 'empty_table', 'get_or_build_invert_table',
           'invert_table_key', 'save_merged']
