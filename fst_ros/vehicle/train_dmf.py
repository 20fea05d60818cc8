"""Dynamic magnification factor of every wheelset of a train against speed (``fst-dmf --train``).

The train's counterpart of :mod:`fst_ros.vehicle.dmf`. At each speed the whole train is
solved by harmonic balance (:func:`fst_ros.vehicle.train_coupling.solve_train`, every wheelset
coupled through the track) from the offset receptances H_d(v) of one quadrature pass for all
wheelset offsets: read from a :class:`~fst_ros.vehicle.train_table.TrainTable` (its cubic
Hermite interpolant, exact at its grid speeds) or computed directly at the requested speeds.
The DMF of wheelset j is its max and min contact force over one slab period divided by its
static load W_j.

The isolated-wheelset estimate is the single-wheel harmonic balance
(:func:`fst_ros.vehicle.coupling.solve_periodic`) of
:meth:`~fst_ros.vehicle.params.TrainParams.equivalent_half_vehicle` on the same track, from
the same pass: its receptance is the offset receptance at d = 0 (the single-wheel integral).

Resonance speeds are where a multiple n of the slab-passing frequency v / L meets a natural
frequency: the car's own modes on held wheelsets (:func:`car_modes`: body bounce and pitch,
bogie bounce and pitch) and the wheelset on the track (:func:`track_modes`).

Units: m/s, m, N, Hz; DMF dimensionless; contact force compressive positive.
"""
from __future__ import annotations

import math

import numpy as np

from fst_ros.track.cross import assemble, offset_differences
from fst_ros.track.sweep import receptance_sweep
from fst_ros.vehicle.coupling import solve_periodic
from fst_ros.vehicle.coupling import truncation_errors as single_truncation_errors
from fst_ros.vehicle.dmf import resonance_speeds, vehicle_track_resonances
from fst_ros.vehicle.params import TrainParams
from fst_ros.vehicle.train import VehicleModel
from fst_ros.vehicle.train_coupling import delta_S, solve_train, truncation_errors
from fst_ros.vehicle.train_table import choose_S

#: natural frequencies closer than this (relative) are one line on a figure
FREQUENCY_MERGE = 5e-3


def isolated_half_vehicle(train):
    """The single-wheel comparison vehicle: the equivalent half vehicle of a train
    (:meth:`TrainParams.equivalent_half_vehicle`), or the half vehicle itself."""
    params = VehicleModel.from_params(train).params
    return params.equivalent_half_vehicle() if isinstance(params, TrainParams) else params


def _offset_receptances(track, model, speeds, table, S, tol, settings, workers, progress):
    """(H_d (n_v, n_d, m, m) m/N, S, differences, index) at the speeds (m/s)."""
    diffs, index = offset_differences(model.offsets)
    if table is not None:
        table.verify(track, model)
        top = table.max_speed * (1 + 1e-12)
        if speeds.size and (speeds.min() < 0 or speeds.max() > top):
            raise ValueError(f'speeds {speeds.min() * 3.6:g}-{speeds.max() * 3.6:g} km/h '
                             f'outside the table grid 0-{table.max_speed * 3.6:g} km/h')
        Hd = np.empty((speeds.size,) + table.H_d.shape[1:], dtype=complex)
        for k, v in enumerate(speeds):
            Hd[k] = table.offset_receptances(v)
            if progress:
                progress(k + 1)
        return Hd, table.S, table.differences, table.index
    if S in (None, 'auto'):
        positive = speeds[speeds > 0]
        S = choose_S(track, model, np.sort(positive), tol, settings=settings,
                     workers=workers)[0] if positive.size else 2
    Hd, _, _, conv = receptance_sweep(track, speeds, int(S), settings=settings,
                                      workers=workers, progress=progress, differences=diffs)
    if not conv.all():
        raise RuntimeError(f'receptance quadrature did not converge at '
                           f'{speeds[~conv] * 3.6} km/h')
    return Hd, int(S), diffs, index


def train_dmf_curves(track, train, speeds, *, table=None, S='auto', tol=1e-4, settings=None,
                     workers=None, progress=None):
    """Per-wheelset DMF of a train and the isolated-wheelset estimate at every speed.

    Parameters
    ----------
    track : TrackParams
    train : TrainParams, VehicleParams or VehicleModel
    speeds : array_like, shape (n_v,)
        m/s, >= 0.
    table : TrainTable, optional
        Built for this track and train (verified; ``speeds`` within its grid): H_d(v) from its
        interpolant (exact at grid speeds), S its own. None: one quadrature pass per speed.
    S : int or 'auto'
        Harmonics without a table; 'auto' chooses S for ``tol``
        (:func:`fst_ros.vehicle.train_table.choose_S`).
    tol : float
        Force truncation tolerance (fraction of the largest static load) of 'auto'.
    settings : QuadratureSettings, optional
    workers : int, optional
        Processes of the direct passes (default: all CPUs).
    progress : callable, optional
        ``progress(done)``: speeds finished.

    Returns
    -------
    dict
        'speeds' (n_v,) m/s; 'dmf_max', 'dmf_min' (n_w, n_v): max / min contact force over
        one slab period / static load; 'loss_of_contact' (n_w, n_v) bool (the min force <= 0:
        linear contact invalid); 'truncation' (n_v,): estimated force truncation error / max
        static load (the change when the top quarter of the harmonics is dropped);
        'isolated_dmf_max', 'isolated_dmf_min', 'isolated_truncation' (n_v,): the same for the
        isolated-wheelset estimate (its truncation error / its weight); 'static_loads' (n_w,)
        N; 'half_vehicle': the VehicleParams of the estimate; 'S'.
    """
    model = VehicleModel.from_params(train)
    speeds = np.atleast_1d(np.asarray(speeds, dtype=float))
    if speeds.size and not (np.isfinite(speeds).all() and speeds.min() >= 0):
        raise ValueError('speeds must be finite and >= 0 m/s')
    Hd, S, diffs, index = _offset_receptances(track, model, speeds, table, S, tol, settings,
                                              workers, progress)
    half = isolated_half_vehicle(model)
    i0 = int(np.argmin(np.abs(diffs)))
    L = track.L
    n_w, n_v = model.n_wheelsets, speeds.size
    out = {k: np.zeros((n_w, n_v)) for k in ('dmf_max', 'dmf_min')}
    out['loss_of_contact'] = np.zeros((n_w, n_v), dtype=bool)
    for k in ('truncation', 'isolated_dmf_max', 'isolated_dmf_min', 'isolated_truncation'):
        out[k] = np.zeros(n_v)
    lower = [S - delta_S(S)] if S > 1 else []
    for k, v in enumerate(speeds):
        H = assemble(Hd[k], index, model.offsets, L)
        sol = solve_train(model, H, v, L)
        d = sol.dmf()
        out['dmf_max'][:, k], out['dmf_min'][:, k] = d[:, 0], d[:, 1]
        out['loss_of_contact'][:, k] = d[:, 1] <= 0.0
        out['truncation'][k] = truncation_errors(model, H, v, L, lower)[0] if lower else 0.0
        iso = solve_periodic(half, Hd[k, i0], v, L)
        out['isolated_dmf_max'][k], out['isolated_dmf_min'][k] = iso.dmf()
        out['isolated_truncation'][k] = (single_truncation_errors(half, Hd[k, i0], v, L,
                                                                  lower)[0] if lower else 0.0)
    out.update(speeds=speeds, static_loads=model.static_loads.copy(), half_vehicle=half, S=S)
    return out


def train_period_forces(track, train, speeds, *, table=None, S='auto', tol=1e-4, n_phase=241,
                        settings=None, workers=None):
    """Contact force of every wheelset over one slab period at each speed.

    Parameters as :func:`train_dmf_curves`; ``n_phase`` phase points from 0 to L inclusive.

    Returns
    -------
    dict
        'speeds' (n_v,) m/s; 'phase' (n_phase,): slab phase s of wheelset 1, m (0..L);
        'wheelset_phase' (n_w, n_phase): each wheelset's own slab phase, m (0 <= . < L);
        'force' (n_v, n_w, n_phase): contact force, N (compressive positive);
        'static_loads' (n_w,) N; 'truncation' (n_v,) (as in :func:`train_dmf_curves`); 'S'.
    """
    model = VehicleModel.from_params(train)
    speeds = np.atleast_1d(np.asarray(speeds, dtype=float))
    if speeds.size and not (np.isfinite(speeds).all() and speeds.min() >= 0):
        raise ValueError('speeds must be finite and >= 0 m/s')
    Hd, S, _, index = _offset_receptances(track, model, speeds, table, S, tol, settings,
                                          workers, None)
    L = track.L
    s = np.linspace(0.0, L, int(n_phase))
    force = np.zeros((speeds.size, model.n_wheelsets, s.size))
    trunc = np.zeros(speeds.size)
    for k, v in enumerate(speeds):
        H = assemble(Hd[k], index, model.offsets, L)
        force[k] = solve_train(model, H, v, L).contact_force(s)
        trunc[k] = (truncation_errors(model, H, v, L, [S - delta_S(S)])[0] if S > 1 else 0.0)
    return dict(speeds=speeds, phase=s, wheelset_phase=np.mod(np.add.outer(model.offsets, s), L),
                force=force, static_loads=model.static_loads.copy(), truncation=trunc, S=S)


def _merge(modes):
    """Sorted (f, label) with equal labels at (relatively) equal frequencies merged."""
    out = []
    for f, label in sorted(modes):
        if out and out[-1][1] == label and abs(f - out[-1][0]) <= FREQUENCY_MERGE * f:
            continue
        out.append((f, label))
    return out


def car_modes(train):
    """Natural frequencies (Hz) of the cars on held wheelsets, each with a label.

    Every mode of :meth:`VehicleModel.fixed_wheelset_frequencies` is named by the degree of
    freedom holding most of its kinetic energy: 'body bounce', 'body pitch', 'bogie bounce',
    'bogie pitch' (the half vehicle: 'sprung mass'); modes of the same name within
    :data:`FREQUENCY_MERGE` (e.g. the two bogies, identical cars) are listed once.

    Returns
    -------
    list of (float, str)
        (frequency Hz, label), ascending.
    """
    model = VehicleModel.from_params(train)
    asm = model.assembly
    if asm.internal_dofs.size == 0:
        return []
    f, shapes = asm.fixed_contact_modes()
    dofs = [asm.dofs[i] for i in asm.internal_dofs]
    mass = np.diag(asm.M)[asm.internal_dofs]
    modes = []
    for k in range(f.size):
        body, kind = dofs[int(np.argmax(mass * shapes[:, k] ** 2))]
        if model.kind == 'half_vehicle':
            label = 'sprung mass'
        else:
            label = f'{"bogie" if "_bogie" in body else "body"} {kind}'
        modes.append((float(f[k]), label))
    return _merge(modes)


def track_modes(track, train, *, f_max_hz=60.0):
    """Natural frequencies (Hz) of the isolated-wheelset estimate on the track, labelled.

    The peaks of its contact-force transfer on the track at mid-slab
    (:func:`fst_ros.vehicle.dmf.vehicle_track_resonances`): above its sprung-mass frequency on
    held wheelsets 'on track' (the wheelset on the track: modes of the train too), at or below
    it 'isolated sprung mass' (the estimate's own sprung mass on the primary suspension,
    which stands in for the car's body and bogies, :func:`car_modes`: its resonances are the
    estimate's, not the train's).
    """
    half = isolated_half_vehicle(train)
    f_sprung = math.sqrt(half.ku / half.M1) / (2.0 * math.pi)
    return [(f, 'on track' if f > f_sprung else 'isolated sprung mass')
            for f in vehicle_track_resonances(track, half, f_max_hz=f_max_hz)]


def train_resonances(track, train, v_max, *, n_max=4):
    """Speeds (m/s) up to v_max where n v / L meets a natural frequency of :func:`car_modes`
    or :func:`track_modes`.

    Returns
    -------
    list of (float, int, float, str)
        (speed m/s, harmonic n, frequency Hz, label), by speed.
    """
    out = []
    for f, label in car_modes(train) + track_modes(track, train):
        out += [(v, n, fr, label) for v, n, fr in resonance_speeds([f], track.L, v_max, n_max)]
    return sorted(out)


__all__ = ['car_modes', 'isolated_half_vehicle', 'track_modes', 'train_dmf_curves',
           'train_period_forces', 'train_resonances']
