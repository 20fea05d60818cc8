"""``fst-sweep``: a design study: DMF, invert-force level and insertion loss over designs.

For a grid over track parameters (``--grid NAME=v1,v2,...`` or ``NAME=start:stop:n``,
repeatable, NAME one of L, k2, m2, EI2, k1, c2 in SI units: m, N/m^2, kg/m, N*m^2, N/m^2,
N*s/m^2; the others from ``--track``, default the reference), every vehicle
(``--vehicle half|car|FILE``, repeatable, default the reference half vehicle) and every
``--speed`` (km/h, default 40, 60 and 80), one task per design x vehicle x speed
(:func:`fst_ros.design.point.evaluate_point`, run by :func:`fst_ros.track.sweep.parallel_map`
on ``--workers`` local processes, ``--scheduler ADDRESS`` or ``--cluster local``, each finished
point a shard that a restarted sweep reads back: :mod:`fst_ros.cli.compute_options`) gives

- the DMF of every wheelset: max over one slab period of its contact force / its static
  load, smooth rail (static loads + slab joints);
- the total invert-force level: the energy sum of the third-octave bands from ``--f-lo`` to
  the top band of the total force on the invert under the vehicle, discrete slabs, rail
  roughness (``--spectrum``, ``--lambda-min``, ``--lambda-max``, ``--f-max``, ``--n-mu`` as
  ``fst-invert``) + slab-joint lines, dB re 1 N;
- the single-number insertion loss against direct fixation, IL = L_direct - L_discrete of
  those overall levels (dB, positive = isolation), and the continuous slab's; with
  ``--band HZ`` also the insertion loss of that third-octave band.

Writes to ``--out`` (default ``out/sweep``):

- ``sweep.csv``: one row per design x vehicle x speed: design (index), the swept parameters
  (SI units), vehicle, speed_kmh, dmf_ws1..dmf_wsN (blank where a vehicle has fewer
  wheelsets), dmf_max, dmf_min, loss_of_contact (0/1), invert_level_dB,
  invert_level_continuous_dB, invert_level_direct_dB, il_dB, il_continuous_dB, with
  ``--band`` band_Hz, band_il_dB, band_il_continuous_dB, and S, truncation (of the smooth-rail
  solution); floats to 12 significant digits, a non-finite value blank;
- heat maps, per metric (``dmf_max``, ``invert_level``, ``il``) and vehicle
  ``<metric>_<vehicle>.png`` with one panel per speed: one swept parameter, the metric
  against it; two, a heat map over both (first parameter across, second up); more than two,
  heat maps of the first two, one figure ``<metric>_<vehicle>_<k>.png`` per combination of
  the others (the first :data:`~fst_ros.cli.sweep_figures.MAX_COMBINATIONS` in grid order;
  the CSV holds every design); the best design of each panel is marked (DMF and level:
  lowest; IL: highest); no grid (the base design only): no heat maps;
- last ``summary.json`` + ``summary.txt``: the best design per metric, vehicle and speed,
  the settings, the number of tasks and the timing. A directory without ``summary.json``
  holds an unfinished run.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

from fst_ros.cli.compute_options import (add_compute_options, check_compute_options,
                                         compute_session)
from fst_ros.cli.invert import DEFAULT_SPEEDS, DEFAULT_SPECTRUM
from fst_ros.compute import ComputeError
from fst_ros.cli.roughness import check_speeds
from fst_ros.cli.sweep_figures import figures
from fst_ros.design.grid import PARAMETERS, designs, grid_points, parse_grid
from fst_ros.design.point import METRICS, evaluate_point, point_job
from fst_ros.invert.spectrum import DEFAULT_F_LO, DEFAULT_N_MU
from fst_ros.outputs import progress_bar, run_dir, write_csv, write_summary
from fst_ros.paramset import ParameterError, config_path, read_yaml
from fst_ros.roughness.response import DEFAULT_LAMBDA_MAX, DEFAULT_LAMBDA_MIN
from fst_ros.roughness.spectra import STANDARD_SPECTRA, spectrum
from fst_ros.track.params import TrackParams
from fst_ros.track.sweep import parallel_map
from fst_ros.vehicle.params import TrainParams, VehicleParams

PROG = 'fst-sweep'
DEFAULT_VEHICLES = ('half',)
#: the reference vehicles by name: (config file, class)
NAMED_VEHICLES = {'half': ('vehicle_reference.yaml', VehicleParams),
                  'car': ('train_reference.yaml', TrainParams)}


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit code 2)."""

    def error(self, message):
        self.exit(2, f'{self.prog}: {message} (see {self.prog} --help)\n')


def build_parser():
    """The argparse parser of fst-sweep."""
    p = _Parser(prog=PROG, description=__doc__.split('\n')[0].split(': ', 1)[1])
    p.add_argument('--grid', action='append', metavar='NAME=VALUES',
                   help='swept track parameter, NAME=v1,v2,... or NAME=start:stop:n, NAME one '
                        'of ' + ', '.join(f'{n} ({u})' for n, (u, _) in PARAMETERS.items())
                        + ' (repeat)')
    p.add_argument('--track', metavar='FILE', help='base track YAML '
                                                   '[config/track_reference.yaml]')
    p.add_argument('--vehicle', action='append', metavar='half|car|FILE',
                   help='the reference half vehicle, the reference car, or a YAML file with '
                        'a vehicle: or train: section (repeat) [half]')
    p.add_argument('--speed', type=float, action='append', metavar='KMH',
                   help=f'speed, km/h (repeat) [{", ".join(f"{v:g}" for v in DEFAULT_SPEEDS)}]')
    p.add_argument('--spectrum', default=DEFAULT_SPECTRUM, metavar='NAME',
                   help=f'roughness spectrum: {", ".join(STANDARD_SPECTRA)} '
                        f'[{DEFAULT_SPECTRUM}]')
    p.add_argument('--lambda-min', type=float, default=DEFAULT_LAMBDA_MIN, metavar='M',
                   help=f'shortest roughness wavelength, m [{DEFAULT_LAMBDA_MIN:g}]')
    p.add_argument('--lambda-max', type=float, default=DEFAULT_LAMBDA_MAX, metavar='M',
                   help=f'longest roughness wavelength, m [{DEFAULT_LAMBDA_MAX:g}]')
    p.add_argument('--f-max', type=float, metavar='HZ',
                   help='highest excitation frequency, Hz [v / lambda_min]')
    p.add_argument('--f-lo', type=float, default=DEFAULT_F_LO, metavar='HZ',
                   help=f'lowest band centre of the levels, Hz [{DEFAULT_F_LO:g}]')
    p.add_argument('--n-mu', type=int, default=DEFAULT_N_MU, metavar='N',
                   help=f'roughness lines per slab wavenumber 2 pi / L [{DEFAULT_N_MU}]')
    p.add_argument('--band', type=float, metavar='HZ',
                   help='also the insertion loss of this third-octave band (its centre, Hz)')
    p.add_argument('--out', default='out/sweep', help='output directory [out/sweep]')
    p.add_argument('--no-progress', action='store_true', help='no progress bar')
    add_compute_options(p)
    return p


def load_vehicles(names):
    """[(label, params, source)] of the --vehicle options (ParameterError / ValueError)."""
    out = []
    for name in names:
        if name in NAMED_VEHICLES:
            file, cls = NAMED_VEHICLES[name]
            path = config_path(file)
            out.append((name, cls.from_yaml(path), str(path)))
            continue
        path = Path(name)
        if not path.is_file():
            raise ParameterError(f'--vehicle {name}: neither half, car nor an existing file')
        doc = read_yaml(path, 'vehicle')
        if isinstance(doc, dict) and 'train' in doc:
            params = TrainParams.from_yaml(path)
        elif isinstance(doc, dict) and 'vehicle' in doc:
            params = VehicleParams.from_yaml(path)
        else:
            raise ParameterError(f'--vehicle {name}: no top-level "vehicle:" or "train:" '
                                 f'section (or give half or car)')
        out.append((path.stem, params, str(path)))
    labels = [v[0] for v in out]
    for label in labels:
        if labels.count(label) > 1:
            raise ValueError(f'--vehicle {label} is given more than once (vehicles are '
                             f'labelled by name or file stem)')
    return out


def _band_number(hz, f_lo):
    """The third-octave band number n (centre 10^(n/10) Hz) of --band (ValueError)."""
    if not (math.isfinite(hz) and hz > 0):
        raise ValueError(f'--band must be finite and > 0 Hz, got {hz:g}')
    n = round(10.0 * math.log10(hz))
    centre = 10.0 ** (n / 10.0)
    if abs(centre / hz - 1.0) > 0.05:
        raise ValueError(f'--band {hz:g} Hz is not a third-octave band centre (nearest '
                         f'{centre:.3g} Hz)')
    if n < math.ceil(10.0 * math.log10(f_lo) - 1e-9):
        raise ValueError(f'--band {hz:g} Hz is below --f-lo {f_lo:g} Hz')
    return n


def prepare(opts):
    """The checked study (ValueError / ParameterError / KeyError with one-line messages)."""
    speeds = check_speeds(opts.speed or DEFAULT_SPEEDS)
    for flag, value, unit in (('--lambda-min', opts.lambda_min, 'm'),
                              ('--lambda-max', opts.lambda_max, 'm'),
                              ('--f-max', opts.f_max, 'Hz'), ('--f-lo', opts.f_lo, 'Hz')):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise ValueError(f'{flag} must be finite and > 0 {unit}, got {value:g}')
    if opts.lambda_min >= opts.lambda_max:
        raise ValueError(f'--lambda-min {opts.lambda_min:g} m must be below --lambda-max '
                         f'{opts.lambda_max:g} m')
    if not 1 <= opts.n_mu <= 256:
        raise ValueError(f'--n-mu must be in 1..256, got {opts.n_mu}')
    check_compute_options(opts)
    if opts.band is not None:
        n = _band_number(opts.band, opts.f_lo)
        for kmh in speeds:
            top = kmh / 3.6 / opts.lambda_min
            top = top if opts.f_max is None else min(top, opts.f_max)
            if n > math.floor(10.0 * math.log10(top) + 1e-9):
                raise ValueError(f'--band {opts.band:g} Hz is above the highest excitation '
                                 f'frequency {top:.3g} Hz at {kmh:g} km/h')
    spectrum(opts.spectrum)                                   # KeyError for an unknown name
    grid = parse_grid(opts.grid)
    base = TrackParams.from_yaml(opts.track) if opts.track else TrackParams.reference()
    tracks = designs(base, grid)
    vehicles = load_vehicles(opts.vehicle or DEFAULT_VEHICLES)
    return dict(speeds=speeds, grid=grid, points=grid_points(grid), base=base, tracks=tracks,
                vehicles=vehicles,
                track_file=str(opts.track or config_path('track_reference.yaml')))


def tasks(study, opts):
    """[(design index, vehicle index, speed km/h)] and their jobs, design slowest."""
    keys, jobs = [], []
    for d, track in enumerate(study['tracks']):
        for iv, (_, params, _) in enumerate(study['vehicles']):
            for kmh in study['speeds']:
                keys.append((d, iv, kmh))
                jobs.append(point_job(track, params, kmh / 3.6, spectrum=opts.spectrum,
                                      lambda_min=opts.lambda_min, lambda_max=opts.lambda_max,
                                      f_max=opts.f_max, f_lo=opts.f_lo, n_mu=opts.n_mu,
                                      band_hz=opts.band))
    return keys, jobs


def _cell(value, fmt='.12g'):
    value = float(value)
    return f'{value:{fmt}}' if math.isfinite(value) else ''


#: the metric columns of sweep.csv after the DMF of the wheelsets
LEVEL_COLUMNS = ('invert_level_dB', 'invert_level_continuous_dB', 'invert_level_direct_dB',
                 'il_dB', 'il_continuous_dB')
BAND_COLUMNS = ('band_Hz', 'band_il_dB', 'band_il_continuous_dB')


def write_table(out, study, keys, results, band):
    """sweep.csv; returns its name."""
    names = list(study['grid'])
    n_ws = max(int(r['dmf'].size) for r in results)
    header = (['design'] + names + ['vehicle', 'speed_kmh']
              + [f'dmf_ws{j + 1}' for j in range(n_ws)]
              + ['dmf_max', 'dmf_min', 'loss_of_contact'] + list(LEVEL_COLUMNS)
              + (list(BAND_COLUMNS) if band else []) + ['S', 'truncation'])
    rows = []
    for (d, iv, kmh), r in zip(keys, results):
        point = study['points'][d]
        dmf = [_cell(v) for v in r['dmf']] + [''] * (n_ws - r['dmf'].size)
        rows.append([str(d)] + [_cell(point[n], '.12g') for n in names]
                    + [study['vehicles'][iv][0], f'{kmh:g}'] + dmf
                    + [_cell(r['dmf_max']), _cell(float(np.min(r['dmf_min']))),
                       str(int(np.any(r['loss_of_contact'])))]
                    + [_cell(r[c]) for c in LEVEL_COLUMNS]
                    + ([_cell(r[c]) for c in BAND_COLUMNS] if band else [])
                    + [str(r['S']), _cell(r['truncation'], '.3g')])
    write_csv(out / 'sweep.csv', header, rows)
    return 'sweep.csv'


def best_designs(study, keys, results):
    """The best design per metric, vehicle and speed (METRICS' direction), as dicts."""
    out = []
    for metric, (label, unit, better) in METRICS.items():
        for iv, (vlabel, _, _) in enumerate(study['vehicles']):
            for kmh in study['speeds']:
                sel = [(d, r[metric]) for (d, i, v), r in zip(keys, results)
                       if i == iv and v == kmh and math.isfinite(r[metric])]
                if not sel:
                    continue
                pick = min if better == 'min' else max
                d, value = pick(sel, key=lambda t: t[1])
                out.append(dict(metric=metric, label=label, unit=unit, better=better,
                                vehicle=vlabel, speed_kmh=kmh, design=d,
                                parameters=study['points'][d], value=float(value)))
    return out


def summary_text(summary):
    """summary.txt: the study and the best designs."""
    grid = summary['grid']
    lines = [f'{PROG}: {summary["n_designs"]} designs x {len(summary["vehicles"])} vehicles x '
             f'{len(summary["speeds_kmh"])} speeds = {summary["n_tasks"]} tasks, '
             f'{summary["workers"]} workers, {summary["time_s"]:.1f} s '
             f'(tasks {summary["task_time_s"]:.1f} s)',
             'grid: ' + ('; '.join(f'{n} ({PARAMETERS[n][0]}) = '
                                   + ', '.join(f'{v:g}' for v in vals)
                                   for n, vals in grid.items()) or 'none (the base design)'),
             f'roughness {summary["spectrum"]}, {summary["lambda_m"][0]:g}-'
             f'{summary["lambda_m"][1]:g} m, bands from {summary["f_lo_Hz"]:g} Hz']
    for b in summary['best']:
        where = ', '.join(f'{n} = {v:g}' for n, v in b['parameters'].items()) or 'base'
        value = f'{b["value"]:.5f}' if b['unit'] == '-' else f'{b["value"]:.2f} {b["unit"]}'
        lines.append(f'best {b["metric"]} ({b["better"]}), {b["vehicle"]} at '
                     f'{b["speed_kmh"]:g} km/h: {value} at design {b["design"]} ({where})')
    return '\n'.join(lines) + '\n'


def run(study, opts, out, ctx):
    """Compute and write everything in the compute context ``ctx``; returns (summary,
    written files)."""
    t0 = time.perf_counter()
    keys, jobs = tasks(study, opts)
    bar = progress_bar(len(jobs), 'design points', opts.no_progress)
    results = parallel_map(evaluate_point, jobs, workers=opts.workers,
                           progress=lambda done: bar.update(done - bar.n))
    bar.close()
    written = [write_table(out, study, keys, results, opts.band is not None)]
    written += figures(out, study, keys, results)
    vehicles = [dict(label=label, source=source, kind=type(params).__name__,
                     n_wheelsets=int(next(r['dmf'].size for (d, i, v), r
                                          in zip(keys, results) if i == iv)))
                for iv, (label, params, source) in enumerate(study['vehicles'])]
    summary = dict(program=PROG, track=study['track_file'],
                   grid={n: list(v) for n, v in study['grid'].items()},
                   units={n: PARAMETERS[n][0] for n in study['grid']},
                   vehicles=vehicles, speeds_kmh=study['speeds'], spectrum=opts.spectrum,
                   lambda_m=[opts.lambda_min, opts.lambda_max], f_max_Hz=opts.f_max,
                   f_lo_Hz=opts.f_lo, n_mu=opts.n_mu, band_Hz=opts.band,
                   n_designs=len(study['tracks']), n_tasks=len(jobs),
                   backend=ctx.backend.describe(), workers=ctx.backend.workers,
                   tasks_computed=ctx.stats.computed, tasks_from_shards=ctx.stats.from_shards,
                   best=best_designs(study, keys, results),
                   task_time_s=float(sum(r['time_s'] for r in results)),
                   time_s=time.perf_counter() - t0, files=written)
    return summary, written


def main(argv=None):
    """Run fst-sweep; returns the exit code (0, or 2 for bad input)."""
    try:
        opts = build_parser().parse_args(argv)
    except SystemExit as exc:
        return exc.code
    try:
        study = prepare(opts)
        out = run_dir(opts.out)
    except (ValueError, KeyError, OSError) as exc:
        msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        print(f'{PROG}: {msg}', file=sys.stderr)
        return 2
    try:
        session = compute_session(opts, prog=PROG)
    except (ValueError, ComputeError) as exc:
        print(f'{PROG}: {exc}', file=sys.stderr)
        return 2
    try:
        with session as ctx:
            summary, written = run(study, opts, out, ctx)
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
