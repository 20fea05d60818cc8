"""The figures of ``fst-sweep``: each metric over the swept track parameters (PNG).

Per metric of :data:`fst_ros.design.point.METRICS` and vehicle, one panel per speed: with one
swept parameter the metric against it (log axis when the values span a factor of 10 or
more); with two a heat map over both (cells by grid index, ticks labelled with the values in
SI units, the first parameter across, the second up); with more, heat maps of the first two,
one figure per combination of the others, at most :data:`MAX_COMBINATIONS` (the first in grid
order). The best design of each panel (DMF and invert level: lowest; insertion loss: highest)
is marked with a star.
"""
from __future__ import annotations

import itertools
import math
import re

import numpy as np

from fst_ros.design.grid import PARAMETERS
from fst_ros.design.point import METRICS
from fst_ros.outputs import pyplot

#: heat-map figures per metric and vehicle when more than two parameters are swept
MAX_COMBINATIONS = 8
#: file-name stem of each metric's figures
STEMS = {'dmf_max': 'dmf_max', 'invert_level_dB': 'invert_level', 'il_dB': 'il'}
#: cells of a heat map up to which each cell is labelled with its value
MAX_LABELLED_CELLS = 64


def safe_label(label):
    """A vehicle label as a file-name part."""
    return re.sub(r'[^\w.-]+', '_', label)


def _axis_label(name):
    return f'{name}, {PARAMETERS[name][0]}'


def _colour_label(metric):
    label, unit, _ = METRICS[metric]
    return f'{label}, {unit}'


def _fmt(metric, value):
    return f'{value:.4f}' if METRICS[metric][1] == '-' else f'{value:.1f}'


def _best(Z, better):
    """Index of the best finite value of Z (lowest or highest), or None."""
    finite = np.isfinite(Z)
    if not finite.any():
        return None
    masked = np.where(finite, Z, np.inf if better == 'min' else -np.inf)
    flat = np.argmin(masked) if better == 'min' else np.argmax(masked)
    return np.unravel_index(flat, Z.shape)


def _panels(plt, n, title):
    ncols = min(3, n)
    nrows = math.ceil(n / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(max(6.5, 5.2 * ncols), 4.4 * nrows),
                             squeeze=False)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    fig.suptitle(title, fontsize=10)
    return fig, axes.ravel()[:n]


def _line_panel(ax, name, values, y, metric, kmh):
    better = METRICS[metric][2]
    ax.plot(values, y, '-o', ms=4)
    if min(values) > 0 and max(values) / min(values) >= 10:
        from matplotlib.ticker import NullFormatter
        ax.set_xscale('log')
        ax.xaxis.set_minor_formatter(NullFormatter())
    if len(values) <= 12:
        ax.set_xticks(values, [f'{v:g}' for v in values], fontsize=8)
    b = _best(y, better)
    if b is not None:
        i = b[0]
        ax.plot(values[i], y[i], '*', ms=16, color='C3',
                label=f'best: {name} = {values[i]:g}, {_fmt(metric, y[i])}')
        ax.legend(fontsize=8)
    ax.set(xlabel=_axis_label(name), ylabel=_colour_label(metric), title=f'{kmh:g} km/h')
    ax.grid(True, which='both', alpha=0.3)


def _heat_panel(fig, ax, names, grid, Z, metric, kmh):
    better = METRICS[metric][2]
    x_vals, y_vals = grid[names[0]], grid[names[1]]
    im = ax.imshow(np.ma.masked_invalid(Z.T), origin='lower', aspect='auto',
                   cmap='viridis' if better == 'max' else 'viridis_r')
    fig.colorbar(im, ax=ax, label=_colour_label(metric))
    ax.set_xticks(range(len(x_vals)), [f'{v:g}' for v in x_vals], rotation=45, fontsize=8)
    ax.set_yticks(range(len(y_vals)), [f'{v:g}' for v in y_vals], fontsize=8)
    if Z.size <= MAX_LABELLED_CELLS:
        for i in range(Z.shape[0]):
            for j in range(Z.shape[1]):
                if np.isfinite(Z[i, j]):
                    ax.text(i, j, _fmt(metric, Z[i, j]), ha='center', va='center',
                            fontsize=7, bbox=dict(boxstyle='round', fc='w', alpha=0.6,
                                                  lw=0))
    b = _best(Z, better)
    if b is not None:
        i, j = b
        dx = 0.3 if Z.size <= MAX_LABELLED_CELLS else 0.0     # beside the cell's label
        ax.plot(i - dx, j + dx, '*', ms=14, mec='k', color='C3',
                label=f'best: {names[0]} = {x_vals[i]:g}, {names[1]} = {y_vals[j]:g}: '
                      f'{_fmt(metric, Z[i, j])}')
        ax.legend(fontsize=7, loc='upper left', bbox_to_anchor=(0.0, -0.18))
    ax.set(xlabel=_axis_label(names[0]), ylabel=_axis_label(names[1]), title=f'{kmh:g} km/h')


def figures(out, study, keys, results):
    """Write the heat maps (or line plots) of every metric and vehicle; returns the names."""
    grid = study['grid']
    names = list(grid)
    if not names:
        return []
    plt = pyplot()
    shape = tuple(len(v) for v in grid.values())
    by_key = dict(zip(keys, results))
    n_designs = len(study['tracks'])
    written = []
    for metric in METRICS:
        for iv, (vlabel, _, _) in enumerate(study['vehicles']):
            values = {kmh: np.array([by_key[(d, iv, kmh)][metric] for d in range(n_designs)],
                                    dtype=float).reshape(shape) for kmh in study['speeds']}
            stem = f'{STEMS[metric]}_{safe_label(vlabel)}'
            better = 'lowest' if METRICS[metric][2] == 'min' else 'highest'
            title = f'{METRICS[metric][0]}: {vlabel}\n(best = {better}, marked *)'
            if len(names) == 1:
                fig, axes = _panels(plt, len(study['speeds']), title)
                for ax, kmh in zip(axes, study['speeds']):
                    _line_panel(ax, names[0], list(grid[names[0]]), values[kmh], metric, kmh)
                written.append(_save(plt, fig, out, f'{stem}.png'))
                continue
            rest = [range(n) for n in shape[2:]]
            combos = list(itertools.islice(itertools.product(*rest), MAX_COMBINATIONS))
            for ci, combo in enumerate(combos):
                fixed = ', '.join(f'{n} = {grid[n][k]:g}' for n, k in zip(names[2:], combo))
                fig, axes = _panels(plt, len(study['speeds']),
                                    title + (f'; {fixed}' if fixed else ''))
                for ax, kmh in zip(axes, study['speeds']):
                    Z = values[kmh][(slice(None), slice(None)) + tuple(combo)]
                    _heat_panel(fig, ax, names, grid, Z, metric, kmh)
                name = f'{stem}.png' if len(combos) == 1 and not rest else f'{stem}_{ci + 1}.png'
                written.append(_save(plt, fig, out, name))
    return written


def _save(plt, fig, out, name):
    fig.tight_layout()
    fig.savefig(out / name, dpi=110)
    plt.close(fig)
    return name
