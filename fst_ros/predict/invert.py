"""The force on the tunnel invert in the predictor: the loaded slabs of an update, the invert
table's set-up, and its /diagnostics status.

With ``invert.enabled`` every prediction on floating slab also gives the force each loaded
slab puts on the invert (:class:`InvertLoad`), from the passage curves of
:mod:`fst_ros.invert.online` at the speed of the online solver's current solution: slab j of
a layout section (chainage ``[joint_m + j L, joint_m + (j + 1) L)``, belonging to the
section that holds its midpoint) is *loaded* when the position of wheelset 1 from its left
joint lies in the table's support at that speed (``|F| >= REACH_TOL`` of the largest static
wheelset load; about 20 m ahead of wheelset 1 to tens of metres behind the last wheelset).
The total is the sum over the loaded slabs (the force on the floating-slab part of the
invert under the train); on one section it equals the exact total-invert force to the
table's closure error, which /diagnostics reports. Only the smooth rail is included (static
loads and the slab-joint excitation): the roughness part of a rough section is not.

Travel towards decreasing chainage is the mirrored problem (as the online solver): the
vehicle moving in +x with its wheelsets in reverse order, the leading wheelset n at
``x_1 + a_n``, slab j's position ``joint + (j + 1) L - (x_1 + a_n)`` from its (mirrored)
left joint. Units: N (down on the invert positive), m, m/s.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from fst_ros.invert.online import (REACH_TOL, InvertTable, cached_invert_table_path,
                                   get_or_build_invert_table, s_grid_start, save_merged)
from fst_ros.paramset import ParameterError
from fst_ros.vehicle.grid import TableError

OK, WARN = 0, 1
STATUS_NAME = 'invert'   #: the task; the engine prefixes the node's name
PARTS = 'static + parametric (slab joints); roughness not included'


@dataclass
class InvertLoad:
    """The loaded slabs of one prediction, in increasing chainage; and the same slabs in the
    fixed slots of :func:`slot_window` (index k_hi - k: slot k, k slabs ahead of the leading
    wheelset)."""

    names: tuple                 #: '<section>/<j>' of each slab
    joints: np.ndarray           #: chainage of each slab's lower joint, m (slab: [x, x + L))
    forces: np.ndarray           #: force on the invert, N, downward +
    total: float                 #: their sum, N, downward +
    sections: str                #: the section(s) holding them, ' + ' joined
    slot_names: tuple = ()       #: the fixed names 'slab_<k>', ahead to behind (slot_window)
    slot_forces: np.ndarray | None = None   #: force per slot, N, downward + (0: none loaded)
    slot_joints: np.ndarray | None = None   #: lower joint per slot, m (NaN: none loaded)


@dataclass
class Invert:
    """What the predictor knows about the invert (state 'on' or 'disabled')."""

    state: str
    table: InvertTable | None = None
    source: object = None                  #: the harmonic / train table (lazy speeds)
    path: str = ''
    cached: bool = False                   #: the table lives in the cache (saved on growth)
    lead: float | None = 0.0               #: offset of the leading wheelset in -x travel, m
    totals: dict = field(default_factory=lambda: dict(outputs=0, no_slab=0, computed=0))
    window: dict = field(default_factory=lambda: dict(outputs=0, no_slab=0, computed=0,
                                                      wait_s=0.0))
    last: InvertLoad | None = None
    slots: tuple = (0, -1)                 #: (k_lo, k_hi) of the relative slots (slot_window)
    _exact: tuple | None = None            #: (speed, phase) of the last one-section output
    _name_cache: dict = field(default_factory=dict, repr=False)

    def __post_init__(self):
        if self.table is not None and self.slots == (0, -1):
            self.slots = slot_window(self.table)
        self.slot_names = slot_names(*self.slots)

    def fresh(self):
        """A copy sharing the table with zeroed counters (a second engine)."""
        return Invert(self.state, self.table, self.source, self.path, self.cached, self.lead,
                      slots=self.slots)

    def evaluate(self, layout, x1, speed, v):
        """:class:`InvertLoad` for wheelset 1 at chainage x1 (m), signed input speed (m/s) and
        the solver's speed v (m/s, >= 0); None when no slab is loaded (or in -x travel of a
        vehicle that is not mirror symmetric)."""
        table, L = self.table, self.table.track.L
        if not table.ready(v):                  # lazily: the speeds this one needs
            t0 = time.perf_counter()
            n = table.ensure(v, self.source)
            self.window['wait_s'] += time.perf_counter() - t0
            self.window['computed'] += n
            self.totals['computed'] += n
            if self.cached:
                save_merged(table, self.path)
        lo, hi = table.support(v)
        if speed >= 0.0:
            x_ref, c_lo, c_hi = x1, x1 - hi, x1 - lo
        elif self.lead is None:
            return None
        else:
            x_ref = x1 + self.lead
            c_lo, c_hi = x_ref - L + lo, x_ref - L + hi
        parts, inside = [], True
        for sec in _sections(layout, c_lo, c_hi + L):
            J = sec.joint_m
            j0 = math.ceil((max(c_lo, sec.start_m - 0.5 * L) - J) / L - 1e-9)
            j1 = math.floor((c_hi - J) / L + 1e-9)
            if math.isfinite(sec.end_m):         # slab j belongs where its midpoint is
                j1 = min(j1, math.ceil((sec.end_m - 0.5 * L - J) / L - 1e-9) - 1)
            inside = inside and sec.start_m - 0.5 * L <= c_lo and c_hi < sec.end_m - 0.5 * L
            if j1 >= j0:
                if speed >= 0.0:   # s = x1 - J - j L: increasing s is decreasing j
                    f = table.slab_series(v, x_ref - J - j1 * L, j1 - j0 + 1)[::-1]
                else:              # s = J + (j + 1) L - x_lead
                    f = table.slab_series(v, J + (j0 + 1) * L - x_ref, j1 - j0 + 1)
                parts.append((sec, j0, j1, f))
        if not parts:
            self._count('no_slab')
            self.last = None
            return None
        if len(parts) == 1:
            sec, j0, j1, forces = parts[0]
            load = InvertLoad(self._names(sec.name, j0, j1), sec.joint_m + L * _range(j0, j1),
                              forces, float(forces.sum()), sec.name)
        else:
            forces = np.concatenate([p[3] for p in parts])
            load = InvertLoad(sum((self._names(p[0].name, p[1], p[2]) for p in parts), ()),
                              np.concatenate([p[0].joint_m + L * _range(p[1], p[2])
                                              for p in parts]),
                              forces, float(forces.sum()), ' + '.join(p[0].name for p in parts))
        self._relative(load, x_ref, 1.0 if speed >= 0.0 else -1.0, L)
        self._exact = None
        if inside and len(parts) == 1:          # every loaded slab exists: the exact check
            J = parts[0][0].joint_m
            self._exact = (v, (x_ref - J) % L if speed >= 0.0 else (J - x_ref) % L)
        self._count('outputs')
        self.last = load
        return load

    def _relative(self, load, x_lead, ahead, L):
        """Fill ``load``'s fixed relative slots (:func:`slot_window`): slot k holds the
        loaded slab whose midpoint lies nearest to k L ahead of the leading wheelset at
        ``x_lead`` (m; ``ahead`` +1 in +x travel, -1 in -x); 0 N / NaN where none is. Two
        slabs of sections with offset joint grids can share a slot at a section boundary:
        it carries their summed force and one of their joints."""
        k_lo, k_hi = self.slots
        n = k_hi - k_lo + 1
        k = np.floor(ahead * (load.joints + 0.5 * L - x_lead) / L + 0.5).astype(np.intp)
        idx = k_hi - k                       # slots ordered from ahead to behind
        keep = (idx >= 0) & (idx < n)        # always, by slot_window; kept safe anyway
        joints, forces = load.joints, load.forces
        if not keep.all():
            idx, joints, forces = idx[keep], joints[keep], forces[keep]
        load.slot_names = self.slot_names
        load.slot_forces = np.bincount(idx, weights=forces, minlength=n)
        slot_joints = np.full(n, math.nan)
        slot_joints[idx] = joints
        load.slot_joints = slot_joints

    def _names(self, section, j0, j1):
        """('<section>/<j0>', ..., '<section>/<j1>'), cached (the set changes once a slab)."""
        key = (section, j0, j1)
        names = self._name_cache.get(key)
        if names is None:
            if len(self._name_cache) > 4096:
                self._name_cache.clear()
            names = self._name_cache[key] = tuple(f'{section}/{k}'
                                                  for k in range(j0, j1 + 1))
        return names

    def _count(self, key):
        self.totals[key] += 1
        self.window[key] += 1

    def status(self):
        """(name, level, message, values) for /diagnostics."""
        w = self.window
        if self.state == 'disabled':
            return (STATUS_NAME, OK, 'disabled (invert.enabled false): no invert topics',
                    [('state', 'disabled')])
        t = self.table
        level, notes = OK, [f'force on the invert of the loaded slabs: {PARTS}']
        if w['computed']:
            level = WARN
            notes.append(f'{w["computed"]} invert table speed(s) computed on demand: those '
                         f'updates waited {w["wait_s"]:.2f} s (invert.build startup builds '
                         f'them at start-up)')
        last = self.last
        values = [('state', self.state), ('parts', PARTS), ('table', self.path),
                  ('table_describe', t.describe()),
                  ('speeds_computed', f'{int(t.computed.sum())}/{t.computed.size}'),
                  ('loaded_slabs', str(len(last.names)) if last else '0'),
                  ('sections', last.sections if last else 'none'),
                  ('total_force_N', f'{last.total:.1f}' if last else 'n/a'),
                  ('max_slab_force_N', f'{last.forces.max():.1f}' if last else 'n/a')]
        closure = 'n/a'
        if last is not None and self._exact is not None:
            exact = t.total_force(*self._exact)
            closure = f'{abs(last.total - exact):.2f}'
            values.append(('exact_total_force_N', f'{exact:.1f}'))
        values += [('closure_N', closure), ('reach_tolerance_W', f'{REACH_TOL:g}')]
        values += [(f'{k}_total', str(v)) for k, v in self.totals.items()]
        for k in w:
            w[k] = 0
        w['wait_s'] = 0.0
        return (STATUS_NAME, level, '; '.join(notes), values)


def slot_window(table):
    """(k_lo, k_hi): the relative slots that can hold a loaded slab of ``table``.

    Slot k is the slab whose midpoint lies nearest to k L ahead of the leading wheelset (L =
    slab length; k > 0 ahead in the travel direction, 0 the slab under it, k < 0 behind).
    A loaded slab's position s of the leading wheelset from its (mirrored) lower joint lies
    in the table's s grid [s0, s_end], and its midpoint is L/2 - s ahead of that wheelset:
    k = round(1/2 - s / L), in both directions. The window is fixed for the table (the same
    names in every message); k_hi depends only on L (the grid starts
    :data:`~fst_ros.invert.online.AHEAD_M` ahead: 6 for 6 m slabs), so slab_+0 keeps its
    index (k_hi) whatever the speed range or train.
    """
    L = table.track.L
    s0, s1 = table.s0, table.s0 + table.ds * (table.n_s - 1)
    return _round(0.5 - s1 / L), _round(0.5 - s0 / L)


def first_slot(L):
    """k_hi of :func:`slot_window` for slab length ``L`` (m): the index of 'slab_+0' in
    invert/slab_forces_relative (6 for 6 m slabs), whatever the table's speeds or train."""
    return _round(0.5 - s_grid_start(L) / L)


def slot_names(k_lo, k_hi):
    """('slab_<k>', ...) from ahead to behind: 'slab_+6', ..., 'slab_+0', 'slab_-1', ..."""
    return tuple(f'slab_{k:+d}' for k in range(k_hi, k_lo - 1, -1))


def _round(u):
    """floor(u + 1/2) as int: the slot rule of :meth:`Invert._relative`."""
    return int(math.floor(u + 0.5))


def _range(j0, j1):
    """np.arange(j0, j1 + 1) as floats."""
    return np.arange(j0, j1 + 1, dtype=float)


def _sections(layout, lo, hi):
    """The layout sections overlapping [lo, hi] (m); floating slab everywhere: one."""
    if layout.sections is None:
        return [layout.locate(0.5 * (lo + hi))]
    return [s for s in layout.sections if s.start_m <= hi and s.end_m >= lo]


def check_invert(params):
    """Read ``invert.table_file`` (when enabled) before any table is built, so that a
    missing or corrupt one fails at once (ParameterError, one line); its source is verified
    later (:func:`load_invert`)."""
    path = params['invert.table_file']
    if params['invert.enabled'] and path:
        try:
            InvertTable.load(path)
        except TableError as exc:
            raise ParameterError(f'invert.table_file {path}: '
                                 f'{str(exc).removeprefix(f"{path}: ")}') from None


def build_at_startup(params, live):
    """True when ``invert.build`` asks for the whole table at start-up (module doc)."""
    mode = params['invert.build']
    return mode == 'startup' or (mode == 'auto' and live)


def load_invert(params, table, *, live=False, log=print, progress=None):
    """:class:`Invert` for the node parameters and the harmonic / train ``table``;
    ParameterError (one line) for an unusable ``invert.table_file``.

    ``invert.build`` ``startup`` builds every missing speed now (in parallel, with
    ``progress(done, total)``); ``lazy`` computes each when a prediction first needs it
    (:meth:`Invert.evaluate`) and saves it in the cache; ``auto``: startup for the ``live``
    node (an update that waited on a quadrature would be answered late on the node's clock,
    which changes what the input checks see), lazy offline (the replay's clock is the bag's:
    the outputs are the same either way).
    """
    if not params['invert.enabled']:
        return Invert('disabled')
    path = params['invert.table_file'] or None
    try:
        inv, where = get_or_build_invert_table(
            table, path=path, complete=build_at_startup(params, live),
            workers=params.get('table_workers') or None, progress=progress, log=log)
    except TableError as exc:
        msg = str(exc).removeprefix(f'{path}: ')
        raise ParameterError(f'invert.table_file {path}: {msg}; build it with '
                             f'fst_ros.invert.online.get_or_build_invert_table for this '
                             f'harmonic table, or leave it empty to use the cache') from None
    model = getattr(table, 'model', None)
    lead = 0.0
    if model is not None:
        try:
            lead = float(model.offsets[model.reversed_order()[0]])
        except ValueError:
            lead = None
    cached = path is None and str(where) == str(cached_invert_table_path(table))
    log(f'invert: {inv.describe()} ({"cache" if cached else "file"} {where})')
    return Invert('on', inv, table, str(where), cached, lead)
