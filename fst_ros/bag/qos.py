"""Offered QoS profiles in rosbag2's metadata version 9 form (no rclpy needed).

One QoS profile is a map with the keys of :data:`QOS_KEYS` in that order (rosbag2_storage
qos.cpp ``convert<rclcpp::QoS>``): policy values are the rmw strings, durations ``{sec, nsec}``.
The same list goes into ``metadata.yaml`` and the channel metadata ``offered_qos_profiles``;
rosbags reads a topic only if both are equal.  :func:`normalize_qos` also accepts an
``rclpy.qos.QoSProfile`` (duck-typed: nothing here imports rclpy) and the integer codes of
metadata v<=8.  The mcap library stores channel metadata as opaque strings and knows no QoS.
"""
from __future__ import annotations

import functools
import json

import yaml

from fst_ros.bag.common import BagError
from fst_ros.bag.yamlio import safe_load, yaml_dump, yaml_problem
from fst_ros.msgs.topics import DEFAULT_QOS

__all__ = ['QOS_KEYS', 'normalize_qos', 'qos_profiles_yaml']

#: keys of one v9 QoS item, in rosbag2's encode order
QOS_KEYS = ('history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan',
            'liveliness', 'liveliness_lease_duration', 'avoid_ros_namespace_conventions')
# rmw policy strings indexed by the rmw enum value (metadata v<=8 stored the integers)
_POLICIES = {
    'history': ('system_default', 'keep_last', 'keep_all', 'unknown'),
    'reliability': ('system_default', 'reliable', 'best_effort', 'unknown', 'best_available'),
    'durability': ('system_default', 'transient_local', 'volatile', 'unknown',
                   'best_available'),
    'liveliness': ('system_default', 'automatic', None, 'manual_by_topic', 'unknown',
                   'best_available'),
}
_DURATIONS = ('deadline', 'lifespan', 'liveliness_lease_duration')
_NS_PER_S = 1_000_000_000


def _duration_dict(duration):
    """Return an rclpy Duration (or int ns) as the ``{sec, nsec}`` map of rmw_time_t."""
    ns = duration if isinstance(duration, int) else int(duration.nanoseconds)
    sec, nsec = divmod(ns, _NS_PER_S)
    return {'sec': sec, 'nsec': nsec}


def _qos_from_profile(profile):
    """Return an ``rclpy.qos.QoSProfile`` as one v9 QoS map (keys in rosbag2 order)."""
    return {
        'history': profile.history.short_key,
        'depth': int(profile.depth),
        'reliability': profile.reliability.short_key,
        'durability': profile.durability.short_key,
        'deadline': _duration_dict(profile.deadline),
        'lifespan': _duration_dict(profile.lifespan),
        'liveliness': profile.liveliness.short_key,
        'liveliness_lease_duration': _duration_dict(profile.liveliness_lease_duration),
        'avoid_ros_namespace_conventions': bool(profile.avoid_ros_namespace_conventions),
    }


def _policy_value(key, value):
    """Return a QoS policy value as its rmw string (accepts the v8 integer codes)."""
    names = _POLICIES[key]
    if isinstance(value, int) and not isinstance(value, bool):
        if 0 <= value < len(names) and names[value] is not None:
            return names[value]
    elif isinstance(value, str) and value in names:
        return value
    allowed = ', '.join(n for n in names if n)
    raise BagError(f'QoS {key}: {value!r} is not one of {allowed}')


def _nonneg_int(key, value):
    """Return ``value`` if it is a non-negative int, else raise BagError naming ``key``."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise BagError(f'QoS {key}: expected a non-negative integer, got {value!r}')
    return value


def _qos_from_dict(item):
    """Return a validated copy of one v9 QoS map with its keys in rosbag2 order."""
    if not isinstance(item, dict):
        raise BagError(f'QoS profile must be a mapping, got {item!r}')
    missing = [k for k in QOS_KEYS if k not in item]
    unknown = sorted(set(item) - set(QOS_KEYS))
    if missing or unknown:
        raise BagError(f'QoS profile keys: missing {missing}, unknown {unknown}')
    out = {}
    for key in QOS_KEYS:
        value = item[key]
        if key in _POLICIES:
            out[key] = _policy_value(key, value)
        elif key in _DURATIONS:
            if not isinstance(value, dict) or set(value) != {'sec', 'nsec'}:
                raise BagError(f'QoS {key}: expected {{sec, nsec}}, got {value!r}')
            out[key] = {'sec': _nonneg_int(key, value['sec']),
                        'nsec': _nonneg_int(key, value['nsec'])}
        elif key == 'depth':
            out[key] = _nonneg_int(key, value)
        else:
            if not isinstance(value, bool):
                raise BagError(f'QoS {key}: expected true/false, got {value!r}')
            out[key] = value
    return out


def normalize_qos(qos=None):
    """Return offered QoS profiles as a list of v9 maps (keys in rosbag2 order).

    ``qos`` is an ``rclpy.qos.QoSProfile``, one v9 map, a list of profiles or maps, a YAML string
    as stored by rosbag2 (v9 strings or v<=8 integers), or None for :data:`DEFAULT_QOS`.
    """
    if qos is None:
        return [_qos_from_dict(DEFAULT_QOS)]
    if isinstance(qos, str):
        try:
            loaded = safe_load(qos) if qos.strip() else []
        except yaml.YAMLError as exc:
            problem = yaml_problem(exc)
            raise BagError(f'offered_qos_profiles is not valid YAML: {problem}') from None
        return normalize_qos(loaded or [])
    if isinstance(qos, dict) or hasattr(qos, 'history'):
        qos = [qos]
    if not isinstance(qos, (list, tuple)):
        raise BagError(f'QoS must be a QoSProfile, a list of QoS maps or None, got {qos!r}')
    return [_qos_from_profile(p) if hasattr(p, 'history') else _qos_from_dict(p) for p in qos]


def qos_profiles_yaml(qos=None):
    """Return the channel metadata ``offered_qos_profiles`` text (YAML::Dump of the v9 list).

    ``qos`` takes the forms of :func:`normalize_qos`; the same list goes into metadata.yaml.
    """
    return _profiles_yaml(json.dumps(normalize_qos(qos)))


@functools.lru_cache(maxsize=64)
def _profiles_yaml(profiles_json):
    """yaml_dump of a QoS list given as JSON (cached: a bag has a handful of distinct lists)."""
    return yaml_dump(json.loads(profiles_json))
