"""FE time-domain runs: equilibrium of the mean force, rigid-vehicle limit, the exact moving load
on the continuous track, independence of the end treatment, Hertz contact, variable speed."""
import numpy as np
import pytest

from fst_ros.timedomain import analysis, exact
from fst_ros.timedomain import mesh as fe_mesh
from fst_ros.timedomain.profile import SpeedProfile, kmh
from fst_ros.timedomain.simulate import FESettings, simulate


def test_speed_profile_position_is_the_integral_of_the_speed():
    prof = SpeedProfile(kmh(80.0), accel=-1.0, t_accel=1.5, x0=3.0)
    t = np.linspace(0.0, 30.0, 300001)
    v = np.array([prof.speed(tk) for tk in t])
    x = np.array([prof.position(tk) for tk in t])
    integral = 3.0 + np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    assert np.abs(x - integral).max() < 1e-6
    assert prof.stop_time() == pytest.approx(1.5 + kmh(80.0))
    assert prof.speed(29.0) == 0.0 and prof.acceleration(10.0) == -1.0
    assert x[-1] == pytest.approx(3.0 + kmh(80.0) * 1.5 + kmh(80.0) ** 2 / 2.0)
    up = SpeedProfile(10.0, accel=2.0, v_final=20.0)
    assert up.speed(100.0) == 20.0 and up.position(5.0) == pytest.approx(75.0)


def test_window_shift_moves_the_state_by_one_slab(track):
    mesh = fe_mesh.build_mesh(track, 0.0, 5 * track.L, 12)
    dst, src = fe_mesh.slab_shift_map(mesh)
    f = lambda x: np.sin(0.7 * x) + 0.1 * x  # noqa: E731
    q = np.zeros(mesh.n_dof)
    for table in (mesh.rail_dof, mesh.slab_left, mesh.slab_right):
        ok = table[:, 0] >= 0
        q[table[ok, 0]] = f(mesh.x_nodes[ok])
    new = np.zeros_like(q)
    new[dst] = q[src]
    x = mesh.x_nodes[:-12]  # nodes whose state comes from one slab further on
    np.testing.assert_allclose(new[mesh.rail_dof[:len(x), 0]], f(x + track.L))
    np.testing.assert_allclose(new[mesh.slab_left[1:len(x), 0]], f(x[1:] + track.L))
    np.testing.assert_allclose(new[mesh.slab_right[:len(x) - 1, 0]], f(x[:-1] + track.L))
    assert np.all(new[mesh.rail_dof[len(x):, 0]] == 0.0)  # the entering slab is at rest


@pytest.fixture(scope='module')
def steady80(track, vehicle):
    """80 km/h, zeta = 0.5, to the periodic steady state (default duration)."""
    return simulate(track, vehicle.replace(zeta=0.5), SpeedProfile(kmh(80.0)))


def test_mean_contact_force_equals_the_weight(steady80):
    res = steady80
    cycle = analysis.steady_state_cycle(res, n_periods=2)
    fmax, fmin = analysis.dmf(res)
    mean = analysis.mean_force(res, n_periods=2)
    print(f'80 km/h zeta 0.5: mean/W - 1 = {mean / res.weight - 1:.2e}, DMF {fmax:.5f} '
          f'{fmin:.5f}, periodicity {cycle.periodicity:.1e}, info {res.info}')
    assert fmax > 1.003 and fmin < 0.997  # the slab joints do excite the vehicle
    assert cycle.periodicity < 1e-6
    assert mean / res.weight == pytest.approx(1.0, abs=1e-7)
    # binned cycle: same extremes as the raw samples, mean of the bins = weight
    assert cycle.dmf() == pytest.approx((fmax, fmin), abs=1e-6)
    assert cycle.force.mean() / res.weight == pytest.approx(1.0, abs=1e-7)
    assert np.all((cycle.phase >= 0) & (cycle.phase < res.slab_length))


def test_steady_cycle_is_periodic_on_the_slab_phase(steady80):
    """The force at phase s of the last period equals the one of the period before, and the
    cycle is not symmetric in s (the vehicle lags the stiffness variation)."""
    res = steady80
    c1 = analysis.steady_state_cycle(res, n_periods=1)
    c2 = analysis.steady_state_cycle(res, n_periods=2)
    # default binning: one sample per bin and period, at the samples' own phases
    last = (res.x >= c1.x_start - 1e-9) & (res.x < c1.x_end - 1e-9)
    np.testing.assert_allclose(c1.phase, res.phase[last], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(c1.force, res.force[last])
    np.testing.assert_allclose(c2.phase, c1.phase, rtol=0, atol=1e-9)
    np.testing.assert_allclose(c1.force, c2.force, rtol=0, atol=1e-6 * res.weight)
    asym = np.abs(c1.force - c1.force[::-1]).max() / res.weight
    assert asym > 1e-3


@pytest.mark.slow
def test_rigid_suspension_equals_a_single_mass(track, vehicle):
    """ku -> infinity makes M1 + M2 one rigid mass: same contact force as a vehicle whose
    whole mass is unsprung (M1 -> 0)."""
    prof = SpeedProfile(kmh(300.0))
    stiff = vehicle.replace(ku=1e12)
    single = vehicle.replace(M1=1e-6, M2=vehicle.M1 + vehicle.M2)
    a = simulate(track, stiff, prof, duration=0.5)
    b = simulate(track, single, prof, duration=0.5)
    amp = np.abs(b.force - b.weight).max()
    diff = np.abs(a.force - b.force).max()
    print(f'rigid vehicle vs single mass: max diff {diff / amp:.2e} of the dynamic amplitude '
          f'{amp / b.weight:.3f} W')
    assert amp > 0.1 * b.weight
    assert diff < 1e-3 * amp
    # and the real suspension makes a difference
    c = simulate(track, vehicle, prof, duration=0.5)
    assert np.abs(c.force - b.force).max() > 0.05 * amp


@pytest.mark.slow
def test_continuous_track_matches_the_exact_moving_load(track, vehicle):
    """Uniform track at 300 km/h: steady contact force = weight and the rail and slab
    deflections under the wheel equal the wavenumber-integral moving-load solution."""
    uniform = track.replace(slab_joints='continuous')
    v = kmh(300.0)
    res = simulate(uniform, vehicle.replace(zeta=0.5), SpeedProfile(v), duration=1.3)
    late = res.t > 1.0  # after the start-up transient
    rail = exact.moving_load_deflection(uniform, v, 0.0, vehicle.weight)
    slab = exact.moving_load_deflection(uniform, v, 0.0, vehicle.weight, which='slab')
    static = exact.static_rail_deflection(uniform, 0.0, vehicle.weight)
    err_f = np.abs(res.force[late] / res.weight - 1.0).max()
    err_r = np.abs(res.rail[late] / rail - 1.0).max()
    err_s = np.abs(res.slab[late] / slab - 1.0).max()
    print(f'continuous 300 km/h: force {err_f:.1e} W, rail {err_r:.1e}, slab {err_s:.1e} '
          f'(moving/static = {rail / static:.4f})')
    assert abs(rail / static - 1.0) > 5e-3  # the speed effect is resolved ...
    assert err_r < 1e-5 and err_s < 1e-5  # ... to much better than it
    assert err_f < 5e-5


@pytest.mark.slow
@pytest.mark.parametrize('joints', ['free', 'continuous'])
def test_result_does_not_depend_on_the_end_treatment(track, vehicle, joints):
    """Moving window with damped end zones (default) vs a fixed mesh of the whole path with
    longer margins, vs a shorter window with a stronger absorber."""
    tr = track.replace(slab_joints=joints)
    if joints == 'free':
        prof, veh, dur, t_from = SpeedProfile(kmh(300.0)), vehicle, 1.0, 0.5
    else:  # the continuous slab carries slow waves: compare after they have died out
        prof, veh, dur, t_from = SpeedProfile(kmh(150.0)), vehicle.replace(zeta=0.5), 1.5, 1.0
    base = simulate(tr, veh, prof, duration=dur)
    full = simulate(tr, veh, prof, duration=dur,
                    settings=FESettings(window=False, margin=60.0, absorber_length=30.0))
    other = simulate(tr, veh, prof, duration=dur,
                     settings=FESettings(margin=24.0, absorber_length=24.0, absorber_rate=1000))
    late = base.t > t_from
    d_full = np.abs(base.force - full.force)[late].max() / base.weight
    d_other = np.abs(base.force - other.force)[late].max() / base.weight
    lengths = base.info['track_length'], full.info['track_length']
    print(f'{joints}: window vs full mesh {d_full:.1e} W, vs other absorber {d_other:.1e} W '
          f'(window {lengths[0]} m, full mesh {lengths[1]} m)')
    assert full.info['track_length'] > 2 * base.info['track_length']
    assert d_full < 5e-6 and d_other < 5e-6


def test_hertz_contact(track, vehicle):
    """Static: the Hertz spring is compressed by W / kH; dynamic: a very stiff Hertz spring
    is the rigid contact, a realistic one changes the force a little."""
    prof = SpeedProfile(kmh(150.0))
    kH = 1.4e9
    soft = simulate(track, vehicle.replace(kH=kH), prof, duration=0.3)
    assert soft.z2[0] - soft.rail[0] == pytest.approx(vehicle.weight / kH, rel=1e-9)
    rigid = simulate(track, vehicle, prof, duration=0.3)
    assert rigid.info['contact'] == 'rigid' and soft.info['contact'] == 'hertz'
    d = {}
    for k in (1e12, 1e13):
        stiff = simulate(track, vehicle.replace(kH=k), prof, duration=0.3)
        d[k] = np.abs(stiff.force - rigid.force).max() / vehicle.weight
    d_soft = np.abs(soft.force - rigid.force).max() / vehicle.weight
    print(f'Hertz vs rigid: kH = 1.4e9: {d_soft:.1e} W, 1e12: {d[1e12]:.1e}, 1e13: '
          f'{d[1e13]:.1e}')
    assert d[1e13] < 0.2 * d[1e12] and d[1e13] < 3e-5  # converges like 1 / kH
    assert d_soft > 1e-3
    np.testing.assert_allclose(soft.force, kH * (soft.z2 - soft.rail), rtol=1e-7,
                               atol=1e-9 * vehicle.weight)


@pytest.mark.slow
def test_braking_follows_the_quasi_steady_state(track, vehicle):
    """Braking at 1 m/s^2 from 80 km/h (heavily damped vehicle, so the response is quasi
    steady): the wheel follows the braking trajectory and the force over the last slab
    period matches the constant-speed steady state at that period's mean speed."""
    veh = vehicle.replace(zeta=0.5)
    prof = SpeedProfile(kmh(80.0), accel=-1.0, t_accel=1.5, v_final=kmh(60.0))
    res = simulate(track, veh, prof, duration=prof.t_accel + (kmh(80.0) - kmh(60.0)) + 0.01)
    np.testing.assert_allclose(res.x, [prof.position(t) for t in res.t], rtol=0, atol=1e-9)
    assert res.v[-1] == pytest.approx(kmh(60.0))
    assert np.all(np.diff(res.v) <= 1e-12)
    # last complete slab period while braking
    L = track.L
    j = int(res.x[-1] // L)
    sel = (res.x >= (j - 1) * L) & (res.x < j * L)
    v_mean = L / (res.t[sel][-1] - res.t[sel][0] + res.info['dt'])
    ref = simulate(track, veh, SpeedProfile(v_mean))
    cyc = analysis.steady_state_cycle(ref, n_periods=1, n_bins=60)
    got = np.interp(res.x[sel] - (j - 1) * L, cyc.phase, cyc.force / veh.weight, period=L)
    dev = np.abs(res.force[sel] / veh.weight - got).max()
    amp = np.abs(cyc.force / veh.weight - 1.0).max()
    print(f'braking: last period at {3.6 * v_mean:.1f} km/h, deviation {dev:.1e} W '
          f'of amplitude {amp:.1e} W')
    assert dev < 0.1 * amp


def test_mass_layer_slab_runs_and_has_no_joints(track, vehicle):
    """EI2 = 0 (slab as a mass layer) runs; free joints then change nothing."""
    prof = SpeedProfile(kmh(150.0))
    runs = [simulate(track.replace(EI2=0.0, slab_joints=j), vehicle, prof, duration=0.3,
                     settings=FESettings(elements_per_slab=48)) for j in ('free', 'continuous')]
    diff = np.abs(runs[0].force - runs[1].force).max() / vehicle.weight
    slab = np.abs(runs[0].slab - runs[1].slab).max() / np.abs(runs[1].slab).max()
    print(f'EI2 = 0, free vs continuous: force {diff:.1e} W, slab {slab:.1e}')
    assert diff < 2e-5 and slab < 1e-4
    # with a stiff slab the joints do matter
    stiff = simulate(track, vehicle, prof, duration=0.3, settings=FESettings(elements_per_slab=48))
    assert np.abs(stiff.force - runs[0].force).max() > 1e-3 * vehicle.weight
