"""ROS message <-> engine value conversions (common_interfaces only; no rclpy import).

Frames follow REP 103: the track frame ``track`` has x along increasing chainage, z up.
Outputs therefore carry the *downward* core quantities with a minus sign on z.
"""
from __future__ import annotations

import math

from fst_ros.msgs import cdr

def output_payloads(out, frame_id):
    """Serialized (WrenchStamped, PointStamped) of a prediction, the bytes that are published.

    WrenchStamped: force.z = -F (the wheel pushes the rail down), N. PointStamped: x =
    chainage (m), z = vertical rail displacement (m, up positive, so negative under the
    wheel; NaN outside floating-slab sections). Both stamped with the input sample's stamp.
    """
    z = -float(out.rail_displacement) if math.isfinite(out.rail_displacement) else math.nan
    return (cdr.wrench_stamped(out.stamp, frame_id, (0.0, 0.0, -float(out.force))),
            cdr.point_stamped(out.stamp, frame_id, (float(out.chainage), 0.0, z)))


def wheelset_payloads(out, frame_id):
    """[(WrenchStamped, PointStamped) serialized] of every wheelset of a train prediction
    (``out.wheelsets``), wheelset 1 first: the same conventions as :func:`output_payloads`,
    with x = that wheelset's chainage; [] for the half vehicle."""
    ws = out.wheelsets
    if ws is None:
        return []
    pairs = []
    for x, f, y in zip(ws.chainages, ws.forces, ws.rail_displacements):
        z = -float(y) if math.isfinite(y) else math.nan
        pairs.append((cdr.wrench_stamped(out.stamp, frame_id, (0.0, 0.0, -float(f))),
                      cdr.point_stamped(out.stamp, frame_id, (float(x), 0.0, z))))
    return pairs


def invert_payloads(out, frame_id):
    """Serialized (JointState, WrenchStamped) of the loaded slabs of a prediction
    (``out.invert``), or None when no slab is loaded.

    JointState: name[i] = '<section>/<j>', position[i] = chainage of slab i's lower joint (m;
    the slab spans [position, position + L)), velocity empty, effort[i] = the z component of
    the slab's force on the invert in the track frame (N, z up: negative, the slab pushes the
    invert down). WrenchStamped: force.z = their sum (N, z up). Both stamped with the input
    sample's stamp.
    """
    inv = out.invert
    if inv is None:
        return None
    return (cdr.joint_state(out.stamp, frame_id, inv.names, inv.joints.tolist(), (),
                            (-inv.forces).tolist()),
            cdr.wrench_stamped(out.stamp, frame_id, (0.0, 0.0, -float(inv.total))))


def invert_relative_payload(out, frame_id):
    """Serialized JointState of the loaded slabs in fixed slots relative to the leading
    wheelset (``out.invert``), or None when no slab is loaded (published with
    :func:`invert_payloads`).

    name[i] = 'slab_<k>', from ahead to behind ('slab_+6' .. 'slab_+0' .. 'slab_-14' on 6 m
    slabs: the same names in the same order in every message of a node's run,
    :func:`fst_ros.predict.invert.slot_window`): slot k is the slab whose midpoint lies
    nearest to k slab lengths ahead of the leading wheelset in the travel direction (0: the
    slab under it, k < 0 behind). position[i] = that slab's lower joint (chainage, m; NaN:
    no loaded slab in the slot), velocity empty, effort[i] = its force on the invert, z up
    (N, negative; 0 when no slab is loaded there: below 1e-5 of the largest static wheelset
    load, or no floating slab).
    """
    inv = out.invert
    if inv is None or inv.slot_forces is None:
        return None
    return cdr.joint_state(out.stamp, frame_id, inv.slot_names, inv.slot_joints.tolist(), (),
                           (0.0 - inv.slot_forces).tolist())


def diagnostics_payload(statuses, now_ns, hardware_id):
    """Serialized DiagnosticArray (bytes) of engine statuses, deterministic (zero padding)."""
    return cdr.diagnostic_array(now_ns, '', [(level, name, message, hardware_id, values)
                                             for name, level, message, values in statuses])
