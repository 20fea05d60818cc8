"""The package's layering: each layer imports only the layers below it, rclpy only in ros/.

Layers, lowest first (the map in ``fst_ros/__init__.py`` and docs/package_layout.md):
physics (track, vehicle, roughness, invert, design, timedomain, and the top-level helpers)
< msgs < bag < predict, sim < ros < cli. Every ``import`` statement counts, also those inside
functions.
"""
import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / 'fst_ros'
RANK = {'track': 0, 'vehicle': 0, 'roughness': 0, 'timedomain': 0, 'paramset': 0, 'outputs': 0,
        'hermite': 0, 'blas': 0, 'invert': 0, 'design': 0, 'compute': 0, '__init__': 0, 'msgs': 1,
        'bag': 2, 'predict': 3, 'sim': 3, 'ros': 4, 'cli': 5}
#: third-party roots that are ROS 2 client or message code (allowed only in fst_ros/ros/)
ROS_ROOTS = {'rclpy', 'rcl_interfaces', 'rosgraph_msgs', 'geometry_msgs', 'nav_msgs',
             'diagnostic_msgs', 'std_msgs', 'builtin_interfaces', 'rosidl_runtime_py',
             'sensor_msgs'}
MAX_LINES = 600


def _modules():
    return sorted(p for p in PACKAGE.rglob('*.py') if '__pycache__' not in p.parts)


def _layer(path):
    """The layer name of a module file (its sub-package, or its stem at the top level)."""
    rel = path.relative_to(PACKAGE)
    return rel.parts[0] if len(rel.parts) > 1 else rel.stem


def _imports(path, source=None):
    """(line, imported module name) of every import in the file, relative ones resolved."""
    tree = ast.parse(path.read_text() if source is None else source, str(path))
    package = ['fst_ros', *path.relative_to(PACKAGE).parent.parts]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - node.level + 1]
                name = '.'.join(base + ([node.module] if node.module else []))
            else:
                name = node.module
            if name == 'fst_ros':          # from fst_ros import hermite, __version__, ...
                for alias in node.names:
                    yield node.lineno, f'fst_ros.{alias.name}'
            else:
                yield node.lineno, name


def _target_layer(name):
    parts = name.split('.')
    if parts[0] != 'fst_ros':
        return None
    return parts[1] if len(parts) > 1 else '__init__'


def test_every_module_is_in_a_known_layer():
    unknown = {_layer(p) for p in _modules()} - set(RANK)
    assert not unknown, f'modules outside the layer map: {unknown}'


@pytest.mark.parametrize('path', _modules(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_imports_point_down_and_rclpy_only_in_ros(path):
    own = _layer(path)
    bad = []
    for line, name in _imports(path):
        root = name.split('.')[0]
        if root in ROS_ROOTS and own != 'ros':
            bad.append(f'line {line}: {name} (ROS client/message code belongs in fst_ros/ros/)')
        target = _target_layer(name)
        if target is None or target == own or target not in RANK:
            continue
        if RANK[target] > RANK[own] or (RANK[target] == RANK[own] and RANK[own] > 0):
            bad.append(f'line {line}: {name} ({own} must not import {target})')
    assert not bad, f'{path.relative_to(PACKAGE)}: ' + '; '.join(bad)


def test_no_module_is_longer_than_about_600_lines():
    long = {str(p.relative_to(PACKAGE)): n for p in _modules()
            if (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert not long, f'split these modules: {long}'


def test_the_layering_test_can_fail():
    """The import scan sees imports inside functions and relative imports."""
    source = 'def f():\n    import rclpy\n    from ..bag import writer\n'
    found = [name for _, name in _imports(PACKAGE / 'track' / 'probe.py', source)]
    assert found == ['rclpy', 'fst_ros.bag']
