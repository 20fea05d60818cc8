"""The README's main job: replay the bundled underground run through the predictor.

``fst-demo [--out DIR]`` feeds ``bags/underground_run`` (a metro station-to-station run, part
of it over floating slab, layout ``bags/tracks/underground_run.yaml``) through the same
engine as the live node, on the embedded defaults (config/*.yaml), and writes the output
bag, a summary (max/min force, DMF, per-section statistics) and a PNG plot of speed, contact
force and rail displacement against chainage. The harmonic table is built once (about a
quarter of a minute, with progress) and cached.
"""
import argparse
import sys
from pathlib import Path

BAG = 'underground_run'


def data_dir():
    """Directory holding the bundled bags: the source checkout or share/fst_ros/bags."""
    here = Path(__file__).resolve().parents[2] / 'bags'
    if (here / BAG).is_dir():
        return here
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory('fst_ros')) / 'bags'
    except Exception:  # noqa: BLE001 - not installed through the ament index
        return Path(sys.prefix) / 'share' / 'fst_ros' / 'bags'


def main(args=None):
    """Run the main job; returns the process exit code (0 on success)."""
    parser = argparse.ArgumentParser(prog='fst-demo', description=__doc__.split('\n')[0])
    parser.add_argument('--out', default='out/demo', help='output directory (default out/demo)')
    parser.add_argument('--no-progress', action='store_true')
    opts = parser.parse_args(args)
    bags = data_dir()
    out = Path(opts.out) / f'{BAG}_predicted'
    if out.exists():
        import shutil
        shutil.rmtree(out)
    from fst_ros.cli import replay
    argv = [str(bags / BAG), '--out', str(out), '--layout',
            str(bags / 'tracks' / f'{BAG}.yaml')]
    if opts.no_progress:
        argv.append('--no-progress')
    print(f'fst-demo: replaying {bags / BAG} through the predictor -> {out}')
    return replay.main(argv)


if __name__ == '__main__':
    sys.exit(main())
