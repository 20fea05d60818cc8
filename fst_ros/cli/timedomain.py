"""Command line: run one FE time-domain case and write CSV + PNG against the wheel position.

Examples::

    python -m fst_ros.cli.timedomain --speed 80 --out out/td80
    python -m fst_ros.cli.timedomain --speed 80 --brake 1.0 --out out/td_brake
    python -m fst_ros.cli.timedomain --speed 300 --zeta 0.5 --joints continuous
    python -m fst_ros.cli.timedomain --train config/train_reference.yaml --speed 80 --out out/tr

``slab_forces.csv`` holds t [s], x [m] (the (leading) wheelset's position) and slab_force_<j>
[N]: the force slab j (chainage [j L, (j + 1) L)) puts on the invert, k2 y2 + c2 dy2/dt
integrated over it (downward positive; empty (nan) while the slab is outside the mesh).

With ``--train`` the vehicle is a train of cars (TrainParams): one CSV column per wheelset and
vehicle DOF, the steady cycle against the leading wheelset's slab phase, and one PNG per
wheelset (``wheelset_<j>.png``).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from fst_ros.timedomain import analysis
from fst_ros.timedomain.profile import SpeedProfile, kmh
from fst_ros.timedomain.simulate import FESettings, default_duration, settle_time, simulate
from fst_ros.vehicle.params import TrainParams, load_track_vehicle


def build_parser():
    """The argparse parser of fst-timedomain."""
    d = FESettings()
    p = argparse.ArgumentParser(
        prog='fst-timedomain',
        description='Independent FE time-domain simulation of the half vehicle on the '
                    'floating-slab track (contact force and displacements against position).')
    p.add_argument('--speed', type=float, default=80.0, help='(initial) speed in km/h [80]')
    p.add_argument('--brake', type=float, default=None, metavar='DECEL',
                   help='brake at DECEL m/s^2 (> 0) from --speed down to --until-speed')
    p.add_argument('--accel', type=float, default=None, metavar='ACC',
                   help='accelerate at ACC m/s^2 (> 0) up to --until-speed (give --duration)')
    p.add_argument('--brake-at', type=float, default=None, metavar='T',
                   help='time in s at which braking/acceleration starts [settling time of '
                        'the vehicle, so it starts from the periodic steady state]')
    p.add_argument('--until-speed', type=float, default=None, metavar='KMH',
                   help='speed in km/h at which braking/acceleration ends [0 when braking]')
    p.add_argument('--duration', type=float, default=None,
                   help='simulated time in s [constant speed: settling time + 4 slab periods;'
                        ' braking: until the end of braking]')
    p.add_argument('--zeta', type=float, default=None, help='suspension damping ratio override')
    p.add_argument('--kH', type=float, default=None,
                   help='Hertz contact stiffness override in N/m (default: from the vehicle '
                        'file; rigid when unset)')
    p.add_argument('--joints', choices=('free', 'continuous'), default=None,
                   help='slab joints override')
    p.add_argument('--track', type=Path, default=None, help='track YAML [config reference]')
    p.add_argument('--vehicle', type=Path, default=None, help='vehicle YAML [config reference]')
    p.add_argument('--train', type=Path, default=None, metavar='YAML',
                   help='run a train of cars (a YAML with a train: section, e.g. '
                        'config/train_reference.yaml) instead of the half vehicle; '
                        '--zeta/--kH/--brake do not apply')
    p.add_argument('--elements-per-slab', type=int, default=d.elements_per_slab,
                   help=f'FE elements per slab [{d.elements_per_slab}]')
    p.add_argument('--steps-per-element', type=int, default=d.steps_per_element,
                   help=f'minimum time steps per element passage [{d.steps_per_element}]')
    p.add_argument('--dt-max', type=float, default=d.dt_max,
                   help=f'largest time step in s [{d.dt_max:g}]')
    p.add_argument('--alpha', type=float, default=d.alpha,
                   help=f'HHT alpha in [-1/3, 0], 0 = Newmark average acceleration '
                        f'[{d.alpha:g}]')
    p.add_argument('--periods', type=int, default=2,
                   help='slab periods for the steady-state cycle and the DMF [2]')
    p.add_argument('--out', type=Path, default=Path('out/timedomain'),
                   help='output directory [out/timedomain]')
    p.add_argument('--no-progress', action='store_true', help='no progress bar')
    p.add_argument('--no-plot', action='store_true', help='skip the PNG')
    return p


def load_params(args):
    """(TrackParams, VehicleParams) from the files / reference and the overrides in args."""
    track, vehicle = load_track_vehicle(args.track, args.vehicle)
    if args.joints is not None:
        track = track.replace(slab_joints=args.joints)
    if args.zeta is not None:
        vehicle = vehicle.replace(zeta=args.zeta)
    if args.kH is not None:
        vehicle = vehicle.replace(kH=args.kH)
    return track, vehicle


def make_profile(args, vehicle):
    """SpeedProfile (SI) from the command-line speed options."""
    v0 = kmh(args.speed)
    if args.brake is not None and args.accel is not None:
        raise ValueError('give --brake or --accel, not both')
    rate = -abs(args.brake) if args.brake is not None else (
        abs(args.accel) if args.accel is not None else 0.0)
    if rate == 0.0:
        return SpeedProfile(v0)
    t_at = settle_time(vehicle) if args.brake_at is None else args.brake_at
    v_final = None if args.until_speed is None else kmh(args.until_speed)
    return SpeedProfile(v0, accel=rate, t_accel=t_at, v_final=v_final)


def write_csv(path, columns):
    """Write equal-length columns (name -> array) to a CSV file with a header line."""
    names = list(columns)
    data = np.column_stack([np.asarray(columns[k], dtype=float) for k in names])
    np.savetxt(path, data, delimiter=',', header=','.join(names), comments='', fmt='%.10g')


def plot_run(path, result, title, static_suspension=0.0):
    """PNG of contact force / weight, rail and slab, unsprung and sprung displacements [mm]
    against the wheel position [m]; the sprung one less ``static_suspension`` [m]."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    x = result.x
    axes[0].plot(x, result.force / result.weight, lw=0.8)
    axes[0].set_ylabel('contact force / (M1+M2)g')
    axes[1].plot(x, 1e3 * result.rail, lw=0.8, label='rail under wheel')
    axes[1].plot(x, 1e3 * result.slab, lw=0.8, label='slab under wheel')
    axes[1].set_ylabel('displacement [mm] (down +)')
    axes[1].legend(loc='best')
    axes[2].plot(x, 1e3 * result.z2, lw=0.8, label='unsprung z2')
    axes[2].plot(x, 1e3 * (result.z1 - static_suspension), lw=0.8,
                 label='sprung z1 - M1 g / ku')
    axes[2].set_ylabel('displacement [mm] (down +)')
    axes[2].set_xlabel('wheel position x [m] (slab joints at x = j L)')
    axes[2].legend(loc='best')
    if not result.profile.constant:
        ax = axes[0].twinx()
        ax.plot(x, 3.6 * result.v, 'k--', lw=0.8)
        ax.set_ylabel('speed [km/h]')
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[0].set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(args=None):
    """Run one case from the command line; returns the exit code (0 on success)."""
    args = build_parser().parse_args(args)
    if args.train is not None:
        return train_main(args)
    try:                              # every check before the (long) simulation
        if not (math.isfinite(args.speed) and args.speed >= 0):
            raise ValueError(f'--speed must be finite and >= 0, got {args.speed:g} km/h')
        track, vehicle = load_params(args)
        profile = make_profile(args, vehicle)
        settings = FESettings(elements_per_slab=args.elements_per_slab,
                              steps_per_element=args.steps_per_element, dt_max=args.dt_max,
                              alpha=args.alpha)
        duration = args.duration if args.duration is not None else default_duration(
            track, vehicle, profile)
        if not (math.isfinite(duration) and duration > 0):
            raise ValueError('give a positive --duration (s) for an unbounded acceleration')
        out = args.out
        out.mkdir(parents=True, exist_ok=True)
        (out / 'run.csv').touch()
    except (ValueError, OSError) as exc:      # ParameterError is a ValueError
        print(f'fst-timedomain: {exc}', file=sys.stderr)
        return 2
    result = simulate(track, vehicle, profile, duration=duration, settings=settings,
                      progress=not args.no_progress)
    write_csv(out / 'run.csv', result.arrays())
    write_csv(out / 'slab_forces.csv', result.slab_force_arrays())
    summary = dict(result.info, speed_kmh=args.speed, weight=result.weight,
                   zeta=vehicle.zeta, kH=vehicle.kH, track=track.to_dict(),
                   vehicle=vehicle.to_dict(), profile=dict(v0=profile.v0, accel=profile.accel,
                                                            t_accel=profile.t_accel,
                                                            v_final=profile.v_final))
    if profile.constant:
        try:
            cycle = analysis.steady_state_cycle(result, n_periods=args.periods)
        except ValueError as exc:
            print(f'no steady-state cycle: {exc}')
        else:
            write_csv(out / 'steady_cycle.csv',
                      {'phase': cycle.phase, 'force': cycle.force, 'rail': cycle.rail,
                       'slab': cycle.slab, 'z1': cycle.z1, 'z2': cycle.z2})
            fmax, fmin = analysis.dmf(result, n_periods=args.periods)
            summary.update(dmf_max=fmax, dmf_min=fmin, periodicity=cycle.periodicity,
                           mean_force_over_weight=analysis.mean_force(
                               result, args.periods) / result.weight)
    (out / 'summary.json').write_text(json.dumps(summary, indent=2, default=str))
    if not args.no_plot:
        kind = 'constant speed' if profile.constant else (
            f'{profile.accel:+g} m/s^2 from t = {profile.t_accel:.2f} s')
        plot_run(out / 'run.png', result, f'FE time domain, {args.speed:g} km/h, {kind}, '
                 f'zeta = {vehicle.zeta:g}, joints {track.slab_joints}',
                 static_suspension=vehicle.M1 * vehicle.g / vehicle.ku)
    print('h = {element_length:.4g} m, dt = {dt:.4g} s, {n_steps} steps, mesh '
          '{track_length:g} m, {integrator}, {wall_time:.1f} s'.format(**result.info))
    if 'dmf_max' in summary:
        print('DMF max {dmf_max:.5f}, min {dmf_min:.5f}, periodicity {periodicity:.2e}'
              .format(**summary))
    print(f'wrote {out}/run.csv, {out}/slab_forces.csv'
          + ('' if args.no_plot else f', {out}/run.png'))
    return 0


if __name__ == '__main__':
    sys.exit(main())


def plot_wheelset(path, result, j, title):
    """PNG of wheelset j's (0-based) contact force / static load and the rail and slab
    displacement under it [mm] against the leading wheelset's chainage [m]."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    axes[0].plot(result.x, result.force[j] / result.static_loads[j], lw=0.8)
    axes[0].set_ylabel(f'force wheelset {j + 1} / static load')
    axes[1].plot(result.x, 1e3 * result.rail[j], lw=0.8, label='rail under wheelset')
    axes[1].plot(result.x, 1e3 * result.slab[j], lw=0.8, label='slab under wheelset')
    axes[1].set_ylabel('displacement [mm] (down +)')
    axes[1].set_xlabel('leading wheelset position x_1 [m] (slab joints at x = j L)')
    axes[1].legend(loc='best')
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[0].set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def train_main(args):
    """The --train run: constant speed only; CSV + steady cycle + summary + PNG per wheelset."""
    from fst_ros.timedomain import train as fe_train
    try:
        if not (math.isfinite(args.speed) and args.speed > 0):
            raise ValueError(f'--speed must be finite and > 0 with --train, got '
                             f'{args.speed:g} km/h')
        if args.brake is not None or args.accel is not None:
            raise ValueError('--brake/--accel are not supported with --train')
        track, _ = load_track_vehicle(args.track, None)
        if args.joints is not None:
            track = track.replace(slab_joints=args.joints)
        train = TrainParams.from_yaml(args.train)
        if args.kH is not None:
            train = train.replace(kH=args.kH)
        profile = SpeedProfile(kmh(args.speed))
        settings = FESettings(elements_per_slab=args.elements_per_slab,
                              steps_per_element=args.steps_per_element, dt_max=args.dt_max,
                              alpha=args.alpha)
        duration = args.duration if args.duration is not None else \
            fe_train.default_duration(track, train, profile)
        if not (math.isfinite(duration) and duration > 0):
            raise ValueError('--duration must be > 0 s')
        out = args.out
        out.mkdir(parents=True, exist_ok=True)
        (out / 'run.csv').touch()
    except (ValueError, OSError) as exc:
        print(f'fst-timedomain: {exc}', file=sys.stderr)
        return 2
    result = fe_train.simulate_train(track, train, profile, duration=duration,
                                     settings=settings, progress=not args.no_progress)
    write_csv(out / 'run.csv', result.arrays())
    write_csv(out / 'slab_forces.csv', result.slab_force_arrays())
    summary = dict(result.info, speed_kmh=args.speed, static_loads=result.static_loads.tolist(),
                   offsets=result.offsets.tolist(), track=track.to_dict(),
                   train=train.to_dict())
    try:
        cycle = fe_train.train_steady_cycle(result, n_periods=args.periods)
    except ValueError as exc:
        print(f'no steady-state cycle: {exc}')
    else:
        cols = {'phase': cycle.phase}
        for j in range(result.n_wheelsets):
            cols[f'force_{j + 1}'] = cycle.force[j]
            cols[f'rail_{j + 1}'] = cycle.rail[j]
        write_csv(out / 'steady_cycle.csv', cols)
        summary.update(dmf=cycle.dmf().tolist(), periodicity=cycle.periodicity.tolist())
    (out / 'summary.json').write_text(json.dumps(summary, indent=2, default=str))
    if not args.no_plot:
        for j in range(result.n_wheelsets):
            plot_wheelset(out / f'wheelset_{j + 1}.png', result, j,
                          f'FE time domain, {train.n_cars} car(s), {args.speed:g} km/h, '
                          f'wheelset {j + 1} at {result.offsets[j]:g} m')
    print('h = {element_length:.4g} m, dt = {dt:.4g} s, {n_steps} steps, {n_wheelsets} '
          'wheelsets, mesh {track_length:g} m, {wall_time:.1f} s'.format(**result.info))
    if 'dmf' in summary:
        print('DMF per wheelset (max, min): ' + ', '.join(
            f'{a:.5f}/{b:.5f}' for a, b in summary['dmf']))
    print(f'wrote {out}/run.csv, {out}/slab_forces.csv, {out}/steady_cycle.csv' + (
        '' if args.no_plot else f', {out}/wheelset_*.png'))
    return 0
