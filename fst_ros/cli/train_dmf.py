"""``fst-dmf --train [FILE]``: the DMF of every wheelset of a train against speed, CSV and PNG.

From a train table (:func:`fst_ros.vehicle.train_table.get_or_build_train_table`: the cache,
shared with ``fst-precompute --train``, or ``--table FILE``) on the grid 0..--max-kmh (default
120) every --step-kmh, the curves of :func:`fst_ros.vehicle.train_dmf.train_dmf_curves`:

- ``dmf_train_vs_speed.csv``: speed_kmh, wheelset (1 = front), dmf_max, dmf_min (max / min
  contact force over one slab period / the wheelset's static load), truncation_error_W
  (estimated force truncation error / largest static load), isolated_dmf_max, isolated_dmf_min
  (the isolated-wheelset estimate: the equivalent half vehicle on the same track);
- ``dmf_train_vs_speed.png``: one curve pair per wheelset, the isolated estimate, and a marker
  where n v / L meets a natural frequency of the car (body, bogie modes on held wheelsets), of
  the wheelset on the track, or of the isolated estimate's own sprung mass (n <= 4);
- with ``--periods-at 40,80,120``: ``train_force_over_period.csv`` (speed_kmh, wheelset,
  phase_m: slab phase of wheelset 1, wheelset_phase_m: its own, force_N, force_over_static)
  and ``train_force_over_period.png`` (one panel per speed, one line per wheelset).
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from fst_ros.outputs import out_dir, pyplot, write_csv
from fst_ros.paramset import ParameterError
from fst_ros.track.params import TrackParams
from fst_ros.vehicle.params import TrainParams
from fst_ros.vehicle.table import TableError, speed_grid
from fst_ros.vehicle.train_dmf import (car_modes, track_modes, train_dmf_curves,
                                       train_period_forces, train_resonances)
from fst_ros.vehicle.train_table import get_or_build_train_table

PROG = 'fst-dmf'
LINESTYLES = {'body bounce': '-', 'body pitch': '--', 'bogie bounce': '-.', 'bogie pitch': ':',
              'on track': (0, (1, 3)), 'isolated sprung mass': (0, (5, 2, 1, 2))}


def load_train(path):
    """TrainParams of a ``train:`` YAML, '' or None: the reference train."""
    return TrainParams.from_yaml(path) if path else TrainParams.reference()


def parse_speeds_kmh(text, max_kmh):
    """'40,80,120' -> [40.0, 80.0, 120.0]; each finite and in 0..max_kmh (ValueError)."""
    try:
        values = [float(t) for t in text.split(',') if t.strip()]
    except ValueError:
        raise ValueError(f'--periods-at must be speeds in km/h separated by commas, got '
                         f'{text!r}') from None
    bad = [v for v in values if not (math.isfinite(v) and 0.0 <= v <= max_kmh + 1e-9)]
    if not values or bad:
        raise ValueError(f'--periods-at speeds must lie in 0..{max_kmh:g} km/h (--max-kmh), got '
                         f'{text!r}')
    return values


def _colours(plt, n):
    cmap = plt.get_cmap('tab10' if n <= 10 else 'viridis')
    return [cmap(j if n <= 10 else j / max(1, n - 1)) for j in range(n)]


def _labelled(j, n):
    return n <= 8 or j in (0, n - 1)


def dmf_figure(path, res, resonances, track, train):
    """The DMF-against-speed PNG."""
    plt = pyplot()
    v = res['speeds'] * 3.6
    n_w = res['dmf_max'].shape[0]
    fig, ax = plt.subplots(figsize=(9, 5))
    for j, c in enumerate(_colours(plt, n_w)):
        label = f'wheelset {j + 1}' if _labelled(j, n_w) else None
        ax.plot(v, res['dmf_max'][j], color=c, lw=1.1, label=label)
        ax.plot(v, res['dmf_min'][j], color=c, lw=1.1)
    ax.plot(v, res['isolated_dmf_max'], 'k--', lw=1.0,
            label='isolated wheelset (equivalent half vehicle)')
    ax.plot(v, res['isolated_dmf_min'], 'k--', lw=1.0)
    ax.axhline(1.0, color='k', lw=0.5)
    last, level = -math.inf, 0
    for speed, n, f, label in resonances:            # close neighbours' labels staggered
        x = speed * 3.6
        level = (level + 1) % 3 if x - last < 0.025 * (v[-1] - v[0]) else 0
        last = x
        grey = '0.75' if label.startswith('isolated') else '0.55'    # the estimate's own
        ax.axvline(x, color=grey, lw=0.7, ls=LINESTYLES.get(label, '-'))
        ax.text(x, 1.0 - 0.3 * level, f' {label} {f:.2f} Hz/{n}', rotation=90, va='top',
                ha='right', fontsize=6, color=grey, transform=ax.get_xaxis_transform())
    ax.set(xlabel='speed [km/h]', ylabel='contact force / static wheelset load',
           title=f'DMF of every wheelset: {train.n_cars} car(s), L={track.L:g} m, '
                 f'S={res["S"]}; markers: n v/L = f (n <= 4)')
    ax.set_xlim(v[0], v[-1])
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc='lower left')
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def period_figure(path, per, track):
    """The force-over-one-slab-period PNG (a panel per speed)."""
    plt = pyplot()
    n_v, n_w, _ = per['force'].shape
    fig, axes = plt.subplots(n_v, 1, figsize=(8, 1.0 + 2.4 * n_v), sharex=True, squeeze=False)
    colours = _colours(plt, n_w)
    for k, ax in enumerate(axes[:, 0]):
        for j in range(n_w):
            ax.plot(per['phase'], per['force'][k, j] / per['static_loads'][j], color=colours[j],
                    lw=1.1, label=f'wheelset {j + 1}' if _labelled(j, n_w) else None)
        ax.axhline(1.0, color='k', lw=0.5)
        ax.ticklabel_format(axis='y', useOffset=False)
        ax.set(ylabel='force / static load', title=f'{per["speeds"][k] * 3.6:g} km/h')
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7, ncol=min(4, n_w), loc='best')
    axes[-1, 0].set(xlabel=f'slab phase of wheelset 1 [m] (0 = slab joint, L = {track.L:g} m)',
                    xlim=(0.0, track.L))
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def run_train(opts):
    """``fst-dmf --train``: write the CSVs and PNGs; returns the exit code."""
    try:
        for flag, value in (('--zeta', opts.zeta), ('--vehicle', opts.vehicle)):
            if value is not None:
                raise ValueError(f'{flag} is for the half vehicle, not with --train')
        track = TrackParams.from_yaml(opts.track) if opts.track else TrackParams.reference()
        train = load_train(opts.train)
        max_kmh = 120.0 if opts.max_kmh is None else opts.max_kmh
        if not (max_kmh > 0 and opts.step_kmh > 0 and math.isfinite(max_kmh + opts.step_kmh)):
            raise ValueError(f'--max-kmh and --step-kmh must be positive and finite, got '
                             f'{max_kmh:g} and {opts.step_kmh:g} km/h')
        if opts.S is not None and opts.S < 1:
            raise ValueError(f'--S must be >= 1, got {opts.S}')
        speeds = speed_grid(max_kmh / 3.6, opts.step_kmh / 3.6)
        periods = (parse_speeds_kmh(opts.periods_at, speeds[-1] * 3.6)
                   if opts.periods_at is not None else [])
        out = out_dir(opts.out)
        table_path = Path(opts.table) if opts.table else None
        if table_path is not None:
            if table_path.is_dir():
                raise ValueError(f'{table_path}: is a directory (give the table file, .npz)')
            out_dir(table_path.parent)
    except (ParameterError, ValueError) as exc:
        print(f'{PROG}: {exc}', file=sys.stderr)
        return 2
    from tqdm import tqdm
    bar = tqdm(desc='H(v)', unit='speed', disable=opts.no_progress)

    def progress(done, total):
        bar.total = total
        bar.update(done - bar.n)

    try:
        table, table_path = get_or_build_train_table(
            track, train, speeds, S='auto' if opts.S is None else opts.S, tol=opts.tol,
            path=table_path, workers=opts.workers, progress=progress,
            log=lambda m: bar.write(m) if not opts.no_progress else print(m))
    except TableError as exc:
        bar.close()
        print(f'{PROG}: {exc}', file=sys.stderr)
        return 2
    bar.close()
    res = train_dmf_curves(track, train, speeds, table=table)
    rows = [[v * 3.6, j + 1, res['dmf_max'][j, k], res['dmf_min'][j, k], res['truncation'][k],
             res['isolated_dmf_max'][k], res['isolated_dmf_min'][k]]
            for k, v in enumerate(speeds) for j in range(table.n_wheelsets)]
    write_csv(out / 'dmf_train_vs_speed.csv',
              ['speed_kmh', 'wheelset', 'dmf_max', 'dmf_min', 'truncation_error_W',
               'isolated_dmf_max', 'isolated_dmf_min'], rows)
    resonances = train_resonances(track, train, speeds[-1], n_max=4)
    dmf_figure(out / 'dmf_train_vs_speed.png', res, resonances, track, train)
    modes = ', '.join(f'{label} {f:.2f}' for f, label in car_modes(train) +
                      track_modes(track, train))
    print(f'wrote {out}/dmf_train_vs_speed.csv and .png ({table.n_wheelsets} wheelsets, '
          f'S={res["S"]}, max estimated truncation error {res["truncation"].max():.1e} W; '
          f'natural frequencies {modes} Hz)')
    if res['loss_of_contact'].any():
        k = int(np.argmax(res['loss_of_contact'].any(axis=0)))
        print(f'{PROG}: warning: loss of contact from {speeds[k] * 3.6:g} km/h (the linear '
              f'contact model is invalid there)', file=sys.stderr)
    if periods:
        per = train_period_forces(track, train, np.array(periods) / 3.6, table=table)
        rows = [[v * 3.6, j + 1, s, per['wheelset_phase'][j, i], per['force'][k, j, i],
                 per['force'][k, j, i] / per['static_loads'][j]]
                for k, v in enumerate(per['speeds']) for j in range(table.n_wheelsets)
                for i, s in enumerate(per['phase'])]
        write_csv(out / 'train_force_over_period.csv',
                  ['speed_kmh', 'wheelset', 'phase_m', 'wheelset_phase_m', 'force_N',
                   'force_over_static'], rows)
        period_figure(out / 'train_force_over_period.png', per, track)
        print(f'wrote {out}/train_force_over_period.csv and .png '
              f'({", ".join(f"{v:g}" for v in periods)} km/h)')
    return 0
