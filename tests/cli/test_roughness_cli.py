"""The fst-roughness command line: the documented usage lines, output consistency, bad input.

The documented lines (docs/roughness.md) are the constants below, run word for word (DIR, FILE
replaced by temporary paths). The car runs at a reduced band (--length 12 --lambda-min 0.5:
seconds); the full default band (ISO 3095, 60 m, lambda_min 0.1 m) runs for the half vehicle
only (``slow``: measured 34 s wall; the car at that band takes 173 s and is not run).
"""
import csv
import json
import math
import shlex
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from fst_ros.cli import roughness as cli
from fst_ros.roughness.spectra import generate_profile, spectrum

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / 'config'

#: the command lines documented in docs/roughness.md
DOC_DEFAULT = 'fst-roughness --spectrum iso3095 --speed 80 --out DIR'
DOC_CAR = ('fst-roughness --spectrum cnossos-average --length 12 --lambda-min 0.5 --train '
           '--speed 60 --speed 120 --out DIR')
DOC_PROFILE = 'fst-roughness --profile FILE --speed 80 --out DIR'
#: a fast half-vehicle run giving every other option
ALL_FLAGS = ('--spectrum cnossos-average --length 12 --seed 3 --n-mu 4 --lambda-min 0.5 '
             '--lambda-max 3 --f-max 40 --joint 1.5 --vehicle {cfg}/vehicle_reference.yaml '
             '--track {cfg}/track_reference.yaml --speed 80 --out DIR --no-progress')


def documented(line, **subs):
    """argv (without the program name) of a documented line, placeholders substituted."""
    words = shlex.split(line)
    assert words[0] == 'fst-roughness'
    return [str(subs.get(w, w)) for w in words[1:]]


def _columns(path):
    with open(path) as fh:
        rows = list(csv.reader(fh))
    header, data = rows[0], np.array(rows[1:], dtype=float)
    return {name: data[:, k] for k, name in enumerate(header)} if data.size else \
        {name: np.zeros(0) for name in header}


def _png(path):
    assert path.read_bytes()[:4] == b'\x89PNG' and path.stat().st_size > 10_000, path


def check_outputs(out, *, n_w, expected):
    """Every file written and consistent with summary.json; returns the summary."""
    summary = json.loads((out / 'summary.json').read_text())
    assert (out / 'summary.txt').read_text().startswith('fst-roughness: ')
    _png(out / 'spectra.png')
    lam_lo, lam_hi = summary['band_m']
    for e in summary['speeds']:
        tag = f'{e["speed_kmh"]:g}kmh'
        v = e['speed_m_s']
        assert v == pytest.approx(e['speed_kmh'] / 3.6, rel=1e-15)
        assert e['band_Hz'][0] == pytest.approx(v / lam_hi, rel=1e-12)
        _png(out / f'force_vs_position_{tag}.png')
        pos = _columns(out / f'force_vs_position_{tag}.csv')
        assert list(pos)[:6] == ['x_m', 'chainage_1_m', 'roughness_1_m', 'force_1_N',
                                 'roughness_force_1_N', 'rail_1_m']
        assert len(pos) == 1 + 5 * n_w and len(e['wheelsets']) == n_w
        x = pos['x_m']
        assert x.size == e['n_samples'] and x[0] == e['record_m'][0]
        dx = np.diff(x)
        assert np.allclose(dx, dx[0], rtol=1e-9)
        assert x[-1] + dx[0] == pytest.approx(e['record_m'][1], rel=1e-12)   # whole record
        spec = _columns(out / f'force_spectrum_{tag}.csv')
        df = e['periodogram_df_Hz']
        assert df == pytest.approx(v / (e['record_m'][1] - e['record_m'][0]), rel=1e-12)
        assert np.allclose(spec['f_Hz'], df * np.arange(1, spec['f_Hz'].size + 1), rtol=1e-12)
        oct_ = _columns(out / f'third_octaves_{tag}.csv')
        if expected:
            ex = _columns(out / f'expected_force_spectrum_{tag}.csv')
            assert list(ex) == list(spec)
        for w in e['wheelsets']:
            j = w['wheelset']
            assert pos[f'chainage_{j}_m'] == pytest.approx(x + w['offset_m'], abs=1e-12)
            f_r = pos[f'roughness_force_{j}_N']
            rms = math.sqrt(np.mean((f_r - f_r.mean()) ** 2))
            assert rms == pytest.approx(w['rms_force_N'], rel=1e-9)         # CSV = summary
            total = pos[f'force_{j}_N']
            assert (total.max(), total.min()) == (w['max_force_N'], w['min_force_N'])
            assert w['dmf_max'] == pytest.approx(total.max() / w['static_load_N'], rel=1e-12)
            assert w['dmf_min'] == pytest.approx(total.min() / w['static_load_N'], rel=1e-12)
            assert w['loss_of_contact'] == bool(total.min() <= 0)
            # the periodogram integrates to rms^2, so do its third octaves
            ms = np.sum(spec[f'psd_{j}_N2_per_Hz']) * df
            assert ms == pytest.approx(rms ** 2, rel=1e-9)
            with np.errstate(over='ignore'):
                bands = np.sum(10 ** (oct_[f'level_{j}_dB'] / 10))
            assert bands == pytest.approx(rms ** 2, rel=1e-9)
            if expected:
                e_ms = w['expected_rms_force_N'] ** 2
                assert np.sum(ex[f'psd_{j}_N2_per_Hz']) * e['expected_df_Hz'] == \
                    pytest.approx(e_ms, rel=1e-9)
                assert np.sum(10 ** (oct_[f'expected_level_{j}_dB'] / 10)) == \
                    pytest.approx(e_ms, rel=1e-9)
                # one seeded realisation against the ensemble: the same order
                assert 0.6 < rms / math.sqrt(e_ms) < 1.6
        assert e['time_response_s'] > 0 and e['n_lines'] > 0
    return summary


def test_help_runs_as_a_module_and_the_entry_point_is_declared():
    proc = subprocess.run([sys.executable, '-m', 'fst_ros.cli.roughness', '--help'],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert 'usage: fst-roughness' in proc.stdout
    for option in ('--profile', '--spectrum', '--train', '--vehicle', '--speed',
                   '--lambda-min', '--f-max', '--joint', '--out'):
        assert option in proc.stdout
    assert "'fst-roughness = fst_ros.cli.roughness:main'" in (REPO / 'setup.py').read_text()


@pytest.fixture(scope='module')
def car_run(tmp_path_factory):
    out = tmp_path_factory.mktemp('rough') / 'car'
    t0 = time.perf_counter()
    code = cli.main(documented(DOC_CAR, DIR=out))
    return code, out, time.perf_counter() - t0


def test_documented_car_run(car_run, capsys):
    code, out, seconds = car_run
    assert code == 0
    summary = check_outputs(out, n_w=4, expected=True)
    assert summary['vehicle'].startswith('train ') and 'train_reference.yaml' in \
        summary['vehicle']
    assert [e['speed_kmh'] for e in summary['speeds']] == [60, 120]
    # cnossos-average ends at 2.24 m (the 2 m band edge): the band kept is the intersection
    assert summary['band_m'] == pytest.approx([0.5, 10 ** 0.35], rel=1e-12)
    assert 'band kept 0.5-2.239 m' in summary['band_note']
    assert summary['source'] == dict(kind='spectrum', name='cnossos-average', seed=0,
                                     length_m=12.0, dx_m=0.05, samples=240, periodic=True,
                                     spectrum_band_m=summary['source']['spectrum_band_m'])
    assert summary['n_slabs'] == 2 and summary['n_mu'] == 2
    offsets = [w['offset_m'] for w in summary['speeds'][0]['wheelsets']]
    assert offsets == pytest.approx([0.0, -2.4, -12.6, -15.0], abs=1e-12)
    assert seconds < 120


def test_car_wheelsets_see_the_same_periodic_rail(car_run):
    """Every wheelset meets the same periodic rail profile at its own chainage."""
    _, out, _ = car_run
    pos = _columns(out / 'force_vs_position_60kmh.csv')
    x, r1 = pos['x_m'], pos['roughness_1_m']
    length = 12.0
    for j, a in ((2, -2.4), (4, -15.0)):
        shift = int(round(np.mod(a, length) / (x[1] - x[0])))
        if abs(shift * (x[1] - x[0]) - np.mod(a, length)) < 1e-9:
            assert np.allclose(pos[f'roughness_{j}_m'], np.roll(r1, -shift), atol=1e-12 *
                               np.abs(r1).max() + 1e-18)
    assert np.abs(r1).max() > 1e-6


def test_half_vehicle_with_every_other_flag(tmp_path):
    out = tmp_path / 'half'
    argv = documented('fst-roughness ' + ALL_FLAGS.format(cfg=CONFIG), DIR=out)
    assert cli.main(argv) == 0
    summary = check_outputs(out, n_w=1, expected=True)
    e = summary['speeds'][0]
    assert e['band_Hz'][1] == 40.0 and summary['f_max_Hz'] == 40.0
    assert summary['band_m'] == pytest.approx([0.5, 10 ** 0.35]) and summary['joint_m'] == 1.5
    assert summary['n_mu'] == 4 and summary['source']['seed'] == 3
    assert e['expected_df_Hz'] == pytest.approx(80 / 3.6 / (4 * 6.0), rel=1e-12)
    # f <= 40 Hz at 80 km/h: wavelengths >= 0.556 m of 12/q m, q = 6..21
    assert e['n_lines'] == 16
    assert summary['vehicle'].startswith('half vehicle ')


def test_documented_profile_run(tmp_path):
    """A measured profile (zero outside its span): the record is whole slabs from its start."""
    prof = generate_profile(spectrum('cnossos-average'), 12.0, 0.25, lambda_min=0.5,
                            lambda_max=2.0, seed=5)
    prof.x0 = 103.0
    path = prof.to_csv(tmp_path / 'measured.csv')
    out = tmp_path / 'prof'
    assert cli.main(documented(DOC_PROFILE, FILE=path, DIR=out)) == 0
    summary = check_outputs(out, n_w=1, expected=False)
    assert summary['source']['kind'] == 'profile' and summary['band_m'] == [0.5, 6.0]
    assert summary['speeds'][0]['record_m'] == pytest.approx([103.0, 115.0])
    assert not list(out.glob('expected_*'))
    assert 'expected_level_1_dB' not in _columns(out / 'third_octaves_80kmh.csv')


def test_a_long_trains_profile_record_lies_where_the_lines_hold(tmp_path):
    """A 12 m measured profile under a 5-car train (87 m of wheelsets): the record (whole
    slabs until the last wheelset leaves the span) ends 90 m after the span, beyond the
    default pad of 60 m where the response refuses chainages (its lines would wrap): the
    command gives the response a pad covering it."""
    from fst_ros.roughness import response as rr
    from fst_ros.roughness.report import record_positions
    from fst_ros.vehicle.params import TrainParams
    from fst_ros.vehicle.train import VehicleModel
    prof = generate_profile(spectrum('cnossos-average'), 12.0, 0.25, lambda_min=0.5,
                            lambda_max=2.0, seed=5)
    path = prof.to_csv(tmp_path / 'measured.csv')
    yaml = tmp_path / 'train5.yaml'
    yaml.write_text((CONFIG / 'train_reference.yaml').read_text()
                    .replace('n_cars: 1 ', 'n_cars: 5 '))
    opts = cli.build_parser().parse_args(['--profile', str(path), '--train', str(yaml),
                                          '--speed', '80', '--out', str(tmp_path / 'o')])
    case = cli.prepare(opts)
    model = VehicleModel.from_params(TrainParams.from_yaml(yaml))
    assert model.n_wheelsets == 20
    x = record_positions(case['record'][0], case['record'][1], 0.5, case['track'].L)
    assert x[-1] > prof.x0 + prof.length + rr.DEFAULT_PAD
    exc, _ = rr.excitation_from_samples(model, prof, case['track'].L,
                                        pad=case.get('pad', rr.DEFAULT_PAD))
    rr.check_chainages(x, exc)                      # no ValueError: every x is valid


@pytest.mark.slow
def test_documented_default_run(tmp_path):
    """ISO 3095 at the full default band, 60 m, half vehicle (measured 34 s wall)."""
    out = tmp_path / 'iso'
    t0 = time.perf_counter()
    assert cli.main(documented(DOC_DEFAULT, DIR=out) + ['--no-progress']) == 0
    seconds = time.perf_counter() - t0
    summary = check_outputs(out, n_w=1, expected=True)
    assert summary['band_m'] == pytest.approx([0.1, 10 ** -0.35], rel=1e-12)
    w = summary['speeds'][0]['wheelsets'][0]
    assert w['rms_force_N'] == pytest.approx(w['expected_rms_force_N'], rel=0.05)
    assert summary['n_mu'] == 10 and seconds < 300


def test_an_interrupted_run_leaves_no_summary(tmp_path, monkeypatch, capsys):
    out = tmp_path / 'o'
    out.mkdir()
    (out / 'summary.json').write_text('{}')          # a previous, finished run

    def interrupt(*args, **kwargs):
        raise KeyboardInterrupt
    monkeypatch.setattr(cli, 'run_speed', interrupt)
    assert cli.main(['--spectrum', 'cnossos-average', '--length', '12', '--lambda-min', '0.5',
                     '--speed', '80', '--out', str(out)]) == 130
    assert not (out / 'summary.json').exists()
    assert 'unfinished' in capsys.readouterr().err


BAD = [
    (['--profile', '{tmp}/missing.csv'], 'missing.csv: no such file'),
    (['--profile', '{tmp}/bad.csv'], 'bad.csv line 1: expected the header'),
    (['--profile', '{tmp}/coarse.csv', '--lambda-min', '0.3'], 'below the Nyquist wavelength'),
    (['--profile', '{tmp}/coarse.csv', '--length', '12'], '--length is for --spectrum'),
    (['--spectrum', 'iso9999'], "unknown roughness spectrum 'iso9999'; known: iso3095, "),
    (['--spectrum', 'iso3095', '--lambda-min', '0.5'], 'no wavelength'),
    (['--spectrum', 'iso3095', '--length', '10'], 'whole number of slabs'),
    (['--spectrum', 'iso3095', '--lambda-max', '-1'], '--lambda-max must be finite and > 0'),
    (['--spectrum', 'iso3095', '--f-max', '0.5'], '--f-max 0.5 Hz keeps no wavelength'),
    (['--spectrum', 'iso3095', '--n-mu', '0'], '--n-mu must be >= 1'),
    (['--spectrum', 'iso3095', '--train', '{tmp}/missing.yaml'], 'missing.yaml'),
    (['--spectrum', 'iso3095', '--train', '--vehicle', '{cfg}/vehicle_reference.yaml'],
     'not allowed with'),
    (['--spectrum', 'iso3095', '--vehicle', '{cfg}/train_reference.yaml'], 'vehicle:'),
    (['--spectrum', 'iso3095', '--track', '{tmp}/missing.yaml'], 'missing.yaml'),
    (['--speed', '80'], 'one of the arguments --profile --spectrum is required'),
]
SPEEDS = [('0', 'got 0 km/h'), ('-80', 'got -80 km/h'), ('nan', 'got nan km/h'),
          ('500', '<= 400 km/h, got 500'), ('fast', "invalid float value: 'fast'")]


@pytest.mark.parametrize('args, message', BAD + [
    (['--spectrum', 'iso3095', '--speed', s], m) for s, m in SPEEDS] + [
    (['--spectrum', 'iso3095', '--speed', '80', '--speed', '80'], '--speed 80 given more'),
    (['--spectrum', 'iso3095', '--out', '{tmp}/blocker'], 'is a file, not a directory'),
    (['--spectrum', 'iso3095', '--out', '{tmp}/blocker/sub'], 'cannot write there'),
    (['--spectrum', 'iso3095'], 'one of the arguments --speed --speed-profile is required')])
def test_bad_input_is_one_line_and_exit_code_2(args, message, tmp_path, capsys):
    (tmp_path / 'blocker').write_text('a file\n')
    (tmp_path / 'bad.csv').write_text('x,r\n0,0\n')
    generate_profile(spectrum('iso3095'), 6.0, 0.25, lambda_min=0.5, lambda_max=6.0,
                     seed=1).to_csv(tmp_path / 'coarse.csv')
    argv = [a.format(tmp=tmp_path, cfg=CONFIG) for a in args]
    if '--speed' not in argv and '--speed-profile is required' not in message:
        argv += ['--speed', '80']
    if '--out' not in argv:
        argv += ['--out', str(tmp_path / 'out')]
    t0 = time.perf_counter()
    assert cli.main([*argv, '--no-progress']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('fst-roughness: ') and message in err[0], err
    assert 'Traceback' not in err[0] and time.perf_counter() - t0 < 5.0   # refused at once
    assert not (tmp_path / 'out' / 'summary.json').exists()
