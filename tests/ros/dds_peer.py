"""A talker or listener process for the two-process DDS test (run as a script).

talker N: waits for a subscriber on /fst_ros_test/chatter, publishes std_msgs/Float64 values
0..N-1 (reliable, keep-all), waits until the listener's acknowledgement arrives, exits 0.
listener N TIMEOUT: prints each received value on its own line, publishes an acknowledgement
after N values, exits 0; exits 3 if fewer than N values arrived within TIMEOUT seconds.
"""
import sys
import time

import rclpy
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64, Int32

QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
TOPIC = '/fst_ros_test/chatter'
ACK = '/fst_ros_test/ack'


def talker(count, timeout):
    node = rclpy.create_node('dds_talker')
    pub = node.create_publisher(Float64, TOPIC, QOS)
    acked = []
    node.create_subscription(Int32, ACK, lambda m: acked.append(m.data), QOS)
    deadline = time.monotonic() + timeout
    while pub.get_subscription_count() == 0:
        if time.monotonic() > deadline:
            return 4
        rclpy.spin_once(node, timeout_sec=0.05)
    for i in range(count):
        pub.publish(Float64(data=float(i)))
    while not acked:
        if time.monotonic() > deadline:
            return 5
        rclpy.spin_once(node, timeout_sec=0.05)
    node.destroy_node()
    return 0


def listener(count, timeout):
    node = rclpy.create_node('dds_listener')
    got = []
    node.create_subscription(Float64, TOPIC, lambda m: got.append(m.data), QOS)
    ack = node.create_publisher(Int32, ACK, QOS)
    deadline = time.monotonic() + timeout
    while len(got) < count and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    for value in got:
        print(value, flush=True)
    if len(got) < count:
        return 3
    # keep acknowledging until the talker has seen it (it may not be matched yet)
    end = time.monotonic() + 5.0
    while time.monotonic() < end:
        ack.publish(Int32(data=len(got)))
        rclpy.spin_once(node, timeout_sec=0.1)
        if ack.get_subscription_count() > 0:
            ack.publish(Int32(data=len(got)))
            rclpy.spin_once(node, timeout_sec=0.2)
            break
    node.destroy_node()
    return 0


def main(argv):
    role, count, timeout = argv[1], int(argv[2]), float(argv[3])
    rclpy.init()
    try:
        return (talker if role == 'talker' else listener)(count, timeout)
    finally:
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main(sys.argv))
