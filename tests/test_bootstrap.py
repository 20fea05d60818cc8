"""The set-up script: a second run is a no-op, and a sourced ROS 2 install is used when present."""
import os
import subprocess
import sys
import sysconfig
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SCRIPT = REPO / 'scripts' / 'bootstrap_env.sh'


def _run(env):
    return subprocess.run(['bash', str(SCRIPT)], env=env, capture_output=True, text=True,
                          timeout=900)


def test_second_run_is_a_no_op():
    venv = Path(sys.prefix)
    if not (venv / '.fst_ros_stamp').is_file():
        pytest.skip('tests are not running in a venv made by scripts/bootstrap_env.sh')
    env = dict(os.environ, FST_VENV=str(venv), PYTHON=sys._base_executable)
    env.pop('ROS_DISTRO', None)
    t0 = time.monotonic()
    proc = _run(env)
    elapsed = time.monotonic() - t0
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == '' and proc.stdout == '', 'an up-to-date venv must not be reinstalled'
    assert elapsed < 10.0


def test_the_dask_extra_is_installed_once_and_recorded():
    venv = Path(sys.prefix)
    if not (venv / '.fst_ros_stamp_dask').is_file():
        pytest.skip('the tests did not run through `make test` (FST_EXTRAS=dask)')
    env = dict(os.environ, FST_VENV=str(venv), PYTHON=sys._base_executable, FST_EXTRAS='dask')
    env.pop('ROS_DISTRO', None)
    proc = _run(env)
    assert proc.returncode == 0 and proc.stderr == '' and proc.stdout == ''
    import distributed
    pins = (REPO / 'requirements' / 'lock-dask.txt').read_text()
    assert f'distributed=={distributed.__version__}' in pins.splitlines()


def test_rejects_unknown_extra(tmp_path):
    env = dict(os.environ, FST_VENV=str(tmp_path / 'v'), FST_EXTRAS='dask,ray')
    proc = _run(env)
    assert proc.returncode == 2 and "FST_EXTRAS may list dask only (got 'ray')" in proc.stderr
    assert not (tmp_path / 'v').exists()


def test_rejects_unknown_pins(tmp_path):
    env = dict(os.environ, FST_VENV=str(tmp_path / 'v'), FST_PINS='jammy')
    proc = _run(env)
    assert proc.returncode == 2 and "FST_PINS may be noble only (got 'jammy')" in proc.stderr
    assert not (tmp_path / 'v').exists()


def test_rejects_unknown_mode(tmp_path):
    env = dict(os.environ, FST_VENV=str(tmp_path / 'v'), FST_ROS_FROM='apt')
    proc = _run(env)
    assert proc.returncode == 2 and 'FST_ROS_FROM' in proc.stderr
    assert not (tmp_path / 'v').exists()


@pytest.mark.slow
def test_sourced_ros_install_is_used_instead_of_wheels(tmp_path):
    """Simulate `source /opt/ros/jazzy/setup.bash`: rclpy on PYTHONPATH, ROS_DISTRO=jazzy."""
    ros_site = sysconfig.get_paths()['purelib']   # this venv's rclpy stands in for /opt/ros
    venv = tmp_path / 'venv'
    env = dict(os.environ, FST_VENV=str(venv), PYTHON=sys._base_executable,
               ROS_DISTRO='jazzy', PYTHONPATH=ros_site)
    env.pop('_ROS_WHEELS_BOOTSTRAP_COMPLETE', None)
    proc = _run(env)
    assert proc.returncode == 0, proc.stderr
    assert 'rclpy from system' in proc.stderr
    vpy = venv / 'bin' / 'python'
    code = ('import rclpy, importlib.metadata as md, fst_ros; print(rclpy.__file__); '
            'print(sum(d.metadata["Name"].startswith("ros-") for d in md.distributions('
            'path=[p for p in __import__("sys").path '
            'if p.startswith(__import__("sys").prefix)])))')
    out = subprocess.run([str(vpy), '-c', code], env=env, capture_output=True, text=True,
                         check=True).stdout.split()
    assert out[0].startswith(ros_site), 'rclpy must come from the sourced install'
    assert out[1] == '0', 'no ROS wheels may be installed into the venv in system mode'
    again = _run(env)
    assert again.returncode == 0 and again.stderr == ''
