"""Half-vehicle harmonic balance: limits, equilibrium, consistency, truncation."""
import math

import numpy as np
import pytest

from fst_ros.track import periodic_fourier as pf
from fst_ros.vehicle import coupling as cp

KMH = 1 / 3.6


@pytest.fixture(scope='module')
def H_at(track):
    cache = {}

    def get(v, S=16):
        if (v, S) not in cache:
            cache[v, S] = pf.harmonic_receptance(track, v, S).value[0]
        return cache[v, S]
    return get


def _single_mass(H, mass, weight, speed, L):
    """Independent harmonic balance of a rigid mass on the rail: M y'' = W - F, y = H F."""
    S = (H.shape[0] - 1) // 2
    w = cp.harmonic_frequencies(speed, L, S)
    rhs = np.zeros(2 * S + 1, dtype=complex)
    rhs[S] = weight
    return np.linalg.solve(np.eye(2 * S + 1) - (mass * w ** 2)[:, None] * H, rhs)


@pytest.mark.parametrize('speed', [0.0, 30 * KMH, 150 * KMH])
def test_mean_force_is_the_weight_and_balance_holds(track, vehicle, H_at, speed):
    sol = cp.solve_periodic(vehicle, H_at(speed), speed, track.L)
    S = sol.S
    assert sol.force[S] == pytest.approx(vehicle.weight, rel=1e-12)   # static equilibrium
    assert sol.residual < 1e-12
    # real in time: conjugate-symmetric harmonics
    for x in (sol.force, sol.rail, sol.unsprung, sol.sprung):
        assert np.abs(x[::-1] - x.conj()).max() <= 1e-9 * np.abs(x).max()
    # rigid contact: the wheel follows the rail
    assert np.allclose(sol.unsprung, sol.rail)


@pytest.mark.noble_smoke
def test_low_speed_limit_is_the_static_solution(track, vehicle, H_at):
    s = np.linspace(0, 6, 13)
    static = pf.moving_load_response(track, 0.0, 0.0, s).value.real * vehicle.weight
    for speed in (0.0, 0.05):
        sol = cp.solve_periodic(vehicle, H_at(speed), speed, track.L)
        f = sol.contact_force(s)
        assert np.abs(f - vehicle.weight).max() < 1e-6 * vehicle.weight
        y = sol.rail_displacement(s)
        # 16 harmonics of the static profile: truncation of the Fourier series only
        assert np.abs(y - static).max() < 1e-4 * static.max()
    # the sprung mass hangs below its unloaded position by M1 g / ku on top of the wheel
    sol = cp.solve_periodic(vehicle, H_at(0.0), 0.0, track.L)
    assert sol.sprung[sol.S] - sol.unsprung[sol.S] == pytest.approx(
        vehicle.M1 * vehicle.g / vehicle.ku)


@pytest.mark.parametrize('speed', [40 * KMH, 120 * KMH, 250 * KMH])
def test_rigid_vehicle_limits_equal_a_single_mass(track, vehicle, H_at, speed):
    H = H_at(speed)
    stiff = cp.solve_periodic(vehicle.replace(ku=1e14), H, speed, track.L)
    ref = _single_mass(H, vehicle.M1 + vehicle.M2, vehicle.weight, speed, track.L)
    dyn = np.abs(ref - ref[len(ref) // 2] * (np.arange(len(ref)) == len(ref) // 2)).max()
    assert np.abs(stiff.force - ref).max() < 1e-5 * dyn
    light = vehicle.replace(M1=1e-6, M2=vehicle.M1 + vehicle.M2)
    sol = cp.solve_periodic(light, H, speed, track.L)
    assert np.abs(sol.force - ref).max() < 1e-5 * dyn


def test_hertz_contact_limits(track, vehicle, H_at):
    speed = 200 * KMH
    H = H_at(speed)
    rigid = cp.solve_periodic(vehicle, H, speed, track.L)
    stiff = cp.solve_periodic(vehicle.replace(kH=1e15), H, speed, track.L)
    assert np.abs(stiff.force - rigid.force).max() < 1e-5 * vehicle.weight
    soft = cp.solve_periodic(vehicle.replace(kH=1.4e9), H, speed, track.L)
    # the contact spring is compressed by F/kH: the wheel rides below the rail surface
    assert np.allclose(soft.unsprung, soft.rail + soft.force / 1.4e9)
    assert soft.force[soft.S] == pytest.approx(vehicle.weight, rel=1e-12)
    assert soft.residual < 1e-12


def test_dmf_grows_with_speed_and_damping_bounds_it(track, vehicle, H_at):
    amp = []
    for v in (20 * KMH, 120 * KMH, 280 * KMH):
        dmax, dmin = cp.solve_periodic(vehicle, H_at(v), v, track.L).dmf()
        assert dmax > 1.0 > dmin
        amp.append(dmax - dmin)
    assert amp[0] < amp[1] < amp[2]
    v = 280 * KMH
    light = cp.solve_periodic(vehicle, H_at(v), v, track.L).dmf()
    heavy = cp.solve_periodic(vehicle.replace(zeta=0.5), H_at(v), v, track.L).dmf()
    assert heavy[1] > light[1]        # more suspension damping: less unloading at 280 km/h


def test_loss_of_contact_is_reported(track, vehicle):
    """Stiff pads on soft, short, flexible slabs at 400 km/h unload the wheel completely."""
    harsh = track.replace(EI2=1e8, k1=4e8, k2=1e7, L=3.0)
    v = 400 * KMH
    H = pf.harmonic_receptance(harsh, v, 16).value[0]
    sol = cp.solve_periodic(vehicle.replace(zeta=0.05), H, v, harsh.L)
    assert sol.loss_of_contact and sol.dmf()[1] < 0.0
    ref = cp.solve_periodic(vehicle, pf.harmonic_receptance(track, v, 16).value[0], v, track.L)
    assert not ref.loss_of_contact


def test_truncation_error_decreases_with_S(track, vehicle, H_at):
    v = 250 * KMH
    H = H_at(v, 32)
    errs = cp.truncation_errors(vehicle, H, v, track.L, [4, 8, 16, 24])
    assert all(b < a for a, b in zip(errs, errs[1:]))
    assert errs[-1] < 1e-5
    # the leading block of the S=32 matrix is the S=16 matrix
    assert np.allclose(cp.central_block(H, 16), H_at(v, 16), rtol=0,
                       atol=1e-6 * np.abs(H).max())


def test_sprung_resonance_follows_the_slab_passing_frequency(track, vehicle, H_at):
    """Sprung-mass motion peaks where v / L meets its natural frequency on the suspension."""
    from fst_ros.vehicle.dmf import vehicle_track_resonances
    f1 = vehicle_track_resonances(track, vehicle)[0]
    assert f1 == pytest.approx(math.sqrt(vehicle.ku / vehicle.M1) / (2 * math.pi), rel=0.1)
    speeds = np.linspace(0.6, 1.4, 17) * f1 * track.L
    amp = [abs(cp.solve_periodic(vehicle, H_at(v), v, track.L).sprung[16 + 1]) /
           abs(cp.solve_periodic(vehicle, H_at(v), v, track.L).unsprung[16 + 1])
           for v in speeds]
    peak = speeds[int(np.argmax(amp))]
    assert peak == pytest.approx(f1 * track.L, rel=0.08)
