"""use_sim_time: /clock drives the node's clock, diagnostics and recorded log times."""
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, TwistStamped, WrenchStamped
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

pytestmark = pytest.mark.ros
SIM0 = 5_000 * 10 ** 9        # sim time starts at 5000 s, far from wall time


def _clock(ns):
    msg = Clock()
    msg.clock.sec, msg.clock.nanosec = divmod(ns, 10 ** 9)
    return msg


def test_sim_time_drives_diagnostics_and_recording(ros, small_table_file, tmp_path):
    from fst_ros.bag import BagReader
    from fst_ros.ros.predictor import PredictorNode
    bag = tmp_path / 'sim'
    node = ros.add(PredictorNode(context=ros.ctx, parameter_overrides=[
        Parameter('use_sim_time', value=True),
        Parameter('table_file', value=str(small_table_file)),
        Parameter('record_bag', value=str(bag)), Parameter('diagnostics_period_s', value=0.5)]))
    diags = ros.collect(DiagnosticArray, '/diagnostics')
    forces = ros.collect(WrenchStamped, 'contact_force')
    clock = ros.client.create_publisher(Clock, '/clock',
                                        QoSProfile(depth=1,
                                                   reliability=ReliabilityPolicy.BEST_EFFORT))
    ps = ros.client.create_publisher(TwistStamped, 'speed', 10)
    pp = ros.client.create_publisher(PointStamped, 'position', 10)
    assert ros.wait_for(lambda: ps.get_subscription_count() and pp.get_subscription_count() and
                        clock.get_subscription_count() and
                        ros.client.count_publishers('contact_force'))
    time.sleep(0.3)

    def sample(ns, x):
        s = TwistStamped()
        s.header.stamp.sec, s.header.stamp.nanosec = divmod(ns, 10 ** 9)
        s.header.frame_id = 'track'
        s.twist.linear.x = 10.0
        p = PointStamped()
        p.header = s.header
        p.point.x = x
        ps.publish(s)
        time.sleep(0.005)
        pp.publish(p)
        time.sleep(0.005)

    sample(SIM0, 0.0)                              # before any /clock: processed, not recorded
    assert ros.wait_for(lambda: len(forces) == 1)
    for k in range(1, 41):                          # 2 s of sim time in ~0.8 s of wall time
        t = SIM0 + k * 50_000_000
        clock.publish(_clock(t))
        time.sleep(0.01)
        sample(t, 0.5 * k)
    assert ros.wait_for(lambda: len(forces) == 41)
    assert ros.wait_for(lambda: any(d.header.stamp.sec >= 5000 for d in diags), timeout=5)
    assert all(abs(d.header.stamp.sec - SIM0 // 10 ** 9) < 10 for d in diags
               if d.header.stamp.sec), 'diagnostics must be stamped with sim time'
    node.close()
    reader = BagReader(bag)
    counts = {t.name: t.message_count for t in reader.topics()}
    assert counts['/position'] == 40                # the sample before the first /clock dropped
    times = [m.log_time_ns for m in reader.messages(['/position'])]
    assert SIM0 < min(times) and max(times) <= SIM0 + 41 * 50_000_000
