"""The time-domain FE model against the frequency-domain predictions (issue 7).

The two share no code: FE track, HHT integration and moving contact on one side; the
Periodic-Fourier receptances and harmonic balance (and the node's online solver) on the other.
"""
import numpy as np
import pytest

from fst_ros.timedomain import SpeedProfile, kmh, settle_time, simulate, steady_state_cycle
from fst_ros.track import periodic_fourier as pf
from fst_ros.track.params import TrackParams
from fst_ros.vehicle.coupling import solve_periodic
from fst_ros.vehicle.online import Flags, OnlineSolver, SolverConfig
from fst_ros.vehicle.params import VehicleParams
from fst_ros.vehicle.table import build_table, speed_grid

pytestmark = pytest.mark.slow


@pytest.fixture(scope='module')
def track():
    return TrackParams.reference()


@pytest.mark.parametrize('zeta', [0.1, 0.5])
@pytest.mark.parametrize('speed_kmh', [40.0, 80.0, 150.0, 300.0])
def test_steady_state_agrees_with_the_frequency_domain(track, speed_kmh, zeta):
    """DMF within 0.2 % of (M1+M2) g, rail displacement under the wheel within 1 %."""
    vehicle = VehicleParams.reference().replace(zeta=zeta)
    v = kmh(speed_kmh)
    cyc = steady_state_cycle(simulate(track, vehicle, SpeedProfile(v)), n_periods=1)
    sol = solve_periodic(vehicle, pf.harmonic_receptance(track, v, 24).value[0], v, track.L)
    W = vehicle.weight
    fe_max, fe_min = cyc.dmf()
    fd_max, fd_min = sol.dmf()
    assert abs(fe_max - fd_max) <= 0.002 and abs(fe_min - fd_min) <= 0.002
    force = sol.contact_force(cyc.phase)
    assert np.abs(cyc.force - force).max() <= 0.002 * W
    rail = sol.rail_displacement(cyc.phase)
    assert np.abs(cyc.rail - rail).max() <= 0.01 * np.abs(rail).max()
    print(f'{speed_kmh:g} km/h, zeta {zeta}: DMF FE {fe_max:.5f}/{fe_min:.5f} FD '
          f'{fd_max:.5f}/{fd_min:.5f}, force {np.abs(cyc.force - force).max() / W:.1e} W, '
          f'rail {np.abs(cyc.rail - rail).max() / np.abs(rail).max():.1e}')


@pytest.fixture(scope='module')
def table_80(track):
    return build_table(track, VehicleParams.reference(), speed_grid(85 / 3.6, 1 / 3.6), S=12,
                       check_every=20, workers=2)


def _braking(track, table, zeta, decel=1.0):
    """FE braking run from 80 km/h to a stop, and the online solver fed its (v, x, t)."""
    vehicle = VehicleParams.reference().replace(zeta=zeta)
    ts = settle_time(vehicle)
    prof = SpeedProfile(kmh(80.0), accel=-decel, t_accel=ts)
    res = simulate(track, vehicle, prof, duration=ts + kmh(80.0) / decel, record_every=8)
    online = OnlineSolver(type(table)(
        speeds=table.speeds, H=table.H, track=track, vehicle=vehicle,
        quadrature_errors=table.quadrature_errors, truncation_errors=table.truncation_errors,
        interpolation_error=0.0, interpolation_displacement_error=0.0,
        interpolation_checks=table.interpolation_checks),
        SolverConfig(speed_tol=0.0, quasi_steady_tol=1e-3))
    preds = [online.update(v, x, time=t) for v, x, t in zip(res.v, res.x, res.t)]
    W = vehicle.weight
    err = np.abs(res.force - np.array([p.force for p in preds])) / W
    est = np.array([p.quasi_steady_error for p in preds])
    flagged = np.array([bool(p.flags & Flags.NOT_QUASI_STEADY) for p in preds])
    braking = (res.t > ts + 0.5) & (res.v > kmh(5.0))
    return res, err, est, flagged, braking


def test_quasi_steady_braking_heavily_damped_vehicle(track, table_80):
    """zeta = 0.5 at 1 m/s^2: the node's steady-state assumption holds sample by sample."""
    res, err, est, flagged, braking = _braking(track, table_80, 0.5)
    print(f'zeta 0.5 braking 1 m/s^2: max error {err[braking].max():.1e} W, rms '
          f'{np.sqrt(np.mean(err[braking] ** 2)):.1e} W')
    assert err[braking].max() < 2e-4
    assert not flagged[braking].any()


def test_quasi_steady_braking_lightly_damped_vehicle_is_flagged(track, table_80):
    """zeta = 0.1 at 1 m/s^2: the sprung mass (decay time 2 M1 / cu = 0.68 s) cannot follow
    while the slab-passing frequency sweeps through its resonance (46 km/h); the error is
    larger, the node flags it, and its estimate bounds the actual error."""
    res, err, est, flagged, braking = _braking(track, table_80, 0.1)
    print(f'zeta 0.1 braking 1 m/s^2: max error {err[braking].max():.1e} W, flagged '
          f'{flagged[braking].mean():.0%} of the braking samples')
    assert 1e-3 < err[braking].max() < 5e-3
    assert flagged[braking].any()
    assert np.all(err[braking & ~flagged] <= 1e-3)        # unflagged predictions are good
    assert np.all(err[braking] <= est[braking] + 3e-4)    # the estimate is an upper bound
