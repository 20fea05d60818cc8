"""Parameter files under a namespace: the node (rcl) and fst-replay take the same values from
the same file (issue 24, defect 3)."""
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros

from rclpy.node import Node  # noqa: E402
from rclpy.parameter import parameter_value_to_python  # noqa: E402

from fst_ros.predict.parameters import (key_matches, node_fqn, read_params_file,  # noqa: E402
                                        resolve_parameters)

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / 'config' / 'predictor.yaml'

#: node name keys, each with its own parameter k<i> and a shared one (last wins)
KEYS = ['/**', 'fst_predictor', '/fst_predictor', '/**/fst_predictor', '/train1/fst_predictor',
        '/*/fst_predictor', 'train1/fst_predictor', '/other/fst_predictor', '/a/*/fst_predictor',
        '/**/b/fst_predictor', '/a/**', '/*', '/*/*', '**/fst_predictor', '/train1/**']


def _rcl_overrides(ros, namespace, *files):
    """What rcl gives the node fst_predictor started with -r __ns:=namespace and the files."""
    args = ['--ros-args', '-r', f'__ns:={namespace}']
    for f in files:
        args += ['--params-file', str(f)]
    node = Node('fst_predictor', context=ros.ctx, cli_args=args)
    try:
        assert node.get_fully_qualified_name() == node_fqn(namespace)
        return {name: p.value for name, p in node._parameter_overrides.items()}
    finally:
        node.destroy_node()


@pytest.mark.parametrize('namespace', ['/', '/train1', '/a/b'])
def test_the_replay_reader_matches_node_names_as_rcl_does(ros, tmp_path, namespace):
    path = tmp_path / 'keys.yaml'
    path.write_text(''.join(f'"{k}":\n  ros__parameters:\n    k{i}: {i}\n    last: "{k}"\n'
                            for i, k in enumerate(KEYS))
                    + '/train1:\n  fst_predictor:\n    ros__parameters:\n      nested: 1\n')
    assert read_params_file(path, namespace) == _rcl_overrides(ros, namespace, path)


def test_precedence_is_file_order_as_in_rcl(ros, tmp_path):
    path = tmp_path / 'order.yaml'
    path.write_text('/train1/fst_predictor:\n  ros__parameters:\n    x: 1\n'
                    '/**:\n  ros__parameters:\n    x: 2\n')
    assert read_params_file(path, '/train1') == _rcl_overrides(ros, '/train1', path) == {'x': 2}


def test_bad_keys_and_namespaces_are_one_line_errors(tmp_path):
    from fst_ros.paramset import ParameterError
    for text in ('fst_*:\n  ros__parameters:\n    x: 1\n',
                 '/train1:\n  /fst_predictor:\n    ros__parameters:\n      x: 1\n'):
        (tmp_path / 'bad.yaml').write_text(text)
        with pytest.raises(ParameterError, match='bad.yaml'):
            read_params_file(tmp_path / 'bad.yaml')
    for ns in ('train1', '/train1/', '/1x'):
        with pytest.raises(ParameterError, match='namespace'):
            node_fqn(ns)
    assert key_matches('/**/fst_predictor', '/fst_predictor')


def test_namespaced_node_and_replay_take_the_files_values(ros, tmp_path, small_table_file):
    """The node started with -r __ns:=/train1 --params-file config/predictor.yaml --params-file
    extra.yaml reports the values of the sections that apply to /train1/fst_predictor (over
    its parameter service), and fst-replay --namespace /train1 reads the same set."""
    from rcl_interfaces.srv import GetParameters

    from fst_ros.ros.predictor import PredictorNode
    extra = tmp_path / 'extra.yaml'
    extra.write_text(f'/**/fst_predictor:\n  ros__parameters:\n    stale_timeout_s: 0.7\n'
                     f'    table_file: {small_table_file}\n    max_position_jump_m: 7.0\n'
                     f'/train1/fst_predictor:\n  ros__parameters:\n    stale_timeout_s: 0.9\n'
                     f'    reorder_timeout_s: 0.3\n'
                     f'/other/fst_predictor:\n  ros__parameters:\n    diagnostics_period_s: 5.0\n')
    args = ['--ros-args', '-r', '__ns:=/train1', '--params-file', str(CONFIG),
            '--params-file', str(extra)]
    ros.add(PredictorNode(context=ros.ctx, cli_args=args))
    names = ['stale_timeout_s', 'max_position_jump_m', 'reorder_timeout_s',
             'diagnostics_period_s', 'table_file', 'track_frame']
    cli = ros.client.create_client(GetParameters, '/train1/fst_predictor/get_parameters')
    assert cli.wait_for_service(timeout_sec=10.0)
    future = cli.call_async(GetParameters.Request(names=names))
    assert ros.wait_for(future.done)
    live = {n: parameter_value_to_python(v) for n, v in zip(names, future.result().values)}
    assert live == dict(stale_timeout_s=0.9, max_position_jump_m=7.0, reorder_timeout_s=0.3,
                        diagnostics_period_s=1.0, table_file=str(small_table_file),
                        track_frame='track')
    requested = {**read_params_file(CONFIG, '/train1'), **read_params_file(extra, '/train1')}
    assert requested == {**_rcl_overrides(ros, '/train1', CONFIG, extra)}
    # fst-replay --params-file extra.yaml --namespace /train1 (its defaults are CONFIG's)
    offline = resolve_parameters(params_file=extra, namespace='/train1')
    assert {n: offline[n] for n in names} == live
    # without the namespace the replay would read another set (the /other and /train1
    # sections do not apply to the root node)
    root = resolve_parameters(params_file=extra)
    assert root['stale_timeout_s'] == 0.7 and root['reorder_timeout_s'] == 0.2
