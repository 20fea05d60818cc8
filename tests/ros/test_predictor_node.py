"""The predictor node over real DDS: in-process and as the installed executable."""
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import PointStamped, TwistStamped, WrenchStamped  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from fst_ros.predict.engine import EngineConfig, PredictorEngine  # noqa: E402
from fst_ros.vehicle.online import SolverConfig  # noqa: E402
from fst_ros.vehicle.table import HarmonicTable  # noqa: E402

T0 = 1_700_000_000 * 10 ** 9


def _speed(stamp, value, frame='track'):
    msg = TwistStamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 10 ** 9)
    msg.header.frame_id = frame
    msg.twist.linear.x = float(value)
    return msg


def _position(stamp, value, frame='track'):
    msg = PointStamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 10 ** 9)
    msg.header.frame_id = frame
    msg.point.x = float(value)
    return msg


def _run(n=40, v0=12.0, accel=0.3, dt=0.05):
    """(stamp ns, speed m/s, chainage m) of a smoothly accelerating run."""
    out, x = [], 100.0
    for k in range(n):
        v = v0 + accel * k * dt
        x += v * dt
        out.append((T0 + int(k * dt * 1e9), v, x))
    return out


def _reference(table_file, samples):
    """Outputs of the engine fed directly (no DDS): what the node must publish."""
    engine = PredictorEngine(HarmonicTable.load(table_file), EngineConfig(solver=SolverConfig()))
    outs = []
    for stamp, v, x in samples:
        engine.on_speed(stamp, 'track', v, stamp)
        outs.append(engine.on_position(stamp, 'track', x, stamp))
    return outs


def _connected_inputs(ros):
    """(speed, position) publishers, once the node subscribes to both and its outputs reach
    our subscriptions (so the first input sent is answered where we listen)."""
    ps = ros.client.create_publisher(TwistStamped, 'speed', 10)
    pp = ros.client.create_publisher(PointStamped, 'position', 10)
    assert ros.wait_for(lambda: ps.get_subscription_count() and pp.get_subscription_count())
    assert ros.wait_for(lambda: ros.client.count_publishers('contact_force') and
                        ros.client.count_publishers('rail_displacement'))
    time.sleep(0.3)
    return ps, pp


def _publish_run(ros, samples, spacing=0.004):
    ps, pp = _connected_inputs(ros)
    for stamp, v, x in samples:
        ps.publish(_speed(stamp, v))
        time.sleep(spacing)          # speed first: each position sees its own speed
        pp.publish(_position(stamp, x))
        time.sleep(spacing)
    return ps, pp


def test_node_in_process_matches_the_core(ros, small_table_file, tmp_path):
    from fst_ros.ros.predictor import PredictorNode
    node = ros.add(PredictorNode(context=ros.ctx, parameter_overrides=[
        Parameter('table_file', value=str(small_table_file)),
        Parameter('input_reliability', value='reliable')]))   # exact equality: lose nothing
    forces = ros.collect(WrenchStamped, 'contact_force')
    disps = ros.collect(PointStamped, 'rail_displacement')
    samples = _run()
    _publish_run(ros, samples)
    assert ros.wait_for(lambda: len(forces) == len(samples) and len(disps) == len(samples))
    ref = _reference(small_table_file, samples)
    for f, d, r, (stamp, _, x) in zip(forces, disps, ref, samples):
        assert f.header.stamp.sec * 10 ** 9 + f.header.stamp.nanosec == stamp
        assert f.header.frame_id == 'track' and d.header.frame_id == 'track'
        assert f.wrench.force.z == -r.force          # bit-for-bit the core's value
        assert d.point.z == -r.rail_displacement and d.point.x == x
    weight = node.table.vehicle.weight
    assert all(0.9 * weight < -f.wrench.force.z < 1.1 * weight for f in forces)
    assert all(d.point.z < 0 for d in disps)          # the rail is pushed down (z up)


#: what rmw reports for an unset duration (rmw_time_t infinite), as rosbag2 records it
INFINITE = {'sec': 9223372036, 'nsec': 854775807}


def _graph(ros, topic):
    """(offered QoS maps, type hash strings) of the publishers of ``topic`` in the graph."""
    from fst_ros.bag import normalize_qos
    infos = ros.client.get_publishers_info_by_topic(topic)
    return normalize_qos([i.qos_profile for i in infos]), {str(i.topic_type_hash) for i in infos}


def _policies(profiles):
    return sorted((q['reliability'], q['durability']) for q in profiles)


def test_recording_stores_the_publishers_offered_qos_and_type_hash(ros, small_table_file,
                                                                   tmp_path):
    """As rosbag2: each topic's offered_qos_profiles are its publishers' (every one, as the
    graph reports them), not the node's subscription QoS; topic_type_hash is the RIHS01 hash."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from fst_ros.bag import BagReader, read_metadata, type_description_hash
    from fst_ros.msgs.topics import TOPICS
    from fst_ros.ros.predictor import PredictorNode
    bag = tmp_path / 'rec'
    node = ros.add(PredictorNode(context=ros.ctx, parameter_overrides=[
        Parameter('table_file', value=str(small_table_file)),
        Parameter('record_bag', value=str(bag))]))        # best-effort keep-last 100 inputs
    forces = ros.collect(WrenchStamped, 'contact_force')
    odd = dict(depth=7, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    ps = ros.client.create_publisher(TwistStamped, 'speed', QoSProfile(
        reliability=ReliabilityPolicy.BEST_EFFORT, **odd))
    ros.client.create_publisher(TwistStamped, 'speed', 10)        # a second, silent publisher
    pp = ros.client.create_publisher(PointStamped, 'position', QoSProfile(
        reliability=ReliabilityPolicy.RELIABLE, **odd))
    assert ros.wait_for(lambda: ps.get_subscription_count() and pp.get_subscription_count()
                        and ros.client.count_publishers('contact_force'))
    time.sleep(0.3)
    for stamp, v, x in _run(n=10):
        ps.publish(_speed(stamp, v))
        time.sleep(0.004)
        pp.publish(_position(stamp, x))
        time.sleep(0.004)
    assert ros.wait_for(lambda: len(forces) == 10)
    node.close()
    reader = BagReader(bag)
    recorded = {t.name: t.offered_qos_profiles for t in reader.topics()}
    hashes = reader.type_hashes()
    stated = {t['topic_metadata']['name']: t['topic_metadata']
              for t in read_metadata(bag)['topics_with_message_count']}
    assert sorted(recorded) == sorted(stated) == ['/contact_force', '/diagnostics',
                                                  '/invert/slab_forces',
                                                  '/invert/slab_forces_relative',
                                                  '/invert/total_force',
                                                  '/position', '/rail_displacement', '/speed']
    assert _policies(recorded['/speed']) == [('best_effort', 'transient_local'),
                                             ('reliable', 'volatile')]
    assert _policies(recorded['/position']) == [('reliable', 'transient_local')]
    for key, topic in TOPICS.items():
        if topic.name == 'odom':
            continue
        name = topic.absolute
        offered, graph_hashes = _graph(ros, name)
        assert sorted(map(str, recorded[name])) == sorted(map(str, offered)), name
        assert stated[name]['offered_qos_profiles'] == recorded[name]
        assert all(q['history'] == 'unknown' and q['depth'] == 0 and q['deadline'] == INFINITE
                   and q['liveliness_lease_duration'] == INFINITE for q in recorded[name])
        expected = type_description_hash(topic.type)
        assert expected.startswith('RIHS01_') and graph_hashes == {expected}, name
        assert hashes[name] == stated[name]['type_description_hash'] == expected, name
    assert _policies(recorded['/contact_force']) == [('reliable', 'volatile')]


def test_recording_an_input_the_graph_does_not_list_yet(ros, small_table_file, tmp_path):
    """Fallback: no publisher in the graph at the first message -> the subscription's QoS."""
    from fst_ros.bag import BagReader, normalize_qos, type_description_hash
    from fst_ros.msgs.topics import SPEED_TYPE, input_qos
    from fst_ros.ros.predictor import PredictorNode
    bag = tmp_path / 'rec'
    node = ros.add(PredictorNode(context=ros.ctx, parameter_overrides=[
        Parameter('table_file', value=str(small_table_file)),
        Parameter('record_bag', value=str(bag))]))
    graph = node.get_publishers_info_by_topic
    node.get_publishers_info_by_topic = lambda t, *a: [] if t == 'speed' else graph(t, *a)
    forces = ros.collect(WrenchStamped, 'contact_force')
    _publish_run(ros, _run(n=5))
    assert ros.wait_for(lambda: len(forces) == 5)
    node.close()
    reader = BagReader(bag)
    recorded = {t.name: t.offered_qos_profiles for t in reader.topics()}
    assert recorded['/speed'] == normalize_qos(input_qos('best_effort'))
    assert reader.type_hashes()['/speed'] == type_description_hash(SPEED_TYPE)
    assert recorded['/position'][0]['history'] == 'unknown'       # that one was listed


def test_bad_input_is_reported_and_the_node_keeps_running(ros, small_table_file):
    from fst_ros.ros.predictor import PredictorNode
    ros.add(PredictorNode(context=ros.ctx, parameter_overrides=[
        Parameter('table_file', value=str(small_table_file)),
        Parameter('diagnostics_period_s', value=0.2), Parameter('stale_timeout_s', value=0.3)]))
    forces = ros.collect(WrenchStamped, 'contact_force')
    diags = ros.collect(DiagnosticArray, '/diagnostics')
    ps = ros.client.create_publisher(TwistStamped, 'speed', 10)
    pp = ros.client.create_publisher(PointStamped, 'position', 10)
    assert ros.wait_for(lambda: ps.get_subscription_count() and pp.get_subscription_count())
    t = T0
    seq = [(_speed(t, 10.0), _position(t, 0.0)),                      # valid
           (_speed(t + 50_000_000, math.nan), _position(t + 50_000_000, 0.5)),   # NaN speed
           (None, _position(t + 100_000_000, math.nan)),              # NaN position
           (_speed(t + 150_000_000, -10.0), _position(t + 150_000_000, 1.0)),    # reverse
           (None, _position(t + 200_000_000, 500.0)),                  # jump
           (_speed(t + 250_000_000, 10.0, frame='map'), _position(t + 250_000_000, 3.0, 'map')),
           (None, _position(t + 100_000_000, 2.0)),                    # out of order
           (_speed(t + 300_000_000, 9000.0), None)]                    # absurd
    for s, p in seq:
        if s is not None:
            ps.publish(s)
            time.sleep(0.005)
        if p is not None:
            pp.publish(p)
            time.sleep(0.005)
    # valid positions: t, t+50ms (uses the last valid speed 10), t+150, t+200, t+100 (ooo)
    assert ros.wait_for(lambda: len(forces) == 5, timeout=5)

    def status(name):
        for arr in reversed(diags):
            for st in arr.status:
                if st.name == name:
                    return st, dict((kv.key, kv.value) for kv in st.values)
        return None, {}

    assert ros.wait_for(lambda: status('/fst_predictor: inputs')[1].get('position_jumps')
                        == '1', timeout=5)
    st, values = status('/fst_predictor: inputs')
    assert values['invalid_speed'] == '2' and values['invalid_position'] == '1'
    assert values['wrong_frame_speed'] == '1' and values['wrong_frame_position'] == '1'
    assert values['out_of_order_position'] == '1'
    # nothing arrives any more: the inputs go stale, the node still publishes diagnostics
    assert ros.wait_for(lambda: status('/fst_predictor: inputs')[0].level == b'\x02',
                        timeout=5)
    _, pred = status('/fst_predictor: prediction')
    assert pred['absurd'] == '1'
    # and it still works
    ps.publish(_speed(t + 2_000_000_000, 10.0))
    time.sleep(0.01)
    pp.publish(_position(t + 2_000_000_000, 20.0))
    assert ros.wait_for(lambda: len(forces) == 6, timeout=5)


def _env(domain_id):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), PYTHONUNBUFFERED='1')
    env.pop('_ROS_WHEELS_BOOTSTRAP_COMPLETE', None)
    return env


def _start_executable(domain_id, *params):
    exe = Path(sys.executable).with_name('predictor')
    args = [str(exe), '--ros-args']
    for p in params:
        args += ['-p', p]
    return subprocess.Popen(args, env=_env(domain_id), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


@pytest.mark.noble_smoke
def test_installed_executable_publishes_records_and_stops_cleanly(ros, ros_domain_id,
                                                                  small_table_file, tmp_path):
    bag = tmp_path / 'rec'
    proc = _start_executable(ros_domain_id, f'table_file:={small_table_file}',
                             f'record_bag:={bag}', 'input_reliability:=reliable')
    try:
        forces = ros.collect(WrenchStamped, 'contact_force')
        samples = _run(n=30)
        _publish_run(ros, samples)
        assert ros.wait_for(lambda: len(forces) == len(samples), timeout=20)
        ref = _reference(small_table_file, samples)
        assert [-f.wrench.force.z for f in forces] == [r.force for r in ref]
        time.sleep(1.2)                            # at least one /diagnostics message
    finally:
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0, out
    assert 'bag closed' in out
    from rosbags.highlevel import AnyReader
    with AnyReader([bag]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts['/speed'] == counts['/position'] == len(samples)
        assert counts['/contact_force'] == counts['/rail_displacement'] == len(samples)
        assert counts['/diagnostics'] >= 1
        decoded = [reader.deserialize(raw, c.msgtype)
                   for c, _, raw in reader.messages(connections=[
                       c for c in reader.connections if c.topic == '/contact_force'])]
    assert [-d.wrench.force.z for d in decoded] == [r.force for r in ref]


def test_killed_node_leaves_a_recoverable_bag(ros, ros_domain_id, small_table_file, tmp_path):
    from fst_ros.bag import BagReader, recover
    bag = tmp_path / 'killed'
    proc = _start_executable(ros_domain_id, f'table_file:={small_table_file}',
                             f'record_bag:={bag}', 'input_reliability:=reliable')
    try:
        forces = ros.collect(WrenchStamped, 'contact_force')
        samples = _run(n=60, dt=0.05)
        _publish_run(ros, samples, spacing=0.02)       # ~2.4 s of input
        assert ros.wait_for(lambda: len(forces) == len(samples), timeout=20), len(forces)
        time.sleep(1.5)                                # > the 1 s flush period
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.communicate(timeout=30)
    reader = BagReader(bag)
    got = {t.name: t.message_count for t in reader.topics()}
    assert not reader.recovered.complete               # no summary: the writer was killed
    assert got['/position'] == got['/contact_force'] == len(samples)
    report = recover(bag)
    assert report.changed
    from rosbags.highlevel import AnyReader
    with AnyReader([bag]) as r:
        counts = {c.topic: c.msgcount for c in r.connections}
    assert counts['/position'] == counts['/contact_force'] == len(samples)


def test_help_lists_every_parameter():
    exe = Path(sys.executable).with_name('predictor')
    out = subprocess.run([str(exe), '--help'], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0
    from fst_ros.predict.parameters import node_parameters
    for row in node_parameters():
        assert row.name in out.stdout


def test_odometry_input_and_topic_remapping(ros, small_table_file):
    from nav_msgs.msg import Odometry

    from fst_ros.ros.predictor import PredictorNode
    ros.add(PredictorNode(context=ros.ctx, cli_args=['--ros-args', '-r', 'odom:=/train/odom',
                                                     '-r', 'contact_force:=/train/force'],
                          parameter_overrides=[
                              Parameter('table_file', value=str(small_table_file)),
                              Parameter('input_mode', value='odometry'),
                              Parameter('input_reliability', value='reliable')]))
    forces = ros.collect(WrenchStamped, '/train/force')
    pub = ros.client.create_publisher(Odometry, '/train/odom', 10)
    assert ros.wait_for(lambda: pub.get_subscription_count() and
                        ros.client.count_publishers('/train/force'))
    time.sleep(0.3)
    samples = _run(n=20)
    engine = PredictorEngine(HarmonicTable.load(small_table_file), EngineConfig())
    ref = []
    for stamp, v, x in samples:
        msg = Odometry()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 10 ** 9)
        msg.header.frame_id, msg.child_frame_id = 'track', 'base_link'
        msg.pose.pose.position.x, msg.twist.twist.linear.x = x, v
        pub.publish(msg)
        ref.append(engine.on_odometry(stamp, 'track', x, v, stamp))
        time.sleep(0.005)
    assert ros.wait_for(lambda: len(forces) == len(samples))
    assert [-f.wrench.force.z for f in forces] == [r.force for r in ref]


def test_sigterm_closes_the_bag_cleanly(ros_domain_id, small_table_file, tmp_path):
    from fst_ros.bag import BagReader
    bag = tmp_path / 'term'
    proc = _start_executable(ros_domain_id, f'table_file:={small_table_file}',
                             f'record_bag:={bag}', 'diagnostics_period_s:=0.2')
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and not (bag / 'metadata.yaml').exists():
            time.sleep(0.1)
        time.sleep(1.0)                      # a few /diagnostics messages
    finally:
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0, out
    reader = BagReader(bag)
    assert reader.recovered.complete                      # summary and footer written
    counts = {t.name: t.message_count for t in reader.topics()}
    assert counts['/diagnostics'] >= 3
    # an input is added at its first message: none came, so only the outputs are recorded
    assert sorted(counts) == ['/contact_force', '/diagnostics', '/invert/slab_forces',
                              '/invert/slab_forces_relative', '/invert/total_force',
                              '/rail_displacement']


def test_a_speed_published_after_its_position_gives_the_replays_bits(ros, small_table_file):
    """Issue 24 (defect 8): each position is published *before* the speed stamped with it;
    the node waits for that speed and publishes what the replay of the same messages (speed
    first, in log order) gives, bit for bit."""
    from fst_ros.ros.predictor import PredictorNode
    ros.add(PredictorNode(context=ros.ctx, parameter_overrides=[
        Parameter('table_file', value=str(small_table_file)),
        Parameter('input_reliability', value='reliable')]))
    forces = ros.collect(WrenchStamped, 'contact_force')
    ps, pp = _connected_inputs(ros)
    samples = _run(n=20)
    for stamp, v, x in samples:
        pp.publish(_position(stamp, x))
        time.sleep(0.02)             # the position surely arrives first
        ps.publish(_speed(stamp, v))
        time.sleep(0.005)
    assert ros.wait_for(lambda: len(forces) == len(samples))
    ref = _reference(small_table_file, samples)
    assert [f.wrench.force.z for f in forces] == [-r.force for r in ref]      # bit for bit
    assert [f.header.stamp.sec * 10 ** 9 + f.header.stamp.nanosec for f in forces] == \
        [s for s, _, _ in samples]
