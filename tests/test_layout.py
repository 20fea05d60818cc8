"""The ament_python layout: colcon builds the package and `ros2 run` finds its executables."""
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from ros2run import find_executable, package_prefix

IGNORE = shutil.ignore_patterns('.git', '.venv', 'build', 'install', 'log', '__pycache__',
                                '*.egg-info', '.pytest_cache', 'out')


def _sourced_env(setup_sh):
    """Environment after `. install/setup.sh` (what a user's shell has after sourcing)."""
    out = subprocess.run(['sh', '-c', f'. "{setup_sh}" && env -0'], check=True,
                         capture_output=True).stdout
    return dict(item.split('=', 1) for item in out.decode().split('\0') if '=' in item)


@pytest.fixture(scope='module')
def colcon_install(tmp_path_factory, repo_root=Path(__file__).resolve().parents[1]):
    ws = tmp_path_factory.mktemp('ws')
    shutil.copytree(repo_root, ws / 'src' / 'fst_ros', ignore=IGNORE)
    colcon = Path(sys.executable).with_name('colcon')
    proc = subprocess.run([str(colcon), 'build', '--base-paths', 'src'], cwd=ws,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return ws / 'install'


def test_ament_index_knows_the_package(colcon_install):
    env = _sourced_env(colcon_install / 'setup.sh')
    prefix = package_prefix('fst_ros', env)
    assert prefix == colcon_install / 'fst_ros'
    share = prefix / 'share' / 'fst_ros'
    assert (share / 'package.xml').is_file()
    # ament_index_python itself agrees
    code = 'from ament_index_python import get_package_prefix as g; print(g("fst_ros"))'
    out = subprocess.run([sys.executable, '-c', code], env=env, check=True,
                         capture_output=True, text=True).stdout.strip()
    assert Path(out) == prefix


def test_config_and_docs_are_installed(colcon_install, repo_root):
    share = colcon_install / 'fst_ros' / 'share' / 'fst_ros'
    for sub, pattern in (('config', '*.yaml'), ('msg_docs', '*.md'), ('docs', '*.md'),
                         ('bags/tracks', '*.yaml')):
        expected = sorted(p.name for p in (repo_root / sub).glob(pattern))
        assert sorted(p.name for p in (share / sub).glob(pattern)) == expected


def test_ros2_run_finds_and_runs_every_executable(colcon_install, repo_root):
    env = _sourced_env(colcon_install / 'setup.sh')
    env.pop('_ROS_WHEELS_BOOTSTRAP_COMPLETE', None)
    scripts = _console_scripts(repo_root)
    assert scripts, 'setup.py declares no console scripts'
    for exe in scripts:
        path = find_executable('fst_ros', exe, env)
        assert path.parent == colcon_install / 'fst_ros' / 'lib' / 'fst_ros'
        proc = subprocess.run([str(path), '--help'], env=env, capture_output=True, text=True,
                              timeout=120)
        assert proc.returncode == 0, f'{exe} --help failed: {proc.stderr}'
        assert 'usage' in proc.stdout.lower(), proc.stdout


def _console_scripts(repo_root):
    """Names of the console scripts declared in setup.py."""
    code = ('import setuptools, runpy, sys\n'
            'seen = {}\n'
            'setuptools.setup = lambda **kw: seen.update(kw)\n'
            'runpy.run_path("setup.py")\n'
            'print("\\n".join(s.split("=")[0].strip() '
            'for s in seen["entry_points"]["console_scripts"]))\n')
    out = subprocess.run([sys.executable, '-c', code], cwd=repo_root, check=True,
                         capture_output=True, text=True).stdout
    return [line for line in out.splitlines() if line]
