"""What every module of :mod:`fst_ros.bag` shares: BagError and the rosbag2 (Jazzy) constants.

All times in this package are integer nanoseconds (since the epoch for wall-clock stamps).
"""
from __future__ import annotations

import operator
import re

MAGIC = b'\x89MCAP0\r\n'
PROFILE = 'ros2'
SCHEMA_ENCODING = 'ros2msg'
MESSAGE_ENCODING = 'cdr'
STORAGE_IDENTIFIER = 'mcap'
METADATA_VERSION = 9
METADATA_FILE = 'metadata.yaml'
#: name of the MCAP Metadata record holding the serialised BagMetadata
METADATA_RECORD = 'rosbag2'
#: libmcap's default chunk size, which rosbag2 keeps (bytes)
DEFAULT_CHUNK_SIZE = 1024 * 768
#: rosbag2 starting_time of a bag without messages (std::chrono::nanoseconds::max())
INT64_MAX = 2**63 - 1
DEFAULT_ROS_DISTRO = 'jazzy'


class BagError(ValueError):
    """A bag cannot be written or read as asked (the message names the file or topic)."""


#: a ROS 2 type hash as rosbag2 stores it (``topic_type_hash``, ``type_description_hash``)
RIHS01_RE = re.compile(r'RIHS01_[0-9a-f]{64}')


def check_time(value, what):
    """Return ``value`` as int nanoseconds in [0, 2**63); raise BagError naming ``what``."""
    try:
        ns = operator.index(value)
    except TypeError:
        raise BagError(f'{what} must be integer nanoseconds, got {value!r}') from None
    if not 0 <= ns <= INT64_MAX:
        raise BagError(f'{what} must be in [0, 2**63) ns, got {ns}')
    return ns


def check_message(topics, where, topic, data, log_time_ns, publish_time_ns):
    """Check one message to write: returns ``(topics[topic], bytes, log ns, publish ns or
    None)``, or raises BagError naming the fault (``where``: the bag, for the message)."""
    entry = topics.get(topic)
    if entry is None:
        raise BagError(f'{where}: topic {topic!r} was not added '
                       f'(known: {", ".join(topics) or "none"})')
    if type(data) is not bytes:
        if not isinstance(data, (bytes, bytearray, memoryview)):
            raise BagError(f'topic {topic}: data must be serialised bytes, got '
                           f'{type(data).__name__}')
        data = bytes(data)
    log_time = check_time(log_time_ns, 'log_time_ns')
    publish_time = (None if publish_time_ns is None
                    else check_time(publish_time_ns, 'publish_time_ns'))
    return entry, data, log_time, publish_time
