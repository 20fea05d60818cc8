"""The suite itself: any subset of it collects, whatever conftest is imported first.

Test modules are not packages (pytest's default ``prepend`` import mode), so every
``conftest.py`` is imported as the module ``conftest``: ``from conftest import X`` takes
whichever came first on the path (``tests/vehicle/conftest.py`` when that directory is named
first) and a subset of the suite then fails to collect. Shared values live in fixtures or are
computed where they are used.
"""
import os
import re
import subprocess
import sys
from pathlib import Path

TESTS = Path(__file__).resolve().parent
IMPORTS_CONFTEST = re.compile(r'^\s*(from\s+conftest\s+import|import\s+conftest\b)', re.M)


def test_no_test_module_imports_a_conftest():
    offenders = [str(p.relative_to(TESTS)) for p in sorted(TESTS.rglob('*.py'))
                 if IMPORTS_CONFTEST.search(p.read_text())]
    assert offenders == []


def test_every_directory_collects_with_its_conftest_first():
    """Each test directory named before the top level one (reverse order), in one run: the
    subdirectories' conftests are imported first, as in ``pytest tests/vehicle tests/invert``."""
    dirs = sorted((str(d) for d in TESTS.iterdir()
                   if d.is_dir() and any(d.glob('test_*.py'))), reverse=True)
    run = subprocess.run([sys.executable, '-m', 'pytest', '--collect-only', '-q',
                          '-p', 'no:cacheprovider', *dirs], cwd=TESTS.parent,
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    assert re.search(r'^\d+ tests collected', run.stdout, re.M), run.stdout[-500:]


def _run_tests(*args, **env):
    """scripts/run_tests.sh on this venv, without the Noble phase (its own venv) unless asked."""
    return subprocess.run(['bash', str(TESTS.parent / 'scripts' / 'run_tests.sh'), *args,
                           '-p', 'no:cacheprovider', '-q'], cwd=TESTS.parent,
                          env={**os.environ, 'FST_VENV': str(Path(sys.executable).parents[1]),
                               'FST_TEST_WORKERS': '2', 'FST_SKIP_NOBLE': '1', **env},
                          capture_output=True, text=True, timeout=600)


def test_run_tests_runs_a_subset_in_both_phases():
    """docs/testing.md's ``scripts/run_tests.sh tests/vehicle tests/invert`` form, on a subset that
    has tests in the parallel phase and none in the serial one (exit 0), and on one that
    selects nothing in either (pytest's exit 5)."""
    run = _run_tests('tests/test_suite_layout.py', '-k', 'imports_a_conftest')
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    assert re.search(r'^1 passed in', run.stdout, re.M), run.stdout[-1000:]
    assert re.search(r'^run_tests: parallel phase \d+ s \(exit 0\); the serial phase next$',
                     run.stdout, re.M), run.stdout[-1000:]
    # the serial phase's summary closes the output (CI reads the runner's closing line)
    assert re.fullmatch(r'\d+ deselected in [\d.]+s', run.stdout.strip().splitlines()[-1]), \
        run.stdout[-1000:]
    none = _run_tests('tests/test_suite_layout.py', '-k', 'no_such_test')
    assert none.returncode == 5, none.stdout[-1000:]


def test_run_tests_refuses_an_unknown_phase():
    run = _run_tests('tests/test_suite_layout.py', FST_PHASES='serial nightly')
    assert run.returncode == 2
    assert run.stderr.strip() == ("run_tests: FST_PHASES may list parallel, serial and noble "
                                  "(got 'nightly')")


def test_the_noble_smoke_set_is_explicit():
    """The third phase (scripts/run_tests.sh, `make test-noble`) runs the ``noble_smoke`` tests
    in the venv with Ubuntu Noble's numpy, scipy, matplotlib and PyYAML: the node starts and
    answers, the demo, and one physics test of every package directory."""
    run = subprocess.run([sys.executable, '-m', 'pytest', '--collect-only', '-q',
                          '-p', 'no:cacheprovider', '-m', 'noble_smoke'], cwd=TESTS.parent,
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout[-2000:]
    ids = [line for line in run.stdout.splitlines() if '::' in line]
    packages = {d.name for d in TESTS.iterdir() if d.is_dir() and any(d.glob('test_*.py'))}
    dirs = {Path(i.split('::')[0]).parent.name for i in ids}
    assert dirs == packages | {'tests'}, sorted(dirs ^ (packages | {'tests'}))
    assert 'tests/test_demo.py' in {i.split('::')[0] for i in ids}
    assert any(i.startswith('tests/ros/test_predictor_node.py::') for i in ids)
    assert len(ids) <= len(packages) + 3, 'a smoke set: one test per package, and the demo'


def test_live_dds_tests_are_serial_and_no_others():
    """The marker scripts/run_tests.sh relies on: the tests with a ros_domain_id fixture (or
    the ros marker) are serial, and only they."""
    run = subprocess.run([sys.executable, '-m', 'pytest', '--collect-only', '-q',
                          '-p', 'no:cacheprovider', '-m', 'serial', 'tests/ros/test_dds.py',
                          'tests/vehicle/test_cache.py'], cwd=TESTS.parent,
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout[-2000:]
    ids = [line for line in run.stdout.splitlines() if '::' in line]
    assert ids and all(i.startswith('tests/ros/test_dds.py') for i in ids)


def test_load_tolerant_tests_with_a_ros_domain_stay_parallel():
    """``load_tolerant`` (a node that refuses to start: a ROS domain, no DDS timing) keeps a
    test with a ros_domain_id fixture in the parallel phase."""
    def collected(marker):
        run = subprocess.run([sys.executable, '-m', 'pytest', '--collect-only', '-q',
                              '-p', 'no:cacheprovider', '-m', marker,
                              'tests/predict/test_parameters.py'], cwd=TESTS.parent,
                             capture_output=True, text=True, timeout=300)
        assert run.returncode in (0, 5), run.stdout[-2000:]
        return {line.split('[')[0] for line in run.stdout.splitlines() if '::' in line}
    serial, parallel = collected('serial'), collected('not serial')
    refused = 'tests/predict/test_parameters.py::test_unusable_record_bag_is_refused'
    assert refused in parallel and refused not in serial
