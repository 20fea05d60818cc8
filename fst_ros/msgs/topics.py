"""The topics fst_ros reads and writes: one table of names, message types and QoS (no rclpy).

Every other place takes its topic names, types and QoS from here: the node
(:mod:`fst_ros.ros.predictor`, which turns the QoS maps into ``rclpy.qos.QoSProfile`` with
:func:`fst_ros.ros.qos.qos_profile`), the offline replay (:mod:`fst_ros.predict.replay`), the
train-run simulator (:mod:`fst_ros.sim`) and the bags (:mod:`fst_ros.bag`, whose metadata
stores the same maps). ``msg_docs/README.md`` documents them.

QoS maps have rosbag2's metadata version 9 form (``history, depth, reliability, durability,
deadline, lifespan, liveliness, liveliness_lease_duration, avoid_ros_namespace_conventions``;
durations as ``{sec, nsec}``, zero = the rmw default, i.e. infinite).
"""
from __future__ import annotations

from dataclasses import dataclass

SPEED_TYPE = 'geometry_msgs/msg/TwistStamped'
POSITION_TYPE = 'geometry_msgs/msg/PointStamped'
ODOMETRY_TYPE = 'nav_msgs/msg/Odometry'
FORCE_TYPE = 'geometry_msgs/msg/WrenchStamped'
DISPLACEMENT_TYPE = 'geometry_msgs/msg/PointStamped'
DIAGNOSTICS_TYPE = 'diagnostic_msgs/msg/DiagnosticArray'
SLAB_FORCES_TYPE = 'sensor_msgs/msg/JointState'
CLOCK_TYPE = 'rosgraph_msgs/msg/Clock'

#: frame_id of the inputs and outputs by default (REP 103: x along increasing chainage, z
#: up); the node's ``track_frame`` parameter (config/predictor.yaml) can change it
TRACK_FRAME = 'track'
#: child_frame_id of the simulated /odom samples
CHILD_FRAME = 'base_link'

_ZERO = {'sec': 0, 'nsec': 0}
#: rmw's infinite duration (RMW_DURATION_INFINITE, 2**63 - 1 ns) as the graph reports it
INFINITE = {'sec': 9223372036, 'nsec': 854775807}


def qos_map(*, history='keep_last', depth=10, reliability='reliable', durability='volatile',
            liveliness='system_default'):
    """One QoS map (rosbag2 v9 form, keys in its order) with default (infinite) durations."""
    return {'history': history, 'depth': depth, 'reliability': reliability,
            'durability': durability, 'deadline': dict(_ZERO), 'lifespan': dict(_ZERO),
            'liveliness': liveliness, 'liveliness_lease_duration': dict(_ZERO),
            'avoid_ros_namespace_conventions': False}




def as_offered(qos):
    """The QoS map the ROS graph reports for a publisher created with ``qos``.

    This is what rosbag2's recorder stores as a topic's ``offered_qos_profiles``: the graph
    does not carry a publisher's history and depth (``unknown``, 0), a zero (default)
    duration reads as infinite, and the rmw resolves a system-default liveliness to
    ``automatic``; reliability and durability are the publisher's (checked against rclpy's
    ``get_publishers_info_by_topic`` in tests/ros/test_qos.py).
    """
    out = dict(qos, history='unknown', depth=0)
    for key in ('deadline', 'lifespan', 'liveliness_lease_duration'):
        out[key] = dict(INFINITE) if qos[key] == _ZERO else dict(qos[key])
    if out['liveliness'] == 'system_default':
        out['liveliness'] = 'automatic'
    return out


#: rmw_qos_profile_default: what ``create_publisher(type, topic, 10)`` asks for
DEFAULT_QOS = qos_map()
#: the node's outputs and /diagnostics: reliable keep-last 10 (what default subscribers expect)
OUTPUT_QOS = DEFAULT_QOS
#: what the simulated train's sensors (default publishers) offer as the graph reports it: the
#: offered QoS of the input topics in the bundled bags, as rosbag2 would have recorded them
SENSOR_QOS = as_offered(DEFAULT_QOS)
#: /clock as rclpy's TimeSource subscribes it
CLOCK_QOS = qos_map(depth=1, reliability='best_effort')
#: queue depth of the input subscriptions
INPUT_DEPTH = 100


def input_qos(reliability):
    """QoS map of the input subscriptions: best effort keep-last 100 or reliable keep-all.

    The deep best-effort queue absorbs bursts (e.g. a garbage-collection pause); the reliable
    option keeps every sample (DDS flow control holds a reliable publisher back instead).
    """
    if reliability == 'best_effort':
        return qos_map(depth=INPUT_DEPTH, reliability='best_effort')
    return qos_map(history='keep_all', depth=INPUT_DEPTH, reliability='reliable')


@dataclass(frozen=True)
class Topic:
    """One topic of the node: ``name`` as the node resolves it (relative names follow the
    node's namespace and remapping; the bags and the replay use them under ``/``), message
    ``type`` (``pkg/msg/Type``), ``direction`` ('in' or 'out') and, for inputs, the
    ``input_mode`` that subscribes it."""

    name: str
    type: str
    direction: str
    input_mode: str = ''

    @property
    def absolute(self):
        """The name under the root namespace (``/speed``), as recorded in the bags."""
        return self.name if self.name.startswith('/') else '/' + self.name


#: everything the node uses, by role
TOPICS = {
    'speed': Topic('speed', SPEED_TYPE, 'in', 'separate'),
    'position': Topic('position', POSITION_TYPE, 'in', 'separate'),
    'odometry': Topic('odom', ODOMETRY_TYPE, 'in', 'odometry'),
    'force': Topic('contact_force', FORCE_TYPE, 'out'),
    'displacement': Topic('rail_displacement', DISPLACEMENT_TYPE, 'out'),
    'diagnostics': Topic('/diagnostics', DIAGNOSTICS_TYPE, 'out'),
}
INPUT_MODES = ('separate', 'odometry')

#: the per-wheelset outputs of a train (``train_file`` set), ``<j>`` = wheelset number 1..n
#: (msg_docs/wheelsets.md); ``contact_force`` and ``rail_displacement`` stay wheelset 1's
WHEELSET_TOPICS = {
    'force': Topic('wheelset_<j>/contact_force', FORCE_TYPE, 'out'),
    'displacement': Topic('wheelset_<j>/rail_displacement', DISPLACEMENT_TYPE, 'out'),
}


#: the force on the tunnel invert (``invert.enabled``, msg_docs/invert.md): the loaded slabs
#: (name = '<section>/<j>', position = chainage of the slab's lower joint, effort = the
#: force's z component, N, z up), their total (WrenchStamped, force.z, N, z up) and the
#: same slabs in fixed slots relative to wheelset 1 (name = 'slab_<k>', the same in every
#: message: the form a plotting tool can follow over time)
INVERT_TOPICS = {
    'invert/slab_forces': Topic('invert/slab_forces', SLAB_FORCES_TYPE, 'out'),
    'invert/total_force': Topic('invert/total_force', FORCE_TYPE, 'out'),
    'invert/slab_forces_relative': Topic('invert/slab_forces_relative', SLAB_FORCES_TYPE,
                                         'out'),
}


def wheelset_topics(n):
    """``{'wheelset_<j>/<role>': Topic}`` of wheelsets 1..n (role 'force' or
    'displacement'), in publication order: wheelset 1 force, wheelset 1 displacement, ..."""
    return {f'wheelset_{j}/{role}': Topic(t.name.replace('<j>', str(j)), t.type, t.direction)
            for j in range(1, n + 1) for role, t in WHEELSET_TOPICS.items()}


def input_topics(mode):
    """``{role: Topic}`` of the inputs subscribed in ``input_mode`` ``mode``."""
    if mode not in INPUT_MODES:
        raise ValueError(f'input_mode must be one of {", ".join(INPUT_MODES)}, got {mode!r}')
    return {k: t for k, t in TOPICS.items() if t.input_mode == mode}


def output_topics():
    """``{role: Topic}`` of everything the node publishes."""
    return {k: t for k, t in TOPICS.items() if t.direction == 'out'}
