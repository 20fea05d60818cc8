"""package.xml declares what the code imports: every third-party top-level import under fst_ros/
is an <exec_depend> (by its rosdep key) or a stated exception, and every import of tests/ is an
exec or test dependency or a stated exception.

``rosdep install --from-paths src`` installs exactly what package.xml names, so an import that
is not declared there fails on a ROS machine (``ros2 run fst_ros predictor`` cannot import)
while the project's venv, which installs requirements/lock.txt, hides it. The imports are read
with ``ast`` (no module is imported); ``pkg/msg/Type`` string constants count as imports of
``pkg`` (fst_ros.ros.messages imports message classes by name). The exceptions (packages with no
rosdep key) must be stated in package.xml and docs/dependencies.md with the versions pinned in
requirements/top.txt, so that a rosdep user is told what to pip-install.
"""
from __future__ import annotations

import ast
import functools
import re
import sys
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

#: top-level import name -> rosdep key (ros/rosdistro rosdep/python.yaml), where they differ.
#: A name not listed here is taken to be its own key: the ROS packages (rclpy, std_msgs,
#: ament_index_python, ...) are imported by their package name.
IMPORT_KEYS = {
    'numpy': 'python3-numpy',
    'scipy': 'python3-scipy',
    'yaml': 'python3-yaml',
    'matplotlib': 'python3-matplotlib',
    'tqdm': 'python3-tqdm',
    'pytest': 'python3-pytest',
}

#: imports with no rosdep key: import name -> (pip distribution, why / what a rosdep user does).
#: The distribution must be pinned in requirements/top.txt (or requirements/top-dask.txt for the
#: extra) and named with that pin in package.xml's comments and in docs/dependencies.md.
NO_ROSDEP_KEY = {
    'mcap': ('mcap', 'no rosdep key: pip install (docs/dependencies.md)'),
    'threadpoolctl': ('threadpoolctl', 'no rosdep key: pip install (docs/dependencies.md)'),
    'zstandard': ('zstandard', 'a dependency of mcap, installed with it; imported only to '
                               'recognise its error type (fst_ros.bag.mcapfile)'),
    'distributed': ('distributed', 'the optional extra fst_ros[dask] (fst_ros.compute only)'),
    'dask': ('dask', 'the optional extra fst_ros[dask] (fst_ros.compute only)'),
}
#: the same for the imports of tests/ only (independent bag readers the tests check against)
TEST_NO_ROSDEP_KEY = {
    'rosbags': ('rosbags', 'no rosdep key: pip install to run the tests'),
    'mcap_ros2': ('mcap-ros2-support', 'no rosdep key: pip install to run the tests'),
}
#: exceptions that are no direct dependency (the extra, or installed with mcap): pinned in the
#: locks (requirements/lock.txt, lock-dask.txt), named without a version
EXTRA_ONLY = {'distributed', 'dask', 'zstandard'}

#: declared exec dependencies that no module imports by name, and why they are needed
DECLARED_WITHOUT_IMPORT = {
    'std_msgs': 'std_msgs/Header inside every stamped message; fst_ros.bag.msgdefs reads '
                'share/std_msgs/msg/Header.msg for the bag schemas',
    'lifecycle_msgs': 'the lifecycle node (fst_ros.ros.predictor, rclpy.lifecycle) serves '
                      'lifecycle_msgs/srv/ChangeState, GetState, ... and publishes '
                      'lifecycle_msgs/msg/TransitionEvent; rclpy imports them for it',
}

MSG_TYPE = re.compile(r'^([a-z][a-z0-9_]*)/(?:msg|srv|action)/[A-Z][A-Za-z0-9]*$')


def _package_xml():
    return ET.parse(REPO / 'package.xml').getroot()


def _declared(*tags):
    root = _package_xml()
    return {e.text.strip() for tag in tags for e in root.findall(tag)}


@functools.lru_cache(maxsize=None)
def _parsed(path):
    """The module's ``ast`` (each file parsed once per session)."""
    return ast.parse(path.read_text(), str(path))


@functools.lru_cache(maxsize=None)
def _top_level_imports(root, local=frozenset(), msg_types=True):
    """{top-level name: sorted files} of the absolute imports (and, with ``msg_types``, the
    ``pkg/msg/Type`` names) under root; ``local``: root's own modules imported as top-level."""
    found = {}
    for path in sorted(root.rglob('*.py')):
        for node in ast.walk(_parsed(path)):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names = [node.module]
            elif msg_types and isinstance(node, ast.Constant) \
                    and isinstance(node.value, str) and MSG_TYPE.match(node.value):
                names = [MSG_TYPE.match(node.value).group(1)]
            else:
                continue
            for name in names:
                top = name.split('.')[0]
                if top in sys.stdlib_module_names or top in local or top == 'fst_ros':
                    continue
                found.setdefault(top, set()).add(str(path.relative_to(REPO)))
    return {k: sorted(v) for k, v in found.items()}


def _problems(imports, declared, exceptions):
    out = []
    for name, files in sorted(imports.items()):
        if name in exceptions:
            continue
        key = IMPORT_KEYS.get(name, name)
        if key not in declared:
            out.append(f'{name} (imported by {", ".join(files[:3])}): declare <{key}> in '
                       f'package.xml, or map the import to its rosdep key in IMPORT_KEYS, or '
                       f'state why it has none in NO_ROSDEP_KEY')
    return out


def _pins(*files):
    pins = {}
    for name in files:
        for line in (REPO / 'requirements' / name).read_text().splitlines():
            m = re.match(r'^([A-Za-z0-9_.\-]+)==(\S+)', line)
            if m:
                pins[m.group(1).lower()] = m.group(2)
    return pins


def test_every_runtime_import_is_an_exec_depend_or_a_stated_exception():
    imports = _top_level_imports(REPO / 'fst_ros')
    assert 'numpy' in imports and 'rclpy' in imports, 'the import walk found nothing'
    problems = _problems(imports, _declared('exec_depend', 'depend'), NO_ROSDEP_KEY)
    assert not problems, '\n'.join(problems)


def test_every_test_import_is_an_exec_or_test_depend_or_a_stated_exception():
    tests = REPO / 'tests'
    # (the tests' msg type strings include made-up types for bad input: imports only)
    imports = _top_level_imports(tests, local=frozenset(p.stem for p in tests.rglob('*.py')),
                                 msg_types=False)
    assert 'pytest' in imports, 'the import walk found nothing'
    problems = _problems(imports, _declared('exec_depend', 'depend', 'test_depend'),
                         {**NO_ROSDEP_KEY, **TEST_NO_ROSDEP_KEY})
    assert not problems, '\n'.join(problems)


def test_the_pytest_plugins_the_configuration_needs_are_test_depends():
    """pyproject.toml sets pytest-timeout's ``timeout``: a run without the plugin warns and
    loses the per-test limit."""
    options = tomllib.loads((REPO / 'pyproject.toml').read_text())['tool']['pytest'][
        'ini_options']
    assert 'timeout' in options
    assert 'python3-pytest-timeout' in _declared('test_depend')


def test_every_declared_exec_depend_is_imported_or_explained():
    used = {IMPORT_KEYS.get(n, n) for n in _top_level_imports(REPO / 'fst_ros')}
    unused = _declared('exec_depend', 'depend') - used - set(DECLARED_WITHOUT_IMPORT)
    assert not unused, f'declared but never imported (remove, or explain): {sorted(unused)}'


@pytest.mark.parametrize('name', sorted({**NO_ROSDEP_KEY, **TEST_NO_ROSDEP_KEY}))
def test_each_exception_is_pinned_and_stated_for_rosdep_users(name):
    """package.xml (a comment by the dependencies) and docs/dependencies.md name each package
    that has no rosdep key, with the version requirements/ pins."""
    dist, _ = {**NO_ROSDEP_KEY, **TEST_NO_ROSDEP_KEY}[name]
    lock = _pins('lock.txt', 'lock-dask.txt') if name in EXTRA_ONLY else _pins('top.txt')
    assert dist.lower() in lock, f'{dist} is not pinned in requirements/'
    pin = f'{dist}=={lock[dist.lower()]}'
    comments = ' '.join(re.findall(r'<!--(.*?)-->', (REPO / 'package.xml').read_text(), re.S))
    docs = (REPO / 'docs' / 'dependencies.md').read_text()
    if name not in EXTRA_ONLY:
        assert pin in comments, f'package.xml must say: pip install {pin}'
        assert pin in docs, f'docs/dependencies.md must say: pip install {pin}'
    else:
        assert dist in comments and dist in docs


#: numpy names that numpy 2 added (absent from Ubuntu Noble's numpy 1.26.4, which a sourced
#: /opt/ros/jazzy runs with): dir(numpy) of 2.4.6 minus that of 1.26.4, public names only
NUMPY2_ONLY = {'acos', 'acosh', 'asin', 'asinh', 'astype', 'atan', 'atan2', 'atanh',
               'bitwise_count', 'bitwise_invert', 'bitwise_left_shift', 'bitwise_right_shift',
               'bool', 'concat', 'cumulative_prod', 'cumulative_sum', 'isdtype', 'long',
               'matrix_transpose', 'matvec', 'permute_dims', 'pow', 'strings', 'trapezoid',
               'ulong', 'unique_all', 'unique_counts', 'unique_inverse', 'unique_values',
               'unstack', 'vecdot', 'vecmat'}
NUMPY2_ONLY_LINALG = {'cross', 'diagonal', 'matmul', 'matrix_norm', 'matrix_transpose', 'outer',
                      'svdvals', 'tensordot', 'trace', 'vecdot', 'vector_norm'}


def _numpy2_only_uses(tree):
    """(line, name) of every use of a numpy-2-only name in a module's ``ast`` (``np.X``,
    ``numpy.X``, ``np.linalg.X``, ``from numpy import X``)."""
    aliases, linalg = {'numpy'}, set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name == 'numpy':
                    aliases.add(a.asname or 'numpy')
                elif a.name == 'numpy.linalg' and a.asname:
                    linalg.add(a.asname)
        elif isinstance(node, ast.ImportFrom) and node.module in ('numpy', 'numpy.linalg'):
            names = NUMPY2_ONLY if node.module == 'numpy' else NUMPY2_ONLY_LINALG
            for a in node.names:
                if a.name == 'linalg':
                    linalg.add(a.asname or 'linalg')
                if a.name in names:
                    yield node.lineno, f'{node.module}.{a.name}'
    for node in ast.walk(tree):
        if not isinstance(node, ast.Attribute):
            continue
        base = node.value
        if isinstance(base, ast.Name) and base.id in aliases and node.attr in NUMPY2_ONLY:
            yield node.lineno, f'numpy.{node.attr}'
        elif node.attr in NUMPY2_ONLY_LINALG and (
                (isinstance(base, ast.Name) and base.id in linalg)
                or (isinstance(base, ast.Attribute) and base.attr == 'linalg'
                    and isinstance(base.value, ast.Name) and base.value.id in aliases)):
            yield node.lineno, f'numpy.linalg.{node.attr}'


def test_no_numpy2_only_names():
    """numpy 1.26 (Noble) must run the package and the tests: no name that numpy 2 added
    (``np.trapezoid`` -> ``scipy.integrate.trapezoid``). `make test-noble` runs a smoke set
    there; this catches the names in code that set does not reach."""
    uses = [f'{path.relative_to(REPO)}:{line}: {name}'
            for root in ('fst_ros', 'tests', 'benchmarks', 'scripts')
            for path in sorted((REPO / root).rglob('*.py'))
            for line, name in _numpy2_only_uses(_parsed(path))]
    assert not uses, 'numpy-2-only names (absent from numpy 1.26.4):\n' + '\n'.join(uses)


def test_the_numpy2_guard_sees_the_spellings():
    source = ('import numpy as np\nimport numpy.linalg as la\nfrom numpy import concat\n'
              'np.trapezoid(y, x); np.linalg.vector_norm(v); la.matrix_norm(m); np.trapz(y)\n')
    found = sorted(name for _, name in _numpy2_only_uses(ast.parse(source)))
    assert found == ['numpy.concat', 'numpy.linalg.matrix_norm', 'numpy.linalg.vector_norm',
                     'numpy.trapezoid']
