"""The direct CDR readers/writers agree with rclpy's (de)serialisation, byte order and all."""
import math
import random
import struct

import pytest
from geometry_msgs.msg import PointStamped, TwistStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message

from fst_ros.msgs import cdr


def _stamp(msg, rng):
    msg.header.stamp.sec = rng.randint(-10, 2 ** 31 - 1)
    msg.header.stamp.nanosec = rng.randint(0, 999_999_999)
    msg.header.frame_id = ''.join(rng.choice('abcxyz_/') for _ in range(rng.randint(0, 17)))
    return msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec, msg.header.frame_id


@pytest.mark.noble_smoke
def test_readers_match_rclpy_for_every_frame_length():
    rng = random.Random(7)
    for _ in range(500):
        t = TwistStamped()
        stamp, frame = _stamp(t, rng)
        t.twist.linear.x, t.twist.linear.y = rng.uniform(-99, 99), rng.uniform(-1, 1)
        assert cdr.read_twist_stamped(serialize_message(t)) == (stamp, frame, t.twist.linear.x)
        p = PointStamped()
        stamp, frame = _stamp(p, rng)
        p.point.x = rng.uniform(-1e5, 1e5)
        assert cdr.read_point_stamped(serialize_message(p)) == (stamp, frame, p.point.x)
        o = Odometry()
        stamp, frame = _stamp(o, rng)
        o.child_frame_id = 'b' * rng.randint(0, 11)
        o.pose.pose.position.x = rng.uniform(-1e4, 1e4)
        o.pose.covariance[35] = 7.0
        o.twist.twist.linear.x = rng.uniform(-90, 90)
        o.twist.twist.angular.z = 3.0
        assert cdr.read_odometry(serialize_message(o)) == (stamp, frame,
                                                           o.pose.pose.position.x,
                                                           o.twist.twist.linear.x)


def test_writers_decode_with_rclpy_and_are_deterministic():
    rng = random.Random(3)
    for _ in range(300):
        frame = 'f' * rng.randint(0, 15)
        stamp = rng.randint(0, (2 ** 31 - 1) * 10 ** 9)
        force = (0.0, 0.0, -rng.uniform(0, 2e5))
        w = cdr.wrench_stamped(stamp, frame, force)
        msg = deserialize_message(w, WrenchStamped)
        assert msg.header.frame_id == frame
        assert msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec == stamp
        assert (msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z) == force
        assert len(serialize_message(msg)) == len(w)
        point = (rng.uniform(0, 1e4), 0.0, -rng.uniform(0, 1e-2))
        p = cdr.point_stamped(stamp, frame, point)
        back = deserialize_message(p, PointStamped)
        assert (back.point.x, back.point.y, back.point.z) == point
        assert p == cdr.point_stamped(stamp, frame, point)         # same values, same bytes


def test_big_endian_and_malformed_input():
    frame = b'track\x00'
    be = (b'\x00\x00\x00\x00' + struct.pack('>iII', 12, 5, len(frame)) + frame +
          b'\x00' * 6 + struct.pack('>3d', 4.5, 0.0, 0.0))
    assert cdr.read_point_stamped(be) == (12 * 10 ** 9 + 5, 'track', 4.5)
    good = serialize_message(PointStamped())
    for bad in (b'', b'\x00\x01', b'\x07\x07\x00\x00' + good[4:], good[:12], good[:-3]):
        with pytest.raises(cdr.CdrError):
            cdr.read_point_stamped(bad)


def test_diagnostic_array_writer_matches_rclpy():
    from diagnostic_msgs.msg import DiagnosticArray
    rng = random.Random(11)
    for _ in range(100):
        statuses = [(rng.randint(0, 3), 'n' * rng.randint(0, 9), 'm' * rng.randint(0, 30),
                     'h' * rng.randint(0, 5),
                     [('k' * rng.randint(1, 7), 'v' * rng.randint(0, 12))
                      for _ in range(rng.randint(0, 6))]) for _ in range(rng.randint(0, 4))]
        data = cdr.diagnostic_array(1_234_000_000_567, 'fr' * rng.randint(0, 3), statuses)
        msg = deserialize_message(data, DiagnosticArray)
        assert len(serialize_message(msg)) == len(data)
        got = [(st.level[0], st.name, st.message, st.hardware_id,
                [(kv.key, kv.value) for kv in st.values]) for st in msg.status]
        assert got == statuses
        assert msg.header.stamp.sec == 1234 and msg.header.stamp.nanosec == 567


def _padding(frame_id, child_frame_id=None):
    """Offsets of the alignment padding bytes of a message that starts with a Header.

    After header.frame_id the next field is 8-aligned (the float64s of TwistStamped and
    PointStamped) or, for Odometry, 4-aligned (the child_frame_id length), then 8-aligned
    after child_frame_id; alignment counts from the payload start, offset 4.
    """
    def gap(offset, n):
        return list(range(offset, 4 + -(-(offset - 4) // n) * n))

    end = 16 + len(frame_id.encode()) + 1
    if child_frame_id is None:
        return gap(end, 8)
    child_at = 4 + -(-(end - 4) // 4) * 4
    return gap(end, 4) + gap(child_at + 4 + len(child_frame_id.encode()) + 1, 8)


def _assert_rclpy_bytes(data, msg, padding):
    """``data`` is rclpy's serialisation of ``msg`` with its padding bytes zeroed."""
    expected = bytearray(serialize_message(msg))
    for i in padding:
        expected[i] = 0
    assert data == bytes(expected)


_VALUES = (0.0, -0.0, 1.0, -17.25, 83.33333333333333, 24800.0, 1e-300, 900.0, math.inf,
           math.nan)


def test_input_writers_equal_rclpy_serialisation_for_every_frame_length():
    rng = random.Random(5)
    for n in range(18):
        for _ in range(8):
            frame = ('track' + 'x' * n)[:n]
            t = TwistStamped()
            stamp, _ = _stamp(t, rng)
            t.header.frame_id = frame
            linear = (rng.choice(_VALUES), rng.uniform(-99, 99), 0.0)
            angular = (rng.uniform(-1, 1), 0.0, rng.choice(_VALUES))
            (t.twist.linear.x, t.twist.linear.y, t.twist.linear.z) = linear
            (t.twist.angular.x, t.twist.angular.y, t.twist.angular.z) = angular
            _assert_rclpy_bytes(cdr.twist_stamped(stamp, frame, linear, angular), t,
                                _padding(frame))
            assert cdr.twist_stamped(stamp, frame, linear) == cdr.twist_stamped(
                stamp, frame, linear, (0.0, 0.0, 0.0))
            p = PointStamped()
            stamp, _ = _stamp(p, rng)
            p.header.frame_id = frame
            point = (rng.choice(_VALUES), rng.uniform(-1e5, 1e5), rng.uniform(-1, 1))
            (p.point.x, p.point.y, p.point.z) = point
            _assert_rclpy_bytes(cdr.point_stamped(stamp, frame, point), p, _padding(frame))


def test_odometry_writer_equals_rclpy_serialisation_for_every_frame_length():
    rng = random.Random(9)
    for n in range(12):
        for m in range(12):
            o = Odometry()
            stamp, _ = _stamp(o, rng)
            frame, child = ('track' + 'f' * n)[:n], ('base_link' + 'c' * m)[:m]
            o.header.frame_id, o.child_frame_id = frame, child
            position = (rng.choice(_VALUES), rng.uniform(-9, 9), rng.uniform(-9, 9))
            orientation = tuple(rng.uniform(-1, 1) for _ in range(4))
            linear = (rng.choice(_VALUES), rng.uniform(-9, 9), 0.0)
            angular = (0.0, rng.uniform(-1, 1), rng.choice(_VALUES))
            pose_cov = tuple(rng.uniform(0, 1) for _ in range(36))
            twist_cov = tuple(rng.choice(_VALUES) for _ in range(36))
            pose, twist = o.pose.pose, o.twist.twist
            (pose.position.x, pose.position.y, pose.position.z) = position
            (pose.orientation.x, pose.orientation.y, pose.orientation.z,
             pose.orientation.w) = orientation
            (twist.linear.x, twist.linear.y, twist.linear.z) = linear
            (twist.angular.x, twist.angular.y, twist.angular.z) = angular
            o.pose.covariance, o.twist.covariance = list(pose_cov), list(twist_cov)
            data = cdr.odometry(stamp, frame, child, position, linear, orientation=orientation,
                                angular=angular, pose_covariance=pose_cov,
                                twist_covariance=twist_cov)
            _assert_rclpy_bytes(data, o, _padding(frame, child))
            back = cdr.read_odometry(data)
            assert back[:2] == (stamp, frame)
            assert struct.pack('<2d', *back[2:]) == struct.pack('<2d', position[0], linear[0])
            # the defaults: identity orientation, zero angular velocity and covariances
            bare = Odometry()
            bare.header = o.header
            bare.child_frame_id = child
            bare.pose.pose.position = pose.position
            bare.twist.twist.linear = twist.linear
            _assert_rclpy_bytes(cdr.odometry(stamp, frame, child, position, linear), bare,
                                _padding(frame, child))
    with pytest.raises(ValueError, match='36 values'):
        cdr.odometry(0, 'track', 'base_link', (0.0,) * 3, (0.0,) * 3,
                     pose_covariance=(0.0,) * 35)
