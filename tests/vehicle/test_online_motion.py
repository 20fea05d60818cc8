"""The online solver's motion state: acceleration from the measured speeds, reset."""
import numpy as np

from fst_ros.vehicle.online import Flags, OnlineSolver, SolverConfig


def test_constant_speed_beyond_the_table_is_steady_not_flagged(small_table):
    """Clamped speeds used to give |a| ~ 400 m/s^2 at constant speed, flagging every sample."""
    solver = OnlineSolver(small_table, SolverConfig(quasi_steady_tol=1e-3))
    v = 1.3 * small_table.max_speed                              # 117 km/h, table to 90
    preds = [solver.update(v, v * k * 0.02, k * 0.02) for k in range(250)]
    assert all(p.flags & Flags.SPEED_CLAMPED for p in preds)
    assert not any(p.flags & Flags.NOT_QUASI_STEADY for p in preds)
    assert solver.state.accel == 0.0


def test_acceleration_is_measured_across_the_clamp(small_table):
    """Accelerating at 1 m/s^2 through the table maximum: the filter sees 1 m/s^2 throughout."""
    solver = OnlineSolver(small_table, SolverConfig())
    vmax = small_table.max_speed
    t = np.arange(0.0, 6.0, 0.02)
    v = vmax - 3.0 + t
    for tk, vk in zip(t, v):
        solver.update(vk, 0.0, tk)
    # the filter (time constant 0.5 s) has settled to 8e-6 after 6 s; the clamp adds nothing
    assert abs(solver.state.accel - 1.0) < 3e-5


def test_reset_motion_forgets_time_and_acceleration_keeps_the_solution(small_table):
    solver = OnlineSolver(small_table, SolverConfig())
    for k in range(50):
        solver.update(10.0 + 0.1 * k, 0.0, k * 0.02)
    force = solver.state.force_h.copy()
    solver.reset_motion()
    st = solver.state
    assert st.last_time is None and st.last_speed is None and st.accel == 0.0
    assert np.array_equal(st.force_h, force)
    solver.update(14.9, 0.0, 1e6)                  # a time far away: no acceleration spike
    assert solver.state.accel == 0.0
