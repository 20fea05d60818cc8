"""ROS message <-> engine value conversions (common_interfaces only; no rclpy import).

Frames follow REP 103: the track frame ``track`` has x along increasing chainage, z up.
Outputs therefore carry the *downward* core quantities with a minus sign on z.
"""
from __future__ import annotations

import math

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, TwistStamped, WrenchStamped
from nav_msgs.msg import Odometry

from fst_ros.ros import cdr

NS = 1_000_000_000

SPEED_TYPE = 'geometry_msgs/msg/TwistStamped'
POSITION_TYPE = 'geometry_msgs/msg/PointStamped'
ODOMETRY_TYPE = 'nav_msgs/msg/Odometry'
FORCE_TYPE = 'geometry_msgs/msg/WrenchStamped'
DISPLACEMENT_TYPE = 'geometry_msgs/msg/PointStamped'
DIAGNOSTICS_TYPE = 'diagnostic_msgs/msg/DiagnosticArray'

MSG_CLASSES = {SPEED_TYPE: TwistStamped, POSITION_TYPE: PointStamped, ODOMETRY_TYPE: Odometry,
               FORCE_TYPE: WrenchStamped, DIAGNOSTICS_TYPE: DiagnosticArray}


def set_stamp(header, ns):
    """Write integer nanoseconds into a header stamp (sec, nanosec)."""
    header.stamp.sec, header.stamp.nanosec = divmod(int(ns), NS)


def read_speed(raw):
    """(stamp ns, frame_id, speed m/s along increasing chainage) of a serialized TwistStamped."""
    return cdr.read_twist_stamped(raw)


def read_position(raw):
    """(stamp ns, frame_id, chainage m) of a serialized PointStamped."""
    return cdr.read_point_stamped(raw)


def read_odometry(raw):
    """(stamp ns, frame_id, chainage m, speed m/s) of a serialized Odometry."""
    return cdr.read_odometry(raw)


def output_payloads(out, frame_id):
    """Serialized (WrenchStamped, PointStamped) of a prediction, the bytes that are published.

    WrenchStamped: force.z = -F (the wheel pushes the rail down), N. PointStamped: x =
    chainage (m), z = vertical rail displacement (m, up positive, so negative under the
    wheel; NaN outside floating-slab sections). Both stamped with the input sample's stamp.
    """
    z = -float(out.rail_displacement) if math.isfinite(out.rail_displacement) else math.nan
    return (cdr.wrench_stamped(out.stamp, frame_id, (0.0, 0.0, -float(out.force))),
            cdr.point_stamped(out.stamp, frame_id, (float(out.chainage), 0.0, z)))


def diagnostics_payload(statuses, now_ns, hardware_id):
    """Serialized DiagnosticArray (bytes) of engine statuses, deterministic (zero padding)."""
    return cdr.diagnostic_array(now_ns, '', [(level, name, message, hardware_id, values)
                                             for name, level, message, values in statuses])
