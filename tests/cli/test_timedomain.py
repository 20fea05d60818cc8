"""The fst-timedomain command line: --help, a constant-speed and a braking run."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fst_ros.cli import timedomain as cli

TRAIN_YAML = Path(__file__).resolve().parents[2] / 'config' / 'train_reference.yaml'


def test_help_runs_as_a_module():
    proc = subprocess.run([sys.executable, '-m', 'fst_ros.cli.timedomain', '--help'],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert 'usage: fst-timedomain' in proc.stdout
    for option in ('--speed', '--brake', '--zeta', '--out'):
        assert option in proc.stdout


def _read_csv(path):
    names = path.read_text().splitlines()[0].split(',')
    data = np.loadtxt(path, delimiter=',', skiprows=1)
    return {name: data[:, k] for k, name in enumerate(names)}


def test_constant_speed_run_writes_csv_png_and_summary(tmp_path, capsys):
    out = tmp_path / 'run150'
    code = cli.main(['--speed', '150', '--zeta', '0.5', '--duration', '0.35', '--periods', '1',
                     '--elements-per-slab', '48', '--out', str(out), '--no-progress'])
    assert code == 0
    cols = _read_csv(out / 'run.csv')
    assert list(cols) == ['t', 'x', 'phase', 'v', 'force', 'rail', 'slab', 'z1', 'z2']
    assert np.allclose(cols['v'], 150 / 3.6)
    assert np.allclose(cols['x'], cols['t'] * 150 / 3.6)
    summary = json.loads((out / 'summary.json').read_text())
    weight = summary['weight']
    assert summary['zeta'] == 0.5 and summary['element_length'] == pytest.approx(0.125)
    assert 0.9 < cols['force'].min() / weight < 1.0 < cols['force'].max() / weight < 1.1
    assert summary['dmf_max'] > 1.0 > summary['dmf_min']
    assert (out / 'run.png').stat().st_size > 10_000
    cycle = _read_csv(out / 'steady_cycle.csv')
    assert np.all(np.diff(cycle['phase']) > 0) and cycle['phase'][-1] < 6.0
    assert 'DMF max' in capsys.readouterr().out
    # every slab's force on the invert: the slab under the wheel carries nearly its load; the
    # slabs' sum is the contact force but for the track's inertia in the start-up (measured
    # 2.3 % at the last sample, 1.02 W on the slab under the wheel)
    slabs = _read_csv(out / 'slab_forces.csv')
    assert list(slabs)[:2] == ['t', 'x'] and len(slabs) > 3
    assert np.array_equal(slabs['t'], cols['t'])
    under = np.floor(cols['x'][-1] / 6.0).astype(int)
    total = sum(np.nan_to_num(slabs[k][-1]) for k in slabs if k.startswith('slab_force_'))
    assert total == pytest.approx(cols['force'][-1], rel=0.07)
    assert 0.9 < slabs[f'slab_force_{under}'][-1] / weight < 1.1


def test_braking_run(tmp_path):
    out = tmp_path / 'brake'
    code = cli.main(['--speed', '80', '--brake', '3.0', '--brake-at', '0.05', '--until-speed',
                     '75', '--elements-per-slab', '24', '--out', str(out), '--no-progress',
                     '--no-plot'])
    assert code == 0
    cols = _read_csv(out / 'run.csv')
    assert cols['v'][0] == pytest.approx(80 / 3.6) and cols['v'][-1] == pytest.approx(75 / 3.6)
    assert not (out / 'run.png').exists()
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['profile']['accel'] == -3.0 and 'dmf_max' not in summary


@pytest.mark.parametrize('argv, message', [
    (['--speed', '-5'], '--speed must be finite and >= 0, got -5 km/h'),
    (['--speed', '80', '--brake', '1', '--accel', '1'], 'not both'),
    (['--speed', '80', '--zeta', '-1'], 'zeta must be >= 0'),
    (['--speed', '80', '--out', '{blocker}/run'], 'Not a directory')])
def test_bad_arguments_are_one_line_errors(argv, message, tmp_path, capsys):
    """A negative speed (and the others) ended in a traceback."""
    blocker = tmp_path / 'file'
    blocker.write_text('x')
    argv = [a.format(blocker=blocker) for a in argv]
    if '--out' not in argv:
        argv += ['--out', str(tmp_path / 'o')]
    assert cli.main(argv + ['--no-progress']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('fst-timedomain: ') and message in err[0]


def test_train_run_writes_csv_and_a_png_per_wheelset(tmp_path, capsys):
    """--train: one car, columns per wheelset, steady cycle on the leading wheelset's phase."""
    out = tmp_path / 'train'
    code = cli.main(['--train', str(TRAIN_YAML), '--speed', '120', '--duration',
                     '0.6', '--periods', '1', '--elements-per-slab', '24', '--out', str(out),
                     '--no-progress'])
    assert code == 0
    cols = _read_csv(out / 'run.csv')
    assert {'force_1', 'force_4', 'rail_4', 'car1_body_z', 'car1_bogie2_pitch'} <= set(cols)
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['n_wheelsets'] == 4
    assert summary['offsets'] == pytest.approx([0.0, -2.4, -12.6, -15.0], abs=1e-12)
    assert summary['static_loads'] == pytest.approx([107910.0] * 4)
    for j in range(1, 5):
        assert (out / f'wheelset_{j}.png').stat().st_size > 10_000
        assert 0.9 < cols[f'force_{j}'][-500:].min() / 107910.0 < 1.0
    cycle = _read_csv(out / 'steady_cycle.csv')
    assert list(cycle)[:3] == ['phase', 'force_1', 'rail_1']
    assert 'DMF per wheelset' in capsys.readouterr().out
    assert cli.main(['--train', str(TRAIN_YAML), '--brake', '1', '--out',
                     str(out), '--no-progress']) == 2
