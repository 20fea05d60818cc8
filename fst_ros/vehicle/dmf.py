"""Dynamic magnification factor against speed (Hussein & Hunt 2004, Fig. 6): ``fst-dmf``.

For each speed the rail receptance H(v) is computed once and the half vehicle is coupled for
every requested suspension damping ratio (H does not depend on the vehicle). Writes
``dmf_vs_speed.csv`` (speed, damping ratio, max and min contact force over (M1+M2) g, the
estimated truncation error) and ``dmf_vs_speed.png`` with the speeds where a multiple of the
slab-passing frequency v/L meets a natural frequency of the vehicle on the track.
"""
from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from fst_ros.cli.common import out_dir, pyplot, write_csv
from fst_ros.paramset import ParameterError
from fst_ros.track import stationary
from fst_ros.track.sweep import receptance_sweep
from fst_ros.vehicle.coupling import solve_periodic, truncation_errors
from fst_ros.vehicle.coupling import vehicle_dynamic_stiffness
from fst_ros.vehicle.params import load_track_vehicle
from fst_ros.vehicle.table import choose_S


def vehicle_track_resonances(track, vehicle, *, f_max_hz=60.0, n=1200, position=None):
    """Natural frequencies (Hz) of the vehicle on the track, as peaks of the contact-force
    transfer |1 / (1 - V(w) alpha(w))| with alpha the stationary point receptance of the track
    at ``position`` (m from a joint; default mid-slab)."""
    x0 = track.L / 2 if position is None else position
    f = np.linspace(f_max_hz / n, f_max_hz, n)
    alpha = np.array([stationary.StationaryModel(track, 2 * math.pi * fi).receptance(x0)
                      for fi in f])
    T = np.abs(1.0 / (1.0 - vehicle_dynamic_stiffness(vehicle, 2 * math.pi * f) * alpha))
    peaks = [i for i in range(1, n - 1) if T[i] > T[i - 1] and T[i] >= T[i + 1]]
    return [float(f[i]) for i in peaks]


def resonance_speeds(frequencies_hz, L, v_max, n_max=6):
    """(speed m/s, harmonic n, f Hz) where n v / L = f, for speeds up to v_max."""
    out = []
    for f in frequencies_hz:
        for n in range(1, n_max + 1):
            v = f * L / n
            if v <= v_max:
                out.append((v, n, f))
    return sorted(out)


def dmf_curves(track, vehicle, speeds, zetas, *, S=None, tol=1e-4, workers=None,
               progress=None):
    """DMF (max, min) for every speed (m/s) and damping ratio; returns a dict of arrays.

    Keys: 'speeds', 'zetas', 'dmf_max', 'dmf_min' (shape (n_zeta, n_speed)),
    'truncation' (same shape, estimated force truncation error / W), 'S'.
    """
    speeds = np.asarray(speeds, dtype=float)
    if S is None:
        S = max(choose_S(track, vehicle.replace(zeta=z), speeds, tol, workers=workers)[0]
                for z in zetas)
    H, *_ = receptance_sweep(track, speeds, S, workers=workers, progress=progress)
    out = {k: np.zeros((len(zetas), speeds.size)) for k in ('dmf_max', 'dmf_min',
                                                              'truncation')}
    dS = max(1, S // 4)
    for iz, z in enumerate(zetas):
        veh = vehicle.replace(zeta=z)
        for k, v in enumerate(speeds):
            sol = solve_periodic(veh, H[k, 0], v, track.L)
            out['dmf_max'][iz, k], out['dmf_min'][iz, k] = sol.dmf()
            out['truncation'][iz, k] = truncation_errors(veh, H[k, 0], v, track.L,
                                                         [S - dS])[0]
    out.update(speeds=speeds, zetas=np.asarray(zetas, dtype=float), S=S)
    return out


def main(args=None):
    """Write the DMF-against-speed CSV and PNG; returns the exit code."""
    parser = argparse.ArgumentParser(prog='fst-dmf', description=__doc__.split('\n')[0])
    parser.add_argument('--out', default='out/dmf', help='output directory')
    parser.add_argument('--max-kmh', type=float, default=300.0, help='highest speed, km/h')
    parser.add_argument('--step-kmh', type=float, default=1.0, help='speed step, km/h')
    parser.add_argument('--zeta', type=float, nargs='+', default=[0.1, 0.5],
                        help='suspension damping ratios (default 0.1 0.5)')
    parser.add_argument('--S', type=int, help='harmonics (default: chosen for --tol)')
    parser.add_argument('--tol', type=float, default=1e-4,
                        help='force truncation tolerance, fraction of (M1+M2)g')
    parser.add_argument('--workers', type=int, help='processes (default: all CPUs)')
    parser.add_argument('--track', help='track parameter YAML')
    parser.add_argument('--vehicle', help='vehicle parameter YAML')
    parser.add_argument('--no-progress', action='store_true')
    opts = parser.parse_args(args)
    try:
        track, vehicle = load_track_vehicle(opts.track, opts.vehicle)
        zetas = [vehicle.replace(zeta=z).zeta for z in opts.zeta]
        out = out_dir(opts.out)
    except ParameterError as exc:
        print(f'fst-dmf: {exc}', file=sys.stderr)
        return 2
    if not (opts.max_kmh > 0 and opts.step_kmh > 0):
        print('fst-dmf: --max-kmh and --step-kmh must be positive', file=sys.stderr)
        return 2
    speeds = np.arange(0.0, opts.max_kmh + 0.5 * opts.step_kmh, opts.step_kmh) / 3.6
    from tqdm import tqdm
    bar = tqdm(total=speeds.size, desc='H(v)', unit='speed', disable=opts.no_progress)
    res = dmf_curves(track, vehicle, speeds, zetas, S=opts.S, tol=opts.tol,
                     workers=opts.workers, progress=lambda done: bar.update(done - bar.n))
    bar.close()
    rows = []
    for iz, z in enumerate(zetas):
        for k, v in enumerate(speeds):
            rows.append([v * 3.6, z, res['dmf_max'][iz, k], res['dmf_min'][iz, k],
                         res['truncation'][iz, k]])
    write_csv(out / 'dmf_vs_speed.csv', ['speed_kmh', 'zeta', 'dmf_max', 'dmf_min',
                                         'truncation_error_W'], rows)
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for iz, (z, ls) in enumerate(zip(zetas, ('-', ':', '--', '-.'))):
        ax.plot(speeds * 3.6, res['dmf_max'][iz], ls, color='C0', label=f'max, zeta={z:g}')
        ax.plot(speeds * 3.6, res['dmf_min'][iz], ls, color='C3', label=f'min, zeta={z:g}')
    freqs = vehicle_track_resonances(track, vehicle.replace(zeta=zetas[0]))
    for v, n, f in resonance_speeds(freqs, track.L, speeds[-1], n_max=4):
        ax.axvline(v * 3.6, color='0.75', lw=0.8)
        ax.text(v * 3.6, ax.get_ylim()[1], f' {f:.1f} Hz/{n}', rotation=90, va='top',
                fontsize=7, color='0.4')
    ax.axhline(1.0, color='k', lw=0.5)
    ax.set(xlabel='speed [km/h]', ylabel='contact force / (M1+M2) g',
           title=f'Dynamic magnification factor, L={track.L:g} m, S={res["S"]}')
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc='lower left')
    fig.tight_layout()
    fig.savefig(out / 'dmf_vs_speed.png', dpi=120)
    plt.close(fig)
    print(f'wrote {out}/dmf_vs_speed.csv and .png (S={res["S"]}, max estimated truncation '
          f'error {res["truncation"].max():.1e} W; vehicle-on-track natural frequencies '
          f'{", ".join(f"{f:.2f}" for f in freqs)} Hz)')
    return 0


__all__ = ['dmf_curves', 'main', 'resonance_speeds',
           'vehicle_track_resonances']

if __name__ == '__main__':
    sys.exit(main())
