"""``fst-invert``: the force on the tunnel invert and the insertion loss of the floating slab.

For the track (``--track``, default the reference), the half vehicle or a train (``--train
[FILE]``, default the reference car) at each ``--speed`` (km/h, default 40, 60 and 80) over a
stationary random rail roughness (``--spectrum``, default ``cnossos-iso3095``: the EN ISO 3095
limit, held by CNOSSOS-EU at its 400 mm level up to 2 m so that the slab's resonance band is
excited; ``iso3095`` is the standard's range only, 400 to 3.15 mm), three tracks are compared:
(a) the discrete floating slabs, (b) the same slab continuous (no joints), (c) direct fixation
(the same rail on the same pads on the rigid invert). The physics is :mod:`fst_ros.invert`.

Writes to ``--out`` (default ``out/invert``):

- ``invert_third_octaves.csv``: speed_kmh, centre_Hz, level_<track>_dB (the total force on the
  invert under the train, dB re 1 N, roughness and slab-joint lines), roughness_level_<track>_dB
  (roughness part only), il_discrete_dB, il_continuous_dB (insertion loss against direct
  fixation, positive = isolation), il_discrete_roughness_only_dB; empty bands are blank;
- ``slab_third_octaves.csv``: speed_kmh, centre_Hz, slab_level_<track>_dB (the force on one
  slab length of invert during the passage: band energy, dB re 1 N^2 s, what a point of the
  tunnel beside it sees), il_slab_discrete_dB, il_slab_continuous_dB;
- ``insertion_loss.png`` (both insertion losses per speed) and ``invert_levels.png``;
- unless ``--no-slab-history``: ``slab_force_<v>.csv`` (x_m: chainage of wheelset 1 from the
  joint starting slab 0; force_discrete_N: slab 0's force on the invert, smooth rail;
  force_continuous_N / force_direct_N: a slab length of invert under the continuous slab /
  direct fixation; static_N: the loads on the rail) and ``slab_force_<v>.png``;
- last ``summary.json`` + ``summary.txt`` (rms forces, levels, the bands where the joints
  change the insertion loss by more than 1 dB, timing). A directory without ``summary.json``
  holds an unfinished run.
"""
from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

from fst_ros.cli.roughness import load_vehicle
from fst_ros.invert.passage import smooth_passage
from fst_ros.invert.spectrum import DEFAULT_F_LO, DEFAULT_N_MU, TRACKS, insertion_loss
from fst_ros.invert.uniform import track_on_bearings_hz
from fst_ros.outputs import progress_bar, pyplot, run_dir, write_csv, write_summary
from fst_ros.paramset import config_path
from fst_ros.roughness.response import DEFAULT_LAMBDA_MAX, DEFAULT_LAMBDA_MIN
from fst_ros.roughness.spectra import STANDARD_SPECTRA, spectrum
from fst_ros.track.params import TrackParams
from fst_ros.vehicle.train import VehicleModel

PROG = 'fst-invert'
MAX_KMH = 400.0
DEFAULT_SPEEDS = (40.0, 60.0, 80.0)
DEFAULT_SPECTRUM = 'cnossos-iso3095'
#: a band where |IL_discrete - IL_continuous| exceeds this (dB) is "changed by the joints"
JOINT_EFFECT_DB = 1.0
#: the continuous slab's contact forces by the residue closed form: the Periodic-Fourier route
#: gives the same spectra to 1e-14 (tests/invert/test_slab_history.py) at a quarter more time
CONTINUOUS_METHOD = 'closed-form'


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit code 2)."""

    def error(self, message):
        self.exit(2, f'{self.prog}: {message} (see {self.prog} --help)\n')


def build_parser():
    """The argparse parser of fst-invert."""
    p = _Parser(prog=PROG, description=__doc__.split('\n')[0].split(': ', 1)[1])
    p.add_argument('--speed', type=float, action='append', metavar='KMH',
                   help=f'speed, 0 < v <= {MAX_KMH:g} km/h (repeat) '
                        f'[{", ".join(f"{v:g}" for v in DEFAULT_SPEEDS)}]')
    p.add_argument('--spectrum', default=DEFAULT_SPECTRUM, metavar='NAME',
                   help=f'roughness spectrum: {", ".join(STANDARD_SPECTRA)} '
                        f'[{DEFAULT_SPECTRUM}]')
    veh = p.add_mutually_exclusive_group()
    veh.add_argument('--train', nargs='?', const='', metavar='FILE',
                     help='a train (default config/train_reference.yaml) instead of the '
                          'half vehicle')
    veh.add_argument('--vehicle', metavar='FILE',
                     help='half vehicle YAML [config/vehicle_reference.yaml]')
    p.add_argument('--track', metavar='FILE', help='track YAML [config/track_reference.yaml]')
    p.add_argument('--lambda-min', type=float, default=DEFAULT_LAMBDA_MIN, metavar='M',
                   help=f'shortest roughness wavelength, m [{DEFAULT_LAMBDA_MIN:g}]')
    p.add_argument('--lambda-max', type=float, default=DEFAULT_LAMBDA_MAX, metavar='M',
                   help=f'longest roughness wavelength, m [{DEFAULT_LAMBDA_MAX:g}]')
    p.add_argument('--f-max', type=float, metavar='HZ',
                   help='highest excitation frequency, Hz [v / lambda_min]')
    p.add_argument('--f-lo', type=float, default=DEFAULT_F_LO, metavar='HZ',
                   help=f'lowest band centre reported, Hz [{DEFAULT_F_LO:g}]')
    p.add_argument('--n-mu', type=int, default=DEFAULT_N_MU, metavar='N',
                   help=f'roughness lines per slab wavenumber 2 pi / L (resolution v/(N L)) '
                        f'[{DEFAULT_N_MU}]')
    p.add_argument('--no-slab-history', action='store_true',
                   help='skip the force history of one slab (smooth rail)')
    p.add_argument('--out', default='out/invert', help='output directory [out/invert]')
    p.add_argument('--no-progress', action='store_true', help='no progress bars')
    return p


def prepare(opts):
    """The checked case (ValueError / ParameterError / KeyError with one-line messages)."""
    speeds = list(opts.speed or DEFAULT_SPEEDS)
    for v in speeds:
        if not (math.isfinite(v) and 0.0 < v <= MAX_KMH):
            raise ValueError(f'--speed must be finite, > 0 and <= {MAX_KMH:g} km/h, got {v:g}')
    if len({f'{v:g}' for v in speeds}) < len(speeds):
        raise ValueError('a --speed is given more than once')
    for flag, value in (('--lambda-min', opts.lambda_min), ('--lambda-max', opts.lambda_max),
                        ('--f-max', opts.f_max), ('--f-lo', opts.f_lo)):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise ValueError(f'{flag} must be finite and > 0, got {value:g}')
    if opts.lambda_min >= opts.lambda_max:
        raise ValueError(f'--lambda-min {opts.lambda_min:g} m must be below --lambda-max '
                         f'{opts.lambda_max:g} m')
    if not 1 <= opts.n_mu <= 256:
        raise ValueError(f'--n-mu must be in 1..256, got {opts.n_mu}')
    sp = spectrum(opts.spectrum)
    track = TrackParams.from_yaml(opts.track) if opts.track else TrackParams.reference()
    train, label = load_vehicle(opts)
    return dict(speeds=speeds, spectrum=sp, track=track, train=train, vehicle=label,
                model=VehicleModel.from_params(train))


def _fmt(values):
    return ['' if not np.isfinite(v) else f'{v:.3f}' for v in values]


def write_levels(out, results):
    """invert_third_octaves.csv over all speeds; returns its name."""
    header = (['speed_kmh', 'centre_Hz'] + [f'level_{t}_dB' for t in TRACKS]
              + [f'roughness_level_{t}_dB' for t in TRACKS]
              + ['il_discrete_dB', 'il_continuous_dB', 'il_discrete_roughness_only_dB'])
    rows = []
    for kmh, il in results:
        cols = ([il.levels[t] for t in TRACKS] + [il.roughness_levels[t] for t in TRACKS]
                + [il.insertion_loss('discrete'), il.insertion_loss('continuous'),
                   il.insertion_loss('discrete', 'roughness')])
        for b, c in enumerate(il.centres):
            rows.append([f'{kmh:g}', f'{c:.4g}'] + _fmt([col[b] for col in cols]))
    name = 'invert_third_octaves.csv'
    write_csv(out / name, header, rows)
    header = (['speed_kmh', 'centre_Hz'] + [f'slab_level_{t}_dB' for t in TRACKS]
              + ['il_slab_discrete_dB', 'il_slab_continuous_dB'])
    rows = []
    for kmh, il in results:
        cols = ([il.slab_levels[t] for t in TRACKS] + [il.insertion_loss('discrete', 'slab'),
                                                       il.insertion_loss('continuous', 'slab')])
        for b, c in enumerate(il.centres):
            rows.append([f'{kmh:g}', f'{c:.4g}'] + _fmt([col[b] for col in cols]))
    write_csv(out / 'slab_third_octaves.csv', header, rows)
    return [name, 'slab_third_octaves.csv']


def figures(out, results, track):
    """insertion_loss.png and invert_levels.png; returns their names."""
    plt = pyplot()
    f0 = track_on_bearings_hz(track)
    fig, axes = plt.subplots(1, 2, figsize=(13, 5), sharey=True)
    for ax, parts, title in ((axes[0], 'all', 'total force on the invert under the vehicle'),
                             (axes[1], 'slab', 'force on one slab length during the passage')):
        for i, (kmh, il) in enumerate(results):
            col = f'C{i}'
            ax.semilogx(il.centres, il.insertion_loss('discrete', parts), '-o', color=col,
                        ms=3, label=f'{kmh:g} km/h, discrete slabs')
            ax.semilogx(il.centres, il.insertion_loss('continuous', parts), '--', color=col,
                        label=f'{kmh:g} km/h, continuous slab')
        ax.axhline(0.0, color='k', lw=0.8)
        ax.axvline(f0, color='grey', ls=':', label=f'track on bearings {f0:.1f} Hz')
        ax.set(xlabel='third-octave band centre, Hz', title=title)
        ax.grid(True, which='both', alpha=0.3)
    axes[0].set_ylabel('insertion loss against direct fixation, dB')
    axes[0].legend(fontsize=8)
    fig.suptitle('Insertion loss of the floating slab')
    fig.tight_layout()
    fig.savefig(out / 'insertion_loss.png', dpi=120)
    plt.close(fig)
    fig, axes = plt.subplots(len(results), 1, figsize=(8, 3 * len(results)), squeeze=False,
                             sharex=True)
    for ax, (kmh, il) in zip(axes[:, 0], results):
        for t, style in zip(TRACKS, ('-o', '--', '-.')):
            ax.semilogx(il.centres, il.levels[t], style, ms=3, label=t)
        ax.set(ylabel='dB re 1 N', title=f'total force on the invert, {kmh:g} km/h')
        ax.grid(True, which='both', alpha=0.3)
        ax.legend(fontsize=8)
    axes[-1, 0].set_xlabel('third-octave band centre, Hz')
    fig.tight_layout()
    fig.savefig(out / 'invert_levels.png', dpi=120)
    plt.close(fig)
    return ['insertion_loss.png', 'invert_levels.png']


def slab_history(out, case, kmh, solution=None):
    """slab_force_<v>.csv and .png: one slab's force as the vehicle passes, smooth rail, for
    the three tracks (:func:`fst_ros.invert.passage.smooth_passage`; ``solution`` the
    discrete slabs' steady solution at this speed, if solved)."""
    track, model = case['track'], case['model']
    L = track.L
    x = np.arange(-3.0 * L, 4.0 * L - model.offsets.min(), L / 48.0)   # approach, leave
    force = {name: smooth_passage(track, model, kmh / 3.6, x, kind=name,
                                  solution=solution if name == 'discrete' else None)
             for name in TRACKS}
    tag = f'{kmh:g}kmh'
    W = model.static_loads.sum()
    rows = [[f'{xi:.4f}'] + [f'{force[t][i]:.3f}' for t in TRACKS] + [f'{W:.1f}']
            for i, xi in enumerate(x)]
    write_csv(out / f'slab_force_{tag}.csv',
              ['x_m'] + [f'force_{t}_N' for t in TRACKS] + ['static_N'], rows)
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 4))
    labels = dict(discrete='slab 0, discrete slabs', continuous='0 < x < L, continuous slab',
                  direct='0 < x < L, direct fixation')
    for t, style in zip(TRACKS, ('-', '--', '-.')):
        ax.plot(x, force[t] / 1e3, style, label=labels[t])
    for xa in (0.0, L):
        ax.axvline(xa, color='grey', ls=':')
    ax.set(xlabel='chainage of wheelset 1 from the slab\'s first joint, m',
           ylabel='force on the invert, kN',
           title=f'{" ".join(case["vehicle"].split()[:2])} at {kmh:g} km/h, smooth rail '
                 f'(wheel loads {W / 1e3:.0f} kN)')
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / f'slab_force_{tag}.png', dpi=120)
    plt.close(fig)
    return ([f'slab_force_{tag}.csv', f'slab_force_{tag}.png'],
            dict(peak_discrete_N=float(force['discrete'].max()),
                 peak_continuous_N=float(force['continuous'].max()),
                 peak_direct_N=float(force['direct'].max()), static_N=float(W)))


def joint_bands(il):
    """Band centres (Hz) where the joints change the insertion loss by > JOINT_EFFECT_DB."""
    with np.errstate(invalid='ignore'):
        diff = il.insertion_loss('discrete') - il.insertion_loss('continuous')
    sel = np.isfinite(diff) & (np.abs(diff) > JOINT_EFFECT_DB)
    return [dict(centre_Hz=float(c), il_discrete_dB=float(a), il_continuous_dB=float(b))
            for c, a, b in zip(il.centres[sel], il.insertion_loss('discrete')[sel],
                               il.insertion_loss('continuous')[sel])]


def summary_text(summary):
    """summary.txt: one paragraph per speed."""
    lines = [f'{PROG}: {summary["vehicle"]}; roughness {summary["spectrum"]}, '
             f'{summary["lambda_m"][0]:g}-{summary["lambda_m"][1]:g} m; track on bearings '
             f'{summary["track_on_bearings_Hz"]:.2f} Hz']
    for s in summary['speeds']:
        lines.append(f'{s["speed_kmh"]:g} km/h: rms force on the invert (roughness) '
                     + ', '.join(f'{t} {s["rms_roughness_N"][t]:.0f} N' for t in TRACKS)
                     + f'; slab-joint lines {s["rms_joint_lines_N"]:.0f} N rms')
        for b in s['joint_bands']:
            lines.append(f'  joints change the band {b["centre_Hz"]:.3g} Hz: IL discrete '
                         f'{b["il_discrete_dB"]:.1f} dB, continuous {b["il_continuous_dB"]:.1f}'
                         f' dB')
    lines.append(f'time {summary["time_s"]:.1f} s')
    return '\n'.join(lines) + '\n'


def run(case, opts, out):
    """Compute and write everything; returns (summary, written files)."""
    t0 = time.perf_counter()
    results, written, entries = [], [], []
    bar = progress_bar(len(case['speeds']) * len(TRACKS), 'invert spectra', opts.no_progress)
    for kmh in case['speeds']:
        il = insertion_loss(case['track'], case['model'], kmh / 3.6, case['spectrum'],
                            lambda_min=opts.lambda_min, lambda_max=opts.lambda_max,
                            f_max=opts.f_max, n_mu=opts.n_mu, f_lo=opts.f_lo,
                            method=CONTINUOUS_METHOD, progress=lambda name: bar.update(1))
        results.append((kmh, il))
        entry = dict(speed_kmh=kmh, centres_Hz=il.centres.tolist(),
                     rms_roughness_N={t: il.spectra[t].rms()[0] for t in TRACKS},
                     rms_joint_lines_N=il.spectra['discrete'].rms()[1],
                     il_discrete_dB=[None if not np.isfinite(v) else float(v)
                                     for v in il.insertion_loss('discrete')],
                     il_continuous_dB=[None if not np.isfinite(v) else float(v)
                                       for v in il.insertion_loss('continuous')],
                     il_slab_discrete_dB=[None if not np.isfinite(v) else float(v)
                                          for v in il.insertion_loss('discrete', 'slab')],
                     il_slab_continuous_dB=[None if not np.isfinite(v) else float(v)
                                            for v in il.insertion_loss('continuous', 'slab')],
                     joint_bands=joint_bands(il))
        if not opts.no_slab_history:
            names, peaks = slab_history(out, case, kmh, il.solution)
            written += names
            entry['slab_history'] = peaks
        entries.append(entry)
    bar.close()
    written[0:0] = write_levels(out, results) + figures(out, results, case['track'])
    summary = dict(program=PROG, vehicle=case['vehicle'], spectrum=opts.spectrum,
                   track=str(opts.track or config_path('track_reference.yaml')),
                   lambda_m=[opts.lambda_min, opts.lambda_max], f_max_Hz=opts.f_max,
                   n_mu=opts.n_mu, continuous_method=CONTINUOUS_METHOD,
                   track_on_bearings_Hz=track_on_bearings_hz(case['track']),
                   speeds=entries, time_s=time.perf_counter() - t0)
    return summary, written


def main(argv=None):
    """Run fst-invert; returns the exit code (0, or 2 for bad input)."""
    try:
        opts = build_parser().parse_args(argv)
    except SystemExit as exc:
        return exc.code
    try:
        case = prepare(opts)
        out = run_dir(opts.out)
    except (ValueError, KeyError, OSError) as exc:
        msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        print(f'{PROG}: {msg}', file=sys.stderr)
        return 2
    try:
        summary, written = run(case, opts, out)
    except KeyboardInterrupt:
        print(f'{PROG}: interrupted; {out} holds an unfinished run (no summary.json)',
              file=sys.stderr)
        return 130
    write_summary(out, summary, summary_text(summary))
    print(summary_text(summary), end='')
    print(f'wrote {out}/: {len(written) + 2} files (summary.json, summary.txt, '
          f'{", ".join(written)})')
    return 0


if __name__ == '__main__':
    sys.exit(main())
