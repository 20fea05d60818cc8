"""``fst-track-figures``: the track figures of the paper (Figs. 2 and 4) as PNG and CSV.

The curves come from :mod:`fst_ros.track.figures`.
"""
from __future__ import annotations

import argparse
import sys

from fst_ros.outputs import out_dir, progress_bar, pyplot, write_csv
from fst_ros.paramset import ParameterError
from fst_ros.track.figures import (FIG2_SPEEDS_KMH, FIG4_FREQS_HZ, FIG4_SPEED_KMH, NM,
                                   constant_load_profiles, harmonic_load_histories)
from fst_ros.track.params import TrackParams



def main(args=None):
    """Write fig2/fig4 CSV and PNG files; returns the exit code."""
    parser = argparse.ArgumentParser(prog='fst-track-figures',
                                     description=__doc__.split('\n')[0])
    parser.add_argument('--out', default='out/track_figures', help='output directory')
    parser.add_argument('--track',
                        help='track parameter YAML (default: config/track_reference.yaml)')
    parser.add_argument('--points', type=int, default=1201,
                        help='load positions over the two slabs of Fig. 4 (default 1201)')
    parser.add_argument('--no-progress', action='store_true', help='no progress bar')
    opts = parser.parse_args(args)
    try:
        track = TrackParams.from_yaml(opts.track) if opts.track else TrackParams.reference()
        out = out_dir(opts.out)
    except ParameterError as exc:
        print(f'fst-track-figures: {exc}', file=sys.stderr)
        return 2
    plt = pyplot()
    bar = progress_bar(len(FIG2_SPEEDS_KMH) + len(FIG4_FREQS_HZ), 'figures', opts.no_progress)

    s, w = constant_load_profiles(track, progress=bar.update)
    write_csv(out / 'fig2_constant_moving_load.csv',
              ['s_m'] + [f'rail_nm_per_N_{v:g}kmh' for v in FIG2_SPEEDS_KMH],
              [[si] + list(col) for si, col in zip(s, (w * NM).T)])
    fig, ax = plt.subplots(figsize=(7, 4))
    for v, row, ls in zip(FIG2_SPEEDS_KMH, w, ('-', '--', '-.', ':')):
        ax.plot(s, row * NM, ls, label=f'{v:g} km/h')
    ax.set(xlabel='load position from slab joint s [m]',
           ylabel='rail displacement under load [nm/N]',
           title='Constant moving load over one slab (Hussein & Hunt Fig. 2)')
    ax.invert_yaxis()
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / 'fig2_constant_moving_load.png', dpi=120)
    plt.close(fig)

    x, mov, mod = harmonic_load_histories(track, n=opts.points, progress=bar.update)
    rows = []
    for f, a, b in zip(FIG4_FREQS_HZ, mov, mod):
        rows += [[f, xi, ai * NM, bi * NM] for xi, ai, bi in zip(x, a, b)]
    write_csv(out / 'fig4_harmonic_moving_load_40kmh.csv',
              ['f_hz', 'x_m', 'periodic_fourier_nm_per_N', 'phase_modified_nm_per_N'], rows)
    fig, axes = plt.subplots(2, 2, figsize=(10, 6), sharex=True)
    for ax, f, a, b in zip(axes.ravel(), FIG4_FREQS_HZ, mov, mod):
        ax.plot(x, a * NM, '-', label='Periodic-Fourier')
        ax.plot(x, b * NM, ':', lw=2, label='phase-modified stationary')
        for j in range(int(x[-1] / track.L) + 1):
            ax.axvline(j * track.L, color='0.7', lw=0.8)
        ax.set_title(f'{f:g} Hz')
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel('load position x [m] (joints grey)')
    for ax in axes[:, 0]:
        ax.set_ylabel('rail displacement [nm/N]')
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(f'Harmonic moving load at {FIG4_SPEED_KMH:g} km/h (Hussein & Hunt Fig. 4)')
    fig.tight_layout()
    fig.savefig(out / 'fig4_harmonic_moving_load_40kmh.png', dpi=120)
    plt.close(fig)
    bar.close()
    print(f'wrote {out}/fig2_constant_moving_load.{{csv,png}} and '
          f'{out}/fig4_harmonic_moving_load_40kmh.{{csv,png}}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
