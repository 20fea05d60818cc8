"""The roughness table (H(v, mu) on a speed grid, fixed-frequency interpolation, the phase
modification below the crossover) and the online section precompute.

A small table (6 speeds 20-70 km/h x 32 mu, lambda >= 0.5 m, f <= 40 Hz: ~17 s on 2 cores)
keeps the suite fast; the default table's figures are in docs/roughness.md (benchmarks/).
Measured on it (the tolerances are about 3 times these): mu interpolation at a grid speed
1.0e-8 of max |H|; 45 km/h (between grid speeds) 1.3e-5; the phase modification at 8 km/h
against the direct Periodic-Fourier band 1.7e-4; the online section against the offline
answer with the same table: 9.0e-4 of the rms force at a grid speed, 1.0e-3 between grid
speeds (1.5 % apart); the offline answer from the table against direct solves 1.2e-3.
"""
import math

import numpy as np
import pytest

from fst_ros.roughness import bloch
from fst_ros.roughness.online import (TAIL, RoughnessMap, build_section,
                                      get_or_build_section, load_section, mirrored_profile,
                                      save_section, section_speeds)
from fst_ros.roughness.profile import RoughnessProfile
from fst_ros.roughness.response import DEFAULT_PAD, roughness_response
from fst_ros.roughness.spectra import generate_profile
from fst_ros.roughness.table import RoughnessTable, build_roughness_table
from fst_ros.track.params import TrackParams
from fst_ros.vehicle.grid import TableError
from fst_ros.vehicle.params import VehicleParams
from fst_ros.vehicle.train import VehicleModel

SPEEDS = np.array([20, 30, 40, 50, 60, 70]) / 3.6


class PowerLaw:
    """G(k) = 1e-9 k^-3 m^2/(rad/m)."""

    def psd(self, k):
        return 1e-9 * np.asarray(k, dtype=float) ** -3.0


@pytest.fixture(scope='module')
def track():
    return TrackParams.reference()


@pytest.fixture(scope='module')
def table(track):
    return build_roughness_table(track, [0.0], speeds=SPEEDS, lambda_min=0.5, f_max=40.0)


@pytest.fixture(scope='module')
def record():
    prof = generate_profile(PowerLaw(), 30.0, 0.05, lambda_min=0.5, lambda_max=4.0, seed=2)
    return RoughnessProfile(x0=100.0, dx=prof.dx, r=prof.r)


def _direct(track, v, mu, centre, S):
    return bloch.bloch_receptance(track, v, mu, S, [0.0], centre=centre, band=8).value[0, 0]


@pytest.mark.parametrize('kmh, limit', [(40.0, 3e-8), (45.0, 4e-5)])
def test_table_interpolates_in_mu_and_at_fixed_frequency_in_v(track, table, kmh, limit):
    """At a grid speed only mu is interpolated (measured 1.0e-8 of max |H|); between grid
    speeds the rows are combined at fixed frequency (45 km/h: 1.3e-5)."""
    v = kmh / 3.6
    H_t = table.receptance(v, 0.37, 3, 4)[0, 0]
    H_d = _direct(track, v, 0.37, 3, 4)
    assert np.abs(H_t - H_d).max() < limit * np.abs(H_d).max()


def test_below_the_crossover_the_table_is_the_phase_modification(track, table):
    """8 km/h < v_c = 20 km/h: the stationary band at each frequency (measured 1.7e-4 of
    max |H| against the direct moving-load band: the phase modification's own error, small
    here because 8 km/h over wavelengths >= 0.5 m stays below the first cut-on)."""
    assert table.v_crossover == pytest.approx(20 / 3.6)
    v = 8 / 3.6
    H_t = table.receptance(v, 0.3, 8, 6)[0, 0]
    H_d = _direct(track, v, 0.3, 8, 6)
    err = np.abs(H_t - H_d).max() / np.abs(H_d).max()
    assert 1e-5 < err < 5e-4


def test_table_refuses_speeds_frequencies_and_mismatches(tmp_path, track, table):
    with pytest.raises(ValueError, match='above the table'):
        table.band_at(80 / 3.6, np.array([1.0]))
    with pytest.raises(ValueError, match='beyond the table'):
        table.band_at(60 / 3.6, np.array([60.0]))
    path = table.save(tmp_path / 't.npz')
    back = RoughnessTable.load(path, track=track, offsets=[0.0])
    assert np.array_equal(back.rows[2], table.rows[2]) and np.array_equal(back.pm, table.pm)
    with pytest.raises(TableError, match='another track'):
        RoughnessTable.load(path, track=track.replace(k2=60e6))
    with pytest.raises(TableError, match='wheelsets at'):
        RoughnessTable.load(path, offsets=[0.0, -2.4])
    bad = tmp_path / 'bad.npz'
    bad.write_bytes(path.read_bytes()[:1000])
    with pytest.raises(TableError, match='truncated or corrupt'):
        RoughnessTable.load(bad)


def test_offline_response_with_the_table_matches_the_direct_solve(track, table, record):
    """roughness_response(table=...) against direct solves at 45 km/h (measured 1.2e-3 of
    the rms force), same band."""
    veh = VehicleParams.reference()
    v = 45 / 3.6
    x = np.linspace(105.0, 125.0, 401)
    a = roughness_response(track, veh, v, record, x=x, table=table, parametric=False)
    b = roughness_response(track, veh, v, record, x=x, lambda_min=0.5, f_max=40.0,
                           parametric=False)
    assert a.method == 'periodic-fourier table'
    rms = b.dynamic_rms()[0]
    assert rms > 10.0
    assert np.abs(a.force - b.force).max() < 4e-3 * rms


@pytest.fixture(scope='module')
def section(track, table, record):
    speeds = section_speeds(table.speeds[-1], low=35 / 3.6)
    return build_section(track, VehicleParams.reference(), record, table, joint=0.0,
                         speeds=speeds)


@pytest.mark.parametrize('kmh, limit', [('grid', 3e-3), (45.0, 3e-3)])
def test_online_section_matches_the_offline_answer(track, table, record, section, kmh, limit):
    """The stored series (float16, 6 samples per shortest wavelength, cubic in chainage and
    in speed on a 1.5 % grid) against roughness_response with the same table: measured
    9.0e-4 of the rms force at a grid speed (float16 and chainage interpolation), 1.0e-3 at
    45 km/h."""
    v = section.speeds[7] if kmh == 'grid' else kmh / 3.6
    x = np.linspace(102.0, 128.0, 521)
    # the same analysis period as the section (the band-limited record's tails wrap onto it)
    pad = TAIL + DEFAULT_PAD
    off = roughness_response(track, VehicleParams.reference(), v, record, x=x, table=table,
                             parametric=False, pad=pad)
    on = np.array([section.evaluate(xi, v)[0] for xi in x])[:, 0]
    rms = off.dynamic_rms()[0]
    assert np.abs(on - off.force[0]).max() < limit * rms


def test_online_section_below_the_grid_and_outside(section):
    x = 110.0
    F5, _, _ = section.evaluate(x, section.speeds[0])
    F2, _, dF = section.evaluate(x, 0.5 * section.speeds[0])
    assert np.allclose(F2, 0.25 * F5)
    assert section.evaluate(50.0, 10.0) is None
    assert section.evaluate(x, section.speeds[-1] * 1.01) is None


def test_section_file_round_trip_and_cache(tmp_path, track, table, record, section):
    back = load_section(save_section(section, tmp_path / 's.npz'))
    assert back.evaluate(110.3, 13.0)[0] == pytest.approx(section.evaluate(110.3, 13.0)[0])
    logs = []
    speeds = section.speeds[-6:]
    a = get_or_build_section(track, VehicleParams.reference(), record, table, name='s',
                             joint=0.0, cache=tmp_path, speeds=speeds, log=logs.append)
    b = get_or_build_section(track, VehicleParams.reference(), record, table, name='s',
                             joint=0.0, cache=tmp_path, speeds=speeds, log=logs.append)
    assert logs[0].startswith('built') and logs[1].startswith('loaded')
    assert np.array_equal(a.force[2], b.force[2])


def test_travel_in_minus_x_is_the_mirrored_problem(track, table, record):
    """A train moving in -x over the profile is the same train moving in +x over the mirror
    image: RoughnessMap maps the chainage and (for a train) the wheelset order."""
    veh = VehicleParams.reference()
    model = VehicleModel.from_params(veh)
    speeds = section_speeds(table.speeds[-1], low=50 / 3.6)
    fwd = build_section(track, veh, record, table, joint=0.0, speeds=speeds)
    bwd = build_section(track, veh, mirrored_profile(record), table, joint=0.0, speeds=speeds)
    rmap = RoughnessMap({'s': (fwd, bwd)}, model.offsets, model.reversed_order(), tau=0.7)
    v = 16.0
    for x in (105.0, 117.3):
        back = rmap.evaluate(x, -v)
        ref = bwd.evaluate(-x, v)
        assert back.section == 's' and np.allclose(back.force, ref[0])
    part = rmap.evaluate(110.0, v, accel=-1.0)
    assert part.quasi_steady_error == pytest.approx(
        0.7 * np.abs(fwd.evaluate(110.0, v)[2]).max())
    assert rmap.evaluate(500.0, v) is None
    assert not math.isnan(rmap.nbytes)


def test_quasi_steady_decay_time_is_that_of_the_modes_in_the_band(track):
    """The slab on its bearings (19.0 Hz, 2 m2 / c2 = 0.14 s) inside 0.5-4 m at 40-60 km/h;
    the half vehicle's sprung mass (2.33 Hz, 0.68 s) once the band reaches it."""
    from fst_ros.roughness.quasi_steady import (RoughnessDecayTime, quasi_steady_error,
                                                track_modes, vehicle_modes)
    (f_slab, tau_slab), _ = track_modes(track)
    assert f_slab == pytest.approx(19.02, abs=0.01) and tau_slab == pytest.approx(0.14)
    [(f_body, tau_body)] = vehicle_modes(VehicleParams.reference())
    assert f_body == pytest.approx(2.33, abs=0.01) and tau_body == pytest.approx(0.6831, 1e-3)
    tau = RoughnessDecayTime(track, VehicleParams.reference(), lambda_min=0.5, lambda_max=4.0,
                             f_max=40.0)
    assert tau(40 / 3.6) == tau(60 / 3.6) == pytest.approx(0.14)
    assert tau(30 / 3.6) == pytest.approx(tau_body)          # 4 m at 30 km/h: 2.08 Hz
    assert tau(1 / 3.6) == pytest.approx(0.14)               # nothing in the band: the track
    assert quasi_steady_error(-1.0, 0.14, [10.0, -100.0]) == pytest.approx(14.0)


def test_a_cached_section_is_never_another_vehicles(tmp_path, track, table, record):
    """The section's forces depend on the masses, the suspension and kH, not only on the
    track and the wheelset offsets that the table key covers: a loaded and an empty vehicle
    (same offsets, same table) get sections of their own from one cache (each vehicle
    parameter is in the key: tests/vehicle/test_cache.py)."""
    logs = []
    speeds = section_speeds(table.speeds[-1], low=35 / 3.6)[-4:]
    empty = VehicleParams.reference()
    loaded = empty.replace(M1=1.5 * empty.M1)
    secs = [get_or_build_section(track, veh, record, table, name='s', joint=0.0,
                                 cache=tmp_path, speeds=speeds, log=logs.append)
            for veh in (empty, loaded, loaded)]
    assert [m.split()[0] for m in logs] == ['built', 'built', 'loaded']
    for i in range(speeds.size):
        assert np.array_equal(secs[1].force[i], secs[2].force[i])
        assert not np.array_equal(secs[0].force[i], secs[1].force[i])
