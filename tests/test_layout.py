"""The ament_python layout: colcon builds the package, installs every file the node and the
documents need into share/fst_ros, `ros2 run` finds its executables, and the installed
node runs: fed samples over DDS, it answers and exits 0 on SIGINT.

The whole module is ``serial`` (scripts/run_tests.sh runs it in the second phase): its
installed-node test talks DDS to a live node, and the colcon build (module fixture) is
then made once, in that phase, for every test here.
"""
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from launch_xml import expand, parse
from ros2run import find_executable, package_prefix

pytestmark = pytest.mark.serial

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


#: source directories whose every file the node, the documents or the tools read from share/
SHARED = ('config', 'msg_docs', 'bags', 'launch', 'viz')


def _tree(root):
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob('*'))
            if p.is_file() and '__pycache__' not in p.parts}


def test_every_shared_file_is_installed_unchanged(colcon_install, repo_root):
    """share/fst_ros holds config/, msg_docs/, the bundled bags (each bag directory's .mcap
    and metadata.yaml, the track layouts, bags/README.md), launch/ and viz/ exactly as in
    the source tree: nothing missing, nothing extra, the same bytes."""
    share = colcon_install / 'fst_ros' / 'share' / 'fst_ros'
    for sub in SHARED:
        source, installed = _tree(repo_root / sub), _tree(share / sub)
        assert source, sub
        assert sorted(installed) == sorted(source), sub
        assert installed == source, sub
    bags = [d.name for d in (share / 'bags').iterdir() if (d / 'metadata.yaml').is_file()]
    assert len(bags) >= 4 and all(list((share / 'bags' / b).glob('*_0.mcap')) for b in bags)


def test_the_launch_files_names_are_installed(colcon_install, repo_root):
    """Every $(find-pkg-share fst_ros)/... the launch file names exists in the install."""
    share = colcon_install / 'fst_ros' / 'share' / 'fst_ros'
    launch = share / 'launch' / 'predictor.launch.xml'
    root, args, nodes = parse(launch)
    named = [expand(v, args, lambda pkg: colcon_install / pkg / 'share' / pkg)
             for el in root.iter() for v in el.attrib.values() if 'find-pkg-share' in v]
    assert named and all(Path(p).is_file() and Path(p).is_relative_to(share) for p in named)
    for node in nodes:
        find_executable(node.get('pkg'), node.get('exec'),
                        _sourced_env(colcon_install / 'setup.sh'))


def test_the_installed_node_answers_and_exits_0_on_sigint(colcon_install, small_table_file,
                                                          ros_domain_id, tmp_path):
    """`ros2 run fst_ros predictor` from the colcon install (found as ros2run finds it, in the
    sourced environment): on a small table (invert off: nothing to build at start-up) it
    answers speed and position samples with contact_force, and exits 0 on SIGINT."""
    import rclpy
    from geometry_msgs.msg import PointStamped, TwistStamped, WrenchStamped
    from rclpy.executors import SingleThreadedExecutor
    env = _sourced_env(colcon_install / 'setup.sh')
    env.pop('_ROS_WHEELS_BOOTSTRAP_COMPLETE', None)
    env.update(ROS_DOMAIN_ID=os.environ['ROS_DOMAIN_ID'], PYTHONUNBUFFERED='1',
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    exe = find_executable('fst_ros', 'predictor', env)
    assert exe.is_relative_to(colcon_install)
    node = subprocess.Popen([str(exe), '--ros-args', '-p', f'table_file:={small_table_file}',
                             '-p', 'invert.enabled:=false'], cwd=tmp_path, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    lines = []
    reader = threading.Thread(target=lambda: lines.extend(node.stdout), daemon=True)
    reader.start()
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=ros_domain_id)
    client = rclpy.create_node('layout_test_client', context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(client)
    spin = threading.Thread(target=executor.spin, daemon=True)
    spin.start()
    try:
        forces = []
        client.create_subscription(WrenchStamped, 'contact_force', forces.append, 10)
        ps = client.create_publisher(TwistStamped, 'speed', 10)
        pp = client.create_publisher(PointStamped, 'position', 10)
        end = time.monotonic() + 120
        while time.monotonic() < end and node.poll() is None and not (
                ps.get_subscription_count() and pp.get_subscription_count()
                and client.count_publishers('contact_force')):
            time.sleep(0.1)
        assert node.poll() is None, ''.join(lines)
        time.sleep(0.5)
        t0, n = 1_700_000_000 * 10 ** 9, 20
        for k in range(n):
            stamp = t0 + k * 50_000_000
            s = TwistStamped()
            s.header.stamp.sec, s.header.stamp.nanosec = divmod(stamp, 10 ** 9)
            s.header.frame_id = 'track'
            s.twist.linear.x = 15.0
            ps.publish(s)
            time.sleep(0.005)
            p = PointStamped()
            p.header = s.header
            p.point.x = 100.0 + 15.0 * k * 0.05
            pp.publish(p)
            time.sleep(0.02)
        end = time.monotonic() + 30
        while time.monotonic() < end and len(forces) < n:
            time.sleep(0.05)
        assert len(forces) >= n // 2, ''.join(lines)         # best-effort inputs: most
        assert all(-f.wrench.force.z > 0.9 * 107910 for f in forces)   # z up: compression
        node.send_signal(signal.SIGINT)
        code = node.wait(timeout=30)
        reader.join(timeout=5)
        assert code == 0, ''.join(lines)
        assert 'Traceback' not in ''.join(lines)
    finally:
        if node.poll() is None:
            os.killpg(node.pid, signal.SIGKILL)
            node.wait(timeout=30)
        executor.shutdown()
        spin.join(timeout=5)
        client.destroy_node()
        rclpy.try_shutdown(context=ctx)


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
