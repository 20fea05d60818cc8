"""The DMF of every wheelset of a train against speed (fst_ros.vehicle.train_dmf)."""
import math

import numpy as np
import pytest

from fst_ros.vehicle.dmf import dmf_curves
from fst_ros.vehicle.params import TrainParams
from fst_ros.vehicle.table import speed_grid
from fst_ros.vehicle.train_coupling import steady_response
from fst_ros.vehicle.train_dmf import (car_modes, isolated_half_vehicle, track_modes,
                                       train_dmf_curves, train_period_forces, train_resonances)
from fst_ros.vehicle.train_table import build_train_table

S = 8
SPEEDS = np.array([0.0, 50.0, 110.0]) / 3.6


@pytest.fixture(scope='module')
def car():
    return TrainParams.reference()


@pytest.fixture(scope='module')
def direct(track, car):
    """The sweep without a table: one quadrature pass per speed, S fixed."""
    return train_dmf_curves(track, car, SPEEDS, S=S, workers=2)


def test_sweep_is_steady_response_at_every_speed(direct, track, car):
    """Same pass (every offset at once), same S: the same solution to round-off."""
    assert direct['dmf_max'].shape == (4, SPEEDS.size) and direct['S'] == S
    assert np.allclose(direct['dmf_max'][:, 0], 1.0) and np.allclose(direct['dmf_min'][:, 0], 1)
    for k in (1, 2):
        ref = steady_response(track, car, SPEEDS[k], S=S)
        assert np.abs(np.stack([direct['dmf_max'][:, k], direct['dmf_min'][:, k]], axis=1) -
                      ref.dmf()).max() <= 1e-12
        assert math.isclose(direct['truncation'][k], ref.truncation_error, rel_tol=1e-6,
                            abs_tol=1e-15)
    # a train at 110 km/h is not its isolated wheelsets, yet of the same order
    assert (direct['dmf_max'][:, 2] > 1.0).all() and not direct['loss_of_contact'].any()
    assert np.abs(direct['dmf_max'][:, 2] - direct['isolated_dmf_max'][2]).max() < 0.05


def test_isolated_estimate_is_the_single_wheel_dmf_of_the_equivalent_half_vehicle(direct,
                                                                                   track, car):
    half = car.equivalent_half_vehicle()
    assert isolated_half_vehicle(car) == half
    ref = dmf_curves(track, half, SPEEDS, [half.zeta], S=S, workers=1)
    # the train's d = 0 receptance comes from a pass refined for the other offsets too:
    # equal within the quadrature tolerance, not bit for bit
    assert np.abs(direct['isolated_dmf_max'] - ref['dmf_max'][0]).max() <= 1e-7
    assert np.abs(direct['isolated_dmf_min'] - ref['dmf_min'][0]).max() <= 1e-7
    assert np.allclose(direct['isolated_truncation'], ref['truncation'][0], rtol=1e-3,
                       atol=1e-10)


def test_one_wheelset_vehicle_is_its_own_isolated_estimate(track, vehicle):
    res = train_dmf_curves(track, vehicle, SPEEDS[1:], S=S, workers=1)
    assert np.array_equal(res['dmf_max'][0], res['isolated_dmf_max'])
    assert np.array_equal(res['dmf_min'][0], res['isolated_dmf_min'])


def test_table_sweep_and_period_forces(track, car):
    grid = speed_grid(60 / 3.6, 20 / 3.6)
    table = build_train_table(track, car, grid, S=6, workers=2)
    res = train_dmf_curves(track, car, grid, table=table)
    assert res['S'] == 6
    ref = steady_response(track, car, grid[2], S=6)            # a grid speed: exact
    assert np.abs(res['dmf_max'][:, 2] - ref.dmf()[:, 0]).max() <= 1e-9
    per = train_period_forces(track, car, grid[2:], table=table, n_phase=481)
    assert per['force'].shape == (2, 4, 481) and per['phase'][[0, -1]].tolist() == [0, track.L]
    assert np.allclose(per['force'][..., 0], per['force'][..., -1])     # periodic
    dmf = per['force'] / per['static_loads'][:, None]
    assert np.abs(dmf.max(axis=-1) - res['dmf_max'][:, 2:].T).max() <= 1e-5
    assert np.abs(dmf.min(axis=-1) - res['dmf_min'][:, 2:].T).max() <= 1e-5
    assert np.allclose(per['wheelset_phase'][:, 0], np.mod(table.model.offsets, track.L))
    with pytest.raises(ValueError, match='outside the table grid'):
        train_dmf_curves(track, car, [70 / 3.6], table=table)
    with pytest.raises(ValueError, match='>= 0'):
        train_dmf_curves(track, car, [-1.0], table=table)


def test_car_modes_are_named_and_merged(car, track):
    """Body pitch 0.93 Hz, body bounce 1.04 Hz (k_eff = 2 series(k2, 2 k1) = 1.37e6 N/m:
    sqrt(k_eff / m) = 1.04 Hz, sqrt(k_eff b^2 / I) = 0.93 Hz); both bogies' modes once."""
    modes = car_modes(car)
    assert [label for _, label in modes] == ['body pitch', 'body bounce', 'bogie bounce',
                                             'bogie pitch']
    assert [round(f, 2) for f, _ in modes] == [0.93, 1.04, 6.89, 9.36]
    three = car_modes(car.replace(n_cars=3))          # identical cars: the same four lines
    assert [lab for _, lab in three] == [lab for _, lab in modes]
    assert np.allclose([f for f, _ in three], [f for f, _ in modes], rtol=1e-9)
    labels = {}
    for f, label in track_modes(track, car):
        labels.setdefault(label, []).append(f)
    half = car.equivalent_half_vehicle()           # 9500 kg on 2.4 MN/m: 2.53 Hz held
    assert set(labels) == {'on track', 'isolated sprung mass'}
    assert labels['isolated sprung mass'] == [pytest.approx(2.35, abs=0.05)]
    assert min(labels['on track']) > half.sprung_frequency() and max(labels['on track']) > 30
    for v, n, f, label in train_resonances(track, car, 120 / 3.6):
        assert v <= 120 / 3.6 and 1 <= n <= 4 and math.isclose(n * v / track.L, f)
