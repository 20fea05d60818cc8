"""fst-roughness --speed-profile: a train braking over a measured rough rail (quasi-steady).

The documented lines (docs/roughness.md) are the constants below, run word for word (FILE,
SPEEDS, DIR replaced by temporary paths). They use a small roughness table (6 speeds 20-70
km/h, lambda >= 0.5 m, f <= 40 Hz) and a 5 km/h smooth-rail table, built once into the
session's hermetic cache by the first run (measured about 55 + 35 s on 2 shared cores; later
runs load them and take a few seconds).
"""
import csv
import json
import math
import shlex
import time

import numpy as np
import pytest

from fst_ros.cli import roughness as cli
from fst_ros.roughness.spectra import generate_profile, spectrum

SMALL = ('--table-speeds 20,30,40,50,60,70 --table-lambda-min 0.5 --table-f-max 40 '
         '--smooth-step-kmh 5')
#: the command lines documented in docs/roughness.md
DOC_SPEED_PROFILE = f'fst-roughness --profile FILE --speed-profile SPEEDS {SMALL} --out DIR'
DOC_CONSTANT = (f'fst-roughness --profile FILE --speed-profile SPEEDS {SMALL} --step-m 0.025 '
                f'--out DIR')
DOC_SPEED = 'fst-roughness --profile FILE --speed 40 --lambda-min 0.5 --f-max 40 --out DIR'
DOC_TRAIN = f'fst-roughness --profile FILE --speed-profile SPEEDS --train {SMALL} --out DIR'



def documented(line, **subs):
    """argv (without the program name) of a documented line, placeholders substituted."""
    words = shlex.split(line)
    assert words[0] == 'fst-roughness'
    return [str(subs.get(w, w)) for w in words[1:]]


BRAKING = 'chainage_m,speed_kmh\n95,60\n105,60\n120,20\n125,20\n'     # 60 -> 20 km/h
CONSTANT = 'chainage_m,speed_kmh\n100,40\n125,40\n'


def _columns(path):
    with open(path) as fh:
        rows = list(csv.reader(fh))
    data = np.array(rows[1:], dtype=float)
    return {name: data[:, k] for k, name in enumerate(rows[0])}


@pytest.fixture(scope='module')
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp('speedprof')
    prof = generate_profile(spectrum('cnossos-average'), 12.0, 0.25, lambda_min=0.5,
                            lambda_max=2.0, seed=5)
    prof.x0 = 103.0
    paths = dict(FILE=prof.to_csv(d / 'measured.csv'), dir=d)
    for name, text in (('braking', BRAKING), ('constant', CONSTANT)):
        (d / f'{name}.csv').write_text(text)
        paths[name] = d / f'{name}.csv'
    return paths


@pytest.fixture(scope='module')
def braking_run(files):
    out = files['dir'] / 'brake'
    t0 = time.perf_counter()
    code = cli.main(documented(DOC_SPEED_PROFILE, FILE=files['FILE'], SPEEDS=files['braking'],
                               DIR=out) + ['--no-progress'])
    return code, out, time.perf_counter() - t0


def check_profile_outputs(out, n_w):
    summary = json.loads((out / 'summary.json').read_text())
    e = summary['speed_profile']
    pos = _columns(out / 'force_vs_position_profile.csv')
    assert list(pos)[:9] == ['x_m', 't_s', 'speed_kmh', 'accel_m_s2', 'chainage_1_m',
                             'force_1_N', 'roughness_force_1_N', 'rail_1_m',
                             'quasi_steady_error_1_N']
    assert len(pos) == 4 + 5 * n_w and len(e['wheelsets']) == n_w
    assert pos['x_m'].size == e['n_samples'] and pos['t_s'][-1] == e['duration_s']
    assert np.all(np.diff(pos['t_s']) > 0)
    png = out / 'force_vs_position_profile.png'
    assert png.read_bytes()[:4] == b'\x89PNG' and png.stat().st_size > 10_000
    assert (out / 'summary.txt').read_text().startswith('fst-roughness: ')
    for w in e['wheelsets']:
        j = w['wheelset']
        f = pos[f'roughness_force_{j}_N']
        assert math.sqrt(np.mean((f - f.mean()) ** 2)) == pytest.approx(w['rms_force_N'],
                                                                      rel=1e-9)
        assert pos[f'force_{j}_N'].max() == w['max_force_N']
        assert pos[f'chainage_{j}_m'] == pytest.approx(pos['x_m'] + w['offset_m'])
    return summary, pos


def test_documented_braking_run(braking_run):
    """60 -> 20 km/h over 15 m (a = -8.2 m/s^2): the quasi-steady estimate is nonzero where
    the train brakes over the rough stretch and exactly zero at constant speed."""
    code, out, seconds = braking_run
    assert code == 0
    summary, pos = check_profile_outputs(out, 1)
    e = summary['speed_profile']
    x, v, a = pos['x_m'], pos['speed_kmh'], pos['accel_m_s2']
    qs = pos['quasi_steady_error_1_N']
    const = (x < 105.0) | (x >= 120.0)
    assert np.all(a[const] == 0.0) and np.all(qs[const] == 0.0)
    brake = (x > 105.5) & (x < 114.5)                 # braking over the rough stretch
    assert np.all(a[brake] < 0) and np.mean(qs[brake] > 0) > 0.9
    assert v[0] == pytest.approx(60) and v[-1] == pytest.approx(20)
    assert e['wheelsets'][0]['max_quasi_steady_error_N'] == qs.max() > 0
    assert e['quasi_steady_flagged_m'] and 105.0 <= e['quasi_steady_flagged_m'][0][0]
    assert e['quasi_steady_flagged_m'][-1][1] < 120.0
    # t = int dx / v: 10 m at 60 km/h, 15 m at constant deceleration, 5 m at 20 km/h
    assert e['duration_s'] == pytest.approx(10 / (60 / 3.6) + 2 * 15 / (80 / 3.6)
                                            + 5 / (20 / 3.6), rel=1e-12)
    assert e['tau_s'] > 0 and summary['speeds'] == []


def test_constant_speed_profile_reproduces_the_speed_run(files, braking_run):
    """A constant 40 km/h profile against --speed 40 at the same band: measured 0.17 % (the
    roughness force) and 0.30 % (the total force) of the rms roughness force."""
    out_p, out_s = files['dir'] / 'const', files['dir'] / 'speed'
    assert cli.main(documented(DOC_CONSTANT, FILE=files['FILE'], SPEEDS=files['constant'],
                               DIR=out_p) + ['--no-progress']) == 0
    assert cli.main(documented(DOC_SPEED, FILE=files['FILE'], DIR=out_s)
                    + ['--no-progress']) == 0
    _, a = check_profile_outputs(out_p, 1)
    b = _columns(out_s / 'force_vs_position_40kmh.csv')
    idx = np.round((b['x_m'] - a['x_m'][0]) / 0.025).astype(int)     # the same chainages
    assert a['x_m'][idx] == pytest.approx(b['x_m'], abs=1e-9)
    rb = b['roughness_force_1_N']
    rms = math.sqrt(np.mean((rb - rb.mean()) ** 2))
    assert rms > 100.0
    assert np.abs(a['roughness_force_1_N'][idx] - rb).max() < 0.01 * rms
    assert np.abs(a['force_1_N'][idx] - b['force_1_N']).max() < 0.01 * rms
    assert np.all(a['quasi_steady_error_1_N'] == 0.0)


def test_spectrum_is_repeated_along_the_path(files, braking_run):
    """--spectrum: the synthetic 12 m profile laid out over the whole path (30 m)."""
    out = files['dir'] / 'spec'
    argv = documented(f'fst-roughness --spectrum cnossos-average --length 12 --speed-profile '
                      f'SPEEDS {SMALL} --out DIR', SPEEDS=files['braking'], DIR=out)
    assert cli.main(argv + ['--no-progress']) == 0
    summary, pos = check_profile_outputs(out, 1)
    f = pos['roughness_force_1_N']
    assert summary['speed_profile']['on_section_fraction'] == 1.0
    # rough rail over every 2 m of the path (measured window rms 249 N at 20 km/h to 4755 N
    # at 60 km/h)
    rms = [math.sqrt(np.mean(f[(pos['x_m'] >= lo) & (pos['x_m'] < lo + 2)] ** 2))
           for lo in range(95, 125, 2)]
    assert min(rms) > 0.02 * max(rms) and max(rms) > 1000.0


@pytest.mark.slow
def test_documented_train_run(files):
    """The reference car (4 wheelsets) braking: its own small tables (measured 125 s in all
    on 2 shared cores, mostly the 4-wheelset roughness table)."""
    out = files['dir'] / 'train'
    assert cli.main(documented(DOC_TRAIN, FILE=files['FILE'], SPEEDS=files['braking'],
                               DIR=out) + ['--no-progress']) == 0
    summary, pos = check_profile_outputs(out, 4)
    x = pos['x_m']
    const = (x < 105.0) | (x >= 120.0)
    for j in range(1, 5):
        assert np.all(pos[f'quasi_steady_error_{j}_N'][const] == 0.0)
    assert pos['quasi_steady_error_1_N'].max() > 0


BAD_PROFILES = [
    ('missing', None, 'missing.csv: no such file'),
    ('header', 'x,v\n0,10\n', 'line 1: expected the header chainage_m,speed_kmh'),
    ('order', 'chainage_m,speed_kmh\n0,10\n5,20\n5,30\n', 'chainage must increase strictly'),
    ('negative', 'chainage_m,speed_kmh\n0,10\n5,-1\n', 'speeds must be >= 0'),
    ('fast', 'chainage_m,speed_kmh\n0,10\n5,130\n', "above the table's top speed 120 km/h"),
    ('standing', 'chainage_m,speed_kmh\n0,10\n5,0\n8,0\n', 'a standing train'),
    ('text', 'chainage_m,speed_kmh\n0,ten\n', 'line 2: not a number'),
    ('one', 'chainage_m,speed_kmh\n0,10\n', 'at least 2 points'),
]


@pytest.mark.parametrize('name, text, message', BAD_PROFILES)
def test_bad_speed_profile_is_one_line_and_exit_code_2(name, text, message, tmp_path, capsys):
    path = tmp_path / f'{name}.csv'
    if text is not None:
        path.write_text(text)
    t0 = time.perf_counter()
    assert cli.main(['--spectrum', 'iso3095', '--speed-profile', str(path), '--out',
                     str(tmp_path / 'out'), '--no-progress']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('fst-roughness: ') and message in err[0], err
    assert time.perf_counter() - t0 < 5.0


@pytest.mark.parametrize('args, message', [
    (['--speed', '80', '--table-speeds', '20,30'], '--table-speeds is for --speed-profile'),
    (['--speed', '80', '--step-m', '0.1'], '--step-m is for --speed-profile'),
    (['--speed-profile', '{ok}', '--lambda-min', '0.5'], '--lambda-min is for --speed;'),
    (['--speed-profile', '{ok}', '--table-speeds', '20,10'], '--table-speeds must be at'),
    (['--speed-profile', '{ok}', '--table-speeds', 'a,b'], '--table-speeds must be km/h'),
    (['--speed-profile', '{ok}', '--step-m', '0'], '--step-m must be finite and > 0'),
    (['--speed-profile', '{ok}', '--table', '{tmp}/none.npz'], 'none.npz'),
    (['--speed-profile', '{ok}', '--table', '{tmp}/none.npz', '--table-f-max', '40'],
     'describes a table to build, not with --table'),
    (['--speed-profile', '{ok}', '--speed', '80'], 'not allowed with argument'),
])
def test_bad_speed_profile_flags(args, message, tmp_path, capsys):
    ok = tmp_path / 'ok.csv'
    ok.write_text('chainage_m,speed_kmh\n0,10\n5,20\n')
    argv = ['--spectrum', 'iso3095'] + [a.format(ok=ok, tmp=tmp_path) for a in args]
    assert cli.main(argv + ['--out', str(tmp_path / 'out'), '--no-progress']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('fst-roughness: ') and message in err[0], err
    assert 'Traceback' not in err[0]


def test_help_lists_the_speed_profile_flags(capsys):
    assert cli.main(['--help']) == 0
    text = capsys.readouterr().out
    for flag in ('--speed-profile', '--step-m', '--table', '--table-speeds',
                 '--table-lambda-min', '--table-f-max', '--smooth-table', '--smooth-step-kmh'):
        assert flag in text
