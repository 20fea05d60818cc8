"""fst-precompute and fst-dmf command lines."""
import csv
import time

import numpy as np

from fst_ros.cli import dmf as dmf_cli, precompute as precompute_cli
from fst_ros.vehicle.table import HarmonicTable


def test_precompute_builds_then_reuses(tmp_path, capsys):
    out = tmp_path / 'table.npz'
    args = ['--out', str(out), '--max-kmh', '30', '--step-kmh', '10', '--S', '4',
            '--no-progress', '--workers', '1']
    assert precompute_cli.main(args) == 0
    first = capsys.readouterr().out
    assert 'built' in first and out.is_file()
    table = HarmonicTable.load(out)
    assert table.S == 4 and np.allclose(table.speeds * 3.6, [0, 10, 20, 30])
    assert precompute_cli.main(args) == 0
    assert 'loaded' in capsys.readouterr().out          # second run: from the file
    out.write_bytes(out.read_bytes()[:200])             # damage it: rebuilt with a reason
    assert precompute_cli.main(args) == 0
    assert 'rebuilding' in capsys.readouterr().out
    HarmonicTable.load(out)


def test_precompute_rejects_bad_arguments(tmp_path, capsys):
    assert precompute_cli.main(['--out', str(tmp_path / 'x.npz'), '--max-kmh', '-5']) == 2
    assert 'positive' in capsys.readouterr().err


def test_dmf_cli_writes_curves(tmp_path):
    assert dmf_cli.main(['--out', str(tmp_path), '--max-kmh', '200', '--step-kmh', '50',
                         '--S', '8', '--no-progress', '--workers', '1']) == 0
    with open(tmp_path / 'dmf_vs_speed.csv') as fh:
        rows = list(csv.DictReader(fh))
    assert {r['zeta'] for r in rows} == {'0.1', '0.5'}
    for r in rows:
        assert float(r['dmf_max']) >= 1.0 - 1e-12 >= float(r['dmf_min']) - 2e-12
    at0 = [r for r in rows if float(r['speed_kmh']) == 0.0]
    assert all(abs(float(r['dmf_max']) - 1) < 1e-9 for r in at0)
    assert (tmp_path / 'dmf_vs_speed.png').stat().st_size > 10_000


def test_unwritable_outputs_are_refused_before_any_work(tmp_path, capsys):
    """fst-precompute built the whole table, then died with a traceback on the save."""
    blocker = tmp_path / 'file'
    blocker.write_text('x')
    t0 = time.perf_counter()
    assert precompute_cli.main(['--out', str(blocker / 't.npz'), '--max-kmh', '10',
                                '--no-progress']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'cannot write there' in err[0]
    assert precompute_cli.main(['--out', str(tmp_path), '--no-progress']) == 2
    assert 'is a directory' in capsys.readouterr().err
    assert dmf_cli.main(['--out', str(blocker / 'dmf'), '--no-progress']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'cannot write there' in err[0]
    assert time.perf_counter() - t0 < 5.0            # refused at once, nothing computed
