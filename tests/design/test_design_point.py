"""One design point (fst_ros.design.point.evaluate_point): the same numbers as the library's
direct computations, the physics of the bearing stiffness, plain data in and out.

Cheap roughness settings throughout (n_mu 2-4, wavelengths 0.4-2 m): each point takes about
0.3-1 s on one core.
"""
import dataclasses
import math
import pickle

import numpy as np
import pytest

from fst_ros.design.point import (METRICS, band_index, evaluate_point, overall_level,
                                  point_job)
from fst_ros.invert.spectrum import TRACKS, insertion_loss
from fst_ros.roughness.spectra import spectrum
from fst_ros.track.params import TrackParams
from fst_ros.vehicle.params import TrainParams, VehicleParams
from fst_ros.vehicle.train_dmf import train_dmf_curves

CHEAP = dict(n_mu=2, lambda_min=0.4, lambda_max=2.0, f_max=100.0)
V60 = 60 / 3.6


@pytest.fixture(scope='module')
def reference_half():
    track, veh = TrackParams.reference(), VehicleParams.reference()
    return track, veh, evaluate_point(point_job(track, veh, V60, band_hz=20.0, **CHEAP))


@pytest.fixture(scope='module')
def reference_car():
    track, car = TrackParams.reference(), TrainParams.reference()
    return track, car, evaluate_point(point_job(track, car, V60, **CHEAP))


def _energy_sum(levels):
    finite = levels[np.isfinite(levels)]
    return 10.0 * math.log10(np.sum(10.0 ** (finite / 10.0)))


def test_reference_point_is_fst_invert_insertion_loss(reference_half):
    """Levels, overall levels and IL equal a direct insertion_loss call as fst-invert makes it
    (passage spectra and all): measured bit-identical (difference 0.0)."""
    track, veh, r = reference_half
    il = insertion_loss(track, veh, V60, spectrum('cnossos-iso3095'), method='closed-form',
                        **CHEAP)
    np.testing.assert_array_equal(r['centres_Hz'], il.centres)
    for name in TRACKS:
        np.testing.assert_array_equal(r[f'levels_{name}_dB'], il.levels[name])
    total = {name: _energy_sum(il.levels[name]) for name in TRACKS}
    assert r['invert_level_dB'] == total['discrete']
    assert r['invert_level_direct_dB'] == total['direct']
    assert r['il_dB'] == total['direct'] - total['discrete']
    assert r['il_continuous_dB'] == total['direct'] - total['continuous']
    b = int(np.argmin(np.abs(il.centres - 20.0)))
    assert r['band_Hz'] == il.centres[b]
    assert r['band_il_dB'] == il.insertion_loss('discrete')[b]
    assert r['band_il_continuous_dB'] == il.insertion_loss('continuous')[b]
    # the DMF of the smooth-rail solution insertion_loss solved for the joint lines
    np.testing.assert_array_equal(r['dmf'], il.solution.dmf()[:, 0])


@pytest.mark.parametrize('which', ['reference_half', 'reference_car'])
def test_dmf_per_wheelset_is_train_dmf_curves(which, request):
    """Measured: identical (0.0) at the same S; 7.6e-6 (half) / 1.1e-5 (car) against
    train_dmf_curves' own S (tolerance 1e-4 of the load: the test allows that)."""
    track, veh, r = request.getfixturevalue(which)
    ref = train_dmf_curves(track, veh, [V60], S=r['S'], workers=1)
    n_w = 4 if which == 'reference_car' else 1
    assert r['dmf'].shape == r['dmf_min'].shape == (n_w,)
    np.testing.assert_array_equal(r['dmf'], ref['dmf_max'][:, 0])
    np.testing.assert_array_equal(r['dmf_min'], ref['dmf_min'][:, 0])
    assert r['dmf_max'] == ref['dmf_max'][:, 0].max()
    np.testing.assert_array_equal(r['static_loads_N'], ref['static_loads'])
    if which == 'reference_half':          # (the car's choice of S takes 5 s more)
        auto = train_dmf_curves(track, veh, [V60], workers=1)
        assert np.abs(auto['dmf_max'][:, 0] - r['dmf']).max() < 1e-4


def test_softer_bearings_isolate_more_and_load_the_wheel_more():
    """Half vehicle at 60 km/h, k2 12.5-100 MN/m^2: the overall IL falls as k2 rises (softer
    bearings, lower track resonance: measured 8.62, 7.73, 1.59, -3.31 dB) and the DMF rises
    as k2 falls (1.00203 ... 1.01558)."""
    track, veh = TrackParams.reference(), VehicleParams.reference()
    cheap = dict(CHEAP, n_mu=4)
    res = [evaluate_point(point_job(track.replace(k2=k2), veh, V60, **cheap))
           for k2 in (12.5e6, 25e6, 50e6, 100e6)]
    il = np.array([r['il_dB'] for r in res])
    dmf = np.array([r['dmf_max'] for r in res])
    assert np.all(np.diff(il) < -0.5), il
    assert np.all(np.diff(dmf) < 0), dmf
    assert il[0] > 5.0 and il[-1] < 0.0                 # isolates / amplifies


@pytest.mark.noble_smoke
def test_rigid_bearings_are_direct_fixation():
    """k2 -> infinity: the slab sits on the invert, the IL (discrete and continuous) -> 0 as
    1/k2 (measured -0.473, -0.046, -0.005 dB at 1e9, 1e10, 1e11 N/m^2) and the DMF -> 1."""
    track, veh = TrackParams.reference(), VehicleParams.reference()
    res = [evaluate_point(point_job(track.replace(k2=k2), veh, 40 / 3.6, **CHEAP))
           for k2 in (1e9, 1e10, 1e11)]
    il = np.array([abs(r['il_dB']) for r in res])
    assert il[0] < 1.5 and il[1] < 0.15 and il[2] < 0.015, il
    assert np.all(il[1:] / il[:-1] < 0.2), il            # about 1/10 per decade
    assert abs(res[2]['il_continuous_dB'] - res[2]['il_dB']) < 1e-3
    assert abs(res[2]['dmf_max'] - 1.0) < 1e-5


def _plain(value):
    if isinstance(value, np.ndarray):
        return value.dtype.kind in 'fbi'
    return type(value) in (float, int, str)


def test_jobs_and_results_are_plain_data(reference_car):
    track, car, r = reference_car
    job = point_job(track, car, V60, **CHEAP)
    assert isinstance(job, tuple)
    for item in job:
        assert dataclasses.is_dataclass(item) or type(item) in (float, int, str), item
    assert job[6] == 100.0 and job[9] == 0.0                          # f_max, no band
    nolimit = point_job(track, car, V60)
    assert nolimit[6] == math.inf
    assert pickle.loads(pickle.dumps(job)) == job
    assert all(isinstance(k, str) for k in r)
    bad = {k: type(v).__name__ for k, v in r.items() if not _plain(v)}
    assert not bad, bad
    assert set(METRICS) <= set(r) and math.isnan(r['band_il_dB'])
    with pytest.raises(TypeError):
        point_job(track, 'car', V60)


def test_overall_level_and_band_index():
    assert overall_level([60.0, 60.0]) == pytest.approx(60.0 + 10 * math.log10(2), abs=1e-12)
    assert overall_level([70.0, -np.inf, np.nan]) == pytest.approx(70.0, abs=1e-12)
    assert overall_level([-np.inf]) == -math.inf
    centres = 10.0 ** (np.arange(3, 17) / 10.0)
    assert centres[band_index(centres, 20.0)] == pytest.approx(19.95, abs=0.01)
    assert centres[band_index(centres, 31.5)] == pytest.approx(31.62, abs=0.01)
    assert band_index(centres, 100.0) is None and band_index(centres, 0.0) is None
    assert band_index(centres, math.nan) is None
