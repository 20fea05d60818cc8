"""FE time-domain runs of several wheelsets: the hand-written car equations, static equilibrium,
the quasi-static limit, the one-wheelset case against simulate(), steady cycles of one and two
cars, the independence of the cars, Hertz contact, and mesh / time-step convergence.

Tolerances are about 3 times the figures measured (quoted in each test)."""
import numpy as np
import pytest

from fst_ros.timedomain import mesh as fe_mesh
from fst_ros.timedomain.car import (car_suspension_forces, train_equations,
                                    vehicle_equations)
from fst_ros.timedomain.profile import SpeedProfile, kmh
from fst_ros.timedomain.simulate import FESettings, simulate
from fst_ros.timedomain.train import (default_duration, settle_time, simulate_train,
                                      static_train_state, train_mean_force,
                                      train_steady_cycle, train_window_layout)
from fst_ros.vehicle.params import TrainParams

W = 107910.0          # static wheelset load of the reference car, N
#: coarse, fast settings for the quasi-static runs
QUASI_STATIC = FESettings(elements_per_slab=48, dt_max=4e-3, margin=18.0, absorber_length=6.0)


@pytest.fixture(scope='module')
def car():
    return TrainParams.reference()


@pytest.fixture(scope='module')
def car80(track, car):
    """The reference car at 80 km/h for 2.5 s (transient below 1e-5 W after 1.1 s)."""
    return simulate_train(track, car, SpeedProfile(kmh(80.0)), duration=2.5)


@pytest.fixture(scope='module')
def two_cars80(track, car):
    """Two reference cars at 80 km/h for 2.5 s."""
    return simulate_train(track, car.replace(n_cars=2), SpeedProfile(kmh(80.0), x0=1.0),
                          duration=2.5)


def _compare(run, ref, t_from):
    """max |dF| / W over all wheelsets and t >= t_from at the common times (ref.dt divides
    run.dt), and max |d rail| / max |rail|."""
    k = int(round(run.info['dt'] / ref.info['dt']))
    assert abs(run.info['dt'] - k * ref.info['dt']) < 1e-9 * run.info['dt']
    n = min(len(run.t), (len(ref.t) - 1) // k + 1)
    sel = run.t[:n] >= t_from
    df = (run.force[:, :n] - ref.force[:, :k * n:k])[:, sel]
    dr = (run.rail[:, :n] - ref.rail[:, :k * n:k])[:, sel]
    return float(np.abs(df).max() / W), float(np.abs(dr).max() / np.abs(ref.rail).max())


# -- the vehicle equations -------------------------------------------------------------------

def test_car_equations(car):
    """Static loads, geometry, self-equilibrated suspension forces, held-wheelset modes."""
    eq = train_equations(car)
    np.testing.assert_allclose(eq.static_loads(), W, rtol=1e-12)
    np.testing.assert_allclose(eq.offsets, [0.0, -2.4, -12.6, -15.0], atol=1e-12)
    assert eq.car_centres[0] == pytest.approx(-7.5)
    # internal forces: no net vertical force and no net moment about the car centre, for any
    # displacements and velocities (positions of the DOFs relative to the car centre)
    x = np.array([0.0, 0.0, 6.3, 0.0, -6.3, 0.0, 7.5, 5.1, -5.1, -7.5])
    bounce = np.array([0, 2, 4, 6, 7, 8, 9])
    rng = np.random.default_rng(1)
    for _ in range(5):
        f = car_suspension_forces(car, rng.normal(size=10), rng.normal(size=10))
        assert abs(f[bounce].sum()) < 1e-6 * np.abs(f).max()
        assert abs(f[bounce] @ x[bounce] + f[1] + f[3] + f[5]) < 1e-6 * np.abs(f).max() * 10
    # hand check of single terms: unit body bounce compresses both secondaries
    f = car_suspension_forces(car, np.eye(10)[0], np.zeros(10))
    assert f[0] == pytest.approx(-2 * car.secondary_stiffness)
    assert f[2] == f[4] == pytest.approx(car.secondary_stiffness)
    freq, rates = eq.held_wheelset_modes()
    print(f'held-wheelset modes {np.round(freq, 3)} Hz, decay rates {np.round(rates, 3)} 1/s')
    np.testing.assert_allclose(freq, [0.93, 1.04, 6.89, 6.89, 9.36, 9.36], atol=0.006)
    # the bogie pitch on its primaries: omega^2 = 2 kp a^2 / I_g
    assert freq[-1] == pytest.approx(np.sqrt(2 * car.primary_stiffness * 1.2**2 / 2000.0)
                                     / (2 * np.pi), rel=1e-9)
    assert 0.7 < eq.slowest_decay_rate() < 0.8


@pytest.mark.parametrize('n_cars', [1, 3])
def test_car_equations_match_the_frequency_domain_assembly(car, n_cars):
    """The hand-written equations give the same contact dynamic stiffness V(w) and geometry as
    the frequency domain's general multibody assembly (fst_ros.vehicle.train)."""
    from fst_ros.vehicle.train import VehicleModel
    p = car.replace(n_cars=n_cars)
    eq = train_equations(p)
    model = VehicleModel.from_params(p)
    np.testing.assert_allclose(eq.offsets, model.offsets, atol=1e-12)
    np.testing.assert_allclose(eq.static_loads(), model.static_loads, rtol=1e-12)
    w = 2 * np.pi * np.array([0.3, 0.95, 4.0, 9.4, 40.0])
    V = model.contact_stiffness(w)
    o, wd = eq.partition()
    for k, om in enumerate(w):
        D = eq.K + 1j * om * eq.C - om**2 * eq.M
        S = D[np.ix_(wd, wd)] - D[np.ix_(wd, o)] @ np.linalg.solve(D[np.ix_(o, o)],
                                                                   D[np.ix_(o, wd)])
        assert np.abs(-S - V[k]).max() <= 1e-10 * np.abs(V[k]).max()


def test_default_duration(track, car, vehicle):
    """Half vehicle: as simulate(); car: its slowest (body) mode decays by 1e-2."""
    from fst_ros.timedomain.simulate import settle_time as settle_half
    assert settle_time(vehicle) == pytest.approx(settle_half(vehicle), rel=1e-9)
    rate = train_equations(car).slowest_decay_rate()
    assert settle_time(car) == pytest.approx(np.log(100.0) / rate, rel=1e-12)
    v = kmh(80.0)
    assert default_duration(track, car, SpeedProfile(v)) == pytest.approx(
        settle_time(car) + 4 * track.L / v)


# -- static and quasi-static --------------------------------------------------------------

def test_static_state_is_mirror_symmetric(track, car):
    """Two cars at rest: the static rail deflection under wheelset j with the leading wheelset
    at x equals that under wheelset n + 1 - j at the mirrored position (the track is symmetric
    about a joint, the train front to back); the contact forces are the static loads."""
    p = car.replace(n_cars=2)
    eq = train_equations(p)
    mesh = fe_mesh.build_mesh(track, -60.0, 60.0, 48)
    x1 = 1.7 + 18.0
    a, b = x1 + eq.offsets, -(x1 + eq.offsets)[::-1]
    qa, za, Ra = static_train_state(mesh, eq, a)
    qb, zb, Rb = static_train_state(mesh, eq, b)
    ya = [fe_mesh.rail_under_load(mesh, qa, x, r) for x, r in zip(a, Ra)]
    yb = [fe_mesh.rail_under_load(mesh, qb, x, r) for x, r in zip(b, Rb)]
    np.testing.assert_allclose(Ra, W, rtol=1e-12)
    np.testing.assert_allclose(ya, yb[::-1], rtol=1e-9)
    assert np.ptp(ya) > 0.01 * np.mean(ya)        # the wheelsets sit at different phases
    # the vehicle rests on the deflected rail: wheelsets at the rail, springs compressed
    np.testing.assert_allclose(za[eq.wheel_dofs], ya, rtol=1e-12)


def test_very_slow_train_follows_the_static_state(track, car):
    """Two cars at 1 km/h: after the start (a jolt of 3e-4 W from the sudden speed) the
    contact forces are the static loads (measured 3.5e-6 W) and the rail under every wheelset
    is the static deflection under all wheelsets at their positions (measured 3.9e-5)."""
    p = car.replace(n_cars=2)
    res = simulate_train(track, p, SpeedProfile(kmh(1.0), x0=2.0), duration=3.0,
                         settings=QUASI_STATIC)
    late = res.t > 0.5
    err_f = np.abs(res.force[:, late] / W - 1.0).max()
    eq = train_equations(p)
    length, lead = train_window_layout(track, QUASI_STATIC, eq.length)
    mesh = fe_mesh.build_mesh(track, 0.0, length, 48)
    offset = np.floor((2.0 - lead) / track.L + 1e-9) * track.L   # the window did not move
    assert res.info['window_shifts'] == 0
    errs = []
    for k in np.linspace(np.flatnonzero(late)[0], len(res.t) - 1, 6).astype(int):
        xs = res.x[k] - offset + eq.offsets
        q, _, R = static_train_state(mesh, eq, xs)
        ref = np.array([fe_mesh.rail_under_load(mesh, q, x, r) for x, r in zip(xs, R)])
        errs.append(np.abs(res.rail[:, k] - ref).max() / np.abs(ref).max())
    print(f'1 km/h, two cars: force {err_f:.1e} W, rail vs static {max(errs):.1e}')
    assert err_f < 1e-5
    assert max(errs) < 1.2e-4
    assert np.ptp(res.rail[:, -1]) > 0.01 * res.rail[:, -1].mean()


# -- the one-wheelset case -----------------------------------------------------------------

def test_one_wheelset_reproduces_simulate(track, vehicle):
    """A VehicleParams is the one-wheelset train: same mesh, time step and history as
    simulate() to round-off amplified by the rigid contact constraint (measured: force
    1.1e-10 W, rail 9e-11)."""
    prof = SpeedProfile(kmh(150.0), x0=0.7)
    a = simulate(track, vehicle, prof, duration=0.4)
    b = simulate_train(track, vehicle, prof, duration=0.4)
    assert b.kind == 'half_vehicle' and b.force.shape == (1, len(a.t))
    assert b.info['dt'] == a.info['dt'] and b.info['n_dof'] == a.info['n_dof']
    np.testing.assert_array_equal(b.x, a.x)
    df = np.abs(b.force[0] - a.force).max() / vehicle.weight
    dr = np.abs(b.rail[0] - a.rail).max() / np.abs(a.rail).max()
    print(f'one wheelset vs simulate: force {df:.1e} W, rail {dr:.1e}')
    assert df < 1e-9 and dr < 1e-9
    np.testing.assert_allclose(b.z[0], a.z1, rtol=1e-10)
    np.testing.assert_allclose(b.body()[0], a.z1, rtol=1e-10)
    np.testing.assert_allclose(b.slab[0], a.slab, rtol=1e-9, atol=1e-15)


# -- steady cycles ------------------------------------------------------------------------

def test_car_steady_cycle(car80):
    """80 km/h after 2.5 s: the cycle is periodic (measured 3.9e-6 W between the last two
    periods: the body modes' transient), every wheelset's mean force is its static load
    (measured 1.6e-6 W, the same transient), the joints excite every wheelset, and the cycle
    is a function of the leading wheelset's slab phase."""
    res = car80
    cyc = train_steady_cycle(res, n_periods=1)
    mean = train_mean_force(res, n_periods=2)
    dmf = cyc.dmf()
    print(f'car 80 km/h: periodicity {cyc.periodicity}, mean/W - 1 {mean / W - 1}, '
          f'DMF {dmf}, {res.info["wall_time"]:.1f} s')
    assert cyc.force.shape == (4, len(cyc.phase)) and cyc.rail.shape == cyc.force.shape
    assert np.all(cyc.periodicity < 1.2e-5)
    np.testing.assert_allclose(mean / W, 1.0, atol=5e-6)
    np.testing.assert_allclose(cyc.mean_force() / W, 1.0, atol=5e-6)
    assert np.all(dmf[:, 0] > 1.002) and np.all(dmf[:, 1] < 0.998)
    assert np.all(np.diff(cyc.phase) > 0) and 0 <= cyc.phase[0] < 1e-9
    assert cyc.phase[-1] < res.slab_length
    last = (res.x >= cyc.x_start - 1e-9) & (res.x < cyc.x_end - 1e-9)
    np.testing.assert_array_equal(cyc.force, res.force[:, last])
    np.testing.assert_allclose(cyc.phase, res.phase[last], atol=1e-9)
    # the wheelsets are at different slab phases: their cycles differ
    assert np.abs(cyc.force[0] - cyc.force[2]).max() > 1e-3 * W


def test_two_cars_steady_cycle(two_cars80, car80):
    """Two cars at 80 km/h after 2.5 s: periodic cycle, mean forces = static loads for all 8
    wheelsets (measured 5.1e-6 W: the body modes' transient, as for one car);
    the track couples the cars (car 2's leading wheelset runs 3 m behind car 1's last), but
    its influence on the leading car is small."""
    res = two_cars80
    cyc = train_steady_cycle(res, n_periods=1)
    mean = train_mean_force(res, n_periods=2)
    print(f'two cars 80 km/h: periodicity {cyc.periodicity.max():.1e}, mean/W - 1 '
          f'{np.abs(mean / W - 1).max():.1e}, {res.info["wall_time"]:.1f} s')
    assert res.force.shape[0] == 8 and res.z.shape[0] == 20
    assert np.all(cyc.periodicity < 3e-5)
    np.testing.assert_allclose(mean / W, 1.0, atol=1.5e-5)
    # car 2 is 3 slabs behind car 1: same phases, but it runs in car 1's track wave
    one = train_steady_cycle(car80, n_periods=1)
    d = np.abs(cyc.force[:4] - one.force).max(axis=1) / W
    amp = np.abs(one.force - W).max(axis=1) / W
    print(f'car 1 of 2 vs a single car, per wheelset: {d} W (dynamic amplitude {amp} W)')
    assert d[0] < 0.05 * amp[0]          # 12.6 m + from car 2: hardly affected
    assert d[3] > 0.1 * amp[3]           # 3 m ahead of car 2: in its deflection bowl
    assert d[0] < d[2] < d[3]


def test_distant_cars_are_independent(track, car):
    """Cars far apart (63 m gap, a multiple of L) hardly feel each other through the track:
    car 2's wheelsets repeat car 1's histories. Only the broadband track waves of car 1's
    start-up jolt (0.1 W at the sudden start) reach car 2 (measured 1.7e-4 W within the first
    0.05 s), afterwards the histories agree to 1.6e-6 W (vehicle DOFs to 3e-6 relative)."""
    p = car.replace(n_cars=2, car_length=78.0)
    s = FESettings(elements_per_slab=48)
    res = simulate_train(track, p, SpeedProfile(kmh(120.0), x0=0.4), duration=0.6, settings=s)
    late = res.t > 0.2
    d = np.abs(res.force[4:] - res.force[:4])[:, late].max() / W
    dz = np.abs(res.z[10:] - res.z[:10])[:, late].max() / np.abs(res.z[:10]).max()
    d0 = np.abs(res.force[4:, :20] - res.force[:4, :20]).max() / W
    print(f'distant cars: force difference {d:.1e} W (first 20 steps {d0:.1e}), vehicle DOFs '
          f'{dz:.1e}; {res.info["flexibility"]}, {res.info["n_dof"]} DOFs')
    assert np.abs(res.force[:4] - W)[:, late].max() > 0.002 * W
    assert d < 5e-6 and dz < 1e-5
    assert d0 < 1e-10          # identical start: the same static state and contact solution


def test_hertz_contact(track, car):
    """Static: each Hertz spring is compressed by its load / kH; dynamic: force = kH times
    the compression; a realistic kH changes the forces a little after the start-up jolt
    (measured 3.5e-3 W), a very stiff one converges to the rigid contact like 1 / kH."""
    prof = SpeedProfile(kmh(120.0))
    s = FESettings(elements_per_slab=48)
    rigid = simulate_train(track, car, prof, duration=0.3, settings=s)
    late = rigid.t > 0.05
    eq = train_equations(car)
    d = {}
    for kH in (1.4e9, 1e12, 1e13):
        soft = simulate_train(track, car.replace(kH=kH), prof, duration=0.3, settings=s)
        comp = soft.z[eq.wheel_dofs] - soft.rail
        np.testing.assert_allclose(comp[:, 0], W / kH, rtol=1e-9)
        np.testing.assert_allclose(soft.force, kH * comp, rtol=1e-6, atol=1e-9 * W)
        d[kH] = np.abs(soft.force - rigid.force)[:, late].max() / W
        assert soft.info['contact'] == 'hertz'
    print(f'car, Hertz vs rigid: {d}')
    assert 1e-3 < d[1.4e9] < 1.2e-2
    assert d[1e13] < 0.2 * d[1e12] and d[1e13] < 1e-4
    assert rigid.info['contact'] == 'rigid'


def test_progress_and_result_accessors(track, car, capsys):
    res = simulate_train(track, car, SpeedProfile(kmh(120.0)), duration=0.01,
                         settings=FESettings(elements_per_slab=24), progress=True)
    assert 'time steps' in capsys.readouterr().err
    cols = res.arrays()
    assert {'force_1', 'rail_4', 'slab_2', 'car1_body_z', 'car1_bogie2_pitch'} <= set(cols)
    np.testing.assert_array_equal(res.bogie(1, 2)[1], res.dof('car1_bogie2_pitch'))
    np.testing.assert_allclose(res.wheelset_position(3), res.x - 15.0)
    # the whole train plus margins is in the window
    assert res.info['track_length'] >= 15.0 + 2 * (30.0 + 18.0)
    assert vehicle_equations(car).n_wheelsets == 4


# -- convergence -----------------------------------------------------------------------------

@pytest.mark.slow
def test_car_mesh_and_time_step_convergence(track, car):
    """120 km/h, 0.5 s from static equilibrium, all four wheelsets, t >= 0.1 s: the force
    error against h = L/192 (time step proportional to h) drops by more than 3 per halving of h
    (measured 2.2e-4 -> 5.9e-5 W), against an eighth of the default time step by more than 2.5
    per halving (2.4e-4 -> 7.2e-5 -> 1.8e-5 W); the defaults are accurate to 1e-4 W and the
    rail displacement to 1.5e-5 of its peak."""
    prof = SpeedProfile(kmh(120.0), x0=0.3)
    run = lambda n, k: simulate_train(track, car, prof, duration=0.5,  # noqa: E731
                                      settings=FESettings(elements_per_slab=n,
                                                          steps_per_element=k))
    mesh = {n: run(n, 12) for n in (48, 96, 192)}
    e_mesh = [_compare(mesh[n], mesh[192], 0.1) for n in (48, 96)]
    steps = {k: run(96, k) for k in (6, 24, 48)}
    steps[12] = mesh[96]
    e_time = [_compare(steps[k], steps[48], 0.1) for k in (6, 12, 24)]
    print(f'car 120 km/h: mesh 48/96 vs 192: {e_mesh}; steps 6/12/24 vs 48: {e_time}')
    assert e_mesh[1][0] < e_mesh[0][0] / 3 and e_mesh[1][0] < 1e-4
    assert e_time[1][0] < e_time[0][0] / 2.5 and e_time[2][0] < e_time[1][0] / 2.5
    assert e_time[1][0] < 1e-4
    assert e_mesh[1][1] < 1e-4 and e_time[1][1] < 1e-4


@pytest.mark.slow
def test_car_does_not_depend_on_the_end_treatment(track, car):
    """Moving window vs a fixed mesh of the whole path with longer margins (contact
    flexibility solved every step there): measured 1.9e-8 W after 0.3 s."""
    prof = SpeedProfile(kmh(120.0))
    s = FESettings(elements_per_slab=48)
    base = simulate_train(track, car, prof, duration=0.6, settings=s)
    full = simulate_train(track, car, prof, duration=0.6,
                          settings=FESettings(elements_per_slab=48, window=False, margin=60.0,
                                              absorber_length=30.0))
    d = np.abs(base.force - full.force)[:, base.t > 0.3].max() / W
    print(f'car window vs full mesh: {d:.1e} W ({base.info["track_length"]} m window, '
          f'{full.info["track_length"]} m mesh, {full.info["flexibility"]})')
    assert full.info['flexibility'] == 'solved per step'
    assert d < 1e-7
