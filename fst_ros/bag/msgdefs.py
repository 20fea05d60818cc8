"""Message definitions and type hashes of installed ROS 2 message types (no rclpy needed).

:func:`message_definition` builds the schema text rosbag2 stores (encoding ``ros2msg``) from
the installed ``<share>/<pkg>/msg/<Type>.msg`` files, as rosbag2_cpp's
LocalMessageDefinitionSource does.  :func:`type_description_hash` computes the RIHS01 type
hash (REP-2011) from the type description installed beside it (``<Type>.json``), as
rosidl_generator_type_description's ``calculate_type_hash`` does.  The ``share`` directories
searched are those of ``$AMENT_PREFIX_PATH``, then ``sys.prefix``.  Neither the mcap library
nor mcap_ros2 offers these: mcap_ros2 only parses a schema text it is given.
"""
from __future__ import annotations

import functools
import hashlib
import json
import os
import re
import sys
from pathlib import Path

from fst_ros.bag.common import BagError

__all__ = ['ROS_TYPE_RE', 'message_definition', 'rihs01_hash', 'split_type',
           'type_description_hash']

SEPARATOR = '=' * 80

_TYPE_RE = re.compile(r'([a-zA-Z0-9_]+)/(?:msg/)?([a-zA-Z0-9_]+)')
#: a full ROS 2 message type name, ``pkg/msg/Type``
ROS_TYPE_RE = re.compile(r'[a-zA-Z0-9_]+/msg/[a-zA-Z0-9_]+')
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


def split_type(type_name):
    """Return (package, name) of ``pkg/msg/Type`` or ``pkg/Type``; BagError otherwise."""
    match = _TYPE_RE.fullmatch(type_name) if isinstance(type_name, str) else None
    if not match:
        raise BagError(f'message type {type_name!r} is not of the form pkg/msg/Type')
    return match.group(1), match.group(2)


def _interface_file(type_name, suffix, share_dirs):
    """Return the first ``<share>/<pkg>/msg/<Type><suffix>`` that exists, or None."""
    pkg, name = split_type(type_name)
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
            pkg, name = split_type(dep_type)
            where = type_name if dep_type == type_name else f'{type_name} (needs {dep_type})'
            raise BagError(f'no message definition for {where}: {pkg}/msg/{name}.msg not found '
                           f'in {", ".join(share_dirs)}')
        text = path.read_bytes().decode('utf-8')
        parts = [text]
        for dep in _msg_dependencies(text, split_type(dep_type)[0]):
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
    split_type(type_name)
    return _full_definition(type_name, _share_dirs())


RIHS01_PREFIX = 'RIHS01_'
_FIELD_TYPE_KEYS = ('type_id', 'capacity', 'string_capacity', 'nested_type_name')


def _hashable_description(description):
    """Return one IndividualTypeDescription map without default values, keys in rosidl order."""
    return {'type_name': description['type_name'],
            'fields': [{'name': field['name'],
                        'type': {key: field['type'][key] for key in _FIELD_TYPE_KEYS}}
                       for field in description['fields']]}


def rihs01_hash(type_description_msg):
    """Return the ``RIHS01_<64 hex>`` hash of a TypeDescription message given as a map.

    ``type_description_msg``: ``{type_description, referenced_type_descriptions}`` as in the
    installed ``<Type>.json``.  As rosidl's ``calculate_type_hash``: default values dropped,
    referenced descriptions sorted by type name, JSON with separators ``', '`` and ``': '``,
    ASCII only, then SHA-256.  Raises KeyError or TypeError if a key is missing.
    """
    referenced = sorted(type_description_msg['referenced_type_descriptions'],
                        key=lambda d: d['type_name'])
    hashable = {'type_description': _hashable_description(
                    type_description_msg['type_description']),
                'referenced_type_descriptions': [_hashable_description(d) for d in referenced]}
    text = json.dumps(hashable, ensure_ascii=True, allow_nan=False, indent=None,
                      separators=(', ', ': '), sort_keys=False)
    return RIHS01_PREFIX + hashlib.sha256(text.encode('utf-8')).hexdigest()


@functools.lru_cache(maxsize=256)
def _type_hash(type_name, share_dirs):
    pkg, name = split_type(type_name)
    path = _interface_file(type_name, '.json', share_dirs)
    if path is None:
        return ''
    try:
        description = json.loads(path.read_text(encoding='utf-8'))['type_description_msg']
        if description['type_description']['type_name'] != f'{pkg}/msg/{name}':
            return ''
        return rihs01_hash(description)
    except (OSError, ValueError, KeyError, TypeError):
        return ''


def type_description_hash(type_name):
    """Return the ``RIHS01_<64 hex>`` type hash of an installed message type ('' if unknown).

    Computed from the type description in the ``<Type>.json`` installed next to the .msg file
    (see :func:`rihs01_hash`); '' if there is none or it cannot be read.  rosbag2's recorder
    stores the publisher's hash of this form as ``topic_type_hash``.  Raises BagError if
    ``type_name`` is not of the form ``pkg/msg/Type``.
    """
    return _type_hash(type_name, _share_dirs())
