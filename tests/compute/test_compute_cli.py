"""The scale-out commands of docs/scale_out.md, word for word (placeholders substituted): a roughness table
on a 2-worker LocalCluster, a sweep on a scheduler started elsewhere (here: by the test); the
compute options' bad values."""
import json
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fst_ros.cli import precompute, sweep
from fst_ros.compute import SerialBackend, using
from fst_ros.roughness.table import RoughnessTable, build_roughness_table
from fst_ros.track.params import TrackParams

import userdocs

pytestmark = pytest.mark.usefixtures('restore_environment')

REPO = Path(__file__).resolve().parents[2]
PRECOMPUTE = ('fst-precompute --roughness --table-speeds 20,40,60 --n-mu 4 --lambda-min 0.5 '
              '--f-max 60 --cluster local --workers 2 --out FILE')
SWEEP = ('fst-sweep --grid L=5,6 --grid k2=25e6,50e6 --speed 60 --lambda-min 0.4 '
         '--lambda-max 2 --scheduler tcp://HOST:8786 --out DIR')


def documented(line, **subs):
    section = userdocs.section('Scale-out')
    assert line in section
    return [str(subs.get(w, w)) for w in shlex.split(line)]


@pytest.mark.slow
def test_documented_roughness_table_on_a_local_cluster(tmp_path):
    words = documented(PRECOMPUTE, FILE=tmp_path / 'b.npz')
    run = subprocess.run([sys.executable, '-m', 'fst_ros.cli.precompute', *words[1:],
                          '--no-progress', '--shards', str(tmp_path / 'shards')],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert 'fst-precompute: builds on Dask LocalCluster' in run.stdout
    assert 'jobs: 0 read from shards' in run.stdout
    table = RoughnessTable.load(tmp_path / 'b.npz', track=TrackParams.reference(),
                                offsets=[0.0])
    with using(SerialBackend()):
        ref = build_roughness_table(TrackParams.reference(), [0.0],
                                    speeds=np.array([20.0, 40.0, 60.0]) / 3.6, n_mu=4,
                                    lambda_min=0.5, f_max=60.0)
    assert all(a.tobytes() == b.tobytes() for a, b in zip(table.rows, ref.rows))
    assert table.pm.tobytes() == ref.pm.tobytes()


@pytest.mark.slow
def test_documented_sweep_on_a_scheduler(tmp_path):
    from distributed import LocalCluster
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        words = documented(SWEEP, DIR=tmp_path / 'sweep')
        words[words.index('tcp://HOST:8786')] = cluster.scheduler_address
        assert sweep.main(words[1:] + ['--no-progress', '--shards',
                                       str(tmp_path / 'shards')]) == 0
    summary = json.loads((tmp_path / 'sweep' / 'summary.json').read_text())
    assert summary['backend'].startswith(f'Dask {cluster.scheduler_address}')
    assert summary['tasks_computed'] == 4 and summary['n_tasks'] == 4
    assert summary['workers'] == 2


@pytest.mark.parametrize('args, message', [
    (['--workers', '0'], '--workers must be >= 1, got 0'),
    (['--scheduler', 'tcp://a:1', '--cluster', 'local'], 'not both'),
    (['--scheduler', 'tcp://a:1', '--workers', '2'], "the workers of --scheduler are the"),
    (['--scheduler', ' '], '--scheduler needs an address'),
    (['--cluster', 'local', '--connect-timeout', 'nan'], '--connect-timeout must be finite'),
    (['--shards', 'S', '--no-shards'], '--shards DIR or --no-shards, not both'),
    (['--shards', 'FILE'], 'not a directory'),
    (['--roughness', '--n-mu', '0'], '--n-mu must be in 1..256'),
    (['--n-mu', '4'], '--n-mu needs --roughness'),
])
def test_bad_compute_options_are_one_line(args, message, tmp_path, capsys):
    (tmp_path / 'FILE').write_text('a file\n')
    args = [str(tmp_path / a) if a in ('S', 'FILE') else a for a in args]
    assert precompute.main(['--out', str(tmp_path / 'h.npz'), '--max-kmh', '10',
                            '--no-progress', *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and err[0].startswith('fst-precompute: ')
    assert not (tmp_path / 'h.npz').exists()


def test_precompute_roughness_fills_the_cache_entry_the_node_reads(capsys):
    """Without --out the table goes where get_or_build_roughness_table (the node's loader)
    looks for the same request; a second run loads it."""
    from fst_ros.roughness.table import cached_roughness_table_path, get_or_build_roughness_table
    args = ['--roughness', '--table-speeds', '20,40', '--n-mu', '2', '--lambda-min', '0.8',
            '--f-max', '30', '--workers', '1', '--no-progress']
    assert precompute.main(args) == 0
    path = Path(capsys.readouterr().out.strip().splitlines()[-1])
    speeds = np.array([20.0, 40.0]) / 3.6
    assert path == cached_roughness_table_path(TrackParams.reference(), [0.0], speeds=speeds,
                                               n_mu=2, lambda_min=0.8, f_max=30.0)
    logged = []
    table, where = get_or_build_roughness_table(TrackParams.reference(), [0.0], speeds=speeds,
                                                n_mu=2, lambda_min=0.8, f_max=30.0,
                                                log=logged.append)
    assert where == path and logged[0].startswith('loaded')
