"""fst-precompute and fst-dmf command lines."""
import csv

import numpy as np

from fst_ros.vehicle import dmf, precompute
from fst_ros.vehicle.table import HarmonicTable


def test_precompute_builds_then_reuses(tmp_path, capsys):
    out = tmp_path / 'table.npz'
    args = ['--out', str(out), '--max-kmh', '30', '--step-kmh', '10', '--S', '4',
            '--no-progress', '--workers', '1']
    assert precompute.main(args) == 0
    first = capsys.readouterr().out
    assert 'built' in first and out.is_file()
    table = HarmonicTable.load(out)
    assert table.S == 4 and np.allclose(table.speeds * 3.6, [0, 10, 20, 30])
    assert precompute.main(args) == 0
    assert 'loaded' in capsys.readouterr().out          # second run: from the file
    out.write_bytes(out.read_bytes()[:200])             # damage it: rebuilt with a reason
    assert precompute.main(args) == 0
    assert 'rebuilding' in capsys.readouterr().out
    HarmonicTable.load(out)


def test_precompute_rejects_bad_arguments(tmp_path, capsys):
    assert precompute.main(['--out', str(tmp_path / 'x.npz'), '--max-kmh', '-5']) == 2
    assert 'positive' in capsys.readouterr().err


def test_dmf_cli_writes_curves(tmp_path):
    assert dmf.main(['--out', str(tmp_path), '--max-kmh', '200', '--step-kmh', '50', '--S', '8',
                     '--no-progress', '--workers', '1']) == 0
    with open(tmp_path / 'dmf_vs_speed.csv') as fh:
        rows = list(csv.DictReader(fh))
    assert {r['zeta'] for r in rows} == {'0.1', '0.5'}
    for r in rows:
        assert float(r['dmf_max']) >= 1.0 - 1e-12 >= float(r['dmf_min']) - 2e-12
    at0 = [r for r in rows if float(r['speed_kmh']) == 0.0]
    assert all(abs(float(r['dmf_max']) - 1) < 1e-9 for r in at0)
    assert (tmp_path / 'dmf_vs_speed.png').stat().st_size > 10_000


def test_resonance_speeds():
    got = dmf.resonance_speeds([2.0, 15.0], 6.0, 50.0, n_max=2)
    assert [round(v, 6) for v, _, _ in got] == [6.0, 12.0, 45.0]
