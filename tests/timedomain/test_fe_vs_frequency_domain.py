"""The time-domain FE model against the frequency-domain predictions (issue 7).

The two share no code: FE track, HHT integration and moving contact on one side; the
Periodic-Fourier receptances and harmonic balance (and the node's online solver) on the other.
"""
import numpy as np
import pytest

from fst_ros.timedomain import SpeedProfile, kmh, settle_time, simulate, steady_state_cycle
from fst_ros.track import periodic_fourier as pf
from fst_ros.vehicle.coupling import solve_periodic
from fst_ros.vehicle.online import Flags, OnlineSolver, SolverConfig
from fst_ros.vehicle.params import VehicleParams
from fst_ros.vehicle.table import build_table, speed_grid

pytestmark = pytest.mark.slow

#: The agreement measured for each steady-state case (speed km/h, zeta), W = (M1+M2) g:
#: ``force`` max |F_FE - F_FD| / W over the FE samples of one slab period, ``rail`` max
#: |y_FE - y_FD| / max |y_FD| (rail under the wheel), ``dmf`` max |DMF_FE - DMF_FD| over the
#: maximum and the minimum, ``fe_dmf`` the FE (max, min) DMF to the 5 decimals of docs/physics.md
#: table ("Validation against the time-domain model", which tests/test_readme_numbers.py
#: checks against this table).
MEASURED = {
    (40.0, 0.1): dict(force=9.7e-7, rail=4.6e-7, dmf=5.2e-7, fe_dmf=(1.00290, 0.99718)),
    (80.0, 0.1): dict(force=6.9e-6, rail=5.2e-6, dmf=2.0e-6, fe_dmf=(1.00939, 0.98797)),
    (150.0, 0.1): dict(force=1.6e-5, rail=7.5e-6, dmf=1.0e-5, fe_dmf=(1.04793, 0.94687)),
    (300.0, 0.1): dict(force=4.9e-5, rail=1.0e-5, dmf=1.4e-5, fe_dmf=(1.23532, 0.74584)),
    (40.0, 0.5): dict(force=8.9e-7, rail=2.7e-7, dmf=6.7e-7, fe_dmf=(1.00339, 0.99697)),
    (80.0, 0.5): dict(force=4.7e-6, rail=2.4e-6, dmf=2.8e-6, fe_dmf=(1.01178, 0.99006)),
    (150.0, 0.5): dict(force=1.5e-5, rail=6.1e-6, dmf=9.1e-6, fe_dmf=(1.03902, 0.95655)),
    (300.0, 0.5): dict(force=4.4e-5, rail=7.8e-6, dmf=1.6e-5, fe_dmf=(1.21167, 0.79571)),
}
#: each case must agree within this factor of its measured figures
MARGIN = 3.0


@pytest.mark.parametrize('speed_kmh, zeta', list(MEASURED))
def test_steady_state_agrees_with_the_frequency_domain(track, speed_kmh, zeta):
    """Force, rail displacement and DMF within MARGIN (3) times the agreement measured for
    this case (MEASURED: 1e-6 W at 40 km/h to 5e-5 W at 300 km/h for the force); the FE DMF
    equals the tabulated one to its 5 decimals."""
    measured = MEASURED[speed_kmh, zeta]
    vehicle = VehicleParams.reference().replace(zeta=zeta)
    v = kmh(speed_kmh)
    cyc = steady_state_cycle(simulate(track, vehicle, SpeedProfile(v)), n_periods=1)
    sol = solve_periodic(vehicle, pf.harmonic_receptance(track, v, 24).value[0], v, track.L)
    W = vehicle.weight
    fe_dmf = np.array(cyc.dmf())
    fd_dmf = np.array(sol.dmf())
    dmf_err = np.abs(fe_dmf - fd_dmf).max()
    force_err = np.abs(cyc.force - sol.contact_force(cyc.phase)).max() / W
    rail = sol.rail_displacement(cyc.phase)
    rail_err = np.abs(cyc.rail - rail).max() / np.abs(rail).max()
    print(f'{speed_kmh:g} km/h, zeta {zeta}: DMF FE {fe_dmf[0]:.5f}/{fe_dmf[1]:.5f} FD '
          f'{fd_dmf[0]:.5f}/{fd_dmf[1]:.5f} (difference {dmf_err:.1e}), force {force_err:.1e} W, '
          f'rail {rail_err:.1e}')
    assert force_err <= MARGIN * measured['force']
    assert rail_err <= MARGIN * measured['rail']
    assert dmf_err <= MARGIN * measured['dmf']
    assert np.abs(fe_dmf - measured['fe_dmf']).max() <= 0.5e-5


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
    """zeta = 0.5 at 1 m/s^2: the node's steady-state assumption holds sample by sample
    (measured: max error 1.2e-4 W, at most 0.63 times the node's estimate, nothing flagged)."""
    res, err, est, flagged, braking = _braking(track, table_80, 0.5)
    print(f'zeta 0.5 braking 1 m/s^2: max error {err[braking].max():.1e} W, rms '
          f'{np.sqrt(np.mean(err[braking] ** 2)):.1e} W, max error / estimate '
          f'{(err[braking] / est[braking]).max():.2f}')
    assert err[braking].max() < 2e-4
    assert not flagged[braking].any()
    assert np.all(err[braking] <= est[braking])           # here the estimate bounds the error


def test_quasi_steady_braking_lightly_damped_vehicle_is_flagged(track, table_80):
    """zeta = 0.1 at 1 m/s^2: the sprung mass (decay time 2 M1 / cu = 0.68 s) cannot follow
    while the slab-passing frequency sweeps through its resonances (47 km/h for n = 1, 23 km/h
    for n = 2); the error is larger (measured: up to 2.4e-3 W) and the node flags it.

    The node's estimate |a| tau sum |dF_n/dv| is a first-order lag estimate, not an upper
    bound. Measured here: of the 10 844 braking samples, the actual error exceeds the estimate
    in 101 (0.93 %), by at most 1.9e-4 W (the error is at most 1.15 times the estimate), a few
    km/h below the two resonance speeds just after crossing them (42-44 and 19.5-20.5 km/h,
    all over the slab); these samples are all flagged (their estimates are 1.2e-3 W and more).
    The unflagged predictions are within 5.4e-4 W. Asserted within a factor of about 3.
    """
    res, err, est, flagged, braking = _braking(track, table_80, 0.1)
    exceeded = braking & (err > est)
    excess = (err - est)[braking].max()
    print(f'zeta 0.1 braking 1 m/s^2: max error {err[braking].max():.1e} W, flagged '
          f'{flagged[braking].mean():.1%} of the {braking.sum()} braking samples; the estimate '
          f'is exceeded in {exceeded.sum()} ({exceeded.sum() / braking.sum():.2%}), by at most '
          f'{excess:.1e} W; unflagged error at most {err[braking & ~flagged].max():.1e} W')
    assert 1e-3 < err[braking].max() < 5e-3               # 2.4e-3 W
    assert flagged[braking].any()
    assert np.all(err[braking & ~flagged] <= 1e-3)        # 5.4e-4 W: unflagged are good
    assert exceeded.sum() <= 0.03 * braking.sum()         # 0.93 % of the samples
    assert excess <= 6e-4                                 # 1.9e-4 W
