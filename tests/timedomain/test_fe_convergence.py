"""Mesh and time-step refinement of the FE time-domain runs converge, and the defaults are
accurate to well below 0.05 % of the wheel load."""
import numpy as np
import pytest

from fst_ros.timedomain import convergence
from fst_ros.timedomain.profile import kmh
from fst_ros.track.params import TrackParams
from fst_ros.vehicle.params import VehicleParams


@pytest.fixture(scope='module')
def params():
    return TrackParams.reference(), VehicleParams.reference()


def _check_monotone(levels, factor):
    errs = [lv.force_max for lv in levels[:-1]]
    for a, b in zip(errs[:-1], errs[1:]):
        assert b < a / factor, errs


@pytest.mark.slow
def test_mesh_refinement_converges(params):
    """300 km/h over the discontinuous slabs, common time step: the force error against
    h = L/192 drops by more than 3 per halving of h."""
    track, vehicle = params
    levels = convergence.mesh_refinement(track, vehicle, kmh(300.0), 0.5,
                                         elements=(24, 48, 96, 192))
    print('\n' + convergence.format_levels(levels, '300 km/h mesh refinement'))
    _check_monotone(levels, 3.0)
    assert levels[2].force_max < 1e-4  # h = L/96 (the default)
    assert all(lv.rail_max < 1e-4 for lv in levels[1:])


@pytest.mark.slow
def test_time_step_refinement_converges(params):
    """300 km/h, h = L/96: the error against dt/8 drops about four-fold per halving of dt
    (second order)."""
    track, vehicle = params
    levels = convergence.time_refinement(track, vehicle, kmh(300.0), 0.5, steps=(4, 8, 16, 32))
    print('\n' + convergence.format_levels(levels, '300 km/h time-step refinement'))
    _check_monotone(levels, 2.5)
    orders = convergence.observed_orders(levels, 'force_rms')
    assert min(orders) > 1.5, orders
    assert levels[2].force_max < 1e-4  # 16 steps per element


@pytest.mark.slow
@pytest.mark.parametrize('speed', [40.0, 80.0])
def test_default_settings_accuracy(params, speed):
    """Default settings against half the element length and a quarter of the time step."""
    track, vehicle = params
    lv = convergence.default_accuracy(track, vehicle, kmh(speed), 0.6)
    print(f'{speed} km/h defaults (h = {lv.h} m, dt = {lv.dt:.3e} s): max|dF| = '
          f'{lv.force_max:.1e} W, rms {lv.force_rms:.1e} W, rail {lv.rail_max:.1e}')
    assert lv.force_max < 1e-4
    assert lv.rail_max < 2e-5
    assert np.isfinite(lv.force_rms) and lv.force_rms < lv.force_max
