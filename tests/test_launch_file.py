"""launch/predictor.launch.xml, checked without the `launch` package: it parses, follows the
launch_ros XML frontend, declares every $(var) it uses and the args the issue asks for,
starts a console script of setup.py, sets only parameters the node has, and names files that
exist in the source tree (tests/test_layout.py checks them in the colcon install)."""
import xml.etree.ElementTree as ET
from pathlib import Path

import yaml

from launch_xml import expand, parse, substitutions
from fst_ros.predict.parameters import node_parameters

REPO = Path(__file__).resolve().parents[1]
LAUNCH = REPO / 'launch' / 'predictor.launch.xml'
#: parameters every rclpy node has
BUILTIN = {'use_sim_time': bool}


def known_parameters():
    """{name: type} of every parameter the node accepts."""
    known = {r.name: type(r.default) for r in node_parameters()}
    return {**BUILTIN, **known}


def _package_name():
    return ET.parse(REPO / 'package.xml').getroot().findtext('name')


def test_it_parses_and_declares_what_it_uses():
    root, args, nodes = parse(LAUNCH)
    assert set(args) == {'params_file', 'namespace', 'use_sim_time', 'record_bag', 'autostart'}
    used = {arg for kind, arg in substitutions(root) if kind == 'var'}
    assert used <= set(args), used - set(args)
    assert used == set(args)                                 # each arg does something
    assert {arg for kind, arg in substitutions(root) if kind == 'find-pkg-share'} == \
        {_package_name()}
    assert len(nodes) == 1


def test_the_node_is_a_console_script_named_fst_predictor():
    from test_layout import _console_scripts
    _, _, (node,) = parse(LAUNCH)
    assert node.get('pkg') == _package_name()
    assert node.get('exec') in _console_scripts(REPO)
    assert node.get('exec') == 'predictor' and node.get('name') == 'fst_predictor'
    assert node.get('namespace') == '$(var namespace)' and node.get('output') == 'screen'


def test_every_parameter_is_known_and_its_default_has_the_right_type():
    _, args, (node,) = parse(LAUNCH)
    known = known_parameters()
    params = [p for p in node.findall('param') if p.get('name')]
    assert {p.get('name') for p in params} == {'use_sim_time', 'record_bag', 'autostart'}
    for p in params:
        name = p.get('name')
        assert name in known, f'{name} is not a parameter of the node'
        value = yaml.safe_load(expand(p.get('value'), args, lambda pkg: REPO) or "''")
        if known[name] is float:
            assert isinstance(value, (int, float)) and not isinstance(value, bool), name
        else:
            assert isinstance(value, known[name]), (name, value)


def test_the_files_it_names_exist_in_the_source_tree():
    """$(find-pkg-share fst_ros)/X is X in the checkout (setup.py installs it: the colcon
    check is tests/test_layout.py); the parameter file is read by the node's name."""
    _, args, (node,) = parse(LAUNCH)
    (from_,) = [p.get('from') for p in node.findall('param') if p.get('from')]
    path = Path(expand(from_, args, lambda pkg: REPO))
    assert path == REPO / 'config' / 'predictor.yaml' and path.is_file()
    keys = set(yaml.safe_load(path.read_text()))
    name = node.get('name')
    assert keys & {name, f'/{name}', f'/**/{name}', '/**'}, keys
    known = known_parameters()
    for key in keys:
        for param in yaml.safe_load(path.read_text())[key]['ros__parameters']:
            assert param.split('.')[0] in {k.split('.')[0] for k in known} | \
                {'track', 'vehicle', 'train'}, param


def test_it_is_documented():
    text = (REPO / 'docs' / 'launch.md').read_text()
    _, args, _ = parse(LAUNCH)
    for arg in args:
        assert f'`{arg}`' in text, arg
    assert 'ros2 launch fst_ros predictor.launch.xml' in text
