"""rosbag2 BagMetadata (version 9): the map, ``metadata.yaml`` and comparing two of them.

:func:`bag_metadata` builds the map in rosbag2's encode order (rosbag2_storage yaml.hpp);
:func:`metadata_yaml` is the text of ``metadata.yaml`` (``rosbag2_bagfile_information:`` +
the map, as MetadataIo writes it), whose map without the wrapper is also what the ``rosbag2``
MCAP Metadata record holds.  :func:`metadata_mismatches` lists how a ``metadata.yaml`` differs
from the map of what the .mcap holds (``ros2 bag info`` trusts metadata.yaml blindly and rosbags
skips topics whose QoS differs, so ``fst-bag info --verify`` and recovery check it).  The mcap
library knows nothing of rosbag2's metadata.
"""
from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import yaml

from fst_ros.bag.common import (DEFAULT_ROS_DISTRO, INT64_MAX, MESSAGE_ENCODING, METADATA_FILE,
                                METADATA_VERSION, STORAGE_IDENTIFIER, BagError)
from fst_ros.bag.qos import normalize_qos
from fst_ros.bag.yamlio import safe_load, yaml_dump, yaml_problem

__all__ = ['Span', 'bag_metadata', 'default_distro', 'metadata_mismatches', 'metadata_yaml',
           'read_metadata', 'topic_metadata', 'write_text_atomic']


@dataclasses.dataclass
class Span:
    """Message count and first/last log time of a set of messages."""

    count: int = 0
    start: int | None = None
    end: int | None = None

    def add(self, log_time, n=1):
        """Count ``n`` messages at ``log_time``; returns nothing."""
        self.count += n
        self.start = log_time if self.start is None else min(self.start, log_time)
        self.end = log_time if self.end is None else max(self.end, log_time)

    def merge(self, other):
        """Add the messages of another span; returns nothing."""
        if other.count:
            self.add(other.start, other.count)
            self.end = max(self.end, other.end)


def _times(count, start, end):
    """Return the rosbag2 (duration, starting_time) maps; no messages -> (0, int64 max)."""
    if count and start is not None:
        return {'nanoseconds': end - start}, {'nanoseconds_since_epoch': start}
    return {'nanoseconds': 0}, {'nanoseconds_since_epoch': INT64_MAX}


def topic_metadata(name, type_name, qos, type_hash):
    """Return one v9 ``topic_metadata`` map (keys in rosbag2's encode order)."""
    return {'name': name, 'type': type_name, 'serialization_format': MESSAGE_ENCODING,
            'offered_qos_profiles': [dict(q) for q in qos], 'type_description_hash': type_hash}


def bag_metadata(topics, files, custom_data, ros_distro):
    """Return the v9 BagMetadata map (rosbag2 encode order).

    ``topics``: list of (topic_metadata map, message count); ``files``: list of
    (file name, message count, first log time, last log time).
    """
    count = sum(f[1] for f in files)
    starts = [f[2] for f in files if f[1]]
    ends = [f[3] for f in files if f[1]]
    duration, starting = _times(count, min(starts, default=None), max(ends, default=None))
    file_maps = []
    for name, n, start, end in files:
        f_duration, f_starting = _times(n, start, end)
        file_maps.append({'path': name, 'starting_time': f_starting, 'duration': f_duration,
                          'message_count': n})
    return {
        'version': METADATA_VERSION,
        'storage_identifier': STORAGE_IDENTIFIER,
        'duration': duration,
        'starting_time': starting,
        'message_count': count,
        'topics_with_message_count': [{'topic_metadata': tm, 'message_count': n}
                                      for tm, n in topics],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [f[0] for f in files],
        'files': file_maps,
        'custom_data': dict(custom_data) if custom_data else None,
        'ros_distro': ros_distro,
    }


def metadata_yaml(metadata, serialized=None):
    """Return the metadata.yaml text for a BagMetadata map (as rosbag2's MetadataIo).

    ``serialized``: ``yaml_dump(metadata)`` (the text of the ``rosbag2`` MCAP record) if at
    hand already; the result is the same as ``yaml_dump({'rosbag2_bagfile_information':
    metadata})``, the map's lines indented under the key, without a second dump.
    """
    text = yaml_dump(metadata) if serialized is None else serialized
    return 'rosbag2_bagfile_information:\n  ' + text.replace('\n', '\n  ')


def read_metadata(bag_dir):
    """Return the ``rosbag2_bagfile_information`` map of ``<bag_dir>/metadata.yaml``."""
    path = Path(bag_dir) / METADATA_FILE
    try:
        loaded = safe_load(path.read_text(encoding='utf-8'))
    except OSError as exc:
        raise BagError(f'{path}: cannot read: {exc.strerror}') from None
    except yaml.YAMLError as exc:
        raise BagError(f'{path}: not valid YAML: {yaml_problem(exc)}') from None
    if not isinstance(loaded, dict) or not isinstance(
            loaded.get('rosbag2_bagfile_information'), dict):
        raise BagError(f'{path}: no rosbag2_bagfile_information mapping')
    return loaded['rosbag2_bagfile_information']


def write_text_atomic(path, text, fsync):
    """Write ``text`` to ``path`` via a temporary file and rename (never half-written)."""
    tmp = path.with_name(path.name + '.tmp')
    with open(tmp, 'w', encoding='utf-8') as out:
        out.write(text)
        if fsync:
            out.flush()
            os.fsync(out.fileno())
    os.replace(tmp, path)


def default_distro(ros_distro):
    """Return ``ros_distro``, else $ROS_DISTRO, else 'jazzy'."""
    return ros_distro or os.environ.get('ROS_DISTRO') or DEFAULT_ROS_DISTRO


def _map(value):
    """Return ``value`` if it is a map, else an empty one (metadata.yaml may be hand-edited)."""
    return value if isinstance(value, dict) else {}


def _norm_topics(metadata):
    """Return {topic: (type, count, QoS list, hash)} of a BagMetadata map."""
    out = {}
    entries = metadata.get('topics_with_message_count')
    for entry in entries if isinstance(entries, list) else []:
        entry = _map(entry)
        meta = _map(entry.get('topic_metadata'))
        try:
            qos = normalize_qos(meta.get('offered_qos_profiles') or [])
        except BagError:
            qos = None
        out[meta.get('name')] = (meta.get('type'), entry.get('message_count'), qos,
                                 meta.get('type_description_hash', '') or '')
    return out


def metadata_mismatches(stated, actual):
    """Return the differences (list of str) between a metadata.yaml map and the data's map.

    ``stated``: a metadata.yaml's ``rosbag2_bagfile_information`` map (any content);
    ``actual``: the :func:`bag_metadata` map of what the .mcap file(s) hold.
    """
    stated = _map(stated)
    problems = []
    if stated.get('version') != METADATA_VERSION:
        problems.append(f'version is {stated.get("version")!r}, not {METADATA_VERSION}')
    count = actual['message_count']
    if stated.get('message_count') != count:
        problems.append(f'message_count: metadata.yaml {stated.get("message_count")}, '
                        f'.mcap {count}')
    if count:
        for key, sub in (('starting_time', 'nanoseconds_since_epoch'),
                         ('duration', 'nanoseconds')):
            said = _map(stated.get(key)).get(sub)
            if said != actual[key][sub]:
                problems.append(f'{key}: metadata.yaml {said}, .mcap {actual[key][sub]}')
    if stated.get('relative_file_paths') != actual['relative_file_paths']:
        problems.append(f'relative_file_paths: metadata.yaml {stated.get("relative_file_paths")}'
                        f', .mcap {actual["relative_file_paths"]}')
    said_topics, real_topics = _norm_topics(stated), _norm_topics(actual)
    for name in list(said_topics) + [n for n in real_topics if n not in said_topics]:
        said, real = said_topics.get(name), real_topics.get(name)
        if said is None:
            problems.append(f'{name}: in the .mcap ({real[1]} messages) but not in metadata.yaml')
        elif real is None:
            problems.append(f'{name}: in metadata.yaml but not in the .mcap')
        else:
            for label, a, b in zip(('type', 'message count', 'offered_qos_profiles',
                                    'type_description_hash'), said, real):
                if a != b:
                    note = (' (rosbags would skip the topic)'
                            if label == 'offered_qos_profiles' else '')
                    problems.append(f'{name}: {label}: metadata.yaml {a!r}, .mcap {b!r}{note}')
    return problems
