"""fst-dmf --train and fst-precompute --train command lines (small grids, S fixed: seconds)."""
import csv
import time

import numpy as np
import pytest

from fst_ros.cli import dmf as dmf_cli, precompute as precompute_cli
from fst_ros.paramset import config_path
from fst_ros.vehicle.params import TrainParams
from fst_ros.vehicle.train_coupling import steady_response
from fst_ros.vehicle.train_table import TrainTable

TRAIN_FILE = str(config_path('train_reference.yaml'))
#: the small grid and fixed S of these tests (documented: 0-120 km/h every 1 km/h, S auto)
SMALL = ['--max-kmh', '80', '--step-kmh', '40', '--S', '6', '--workers', '2', '--no-progress']
DMF_COLUMNS = ['speed_kmh', 'wheelset', 'dmf_max', 'dmf_min', 'truncation_error_W',
               'isolated_dmf_max', 'isolated_dmf_min']
PERIOD_COLUMNS = ['speed_kmh', 'wheelset', 'phase_m', 'wheelset_phase_m', 'force_N',
                  'force_over_static']


def _csv(path):
    with open(path) as fh:
        reader = csv.DictReader(fh)
        return reader.fieldnames, list(reader)


def _png(path):
    assert path.read_bytes()[:4] == b'\x89PNG' and path.stat().st_size > 10_000


@pytest.fixture(scope='module')
def dmf_run(tmp_path_factory):
    """`fst-dmf --train FILE --out DIR --periods-at 40,80` on the small grid."""
    out = tmp_path_factory.mktemp('dmf_train')
    code = dmf_cli.main(['--train', TRAIN_FILE, '--out', str(out), '--periods-at', '40,80',
                         *SMALL])
    return code, out


def test_dmf_train_writes_the_curves(dmf_run, track):
    code, out = dmf_run
    assert code == 0
    columns, rows = _csv(out / 'dmf_train_vs_speed.csv')
    assert columns == DMF_COLUMNS and len(rows) == 3 * 4
    assert {(float(r['speed_kmh']), int(r['wheelset'])) for r in rows} == \
        {(v, j) for v in (0, 40, 80) for j in (1, 2, 3, 4)}
    for r in rows:
        assert float(r['dmf_max']) >= 1.0 - 1e-9 >= float(r['dmf_min']) - 2e-9
        if float(r['speed_kmh']) == 0:
            assert float(r['dmf_max']) == pytest.approx(1, abs=1e-9)
    # per-wheelset DMF = the train's steady response at 40 km/h (a grid speed, same S)
    ref = steady_response(track, TrainParams.reference(), 40 / 3.6, S=6).dmf()
    at40 = sorted((int(r['wheelset']), float(r['dmf_max']), float(r['dmf_min'])) for r in rows
                  if float(r['speed_kmh']) == 40)
    assert np.abs(np.array([a[1:] for a in at40]) - ref).max() <= 1e-8
    # one isolated estimate per speed, on every wheelset's row
    assert len({(r['speed_kmh'], r['isolated_dmf_max'], r['isolated_dmf_min'])
                for r in rows}) == 3
    _png(out / 'dmf_train_vs_speed.png')


def test_dmf_train_writes_the_forces_over_one_slab_period(dmf_run, track):
    code, out = dmf_run
    assert code == 0
    columns, rows = _csv(out / 'train_force_over_period.csv')
    assert columns == PERIOD_COLUMNS and len(rows) == 2 * 4 * 241
    phase = [float(r['phase_m']) for r in rows if r['speed_kmh'] == '80' and r['wheelset'] == '1']
    assert phase[0] == 0 and phase[-1] == track.L
    _, curves = _csv(out / 'dmf_train_vs_speed.csv')
    for r in curves:                      # the period's extremes are the DMF curves' values
        if r['speed_kmh'] == '80':
            f = [float(p['force_over_static']) for p in rows
                 if p['speed_kmh'] == '80' and p['wheelset'] == r['wheelset']]
            assert max(f) == pytest.approx(float(r['dmf_max']), abs=2e-5)
            assert min(f) == pytest.approx(float(r['dmf_min']), abs=2e-5)
    _png(out / 'train_force_over_period.png')


def test_precompute_train_table_is_the_one_fst_dmf_uses(tmp_path, capsys):
    """`fst-precompute --train FILE --out FILE` builds it, `fst-dmf --train --table FILE` and
    the default train (`--train` without a file) load it; also through the cache."""
    table = tmp_path / 'train.npz'
    args = ['--out', str(table), '--tol', '1e-4', *SMALL]
    assert precompute_cli.main(['--train', TRAIN_FILE, *args]) == 0
    log = capsys.readouterr().out
    assert f'built {table}' in log and log.strip().splitlines()[-1] == str(table)
    loaded = TrainTable.load(table, vehicle=TrainParams.reference())
    assert loaded.S == 6 and np.allclose(loaded.speeds * 3.6, [0, 40, 80])
    assert dmf_cli.main(['--train', '--table', str(table), '--out', str(tmp_path / 'o'),
                         *SMALL]) == 0
    assert f'loaded {table}' in capsys.readouterr().out
    # the cache: fst-precompute --train, then fst-dmf --train with the same grid finds it
    assert precompute_cli.main(['--train', *SMALL]) == 0
    cached = capsys.readouterr().out.strip().splitlines()[-1]
    assert dmf_cli.main(['--train', '--out', str(tmp_path / 'c'), *SMALL]) == 0
    assert f'loaded {cached}' in capsys.readouterr().out


@pytest.mark.parametrize('cli, args, names', [
    (dmf_cli, ['--train', '{tmp}/missing.yaml'], 'missing.yaml'),
    (dmf_cli, ['--train', '{cfg}/track_reference.yaml'], 'train:'),
    (dmf_cli, ['--train', '--max-kmh', '-5'], 'max-kmh'),
    (dmf_cli, ['--train', '--step-kmh', '0'], 'step-kmh'),
    (dmf_cli, ['--train', '--periods-at', '-40'], 'periods-at'),
    (dmf_cli, ['--train', '--max-kmh', '80', '--periods-at', '40,120'], 'periods-at'),
    (dmf_cli, ['--train', '--periods-at', 'fast'], 'periods-at'),
    (dmf_cli, ['--train', '--zeta', '0.1'], '--zeta'),
    (dmf_cli, ['--train', '--table', '{tmp}'], 'is a directory'),
    (dmf_cli, ['--train', '--out', '{tmp}/blocker/sub'], 'cannot write there'),
    (dmf_cli, ['--periods-at', '40'], 'needs --train'),
    (precompute_cli, ['--train', '{tmp}/missing.yaml'], 'missing.yaml'),
    (precompute_cli, ['--train', '--max-kmh', '-5'], 'max-kmh'),
    (precompute_cli, ['--train', '--vehicle', '{cfg}/vehicle_reference.yaml'], '--vehicle'),
    (precompute_cli, ['--train', '--out', '{tmp}'], 'is a directory'),
])
def test_bad_input_is_one_line_and_exit_code_2(cli, args, names, tmp_path, capsys):
    (tmp_path / 'blocker').write_text('a file\n')
    argv = [a.format(tmp=tmp_path, cfg=config_path('train_reference.yaml').parent)
            for a in args]
    t0 = time.perf_counter()
    assert cli.main([*argv, '--no-progress']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and names in err[0], err
    assert 'Traceback' not in err[0] and time.perf_counter() - t0 < 5.0   # refused at once
