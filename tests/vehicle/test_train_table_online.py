"""Train tables (cross-receptances on a speed grid) and the online solver of a whole train."""
import math

import numpy as np
import pytest

from fst_ros.track.cross import cross_receptance
from fst_ros.vehicle.online import Flags, OnlineSolver
from fst_ros.vehicle.params import TrainParams
from fst_ros.vehicle.table import HarmonicTable, TableError, build_table, speed_grid
from fst_ros.vehicle.train_coupling import solve_train
from fst_ros.vehicle.train_online import TrainOnlineSolver, slowest_decay_time
from fst_ros.vehicle.train_table import TrainTable, build_train_table

GRID = speed_grid(90 / 3.6, 3 / 3.6)


@pytest.fixture(scope='module')
def car():
    return TrainParams.reference()


@pytest.fixture(scope='module')
def car_table(track, car):
    return build_train_table(track, car, GRID, S=10, workers=2)


@pytest.fixture(scope='module')
def one_wheelset_tables(track, vehicle):
    return (build_train_table(track, vehicle, GRID, S=10, workers=2),
            build_table(track, vehicle, GRID, S=10, workers=2))


def test_one_wheelset_train_table_and_solver_are_the_single_wheel_ones(one_wheelset_tables,
                                                                       vehicle):
    """Same receptances, errors and online predictions to round-off (measured 8.7e-16 W),
    through a braking run with the same flags."""
    train, single = one_wheelset_tables
    assert np.abs(train.H_d[:, 0] - single.H).max() <= 1e-14 * np.abs(single.H).max()
    assert np.allclose(train.truncation_errors, single.truncation_errors, rtol=1e-9, atol=1e-15)
    assert math.isclose(train.interpolation_error, single.interpolation_error, rel_tol=1e-6)
    a, b = TrainOnlineSolver(train), OnlineSolver(single)
    worst = 0.0
    for k in range(400):
        v, x, t = 25.0 - 0.02 * k, 100.0 + 0.5 * k, 0.02 * k
        pa, pb = a.update(v, x, t), b.update(v, x, t)
        assert pa.flags == pb.flags and pa.resolved == pb.resolved
        worst = max(worst, abs(pa.force - pb.force) / vehicle.weight,
                    abs(pa.rail_displacement - pb.rail_displacement) / 1e-3)
        assert math.isclose(pa.quasi_steady_error, pb.quasi_steady_error, rel_tol=1e-6,
                            abs_tol=1e-15)
    assert worst <= 1e-13


def test_train_table_round_trip_and_refusals(car_table, tmp_path, track, car, vehicle):
    path = car_table.save(tmp_path / 'car.npz')
    back = TrainTable.load(path, track=track, vehicle=car)
    assert back.digest() == car_table.digest() and back.n_wheelsets == 4
    with pytest.raises(TableError, match='other vehicle parameters'):
        TrainTable.load(path, vehicle=car.replace(primary_stiffness=2.5e6))
    with pytest.raises(TableError, match='TrainParams expected|VehicleParams expected'):
        TrainTable.load(path, vehicle=vehicle)
    with pytest.raises(TableError, match='missing arrays'):
        HarmonicTable.load(path)                     # a train table is not a wheel table
    single = build_table(track, vehicle, GRID[:3], S=2, workers=1).save(tmp_path / 'h.npz')
    with pytest.raises(TableError, match='not a train table'):
        TrainTable.load(single)
    data = path.read_bytes()
    (tmp_path / 'cut.npz').write_bytes(data[:len(data) // 2])
    with pytest.raises(TableError, match='truncated or corrupt'):
        TrainTable.load(tmp_path / 'cut.npz')


def test_table_records_errors(car_table):
    t = car_table
    assert t.S == 10 and t.differences.size == 9
    assert t.quadrature_errors.max() <= 1e-6
    assert 0 < t.truncation_errors.max() <= 2e-4
    assert 0 < t.interpolation_error <= 1e-3
    assert len(t.meta['checked_intervals']) == GRID.size - 1


def test_online_equals_the_direct_solve_on_the_grid(car_table, track):
    """At a grid speed the interpolant is the grid value: online = solve_train on the table's
    own receptances (to the refinement tolerance, 1e-7 W), for every wheelset and phase."""
    sol = TrainOnlineSolver(car_table)
    v = GRID[10]
    direct = solve_train(car_table.model, car_table.cross(v), v, track.L)
    for s in (0.3, 2.0, 5.5):
        p = sol.update(v, 600.0 + s)
        assert np.abs(p.forces - direct.contact_force(s)).max() <= 1e-6
        assert np.abs(p.rail_displacements - direct.rail_displacement(s)).max() <= 1e-15
        assert p.flags == Flags.OK


def test_online_between_grid_speeds_within_the_stated_error(car_table, track):
    """Off the grid, against the cross-receptances computed directly there."""
    v = 0.5 * (GRID[20] + GRID[21])
    direct = solve_train(car_table.model, cross_receptance(track, v, 10,
                                                           car_table.model.offsets).value,
                         v, track.L)
    sol = TrainOnlineSolver(car_table)
    W = 107910.0
    worst = max(np.abs(sol.update(v, 600.0 + s).forces - direct.contact_force(s)).max()
                for s in np.linspace(0.0, 6.0, 13))
    assert worst <= car_table.interpolation_error * W


def test_reversed_travel_mirrors_the_track_and_the_wheelset_order(car_table, track):
    """Moving towards -x wheelset 4 leads: the force on wheelset j equals that on wheelset
    5 - j of the forward run at the mirrored slab phase of the leading wheelset."""
    sol = TrainOnlineSolver(car_table)
    v = GRID[12]
    direct = solve_train(car_table.model, car_table.cross(v), v, track.L)
    for x1 in (602.0, 613.7):
        p = sol.update(-v, x1)
        lead = x1 + car_table.model.offsets[-1]
        s = (-lead) % track.L
        assert p.flags & Flags.REVERSED
        assert math.isclose(p.phase, s, abs_tol=1e-12)
        assert np.abs(p.forces - direct.contact_force(s)[::-1]).max() <= 1e-6
        assert np.abs(p.rail_displacements - direct.rail_displacement(s)[::-1]).max() <= 1e-15


def test_flags_and_static_loads(car_table):
    sol = TrainOnlineSolver(car_table)
    p = sol.update(0.0, 3.0)
    assert p.flags & Flags.STATIONARY and np.allclose(p.forces, 107910.0)
    assert sol.update(math.nan, 1.0).flags == Flags.INVALID_INPUT
    bad = sol.update(500.0, 1.0)
    assert bad.flags == Flags.ABSURD_SPEED and np.isnan(bad.forces).all()
    clamped = sol.update(40.0, 1.0)
    assert clamped.flags & Flags.SPEED_CLAMPED and clamped.speed == car_table.max_speed


def test_slowest_decay_time_of_the_half_vehicle_is_2M1_over_cu(vehicle, car):
    from fst_ros.vehicle.train import VehicleModel
    tau = slowest_decay_time(VehicleModel.from_params(vehicle))
    assert math.isclose(tau, 2 * vehicle.M1 / vehicle.cu, rel_tol=1e-9)
    assert 0.5 < slowest_decay_time(VehicleModel.from_params(car)) < 5.0


def test_a_train_too_large_for_the_online_solver_is_a_clear_error(car_table, monkeypatch):
    import fst_ros.vehicle.train_online as to
    from fst_ros.paramset import ParameterError
    monkeypatch.setattr(to, 'MAX_KERNEL_BYTES', 10 * 2 ** 20)
    with pytest.raises(ParameterError, match=r'4 wheelsets at S=10 on 31 speeds would need '
                                             r'0\.\d GiB .*fewer cars'):
        TrainOnlineSolver(car_table)
