"""Benchmark (issue 7): time-domain FE to the periodic steady state at 80 km/h against the
frequency-domain answer, from a table lookup and from scratch, measured side by side.

All three give the contact force over one slab at 80 km/h; the script prints the times, the
ratios and how far the answers are apart (fraction of (M1+M2) g).
"""
import time

import numpy as np
from threadpoolctl import threadpool_limits

from fst_ros.timedomain import SpeedProfile, kmh, simulate, steady_state_cycle
from fst_ros.track import periodic_fourier as pf
from fst_ros.track.params import TrackParams
from fst_ros.vehicle.coupling import solve_periodic
from fst_ros.vehicle.online import OnlineSolver
from fst_ros.vehicle.params import VehicleParams
from fst_ros.vehicle.cache import get_or_build
from fst_ros.vehicle.table import speed_grid


def main():
    track, vehicle = TrackParams.reference(), VehicleParams.reference()
    v = kmh(80.0)
    table, _ = get_or_build(track, vehicle, speed_grid(120 / 3.6, 1 / 3.6),
                            log=lambda m: None)
    with threadpool_limits(limits=1):
        t0 = time.perf_counter()
        res = simulate(track, vehicle, SpeedProfile(v))
        t_fe = time.perf_counter() - t0
        cyc = steady_state_cycle(res, n_periods=1)

        t0 = time.perf_counter()
        solver = OnlineSolver(table)
        lookup = np.array([solver.update(v, s).force for s in cyc.phase])
        t_table = time.perf_counter() - t0
        t_first = None
        t0 = time.perf_counter()
        OnlineSolver(table).update(v, 0.0)
        t_first = time.perf_counter() - t0

        t0 = time.perf_counter()
        sol = solve_periodic(vehicle, pf.harmonic_receptance(track, v, table.S).value[0], v,
                             track.L)
        t_scratch = time.perf_counter() - t0
    W = vehicle.weight
    print(f'FE to the periodic steady state ({res.t[-1]:.1f} s simulated, '
          f'{res.info["n_dof"]} DOFs, dt {res.info["dt"]:.2e} s): {t_fe:8.2f} s')
    print(f'table lookup, first prediction at 80 km/h (solve + evaluate): '
          f'{t_first * 1e6:8.0f} us   ratio FE / lookup {t_fe / t_first:,.0f} x')
    print(f'table lookup, the whole slab ({cyc.phase.size} phases): '
          f'{t_table * 1e3:8.2f} ms   ratio {t_fe / t_table:,.0f} x')
    print(f'from scratch (Periodic-Fourier H(v), S={table.S}, + coupling): '
          f'{t_scratch:8.3f} s   ratio FE / scratch {t_fe / t_scratch:,.0f} x')
    print(f'agreement: |F_FE - F_table| <= {np.abs(cyc.force - lookup).max() / W:.1e} W, '
          f'|F_FE - F_scratch| <= '
          f'{np.abs(cyc.force - sol.contact_force(cyc.phase)).max() / W:.1e} W')


if __name__ == '__main__':
    main()
