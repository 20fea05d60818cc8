"""Write and read rosbag2 bags in MCAP format as ROS 2 Jazzy's rosbag2 writes them.

A bag is a directory ``<bag>/`` holding ``metadata.yaml`` (rosbag2 metadata version 9) and one
MCAP file ``<bag>/<bag>_0.mcap``.  The MCAP file follows rosbag2_storage_mcap (Jazzy): Header
profile ``ros2``; one Schema per message type named ``pkg/msg/Type`` with encoding ``ros2msg``
and the complete message definition built from the installed ``.msg`` files
(:func:`message_definition`); one Channel per topic with ``messageEncoding`` ``cdr`` and the
metadata keys ``offered_qos_profiles`` (v9 YAML, :func:`qos_profiles_yaml`) and
``topic_type_hash``; a ``rosbag2`` Metadata record written at open and again at close; Message
records with logTime = receive time, publishTime = send time, sequence 0; uncompressed chunks of
786432 bytes without chunk CRC, message indexes, chunk indexes, statistics, repeated schemas and
channels, metadata index and summary offsets, summary CRC.

All times are integer nanoseconds (since the epoch for wall-clock stamps).

Crash safety.  :class:`BagWriter` writes the MCAP records itself (with the record classes of the
``mcap`` package) instead of driving ``mcap.writer.Writer``, because rosbag2 parity needs chunk
CRC off but summary CRC on, schema/channel-only chunks and libmcap's record order, and because a
chunk must also be closed on wall time: a chunk is closed when it reaches ``chunk_size`` bytes or
when ``flush_period_s`` of wall time has passed since its first record (checked on every write;
:meth:`BagWriter.flush` closes it at once, call it from a timer when traffic may stop).  A closed
chunk and its message indexes go to the OS in one write, so SIGKILL loses at most the open
chunk.  ``metadata.yaml`` is written at open, on every new topic and (at most once per flush
period) after a chunk, always describing the data already on disk.  :class:`BagReader` reads a
finalised file through its summary and a killed one by scanning records from the start, keeping
every complete chunk; :func:`recover` rewrites a killed bag into a finalised one.
"""
from __future__ import annotations

import dataclasses
import functools
import heapq
import importlib
import io
import json
import operator
import os
import re
import shutil
import struct
import sys
import threading
import time
import zlib
from pathlib import Path, PurePath
from typing import NamedTuple

import yaml
from mcap.data_stream import ReadDataStream, RecordBuilder
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import (Channel, Chunk, ChunkIndex, DataEnd, Footer, Header, MessageIndex,
                          Metadata, MetadataIndex, Schema, Statistics,
                          SummaryOffset)

from fst_ros import __version__
from fst_ros.msgs.topics import DEFAULT_QOS

__all__ = [
    'BagError', 'BagMessage', 'BagReader', 'BagWriter', 'DecodedMessage', 'RecoverReport',
    'RecoveryInfo', 'TopicInfo', 'message_class', 'message_definition', 'normalize_qos',
    'qos_profiles_yaml',
    'metadata_mismatches', 'metadata_yaml', 'read_metadata', 'recover', 'type_description_hash',
    'yaml_dump',
]

MAGIC = b'\x89MCAP0\r\n'
PROFILE = 'ros2'
#: Header.library: who wrote the file (rosbag2 itself writes 'libmcap 1.3.0')
LIBRARY = f'fst_ros {__version__} bagio (rosbag2 jazzy layout)'
SCHEMA_ENCODING = 'ros2msg'
MESSAGE_ENCODING = 'cdr'
STORAGE_IDENTIFIER = 'mcap'
METADATA_VERSION = 9
METADATA_FILE = 'metadata.yaml'
METADATA_RECORD = 'rosbag2'
DEFAULT_CHUNK_SIZE = 1024 * 768
SEPARATOR = '=' * 80
#: rosbag2 starting_time of a bag without messages (std::chrono::nanoseconds::max())
INT64_MAX = 2**63 - 1
DEFAULT_ROS_DISTRO = 'jazzy'

_FOOTER_SIZE = 1 + 8 + 8 + 8 + 4
_MESSAGE_HEADER = struct.Struct('<HIQQ')
_RECORD_HEADER = struct.Struct('<BQ')


class BagError(ValueError):
    """A bag cannot be written or read as asked (the message names the file or topic)."""


# -- YAML in yaml-cpp's block style ---------------------------------------------------------

_PLAIN_RE = re.compile(r'[A-Za-z0-9_/]([A-Za-z0-9_/.\- ]*[A-Za-z0-9_/.\-])?')


@functools.lru_cache(maxsize=4096)
def _yaml_str(text):
    """Return ``text`` as a YAML scalar: plain when unambiguous, else double-quoted."""
    if _PLAIN_RE.fullmatch(text):
        try:
            if yaml.safe_load(text) == text:
                return text
        except yaml.YAMLError:
            pass
    out = []
    for ch in text:
        code = ord(ch)
        if ch in '"\\':
            out.append('\\' + ch)
        elif ch == '\n':
            out.append('\\n')
        elif ch == '\t':
            out.append('\\t')
        elif ch.isprintable():
            out.append(ch)
        elif code < 0x100:
            out.append(f'\\x{code:02x}')
        elif code < 0x10000:
            out.append(f'\\u{code:04x}')
        else:
            out.append(f'\\U{code:08x}')
    return '"' + ''.join(out) + '"'


def _yaml_scalar(value):
    """Return the YAML text of a scalar, an empty list/map, or None (``~``)."""
    if value is None:
        return '~'
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return _yaml_str(value)
    if isinstance(value, (list, tuple)) and not value:
        return '[]'
    if isinstance(value, dict) and not value:
        return '{}'
    raise TypeError(f'cannot write {type(value).__name__} to YAML')


def _is_block(value):
    """Return True if ``value`` is written as an indented block (non-empty map or list)."""
    return isinstance(value, (dict, list, tuple)) and bool(value)


def _yaml_lines(node, indent):
    """Return the lines of ``node`` in yaml-cpp block style, nested ``indent`` spaces."""
    pad = ' ' * indent
    lines = []
    if isinstance(node, dict):
        for key, value in node.items():
            if _is_block(value):
                lines.append(f'{pad}{_yaml_scalar(key)}:')
                lines.extend(_yaml_lines(value, indent + 2))
            else:
                lines.append(f'{pad}{_yaml_scalar(key)}: {_yaml_scalar(value)}')
    elif isinstance(node, (list, tuple)):
        for item in node:
            if _is_block(item):
                sub = _yaml_lines(item, indent + 2)
                lines.append(f'{pad}- {sub[0][indent + 2:]}')
                lines.extend(sub[1:])
            else:
                lines.append(f'{pad}- {_yaml_scalar(item)}')
    else:
        lines.append(pad + _yaml_scalar(node))
    return lines


def yaml_dump(node):
    """Return ``node`` as YAML text the way yaml-cpp's ``YAML::Dump`` writes it (no final EOL)."""
    if not _is_block(node):
        return _yaml_scalar(node)
    return '\n'.join(_yaml_lines(node, 0))


# -- QoS --------------------------------------------------------------------------------------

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
            loaded = yaml.safe_load(qos) if qos.strip() else []
        except yaml.YAMLError as exc:
            raise BagError(f'offered_qos_profiles is not valid YAML: {exc}') from None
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
    return yaml_dump(normalize_qos(qos))


# -- message definitions ----------------------------------------------------------------------

_TYPE_RE = re.compile(r'([a-zA-Z0-9_]+)/(?:msg/)?([a-zA-Z0-9_]+)')
_ROS_TYPE_RE = re.compile(r'[a-zA-Z0-9_]+/msg/[a-zA-Z0-9_]+')
_FIELD_TYPE_RE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_PRIMITIVES = frozenset({'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16',
                         'uint16', 'int32', 'uint32', 'int64', 'uint64', 'string'})
_MAX_DEPTH = 64


def _share_dirs():
    """Return the ``share`` directories searched for .msg files (AMENT_PREFIX_PATH, sys.prefix)."""
    dirs = []
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix:
            dirs.append(str(Path(prefix) / 'share'))
    dirs.append(str(Path(sys.prefix) / 'share'))
    return tuple(dict.fromkeys(dirs))


def _split_type(type_name):
    """Return (package, name) of ``pkg/msg/Type`` or ``pkg/Type``; BagError otherwise."""
    match = _TYPE_RE.fullmatch(type_name) if isinstance(type_name, str) else None
    if not match:
        raise BagError(f'message type {type_name!r} is not of the form pkg/msg/Type')
    return match.group(1), match.group(2)


def _interface_file(type_name, suffix, share_dirs):
    """Return the first ``<share>/<pkg>/msg/<Type><suffix>`` that exists, or None."""
    pkg, name = _split_type(type_name)
    for share in share_dirs:
        path = Path(share) / pkg / 'msg' / (name + suffix)
        if path.is_file():
            return path
    return None


def _msg_dependencies(text, package):
    """Return the sorted non-primitive field types of .msg ``text`` (rosbag2's regex)."""
    deps = set()
    for match in _FIELD_TYPE_RE.finditer(text):
        field_type = match.group(1)
        if field_type in _PRIMITIVES:
            continue
        deps.add(field_type if '/' in field_type else f'{package}/{field_type}')
    return sorted(deps)


@functools.lru_cache(maxsize=512)
def _full_definition(type_name, share_dirs):
    """Return the complete message definition of ``type_name`` found under ``share_dirs``."""
    seen = set()

    def _append(dep_type, depth):
        if depth <= 0:
            raise BagError(f'{type_name}: definition nests deeper than {_MAX_DEPTH} levels')
        path = _interface_file(dep_type, '.msg', share_dirs)
        if path is None:
            pkg, name = _split_type(dep_type)
            where = type_name if dep_type == type_name else f'{type_name} (needs {dep_type})'
            raise BagError(f'no message definition for {where}: {pkg}/msg/{name}.msg not found '
                           f'in {", ".join(share_dirs)}')
        text = path.read_bytes().decode('utf-8')
        parts = [text]
        for dep in _msg_dependencies(text, _split_type(dep_type)[0]):
            if dep not in seen:
                seen.add(dep)
                parts.append(f'\n{SEPARATOR}\nMSG: {dep}\n')
                parts.append(_append(dep, depth - 1))
        return ''.join(parts)

    return _append(type_name, _MAX_DEPTH)


def message_definition(type_name):
    """Return the rosbag2 schema text (encoding ros2msg) of an installed message type.

    As rosbag2's LocalMessageDefinitionSource: the raw ``<Type>.msg`` followed, for each
    dependency (sorted, depth-first, each once), by a newline, 80 ``=``, ``MSG: pkg/Type`` (spelled
    as in the field) and that type's raw .msg text.  Raises BagError if a .msg file is missing.
    """
    _split_type(type_name)
    return _full_definition(type_name, _share_dirs())


def type_description_hash(type_name):
    """Return the ``RIHS01_<hex>`` hash of an installed message type ('' if not installed).

    Read from the ``<Type>.json`` type description installed next to the .msg file; rosbag2's
    recorder stores the publisher's hash of this form as ``topic_type_hash``.
    """
    pkg, name = _split_type(type_name)
    path = _interface_file(type_name, '.json', _share_dirs())
    if path is None:
        return ''
    try:
        hashes = json.loads(path.read_text(encoding='utf-8')).get('type_hashes', [])
    except (OSError, ValueError):
        return ''
    full = f'{pkg}/msg/{name}'
    return next((h.get('hash_string', '') for h in hashes if h.get('type_name') == full), '')


@functools.lru_cache(maxsize=256)
def message_class(type_name):
    """Return the rclpy message class of ``pkg/msg/Type`` (imports ``pkg.msg``)."""
    pkg, name = _split_type(type_name)
    try:
        return getattr(importlib.import_module(f'{pkg}.msg'), name)
    except (ImportError, AttributeError) as exc:
        raise BagError(f'message type {type_name} is not importable: {exc}') from None


def _type_name_of(msg):
    """Return ``pkg/msg/Type`` of an rclpy message instance, or None if it cannot tell."""
    cls = type(msg)
    parts = cls.__module__.split('.')
    if len(parts) >= 2 and parts[1] == 'msg':
        return f'{parts[0]}/msg/{cls.__name__}'
    return None


# -- metadata ---------------------------------------------------------------------------------

def _times(count, start, end):
    """Return the rosbag2 (duration, starting_time) maps; no messages -> (0, int64 max)."""
    if count and start is not None:
        return {'nanoseconds': end - start}, {'nanoseconds_since_epoch': start}
    return {'nanoseconds': 0}, {'nanoseconds_since_epoch': INT64_MAX}


def _topic_metadata(name, type_name, qos, type_hash):
    """Return one v9 ``topic_metadata`` map (keys in rosbag2's encode order)."""
    return {'name': name, 'type': type_name, 'serialization_format': MESSAGE_ENCODING,
            'offered_qos_profiles': [dict(q) for q in qos], 'type_description_hash': type_hash}


def _bag_metadata(topics, files, custom_data, ros_distro):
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


def metadata_yaml(metadata):
    """Return the metadata.yaml text for a BagMetadata map (as rosbag2's MetadataIo)."""
    return yaml_dump({'rosbag2_bagfile_information': metadata})


def read_metadata(bag_dir):
    """Return the ``rosbag2_bagfile_information`` map of ``<bag_dir>/metadata.yaml``."""
    path = Path(bag_dir) / METADATA_FILE
    try:
        loaded = yaml.safe_load(path.read_text(encoding='utf-8'))
    except OSError as exc:
        raise BagError(f'{path}: cannot read: {exc.strerror}') from None
    except yaml.YAMLError as exc:
        raise BagError(f'{path}: not valid YAML: {exc}') from None
    if not isinstance(loaded, dict) or not isinstance(
            loaded.get('rosbag2_bagfile_information'), dict):
        raise BagError(f'{path}: no rosbag2_bagfile_information mapping')
    return loaded['rosbag2_bagfile_information']


def _write_text_atomic(path, text, fsync):
    """Write ``text`` to ``path`` via a temporary file and rename (never half-written)."""
    tmp = path.with_name(path.name + '.tmp')
    with open(tmp, 'w', encoding='utf-8') as out:
        out.write(text)
        if fsync:
            out.flush()
            os.fsync(out.fileno())
    os.replace(tmp, path)


def _default_distro(ros_distro):
    """Return ``ros_distro``, else $ROS_DISTRO, else 'jazzy'."""
    return ros_distro or os.environ.get('ROS_DISTRO') or DEFAULT_ROS_DISTRO


def _check_time(value, what):
    """Return ``value`` as int nanoseconds in [0, 2**63); BagError otherwise."""
    try:
        ns = operator.index(value)
    except TypeError:
        raise BagError(f'{what} must be integer nanoseconds, got {value!r}') from None
    if not 0 <= ns <= INT64_MAX:
        raise BagError(f'{what} must be in [0, 2**63) ns, got {ns}')
    return ns


# -- writer -----------------------------------------------------------------------------------

_MESSAGE_HEAD = struct.Struct('<BQHIQQ')   # opcode, length, channel, sequence, log, publish
_OP_MESSAGE = 0x05


def _record_bytes(record):
    """Return the serialised bytes of one mcap record object."""
    builder = RecordBuilder()
    record.write(builder)
    return builder.end()


@dataclasses.dataclass
class _WriterTopic:
    """State of one topic in a BagWriter."""

    channel: Channel
    type_name: str
    qos: list
    type_hash: str
    count: int = 0
    flushed: int = 0


@dataclasses.dataclass
class _Span:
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


class BagWriter:
    """Write a rosbag2 bag directory (metadata v9, one uncompressed chunked MCAP file).

    ``flush_period_s`` (wall time) closes the open chunk on the next write once that much time
    has passed since its first record; None disables it.  ``fsync=True`` also fsyncs every
    completed chunk and metadata.yaml.  Every public method takes an internal lock, so callbacks
    of a multi-threaded executor may write concurrently.
    """

    def __init__(self, bag_dir, *, chunk_size=DEFAULT_CHUNK_SIZE, flush_period_s=1.0,
                 ros_distro=None, custom_data=None, fsync=False):
        if isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size <= 0:
            raise BagError(f'chunk_size must be a positive int (bytes), got {chunk_size!r}')
        if flush_period_s is not None and not flush_period_s > 0:
            raise BagError(f'flush_period_s must be > 0 or None, got {flush_period_s!r}')
        custom_data = dict(custom_data or {})
        if not all(isinstance(k, str) and isinstance(v, str) for k, v in custom_data.items()):
            raise BagError('custom_data must map str to str')
        self.path = Path(bag_dir)
        if self.path.exists() and (not self.path.is_dir() or any(self.path.iterdir())):
            raise BagError(f'{self.path}: exists and is not an empty directory, not overwriting')
        self.path.mkdir(parents=True, exist_ok=True)
        self.mcap_path = self.path / f'{self.path.resolve().name}_0.mcap'
        self.metadata_path = self.path / METADATA_FILE
        self._chunk_size = chunk_size
        self._flush_period = flush_period_s
        self._yaml_period = flush_period_s or 1.0
        self._fsync = bool(fsync)
        self._custom_data = custom_data
        self._ros_distro = _default_distro(ros_distro)
        self._lock = threading.Lock()
        self._topics = {}
        self._schemas = {}
        self._msg_types = {}
        self._chunk = RecordBuilder()
        self._chunk_opened = None
        self._chunk_index = {}
        self._chunk_span = _Span()
        self._chunk_counts = {}
        self._flushed = _Span()
        self._chunk_indexes = []
        self._metadata_indexes = []
        self._yaml_written = 0.0
        self._closed = False
        self._file = open(self.mcap_path, 'xb')
        self._pos = 0
        try:
            self._write_raw(MAGIC + _record_bytes(Header(PROFILE, LIBRARY)))
            self._write_metadata_record()
            self._sync()
            self._write_metadata_yaml()
        except BaseException:
            self._file.close()
            raise

    # -- public API ---------------------------------------------------------------------------
    @property
    def closed(self):
        """True once :meth:`close` has run."""
        return self._closed

    @property
    def message_count(self):
        """Number of messages written so far (int)."""
        return self._flushed.count + self._chunk_span.count

    @property
    def flushed_message_count(self):
        """Number of messages in completed chunks handed to the OS (survive SIGKILL)."""
        return self._flushed.count

    @property
    def topics(self):
        """Names of the topics added so far, in order (list of str)."""
        return list(self._topics)

    def add_topic(self, name, type_name, qos=None, type_hash='', *, definition=None):
        """Create topic ``name`` of ``type_name`` (``pkg/msg/Type``); returns nothing.

        ``qos``: see :func:`normalize_qos` (None -> :data:`DEFAULT_QOS`).  ``type_hash``:
        ``RIHS01_<64 hex>`` or ''.  ``definition``: schema text to store instead of the one
        built from the installed .msg files.  Adding an identical topic again is a no-op.
        """
        with self._lock:
            self._check_open()
            if not isinstance(name, str) or not name.startswith('/'):
                raise BagError(f'{self.mcap_path}: topic name must start with "/", got {name!r}')
            if not isinstance(type_name, str) or not _ROS_TYPE_RE.fullmatch(type_name):
                raise BagError(f'{self.mcap_path}: topic {name}: type must be pkg/msg/Type, '
                               f'got {type_name!r}')
            profiles = normalize_qos(qos)
            if not isinstance(type_hash, str) or (
                    type_hash and not re.fullmatch(r'RIHS01_[0-9a-f]{64}', type_hash)):
                raise BagError(f'topic {name}: type_hash must be "RIHS01_<64 hex>" or "", '
                               f'got {type_hash!r}')
            old = self._topics.get(name)
            if old is not None:
                if (old.type_name, old.qos, old.type_hash) == (type_name, profiles, type_hash):
                    return
                raise BagError(f'{self.mcap_path}: topic {name} exists already as '
                               f'{old.type_name} with other QoS or type hash')
            if definition is None:
                schema = self._schemas.get(type_name)
                definition = (schema.data.decode() if schema is not None
                              else message_definition(type_name))
            if not isinstance(definition, str):
                raise BagError(f'topic {name}: definition must be str')
            self._add_topic(name, type_name, profiles, type_hash, SCHEMA_ENCODING, definition)
            self._write_metadata_yaml()

    def write(self, topic, data, log_time_ns, publish_time_ns=None):
        """Write one already-serialised CDR message; returns nothing.

        ``log_time_ns``: receive time, ``publish_time_ns``: send time (default: receive time),
        both int nanoseconds.  Any order of log times is accepted.
        """
        with self._lock:
            self._check_open()
            entry = self._topic(topic)
            if not isinstance(data, (bytes, bytearray, memoryview)):
                raise BagError(f'topic {topic}: data must be serialised bytes, got '
                               f'{type(data).__name__} (use write_msg for message objects)')
            log_time = (log_time_ns if type(log_time_ns) is int and 0 <= log_time_ns <= INT64_MAX
                        else _check_time(log_time_ns, 'log_time_ns'))
            if publish_time_ns is None:
                publish_time = log_time
            elif type(publish_time_ns) is int and 0 <= publish_time_ns <= INT64_MAX:
                publish_time = publish_time_ns
            else:
                publish_time = _check_time(publish_time_ns, 'publish_time_ns')
            self._append(entry, data if type(data) is bytes else bytes(data), log_time,
                         publish_time)

    def write_msg(self, topic, msg, log_time_ns, publish_time_ns=None):
        """Serialise ``msg`` with rclpy and write it (see :meth:`write`); returns nothing."""
        with self._lock:
            self._check_open()
            entry = self._topic(topic)
        msg_type = self._msg_types.get(type(msg))
        if msg_type is None:
            msg_type = self._msg_types.setdefault(type(msg), _type_name_of(msg) or '')
        if msg_type and msg_type != entry.type_name:
            raise BagError(f'topic {topic} has type {entry.type_name}, got a {msg_type}')
        from rclpy.serialization import serialize_message
        self.write(topic, serialize_message(msg), log_time_ns, publish_time_ns)

    def flush(self):
        """Close the open chunk and hand everything to the OS now; returns nothing."""
        with self._lock:
            self._check_open()
            self._close_chunk()
            self._sync()
            self._write_metadata_yaml()

    def close(self):
        """Finish the MCAP (summary, statistics, footer), write metadata.yaml; returns nothing."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            try:
                # rosbag2 order: the final rosbag2 record goes out before the last chunk
                self._write_metadata_record(final=True)
                self._close_chunk(snapshot=False)
                self._write_raw(_record_bytes(DataEnd(0)))
                self._write_raw(self._summary_and_footer())
                self._sync()
            finally:
                self._file.close()
            self._write_metadata_yaml()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __repr__(self):
        state = 'closed' if self._closed else 'open'
        return f'<BagWriter {self.path} {state}, {self.message_count} messages>'

    # -- internals (lock held) ----------------------------------------------------------------
    def _check_open(self):
        if self._closed:
            raise BagError(f'{self.mcap_path}: bag writer is closed')

    def _topic(self, topic):
        entry = self._topics.get(topic)
        if entry is None:
            raise BagError(f'{self.mcap_path}: topic {topic!r} was not added '
                           f'(known: {", ".join(self._topics) or "none"})')
        return entry

    def _add_topic(self, name, type_name, qos, type_hash, encoding, definition):
        schema = self._schemas.get(type_name)
        data = definition.encode('utf-8')
        if schema is None:
            schema = Schema(id=len(self._schemas) + 1, data=data, encoding=encoding,
                            name=type_name)
            self._schemas[type_name] = schema
            self._to_chunk(schema)
        elif (schema.encoding, schema.data) != (encoding, data):
            raise BagError(f'{self.mcap_path}: type {type_name} already has another schema')
        channel = Channel(id=len(self._topics) + 1, topic=name,
                          message_encoding=MESSAGE_ENCODING, schema_id=schema.id,
                          metadata={'offered_qos_profiles': qos_profiles_yaml(qos),
                                    'topic_type_hash': type_hash})
        self._topics[name] = _WriterTopic(channel, type_name, qos, type_hash)
        self._to_chunk(channel)

    def _to_chunk(self, record):
        if self._chunk.count == 0:
            self._chunk_opened = time.monotonic()
        record.write(self._chunk)

    def _append(self, entry, data, log_time, publish_time):
        channel_id = entry.channel.id
        offset = self._chunk.count
        if offset == 0:
            self._chunk_opened = time.monotonic()
        # the Message record packed in one go (mcap's Message.write, ~10x cheaper)
        self._chunk.write(_MESSAGE_HEAD.pack(_OP_MESSAGE, 22 + len(data), channel_id, 0,
                                             log_time, publish_time))
        self._chunk.write(data)
        self._chunk_index.setdefault(channel_id, []).append((log_time, offset))
        self._chunk_counts[channel_id] = self._chunk_counts.get(channel_id, 0) + 1
        span = self._chunk_span            # inlined _Span.add: this is the hot path
        span.count += 1
        if span.start is None or log_time < span.start:
            span.start = log_time
        if span.end is None or log_time > span.end:
            span.end = log_time
        entry.count += 1
        if self._chunk.count >= self._chunk_size or (
                self._flush_period is not None
                and time.monotonic() - self._chunk_opened >= self._flush_period):
            self._close_chunk()

    def _close_chunk(self, snapshot=True):
        """Write the open chunk with its message indexes in one OS write (if non-empty)."""
        if self._chunk.count == 0:
            return
        records = self._chunk.end()
        span = self._chunk_span
        start, end = (span.start, span.end) if span.count else (0, 0)
        builder = RecordBuilder()
        Chunk(compression='', data=records, message_start_time=start, message_end_time=end,
              uncompressed_crc=0, uncompressed_size=len(records)).write(builder)
        chunk_length = builder.count
        chunk_offset = self._pos
        index_offsets = {}
        for channel_id in sorted(self._chunk_index):
            index_offsets[channel_id] = chunk_offset + builder.count
            MessageIndex(channel_id, self._chunk_index[channel_id]).write(builder)
        blob = builder.end()
        self._write_raw(blob)
        self._sync()
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=start, message_end_time=end, chunk_start_offset=chunk_offset,
            chunk_length=chunk_length, message_index_offsets=index_offsets,
            message_index_length=len(blob) - chunk_length, compression='',
            compressed_size=len(records), uncompressed_size=len(records)))
        for entry in self._topics.values():
            entry.flushed += self._chunk_counts.get(entry.channel.id, 0)
        self._flushed.merge(span)
        self._chunk_index = {}
        self._chunk_counts = {}
        self._chunk_span = _Span()
        self._chunk_opened = None
        if snapshot and time.monotonic() - self._yaml_written >= self._yaml_period:
            self._write_metadata_yaml()

    def _total_span(self):
        """Span of every message written: on disk plus the open chunk."""
        total = _Span()
        total.merge(self._flushed)
        total.merge(self._chunk_span)
        return total

    def _write_raw(self, data):
        self._file.write(data)
        self._pos += len(data)

    def _sync(self):
        self._file.flush()
        if self._fsync:
            os.fsync(self._file.fileno())

    def _metadata(self, final):
        """BagMetadata of everything written (final) or of what is on disk already."""
        span = self._total_span() if final else self._flushed
        topics = [(_topic_metadata(name, t.type_name, t.qos, t.type_hash),
                   t.count if final else t.flushed) for name, t in self._topics.items()]
        files = [(self.mcap_path.name, span.count, span.start, span.end)]
        return _bag_metadata(topics, files, self._custom_data, self._ros_distro)

    def _write_metadata_record(self, final=False):
        metadata = Metadata(name=METADATA_RECORD, metadata={
            'serialized_metadata': yaml_dump(self._metadata(final=final))})
        data = _record_bytes(metadata)
        self._metadata_indexes.append(MetadataIndex(offset=self._pos, length=len(data),
                                                    name=METADATA_RECORD))
        self._write_raw(data)

    def _write_metadata_yaml(self):
        text = metadata_yaml(self._metadata(final=self._closed))
        _write_text_atomic(self.metadata_path, text, self._fsync)
        self._yaml_written = time.monotonic()

    def _summary_and_footer(self):
        """Return summary section + footer + magic bytes (libmcap group order and offsets)."""
        summary_start = self._pos
        builder = RecordBuilder()
        groups = []

        def _group(opcode, records):
            begin = builder.count
            for record in records:
                record.write(builder)
            if builder.count > begin:
                groups.append(SummaryOffset(group_opcode=opcode,
                                            group_start=summary_start + begin,
                                            group_length=builder.count - begin))

        channel_counts = {t.channel.id: t.count for t in self._topics.values() if t.count}
        statistics = Statistics(
            message_count=self._total_span().count, schema_count=len(self._schemas),
            channel_count=len(self._topics), attachment_count=0,
            metadata_count=len(self._metadata_indexes), chunk_count=len(self._chunk_indexes),
            message_start_time=self._total_span().start or 0,
            message_end_time=self._total_span().end or 0,
            channel_message_counts=dict(sorted(channel_counts.items())))
        _group(Opcode.SCHEMA, self._schemas.values())
        _group(Opcode.CHANNEL, [t.channel for t in self._topics.values()])
        _group(Opcode.STATISTICS, [statistics])
        _group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        _group(Opcode.METADATA_INDEX, self._metadata_indexes)
        summary_offset_start = summary_start + builder.count
        for offset in groups:
            offset.write(builder)
        summary = builder.end()
        crc = zlib.crc32(summary)
        crc = zlib.crc32(struct.pack('<BQQQ', Opcode.FOOTER, 20, summary_start,
                                     summary_offset_start), crc)
        footer = Footer(summary_start=summary_start, summary_offset_start=summary_offset_start,
                        summary_crc=crc)
        return summary + _record_bytes(footer) + MAGIC


# -- reader -----------------------------------------------------------------------------------

class TopicInfo(NamedTuple):
    """One topic of a bag: name, type, message count, offered QoS (list of v9 maps)."""

    name: str
    type: str
    message_count: int
    offered_qos_profiles: list


class BagMessage(NamedTuple):
    """One serialised message; times in int nanoseconds."""

    topic: str
    type_name: str
    data: bytes
    log_time_ns: int
    publish_time_ns: int


class DecodedMessage(NamedTuple):
    """One message deserialised with rclpy; times in int nanoseconds."""

    topic: str
    type_name: str
    msg: object
    log_time_ns: int
    publish_time_ns: int


@dataclasses.dataclass(frozen=True)
class RecoveryInfo:
    """What a BagReader could read: messages, chunks, per-topic counts and bytes used."""

    complete: bool
    messages: int
    chunks: int
    topics: dict
    valid_bytes: int
    file_bytes: int

    @property
    def dropped_bytes(self):
        """Bytes at the end of the file(s) that could not be used (int)."""
        return self.file_bytes - self.valid_bytes


class _Corrupt(Exception):
    """A complete record whose contents make no sense."""


@dataclasses.dataclass
class _ChunkRef:
    """Where a chunk's records are and which channels it holds (None: unknown)."""

    start: int
    end: int
    data_offset: int
    data_size: int
    compression: str
    uncompressed_size: int
    channel_ids: frozenset | None
    loose: list | None = None


@dataclasses.dataclass
class _McapFile:
    """Everything read from one MCAP file."""

    path: Path
    size: int
    profile: str = ''
    library: str = ''
    schemas: dict = dataclasses.field(default_factory=dict)
    channels: dict = dataclasses.field(default_factory=dict)
    chunks: list = dataclasses.field(default_factory=list)
    counts: dict = dataclasses.field(default_factory=dict)
    span: _Span = dataclasses.field(default_factory=_Span)
    rosbag2: dict | None = None
    complete: bool = False
    valid_bytes: int = 0
    statistics: Statistics | None = None


@dataclasses.dataclass
class _Summary:
    """Records of a valid summary section."""

    start: int
    schemas: dict = dataclasses.field(default_factory=dict)
    channels: dict = dataclasses.field(default_factory=dict)
    statistics: Statistics | None = None
    chunk_indexes: list = dataclasses.field(default_factory=list)
    metadata_indexes: list = dataclasses.field(default_factory=list)


@dataclasses.dataclass
class _ReaderTopic:
    """A topic as merged from channels and metadata.yaml."""

    name: str
    type_name: str
    qos: list
    type_hash: str
    encoding: str | None
    definition: str | None
    count: int = 0


def _stream(data):
    return ReadDataStream(io.BytesIO(data))


def _inner_records(buf):
    """Yield (opcode, body start, body end) of the records in ``buf``; _Corrupt on overrun."""
    pos, size = 0, len(buf)
    while pos < size:
        if pos + 9 > size:
            raise _Corrupt(f'record header overruns chunk at {pos}')
        opcode, length = _RECORD_HEADER.unpack_from(buf, pos)
        end = pos + 9 + length
        if end > size:
            raise _Corrupt(f'record of {length} bytes overruns chunk at {pos}')
        yield opcode, pos + 9, end
        pos = end


def _decompress(data, compression, size):
    """Return the records of a chunk (uncompressed, lz4 or zstd)."""
    if compression == '':
        raw = data
    elif compression == 'lz4':
        import lz4.frame
        raw = lz4.frame.decompress(data)
    elif compression == 'zstd':
        import zstandard
        raw = zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    else:
        raise _Corrupt(f'unsupported chunk compression {compression!r}')
    if len(raw) != size:
        raise _Corrupt(f'chunk holds {len(raw)} bytes, header says {size}')
    return raw


def _opname(opcode):
    try:
        return Opcode(opcode).name
    except ValueError:
        return f'opcode 0x{opcode:02x}'


def _parse_rosbag2_record(record, where, warnings):
    """Return the BagMetadata map of a ``rosbag2`` Metadata record (None if unreadable)."""
    text = record.metadata.get('serialized_metadata')
    if text is None:
        return None
    try:
        loaded = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        warnings.append(f'{where}: rosbag2 metadata record is not valid YAML: {exc}')
        return None
    return loaded if isinstance(loaded, dict) else None


class BagReader:
    """Read a rosbag2 MCAP bag (directory or bare .mcap), finalised or killed mid-write.

    A finalised file is read through its summary; a file without a valid summary (SIGKILL) is
    scanned from the start, keeping every complete chunk and stopping at the first incomplete
    record: see :attr:`recovered` and :attr:`warnings`.  ``scan=True`` always scans (re-counts).
    """

    def __init__(self, path, *, scan=False):
        self.path = Path(path)
        #: problems met while reading (list of str); truncation is reported here, not raised
        self.warnings = []
        #: metadata.yaml's rosbag2_bagfile_information map (None for a bare .mcap)
        self.metadata = None
        self.files = self._resolve_files()
        self._files = [self._load(p, scan) for p in self.files]
        self._topics = self._merge_topics()
        self.recovered = RecoveryInfo(
            complete=all(f.complete for f in self._files),
            messages=sum(t.count for t in self._topics.values()),
            chunks=sum(1 for f in self._files for c in f.chunks if c.loose is None),
            topics={t.name: t.count for t in self._topics.values()},
            valid_bytes=sum(f.valid_bytes for f in self._files),
            file_bytes=sum(f.size for f in self._files))

    # -- public API ---------------------------------------------------------------------------
    @property
    def message_count(self):
        """Number of readable messages (int)."""
        return self.recovered.messages

    @property
    def start_time_ns(self):
        """First log time in int ns (None without messages)."""
        return self._span().start

    @property
    def end_time_ns(self):
        """Last log time in int ns (None without messages)."""
        return self._span().end

    @property
    def embedded_metadata(self):
        """The last ``rosbag2`` metadata record of the MCAP file(s) as a map (or None)."""
        found = [f.rosbag2 for f in self._files if f.rosbag2]
        return found[-1] if found else None

    def topics(self):
        """Return the topics as a list of TopicInfo(name, type, message count, QoS list)."""
        return [TopicInfo(t.name, t.type_name, t.count, [dict(q) for q in t.qos])
                for t in self._topics.values()]

    def type_hashes(self):
        """Return {topic: RIHS01 type hash or ''}."""
        return {t.name: t.type_hash for t in self._topics.values()}

    def definitions(self):
        """Return {type name: (schema encoding, schema text)} as stored in the bag."""
        return {t.type_name: (t.encoding, t.definition) for t in self._topics.values()
                if t.definition is not None}

    def messages(self, topics=None):
        """Yield BagMessage(topic, type, data, log_time_ns, publish_time_ns) in log-time order.

        ``topics``: a topic name or an iterable of names (None: all); unknown names raise
        BagError at once.
        """
        return self._iter_messages(self._wanted(topics))

    def read_msgs(self, topics=None):
        """Yield DecodedMessage(topic, type, msg, log_time_ns, publish_time_ns) (rclpy)."""
        from rclpy.serialization import deserialize_message
        messages = self.messages(topics)
        return (DecodedMessage(m.topic, m.type_name,
                               deserialize_message(m.data, message_class(m.type_name)),
                               m.log_time_ns, m.publish_time_ns) for m in messages)

    def _iter_messages(self, wanted):
        heap = []
        for file_no, mfile in enumerate(self._files):
            targets = {cid: (ch.topic, self._schema_name(mfile, ch))
                       for cid, ch in mfile.channels.items() if ch.topic in wanted}
            if not targets:
                continue
            for chunk_no, ref in enumerate(mfile.chunks):
                if ref.channel_ids is not None and not ref.channel_ids & targets.keys():
                    continue
                heap.append((ref.start, 0, (file_no, chunk_no), (mfile, ref, targets)))
        heapq.heapify(heap)
        while heap:
            log_time, kind, key, payload = heapq.heappop(heap)
            if kind == 1:
                yield payload
                continue
            mfile, ref, targets = payload
            for n, (log, cid, pub, data) in enumerate(self._chunk_messages(mfile, ref)):
                if cid in targets:
                    topic, type_name = targets[cid]
                    heapq.heappush(heap, (log, 1, key + (n,),
                                          BagMessage(topic, type_name, data, log, pub)))

    def statistics_mismatches(self):
        """Return differences (list of str) between each file's Statistics and the data read.

        Meaningful with ``scan=True``, where the counts come from the records themselves.
        """
        problems = []
        for mfile in self._files:
            stats = mfile.statistics
            if stats is None:
                continue
            counted = {cid: n for cid, n in mfile.counts.items() if n}
            stated = {cid: n for cid, n in stats.channel_message_counts.items() if n}
            if stats.message_count != mfile.span.count:
                problems.append(f'{mfile.path.name}: Statistics message_count '
                                f'{stats.message_count}, records {mfile.span.count}')
            elif stated != counted:
                problems.append(f'{mfile.path.name}: Statistics per-channel counts {stated}, '
                                f'records {counted}')
            if mfile.span.count and (stats.message_start_time, stats.message_end_time) != (
                    mfile.span.start, mfile.span.end):
                problems.append(f'{mfile.path.name}: Statistics time range '
                                f'{stats.message_start_time}..{stats.message_end_time}, records '
                                f'{mfile.span.start}..{mfile.span.end}')
        return problems

    def bag_metadata(self):
        """Return the v9 BagMetadata map describing what was read (counts from the data)."""
        source = self.metadata or self.embedded_metadata or {}
        topics = [(_topic_metadata(t.name, t.type_name, t.qos, t.type_hash), t.count)
                  for t in self._topics.values()]
        files = [(f.path.name, f.span.count, f.span.start, f.span.end) for f in self._files]
        custom = source.get('custom_data') if isinstance(source.get('custom_data'), dict) else {}
        distro = source.get('ros_distro') if isinstance(source.get('ros_distro'), str) else ''
        return _bag_metadata(topics, files, custom, distro or _default_distro(None))

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return None

    def __repr__(self):
        return (f'<BagReader {self.path}: {self.recovered.messages} messages, '
                f'{len(self._topics)} topics, complete={self.recovered.complete}>')

    # -- opening ------------------------------------------------------------------------------
    def _resolve_files(self):
        path = self.path
        if path.is_file():
            return [path]
        if not path.is_dir():
            raise BagError(f'{path}: no such bag directory or .mcap file')
        if (path / METADATA_FILE).is_file():
            try:
                self.metadata = read_metadata(path)
            except BagError as exc:
                self.warnings.append(f'{exc}; using the .mcap files of the directory')
        if self.metadata is not None:
            storage = self.metadata.get('storage_identifier', STORAGE_IDENTIFIER)
            if storage != STORAGE_IDENTIFIER:
                raise BagError(f'{path}: storage {storage!r} is not supported (only mcap)')
            names = self.metadata.get('relative_file_paths') or []
            files = [path / PurePath(str(n)).name for n in names]
            missing = [str(f) for f in files if not f.is_file()]
            if missing:
                raise BagError(f'{path}: files listed in metadata.yaml are missing: {missing}')
            if files:
                return files
        else:
            self.warnings.append(f'{path}: no metadata.yaml, reading the .mcap files')
        files = sorted(path.glob('*.mcap'), key=_split_index)
        if not files:
            raise BagError(f'{path}: bag directory holds no .mcap file')
        return files

    def _load(self, path, scan):
        mfile = _McapFile(path=path, size=path.stat().st_size)
        data_start = self._read_header(mfile)
        if data_start is None:
            return mfile
        summary = self._read_summary(mfile, data_start)
        if summary is not None and not scan and self._use_summary(mfile, summary):
            mfile.complete = True
            mfile.valid_bytes = mfile.size
            return mfile
        mfile.statistics = summary.statistics if summary is not None else None
        reached_end = self._scan(mfile, data_start)
        mfile.complete = reached_end and summary is not None
        if reached_end and summary is None:
            self.warnings.append(f'{mfile.path}: all data present but the summary/footer is '
                                 'missing or damaged (writer did not finish)')
        if mfile.complete:
            mfile.valid_bytes = mfile.size
        return mfile

    def _read_header(self, mfile):
        """Check magic and Header; return the offset after it (None if truncated there)."""
        with open(mfile.path, 'rb') as f:
            head = f.read(8 + 9)
            if head[:8] != MAGIC:
                if len(head) < 8 and MAGIC.startswith(head):
                    self.warnings.append(f'{mfile.path}: truncated to {len(head)} bytes, '
                                         'no records')
                    return None
                raise BagError(f'{mfile.path}: not an MCAP file (bad magic {head[:8]!r})')
            mfile.valid_bytes = 8
            if len(head) < 17:
                self.warnings.append(f'{mfile.path}: truncated inside the Header record')
                return None
            opcode, length = _RECORD_HEADER.unpack_from(head, 8)
            if opcode != Opcode.HEADER:
                raise BagError(f'{mfile.path}: corrupt MCAP, first record is '
                               f'{_opname(opcode)}, not Header')
            if 17 + length > mfile.size:
                self.warnings.append(f'{mfile.path}: truncated inside the Header record')
                return None
            try:
                header = Header.read(_stream(f.read(length)))
            except (McapError, struct.error, UnicodeDecodeError) as exc:
                raise BagError(f'{mfile.path}: corrupt MCAP Header: {exc}') from None
        mfile.profile, mfile.library = header.profile, header.library
        if header.profile != PROFILE:
            self.warnings.append(f'{mfile.path}: MCAP profile is {header.profile!r}, '
                                 f'not {PROFILE!r}')
        mfile.valid_bytes = 17 + length
        return 17 + length

    def _read_summary(self, mfile, data_start):
        """Return the valid summary of a finalised file, or None."""
        size = mfile.size
        if size < data_start + _FOOTER_SIZE + 8:
            return None
        with open(mfile.path, 'rb') as f:
            f.seek(size - _FOOTER_SIZE - 8)
            tail = f.read(_FOOTER_SIZE + 8)
            if tail[-8:] != MAGIC or tail[:9] != _RECORD_HEADER.pack(Opcode.FOOTER, 20):
                return None
            summary_start, offset_start, crc = struct.unpack_from('<QQI', tail, 9)
            footer_at = size - _FOOTER_SIZE - 8
            if summary_start == 0:
                return None
            if not data_start <= summary_start <= footer_at:
                self.warnings.append(f'{mfile.path}: footer points outside the file')
                return None
            f.seek(summary_start)
            data = f.read(footer_at - summary_start)
        if crc and zlib.crc32(tail[:25], zlib.crc32(data)) != crc:
            self.warnings.append(f'{mfile.path}: summary CRC mismatch, scanning the data')
            return None
        summary = _Summary(start=summary_start)
        try:
            for opcode, lo, hi in _inner_records(data):
                body = _stream(data[lo:hi])
                if opcode == Opcode.SCHEMA:
                    schema = Schema.read(body)
                    summary.schemas[schema.id] = schema
                elif opcode == Opcode.CHANNEL:
                    channel = Channel.read(body)
                    summary.channels[channel.id] = channel
                elif opcode == Opcode.STATISTICS:
                    summary.statistics = Statistics.read(body)
                elif opcode == Opcode.CHUNK_INDEX:
                    summary.chunk_indexes.append(ChunkIndex.read(body))
                elif opcode == Opcode.METADATA_INDEX:
                    summary.metadata_indexes.append(MetadataIndex.read(body))
        except (_Corrupt, McapError, struct.error, UnicodeDecodeError) as exc:
            self.warnings.append(f'{mfile.path}: unreadable summary ({exc}), scanning the data')
            return None
        return summary

    def _use_summary(self, mfile, summary):
        """Take schemas, channels, chunks and counts from the summary; False if incomplete."""
        stats = summary.statistics
        if stats is None:
            return False
        indexes = summary.chunk_indexes
        if stats.message_count and not indexes:
            return False
        if any(cid not in summary.channels for cid in stats.channel_message_counts):
            return False
        if any(ch.schema_id and ch.schema_id not in summary.schemas
               for ch in summary.channels.values()):
            return False
        with_indexes = any(ci.message_index_offsets for ci in indexes)
        chunks = []
        for ci in indexes:
            header = 8 + 8 + 8 + 4 + 4 + len(ci.compression.encode()) + 8
            data_offset = ci.chunk_start_offset + 9 + header
            if (ci.chunk_start_offset + ci.chunk_length > summary.start
                    or data_offset + ci.compressed_size > summary.start):
                return False
            ids = frozenset(ci.message_index_offsets) if with_indexes else None
            chunks.append(_ChunkRef(ci.message_start_time, ci.message_end_time, data_offset,
                                    ci.compressed_size, ci.compression, ci.uncompressed_size,
                                    ids))
        mfile.schemas, mfile.channels, mfile.chunks = summary.schemas, summary.channels, chunks
        mfile.statistics = stats
        mfile.counts = dict(stats.channel_message_counts)
        if stats.message_count:
            mfile.span = _Span(stats.message_count, stats.message_start_time,
                               stats.message_end_time)
        for mi in summary.metadata_indexes:
            if mi.name == METADATA_RECORD:
                self._read_metadata_at(mfile, mi)
        return True

    def _read_metadata_at(self, mfile, index):
        with open(mfile.path, 'rb') as f:
            f.seek(index.offset)
            data = f.read(index.length)
        try:
            opcode, length = _RECORD_HEADER.unpack_from(data)
            if opcode != Opcode.METADATA or length + 9 > len(data):
                raise _Corrupt('metadata index does not point at a Metadata record')
            record = Metadata.read(_stream(data[9:9 + length]))
        except (_Corrupt, McapError, struct.error, UnicodeDecodeError) as exc:
            self.warnings.append(f'{mfile.path}: unreadable rosbag2 metadata record: {exc}')
            return
        found = _parse_rosbag2_record(record, mfile.path, self.warnings)
        if found is not None:
            mfile.rosbag2 = found

    def _scan(self, mfile, pos):
        """Read records from ``pos`` on; return True if Data End was reached."""
        path, size = mfile.path, mfile.size
        loose = []
        reached_end = False
        with open(path, 'rb') as f:
            f.seek(pos)
            while True:
                head = f.read(9)
                if len(head) < 9:
                    where = 'inside a record header' if head else 'after the last record'
                    self.warnings.append(f'{path}: file ends at byte {pos + len(head)} {where},'
                                         ' without Data End/summary (writer did not finish)')
                    break
                opcode, length = _RECORD_HEADER.unpack(head)
                end = pos + 9 + length
                if end > size:
                    self.warnings.append(
                        f'{path}: {_opname(opcode)} record at byte {pos} is truncated '
                        f'({size - pos - 9} of {length} bytes); ignored with the rest')
                    break
                try:
                    self._scan_record(mfile, opcode, f.read(length), pos, loose)
                except (_Corrupt, McapError, struct.error, UnicodeDecodeError, ValueError,
                        RuntimeError, zlib.error) as exc:
                    self.warnings.append(f'{path}: corrupt {_opname(opcode)} record at byte '
                                         f'{pos} ({exc}); ignored with the rest')
                    break
                mfile.valid_bytes = pos = end
                if opcode in (Opcode.DATA_END, Opcode.FOOTER):
                    reached_end = True
                    break
        if loose:
            loose.sort(key=lambda m: m[0])
            mfile.chunks.append(_ChunkRef(loose[0][0], loose[-1][0], 0, 0, '', 0,
                                          frozenset(m[1] for m in loose), loose))
        return reached_end

    def _scan_record(self, mfile, opcode, body, pos, loose):
        if opcode == Opcode.CHUNK:
            self._scan_chunk(mfile, body, pos)
        elif opcode == Opcode.SCHEMA:
            schema = Schema.read(_stream(body))
            mfile.schemas[schema.id] = schema
        elif opcode == Opcode.CHANNEL:
            channel = Channel.read(_stream(body))
            mfile.channels[channel.id] = channel
        elif opcode == Opcode.MESSAGE:
            if len(body) < _MESSAGE_HEADER.size:
                raise _Corrupt('message record too short')
            cid, _, log, pub = _MESSAGE_HEADER.unpack_from(body)
            start = pos + 9 + _MESSAGE_HEADER.size
            loose.append((log, cid, pub, start, len(body) - _MESSAGE_HEADER.size))
            self._count(mfile, cid, log)
        elif opcode == Opcode.METADATA:
            record = Metadata.read(_stream(body))
            if record.name == METADATA_RECORD:
                found = _parse_rosbag2_record(record, mfile.path, self.warnings)
                if found is not None:
                    mfile.rosbag2 = found

    def _scan_chunk(self, mfile, body, pos):
        chunk = Chunk.read(_stream(body))
        header = 8 + 8 + 8 + 4 + 4 + len(chunk.compression.encode()) + 8
        declared = struct.unpack_from('<Q', body, header - 8)[0]
        if len(chunk.data) != declared:
            raise _Corrupt('chunk data shorter than declared')
        raw = _decompress(chunk.data, chunk.compression, chunk.uncompressed_size)
        span, ids = _Span(), set()
        found_schemas, found_channels, counted = {}, {}, []
        for op, lo, hi in _inner_records(raw):
            if op == Opcode.SCHEMA:
                schema = Schema.read(_stream(raw[lo:hi]))
                found_schemas[schema.id] = schema
            elif op == Opcode.CHANNEL:
                channel = Channel.read(_stream(raw[lo:hi]))
                found_channels[channel.id] = channel
            elif op == Opcode.MESSAGE:
                if hi - lo < _MESSAGE_HEADER.size:
                    raise _Corrupt('message record too short')
                cid, _, log, _ = _MESSAGE_HEADER.unpack_from(raw, lo)
                counted.append((cid, log))
                span.add(log)
                ids.add(cid)
        # the whole chunk parsed: only now take its contents
        mfile.schemas.update(found_schemas)
        mfile.channels.update(found_channels)
        for cid, log in counted:
            self._count(mfile, cid, log)
        mfile.chunks.append(_ChunkRef(span.start or 0, span.end or 0, pos + 9 + header,
                                      len(chunk.data), chunk.compression,
                                      chunk.uncompressed_size, frozenset(ids)))

    @staticmethod
    def _count(mfile, cid, log):
        mfile.counts[cid] = mfile.counts.get(cid, 0) + 1
        mfile.span.add(log)

    # -- topics and messages ------------------------------------------------------------------
    @staticmethod
    def _schema_name(mfile, channel):
        schema = mfile.schemas.get(channel.schema_id)
        return schema.name if schema is not None else ''

    def _merge_topics(self):
        topics = {}
        for mfile in self._files:
            for cid in sorted(mfile.channels):
                channel = mfile.channels[cid]
                schema = mfile.schemas.get(channel.schema_id)
                type_name = schema.name if schema is not None else ''
                topic = topics.get(channel.topic)
                if topic is None:
                    topic = topics[channel.topic] = _ReaderTopic(
                        channel.topic, type_name, self._channel_qos(mfile, channel),
                        channel.metadata.get('topic_type_hash', ''),
                        schema.encoding if schema is not None else None,
                        schema.data.decode('utf-8', 'replace') if schema is not None else None)
                elif topic.type_name != type_name:
                    self.warnings.append(f'{mfile.path}: topic {channel.topic} has types '
                                         f'{topic.type_name} and {type_name}')
                topic.count += mfile.counts.get(cid, 0)
        for entry in (self.metadata or {}).get('topics_with_message_count') or []:
            try:
                meta = entry['topic_metadata']
                name, type_name = meta['name'], meta['type']
                if name in topics:
                    continue
                qos = normalize_qos(meta.get('offered_qos_profiles') or [])
                topics[name] = _ReaderTopic(name, type_name, qos,
                                            meta.get('type_description_hash', '') or '',
                                            None, None)
            except (KeyError, TypeError, BagError) as exc:
                self.warnings.append(f'{self.path}: unreadable topic in metadata.yaml: {exc}')
        return topics

    def _channel_qos(self, mfile, channel):
        text = channel.metadata.get('offered_qos_profiles', '')
        try:
            return normalize_qos(text)
        except BagError as exc:
            self.warnings.append(f'{mfile.path}: topic {channel.topic}: {exc}')
            return []

    def _span(self):
        span = _Span()
        for mfile in self._files:
            span.merge(mfile.span)
        return span

    def _wanted(self, topics):
        if topics is None:
            return set(self._topics)
        names = {topics} if isinstance(topics, str) else set(topics)
        unknown = sorted(names - set(self._topics))
        if unknown:
            raise BagError(f'{self.path}: no such topics {unknown} '
                           f'(bag has {", ".join(self._topics) or "none"})')
        return names

    def _chunk_messages(self, mfile, ref):
        """Return [(log, channel id, publish, data)] of one chunk in file order."""
        try:
            with open(mfile.path, 'rb') as f:
                if ref.loose is not None:
                    out = []
                    for log, cid, pub, offset, size in ref.loose:
                        f.seek(offset)
                        out.append((log, cid, pub, f.read(size)))
                    return out
                f.seek(ref.data_offset)
                data = f.read(ref.data_size)
            raw = _decompress(data, ref.compression, ref.uncompressed_size)
            out = []
            for op, lo, hi in _inner_records(raw):
                if op == Opcode.MESSAGE:
                    cid, _, log, pub = _MESSAGE_HEADER.unpack_from(raw, lo)
                    out.append((log, cid, pub, bytes(raw[lo + _MESSAGE_HEADER.size:hi])))
        except (OSError, _Corrupt, struct.error, RuntimeError, zlib.error, ValueError) as exc:
            self.warnings.append(f'{mfile.path}: chunk at byte {ref.data_offset} unreadable '
                                 f'({exc}); skipped')
            return []
        return out


def _split_index(path):
    """Sort key of ``<bag>_<N>.mcap`` files: (N, name)."""
    match = re.search(r'_(\d+)\.mcap$', path.name)
    return (int(match.group(1)) if match else -1, path.name)


# -- recovery ---------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class RecoverReport:
    """Outcome of :func:`recover`: whether the bag changed, what it now holds, what was lost."""

    bag_dir: Path
    changed: bool
    rewrote_mcap: bool
    messages: int
    topics: dict
    dropped_bytes: int
    mcap_path: Path
    originals: tuple
    warnings: tuple


def _norm_topics(metadata):
    """Return {topic: (type, count, QoS list, hash)} of a BagMetadata map."""
    out = {}
    for entry in metadata.get('topics_with_message_count') or []:
        meta = entry.get('topic_metadata') or {}
        try:
            qos = normalize_qos(meta.get('offered_qos_profiles') or [])
        except BagError:
            qos = None
        out[meta.get('name')] = (meta.get('type'), entry.get('message_count'), qos,
                                 meta.get('type_description_hash', '') or '')
    return out


def metadata_mismatches(stated, actual):
    """Return the differences (list of str) between a metadata.yaml map and the data's map."""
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
            said = (stated.get(key) or {}).get(sub)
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


def _free_name(path):
    """Return ``path`` or ``path.N`` (N = 1, 2, ...), whichever does not exist yet."""
    candidate, n = path, 0
    while candidate.exists():
        n += 1
        candidate = path.with_name(f'{path.name}.{n}')
    return candidate


def recover(bag_dir):
    """Rewrite a killed bag in place into a finalised one; returns a RecoverReport.

    The damaged .mcap is kept as ``<name>.orig``; a healthy bag is left untouched
    (``changed=False``); a finalised .mcap with a wrong metadata.yaml only gets a new
    metadata.yaml.
    """
    bag = Path(bag_dir)
    if not bag.is_dir():
        raise BagError(f'{bag}: not a bag directory')
    reader = BagReader(bag)
    actual = reader.bag_metadata()
    if reader.recovered.complete:
        problems = (metadata_mismatches(reader.metadata, actual) if reader.metadata is not None
                    else ['no metadata.yaml'])
        if problems:
            _write_text_atomic(bag / METADATA_FILE, metadata_yaml(actual), False)
        return RecoverReport(bag, bool(problems), False, reader.message_count,
                             dict(reader.recovered.topics), 0, reader.files[0], (),
                             tuple(reader.warnings + problems))
    return _rewrite(bag, reader, actual)


def _rewrite(bag, reader, actual):
    """Write what ``reader`` read into a new finalised bag replacing the damaged files."""
    warnings = list(reader.warnings)
    work = bag / f'.recover-{os.getpid()}'
    if work.exists():
        shutil.rmtree(work)
    work.mkdir()
    try:
        writer = BagWriter(work / bag.name, flush_period_s=None, ros_distro=actual['ros_distro'],
                           custom_data=actual['custom_data'])
        with writer:
            kept = []
            for topic in reader._topics.values():
                encoding, definition = topic.encoding, topic.definition
                if definition is None:
                    try:
                        encoding, definition = SCHEMA_ENCODING, message_definition(
                            topic.type_name)
                    except BagError as exc:
                        warnings.append(f'{topic.name} dropped: {exc}')
                        continue
                writer._add_topic(topic.name, topic.type_name, topic.qos, topic.type_hash,
                                  encoding or SCHEMA_ENCODING, definition)
                kept.append(topic.name)
            for message in reader.messages(kept):
                writer.write(message.topic, message.data, message.log_time_ns,
                             message.publish_time_ns)
        check = BagReader(writer.path)
        expected = {n: c for n, c in reader.recovered.topics.items() if n in kept}
        if not check.recovered.complete or check.recovered.topics != expected:
            raise BagError(f'{bag}: recovered bag does not verify, originals left untouched')
        originals = []
        for path in reader.files:
            original = _free_name(path.with_name(path.name + '.orig'))
            os.replace(path, original)
            originals.append(original)
        target = bag / writer.mcap_path.name
        os.replace(writer.mcap_path, target)
        os.replace(writer.metadata_path, bag / METADATA_FILE)
        stale = bag / (METADATA_FILE + '.tmp')  # left by a writer killed while renaming
        if stale.exists():
            stale.unlink()
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return RecoverReport(bag, True, True, check.message_count, dict(check.recovered.topics),
                         reader.recovered.dropped_bytes, target, tuple(originals),
                         tuple(warnings))
