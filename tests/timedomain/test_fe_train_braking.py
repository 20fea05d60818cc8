"""The car braking: the online solver's quasi-steady prediction against the FE run (issue 12).

The node predicts the steady periodic response at the current speed; while the car brakes,
its slowest modes (the body, on held wheelsets decaying at about 0.75 1/s) lag the speed. The
online solver estimates that lag error as |a| tau sum |dF_n/dv| (tau the slowest decay time)
and flags it above quasi_steady_tol; here the FE run of the reference car braking at 1 m/s^2
from 80 to 40 km/h checks both the prediction and the estimate, wheelset by wheelset.
"""
import numpy as np
import pytest

from fst_ros.timedomain.profile import SpeedProfile, kmh
from fst_ros.timedomain.train import simulate_train
from fst_ros.vehicle.online import Flags, SolverConfig
from fst_ros.vehicle.params import TrainParams
from fst_ros.vehicle.table import speed_grid
from fst_ros.vehicle.train_online import TrainOnlineSolver
from fst_ros.vehicle.train_table import build_train_table

pytestmark = pytest.mark.slow

#: measured (samples after the first second of braking, every wheelset): max |F_FE -
#: F_online| / static load 5.1e-5 (rms 1.9e-5); the estimate (up to 8.9e-4) stays above the
#: error at every sample, by at least 4.2e-4: at the car's decay rates it is an upper bound
MEASURED = dict(max_error=5.1e-5)


def test_car_braking_follows_the_quasi_steady_prediction(track):
    car = TrainParams.reference()
    table = build_train_table(track, car, speed_grid(90 / 3.6, 2 / 3.6), S=10, workers=2)
    t0 = 6.5                                  # steady at 80 km/h first (FE start-up decays)
    prof = SpeedProfile(kmh(80.0), accel=-1.0, t_accel=t0, v_final=kmh(40.0))
    res = simulate_train(track, car, prof, duration=t0 + kmh(40.0), record_every=4)
    solver = TrainOnlineSolver(table, SolverConfig(quasi_steady_tol=1e-3))
    err, est, flagged = [], [], 0
    for k in range(res.t.size):
        p = solver.update(res.v[k], res.x[k], res.t[k])
        if res.t[k] < t0 + 1.0:
            continue
        err.append(np.abs(res.force[:, k] - p.forces).max() / car.wheelset_load)
        est.append(p.quasi_steady_error)
        flagged += bool(p.flags & Flags.NOT_QUASI_STEADY)
    err, est = np.array(err), np.array(est)
    print(f'car braking 80 -> 40 km/h at 1 m/s^2: {err.size} samples, max error '
          f'{err.max():.2e} W (rms {np.sqrt((err ** 2).mean()):.2e}), estimate up to '
          f'{est.max():.2e} W, error - estimate <= {np.max(err - est):.2e} W, {flagged} flagged')
    assert flagged == 0
    assert err.max() <= 3 * MEASURED['max_error']
    assert np.all(err <= est)
