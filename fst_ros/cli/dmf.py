"""``fst-dmf``: dynamic magnification factor against speed (Fig. 6), PNG and CSV.

The curves come from :mod:`fst_ros.vehicle.dmf`; with ``--train [FILE]`` every wheelset of a
train instead (:mod:`fst_ros.cli.train_dmf`, :mod:`fst_ros.vehicle.train_dmf`). Where the
receptance sweeps run (``--workers``, ``--scheduler``, ``--cluster local``) and their shards:
:mod:`fst_ros.cli.compute_options`.
"""
from __future__ import annotations

import argparse
import sys

import numpy as np

from fst_ros.cli.compute_options import add_compute_options, compute_session
from fst_ros.compute import ComputeError
from fst_ros.outputs import out_dir, pyplot, write_csv
from fst_ros.paramset import ParameterError
from fst_ros.vehicle.dmf import dmf_curves, resonance_speeds, vehicle_track_resonances
from fst_ros.vehicle.params import load_track_vehicle


def main(args=None):
    """Write the DMF-against-speed CSV and PNG; returns the exit code."""
    parser = argparse.ArgumentParser(prog='fst-dmf', description=__doc__.split('\n')[0])
    parser.add_argument('--out', default='out/dmf', help='output directory')
    parser.add_argument('--max-kmh', type=float,
                        help='highest speed, km/h (default 300, with --train 120)')
    parser.add_argument('--step-kmh', type=float, default=1.0, help='speed step, km/h')
    parser.add_argument('--zeta', type=float, nargs='+',
                        help='suspension damping ratios (default 0.1 0.5; not with --train)')
    parser.add_argument('--S', type=int, help='harmonics (default: chosen for --tol)')
    parser.add_argument('--tol', type=float, default=1e-4,
                        help='force truncation tolerance, fraction of (M1+M2)g (with --train: '
                             'of the largest static wheelset load)')
    parser.add_argument('--track', help='track parameter YAML')
    parser.add_argument('--vehicle', help='vehicle parameter YAML (not with --train)')
    parser.add_argument('--train', nargs='?', const='', metavar='FILE',
                        help='every wheelset of a train (train: YAML; default '
                             'config/train_reference.yaml) instead of the half vehicle')
    parser.add_argument('--periods-at', metavar='KMH[,KMH...]',
                        help='with --train: also every wheelset\'s force over one slab period '
                             'at these speeds, km/h (e.g. 40,80,120)')
    parser.add_argument('--table', metavar='FILE',
                        help='with --train: the train table file to use (built there when '
                             'missing; default: the cache, as fst-precompute --train)')
    parser.add_argument('--no-progress', action='store_true')
    add_compute_options(parser)
    opts = parser.parse_args(args)
    try:
        session = compute_session(opts, prog='fst-dmf')
    except (ComputeError, ValueError) as exc:
        print(f'fst-dmf: {exc}', file=sys.stderr)
        return 2
    with session:
        return _run(opts)


def _run(opts):
    """The half vehicle's curves (or --train's, :mod:`fst_ros.cli.train_dmf`)."""
    if opts.train is not None:
        from fst_ros.cli.train_dmf import run_train
        return run_train(opts)
    for flag, value in (('--periods-at', opts.periods_at), ('--table', opts.table)):
        if value is not None:
            print(f'fst-dmf: {flag} needs --train', file=sys.stderr)
            return 2
    opts.max_kmh = 300.0 if opts.max_kmh is None else opts.max_kmh
    opts.zeta = [0.1, 0.5] if opts.zeta is None else opts.zeta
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



if __name__ == '__main__':
    sys.exit(main())
