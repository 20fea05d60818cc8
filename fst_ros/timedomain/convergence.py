"""Convergence studies of the FE time-domain simulator: mesh and time-step refinement.

Runs from the same initial state are compared sample by sample at common times (the time
steps of a study are integer multiples of the finest one), over ``t >= t_from`` to leave out
the start-up jolt. Errors are in units of the static wheel load (M1 + M2) g.

``python -m fst_ros.timedomain.convergence`` prints the tables used to choose the defaults of
:class:`fst_ros.timedomain.simulate.FESettings` (several minutes; ``--quick`` for a subset).
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from dataclasses import dataclass

import numpy as np

from fst_ros.timedomain.profile import SpeedProfile, kmh
from fst_ros.timedomain.simulate import FESettings, simulate


@dataclass
class Level:
    """One run of a refinement study: element length h [m], time step dt [s], errors against
    the finest run (force: max and rms over t >= t_from in units of the weight [-]; rail:
    max relative to the largest rail displacement [-]) and the wall time [s]."""

    elements_per_slab: int
    h: float
    dt: float
    force_max: float
    force_rms: float
    rail_max: float
    wall_time: float


def compare(run, ref, t_from=0.2):
    """(max |dF| / W, rms dF / W, max |d rail| / max |rail|) of ``run`` against ``ref`` at
    the common times t >= t_from [s]; ref.dt must divide run.dt."""
    ratio = run.info['dt'] / ref.info['dt']
    k = int(round(ratio))
    if abs(ratio - k) > 1e-6 * ratio or k < 1:
        raise ValueError('time steps {} and {} s are not commensurate'.format(
            run.info['dt'], ref.info['dt']))
    n = min(len(run.t), (len(ref.t) - 1) // k + 1)
    sel = run.t[:n] >= t_from
    if not np.any(sel):
        raise ValueError('no common samples after t_from')
    df = (run.force[:n] - ref.force[:k * n:k])[sel] / run.weight
    dr = (run.rail[:n] - ref.rail[:k * n:k])[sel]
    return (float(np.abs(df).max()), float(np.sqrt(np.mean(df**2))),
            float(np.abs(dr).max() / np.abs(ref.rail).max()))


def _study(track, vehicle, speed, duration, cases, base, t_from):
    """Runs of (elements_per_slab, steps_per_element); errors against the last case."""
    runs = []
    for eps, spe in cases:
        settings = dataclasses.replace(base, elements_per_slab=eps, steps_per_element=spe,
                                       dt_max=1.0)
        runs.append(simulate(track, vehicle, SpeedProfile(speed), duration=duration,
                             settings=settings))
    ref = runs[-1]
    levels = []
    for (eps, _), run in zip(cases, runs):
        errors = compare(run, ref, t_from) if run is not ref else (0.0, 0.0, 0.0)
        levels.append(Level(eps, run.info['element_length'], run.info['dt'], *errors,
                            wall_time=run.info['wall_time']))
    return levels


def mesh_refinement(track, vehicle, speed, duration, elements=(24, 48, 96, 192),
                    finest_steps_per_element=4, t_from=0.2, settings=FESettings()):
    """Mesh refinement at a common time step dt = L / (elements[-1] v s): list of Level, the
    last one the reference (speed [m/s], duration [s])."""
    finest = elements[-1]
    cases = []
    for n in elements:
        spe = finest * finest_steps_per_element / n
        if abs(spe - round(spe)) > 1e-9:
            raise ValueError('element counts must divide the finest one')
        cases.append((n, int(round(spe))))
    return _study(track, vehicle, speed, duration, cases, settings, t_from)


def time_refinement(track, vehicle, speed, duration, steps=(3, 6, 12, 24, 48),
                    elements_per_slab=96, t_from=0.2, settings=FESettings()):
    """Time-step refinement on one mesh (dt = h / (v n) for n in steps): list of Level, the
    last one the reference (speed [m/s], duration [s])."""
    cases = [(elements_per_slab, n) for n in steps]
    return _study(track, vehicle, speed, duration, cases, settings, t_from)


def observed_orders(levels, key='force_max'):
    """Observed convergence orders log(e_k / e_k+1) / log(r_k) between successive levels (r:
    the refinement ratio of dt or h, whichever changes); the reference level is left out."""
    errs = [getattr(lv, key) for lv in levels[:-1]]
    orders = []
    for a, b, la, lb in zip(errs[:-1], errs[1:], levels[:-2], levels[1:-1]):
        ratio = la.dt / lb.dt if la.dt != lb.dt else la.h / lb.h
        orders.append(math.log(a / b) / math.log(ratio) if a > 0 and b > 0 else float('nan'))
    return orders


def default_accuracy(track, vehicle, speed, duration, t_from=0.2, settings=FESettings()):
    """Errors (Level) of a run with ``settings`` against one with half the element length
    and a quarter of the time step (speed [m/s], duration [s])."""
    run = simulate(track, vehicle, SpeedProfile(speed), duration=duration, settings=settings)
    spe = run.info['steps_per_element']
    fine = dataclasses.replace(settings, elements_per_slab=2 * settings.elements_per_slab,
                               steps_per_element=2 * spe, dt_max=1.0)
    ref = simulate(track, vehicle, SpeedProfile(speed), duration=duration, settings=fine)
    return Level(settings.elements_per_slab, run.info['element_length'], run.info['dt'],
                 *compare(run, ref, t_from), wall_time=run.info['wall_time'])


def format_levels(levels, title):
    """Text table of a refinement study."""
    lines = [title, '  n/slab      h [m]     dt [s]   max|dF|/W   rms dF/W   rail rel   wall [s]']
    for lv in levels:
        lines.append(f'  {lv.elements_per_slab:6d} {lv.h:10.5f} {lv.dt:10.3e} '
                     f'{lv.force_max:11.2e} {lv.force_rms:10.2e} {lv.rail_max:10.2e} '
                     f'{lv.wall_time:10.1f}')
    orders = observed_orders(levels)
    if orders:
        lines.append('  observed orders (max force error): '
                     + ', '.join(f'{p:.2f}' for p in orders))
    return '\n'.join(lines)


def main(args=None):
    """Print mesh / time-step refinement tables and the accuracy of the defaults; returns 0."""
    from fst_ros.track.params import TrackParams
    from fst_ros.vehicle.params import VehicleParams
    p = argparse.ArgumentParser(prog='python -m fst_ros.timedomain.convergence',
                                description='FE time-domain convergence study.')
    p.add_argument('--speeds', type=float, nargs='+', default=[40.0, 80.0, 150.0, 300.0],
                   help='speeds in km/h')
    p.add_argument('--duration', type=float, default=0.8, help='simulated time in s [0.8]')
    p.add_argument('--quick', action='store_true', help='default accuracy only')
    opts = p.parse_args(args)
    track, vehicle = TrackParams.reference(), VehicleParams.reference()
    for kmh_speed in opts.speeds:
        v = kmh(kmh_speed)
        lv = default_accuracy(track, vehicle, v, opts.duration)
        print(f'{kmh_speed:g} km/h defaults: h = {lv.h:.4f} m, dt = {lv.dt:.3e} s: '
              f'max|dF|/W = {lv.force_max:.2e}, rms {lv.force_rms:.2e}, rail {lv.rail_max:.1e}'
              f' (wall {lv.wall_time:.1f} s for {opts.duration} s)', flush=True)
        if opts.quick:
            continue
        print(format_levels(mesh_refinement(track, vehicle, v, opts.duration),
                            f'{kmh_speed:g} km/h mesh refinement (common dt)'), flush=True)
        print(format_levels(time_refinement(track, vehicle, v, opts.duration),
                            f'{kmh_speed:g} km/h time-step refinement (h = L/96)'), flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
