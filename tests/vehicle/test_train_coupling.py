"""The train on the track: multibody vehicle, harmonic balance of every wheelset (issue 12)."""
import math

import numpy as np
import pytest

from fst_ros.timedomain import mesh as fe_mesh
from fst_ros.timedomain.simulate import static_deflection
from fst_ros.track import periodic_fourier as pf
from fst_ros.track.cross import cross_receptance
from fst_ros.vehicle.coupling import solve_periodic, vehicle_dynamic_stiffness
from fst_ros.vehicle.multibody import Assembly, Body, Link
from fst_ros.vehicle.params import TrainParams
from fst_ros.vehicle.train import VehicleModel
from fst_ros.vehicle.train_coupling import solve_train, steady_response


@pytest.fixture(scope='module')
def car():
    return TrainParams.reference()


def test_car_geometry_static_loads_and_frequencies(car):
    """Offsets from the issue's geometry; the static wheelset load (32000/4 + 3000/2 +
    1500) g = 107910 N; bogie pitch on held wheelsets sqrt(2 kp a^2 / Ib) exactly."""
    m = VehicleModel.from_params(car)
    assert m.offsets.tolist() == [0.0, -2.4, -12.6, -15.0]
    assert m.car_centre_offset == -7.5
    assert np.allclose(m.static_loads, 107910.0, rtol=1e-13)
    f = m.fixed_wheelset_frequencies()
    pitch = math.sqrt(2 * car.primary_stiffness * car.axle_half_distance ** 2 /
                      car.bogie_pitch_inertia) / (2 * math.pi)
    assert f.size == 6 and np.isclose(f[-1], pitch, rtol=1e-12) and np.isclose(f[-2], pitch)
    # a statically determinate car: no contact stiffness at zero frequency
    assert np.abs(m.contact_stiffness([0.0])).max() <= 1e-6
    three = VehicleModel.from_params(car.replace(n_cars=3))
    assert np.allclose(three.offsets[4:8], m.offsets - 18.0)
    assert three.reversed_order().tolist() == list(range(11, -1, -1))


def test_half_vehicle_assembly_is_the_closed_form(vehicle):
    m = VehicleModel.from_params(vehicle)
    w = np.linspace(0.0, 400.0, 41)
    V = vehicle_dynamic_stiffness(vehicle, w)
    assert np.abs(m.contact_stiffness(w)[:, 0, 0] - V).max() <= 1e-13 * np.abs(V).max()
    assert m.static_loads.tolist() == [vehicle.weight]


def test_receptance_is_minus_the_inverse_contact_stiffness(car, vehicle):
    """Two computations: B^T D^-1 B of the whole vehicle against the condensed stiffness;
    reciprocal (symmetric); the half vehicle's is -1/V; a mass at high frequency."""
    m = VehicleModel.from_params(car.replace(n_cars=2))
    w = np.array([0.5, 6.0, 43.0, 250.0])
    R = m.contact_receptance(w)
    V = m.contact_stiffness(w)
    assert np.abs(R @ V + np.eye(8)).max() <= 1e-9
    assert np.abs(R - R.transpose(0, 2, 1)).max() <= 1e-12 * np.abs(R).max()
    h = VehicleModel.from_params(vehicle)
    assert np.allclose(h.contact_receptance(w)[:, 0, 0],
                       -1 / vehicle_dynamic_stiffness(vehicle, w), rtol=1e-12)
    hi = VehicleModel.from_params(car).contact_receptance([5000.0])[0]
    assert np.allclose(np.diag(hi), -1 / (5000.0 ** 2 * car.wheelset_mass), rtol=1e-3)


@pytest.mark.parametrize('bad', [dict(n_cars=1.5), dict(axle_half_distance=7.0),
                                 dict(n_cars=2, car_length=10.0)])
def test_train_parameters_are_validated(car, bad):
    with pytest.raises(ValueError):
        car.replace(**bad)


def test_one_wheelset_train_is_the_half_vehicle(track, vehicle):
    """Same H, same equations: equal to round-off (measured 1.6e-18 W)."""
    v = 80 / 3.6
    H = pf.harmonic_receptance(track, v, 11).value[0]
    a = solve_periodic(vehicle, H, v, track.L)
    b = solve_train(vehicle, cross_receptance(track, v, 11, [0.0]).value, v, track.L)
    assert np.abs(a.force - b.force[0]).max() <= 1e-14 * vehicle.weight
    assert np.abs(a.rail - b.rail[0]).max() <= 1e-14 * np.abs(a.rail).max()
    assert np.allclose(b.dmf()[0], a.dmf(), rtol=0, atol=1e-14)


def test_every_mean_force_is_the_static_load(track, car):
    sol = steady_response(track, car, 60 / 3.6, S=12)
    assert sol.converged is (sol.truncation_error <= 1e-5)
    assert np.abs(sol.force[:, sol.S] - 107910.0).max() <= 1e-9
    assert np.abs(sol.force[:, sol.S].imag).max() <= 1e-9
    assert sol.residual <= 1e-12


def _two_half_vehicles(vehicle, gap):
    bodies = [Body('s1', vehicle.M1), Body('w1', vehicle.M2),
              Body('s2', vehicle.M1, -gap), Body('w2', vehicle.M2, -gap)]
    links = [Link('s1', 'w1', 0.0, vehicle.ku, vehicle.cu),
             Link('s2', 'w2', -gap, vehicle.ku, vehicle.cu)]
    asm = Assembly(bodies, links, ['w1', 'w2'], vehicle.g)
    return VehicleModel(vehicle, asm, [0.0, -gap], vehicle.kH)


@pytest.mark.slow
def test_wheelsets_1km_apart_do_not_interact(track, vehicle):
    """Each of two half vehicles 1 km apart (one of them 1000 m = 166 2/3 slabs behind,
    so on another slab phase) reproduces the isolated result: required within 1e-6 W,
    measured 3.9e-13 W (the cross-receptance at 1 km is quadrature noise, 1.5e-11 of max |H|)."""
    v = 80 / 3.6
    S = 11
    two = solve_train(_two_half_vehicles(vehicle, 1000.0),
                      cross_receptance(track, v, S, [0.0, -1000.0]).value, v, track.L)
    iso = solve_periodic(vehicle, pf.harmonic_receptance(track, v, S).value[0], v, track.L)
    s = iso.phase_grid()
    W = vehicle.weight
    assert np.abs(two.contact_force(s)[0] - iso.contact_force(s)).max() <= 1.2e-12 * W
    assert np.abs(two.contact_force(s)[1] -
                  iso.contact_force(np.mod(s - 1000.0, track.L))).max() <= 1.2e-12 * W


def test_standstill_is_the_superposition_of_static_influence_lines(track, car):
    """v = 0: every force is the static load and the rail under wheelset j is sum_k W_k
    g(x_j, x_k), with g the static influence line of the independent FE track (L/96
    Hermite elements); measured agreement 2.5e-6 of the peak (the FE discretisation)."""
    sol = steady_response(track, car, 0.0, S=12)
    assert np.abs(sol.contact_force(np.linspace(0, 6, 13)) - 107910.0).max() <= 1e-8
    mesh = fe_mesh.build_mesh(track, -60.0, 60.0, 96)
    a = sol.offsets
    worst = 0.0
    for s in (0.0, 1.1, 3.0, 4.7):
        x = s + a
        q = sum(static_deflection(mesh, xk, 107910.0) for xk in x)
        fe = np.array([fe_mesh.rail_under_load(mesh, q, xj, 107910.0) for xj in x])
        fd = sol.rail_displacement(s)
        worst = max(worst, np.abs(fe - fd).max() / np.abs(fd).max())
    print(f'standstill: FE static vs frequency domain {worst:.2e} of the peak')
    assert worst <= 7e-6


def test_car_dmf_close_to_but_not_its_isolated_wheelset(track, car):
    """The wheelsets interact: at 80 km/h the car's per-wheelset DMFs differ from the
    isolated-wheelset estimate (equivalent half vehicle) by more than the truncation error,
    and the leading and trailing wheelsets of a bogie differ from each other."""
    v = 80 / 3.6
    sol = steady_response(track, car, v, S=14)
    iso = steady_response(track, car.equivalent_half_vehicle(), v, S=14)
    d = sol.dmf()
    assert np.abs(d - iso.dmf()[0]).max() > 1e-4
    assert abs(d[0, 1] - d[1, 1]) > 1e-4


def test_hertz_contact_per_wheelset(track, car, vehicle):
    """kH in series at every wheelset: the rigid limit as kH grows (error ~ 1/kH), and the
    one-wheelset train with kH is the half vehicle with kH (measured: 0.79 N at 1.4e9 N/m,
    1.05e-3 of that at 1000 times the stiffness)."""
    v = 80 / 3.6
    H = cross_receptance(track, v, 10, [0.0, -2.4, -12.6, -15.0]).value
    rigid = solve_train(car, H, v, track.L)
    soft = solve_train(car.replace(kH=1.4e9), H, v, track.L)
    stiff = solve_train(car.replace(kH=1.4e12), H, v, track.L)
    d_soft = np.abs(soft.force - rigid.force).max()
    d_stiff = np.abs(stiff.force - rigid.force).max()
    assert d_soft > 0.3 and 0.5e-3 < d_stiff / d_soft < 2e-3
    assert np.allclose(soft.wheelset - soft.rail, soft.force / 1.4e9, rtol=1e-12, atol=0)
    H1 = pf.harmonic_receptance(track, v, 10).value[0]
    a = solve_periodic(vehicle.replace(kH=1.4e9), H1, v, track.L)
    b = solve_train(vehicle.replace(kH=1.4e9), H1[None, None], v, track.L)
    assert np.abs(a.force - b.force[0]).max() <= 1e-14 * vehicle.weight


@pytest.mark.parametrize('speed', [0.0, 20.0])
def test_statically_indeterminate_vehicle_balances_its_weight(track, vehicle, speed):
    """A rigid body on three wheelsets (indeterminate: V(0) != 0, the mean forces depend on
    the track): the mean contact forces carry the weight and its moment exactly, at rest and
    moving, and differ from the rigid-support static loads."""
    xs = (3.0, 0.0, -3.5)
    bodies = [Body('body', 20000.0, 0.0, 1.0e5)] + [Body(f'w{j}', 1000.0, x)
                                                   for j, x in enumerate(xs)]
    links = [Link('body', f'w{j}', x, 1.0e6, 1.0e4) for j, x in enumerate(xs)]
    asm = Assembly(bodies, links, [f'w{j}' for j in range(3)], 9.81)
    model = VehicleModel(vehicle, asm, np.array(xs) - xs[0], None)
    assert np.abs(model.contact_stiffness([0.0])).max() > 1e4       # indeterminate
    H = cross_receptance(track, speed, 8, model.offsets).value
    sol = solve_train(model, H, speed, track.L)
    mean = sol.force[:, sol.S].real
    W = 23000.0 * 9.81
    assert abs(mean.sum() - W) <= 1e-9 * W
    moment = 1000.0 * 9.81 * sum(xs)
    assert abs(mean @ np.array(xs) - moment) <= 1e-9 * W
    assert np.abs(mean - model.static_loads).max() > 1.0            # the track matters
    # the online solver's static stiffness and modal V(w) agree with the coupling's
    from fst_ros.vehicle.table import speed_grid
    from fst_ros.vehicle.train_online import TrainOnlineSolver
    from fst_ros.vehicle.train_table import build_train_table
    table = build_train_table(track, model, speed_grid(max(speed, 1.0) * 2, max(speed, 1.0)),
                              S=8, workers=1)
    online = TrainOnlineSolver(table)
    direct = solve_train(model, table.cross(speed), speed, track.L)
    p = online.update(speed, 600.0 + 1.3)
    assert np.abs(p.forces - direct.contact_force(1.3)).max() <= 1e-6
    with pytest.raises(ValueError, match='not mirror symmetric'):
        online.update(-speed - 0.5, 600.0)


def test_an_unconverged_steady_response_warns_and_says_so(track, vehicle):
    """S raised up to S_max without reaching tol: a ConvergenceWarning (one line, with the
    estimate, tol and S_max) and ``converged`` False; it used to return without a word.
    An S given explicitly is the caller's choice: recorded, not warned about."""
    import warnings

    from fst_ros import ConvergenceWarning, FstRosWarning
    v = 80 / 3.6
    with pytest.warns(ConvergenceWarning, match=r'truncation estimate .* above tol 1e-12 at '
                                                r'S_max = 3') as rec:
        sol = steady_response(track, vehicle, v, tol=1e-12, S_start=2, S_max=3)
    assert len(rec) == 1 and '\n' not in str(rec[0].message)
    assert issubclass(ConvergenceWarning, FstRosWarning)
    assert sol.S == 3 and sol.converged is False and sol.truncation_error > 1e-12
    assert sol.tol == 1e-12
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        fixed = steady_response(track, vehicle, v, S=3, tol=1e-12)
        ok = steady_response(track, vehicle, v, tol=1.0, S_start=2, S_max=3)
    assert fixed.converged is False and ok.converged is True
    assert fixed.truncated(2).converged is False
