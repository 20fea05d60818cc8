"""Shared fixtures: an isolated ROS_DOMAIN_ID and rclpy context per test, reference parameters,
a small table, the repository root.

The session is hermetic: before anything is imported or run, every place where fst_ros, ROS 2
or matplotlib would write under the user's home (the table cache, ``~/.ros`` logs, the
matplotlib cache) is pointed into one temporary directory, inherited by every subprocess,
and removed at the end.
"""
import os
import shutil
import socket
import tempfile
import threading
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

#: environment variable -> sub-directory of the session's scratch directory
HERMETIC_DIRS = {'FST_ROS_CACHE': 'cache/fst_ros/tables', 'ROS_HOME': 'ros',
                 'ROS_LOG_DIR': 'ros/log', 'MPLCONFIGDIR': 'matplotlib',
                 'XDG_CACHE_HOME': 'cache', 'DASK_TEMPORARY_DIRECTORY': 'dask',
                 'DASK_CONFIG': 'dask-config'}
#: a pytest-xdist worker shares the scratch directory (and so the table cache: what one worker
#: builds the other reads) of the controller that started it, which owns and removes it; so
#: do both phases of scripts/run_tests.sh (FST_ROS_TEST_SCRATCH_SHARED=1: the script owns it)
_INHERITED = os.environ.get('FST_ROS_TEST_SCRATCH') \
    if os.environ.get('PYTEST_XDIST_WORKER') or os.environ.get('FST_ROS_TEST_SCRATCH_SHARED') \
    == '1' else None
SCRATCH = Path(_INHERITED or tempfile.mkdtemp(prefix='fst_ros_tests_'))
os.environ['FST_ROS_TEST_SCRATCH'] = str(SCRATCH)
for _var, _sub in HERMETIC_DIRS.items():
    (SCRATCH / _sub).mkdir(parents=True, exist_ok=True)
    os.environ[_var] = str(SCRATCH / _sub)


def pytest_unconfigure(config):
    """Remove the session's scratch directory (cache, logs), in the process that made it."""
    if _INHERITED is None:
        shutil.rmtree(SCRATCH, ignore_errors=True)


def pytest_terminal_summary(terminalreporter):
    """A phase of scripts/run_tests.sh names itself (``FST_ROS_PHASE_SUMMARY``) on the line just
    above pytest's closing summary, which stays the last line of the output."""
    line = os.environ.get('FST_ROS_PHASE_SUMMARY')
    if line:
        terminalreporter.write_line(line)


#: fixtures of tests that talk DDS to live nodes, whose timing another test's load could change
LIVE_DDS_FIXTURES = ('ros_domain_id', 'ros_domain_id_factory')


#: the longest test files first (seconds in one serial run of the suite on 2 loaded cores: only
#: the order matters), so that the parallel phase does not end on one long file
LONGEST_FILES = {
    'tests/test_documented_commands.py': 232,
    'tests/timedomain/test_fe_vs_frequency_domain.py': 226,
    'tests/timedomain/test_fe_roughness_vs_frequency_domain.py': 196,
    'tests/predict/test_replay.py': 175,
    'tests/cli/test_roughness_speed_profile.py': 173,
    'tests/timedomain/test_fe_train_vs_frequency_domain.py': 115,
    'tests/timedomain/test_fe_dynamic.py': 106,
    'tests/timedomain/test_fe_train_braking.py': 95,
    'tests/timedomain/test_fe_roughness_braking.py': 84,
    'tests/compute/test_compute_cli.py': 59,
    'tests/cli/test_invert_cli.py': 57,
    'tests/timedomain/test_fe_train.py': 57,
    'tests/timedomain/test_fe_convergence.py': 41,
    'tests/cli/test_roughness_cli.py': 40,
    'tests/roughness/test_roughness_table_online.py': 37,
    'tests/test_demo.py': 34,
}
#: fixture scopes whose value a worker builds once for the tests that share it
SHARED_SCOPES = ('class', 'module', 'package')


def _shares_a_fixture(item):
    """True when the test uses a class-, module- or package-scoped fixture (pytest's record of
    the test's fixtures, ``item._fixtureinfo``: no public API lists their scopes)."""
    defs = getattr(item, '_fixtureinfo', None)
    if defs is None:
        return False
    return any(d[-1].scope in SHARED_SCOPES for d in defs.name2fixturedefs.values() if d)


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    """Order and group the tests for scripts/run_tests.sh (``make test``).

    - ``serial``: every test that talks DDS to live nodes (a ``ros_domain_id`` fixture or the
      ``ros`` marker); the others run on every core (pytest-xdist), these afterwards, one at a
      time, on a machine no other test loads.  A ``load_tolerant`` test (a node that refuses to start: it
      needs a ROS domain, not DDS timing) stays in the parallel phase.
    - ``xdist_group``: the tests of a file that share a class-, module- or package-scoped
      fixture (an FE run, a table) go to one worker, which builds it once
      (``--dist loadgroup``); every other test is scheduled on its own.
    - The files of :data:`LONGEST_FILES` come first, longest first; each file's tests stay
      together and in their order.
    """
    first = {}
    for i, item in enumerate(items):
        path = item.nodeid.split('::')[0]
        first.setdefault(path, i)
        if item.get_closest_marker('load_tolerant'):
            pass                  # a ROS domain, but nothing whose timing load changes
        elif item.get_closest_marker('ros') or set(LIVE_DDS_FIXTURES) & set(item.fixturenames):
            item.add_marker(pytest.mark.serial)
        if _shares_a_fixture(item):
            item.add_marker(pytest.mark.xdist_group(path))

    def order(item):
        path = item.nodeid.split('::')[0]
        return (-LONGEST_FILES.get(path, 0.0), first[path])
    items.sort(key=order)


def _reserve_domain_id():
    """Reserve a free ROS domain id in 1..100 by binding TCP 32768+id (domain_coordinator scheme).

    Returns (domain_id, socket); the id stays reserved while the socket is open.
    """
    start = os.getpid() % 100
    for k in range(100):
        domain_id = 1 + (start + k) % 100
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        try:
            sock.bind(('127.0.0.1', 32768 + domain_id))
        except OSError:
            sock.close()
            continue
        return domain_id, sock
    raise RuntimeError('no free ROS domain id in 1..100')


@pytest.fixture(scope='session')
def track():
    """The reference track parameters (config/track_reference.yaml)."""
    from fst_ros.track.params import TrackParams
    return TrackParams.reference()


@pytest.fixture(scope='session')
def vehicle():
    """The reference half vehicle (config/vehicle_reference.yaml)."""
    from fst_ros.vehicle.params import VehicleParams
    return VehicleParams.reference()


@pytest.fixture
def repo_root():
    """Path of the repository checkout."""
    return REPO


@pytest.fixture
def ros_domain_id(monkeypatch):
    """An isolated ROS_DOMAIN_ID (set in os.environ for subprocesses), discovery on localhost."""
    domain_id, sock = _reserve_domain_id()
    monkeypatch.setenv('ROS_DOMAIN_ID', str(domain_id))
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    try:
        yield domain_id
    finally:
        sock.close()


@pytest.fixture
def ros_domain_id_factory(monkeypatch):
    """Reserve further isolated domain ids (for isolation checks); returns a callable."""
    held = []

    def make():
        domain_id, sock = _reserve_domain_id()
        held.append(sock)
        return domain_id

    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    yield make
    for sock in held:
        sock.close()


@pytest.fixture(scope='session')
def small_table_file(tmp_path_factory, track, vehicle):
    """A 0-90 km/h (5 km/h steps), S = 8 table for the reference parameters, on disk."""
    from fst_ros.vehicle.table import build_table, speed_grid
    table = build_table(track, vehicle,
                        speed_grid(90 / 3.6, 5 / 3.6), S=8, workers=2)
    return table.save(tmp_path_factory.mktemp('table') / 'small.npz')



@pytest.fixture(scope='session')
def train():
    """The reference train: one metro car, 4 wheelsets (config/train_reference.yaml)."""
    from fst_ros.vehicle.params import TrainParams
    return TrainParams.reference()


@pytest.fixture(scope='session')
def small_train_table_file(tmp_path_factory, track, train):
    """A 0-90 km/h (5 km/h steps), S = 8 train table of the reference train, on disk."""
    from fst_ros.vehicle.table import speed_grid
    from fst_ros.vehicle.train_table import build_train_table
    table = build_train_table(track, train, speed_grid(90 / 3.6, 5 / 3.6), S=8, workers=2)
    return table.save(tmp_path_factory.mktemp('train_table') / 'small_train.npz')


class RosHarness:
    """An isolated rclpy context, a client node and an executor spinning in a thread."""

    def __init__(self, domain_id):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        self.rclpy = rclpy
        self.ctx = rclpy.context.Context()
        rclpy.init(context=self.ctx, domain_id=domain_id)
        self.client = rclpy.create_node('test_client', context=self.ctx)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.client)
        self.nodes = [self.client]
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def add(self, node):
        """Spin another node (created with context=self.ctx)."""
        self.executor.add_node(node)
        self.nodes.append(node)
        return node

    def collect(self, msg_type, topic, qos=10):
        """Subscribe the client; returns the list receiving the messages."""
        got = []
        self.client.create_subscription(msg_type, topic, got.append, qos)
        return got

    def wait_for(self, predicate, timeout=10.0):
        """Poll predicate() until true or timeout (s); returns its last value."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if predicate():
                return True
            time.sleep(0.01)
        return predicate()

    def close(self):
        """Stop spinning, destroy nodes, shut the context down (teardown order of rclpy#968)."""
        self.executor.shutdown()
        self.thread.join(timeout=5)
        for node in self.nodes:
            node.destroy_node()
        self.rclpy.try_shutdown(context=self.ctx)


@pytest.fixture
def ros(ros_domain_id):
    """A running :class:`RosHarness` in an isolated domain."""
    harness = RosHarness(ros_domain_id)
    yield harness
    harness.close()


#: a small roughness table (fast to build; the tests compare the online method with the
#: offline response of the same table): 6 speeds 20-70 km/h, lambda >= 0.5 m, f <= 40 Hz,
#: 16 reduced wavenumbers per harmonic (the accuracy of the table is not what is tested)
SMALL_ROUGHNESS = dict(speeds_kmh=(20, 30, 40, 50, 60, 70), lambda_min=0.5, f_max=40.0,
                       n_mu=16)


@pytest.fixture(scope='session')
def small_train_roughness_table(track, train):
    """The small roughness table of the reference car (4 wheelsets), built once (~28 s)."""
    import numpy as np
    from fst_ros.roughness.table import build_roughness_table
    from fst_ros.vehicle.train import VehicleModel
    k = SMALL_ROUGHNESS
    return build_roughness_table(track, VehicleModel.from_params(train).offsets,
                                 speeds=np.array(k['speeds_kmh']) / 3.6, n_mu=k['n_mu'],
                                 lambda_min=k['lambda_min'], f_max=k['f_max'], workers=2)


@pytest.fixture(scope='session')
def small_roughness_table_file(tmp_path_factory, small_train_roughness_table):
    """The small roughness table of the half vehicle (one wheelset), on disk: the car's at
    offset difference 0 (the receptance of a load on itself; what a one-wheelset build
    computes, within the quadrature tolerance), so it costs nothing more."""
    import numpy as np
    from fst_ros.roughness.table import RoughnessTable
    car = small_train_roughness_table
    i0 = int(np.flatnonzero(np.abs(car.differences) < 1e-9)[0])
    meta = dict(car.meta, table_key=f'{car.meta["table_key"]}-d0',
                derived='the car table at offset difference 0')
    half = RoughnessTable(track=car.track, offsets=np.zeros(1), speeds=car.speeds,
                          n_mu=car.n_mu, band=car.band, lambda_min=car.lambda_min,
                          f_max=car.f_max, rows=[r[i0:i0 + 1] for r in car.rows],
                          pm=car.pm[i0:i0 + 1], meta=meta)
    return half.save(tmp_path_factory.mktemp('rough') / 'rough_half.npz')


@pytest.fixture(scope='session')
def small_train_roughness_table_file(tmp_path_factory, small_train_roughness_table):
    """The small roughness table of the reference car, on disk."""
    return small_train_roughness_table.save(tmp_path_factory.mktemp('rough') / 'rough_car.npz')


@pytest.fixture(scope='session')
def rough_layout():
    """:func:`write_rough_layout`: a layout with one rough section, in a given directory."""
    return write_rough_layout


def write_rough_layout(directory, *, start=0.0, end=400.0, joint=3.0, x0=100.0, csv=None):
    """A layout with one floating-slab section 'R' whose rail has a 60 m FRA class 5 profile
    (0.5-4 m, seed 1) from chainage x0; returns (layout path, the profile as read back)."""
    from dataclasses import replace
    from fst_ros.roughness.profile import read_profile_csv
    from fst_ros.roughness.spectra import generate_profile, spectrum
    directory = Path(directory)
    prof = generate_profile(spectrum('fra-5'), 60.0, 0.05, lambda_min=0.5, lambda_max=4.0,
                            seed=1)
    path = directory / 'rail_R.csv'
    if csv is None:
        replace(prof, x0=x0, components=None).to_csv(path)
    else:
        path.write_text(csv)
    layout = directory / 'layout.yaml'
    layout.write_text(f'sections:\n  - {{name: R, start_m: {start}, end_m: {end}, joint_m: '
                      f'{joint}, roughness_file: rail_R.csv}}\n')
    return layout, (read_profile_csv(path) if csv is None else None)


@pytest.fixture
def restore_environment():
    """Undo whatever the test wrote into os.environ: a Dask LocalCluster's nannies write their
    workers' variables (OMP_NUM_THREADS=1, ...) into this process's environment, which later
    tests' subprocesses would inherit (fst_ros.compute.backends.DaskBackend restores its own;
    the tests that start clusters directly use this)."""
    saved = dict(os.environ)
    yield
    for key in set(os.environ) - set(saved):
        del os.environ[key]
    os.environ.update(saved)
