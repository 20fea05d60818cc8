"""rclpy message classes of bag topics, and bag messages decoded with rclpy.

:mod:`fst_ros.bag` reads and writes serialised (CDR) bytes without rclpy; what needs the
generated message classes lives here.
"""
from __future__ import annotations

import functools
import importlib
from typing import NamedTuple

from fst_ros.bag import BagError
from fst_ros.bag.msgdefs import split_type

__all__ = ['DecodedMessage', 'decode', 'message_class']


class DecodedMessage(NamedTuple):
    """One bag message deserialised with rclpy; times in int nanoseconds."""

    topic: str
    type_name: str
    msg: object
    log_time_ns: int
    publish_time_ns: int


@functools.lru_cache(maxsize=256)
def message_class(type_name):
    """Return the rclpy message class of ``pkg/msg/Type`` (imports ``pkg.msg``).

    Raises BagError if the type name is malformed or the class cannot be imported.
    """
    pkg, name = split_type(type_name)
    try:
        return getattr(importlib.import_module(f'{pkg}.msg'), name)
    except (ImportError, AttributeError) as exc:
        raise BagError(f'message type {type_name} is not importable: {exc}') from None


def decode(messages):
    """Yield DecodedMessage(topic, type, msg, log_time_ns, publish_time_ns) of BagMessages.

    ``messages``: an iterable of :class:`fst_ros.bag.BagMessage`, e.g.
    ``BagReader(bag).messages(topics)``; each is deserialised with
    ``rclpy.serialization.deserialize_message``.
    """
    from rclpy.serialization import deserialize_message
    for m in messages:
        yield DecodedMessage(m.topic, m.type_name,
                             deserialize_message(m.data, message_class(m.type_name)),
                             m.log_time_ns, m.publish_time_ns)
