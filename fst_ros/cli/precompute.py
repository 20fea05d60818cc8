"""``fst-precompute``: build a harmonic table H(v) (or check the cached one) ahead of the node.

The cache logic is :func:`fst_ros.vehicle.cache.get_or_build`; with ``--train [FILE]`` a train
table (every wheelset offset, :func:`fst_ros.vehicle.train_table.get_or_build_train_table`),
the one ``fst-dmf --train`` with the same grid, S and tolerance uses. With ``--roughness`` the
roughness table of the half vehicle's (or ``--train``'s) wheelset offsets instead
(:func:`fst_ros.roughness.table.get_or_build_roughness_table`; with the default settings the
one the node uses). Where the build runs (local pool, ``--scheduler ADDRESS``, ``--cluster
local``) and its shards: :mod:`fst_ros.cli.compute_options`.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from fst_ros.cli.compute_options import add_compute_options, compute_session
from fst_ros.compute import ComputeError
from fst_ros.outputs import out_dir
from fst_ros.paramset import ParameterError
from fst_ros.vehicle.params import TrainParams, load_track_vehicle
from fst_ros.vehicle.cache import cached_table_path, get_or_build
from fst_ros.vehicle.table import speed_grid
from fst_ros.vehicle.train_table import cached_train_table_path, get_or_build_train_table



def parse_S(text):
    """'auto' or a positive integer number of harmonics."""
    if text == 'auto':
        return text
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError('S must be auto or an integer >= 1')
    return value


def main(args=None):
    """Build (or refresh) a harmonic table; returns the exit code."""
    parser = argparse.ArgumentParser(prog='fst-precompute', description=__doc__.split('\n')[0])
    parser.add_argument('--out', help='table file (.npz); default: the cache path')
    parser.add_argument('--max-kmh', type=float, default=120.0, help='highest speed, km/h')
    parser.add_argument('--step-kmh', type=float, default=1.0, help='speed step, km/h')
    parser.add_argument('--S', type=parse_S, default='auto',
                        help='harmonics |n| <= S, or auto (default) for --tol')
    parser.add_argument('--tol', type=float, default=1e-4,
                        help='contact-force truncation tolerance, fraction of (M1+M2) g (with '
                             '--train: of the largest static wheelset load)')
    parser.add_argument('--track', help='track parameter YAML (default: reference)')
    parser.add_argument('--vehicle', help='vehicle parameter YAML (default: reference)')
    parser.add_argument('--train', nargs='?', const='', metavar='FILE',
                        help='a train table of this train (train: YAML; default '
                             'config/train_reference.yaml) instead of the half vehicle\'s')
    parser.add_argument('--roughness', action='store_true',
                        help='the roughness table H(v, mu) of these wheelsets instead')
    parser.add_argument('--table-speeds', metavar='KMH,KMH,...',
                        help='with --roughness: its grid speeds, km/h (default 5..120, the '
                             "node's)")
    parser.add_argument('--n-mu', type=int, help='with --roughness: Bloch parameters per '
                        'speed (default 32)')
    parser.add_argument('--lambda-min', type=float,
                        help='with --roughness: shortest wavelength, m (default 0.1)')
    parser.add_argument('--f-max', type=float,
                        help='with --roughness: highest frequency, Hz (default 100)')
    parser.add_argument('--force', action='store_true', help='rebuild even if it exists')
    parser.add_argument('--no-progress', action='store_true')
    add_compute_options(parser)
    opts = parser.parse_args(args)
    if opts.roughness:
        return _roughness(opts)
    for flag in ('table_speeds', 'n_mu', 'lambda_min', 'f_max'):
        if getattr(opts, flag) is not None:
            print(f'fst-precompute: --{flag.replace("_", "-")} needs --roughness',
                  file=sys.stderr)
            return 2
    try:
        track, vehicle = _track_vehicle(opts)
        if not (opts.max_kmh > 0 and opts.step_kmh > 0 and
                math.isfinite(opts.max_kmh + opts.step_kmh)):
            raise ValueError(f'--max-kmh and --step-kmh must be positive and finite, got '
                             f'{opts.max_kmh:g} and {opts.step_kmh:g} km/h')
        speeds = speed_grid(opts.max_kmh / 3.6, opts.step_kmh / 3.6)
    except (ParameterError, ValueError) as exc:
        print(f'fst-precompute: {exc}', file=sys.stderr)
        return 2
    path = Path(opts.out) if opts.out else None
    if opts.train is not None:
        target = path or cached_train_table_path(track, vehicle, speeds, opts.S, opts.tol)
    else:
        target = path or cached_table_path(track, vehicle, speeds, opts.S, opts.tol)
    if target.is_dir():
        print(f'fst-precompute: {target}: is a directory (give the table file, .npz)',
              file=sys.stderr)
        return 2
    try:                                    # refuse an unwritable place before the build
        out_dir(target.parent)
    except ParameterError as exc:
        print(f'fst-precompute: {exc}', file=sys.stderr)
        return 2
    if opts.force and target.exists():
        target.unlink()
    build = get_or_build_train_table if opts.train is not None else get_or_build
    return _build(opts, 'H(v)', 'speed', lambda progress, log: build(
        track, vehicle, speeds, S=opts.S, tol=opts.tol, path=path, workers=opts.workers,
        progress=progress, log=log))


def _track_vehicle(opts):
    """(track, half vehicle or --train's train) of the options; ValueError/ParameterError."""
    if opts.train is not None and opts.vehicle is not None:
        raise ValueError('--vehicle is for the half vehicle, not with --train')
    track, vehicle = load_track_vehicle(opts.track, opts.vehicle)
    if opts.train is not None:
        vehicle = TrainParams.from_yaml(opts.train) if opts.train else TrainParams.reference()
    return track, vehicle


def _build(opts, desc, unit, build):
    """Run ``build(progress, log)`` in the options' compute session with one progress bar;
    prints the table's path; returns the exit code."""
    from tqdm import tqdm
    bar = tqdm(desc=desc, unit=unit, disable=opts.no_progress)

    def progress(done, total):
        bar.total = total
        bar.update(done - bar.n)

    def log(m):
        return bar.write(m) if not opts.no_progress else print(m)
    try:
        session = compute_session(opts, log=log, prog='fst-precompute')
    except (ComputeError, ValueError) as exc:
        bar.close()
        print(f'fst-precompute: {exc}', file=sys.stderr)
        return 2
    with session:
        table, path = build(progress, log)
    bar.close()
    print(path)
    return 0


def _roughness(opts):
    """--roughness: the roughness table of the vehicle's wheelset offsets."""
    from fst_ros.cli.roughness import parse_table_speeds
    from fst_ros.roughness import table as rt
    from fst_ros.vehicle.train import VehicleModel
    try:
        track, vehicle = _track_vehicle(opts)
        offsets = VehicleModel.from_params(vehicle).offsets
        kmh = rt.DEFAULT_SPEEDS_KMH if opts.table_speeds is None else \
            parse_table_speeds(opts.table_speeds)
        n_mu = rt.DEFAULT_N_MU if opts.n_mu is None else opts.n_mu
        lam = rt.DEFAULT_LAMBDA_MIN if opts.lambda_min is None else opts.lambda_min
        f_max = rt.DEFAULT_F_MAX if opts.f_max is None else opts.f_max
        if not 1 <= n_mu <= 256:
            raise ValueError(f'--n-mu must be in 1..256, got {n_mu}')
        for flag, value in (('--lambda-min', lam), ('--f-max', f_max)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f'{flag} must be finite and > 0, got {value:g}')
        path = Path(opts.out) if opts.out else None
        if path is not None:
            if path.is_dir():
                raise ValueError(f'{path}: is a directory (give the table file, .npz)')
            out_dir(path.parent)
            if opts.force or not path.exists():
                path.unlink(missing_ok=True)
    except (ParameterError, ValueError) as exc:
        print(f'fst-precompute: {exc}', file=sys.stderr)
        return 2
    speeds = np.array(kmh, dtype=float) / 3.6
    kw = dict(speeds=speeds, n_mu=n_mu, lambda_min=lam, f_max=f_max, workers=opts.workers)

    def build(progress, log):
        if path is not None and not path.exists():
            table = rt.build_roughness_table(track, offsets, progress=progress, **kw)
            table.save(path)
            log(f'built {path}: {table.describe()}')
            return table, path
        if path is None and opts.force:
            cached = rt.cached_roughness_table_path(
                track, offsets, speeds=speeds, n_mu=n_mu, lambda_min=lam, f_max=f_max)
            cached.unlink(missing_ok=True)
        return rt.get_or_build_roughness_table(track, offsets, path=path, progress=progress,
                                               log=log, **kw)
    return _build(opts, 'H(v, mu)', 'job', build)


if __name__ == '__main__':
    sys.exit(main())
