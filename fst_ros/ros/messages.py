"""ROS message <-> engine value conversions (common_interfaces only; no rclpy import).

Frames follow REP 103: the track frame ``track`` has x along increasing chainage, z up.
Outputs therefore carry the *downward* core quantities with a minus sign on z.
"""
from __future__ import annotations

import math

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped, TwistStamped, WrenchStamped
from nav_msgs.msg import Odometry

NS = 1_000_000_000

SPEED_TYPE = 'geometry_msgs/msg/TwistStamped'
POSITION_TYPE = 'geometry_msgs/msg/PointStamped'
ODOMETRY_TYPE = 'nav_msgs/msg/Odometry'
FORCE_TYPE = 'geometry_msgs/msg/WrenchStamped'
DISPLACEMENT_TYPE = 'geometry_msgs/msg/PointStamped'
DIAGNOSTICS_TYPE = 'diagnostic_msgs/msg/DiagnosticArray'

MSG_CLASSES = {SPEED_TYPE: TwistStamped, POSITION_TYPE: PointStamped, ODOMETRY_TYPE: Odometry,
               FORCE_TYPE: WrenchStamped, DIAGNOSTICS_TYPE: DiagnosticArray}


def stamp_ns(header):
    """Header stamp as integer nanoseconds."""
    return int(header.stamp.sec) * NS + int(header.stamp.nanosec)


def set_stamp(header, ns):
    """Write integer nanoseconds into a header stamp (sec, nanosec)."""
    header.stamp.sec, header.stamp.nanosec = divmod(int(ns), NS)


def speed_of(msg):
    """(stamp ns, frame_id, speed m/s along increasing chainage) of a TwistStamped."""
    return stamp_ns(msg.header), msg.header.frame_id, float(msg.twist.linear.x)


def position_of(msg):
    """(stamp ns, frame_id, chainage m) of a PointStamped."""
    return stamp_ns(msg.header), msg.header.frame_id, float(msg.point.x)


def odometry_of(msg):
    """(stamp ns, frame_id, chainage m, speed m/s) of an Odometry message."""
    return (stamp_ns(msg.header), msg.header.frame_id, float(msg.pose.pose.position.x),
            float(msg.twist.twist.linear.x))


def force_message(out, frame_id):
    """WrenchStamped of a prediction: force.z = -F (the wheel pushes the rail down), N."""
    msg = WrenchStamped()
    set_stamp(msg.header, out.stamp)
    msg.header.frame_id = frame_id
    msg.wrench.force.z = -float(out.force)
    return msg


def displacement_message(out, frame_id):
    """PointStamped of a prediction: x = chainage (m), z = vertical rail displacement (m, up +).

    z is NaN outside floating-slab sections (no rail model there).
    """
    msg = PointStamped()
    set_stamp(msg.header, out.stamp)
    msg.header.frame_id = frame_id
    msg.point.x = float(out.chainage)
    msg.point.z = -float(out.rail_displacement) if math.isfinite(out.rail_displacement) \
        else math.nan
    return msg


def diagnostics_message(statuses, now_ns, hardware_id):
    """DiagnosticArray from engine statuses (name, level, message, [(key, value)])."""
    arr = DiagnosticArray()
    set_stamp(arr.header, now_ns)
    for name, level, message, values in statuses:
        st = DiagnosticStatus()
        st.name, st.message, st.hardware_id = name, message, hardware_id
        st.level = bytes([level])
        st.values = [KeyValue(key=k, value=v) for k, v in values]
        arr.status.append(st)
    return arr
