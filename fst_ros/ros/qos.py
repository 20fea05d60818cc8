"""rclpy QoS profiles from the QoS maps of :mod:`fst_ros.msgs.topics` (the one definition)."""
from rclpy.duration import Duration
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                       ReliabilityPolicy)

from fst_ros.msgs import topics

_POLICY = {'history': HistoryPolicy, 'reliability': ReliabilityPolicy,
           'durability': DurabilityPolicy, 'liveliness': LivelinessPolicy}


def _duration(d):
    return Duration(seconds=d['sec'], nanoseconds=d['nsec'])


def qos_profile(qos):
    """``rclpy.qos.QoSProfile`` of one QoS map (rosbag2 v9 form, :func:`topics.qos_map`)."""
    kwargs = {key: policy.get_from_short_key(qos[key]) for key, policy in _POLICY.items()}
    kwargs['depth'] = int(qos['depth'])
    for key in ('deadline', 'lifespan', 'liveliness_lease_duration'):
        if qos[key]['sec'] or qos[key]['nsec']:
            kwargs[key] = _duration(qos[key])
    kwargs['avoid_ros_namespace_conventions'] = bool(qos['avoid_ros_namespace_conventions'])
    return QoSProfile(**kwargs)


def playback_qos(profiles):
    """The QoSProfile to republish a recorded topic with (as ``ros2 bag play`` adapts it).

    ``profiles``: the topic's offered QoS maps from the bag (first one used; none: the
    default). Reliability and durability are kept; the history becomes keep-last with a
    depth of at least 10, since a recorder sees a publisher's history as ``unknown``, depth 0.
    """
    p = (profiles or [topics.DEFAULT_QOS])[0]
    reliability = (ReliabilityPolicy.BEST_EFFORT if p.get('reliability') == 'best_effort'
                   else ReliabilityPolicy.RELIABLE)
    durability = (DurabilityPolicy.TRANSIENT_LOCAL if p.get('durability') == 'transient_local'
                  else DurabilityPolicy.VOLATILE)
    depth = int(p.get('depth') or 10)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=max(depth, 10),
                      reliability=reliability, durability=durability)


#: outputs and diagnostics: reliable keep-last 10 (what default subscribers expect)
OUTPUT_QOS = qos_profile(topics.OUTPUT_QOS)
#: /clock as rclpy's TimeSource subscribes it
CLOCK_QOS = qos_profile(topics.CLOCK_QOS)


def input_qos(reliability):
    """QoSProfile of the input subscriptions (see :func:`fst_ros.msgs.topics.input_qos`)."""
    return qos_profile(topics.input_qos(reliability))
