"""The predictor engine with rail roughness: total force = static + parametric + roughness.

A layout with one floating-slab section 'R' (0-400 m, joint 3 m) whose rail has a 60 m
FRA class 5 profile (0.5-4 m, 0.52 mm rms) from chainage 100 m; the small roughness tables
of tests/conftest.py; the sections precomputed for the speeds the tests drive only
(SPEED_BAND), each loaded once (_engine).
The offline reference is :func:`fst_ros.roughness.response.roughness_response` with the same
table, so the differences are the online method's own (speed grid, chainage interpolation,
float16 storage).
"""
import math
import time

import numpy as np
import pytest

from fst_ros.paramset import ParameterError
from fst_ros.predict.engine import PredictorEngine, engine_config
from fst_ros.predict.parameters import validate_parameters
from fst_ros.predict.roughness import check_profiles, load_roughness
from fst_ros.roughness.online import mirrored_profile
from fst_ros.roughness.response import roughness_response
from fst_ros.roughness.table import RoughnessTable
from fst_ros.track.layout import TrackLayout
from fst_ros.vehicle.online import Flags
from fst_ros.vehicle.table import HarmonicTable
from fst_ros.vehicle.train_table import TrainTable

S = 10 ** 9
V = 11.7                        # m/s (42.1 km/h): between the section grid speeds
TRAIN_FILE = 'config/train_reference.yaml'
#: the speeds the tests drive (m/s): the sections are precomputed for the grid speeds in it
#: only (load_roughness speed_band), 28 of the 177 of the whole grid, for speed
SPEED_BAND = (38.0 / 3.6, 56.0 / 3.6)
_PARTS = {}                     # the loaded Roughness per parameter set (fresh() per engine)


@pytest.fixture(scope='module')
def rough(tmp_path_factory, rough_layout):
    """(layout path, profile) of the rough section."""
    return rough_layout(tmp_path_factory.mktemp('layout'))


def _params(layout, table_file, **extra):
    return validate_parameters({'layout_file': str(layout),
                                'roughness.table_file': str(table_file), **extra})


def _engine(params, table, roughness=True):
    """A fresh engine (its own counters and roughness state); the precomputed sections are
    loaded once per parameter set and table."""
    config = engine_config(params)
    part = None
    if roughness:
        key = (repr(sorted((k, v) for k, v in params.items() if k != 'quasi_steady_tol')),
               id(table))
        if key not in _PARTS:
            _PARTS[key] = load_roughness(params, config.layout, table, log=lambda s: None,
                                         speed_band=SPEED_BAND)
        part = _PARTS[key].fresh()
    return PredictorEngine(table, config, roughness=part)


def _drive(engine, xs, speeds, t0=0.0):
    """Feed (speed, position) pairs at chainages xs (m) with speeds (m/s) at the times the
    motion implies; returns the outputs."""
    outs, t = [], t0
    for k, (x, v) in enumerate(zip(xs, speeds)):
        if k:
            t += abs(xs[k] - xs[k - 1]) / max(abs(0.5 * (v + speeds[k - 1])), 1e-9)
        stamp = int(round(t * S))
        engine.on_speed(stamp, 'track', float(v), stamp)
        outs.append(engine.on_position(stamp, 'track', float(x), stamp))
    return outs


@pytest.fixture(scope='module')
def half(rough, small_table_file, small_roughness_table_file):
    layout, prof = rough
    params = _params(layout, small_roughness_table_file)
    table = HarmonicTable.load(small_table_file)
    t0 = time.perf_counter()
    engine = _engine(params, table)
    build = time.perf_counter() - t0
    return dict(params=params, table=table, engine=engine, prof=prof, build=build,
                rtable=RoughnessTable.load(small_roughness_table_file))


@pytest.fixture(scope='module')
def car(rough, small_train_table_file, small_train_roughness_table_file):
    layout, prof = rough
    params = _params(layout, small_train_roughness_table_file, train_file=TRAIN_FILE)
    table = TrainTable.load(small_train_table_file)
    t0 = time.perf_counter()
    engine = _engine(params, table)
    build = time.perf_counter() - t0
    return dict(params=params, table=table, engine=engine, prof=prof, build=build,
                rtable=RoughnessTable.load(small_train_roughness_table_file))


def _forces(outs):
    return np.array([o.wheelsets.forces if o.wheelsets is not None else [o.force]
                     for o in outs]).T                                   # (n_w, N)


def _rails(outs):
    return np.array([o.wheelsets.rail_displacements if o.wheelsets is not None
                     else [o.rail_displacement] for o in outs]).T


@pytest.mark.parametrize('kind', ['half', 'car'])
def test_constant_speed_total_matches_the_offline_response(kind, request):
    """(a) the published force is static + parametric + roughness; its roughness part equals
    the offline response of the same table within 1 % of the rms roughness force.

    Compared where wheelset 1 is 1-75 m past the profile's start (x1 = 101-175 m): before
    it the band-limited profile (wavelengths 0.5-6 m kept out of a profile cut off at 100 m)
    already excites the wheel, which the online stretch (from 1 m before the span) omits: the
    offline force at x1 = 95-99 m is 0.1-0.56 x rms.
    Measured max error / rms of the roughness part: on the span 9.6e-3 (half), 3.5-4.8e-3
    (car); overall 1.24e-2 (half), 4.2-4.8e-3 (car); rail 1.4e-3 (half), 7.8e-4 (car).
    """
    f = request.getfixturevalue(kind)
    engine = _engine(f['params'], f['table'])       # a fresh one: the stamps start again
    smooth = _engine(f['params'], f['table'], roughness=False)
    xs = np.arange(101.0, 175.0, 0.05)
    outs = _drive(engine, xs, np.full(xs.size, V))
    ref_outs = _drive(smooth, xs, np.full(xs.size, V))
    off = roughness_response(f['table'].track, f['table'].model if kind == 'car'
                             else f['table'].vehicle, V, f['prof'], x=xs, table=f['rtable'],
                             joint=3.0, parametric=kind == 'half')
    part = _forces(outs) - _forces(ref_outs)
    rms = off.dynamic_rms()
    err = np.abs(part - off.force).max(axis=1) / rms
    span = xs <= 160.0                              # wheelset 1 on the profile
    err_span = np.abs(part - off.force)[:, span].max(axis=1) / rms
    total = np.abs(_forces(outs) - off.total_force).max(axis=1) / rms
    rail_err = np.abs(_rails(outs) - _rails(ref_outs) - off.rail).max() / np.abs(off.rail).max()
    print(f'{kind}: roughness part err/rms {err} (on the span {err_span}), total err/rms '
          f'{total}, rail {rail_err:.2e}, '
          f'rms {rms} N, set-up {f["build"]:.1f} s')
    assert rms.min() > 500.0                        # a real roughness force
    assert err_span.max() < 0.01 and err.max() < 0.015 and rail_err < 0.015
    if kind == 'half':              # the car's direct smooth-rail solve is too slow here
        assert total.max() < 0.05   # + the S = 8 harmonic table's parametric error
    assert all(o.roughness_section == 'R' for o in outs)
    rf = [o.wheelsets.roughness_forces if kind == 'car' else [o.roughness_force]
          for o in outs]
    assert np.allclose(np.array(rf).T, part, rtol=0, atol=1e-6)


def test_off_the_rough_stretch_the_output_is_bit_for_bit_unchanged(half, car):
    """(b) outside the precomputed stretch, disabled, or without roughness files: the same
    bits as an engine without roughness."""
    for f in (half, car):
        # the stretch starts 2 lambda_max = 12 m before the profile (online.LEAD_IN)
        xs = np.concatenate([np.arange(20.0, 87.0, 0.37), np.arange(240.0, 390.0, 0.37)])
        outs = _drive(_engine(f['params'], f['table']), xs, np.full(xs.size, V))
        ref = _drive(_engine(f['params'], f['table'], roughness=False), xs,
                     np.full(xs.size, V))
        assert [o.force for o in outs] == [o.force for o in ref]
        assert np.array_equal(_forces(outs), _forces(ref))
        assert [o.quasi_steady_error for o in outs] == [o.quasi_steady_error for o in ref]
        off = _engine(dict(f['params'], **{'roughness.enabled': False}), f['table'])
        xs = np.arange(100.0, 140.0, 0.37)
        a = _drive(off, xs, np.full(xs.size, V))
        b = _drive(_engine(f['params'], f['table'], roughness=False), xs, np.full(xs.size, V))
        assert np.array_equal(_forces(a), _forces(b))
        assert off.roughness.state == 'disabled'


@pytest.mark.parametrize('kind', ['half', 'car'])
def test_travel_in_minus_x_gives_the_mirrored_answer(kind, request):
    """(c) backwards over the section: the roughness part is the offline response of the
    mirrored problem (x' = -x, profile reversed, joint at -3 m), wheelsets in reverse order.
    Measured max error / rms: 1.28e-2 (half), 4.0-5.5e-3 (car)."""
    f = request.getfixturevalue(kind)
    model = f['table'].model if kind == 'car' else None
    last = model.offsets[-1] if model is not None else 0.0
    xs = np.arange(159.0, 85.0, -0.05) - last       # the last wheelset past the span's end
    outs = _drive(_engine(f['params'], f['table']), xs, np.full(xs.size, -V))
    ref = _drive(_engine(f['params'], f['table'], roughness=False), xs, np.full(xs.size, -V))
    part = _forces(outs) - _forces(ref)
    off_x = -(xs + last)
    off = roughness_response(f['table'].track, model or f['table'].vehicle, V,
                             mirrored_profile(f['prof']), x=off_x, table=f['rtable'],
                             joint=-3.0, parametric=False)
    expected = off.force if model is None else off.force[np.argsort(model.reversed_order())]
    err = np.abs(part - expected).max(axis=1) / off.dynamic_rms()
    print(f'{kind} reversed: err/rms {err}')
    assert err.max() < 0.015
    assert all(o.flags & Flags.REVERSED for o in outs)


@pytest.mark.parametrize('kind', ['half', 'car'])
def test_braking_adds_the_roughness_quasi_steady_error_and_sets_the_flag(kind, request):
    """(d) braking at 1 m/s^2 over the rough stretch (53.5 -> 39.6 km/h on it): the
    quasi-steady estimate grows by |a| tau max|dF/dv| / W (tau of the modes the band excites,
    RoughnessDecayTime: the slab on its bearings, 0.14 s) and NOT_QUASI_STEADY is set above
    quasi_steady_tol (chosen between the smooth-rail and the total maxima). Measured, as a
    fraction of the (smallest) static load: the roughness part up to 0.0105 (half vehicle;
    smooth rail 0.0040; 46/250 outputs flagged at 0.006), 0.0013 (car; smooth 0.00054; 98/250
    flagged at 0.001). Why the car's flag check failed before: with the old tolerance 0.02
    nothing was flagged -- its roughness estimate (a wheelset load of 107.9 kN, a roughness
    force rms of ~1 kN) stays far below 0.02 W even with the old tau (the car's slowest
    mode, 1.34 s: ~0.012 W at most, scaled); the flag logic itself is right."""
    f = request.getfixturevalue(kind)
    xs = np.arange(60.0, 160.0, 0.2)
    v0 = math.sqrt(11.0 ** 2 + 2.0 * 1.0 * 100.0)
    speeds = np.sqrt(v0 ** 2 - 2.0 * 1.0 * (xs - xs[0]))
    tol = {'half': 0.006, 'car': 0.001}[kind]       # between the smooth and rough maxima
    params = dict(f['params'], quasi_steady_tol=tol)
    outs = _drive(_engine(params, f['table']), xs, speeds)
    ref = _drive(_engine(params, f['table'], roughness=False), xs, speeds)
    on = np.array([bool(o.roughness_section) for o in outs]) & (xs > 110.0)
    qs = np.array([o.quasi_steady_error for o in outs])
    qs0 = np.array([o.quasi_steady_error for o in ref])
    flagged = np.array([bool(o.flags & Flags.NOT_QUASI_STEADY) for o in outs])
    flagged0 = np.array([bool(o.flags & Flags.NOT_QUASI_STEADY) for o in ref])
    print(f'{kind} braking: roughness qs up to {(qs - qs0)[on].max():.3g} W, smooth '
          f'{qs0[on].max():.3g} W, flagged {flagged[on].sum()}/{on.sum()} '
          f'(smooth {flagged0[on].sum()})')
    assert on.sum() > 200
    assert np.all(qs[on] > qs0[on]) and np.array_equal(qs[~on & (xs < 87)],
                                                       qs0[~on & (xs < 87)])
    assert np.array_equal(flagged[on], qs[on] > tol)
    assert flagged[on].any() and not flagged0[on].any()


def test_diagnostics_list_the_parts_memory_and_source(half, rough, small_table_file):
    """(e) /diagnostics: which parts an output includes, the map's memory, where it came
    from, the roughness quasi-steady error; 'none' and 'disabled' states."""
    eng = _engine(half['params'], half['table'])
    _drive(eng, np.arange(120.0, 121.0, 0.1), np.full(10, V))
    stats = {name: (level, msg, dict(values)) for name, level, msg, values
             in eng.diagnostics(10 * S)}
    pred = stats['/fst_predictor: prediction'][2]
    assert pred['parts'] == 'static + parametric + roughness (R)'
    level, msg, vals = stats['/fst_predictor: roughness']
    assert level == 0 and 'section(s) R' in msg
    assert vals['state'] == 'on' and vals['included'] == 'R'
    assert float(vals['memory_MB']) > 0.1
    assert vals['source_R'].startswith(('built', 'loaded')) and 'both directions' in vals[
        'source_R']
    assert float(vals['quasi_steady_error_W']) == 0.0            # constant speed
    _drive(eng, np.arange(300.0, 301.0, 0.1), np.full(10, V), t0=100.0)
    pred = dict(eng.diagnostics(11 * S)[1][3])
    assert pred['parts'] == 'static + parametric (roughness: none, off the rough stretches)'
    table = HarmonicTable.load(small_table_file)
    for extra, state, text in ((dict(layout_file=''), 'none', 'no roughness map'),
                               ({'roughness.enabled': False}, 'disabled', 'disabled')):
        e = _engine(dict(half['params'], **extra), table)
        _drive(e, [120.0], [V])
        stats = {n: (lv, m, dict(v)) for n, lv, m, v in e.diagnostics(S)}
        assert stats['/fst_predictor: roughness'][2]['state'] == state
        assert text in stats['/fst_predictor: roughness'][1]
        assert text in stats['/fst_predictor: prediction'][2]['parts']


def test_above_the_roughness_grid_the_part_is_omitted_and_warned(half):
    eng = _engine(half['params'], half['table'])
    top = eng.roughness.speeds[1]
    outs = _drive(eng, np.arange(120.0, 125.0, 0.5), np.full(10, top * 1.05))
    assert all(o.roughness_section == '' for o in outs)
    level, msg, vals = eng.diagnostics(S)[-1][1:]
    assert level == 1 and 'roughness part omitted' in msg


def test_bad_roughness_files_are_one_line_errors(tmp_path, small_roughness_table_file,
                                                rough_layout):
    """(f) a missing or unreadable profile: one line naming the file, before any table."""
    layout = tmp_path / 'l.yaml'
    layout.write_text('sections:\n  - {name: R, start_m: 0, end_m: 400, roughness_file: '
                      'nope.csv}\n')
    with pytest.raises(ParameterError, match=r"roughness_file .*nope.csv: no such file"):
        TrackLayout.from_yaml(layout)
    for i, (csv, msg) in enumerate((('chainage_m,roughness_m\n0,1e-5\n0.05,abc\n',
                                     "'abc' is not a number"),
                     ('x,r\n', 'expected the header'),
                     ('chainage_m,roughness_m\n' + ''.join(f'{500 + 0.05 * i},0\n'
                                                         for i in range(40)),
                      'outside the section'))):
        d = tmp_path / f'd{i}'
        d.mkdir()
        path, _ = rough_layout(d, csv=csv)
        params = _params(path, small_roughness_table_file)
        with pytest.raises(ParameterError, match=msg) as exc:
            check_profiles(params, engine_config(params).layout)
        assert '\n' not in str(exc.value) and 'rail_R.csv' in str(exc.value)


@pytest.mark.parametrize('kind', ['half', 'car'])
def test_update_time_with_roughness(kind, request):
    """Median engine update (speed + position) on the rough stretch. Measured: ~95 us half
    vehicle, ~130 us car (without roughness: ~14 / ~35-48 us), 2 shared cores."""
    f = request.getfixturevalue(kind)
    times = {}
    for label, eng in (('rough', _engine(f['params'], f['table'])),
                       ('smooth', _engine(f['params'], f['table'], roughness=False))):
        dt = []
        xs = np.arange(100.0, 160.0, 0.02)
        for k, x in enumerate(xs):
            stamp = 1000 * S + k * 2_000_000
            t0 = time.perf_counter()
            eng.on_speed(stamp, 'track', V, stamp)
            eng.on_position(stamp, 'track', float(x), stamp)
            dt.append(time.perf_counter() - t0)
        times[label] = float(np.median(dt)) * 1e6
    print(f'{kind}: median update {times} us')
    assert math.isfinite(times['rough']) and times['rough'] < 2000.0
