"""The predictor node with a train over real DDS: every wheelset's topics, types, frames,
stamps, the recording, and the bad-parameter exit of the installed executable."""
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.ros

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import PointStamped, TwistStamped, WrenchStamped  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from fst_ros.predict.engine import EngineConfig, PredictorEngine  # noqa: E402
from fst_ros.vehicle.train_table import TrainTable  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
TRAIN_FILE = str(REPO / 'config' / 'train_reference.yaml')
T0 = 1_700_000_000 * 10 ** 9
N_WHEELSETS = 4


def _stamp(msg):
    return msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec


def _samples(n=12, v=15.0, x0=100.0, dt=0.05):
    return [(T0 + int(k * dt * 1e9), v, x0 + v * k * dt) for k in range(n)]


def _publish(ros, samples):
    ps = ros.client.create_publisher(TwistStamped, 'speed', 10)
    pp = ros.client.create_publisher(PointStamped, 'position', 10)
    assert ros.wait_for(lambda: ps.get_subscription_count() and pp.get_subscription_count())
    assert ros.wait_for(lambda: all(ros.client.count_publishers(f'wheelset_{j}/{leaf}')
                                    for j in range(1, N_WHEELSETS + 1)
                                    for leaf in ('contact_force', 'rail_displacement')))
    time.sleep(0.3)
    for stamp, v, x in samples:
        s = TwistStamped()
        s.header.stamp.sec, s.header.stamp.nanosec = divmod(stamp, 10 ** 9)
        s.header.frame_id = 'track'
        s.twist.linear.x = v
        ps.publish(s)
        time.sleep(0.004)
        p = PointStamped()
        p.header = s.header
        p.point.x = x
        pp.publish(p)
        time.sleep(0.004)


def test_node_publishes_and_records_every_wheelset(ros, small_train_table_file, tmp_path):
    from fst_ros.bag import BagReader, read_metadata, type_description_hash
    from fst_ros.ros.predictor import PredictorNode
    bag = tmp_path / 'rec'
    node = ros.add(PredictorNode(context=ros.ctx, parameter_overrides=[
        Parameter('train_file', value=TRAIN_FILE),
        Parameter('table_file', value=str(small_train_table_file)),
        Parameter('input_reliability', value='reliable'),
        Parameter('record_bag', value=str(bag))]))
    assert node.get_parameter('train.n_cars').value == 1
    assert not node.has_parameter('vehicle.M1')
    forces = {j: ros.collect(WrenchStamped, f'wheelset_{j}/contact_force')
              for j in range(1, N_WHEELSETS + 1)}
    disps = {j: ros.collect(PointStamped, f'wheelset_{j}/rail_displacement')
             for j in range(1, N_WHEELSETS + 1)}
    force_1 = ros.collect(WrenchStamped, 'contact_force')
    diags = ros.collect(DiagnosticArray, '/diagnostics')
    samples = _samples()
    _publish(ros, samples)
    n = len(samples)
    assert ros.wait_for(lambda: all(len(forces[j]) == n and len(disps[j]) == n
                                    for j in forces) and len(force_1) == n)
    engine = PredictorEngine(TrainTable.load(small_train_table_file), EngineConfig())
    refs = []
    for stamp, v, x in samples:
        engine.on_speed(stamp, 'track', v, stamp)
        refs.append(engine.on_position(stamp, 'track', x, stamp))
    offsets = node.table.model.offsets
    for k, (ref, (stamp, _, x)) in enumerate(zip(refs, samples)):
        assert force_1[k].wrench.force.z == -ref.force          # wheelset 1, as before
        for j in range(1, N_WHEELSETS + 1):
            f, d = forces[j][k], disps[j][k]
            assert _stamp(f) == _stamp(d) == stamp
            assert f.header.frame_id == d.header.frame_id == 'track'
            assert f.wrench.force.z == -ref.wheelsets.forces[j - 1]
            assert d.point.z == -ref.wheelsets.rail_displacements[j - 1] and d.point.z < 0
            assert d.point.x == x + offsets[j - 1]
    assert ros.wait_for(lambda: any(s.name == '/fst_predictor: wheelset 4'
                                    for a in diags for s in a.status), timeout=5)
    node.close()
    reader = BagReader(bag)
    recorded = {t.name: t for t in reader.topics()}
    stated = {t['topic_metadata']['name']: t
              for t in read_metadata(bag)['topics_with_message_count']}
    hashes = reader.type_hashes()
    for j in range(1, N_WHEELSETS + 1):
        for leaf, typ in (('contact_force', 'geometry_msgs/msg/WrenchStamped'),
                          ('rail_displacement', 'geometry_msgs/msg/PointStamped')):
            name = f'/wheelset_{j}/{leaf}'
            assert recorded[name].type == typ and stated[name]['message_count'] == n
            qos = recorded[name].offered_qos_profiles
            assert [(q['reliability'], q['durability'], q['history']) for q in qos] == \
                [('reliable', 'volatile', 'unknown')]
            assert hashes[name] == type_description_hash(typ)
            assert hashes[name].startswith('RIHS01_')


def test_installed_node_refuses_a_single_wheel_table_for_a_train(small_table_file,
                                                                 ros_domain_id):
    args = [str(Path(sys.executable).with_name('predictor')), '--ros-args',
            '-p', f'train_file:={TRAIN_FILE}', '-p', f'table_file:={small_table_file}']
    out = subprocess.run(args, capture_output=True, text=True, timeout=60,
                         env=dict(os.environ, ROS_DOMAIN_ID=str(ros_domain_id)))
    err = [line for line in out.stderr.strip().splitlines() if not line.startswith('[')]
    assert out.returncode == 2 and len(err) == 1
    assert err[0].startswith(f'predictor: table_file {small_table_file}: not a train table')


def test_wheelset_payloads_follow_the_single_wheel_conventions():
    from rclpy.serialization import deserialize_message

    from fst_ros.msgs.payloads import wheelset_payloads
    from fst_ros.predict.engine import Output, Wheelsets
    ws = Wheelsets(('wheelset_1', 'wheelset_2'), np.array([10.0, 7.6]),
                   np.array([1.0e5, 1.1e5]), np.array([2e-3, np.nan]), np.array([9e4, np.nan]),
                   np.array([1.08e5, 1.08e5]), ('A', ''), 'A')
    out = Output(5 * 10 ** 9 + 7, 10.0, 15.0, 1.0e5, 2e-3, 1.0, 0, 'A', 0.0, ws)
    pairs = wheelset_payloads(out, 'track')
    assert len(pairs) == 2
    f = deserialize_message(pairs[1][0], WrenchStamped)
    d = deserialize_message(pairs[1][1], PointStamped)
    assert f.wrench.force.z == -1.1e5 and _stamp(f) == out.stamp
    assert d.point.x == 7.6 and np.isnan(d.point.z) and d.header.frame_id == 'track'
    assert wheelset_payloads(Output(0, 0.0, 0.0, 1.0, 0.0, 0.0, 0, ''), 'track') == []
