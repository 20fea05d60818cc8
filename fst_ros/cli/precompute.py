"""``fst-precompute``: build a harmonic table H(v) (or check the cached one) ahead of the node.

The cache logic is :func:`fst_ros.vehicle.cache.get_or_build`; with ``--train [FILE]`` a train
table (every wheelset offset, :func:`fst_ros.vehicle.train_table.get_or_build_train_table`),
the one ``fst-dmf --train`` with the same grid, S and tolerance uses.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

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
    parser.add_argument('--workers', type=int, help='processes (default: all CPUs)')
    parser.add_argument('--track', help='track parameter YAML (default: reference)')
    parser.add_argument('--vehicle', help='vehicle parameter YAML (default: reference)')
    parser.add_argument('--train', nargs='?', const='', metavar='FILE',
                        help='a train table of this train (train: YAML; default '
                             'config/train_reference.yaml) instead of the half vehicle\'s')
    parser.add_argument('--force', action='store_true', help='rebuild even if it exists')
    parser.add_argument('--no-progress', action='store_true')
    opts = parser.parse_args(args)
    try:
        if opts.train is not None and opts.vehicle is not None:
            raise ValueError('--vehicle is for the half vehicle, not with --train')
        track, vehicle = load_track_vehicle(opts.track, opts.vehicle)
        if opts.train is not None:
            vehicle = TrainParams.from_yaml(opts.train) if opts.train else \
                TrainParams.reference()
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
    from tqdm import tqdm
    bar = tqdm(desc='H(v)', unit='speed', disable=opts.no_progress)

    def progress(done, total):
        bar.total = total
        bar.update(done - bar.n)

    build = get_or_build_train_table if opts.train is not None else get_or_build
    table, path = build(track, vehicle, speeds, S=opts.S, tol=opts.tol, path=path,
                        workers=opts.workers, progress=progress,
                        log=lambda m: bar.write(m) if not opts.no_progress else print(m))
    bar.close()
    print(path)
    return 0


if __name__ == '__main__':
    sys.exit(main())
