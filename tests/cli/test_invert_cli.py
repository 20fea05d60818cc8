"""The fst-invert command line: the documented runs (and the documented table), bad input.

The documented lines (docs/invert.md, section "`fst-invert`") are run word for word (DIR replaced by a
temporary path). The default run (three speeds, three tracks, n_mu 8, the slab histories)
is ``slow`` (measured 55 s wall on a quiet machine) and pins every number of the
documented insertion-loss table and load-sharing sentence.
"""
import csv
import json
import re
import shlex
from pathlib import Path

import numpy as np
import pytest

from fst_ros.cli import invert as cli
from fst_ros.invert.spectrum import insertion_loss
from fst_ros.roughness.spectra import spectrum
from fst_ros.track.params import TrackParams
from fst_ros.vehicle.params import TrainParams

import userdocs

REPO = Path(__file__).resolve().parents[2]
DOC_DEFAULT = 'fst-invert --out DIR'
DOC_CAR = ('fst-invert --train --speed 60 --n-mu 2 --lambda-min 0.4 --lambda-max 2 '
           '--f-max 100 --no-slab-history --out DIR')


def documented(line, **subs):
    words = shlex.split(line)
    assert words[0] == 'fst-invert'
    return [str(subs.get(w, w)) for w in words[1:]]


def _rows(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


def _num(text):
    return float(text.replace('−', '-'))


def _readme_section():
    return userdocs.section('`fst-invert`')


def _png(path):
    assert path.read_bytes()[:4] == b'\x89PNG' and path.stat().st_size > 10_000, path


@pytest.fixture(scope='module')
def default_run(tmp_path_factory):
    out = tmp_path_factory.mktemp('invert') / 'default'
    assert cli.main(documented(DOC_DEFAULT, DIR=out) + ['--no-progress']) == 0
    return out


@pytest.mark.slow
def test_documented_default_run(default_run):
    out = default_run
    summary = json.loads((out / 'summary.json').read_text())
    assert [s['speed_kmh'] for s in summary['speeds']] == [40.0, 60.0, 80.0]
    assert summary['spectrum'] == 'cnossos-iso3095' and summary['n_mu'] == 8
    for name in ('insertion_loss.png', 'invert_levels.png', 'slab_force_40kmh.png',
                 'slab_force_80kmh.png'):
        _png(out / name)
    rows = _rows(out / 'invert_third_octaves.csv')
    table = {(float(r['speed_kmh']), float(r['centre_Hz'])): r for r in rows}
    # the README's table, to the printed decimal
    readme = _readme_section()
    slab = {(float(r['speed_kmh']), float(r['centre_Hz'])): r
            for r in _rows(out / 'slab_third_octaves.csv')}
    lines = [ln for ln in readme.splitlines() if re.match(r'\| [\d.]+ \|', ln)]
    assert len(lines) == 10
    for i, ln in enumerate(lines):
        cells = [c.strip() for c in ln.strip('|').split('|')]
        band = float(cells[0])
        source, keys = ((table, ('il_discrete_dB', 'il_continuous_dB')) if i < 6 else
                        (slab, ('il_slab_discrete_dB', 'il_slab_continuous_dB')))
        for col, key in zip((1, 2), keys):
            for kmh, printed in zip((40.0, 60.0, 80.0), cells[col].split(' / ')):
                row = next(r for (v, c), r in source.items()
                           if v == kmh and abs(c / band - 1) < 0.01)
                assert round(float(row[key]), 1) == _num(printed), (band, kmh, key)
    # the joints change little above 50 Hz (within 0.5 dB), as the README says
    for (v, c), r in table.items():
        if c >= 50 and r['il_discrete_dB'] and r['il_continuous_dB']:
            assert abs(float(r['il_discrete_dB']) - float(r['il_continuous_dB'])) < 0.5
    # and the 10 Hz band at 80 km/h: the joint lines against the roughness alone
    r10 = table[(80.0, 10.0)]
    assert round(float(r10['il_discrete_dB']), 1) == -13.3
    assert round(float(r10['il_discrete_roughness_only_dB']), 1) == -4.6
    # load sharing at 80 km/h (the README's sentence)
    hist = summary['speeds'][2]['slab_history']
    text = ' '.join(userdocs.text().split())
    m = re.search(r'carries up to ([\d.]+) kN, ([\d.]+) times the wheel load', text)
    assert m and round(hist['peak_discrete_N'] / 1e3, 1) == float(m.group(1))
    assert round(hist['peak_discrete_N'] / hist['static_N'], 3) == float(m.group(2))
    m = re.search(r'continuous slab carries at most ([\d.]+) kN \(and of direct fixation '
                  r'([\d.]+) kN', text)
    assert m and round(hist['peak_continuous_N'] / 1e3, 1) == float(m.group(1))
    assert round(hist['peak_direct_N'] / 1e3, 1) == float(m.group(2))
    # the slab history CSV: approach, cross, leave; the static loads' share is the whole load
    h = _rows(out / 'slab_force_80kmh.csv')
    f = np.array([float(r['force_discrete_N']) for r in h])
    assert abs(f[0]) < 1e-3 * f.max() and abs(f[-1]) < 1e-3 * f.max()
    assert 'joints change the band' in (out / 'summary.txt').read_text()


def test_documented_car_run(tmp_path):
    out = tmp_path / 'car'
    assert cli.main(documented(DOC_CAR, DIR=out) + ['--no-progress']) == 0
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['vehicle'].startswith('train ')
    assert not list(out.glob('slab_force_*'))
    # the CSV is the library's result
    track = TrackParams.reference()
    car = TrainParams.from_yaml(REPO / 'config' / 'train_reference.yaml')
    il = insertion_loss(track, car, 60 / 3.6, spectrum('cnossos-iso3095'), n_mu=2,
                        lambda_min=0.4, lambda_max=2.0, f_max=100.0, passage=False,
                        method='closed-form')
    rows = _rows(out / 'invert_third_octaves.csv')
    assert len(rows) == il.centres.size
    for r, ref in zip(rows, il.insertion_loss('discrete')):
        if np.isfinite(ref):
            assert float(r['il_discrete_dB']) == pytest.approx(ref, abs=1e-3)
        else:
            assert r['il_discrete_dB'] == ''


BAD = [
    (['--speed', '0'], '--speed must be finite, > 0'),
    (['--speed', 'nan'], '--speed must be finite'),
    (['--speed', '60', '--speed', '60'], 'more than once'),
    (['--spectrum', 'nope'], "unknown roughness spectrum 'nope'"),
    (['--lambda-min', '3', '--lambda-max', '2'], 'must be below --lambda-max'),
    (['--f-max', '-1'], '--f-max must be finite and > 0'),
    (['--n-mu', '0'], '--n-mu must be in 1..256'),
    (['--track', '{tmp}/missing.yaml'], 'missing.yaml'),
    (['--out', '{tmp}/a_file'], 'is a file'),
    (['--speed', 'fast'], "invalid float value: 'fast'"),
]


@pytest.mark.parametrize('argv, message', BAD)
def test_bad_input_is_one_line_exit_2(tmp_path, capsys, argv, message):
    (tmp_path / 'a_file').write_text('x')
    argv = [a.replace('{tmp}', str(tmp_path)) for a in argv]
    if '--out' not in argv:
        argv += ['--out', str(tmp_path / 'o')]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / 'o' / 'summary.json').exists()
