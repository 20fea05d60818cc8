"""PredictorEngine with a train: per-wheelset outputs, position reference, reversed travel,
sections, diagnostics, parameters and table files."""
import math

import numpy as np
import pytest

from fst_ros.paramset import ParameterError
from fst_ros.predict.engine import ERROR, OK, WARN, EngineConfig, PredictorEngine
from fst_ros.predict.parameters import load_table, physical, validate_parameters
from fst_ros.track.layout import TrackLayout
from fst_ros.vehicle.online import Flags
from fst_ros.vehicle.train_online import TrainOnlineSolver, TrainPrediction
from fst_ros.vehicle.train_table import TrainTable

S = 10 ** 9
TRAIN_FILE = 'config/train_reference.yaml'


@pytest.fixture(scope='module')
def table(small_train_table_file):
    return TrainTable.load(small_train_table_file)


def _layout(tmp_path, text):
    path = tmp_path / 'layout.yaml'
    path.write_text('sections:\n' + text)
    return TrackLayout.from_yaml(path)


def _run(engine, samples):
    """Feed (stamp ns, speed, position) samples; returns the outputs."""
    outs = []
    for stamp, v, x in samples:
        engine.on_speed(stamp, 'track', v, stamp)
        outs.append(engine.on_position(stamp, 'track', x, stamp))
    return outs


def _samples(v=15.0, x0=30.0, n=12, dt=0.05):
    return [(k * int(dt * S), v, x0 + v * k * dt) for k in range(n)]


def test_outputs_of_every_wheelset_are_the_train_solvers(table):
    engine = PredictorEngine(table, EngineConfig(layout=TrackLayout.everywhere(1.0)))
    solver = TrainOnlineSolver(table, engine.config.solver)
    offsets = table.model.offsets
    for out, (stamp, v, x) in zip(_run(engine, _samples()), _samples()):
        pred = solver.update(v, x - 1.0, stamp / S)
        ws = out.wheelsets
        assert ws.names == ('wheelset_1', 'wheelset_2', 'wheelset_3', 'wheelset_4')
        np.testing.assert_array_equal(ws.forces, pred.forces)
        np.testing.assert_array_equal(ws.rail_displacements, pred.rail_displacements)
        np.testing.assert_array_equal(ws.chainages, x + offsets)
        assert out.force == pred.forces[0] and out.rail_displacement == pred.rail_displacements[0]
        assert out.chainage == x and out.phase == pred.phase and out.flags == int(pred.flags)
        assert len(set(ws.sections)) == 1 and all(ws.sections)
    assert engine.weight == pytest.approx(107910.0)
    np.testing.assert_allclose(ws.static_loads, 107910.0)


def test_car_centre_reference_shifts_wheelset_1_by_the_car_centre_offset(table):
    lead = PredictorEngine(table, EngineConfig())
    centre = PredictorEngine(table, EngineConfig(position_reference='car_centre'))
    assert table.model.car_centre_offset == -7.5
    a = _run(lead, _samples())
    b = _run(centre, [(t, v, x - 7.5) for t, v, x in _samples()])   # the centre is behind
    for oa, ob in zip(a, b):
        np.testing.assert_array_equal(oa.wheelsets.chainages, ob.wheelsets.chainages)
        np.testing.assert_array_equal(oa.wheelsets.forces, ob.wheelsets.forces)
        assert ob.chainage == oa.chainage


def test_reversed_travel_keeps_the_vehicles_numbering(table):
    engine = PredictorEngine(table, EngineConfig())
    solver = TrainOnlineSolver(table, engine.config.solver)
    samples = _samples(v=-15.0, x0=200.0)
    for out, (stamp, v, x) in zip(_run(engine, samples), samples):
        pred = solver.update(v, x, stamp / S)
        assert out.flags & Flags.REVERSED
        np.testing.assert_array_equal(out.wheelsets.forces, pred.forces)   # forces[j]: j + 1
        np.testing.assert_array_equal(out.wheelsets.chainages, x + table.model.offsets)
    assert out.wheelsets.chainages[0] > out.wheelsets.chainages[-1]   # wheelset 4 leads
    assert engine.totals['reversed'] == len(samples)


def test_a_wheelset_off_slab_gets_its_static_load_and_nan(table, tmp_path):
    layout = _layout(tmp_path, '  - {name: A, start_m: 100, end_m: 200, joint_m: 103}\n')
    engine = PredictorEngine(table, EngineConfig(layout=layout))
    solver = TrainOnlineSolver(table, engine.config.solver)
    engine.on_speed(0, 'track', 15.0, 0)
    out = engine.on_position(0, 'track', 105.0, 0)       # wheelsets at 105, 102.6, 92.4, 90
    pred = solver.update(15.0, 105.0 - 103.0, 0.0)
    ws = out.wheelsets
    assert ws.sections == ('A', 'A', '', '') and ws.reference_section == 'A'
    np.testing.assert_array_equal(ws.forces[:2], pred.forces[:2])
    np.testing.assert_array_equal(ws.forces[2:], table.model.static_loads[2:])
    assert np.isfinite(ws.rail_displacements[:2]).all()
    assert np.isnan(ws.rail_displacements[2:]).all() and np.isnan(ws.min_forces[2:]).all()
    off = engine.on_position(S, 'track', 50.0, S)          # the whole train off slab
    assert off.section == '' and math.isnan(off.phase) and off.flags == 0
    np.testing.assert_array_equal(off.wheelsets.forces, table.model.static_loads)
    assert engine.solver.state.n_solves == 1                # not solved off slab
    statuses = {name: (level, msg, dict(values))
                for name, level, msg, values in engine.diagnostics(2 * S)}
    level, msg, values = statuses['/fst_predictor: wheelset 3']
    assert level == OK and 'outside floating-slab sections' in msg
    assert values['section'] == 'none (not floating slab)' and values['off_slab'] == '2'
    assert statuses['/fst_predictor: wheelset 1'][2]['off_slab'] == '1'
    assert engine.totals['off_slab'] == 2


def test_the_section_with_most_wheelsets_sets_the_phase_ties_go_to_the_front(table, tmp_path):
    layout = _layout(tmp_path, '  - {name: A, start_m: 100, end_m: 200, joint_m: 103}\n'
                               '  - {name: B, start_m: 200, end_m: 300, joint_m: 201}\n')
    for v, ref in ((15.0, 'B'), (-15.0, 'A')):       # wheelsets 1, 2 on B; 3, 4 on A
        engine = PredictorEngine(table, EngineConfig(layout=layout))
        solver = TrainOnlineSolver(table, engine.config.solver)
        engine.on_speed(0, 'track', v, 0)
        out = engine.on_position(0, 'track', 205.0, 0)
        joint = {'A': 103.0, 'B': 201.0}[ref]
        assert out.wheelsets.sections == ('B', 'B', 'A', 'A')
        assert out.wheelsets.reference_section == ref
        np.testing.assert_array_equal(out.wheelsets.forces,
                                      solver.update(v, 205.0 - joint, 0.0).forces)
        assert engine.totals['mixed_joints'] == 1         # 98 m apart: not a multiple of 6 m
        status = dict((s[0], s) for s in engine.diagnostics(S))['/fst_predictor: prediction']
        assert status[1] == WARN and 'out of phase' in status[2]
        assert dict(status[3])['reference_section'] == ref
    engine.on_position(S, 'track', 150.0, S)              # all on A: no longer mixed
    assert engine.totals['mixed_joints'] == 1


def test_loss_of_contact_of_one_wheelset_is_an_error_of_that_wheelset(table, monkeypatch):
    engine = PredictorEngine(table, EngineConfig())
    real = engine.solver.update

    def update(*args):
        p = real(*args)
        mins = p.min_forces.copy()
        mins[2] = -1.0
        return TrainPrediction(p.forces, p.rail_displacements, p.phase, p.speed,
                               p.flags | Flags.LOSS_OF_CONTACT, p.resolved, mins)

    monkeypatch.setattr(engine.solver, 'update', update)
    _run(engine, _samples(n=3))
    statuses = {s[0]: s for s in engine.diagnostics(S)}
    assert statuses['/fst_predictor: wheelset 3'][1] == ERROR
    assert 'loss of contact' in statuses['/fst_predictor: wheelset 3'][2]
    assert dict(statuses['/fst_predictor: wheelset 3'][3])['loss_of_contact'] == '3'
    assert statuses['/fst_predictor: wheelset 2'][1] == OK
    assert statuses['/fst_predictor: prediction'][1] == ERROR
    names = [s[0] for s in engine.diagnostics(2 * S)]
    assert names == ['/fst_predictor: inputs', '/fst_predictor: prediction',
                     *[f'/fst_predictor: wheelset {j}' for j in range(1, 5)],
                     '/fst_predictor: table', '/fst_predictor: performance']
    assert dict(statuses['/fst_predictor: wheelset 1'][3]).keys() >= {
        'static_load_N', 'chainage_m', 'contact_force_N', 'dmf', 'min_force_N',
        'rail_displacement_mm', 'section'}
    table_status = dict(statuses['/fst_predictor: table'][3])
    assert table_status['kind'] == 'train' and table_status['wheelsets'] == '4'
    assert table_status['offsets_m'] == '0 -2.4 -12.6 -15'
    assert statuses['/fst_predictor: table'][2] == table.describe()


@pytest.mark.parametrize('requested,message', [
    ({'train.n_cars': 2}, 'parameter train.n_cars needs a train: set train_file'),
    ({'train_file': TRAIN_FILE, 'vehicle.M1': 5000.0},
     'parameter vehicle.M1 applies to the half vehicle'),
    ({'train_file': TRAIN_FILE, 'train.n_cars': 2.5},
     'parameter train.n_cars must be an integer >= 1, got 2.5'),
    ({'train_file': TRAIN_FILE, 'train.body_mass': -1.0}, 'parameter train.body_mass must be'),
    ({'train_file': TRAIN_FILE, 'train.axle_half_distance': 7.0},
     'parameter train.axle_half_distance gives an invalid train: the axles'),
    ({'train_file': 'config/vehicle_reference.yaml'}, 'no top-level "train:" section'),
    ({'train_file': '/nonexistent/train.yaml'}, 'train_file /nonexistent/train.yaml'),
    ({'position_reference': 'middle'},
     'position_reference must be one of leading_wheelset, car_centre'),
    ({'train.n_car': 2}, "did you mean train.n_cars?")])
def test_bad_train_parameters_are_one_line_errors(requested, message, repo_root, monkeypatch):
    monkeypatch.chdir(repo_root)
    with pytest.raises(ParameterError) as exc:
        validate_parameters(requested)
    assert message in str(exc.value) and '\n' not in str(exc.value)


def test_train_parameters_are_typed_and_make_a_train(repo_root, monkeypatch):
    monkeypatch.chdir(repo_root)
    values = validate_parameters({'train_file': TRAIN_FILE, 'train.n_cars': 2.0,
                                  'position_reference': 'car_centre'})
    assert values['train.n_cars'] == 2 and type(values['train.n_cars']) is int
    assert values['train.kH'] == 0.0 and not any(k.startswith('vehicle.') for k in values)
    track, train = physical(values)
    assert type(train).__name__ == 'TrainParams' and train.n_cars == 2
    single = validate_parameters({})
    assert not any(k.startswith('train.') for k in single)
    assert type(physical(single)[1]).__name__ == 'VehicleParams'


def test_a_table_file_of_the_other_kind_is_refused(small_table_file, small_train_table_file,
                                                   repo_root, monkeypatch):
    monkeypatch.chdir(repo_root)
    train_values = validate_parameters({'train_file': TRAIN_FILE,
                                        'table_file': str(small_table_file)})
    with pytest.raises(ParameterError, match='not a train table') as exc:
        load_table(train_values, *physical(train_values), log=lambda m: None)
    assert str(exc.value).startswith(f'table_file {small_table_file}: ')
    single = validate_parameters({'table_file': str(small_train_table_file)})
    with pytest.raises(ParameterError, match='a train table, but train_file is empty'):
        load_table(single, *physical(single), log=lambda m: None)
    train_values['table_file'] = str(small_train_table_file)
    table, _ = load_table(train_values, *physical(train_values), log=lambda m: None)
    assert isinstance(table, TrainTable) and table.n_wheelsets == 4
    other = validate_parameters({'train_file': TRAIN_FILE, 'train.bogie_mass': 2500.0,
                                 'table_file': str(small_train_table_file)})
    with pytest.raises(ParameterError, match='other vehicle parameters'):
        load_table(other, *physical(other), log=lambda m: None)
