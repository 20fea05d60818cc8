"""The fst-sweep command line: the documented run (and the documented table), workers,
vehicles, figures, bad input.

The documented line (docs/sweeps.md, section "Design sweeps (fst-sweep)") runs word for word with DIR replaced
(and ``--workers 1 --no-progress`` added: one core), and pins every number of its table.
"""
import csv
import json
import re
import shlex
from pathlib import Path

import numpy as np
import pytest

from fst_ros.cli import sweep as cli
from fst_ros.cli import sweep_figures
from fst_ros.design.point import METRICS

import userdocs

REPO = Path(__file__).resolve().parents[2]
DOC = ('fst-sweep --grid L=5,6 --grid k2=25e6,50e6 --speed 60 --lambda-min 0.4 '
       '--lambda-max 2 --band 20 --out DIR')
CHEAP = ['--speed', '60', '--n-mu', '2', '--lambda-min', '0.4', '--lambda-max', '2',
         '--f-max', '100', '--no-progress']


def documented(line, **subs):
    words = shlex.split(line)
    assert words[0] == 'fst-sweep'
    return [str(subs.get(w, w)) for w in words[1:]]


def _rows(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


def _num(text):
    return float(text.replace('−', '-'))


def _png(path):
    assert path.read_bytes()[:4] == b'\x89PNG' and path.stat().st_size > 10_000, path


def _readme_table():
    section = userdocs.section('Design sweeps (fst-sweep)')
    assert ' '.join(DOC.split()) in ' '.join(section.split())
    return [[c.strip() for c in ln.strip().strip('|').split('|')]
            for ln in section.splitlines() if re.match(r'\| \d', ln)]


def test_documented_run(tmp_path):
    out = tmp_path / 'sweep'
    assert cli.main(documented(DOC, DIR=out) + ['--workers', '1', '--no-progress']) == 0
    rows = _rows(out / 'sweep.csv')
    assert [(float(r['L']), float(r['k2'])) for r in rows] == [(5, 25e6), (5, 50e6),
                                                               (6, 25e6), (6, 50e6)]
    table = _readme_table()
    assert len(table) == 4
    keys = ('dmf_max', 'invert_level_dB', 'il_dB', 'il_continuous_dB', 'band_il_dB')
    for printed, row in zip(table, rows):
        assert (float(printed[0]), float(printed[1])) == (float(row['L']), float(row['k2']))
        for cell, key in zip(printed[2:], keys):
            decimals = len(cell.split('.')[1])
            assert round(float(row[key]), decimals) == _num(cell), (printed, key, row[key])
    for metric in ('dmf_max', 'invert_level', 'il'):
        _png(out / f'{metric}_half.png')
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['n_tasks'] == 4 and summary['n_designs'] == 4
    assert summary['grid'] == {'L': [5.0, 6.0], 'k2': [25e6, 50e6]}
    best = {b['metric']: b for b in summary['best']}
    assert best['il_dB']['parameters'] == {'L': 5.0, 'k2': 25e6}
    assert best['dmf_max']['parameters'] == {'L': 5.0, 'k2': 50e6}
    assert best['il_dB']['value'] == pytest.approx(max(float(r['il_dB']) for r in rows),
                                                  rel=1e-11)
    # the README's readings: the 20 Hz band of the reference design is fst-invert's 4.0 dB
    assert round(float(rows[3]['band_il_dB']), 1) == 4.0
    assert 'best il_dB (max)' in (out / 'summary.txt').read_text()


def test_every_backend_gives_the_same_csv_and_a_rerun_reads_the_shards(tmp_path):
    """In this process, a 2-worker local pool and a 2-worker Dask LocalCluster (no shards):
    the same sweep.csv, byte for byte; a second run with shards computes nothing."""
    argv = ['--grid', 'k2=25e6,50e6'] + CHEAP
    texts = []
    for name, flags in (('serial', ['--workers', '1']), ('pool', ['--workers', '2']),
                        ('dask', ['--cluster', 'local', '--workers', '2'])):
        out = tmp_path / name
        assert cli.main(argv + flags + ['--no-shards', '--out', str(out)]) == 0
        texts.append((out / 'sweep.csv').read_text())
        summary = json.loads((out / 'summary.json').read_text())
        assert summary['workers'] == int(flags[-1]) and summary['tasks_computed'] == 2
    assert texts[0] == texts[1] == texts[2]
    shards = tmp_path / 'shards'
    for k, computed in enumerate((2, 0)):
        out = tmp_path / f'shards{k}'
        assert cli.main(argv + ['--workers', '2', '--shards', str(shards), '--out',
                                str(out)]) == 0
        summary = json.loads((out / 'summary.json').read_text())
        assert summary['tasks_computed'] == computed and \
            summary['tasks_from_shards'] == 2 - computed
        assert (out / 'sweep.csv').read_text() == texts[0]


def test_vehicles_and_one_parameter(tmp_path):
    """A car and a half vehicle from a file: four DMF columns, blank for the half vehicle's
    missing wheelsets; one swept parameter gives line plots."""
    text = (REPO / 'config' / 'vehicle_reference.yaml').read_text()
    heavy = tmp_path / 'heavy.yaml'
    heavy.write_text(text.replace('M1: 7000.0', 'M1: 9000.0'))
    out = tmp_path / 'v'
    assert cli.main(['--grid', 'c2=50e3,100e3', '--vehicle', 'car', '--vehicle', str(heavy),
                     '--workers', '1', '--out', str(out)] + CHEAP) == 0
    rows = _rows(out / 'sweep.csv')
    assert [r['vehicle'] for r in rows] == ['car', 'heavy', 'car', 'heavy']
    for r in rows:
        dmf = [r[f'dmf_ws{j}'] for j in range(1, 5)]
        if r['vehicle'] == 'car':
            assert all(dmf) and float(r['dmf_max']) == max(map(float, dmf))
        else:
            assert dmf[1:] == ['', '', ''] and r['dmf_max'] == dmf[0]
    for metric in ('dmf_max', 'invert_level', 'il'):
        for v in ('car', 'heavy'):
            _png(out / f'{metric}_{v}.png')
    summary = json.loads((out / 'summary.json').read_text())
    assert [v['n_wheelsets'] for v in summary['vehicles']] == [4, 1]
    assert len(summary['best']) == 3 * 2


def test_figures_of_three_parameters(tmp_path, monkeypatch):
    """More than two swept: heat maps of the first two per combination of the others, capped."""
    monkeypatch.setattr(sweep_figures, 'MAX_COMBINATIONS', 2)
    grid = {'L': (5.0, 6.0), 'k2': (25e6, 50e6, 1e8), 'c2': (1e4, 5e4, 1e5)}
    n = 2 * 3 * 3
    rng = np.random.default_rng(1)
    study = dict(grid=grid, tracks=[None] * n, vehicles=[('half', None, '')],
                 speeds=[40.0, 60.0])
    keys = [(d, 0, v) for d in range(n) for v in study['speeds']]
    results = [{m: float(rng.uniform(1, 2)) for m in METRICS} for _ in keys]
    results[0]['il_dB'] = float('nan')                    # an empty cell is masked
    names = sweep_figures.figures(tmp_path, study, keys, results)
    assert names == [f'{s}_half_{k}.png' for s in ('dmf_max', 'invert_level', 'il')
                     for k in (1, 2)]
    for name in names:
        _png(tmp_path / name)
    assert sweep_figures.figures(tmp_path, dict(study, grid={}), keys, results) == []


BAD = [
    (['--grid', 'k3=1,2'], "unknown parameter 'k3' (known: L, k2, m2, EI2, k1, c2)"),
    (['--grid', 'k2=0,1e6'], 'values must be > 0 (k2 in N/m^2), got 0'),
    (['--grid', 'k2=1e6,nan'], 'values must be finite'),
    (['--grid', 'k2=1e6,1e6'], 'the value 1e+06 is given more than once'),
    (['--grid', 'L=5', '--grid', 'L=6'], '--grid L is given more than once'),
    (['--grid', 'L=1:200:200', '--grid', 'k2=1e6:1e8:100'], 'more than the 10000 allowed'),
    (['--grid', 'L'], 'expected NAME=v1,v2,... or NAME=start:stop:n'),
    (['--vehicle', 'bus'], '--vehicle bus: neither half, car nor an existing file'),
    (['--vehicle', '{tmp}/a_file'], 'no top-level "vehicle:" or "train:" section'),
    (['--vehicle', 'half', '--vehicle', 'half'], '--vehicle half is given more than once'),
    (['--speed', '-40'], '--speed must be finite, > 0'),
    (['--speed', '60', '--speed', '60'], '--speed 60 given more than once'),
    (['--speed', 'fast'], "invalid float value: 'fast'"),
    (['--band', '45'], '--band 45 Hz is not a third-octave band centre (nearest 50.1 Hz)'),
    (['--band', '63', '--speed', '60', '--lambda-min', '0.4'],
     '--band 63 Hz is above the highest excitation frequency 41.7 Hz at 60 km/h'),
    (['--band', '1'], '--band 1 Hz is below --f-lo 2 Hz'),
    (['--n-mu', '0'], '--n-mu must be in 1..256'),
    (['--lambda-min', '3', '--lambda-max', '2'], 'must be below --lambda-max'),
    (['--f-max', '-1'], '--f-max must be finite and > 0 Hz'),
    (['--workers', '0'], '--workers must be >= 1'),
    (['--spectrum', 'nope'], "unknown roughness spectrum 'nope'"),
    (['--track', '{tmp}/missing.yaml'], 'missing.yaml'),
    (['--out', '{tmp}/a_file'], 'is a file'),
]


@pytest.mark.parametrize('argv, message', BAD)
def test_bad_input_is_one_line_exit_2(tmp_path, capsys, argv, message):
    (tmp_path / 'a_file').write_text('x: 1\n')
    argv = [a.replace('{tmp}', str(tmp_path)) for a in argv]
    if '--out' not in argv:
        argv += ['--out', str(tmp_path / 'o')]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1, err
    assert err.startswith('fst-sweep: ') and 'Traceback' not in err
    assert not (tmp_path / 'o' / 'summary.json').exists()
