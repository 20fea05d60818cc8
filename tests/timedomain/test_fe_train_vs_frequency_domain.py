"""The FE time-domain train against the frequency-domain train coupling (reference car).

The two share no code: FE track, hand-written car equations (fst_ros.timedomain.car), HHT
integration with all wheelsets' contacts solved together on one side; the track's
cross-receptances, the general multibody assembly and harmonic balance of
:func:`fst_ros.vehicle.train_coupling.steady_response` on the other. Both give every wheelset's
contact force and the rail displacement under it as functions of the leading wheelset's slab
phase s.
"""
import numpy as np
import pytest

from fst_ros.timedomain.profile import SpeedProfile, kmh
from fst_ros.timedomain.train import simulate_train, train_steady_cycle
from fst_ros.vehicle.params import TrainParams
from fst_ros.vehicle.train_coupling import steady_response

pytestmark = pytest.mark.slow

#: Agreement measured per speed (km/h) for the reference car (default FE settings and
#: duration, one steady slab period): ``force`` max over wheelsets and the FE samples of
#: |F_FE - F_FD| / static load, ``rail`` max over wheelsets of max |y_FE - y_FD| / max |y_FD|
#: (rail under the wheelset), ``dmf`` max |DMF_FE - DMF_FD| over wheelsets, max and min;
#: ``fe_dmf`` the FE (max, min) DMF of wheelsets 1..4 (for information). Measured with
#: steady_response's defaults (truncation tolerance 1e-5 of the load), re-measured on main
#: with the Filon-type cross-receptance pass (the same figures; FE runs 13, 33, ~40 s).
MEASURED = {
    40.0: dict(force=3.1e-6, rail=1.5e-6, dmf=2.5e-6,
               fe_dmf=((1.00076, 0.99950), (1.00114, 0.99922), (1.00076, 0.99950),
                       (1.00114, 0.99921))),
    80.0: dict(force=4.1e-6, rail=8.4e-7, dmf=3.0e-6,
               fe_dmf=((1.00335, 0.99764), (1.00316, 0.99638), (1.00329, 0.99770),
                       (1.00311, 0.99643))),
    120.0: dict(force=7.4e-6, rail=2.3e-6, dmf=7.3e-6,
                fe_dmf=((1.00766, 0.99451), (1.00796, 0.99443), (1.00746, 0.99459),
                        (1.00801, 0.99419))),
}
#: each case must agree within this factor of its measured figures ...
MARGIN = 3.0
#: ... and within the requirement: force 1e-4 of the static load, rail 1e-3 of its peak
REQUIRED = dict(force=1e-4, rail=1e-3)


@pytest.mark.parametrize('speed_kmh', list(MEASURED))
def test_car_steady_state_agrees_with_the_frequency_domain(track, speed_kmh):
    """Every wheelset's force within 1e-4 of the static load and rail displacement within
    1e-3 of its peak (the requirement), and within MARGIN times the MEASURED agreement
    (force 3e-6 to 7e-6 of the load, rail 1e-6 to 2e-6 of its peak)."""
    train = TrainParams.reference()
    v = kmh(speed_kmh)
    res = simulate_train(track, train, SpeedProfile(v))
    cyc = train_steady_cycle(res, n_periods=1)
    sol = steady_response(track, train, v)
    loads = np.asarray(sol.static_loads, dtype=float)
    np.testing.assert_allclose(loads, res.static_loads, rtol=1e-12)
    f_fd = np.asarray(sol.contact_force(cyc.phase))
    y_fd = np.asarray(sol.rail_displacement(cyc.phase))
    assert f_fd.shape == cyc.force.shape and y_fd.shape == cyc.rail.shape
    force_err = (np.abs(cyc.force - f_fd).max(axis=1) / loads)
    rail_err = np.abs(cyc.rail - y_fd).max(axis=1) / np.abs(y_fd).max(axis=1)
    fe_dmf = cyc.dmf()
    fd_dmf = np.column_stack([f_fd.max(axis=1), f_fd.min(axis=1)]) / loads[:, None]
    dmf_err = np.abs(fe_dmf - fd_dmf).max()
    print(f'{speed_kmh:g} km/h: force {force_err.max():.1e} W (per wheelset '
          f'{np.array2string(force_err, precision=1)}), rail {rail_err.max():.1e}, DMF '
          f'{dmf_err:.1e}; FE DMF {np.round(fe_dmf, 5).tolist()}; periodicity '
          f'{cyc.periodicity.max():.1e}; {res.info["n_steps"]} steps, '
          f'{res.info["wall_time"]:.0f} s')
    assert force_err.max() <= REQUIRED['force']
    assert rail_err.max() <= REQUIRED['rail']
    measured = MEASURED[speed_kmh]
    assert force_err.max() <= MARGIN * measured['force']
    assert rail_err.max() <= MARGIN * measured['rail']
    assert dmf_err <= MARGIN * measured['dmf']
    assert np.abs(fe_dmf - np.array(measured['fe_dmf'])).max() <= 1e-5


#: two reference cars at 80 km/h (8 wheelsets): measured force 4.2e-6 of the load (worst
#: wheelset), rail 1.3e-6 of its peak; FE 31 s
TWO_CARS = dict(force=4.2e-6, rail=1.3e-6)


def test_two_car_train_agrees_with_the_frequency_domain(track):
    """A train of two cars (car 2's front bogie 3 m behind car 1's rear one, interacting
    through the track): every wheelset within MARGIN times the measured agreement; and the
    interaction is real: car 1's rear wheelsets differ from a lone car's by > 1e-3 W."""
    train = TrainParams.reference().replace(n_cars=2)
    v = kmh(80.0)
    cyc = train_steady_cycle(simulate_train(track, train, SpeedProfile(v)), n_periods=1)
    sol = steady_response(track, train, v)
    loads = sol.static_loads
    f_fd = sol.contact_force(cyc.phase)
    y_fd = sol.rail_displacement(cyc.phase)
    force_err = np.abs(cyc.force - f_fd).max(axis=1) / loads
    rail_err = np.abs(cyc.rail - y_fd).max(axis=1) / np.abs(y_fd).max(axis=1)
    print(f'two cars, 80 km/h: force {force_err.max():.1e} W, rail {rail_err.max():.1e}')
    assert force_err.max() <= MARGIN * TWO_CARS['force']
    assert rail_err.max() <= MARGIN * TWO_CARS['rail']
    lone = steady_response(track, TrainParams.reference(), v).contact_force(cyc.phase)
    change = np.abs(cyc.force[:4] - lone).max(axis=1) / loads[:4]
    assert change[2:].min() > 1e-3 and change[:2].max() < 3e-5
