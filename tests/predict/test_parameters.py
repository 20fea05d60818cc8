"""Parameters: one validator for the node and the replay, the table_file policy, clear errors."""
import hashlib
import io
import re
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fst_ros.paramset import ParameterError
from fst_ros.cli import replay
from fst_ros.ros import predictor
from fst_ros.predict import parameters
from fst_ros.predict.parameters import validate_parameters

pytestmark = pytest.mark.ros

BAG = 'bags/faulty_run'
REPO = Path(__file__).resolve().parents[2]


def _node(*overrides, domain_id):
    """Run the installed predictor with these -p overrides; (exit code, stderr lines). A node
    that unexpectedly starts is stopped after 60 s (and the test fails on its exit code)."""
    args = [str(Path(sys.executable).with_name('predictor')), '--ros-args']
    for o in overrides:
        args += ['-p', o]
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id))
    try:
        out = subprocess.run(args, capture_output=True, text=True, timeout=60, env=env)
    except subprocess.TimeoutExpired:
        return None, ['still running after 60 s']
    return out.returncode, [line for line in out.stderr.strip().splitlines()
                            if not line.startswith('[')]     # rcl's own log lines

#: (override, message fragment): each must stop node and replay with exit code 2
BAD = [('table_max_speed_kmh:=abc', 'table_max_speed_kmh must be a number in km/h'),
       ('table_max_speed_kmh:=5000', 'table_max_speed_kmh must be in [1, 720] km/h'),
       ('table_harmonics:=2.5', 'table_harmonics must be an integer'),
       ('input_mode:=foo', 'input_mode must be one of separate, odometry'),
       ('input_reliability:=true', 'input_reliability must be a string'),
       ('tabel_file:=x.npz', "unknown parameter 'tabel_file' (did you mean table_file?)"),
       ('track.EI1:=-1.0', 'track.EI1 must be > 0.0 N*m^2'),
       ('vehicle.zeta:=yes', 'vehicle.zeta must be a number'),
       ('track.slab_joints:=glued', "track.slab_joints must be one of ['free', 'continuous']"),
       ('layout_file:=/nonexistent/layout.yaml', 'cannot read the track layout')]


def test_integer_literals_are_accepted_for_doubles_and_values_are_typed():
    values = validate_parameters({'table_max_speed_kmh': 320, 'stale_timeout_s': 1,
                                  'table_harmonics': 8.0, 'track.EI1': 10_000_000})
    assert values['table_max_speed_kmh'] == 320.0 and type(values['table_max_speed_kmh']) is float
    assert type(values['stale_timeout_s']) is float and type(values['table_harmonics']) is int
    assert values['track.EI1'] == 1e7 and values['vehicle.kH'] == 0.0
    assert validate_parameters({'use_sim_time': True,
                                'qos_overrides./speed.subscription.depth': 5})


@pytest.mark.parametrize('name,value,message', [
    ('qos_overrides./speed.depth', 5, "unknown parameter 'qos_overrides./speed.depth'"),
    ('qos_overrides./contact_force.publisher.reliability', 'best_effort', 'unknown parameter'),
    ('qos_overrides./odom.subscription.reliability', 'reliable', 'unknown parameter'),
    ('qos_overrides./speed.subscription.durability', 'volatile', 'unknown parameter'),
    ('qos_overrides./speed.subscription.reliability', 'sometimes', 'must be one of'),
    ('qos_overrides./position.subscription.depth', 0, 'must be an integer in [1, 10000]'),
])
def test_qos_overrides_other_than_the_inputs_are_refused(name, value, message):
    """Issue 24 defect 4: every qos_overrides.* name was accepted and ignored; only the
    input subscriptions' reliability, history and depth are overridable."""
    with pytest.raises(ParameterError, match=re.escape(message)):
        validate_parameters({name: value})
    inputs = {'separate': ('/train1/speed', '/train1/position'), 'odometry': ('/odom',)}
    assert validate_parameters({'qos_overrides./train1/speed.subscription.history': 'keep_all'},
                               input_topics=inputs)


@pytest.mark.parametrize('override,message', BAD)
@pytest.mark.load_tolerant
def test_node_and_replay_refuse_bad_parameters_with_the_same_line(override, message, capsys,
                                                                 tmp_path, ros_domain_id):
    rc_node, node_err = _node(override, domain_id=ros_domain_id)
    rc_replay = replay.main([BAG, '--out', str(tmp_path / 'o'), '-p', override,
                             '--no-progress'])
    replay_err = capsys.readouterr().err.strip().splitlines()
    assert rc_node == rc_replay == 2
    assert len(node_err) == len(replay_err) == 1            # one line, no traceback
    assert message in node_err[0]
    assert node_err[0].removeprefix('predictor: ') == replay_err[0].removeprefix('fst-replay: ')
    assert not (tmp_path / 'o').exists()                     # refused before anything


@pytest.mark.parametrize('kind', ['file', 'non-empty', 'impossible'])
@pytest.mark.load_tolerant
def test_unusable_record_bag_is_refused(kind, tmp_path, capsys, ros_domain_id):
    path = {'file': tmp_path / 'f', 'non-empty': tmp_path / 'd',
            'impossible': tmp_path / 'f' / 'bag'}[kind]
    (tmp_path / 'f').write_text('x')
    (tmp_path / 'd').mkdir()
    (tmp_path / 'd' / 'keep').write_text('y')
    rc, err = _node(f'record_bag:={path}', domain_id=ros_domain_id)
    assert rc == 2
    assert len(err) == 1 and err[0].startswith(f'predictor: record_bag {path}: ')
    assert (tmp_path / 'f').read_text() == 'x' and (tmp_path / 'd' / 'keep').read_text() == 'y'


def test_replay_refuses_record_bag_and_an_existing_output(tmp_path, capsys):
    assert replay.main([BAG, '--out', str(tmp_path / 'o'), '-p', 'record_bag:=x']) == 2
    assert 'fst-replay writes its output bag to --out' in capsys.readouterr().err
    (tmp_path / 'full').mkdir()
    (tmp_path / 'full' / 'x').write_text('keep')
    assert replay.main([BAG, '--out', str(tmp_path / 'full'), '--no-progress']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'exists and is not empty' in err[0]


def test_params_file_is_validated_like_overrides(tmp_path, capsys):
    path = tmp_path / 'p.yaml'
    path.write_text('/**:\n  ros__parameters:\n    use_sim_time: false\n'
                    'fst_predictor:\n  ros__parameters:\n    stale_timeout_s: 2\n'
                    '    track:\n      EI1: 2.0e7\n')
    values = parameters.resolve_parameters(params_file=path)
    assert values['stale_timeout_s'] == 2.0 and values['track.EI1'] == 2e7
    path.write_text('fst_predictor:\n  ros__parameters:\n    stale_timout_s: 2\n')
    with pytest.raises(ParameterError, match="did you mean stale_timeout_s"):
        parameters.resolve_parameters(params_file=path)


# ---------------------------------------------------------------------------------------------
# table_file: used as it is or refused, never overwritten


def _tables(tmp_path, small_table_file):
    good = small_table_file.read_bytes()
    pickled = io.BytesIO()
    np.savez(pickled, header=np.array([{'x': 1}], dtype=object), speeds=np.zeros(1))
    other = tmp_path / 'other.npz'
    from fst_ros.vehicle.table import HarmonicTable
    table = HarmonicTable.load(small_table_file)
    table.vehicle = table.vehicle.replace(M1=6000.0)          # built for another vehicle
    table.save(other)
    return {'missing': None, 'garbage': b'not a table', 'truncated': good[:len(good) // 2],
            'pickled': pickled.getvalue(), 'mismatched': other.read_bytes(),
            'bitflip': good[:len(good) // 2] + bytes([good[len(good) // 2] ^ 1]) +
            good[len(good) // 2 + 1:]}


@pytest.mark.parametrize('kind', ['missing', 'garbage', 'truncated', 'pickled', 'mismatched',
                                  'bitflip'])
@pytest.mark.load_tolerant
def test_unusable_table_file_is_refused_and_left_alone(kind, tmp_path, small_table_file,
                                                       capsys, ros_domain_id):
    data = _tables(tmp_path, small_table_file)[kind]
    path = tmp_path / 'user_table.npz'
    if data is not None:
        path.write_bytes(data)
    before = hashlib.sha256(data).hexdigest() if data is not None else None
    rc_node, node_err = _node(f'table_file:={path}', domain_id=ros_domain_id)
    rc_replay = replay.main([BAG, '--out', str(tmp_path / 'o'), '--table', str(path),
                             '--no-progress'])
    replay_err = capsys.readouterr().err.strip().splitlines()
    assert rc_node == rc_replay == 2
    assert len(node_err) == len(replay_err) == 1
    assert node_err[0].startswith(f'predictor: table_file {path}: ')
    assert 'fst-precompute --out' in node_err[0]
    assert node_err[0].removeprefix('predictor: ') == replay_err[0].removeprefix('fst-replay: ')
    if data is None:
        assert not path.exists()                              # nothing built in its place
    else:
        assert hashlib.sha256(path.read_bytes()).hexdigest() == before   # never overwritten
    if kind == 'mismatched':
        assert 'vehicle' in node_err[0] and 'M1' in node_err[0]


def test_node_accepts_an_integer_literal_for_a_double(ros, tmp_path):
    """docs/bags.md's `-p table_max_speed_kmh:=320` killed the node (InvalidParameterType)."""
    from rclpy.parameter import Parameter
    node = ros.add(predictor.PredictorNode(context=ros.ctx, parameter_overrides=[
        Parameter('table_max_speed_kmh', value=30), Parameter('table_step_kmh', value=5),
        Parameter('table_harmonics', value=4), Parameter('stale_timeout_s', value=1)]))
    assert node.get_parameter('table_max_speed_kmh').value == 30.0
    assert node.get_parameter('stale_timeout_s').type_ == Parameter.Type.DOUBLE
    assert node.table.max_speed == pytest.approx(30 / 3.6) and node.table.S == 4


def test_use_sim_time_cannot_be_switched_at_runtime(ros, small_table_file):
    from rclpy.parameter import Parameter
    node = ros.add(predictor.PredictorNode(context=ros.ctx, parameter_overrides=[
        Parameter('table_file', value=str(small_table_file))]))
    result = node.set_parameters([Parameter('use_sim_time', value=True)])[0]
    assert not result.successful and 'fixed at start-up' in result.reason
    assert node.get_parameter('use_sim_time').value is False
    assert not node.get_clock().ros_time_is_active


def test_replay_namespace_option_selects_the_namespaced_section(tmp_path, capsys):
    """fst-replay --namespace /train1 reads /train1/fst_predictor (issue 24, defect 3)."""
    path = tmp_path / 'p.yaml'
    path.write_text('/**/fst_predictor:\n  ros__parameters:\n    stale_timeout_s: 2\n'
                    '/train1/fst_predictor:\n  ros__parameters:\n    stale_timeout_s: 3\n')
    assert parameters.resolve_parameters(params_file=path)['stale_timeout_s'] == 2.0
    assert parameters.resolve_parameters(params_file=path,
                                         namespace='/train1')['stale_timeout_s'] == 3.0
    assert parameters.read_params_file(REPO / 'config' / 'predictor.yaml', '/train1') == \
        parameters.node_defaults()         # the shipped defaults apply in any namespace
    assert replay.main([BAG, '--out', str(tmp_path / 'o'), '--params-file', str(path),
                        '--namespace', 'train1', '--no-progress']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'namespace' in err[0]
