"""The roughness table: the banded receptances H(v, mu) on a speed grid x n_mu Bloch parameters.

For every grid speed v_i (> 0) and ``mu_l = l / n_mu`` the Periodic-Fourier cross pass gives the
band ``|p - n| <= band`` of the receptance at every offset difference d of the vehicle's
wheelsets: ``h_q^(d)(kappa) = H^(d)(v_i, mu)[n + q, n]`` at the reduced wavenumber of the load
``kappa = mu + n`` (its frequency ``f = kappa v_i / L``). By the shift identity (:mod:`.bloch`)
one row is a uniformly sampled function of kappa, spacing 1 / n_mu, over
``0 <= kappa <= kappa_max(v_i) = min(L / lambda_min, f_max L / v_i) + 2 band + 2``;
negative kappa follow from the real system, ``h_q(-kappa) = conj(h_-q(kappa))``.

**Interpolation** (:meth:`RoughnessTable.receptance`). At a speed v between grid speeds the
band is interpolated **at fixed frequency**: every grid row is evaluated at the same load
frequency f (its own ``kappa_i = f L / v_i``, cubic Lagrange on the kappa grid), and the rows
are combined by cubic Lagrange in v over the four nearest grid speeds. At fixed frequency the
moving-load receptance depends on v only through the Doppler effect, smoothly and weakly
(strongest near the cut-on frequencies); at fixed wavenumber it would sweep through every
resonance. The measured errors are in the table's ``meta`` and docs/roughness.md.

**Low speeds: phase modification.** Below the lowest grid speed ``v_c`` (the crossover) the
receptance is the phase modification of the stationary receptance,
``h_q^(d)(f) = c_q^(d)(f)``: the Fourier coefficients over the slab phase of the stationary
harmonic receptance at f (the Periodic-Fourier pass at v = 0: the v -> 0 limit at fixed
frequency), tabulated on a frequency grid (spacing :data:`PM_DF`) up to ``v_c / lambda_min``.
Its error is first order in v and grows where the excitation band reaches the first cut-on
frequency (18.75 Hz on the reference track): v_c is chosen where it stays within
:data:`PM_TARGET` of the rms dynamic force (docs/roughness.md).

Files are ``.npz`` with a JSON header (track, offsets and digests, grid, band, n_mu, f_max,
lambda_min, quadrature, fst_ros version, the request key); loading refuses another format,
kind or a parameter mismatch (:class:`~fst_ros.vehicle.grid.TableError`).
Units: m/N, m/s, Hz, m.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import resource
import time
from dataclasses import dataclass, field

import numpy as np

from fst_ros.track.cross import offset_differences, offset_receptances
from fst_ros.track.params import TrackParams
from fst_ros.track.periodic_fourier import QuadratureSettings
from fst_ros.track.sweep import parallel_map
from fst_ros.vehicle.grid import (TableError, code_version, load_or_build, read_table_file,
                                  running_version, write_table_file)

FORMAT_VERSION = 1
KIND = 'roughness'
DEFAULT_N_MU = 32
DEFAULT_BAND = 8
DEFAULT_F_MAX = 100.0               #: Hz
DEFAULT_LAMBDA_MIN = 0.1            #: m
DEFAULT_SPEEDS_KMH = (5, 10, 15, 20, 25, 30, 35, 40, 50, 60, 70, 80, 90, 100, 110, 120)
DEFAULT_RTOL = 1e-5
PM_DF = 0.05                        #: Hz, frequency step of the phase-modification row
PM_TARGET = 0.01                    #: PM error target, fraction of the rms dynamic force


def kappa_max(speed, L, lambda_min, f_max, band):
    """Highest reduced wavenumber of a row (dimensionless)."""
    k = L / lambda_min
    if f_max is not None and speed > 0.0:
        k = min(k, f_max * L / speed)
    return k + 2 * band + 2


def _job_usage(cpu0):
    """(CPU seconds since cpu0, peak resident memory in MB) of this worker process."""
    return (time.process_time() - cpu0,
            resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0)


def _row_job(job):
    cpu0 = time.process_time()
    track, v, mu, n_top, diffs, band, settings = job
    c = n_top // 2
    S = max(c, n_top - c)
    Om = 2.0 * math.pi * v / track.L
    res = offset_receptances(track, v, S, diffs, omega0=(mu + c) * Om, settings=settings,
                             band=band)
    # columns n = -S..S at kappa = mu + c + n: keep 0 <= c + n <= n_top
    n = np.arange(-S, S + 1)
    keep = (c + n >= 0) & (c + n <= n_top)
    return (res.value[:, :, keep], res.rel_error, res.n_nodes) + _job_usage(cpu0)


def _pm_job(job):
    cpu0 = time.process_time()
    track, f, diffs, band, settings = job
    res = offset_receptances(track, 0.0, 0, diffs, omega0=2.0 * math.pi * f, settings=settings,
                             band=band)
    return (res.value[:, :, 0], res.rel_error, res.n_nodes) + _job_usage(cpu0)


def _lagrange_weights(t, nodes):
    """Cubic Lagrange weights (..., 4) of nodes (..., 4) at t (...)."""
    w = np.ones(nodes.shape)
    for a in range(4):
        for b in range(4):
            if a != b:
                w[..., a] *= (t - nodes[..., b]) / (nodes[..., a] - nodes[..., b])
    return w


def _lagrange(t, nodes):
    """Lagrange weights (len(nodes),) of any number of nodes at t."""
    w = np.ones(len(nodes))
    for a in range(len(nodes)):
        for b in range(len(nodes)):
            if a != b:
                w[a] *= (t - nodes[b]) / (nodes[a] - nodes[b])
    return w


def _uniform_cubic(data, pos):
    """Cubic Lagrange interpolation of data (..., n) on the unit-spaced grid at pos (m,)."""
    n = data.shape[-1]
    i = np.clip(np.floor(pos).astype(int) - 1, 0, n - 4)
    t = pos - i
    nodes = np.arange(4.0)[None, :].repeat(pos.size, 0)
    w = _lagrange_weights(t, nodes)                                 # (m, 4)
    idx = i[:, None] + np.arange(4)[None, :]
    return np.einsum('...mk,mk->...m', data[..., idx], w)


@dataclass
class RoughnessTable:
    """Banded roughness receptances on a speed grid (module docstring)."""

    track: TrackParams
    offsets: np.ndarray            #: (n_w,) m
    speeds: np.ndarray             #: (n_v,) m/s, > 0, increasing
    n_mu: int
    band: int
    lambda_min: float              #: m
    f_max: float | None            #: Hz
    rows: list                     #: n_v arrays (n_d, 2 band + 1, n_kappa_i), m/N
    pm: np.ndarray                 #: (n_d, 2 band + 1, n_f) m/N at f = j PM_DF
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        self.offsets = np.asarray(self.offsets, dtype=float)
        self.differences, self.index = offset_differences(self.offsets)

    # -- identity -------------------------------------------------------------------------
    @property
    def v_crossover(self):
        """Lowest grid speed (m/s): below it the phase modification."""
        return float(self.speeds[0])

    @property
    def fst_ros_version(self):
        return self.meta.get('fst_ros_version', '?')

    def describe(self):
        """One line: grid, band, size."""
        mb = (sum(r.nbytes for r in self.rows) + self.pm.nbytes) / 1e6
        return (f'roughness table: {self.speeds.size} speeds {self.speeds[0] * 3.6:g}-'
                f'{self.speeds[-1] * 3.6:g} km/h x {self.n_mu} mu, |p-n| <= {self.band}, '
                f'{self.offsets.size} wheelset(s), lambda >= {self.lambda_min:g} m, '
                f'f <= {self.f_max} Hz, {mb:.1f} MB')

    # -- interpolation --------------------------------------------------------------------
    def _row_values(self, i, kappa):
        """h (n_d, nb, m) of row i at reduced wavenumbers kappa (m,) (any sign)."""
        row = self.rows[i]
        neg = kappa < 0
        pos = np.abs(kappa) * self.n_mu
        if pos.max(initial=0.0) > row.shape[-1] - 3:
            raise ValueError(f'frequency beyond the table row at {self.speeds[i] * 3.6:g} km/h '
                             f'(kappa {np.abs(kappa).max():.2f} > '
                             f'{(row.shape[-1] - 3) / self.n_mu:.2f})')
        val = _uniform_cubic(row, pos)                                  # (n_d, nb, m)
        if neg.any():
            val[:, :, neg] = np.conj(val[:, ::-1, neg])
        return val

    def _pm_values(self, f):
        """Phase-modification band (n_d, nb, m) at frequencies f (Hz, any sign)."""
        pos = np.abs(f) / PM_DF
        if pos.max(initial=0.0) > self.pm.shape[-1] - 3:
            raise ValueError(f'frequency {np.abs(f).max():.2f} Hz beyond the phase-'
                             f'modification row ({(self.pm.shape[-1] - 3) * PM_DF:.2f} Hz)')
        val = _uniform_cubic(self.pm, pos)
        neg = f < 0
        if neg.any():
            val[:, :, neg] = np.conj(val[:, ::-1, neg])
        return val

    def band_at(self, speed, kappa):
        """h_q^(d) (n_d, 2 band + 1, len(kappa)) at speed (m/s) and load wavenumbers kappa
        (reduced, mu + n), m/N; interpolated at fixed frequency (module docstring)."""
        speed = float(speed)
        kappa = np.atleast_1d(np.asarray(kappa, dtype=float))
        f = kappa * speed / self.track.L
        if speed < self.v_crossover:
            return self._pm_values(f)
        v = self.speeds
        if speed > v[-1] * (1 + 1e-9):
            raise ValueError(f'speed {speed * 3.6:.2f} km/h above the table '
                             f'({v[-1] * 3.6:g} km/h)')
        # the rows that cover a frequency: |f| below their top (growing with the row's speed);
        # each frequency takes the four nearest covering rows (bracketing v where it can)
        top = np.array([(r.shape[-1] - 3) / self.n_mu * vi / self.track.L
                        for r, vi in zip(self.rows, v)])
        first = np.searchsorted(top, np.abs(f), side='left')           # lowest covering row
        if np.any(first >= v.size):
            raise ValueError(f'frequency {np.abs(f).max():.2f} Hz beyond the table '
                             f'(at most {top[-1]:.2f} Hz)')
        # near the top of a row's band fewer rows cover: a lower-order stencil there
        nn = np.minimum(4, v.size - first)
        j = np.clip(np.searchsorted(v, speed) - nn // 2, first, v.size - nn)
        out = np.zeros((self.differences.size, 2 * self.band + 1, f.size), dtype=complex)
        for jj, kk in set(zip(j.tolist(), nn.tolist())):
            sel = np.flatnonzero((j == jj) & (nn == kk))
            nodes = v[jj:jj + kk]
            w = _lagrange(speed, nodes)
            for a in range(kk):
                out[:, :, sel] += w[a] * self._row_values(jj + a, f[sel] * self.track.L
                                                          / nodes[a])
        return out

    def receptance(self, speed, mu, centre, S):
        """Dense cross-receptances H(v, mu + centre) (n_w, n_w, 2S+1, 2S+1), m/N, banded:
        the ``receptance`` callback of :func:`fst_ros.roughness.response.solve_lines`."""
        m = 2 * S + 1
        kappa = mu + centre + np.arange(-S, S + 1)
        h = self.band_at(speed, kappa)                                  # (n_d, nb, m)
        B = self.band
        Hd = np.zeros((self.differences.size, m, m), dtype=complex)
        n = np.arange(m)
        for iq, q in enumerate(range(-B, B + 1)):
            ok = (n + q >= 0) & (n + q < m)
            Hd[:, n[ok] + q, n[ok]] = h[:, iq, n[ok]]
        # H_jk[n + q, n] = exp(2 pi i q a_k / L) h_q^(a_j - a_k)
        p = np.arange(m)
        ph = np.exp(2j * math.pi * np.multiply.outer(self.offsets, p) / self.track.L)
        return Hd[self.index] * ph[None, :, :, None] * ph.conj()[None, :, None, :]

    # -- files ----------------------------------------------------------------------------
    def header(self):
        return dict(format_version=FORMAT_VERSION, kind=KIND, track=self.track.to_dict(),
                    track_digest=self.track.digest(), offsets=self.offsets.tolist(),
                    speeds=self.speeds.tolist(), n_mu=self.n_mu, band=self.band,
                    lambda_min=self.lambda_min, f_max=self.f_max, meta=self.meta)

    def save(self, path):
        arrays = {f'row_{i}': r for i, r in enumerate(self.rows)}
        return write_table_file(path, self.header(), pm=self.pm, **arrays)

    @classmethod
    def load(cls, path, *, track=None, offsets=None):
        arrays, h = read_table_file(path, ['pm'])
        if h.get('kind') != KIND or h.get('format_version') != FORMAT_VERSION:
            raise TableError(f'{path}: not a roughness table of format {FORMAT_VERSION} '
                             f'(kind {h.get("kind")!r}, format {h.get("format_version")})')
        tr = TrackParams.from_dict(h['track'])
        if tr.digest() != h['track_digest']:
            raise TableError(f'{path}: the track parameters do not match their digest')
        if track is not None and track.digest() != tr.digest():
            raise TableError(f'{path}: built for another track')
        if offsets is not None and not np.allclose(offsets, h['offsets'], atol=1e-9):
            raise TableError(f'{path}: built for wheelsets at {h["offsets"]} m, not at '
                             f'{list(np.asarray(offsets, dtype=float))} m')
        rows = []
        for i in range(len(h['speeds'])):
            if f'row_{i}' not in arrays:
                raise TableError(f'{path}: missing row {i}')
            rows.append(arrays[f'row_{i}'])
        return cls(track=tr, offsets=np.array(h['offsets']), speeds=np.array(h['speeds']),
                   n_mu=int(h['n_mu']), band=int(h['band']), lambda_min=float(h['lambda_min']),
                   f_max=h['f_max'], rows=rows, pm=arrays['pm'], meta=h['meta'])


def table_key(track, offsets, speeds, *, n_mu, band, lambda_min, f_max, settings):
    """SHA-256 (hex) of a table request (also the cache name)."""
    doc = dict(kind=KIND, format=FORMAT_VERSION, code=code_version(),
               track=track.digest(), offsets=[round(float(a), 9) for a in offsets],
               speeds=[round(float(v), 9) for v in speeds], n_mu=n_mu, band=band,
               lambda_min=lambda_min, f_max=f_max, quadrature=dataclasses.asdict(settings))
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


def build_roughness_table(track, offsets, *, speeds=None, n_mu=DEFAULT_N_MU, band=DEFAULT_BAND,
                          lambda_min=DEFAULT_LAMBDA_MIN, f_max=DEFAULT_F_MAX, settings=None,
                          workers=None, progress=None):
    """Compute a :class:`RoughnessTable` (module docstring); ``progress(done, total)``.

    Parameters
    ----------
    track : TrackParams
    offsets : array_like
        Wheelset offsets (m from wheelset 1; [0] for one wheelset).
    speeds : array_like, optional
        Grid speeds, m/s (default :data:`DEFAULT_SPEEDS_KMH`); the lowest is the crossover.
    """
    t0 = time.perf_counter()
    speeds = np.asarray([v / 3.6 for v in DEFAULT_SPEEDS_KMH] if speeds is None else speeds,
                        dtype=float)
    if speeds.size == 0 or np.any(speeds <= 0) or np.any(np.diff(speeds) <= 0):
        raise ValueError('table speeds must be > 0 and increasing')
    settings = settings or QuadratureSettings(rtol=DEFAULT_RTOL)
    offsets = np.asarray(offsets, dtype=float)
    diffs = tuple(offset_differences(offsets)[0].tolist())
    L = track.L
    tops = [int(math.ceil(kappa_max(v, L, lambda_min, f_max, band))) for v in speeds]
    jobs = [(track, float(v), l / n_mu, top, diffs, band, settings)
            for v, top in zip(speeds, tops) for l in range(n_mu)]
    f_pm = speeds[0] / lambda_min + (2 * band + 2) * speeds[0] / L
    pm_f = PM_DF * np.arange(int(math.ceil(f_pm / PM_DF)) + 4)
    pm_jobs = [(track, float(f), diffs, band, settings) for f in pm_f]
    total = len(jobs) + len(pm_jobs)
    done = [0]

    def tick(n):
        if progress:
            progress(done[0] + n, total)

    results = parallel_map(_row_job, jobs, workers=workers, progress=tick)
    done[0] = len(jobs)
    pm_res = parallel_map(_pm_job, pm_jobs, workers=workers, progress=tick)
    rows = []
    errs = []
    for i, top in enumerate(tops):
        part = results[i * n_mu:(i + 1) * n_mu]
        n_d, nb, n_col = part[0][0].shape
        row = np.zeros((n_d, nb, n_col * n_mu), dtype=complex)
        for l, (val, err, *_) in enumerate(part):
            row[:, :, l::n_mu] = val
            errs.append(err)
        rows.append(row)
    pm = np.stack([r[0] for r in pm_res], axis=-1)
    meta = dict(fst_ros_version=running_version(), build_seconds=time.perf_counter() - t0,
                quadrature=dataclasses.asdict(settings), max_quadrature_error=float(max(errs)),
                n_nodes=int(sum(r[2] for r in results) + sum(r[2] for r in pm_res)),
                cpu_seconds=float(sum(r[3] for r in results + pm_res)),
                worker_peak_mb=float(max(r[4] for r in results + pm_res)),
                table_key=table_key(track, offsets, speeds, n_mu=n_mu, band=band,
                                    lambda_min=lambda_min, f_max=f_max, settings=settings))
    return RoughnessTable(track=track, offsets=offsets, speeds=speeds, n_mu=n_mu, band=band,
                          lambda_min=float(lambda_min), f_max=f_max, rows=rows, pm=pm,
                          meta=meta)


def cached_roughness_table_path(track, offsets, *, speeds=None, n_mu=DEFAULT_N_MU,
                                band=DEFAULT_BAND, lambda_min=DEFAULT_LAMBDA_MIN,
                                f_max=DEFAULT_F_MAX, settings=None):
    """Path where the roughness table of this request is cached (it may not exist yet): a
    prefix of :func:`table_key` under :func:`fst_ros.vehicle.cache.cache_dir`."""
    from fst_ros.vehicle.cache import cache_dir
    settings = settings or QuadratureSettings(rtol=DEFAULT_RTOL)
    speeds = np.asarray([v / 3.6 for v in DEFAULT_SPEEDS_KMH] if speeds is None else speeds,
                        dtype=float)
    key = table_key(track, offsets, speeds, n_mu=n_mu, band=band, lambda_min=lambda_min,
                    f_max=f_max, settings=settings)
    return cache_dir() / f'b_{key[:20]}.npz'


def get_or_build_roughness_table(track, offsets, *, path=None, speeds=None, n_mu=DEFAULT_N_MU,
                                 band=DEFAULT_BAND, lambda_min=DEFAULT_LAMBDA_MIN,
                                 f_max=DEFAULT_F_MAX, settings=None, workers=None,
                                 progress=None, log=print):
    """Load a roughness table (``path``, or the cache entry of this request under
    :func:`fst_ros.vehicle.cache.cache_dir`) or build and save it; returns (table, path).

    A file named by the user must match the track and offsets (TableError otherwise); a
    cached file must also record the request's key, else it is rebuilt.
    """
    settings = settings or QuadratureSettings(rtol=DEFAULT_RTOL)
    speeds_ = np.asarray([v / 3.6 for v in DEFAULT_SPEEDS_KMH] if speeds is None else speeds,
                         dtype=float)
    key = table_key(track, offsets, speeds_, n_mu=n_mu, band=band, lambda_min=lambda_min,
                    f_max=f_max, settings=settings)
    cached = path is None
    path = cached_roughness_table_path(track, offsets, speeds=speeds_, n_mu=n_mu, band=band,
                                       lambda_min=lambda_min, f_max=f_max,
                                       settings=settings) if cached else path

    def build():
        return build_roughness_table(track, offsets, speeds=speeds_, n_mu=n_mu, band=band,
                                     lambda_min=lambda_min, f_max=f_max, settings=settings,
                                     workers=workers, progress=progress)
    if not cached:
        table = RoughnessTable.load(path, track=track, offsets=offsets)
        log(f'loaded {path}: {table.describe()}')
        return table, path
    return load_or_build(path, cached=True, key=key,
                         load=lambda p: RoughnessTable.load(p, track=track, offsets=offsets),
                         build=build, log=log)
