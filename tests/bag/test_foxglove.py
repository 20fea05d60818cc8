"""Foxglove's readers (@mcap/core, @foxglove/rosmsg2-serialization) read our bags: the bundled
bags, a replay output and a bag of every message type we write, every message decoded and the
chunk CRCs checked. Needs node and npm (the packages, pinned in foxglove/package.json, are
installed into the session's scratch directory); skipped without them."""
import os
import shutil
import subprocess
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent / 'foxglove'
BAGS = Path(__file__).resolve().parents[2] / 'bags'


@pytest.fixture(scope='module')
def foxglove(tmp_path_factory):
    """Directory with the pinned Foxglove packages and check.mjs; skips without node/npm."""
    if not (shutil.which('node') and shutil.which('npm')):
        pytest.skip('node and npm are not installed')
    root = tmp_path_factory.mktemp('foxglove')
    for name in ('package.json', 'check.mjs'):
        shutil.copy(HERE / name, root / name)
    env = dict(os.environ, npm_config_cache=str(root / '.npm'), npm_config_update_notifier='false',
               npm_config_fund='false', npm_config_audit='false')
    try:
        proc = subprocess.run(['npm', 'install', '--no-save', '--silent'], cwd=root, env=env,
                              capture_output=True, text=True, timeout=300)
    except subprocess.TimeoutExpired:
        pytest.skip('npm install timed out (no registry?)')
    if proc.returncode:
        pytest.skip(f'npm install failed (no registry?): {proc.stderr.strip()[-300:]}')
    return root


def _check(foxglove, *files):
    proc = subprocess.run(['node', 'check.mjs', *map(str, files)], cwd=foxglove,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return proc.stdout


def test_bundled_bags(foxglove):
    files = sorted(BAGS.glob('*/*.mcap'))
    out = _check(foxglove, *files)
    assert out.count('messages decoded') == len(files) == 4
    assert 'profile ros2' in out


def test_replay_output_and_every_type(foxglove, tmp_path, small_table_file):
    from fst_ros.bag import BagWriter, type_description_hash
    from fst_ros.msgs import cdr
    from fst_ros.predict.parameters import resolve_parameters
    from fst_ros.predict.replay import replay
    params = resolve_parameters({'table_file': str(small_table_file), 'input_mode': 'odometry',
                                 'layout_file': str(BAGS / 'tracks/underground_run.yaml')})
    replay(BAGS / 'underground_run_odom', tmp_path / 'out', params, log=lambda m: None)
    with BagWriter(tmp_path / 'types', flush_period_s=None) as w:
        for name, typ, data in [
                ('/t', 'geometry_msgs/msg/TwistStamped', cdr.twist_stamped(5, 'a', (1, 2, 3))),
                ('/p', 'geometry_msgs/msg/PointStamped', cdr.point_stamped(5, 'ab', (1, 2, 3))),
                ('/w', 'geometry_msgs/msg/WrenchStamped', cdr.wrench_stamped(5, '', (1, 2, 3))),
                ('/o', 'nav_msgs/msg/Odometry', cdr.odometry(5, 'abc', 'd', (1, 2, 3), (4, 5, 6))),
                ('/d', 'diagnostic_msgs/msg/DiagnosticArray',
                 cdr.diagnostic_array(5, 'f', [(1, 'n', 'm', 'h', [('k', 'v')])]))]:
            w.add_topic(name, typ, None, type_description_hash(typ))
            w.write(name, data, 10)
    out = _check(foxglove, tmp_path / 'out' / 'out_0.mcap', tmp_path / 'types' / 'types_0.mcap')
    assert 'types_0.mcap: 5 messages decoded' in out


def test_a_flipped_byte_is_caught(foxglove, tmp_path):
    """The check can fail: Foxglove verifies the chunk CRCs the mcap library writes."""
    data = bytearray((BAGS / 'faulty_run' / 'faulty_run_0.mcap').read_bytes())
    data[5000] ^= 0xFF
    (tmp_path / 'bad.mcap').write_bytes(bytes(data))
    proc = subprocess.run(['node', 'check.mjs', str(tmp_path / 'bad.mcap')], cwd=foxglove,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode != 0 and 'CRC' in proc.stderr
