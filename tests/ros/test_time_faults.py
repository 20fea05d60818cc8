"""Time faults end to end over DDS: a /clock jump back, a paused /clock, an input overload."""
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, TwistStamped, WrenchStamped
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

pytestmark = pytest.mark.ros
SIM0 = 5_000 * 10 ** 9
DT = 20_000_000


def _clock(ns):
    msg = Clock()
    msg.clock.sec, msg.clock.nanosec = divmod(ns, 10 ** 9)
    return msg


def _speed(ns, v):
    s = TwistStamped()
    s.header.stamp.sec, s.header.stamp.nanosec = divmod(ns, 10 ** 9)
    s.header.frame_id = 'track'
    s.twist.linear.x = float(v)
    return s


def _position(ns, x):
    p = PointStamped()
    p.header.stamp.sec, p.header.stamp.nanosec = divmod(ns, 10 ** 9)
    p.header.frame_id = 'track'
    p.point.x = float(x)
    return p


def _inputs_status(diags):
    for arr in reversed(diags):
        for st in arr.status:
            if st.name == '/fst_predictor: inputs':
                return st, {kv.key: kv.value for kv in st.values}
    return None, {}


def _setup(ros, *overrides, reliable=True):
    from fst_ros.ros.predictor import PredictorNode
    node = ros.add(PredictorNode(context=ros.ctx, parameter_overrides=list(overrides)))
    qos = 10 if reliable else QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
    pubs = (ros.client.create_publisher(TwistStamped, 'speed', qos),
            ros.client.create_publisher(PointStamped, 'position', qos))
    assert ros.wait_for(lambda: all(p.get_subscription_count() for p in pubs) and
                        ros.client.count_publishers('contact_force'))
    return node, pubs


def test_clock_jump_back_resets_the_inputs_at_once(ros, small_table_file):
    """A simulation restart: /clock and the stamps start again; the new speeds are used at once
    (before, every new speed was dropped as out of order and the old speed stayed)."""
    node, (ps, pp) = _setup(ros, Parameter('use_sim_time', value=True),
                            Parameter('table_file', value=str(small_table_file)),
                            Parameter('input_reliability', value='reliable'),
                            Parameter('diagnostics_period_s', value=0.2))
    clock = ros.client.create_publisher(Clock, '/clock', QoSProfile(
        depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
    forces = ros.collect(WrenchStamped, 'contact_force')
    diags = ros.collect(DiagnosticArray, '/diagnostics')
    assert ros.wait_for(lambda: clock.get_subscription_count())
    time.sleep(0.3)

    def run(t0, v, n):
        for k in range(n):
            t = t0 + k * DT
            clock.publish(_clock(t))
            time.sleep(0.005)
            ps.publish(_speed(t, v))
            pp.publish(_position(t, v * k * DT / 1e9))
            time.sleep(0.005)

    run(SIM0, 10.0, 30)
    assert ros.wait_for(lambda: len(forces) == 30)
    run(SIM0 - 100 * 10 ** 9, 5.0, 30)                  # the simulation starts again
    assert ros.wait_for(lambda: len(forces) == 60)
    assert node.engine.totals['clock_resets'] == 1
    assert node.engine.speed_in.totals['out_of_order'] == 0
    assert node.engine.last_output.speed == 5.0
    assert ros.wait_for(lambda: _inputs_status(diags)[1].get('clock_resets') == '1')


def test_a_paused_clock_still_flushes_the_recording(ros, small_table_file, tmp_path):
    """The bag's flush timer runs on the steady clock: nothing was flushed while /clock
    was paused, so a crash then lost everything."""
    from fst_ros.bag import BagReader
    bag = tmp_path / 'paused'
    node, (ps, pp) = _setup(ros, Parameter('use_sim_time', value=True),
                            Parameter('table_file', value=str(small_table_file)),
                            Parameter('input_reliability', value='reliable'),
                            Parameter('record_bag', value=str(bag)))
    clock = ros.client.create_publisher(Clock, '/clock', QoSProfile(
        depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
    forces = ros.collect(WrenchStamped, 'contact_force')
    assert ros.wait_for(lambda: clock.get_subscription_count())
    time.sleep(0.3)
    clock.publish(_clock(SIM0))                         # one tick, then the clock is paused
    assert ros.wait_for(lambda: node.get_clock().now().nanoseconds == SIM0)
    for k in range(20):
        ps.publish(_speed(SIM0 + k * DT, 10.0))
        pp.publish(_position(SIM0 + k * DT, 0.2 * k))
        time.sleep(0.01)
    assert ros.wait_for(lambda: len(forces) == 20)
    time.sleep(1.5)                                     # > the 1 s flush period, wall time
    counts = {t.name: t.message_count for t in BagReader(bag).topics()}   # as if killed now
    assert counts['/position'] == counts['/contact_force'] == 20


def test_overloaded_best_effort_inputs_report_suspected_loss(ros, small_table_file):
    """The node stalls for 3 s (a blocking callback in its executor) while the sources go on
    at 50 Hz: its keep-last 100 best-effort queue overflows. DDS says nothing; /diagnostics
    must (before, it said "inputs OK")."""
    node, (ps, pp) = _setup(ros, Parameter('table_file', value=str(small_table_file)),
                            Parameter('diagnostics_period_s', value=0.25),
                            Parameter('stale_timeout_s', value=5.0), reliable=False)
    forces = ros.collect(WrenchStamped, 'contact_force')
    diags = ros.collect(DiagnosticArray, '/diagnostics')
    time.sleep(0.3)
    stalled = []

    def stall():
        stall_timer.cancel()
        stalled.append(time.monotonic())
        time.sleep(3.0)

    n, published = 300, 0
    t0 = time.time_ns()
    for k in range(n):
        if k == 50:
            stall_timer = ros.client.create_timer(0.001, stall)
            assert ros.wait_for(lambda: stalled, timeout=2)
        t = t0 + k * DT
        ps.publish(_speed(t, 10.0))
        pp.publish(_position(t, 0.2 * k))
        published += 1
        time.sleep(max(0.0, (t + DT - time.time_ns()) / 1e9))     # 50 Hz in real time
    assert ros.wait_for(lambda: len(forces) >= n - 60 and
                        int(_inputs_status(diags)[1].get('lost_speed', 0)) > 0, timeout=10)
    time.sleep(0.5)
    st, values = _inputs_status(diags)
    received = node.engine.speed_in.totals['messages']
    lost = node.engine.speed_in.totals['lost']
    # 3 s at 50 Hz = 150 samples published during the stall, 100 kept in the queue
    assert 40 <= lost <= 60 and received + lost == published
    assert any('suspected loss' in s.message for arr in diags for s in arr.status)
