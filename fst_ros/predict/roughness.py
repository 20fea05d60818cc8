"""Rail roughness in the predictor: the layout's profiles, their precomputed sections, the
roughness part of an update and its /diagnostics status.

A layout section may name its measured rail profile (``roughness_file``, a
``chainage_m,roughness_m`` CSV in track chainage; :mod:`fst_ros.track.layout`). With
``roughness.enabled`` the predictor then loads or builds (in the table cache) the roughness
table of the vehicle's wheelset offsets (:mod:`fst_ros.roughness.table`) and, for every such
section, its :class:`~fst_ros.roughness.online.SectionRoughness` for both directions of travel
(forward: the profile with the section's joint; backward: the mirrored profile with the joint
at ``-joint_m``). At every update the roughness part of each wheelset (force N, rail
displacement m) is interpolated from them (:class:`~fst_ros.roughness.online.RoughnessMap`)
and added to the smooth-rail prediction: the published force is the **total** = static +
parametric (slab joints) + roughness, the rail displacement likewise (the system is linear).
The parts of two rough sections whose stretches overlap under the train add.

Conventions (:mod:`fst_ros.roughness`): roughness positive downward, ``z = y_rail + r``; every
wheelset sees the same profile at its own chainage. Units: N, m, m/s.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from fst_ros.paramset import ParameterError
from fst_ros.roughness.online import (RoughnessMap, get_or_build_section, mirrored_profile,
                                      section_speeds)
from fst_ros.roughness.profile import ProfileError, read_profile_csv
from fst_ros.roughness.quasi_steady import RoughnessDecayTime
from fst_ros.roughness.table import RoughnessTable, get_or_build_roughness_table
from fst_ros.vehicle.grid import TableError
from fst_ros.vehicle.train import VehicleModel

OK, WARN = 0, 1
STATUS_NAME = 'roughness'   #: the task; the engine prefixes the node's name


@dataclass
class RoughnessTotal:
    """The roughness part of one update, summed over the sections covering the vehicle."""

    force: np.ndarray             #: (n_w,) N, compressive +
    rail: np.ndarray              #: (n_w,) m, downward +
    section: str                  #: covering section name(s), ' + ' joined
    quasi_steady_error: float     #: N, |a| tau max |dF/dv|
    below_grid: bool              #: below the lowest grid speed: v^2-scaled estimate


@dataclass
class Roughness:
    """What the predictor knows about roughness (state 'on', 'none' or 'disabled')."""

    state: str
    maps: list = field(default_factory=list)       #: [(Section, RoughnessMap)]
    table_path: str = ''
    table_text: str = ''
    sources: dict = field(default_factory=dict)    #: section name -> 'built in ...' / 'loaded'
    speeds: tuple = (math.nan, math.nan)           #: (lowest, highest) grid speed, m/s
    rms: dict = field(default_factory=dict)        #: section -> max rms force over grid, N
    totals: dict = field(default_factory=lambda: dict(outputs=0, below_grid=0, above_grid=0))
    window: dict = field(default_factory=lambda: dict(outputs=0, below_grid=0, above_grid=0))
    last: RoughnessTotal | None = None

    @property
    def nbytes(self):
        """Memory of every precomputed section, bytes."""
        return sum(m.nbytes for _, m in self.maps)

    def set_tau(self, tau):
        """Override the decay time of the quasi-steady error: a float (s) or a callable
        tau(speed) (default, from :func:`load_roughness`: the modes the roughness band
        excites, :class:`~fst_ros.roughness.quasi_steady.RoughnessDecayTime`)."""
        for _, m in self.maps:
            m.tau = tau if callable(tau) else float(tau)

    def fresh(self):
        """A copy sharing the precomputed maps (read-only) with zeroed counters: a second
        engine on the same layout and tables without loading them again."""
        return Roughness(self.state, self.maps, self.table_path, self.table_text,
                         dict(self.sources), self.speeds, dict(self.rms))

    def _count(self, key):
        self.totals[key] += 1
        self.window[key] += 1

    def _covered(self, x1, speed):
        """True when some section's stretch holds the vehicle (the speed aside)."""
        for _, m in self.maps:
            for name, (fwd, bwd) in m.sections.items():
                sec = fwd if speed >= 0.0 else bwd
                x = x1 if speed >= 0.0 else -(x1 + m.offsets[-1])
                if sec is not None and sec.covers(x):
                    return True
        return False

    def evaluate(self, x1, speed, accel):
        """:class:`RoughnessTotal` for wheelset 1 at chainage x1 (m), signed speed (m/s) and
        filtered acceleration (m/s^2); None off every rough stretch or above the grid."""
        self.last = None
        if not self.maps:
            return None
        if abs(speed) > self.speeds[1]:
            if self._covered(x1, speed):
                self._count('above_grid')
            return None
        parts = [p for p in (m.evaluate(x1, speed, accel) for _, m in self.maps)
                 if p is not None]
        if not parts:
            return None
        total = RoughnessTotal(parts[0].force, parts[0].rail, parts[0].section,
                               parts[0].quasi_steady_error, parts[0].below_grid)
        for p in parts[1:]:
            total.force = total.force + p.force
            total.rail = total.rail + p.rail
            total.section += f' + {p.section}'
            total.quasi_steady_error += p.quasi_steady_error
            total.below_grid |= p.below_grid
        self._count('outputs')
        if total.below_grid:
            self._count('below_grid')
        self.last = total
        return total

    # -- diagnostics ----------------------------------------------------------------------
    def status(self, weight, out):
        """(name, level, message, values) for /diagnostics; ``weight`` (N) scales the error,
        ``out`` is the last Output (or None)."""
        w = self.window
        level, notes = OK, []
        if self.state == 'disabled':
            notes.append('disabled (roughness.enabled false): static + parametric only')
        elif self.state == 'none':
            notes.append('none: no roughness map (no layout section names a roughness_file)')
        else:
            notes.append(f'roughness map of section(s) {", ".join(self.rms)}')
            if w['above_grid']:
                level = WARN
                notes.append(f'{w["above_grid"]} output(s) on a rough section above '
                             f'{self.speeds[1] * 3.6:.1f} km/h (the roughness grid): '
                             f'roughness part omitted')
            if w['below_grid']:
                notes.append(f'{w["below_grid"]} output(s) below {self.speeds[0] * 3.6:.1f} '
                             f'km/h: roughness part estimated (scaled as v^2)')
        last = self.last if out is not None and out.roughness_section else None
        values = [('state', self.state),
                  ('included', last.section if last is not None else 'none'),
                  ('quasi_steady_error_W',
                   f'{last.quasi_steady_error / weight:.2e}' if last is not None else '0'),
                  ('memory_MB', f'{self.nbytes / 1e6:.2f}')]
        if self.state == 'on':
            values += [('table', self.table_path), ('table_describe', self.table_text),
                       ('speeds_kmh', f'{self.speeds[0] * 3.6:.2f} .. '
                                      f'{self.speeds[1] * 3.6:.2f}')]
            values += [(f'source_{name}', text) for name, text in self.sources.items()]
            values += [(f'rms_force_N_{name}', f'{rms:.1f}') for name, rms in self.rms.items()]
        values += [(f'{k}_total', str(v)) for k, v in self.totals.items()]
        for k in w:
            w[k] = 0
        return (STATUS_NAME, level, '; '.join(notes), values)


def parts_text(out, roughness):
    """Which parts an Output includes: 'static' (off slab), 'static + parametric', or
    'static + parametric + roughness (section)'; why not roughness when it is not."""
    if not out.section:
        return 'static (off floating slab)'
    text = 'static + parametric'
    if out.roughness_section:
        return f'{text} + roughness ({out.roughness_section})'
    why = ('no roughness map' if roughness is None or roughness.state == 'none'
           else 'disabled' if roughness.state == 'disabled' else 'off the rough stretches')
    return f'{text} (roughness: none, {why})'



# ---------------------------------------------------------------------------------------------
# set-up: profiles, table, sections


def _throttled(log, what):
    state = {'t': 0.0}

    def progress(done, total):
        if time.monotonic() - state['t'] > 2.0 or done == total:
            state['t'] = time.monotonic()
            log(f'building {what}: {done}/{total}')
    return progress


def read_section_profile(section, span_tol=None):
    """The section's RoughnessProfile, checked to lie inside the section (ParameterError)."""
    try:
        prof = read_profile_csv(section.roughness_file)
    except ProfileError as exc:
        raise ParameterError(f'section {section.name!r}: roughness_file '
                             f'{section.roughness_file}: {exc}') from None
    lo, hi = prof.x0, prof.x0 + prof.dx * (prof.r.size - 1)
    tol = prof.dx if span_tol is None else span_tol
    if lo < section.start_m - tol or hi > section.end_m + tol:
        raise ParameterError(f'section {section.name!r}: roughness_file '
                             f'{section.roughness_file}: the profile spans {lo:g} .. {hi:g} m, '
                             f'outside the section [{section.start_m:g}, {section.end_m:g}) m '
                             f'(chainage_m is track chainage)')
    return prof


def check_profiles(params, layout):
    """Read every roughness_file of the layout (when roughness.enabled), so that a bad one
    fails at once, before any table is built; ParameterError (one line) otherwise."""
    if params['roughness.enabled']:
        for sec in layout.sections or ():
            if sec.roughness_file:
                read_section_profile(sec)


def usable_speeds(table, lambda_min):
    """The section speed grid (m/s) up to the highest speed the table serves with four rows
    (a small table cannot serve the band at its top speeds)."""
    L = table.track.L
    ok = []
    for v in section_speeds(table.speeds[-1]):
        kt = L / lambda_min
        if table.f_max is not None:
            kt = min(kt, table.f_max * L / v)
        try:
            table.band_at(v, np.array([kt + table.band + 2]))
        except ValueError:
            break
        ok.append(v)
    if len(ok) < 4:
        raise ParameterError(f'roughness table: serves no speed range (at most '
                             f'{3.6 * ok[-1] if ok else 0:.1f} km/h); build a larger one')
    return np.array(ok)


def _load_table(params, track, offsets, log):
    path = params['roughness.table_file']
    lam = params['roughness.lambda_min_m']
    if path:
        try:
            table = RoughnessTable.load(path, track=track, offsets=offsets)
        except TableError as exc:
            msg = str(exc).removeprefix(f'{path}: ')
            raise ParameterError(f'roughness.table_file {path}: {msg}; build it with '
                                 f'fst_ros.roughness.table.build_roughness_table for these '
                                 f'wheelset offsets, or leave it empty to use the cache') from None
        log(f'loaded {path}: {table.describe()}')
        return table, str(path)
    table, path = get_or_build_roughness_table(
        track, offsets, lambda_min=lam, workers=params.get('table_workers') or None,
        progress=_throttled(log, 'the roughness table (receptance rows)'), log=log)
    return table, str(path)


def load_roughness(params, layout, table, *, log=print, speed_band=None):
    """:class:`Roughness` for the node parameters, the layout and the harmonic or train
    ``table`` (its track and vehicle); ParameterError on a bad profile or table file.

    ``speed_band`` (lo, hi) m/s, optional: keep only the section grid speeds in it (plus
    one on each side; at least four) -- fewer speeds to precompute, for tests and
    benchmarks that drive a known speed range; the roughness part is then omitted above the
    band (as above the grid) and v^2-scaled below it. The node uses the whole grid.

    The quasi-steady error of the roughness part uses the decay time of the modes the
    roughness band excites at the current speed (:class:`RoughnessDecayTime`), not the
    vehicle's slowest mode (below the band)."""
    from fst_ros.vehicle.cache import cache_dir
    rough = [s for s in (layout.sections or ()) if s.roughness_file]
    if not params['roughness.enabled']:
        if rough:
            log('roughness.enabled is false: the roughness files of the layout are ignored')
        return Roughness('disabled')
    if not rough:
        return Roughness('none')
    lam_max = params['roughness.lambda_max_m']
    profiles = [(s, read_section_profile(s)) for s in rough]
    model = table.model if hasattr(table, 'model') else VehicleModel.from_params(table.vehicle)
    track = table.track
    rtable, path = _load_table(params, track, model.offsets, log)
    lam_min = max([rtable.lambda_min] + [p.nyquist_wavelength for _, p in profiles])
    if lam_max <= lam_min:
        raise ParameterError(f'parameter roughness.lambda_max_m ({lam_max:g} m) must exceed '
                             f'the shortest wavelength {lam_min:g} m')
    speeds = usable_speeds(rtable, lam_min)
    if speed_band is not None:
        lo = max(int(np.searchsorted(speeds, speed_band[0])) - 1, 0)
        hi = max(int(np.searchsorted(speeds, speed_band[1], side='right')) + 1, lo + 4)
        speeds = speeds[lo:hi]
    tau = RoughnessDecayTime(track, model, lambda_min=lam_min, lambda_max=lam_max,
                             f_max=rtable.f_max)
    try:
        perm = model.reversed_order()
    except ValueError:
        perm = None
    out = Roughness('on', table_path=path, table_text=rtable.describe(),
                    speeds=(float(speeds[0]), float(speeds[-1])))
    cache = cache_dir()
    for sec, prof in profiles:
        t0 = time.perf_counter()
        lines = []

        def note(text):
            lines.append(text)
            log(text)
        kw = dict(cache=cache, speeds=speeds, lambda_max=lam_max, log=note,
                  progress=_throttled(log, f'roughness section {sec.name!r} (speeds)'))
        fwd = get_or_build_section(track, model, prof, rtable, name=sec.name,
                                   joint=sec.joint_m, **kw)
        bwd = None if perm is None else get_or_build_section(
            track, model, mirrored_profile(prof), rtable, name=sec.name,
            joint=-sec.joint_m, **kw)
        kind = 'built' if any(t.startswith('built') for t in lines) else 'loaded'
        out.sources[sec.name] = (f'{kind} in {time.perf_counter() - t0:.1f} s '
                                 f'({"both directions" if bwd else "forward only"})')
        out.rms[sec.name] = float(fwd.rms.max())
        out.maps.append((sec, RoughnessMap({sec.name: (fwd, bwd)}, model.offsets,
                                           perm if perm is not None else [0], tau)))
    log(f'roughness: {len(out.maps)} section(s), {out.nbytes / 1e6:.1f} MB, '
        f'{speeds[0] * 3.6:.1f} .. {speeds[-1] * 3.6:.1f} km/h')
    return out
