"""The predictor node's invert topics over real DDS: invert/slab_forces (JointState) and
invert/total_force (WrenchStamped) bit for bit the engine's, recorded in the bag with their
type hashes, the /diagnostics status; disabled; a bad invert.table_file (exit code 2)."""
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
from sensor_msgs.msg import JointState  # noqa: E402

from fst_ros.predict.engine import EngineConfig, PredictorEngine  # noqa: E402
from fst_ros.predict.invert import load_invert  # noqa: E402
from fst_ros.vehicle.table import HarmonicTable  # noqa: E402

T0 = 1_700_000_000 * 10 ** 9
SLABS, TOTAL = 'invert/slab_forces', 'invert/total_force'
RELATIVE = 'invert/slab_forces_relative'


def _stamp(msg):
    return msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec


def _samples(n=12, v=15.0, x0=100.0, dt=0.05):
    return [(T0 + int(k * dt * 1e9), v, x0 + v * k * dt) for k in range(n)]


def _publish(ros, samples):
    ps = ros.client.create_publisher(TwistStamped, 'speed', 10)
    pp = ros.client.create_publisher(PointStamped, 'position', 10)
    assert ros.wait_for(lambda: ps.get_subscription_count() and pp.get_subscription_count())
    assert ros.wait_for(lambda: ros.client.count_publishers(SLABS) and
                        ros.client.count_publishers(TOTAL))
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


def test_node_publishes_and_records_the_invert(ros, small_table_file, tmp_path):
    from fst_ros.bag import BagReader, read_metadata, type_description_hash
    from fst_ros.ros.predictor import PredictorNode
    bag = tmp_path / 'rec'
    node = ros.add(PredictorNode(context=ros.ctx, parameter_overrides=[
        Parameter('table_file', value=str(small_table_file)),
        Parameter('input_reliability', value='reliable'),
        Parameter('record_bag', value=str(bag))]))
    assert node.invert.state == 'on' and node.invert.table.complete     # built at start-up
    slabs = ros.collect(JointState, SLABS)
    totals = ros.collect(WrenchStamped, TOTAL)
    relative = ros.collect(JointState, RELATIVE)
    diags = ros.collect(DiagnosticArray, '/diagnostics')
    samples = _samples()
    _publish(ros, samples)
    n = len(samples)
    assert ros.wait_for(lambda: len(slabs) == n and len(totals) == n and len(relative) == n)
    table = HarmonicTable.load(small_table_file)
    params = {'invert.enabled': True, 'invert.table_file': '', 'invert.build': 'lazy'}
    engine = PredictorEngine(table, EngineConfig(),
                             invert=load_invert(params, table, log=lambda m: None))
    for js, w, r, (stamp, v, x) in zip(slabs, totals, relative, samples):
        engine.on_speed(stamp, 'track', v, stamp)
        ref = engine.on_position(stamp, 'track', x, stamp).invert
        assert _stamp(js) == _stamp(w) == _stamp(r) == stamp and js.header.frame_id == 'track'
        assert list(r.name) == list(relative[0].name) == list(ref.slot_names)  # fixed names
        assert list(r.effort) == (0.0 - ref.slot_forces).tolist()
        assert np.array_equal(r.position, ref.slot_joints, equal_nan=True)
        assert list(js.name) == list(ref.names)                  # 'everywhere/<j>'
        assert list(js.position) == ref.joints.tolist() and not list(js.velocity)
        assert list(js.effort) == (-ref.forces).tolist()         # bit for bit, z up
        assert w.wrench.force.z == -ref.total
        assert any(p <= x < p + table.track.L for p in js.position)
    assert ros.wait_for(lambda: any(s.name == '/fst_predictor: invert'
                                    for a in diags for s in a.status), timeout=5)
    status = [s for a in diags for s in a.status if s.name == '/fst_predictor: invert'][-1]
    vals = {kv.key: kv.value for kv in status.values}
    assert vals['state'] == 'on' and 'roughness not included' in status.message
    assert vals['speeds_computed'] == '19/19' and int(vals['loaded_slabs']) >= 5
    node.close()
    recorded = {t.name: t for t in BagReader(bag).topics()}
    stated = {t['topic_metadata']['name']: t
              for t in read_metadata(bag)['topics_with_message_count']}
    hashes = BagReader(bag).type_hashes()
    for name, typ in (('/' + SLABS, 'sensor_msgs/msg/JointState'),
                      ('/' + TOTAL, 'geometry_msgs/msg/WrenchStamped'),
                      ('/' + RELATIVE, 'sensor_msgs/msg/JointState')):
        assert recorded[name].type == typ and stated[name]['message_count'] == n
        assert hashes[name] == type_description_hash(typ) and hashes[name].startswith('RIHS01_')
        qos = recorded[name].offered_qos_profiles
        assert [(q['reliability'], q['durability']) for q in qos] == [('reliable', 'volatile')]


def test_lazy_node_computes_the_speeds_it_needs(ros, small_table_file, tmp_path,
                                                monkeypatch):
    """invert.build lazy, an empty cache: the node comes up with no invert speed, computes
    the six of the stencil at the first sample on slab (WARN in /diagnostics), publishes."""
    from fst_ros.ros.predictor import PredictorNode
    monkeypatch.setenv('FST_ROS_CACHE', str(tmp_path / 'cache'))
    node = ros.add(PredictorNode(context=ros.ctx, parameter_overrides=[
        Parameter('table_file', value=str(small_table_file)),
        Parameter('invert.build', value='lazy'), Parameter('diagnostics_period_s', value=0.2),
        Parameter('input_reliability', value='reliable')]))
    assert node.invert.table.computed.sum() == 0
    slabs = ros.collect(JointState, SLABS)
    diags = ros.collect(DiagnosticArray, '/diagnostics')
    samples = _samples(n=4)
    _publish(ros, samples)
    assert ros.wait_for(lambda: len(slabs) == len(samples))
    assert node.invert.table.computed.sum() == 6                   # 45-70 km/h around 54
    assert ros.wait_for(lambda: any(s.name == '/fst_predictor: invert' and s.level == b'\x01'
                                    and 'on demand' in s.message
                                    for a in diags for s in a.status), timeout=5)
    assert list((tmp_path / 'cache').glob('i_*.npz'))            # saved in the cache


def test_disabled_invert_has_no_topics(ros, small_table_file):
    from fst_ros.ros.predictor import PredictorNode
    node = ros.add(PredictorNode(context=ros.ctx, parameter_overrides=[
        Parameter('table_file', value=str(small_table_file)),
        Parameter('invert.enabled', value=False)]))
    assert node.invert.state == 'disabled' and node.pub_invert is None
    assert ros.wait_for(lambda: ros.client.count_publishers('contact_force'))
    assert ros.client.count_publishers(SLABS) == 0
    status = node.engine.diagnostics(node.get_clock().now().nanoseconds)[-1]
    assert status[0] == '/fst_predictor: invert' and status[2].startswith('disabled')


def test_installed_node_refuses_a_bad_invert_table_file(small_table_file, ros_domain_id,
                                                         tmp_path):
    """A missing invert.table_file: exit code 2, one line naming the parameter and file."""
    missing = tmp_path / 'no_invert.npz'
    args = [str(Path(sys.executable).with_name('predictor')), '--ros-args',
            '-p', f'table_file:={small_table_file}', '-p', f'invert.table_file:={missing}']
    out = subprocess.run(args, capture_output=True, text=True, timeout=60,
                         env=dict(os.environ, ROS_DOMAIN_ID=str(ros_domain_id)))
    err = [line for line in out.stderr.strip().splitlines() if not line.startswith('[')]
    assert out.returncode == 2 and len(err) == 1, out.stderr
    assert err[0] == f'predictor: invert.table_file {missing}: no such table file'
