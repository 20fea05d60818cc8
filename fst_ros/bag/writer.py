"""Write a rosbag2 bag directory (metadata v9, one MCAP file) through ``mcap.writer.Writer``.

Layout (rosbag2_storage_mcap, Jazzy): ``<bag>/metadata.yaml`` and ``<bag>/<bag>_0.mcap``.  The
MCAP file is written by the ``mcap`` library's Writer with rosbag2's settings: Header profile
``ros2``; uncompressed chunks of 786432 bytes; one Schema per message type (``pkg/msg/Type``,
encoding ``ros2msg``, the complete message definition of
:func:`~fst_ros.bag.msgdefs.message_definition`); one Channel per topic (``cdr``) with the two
metadata keys ``offered_qos_profiles`` (v9 YAML) and ``topic_type_hash``; a ``rosbag2`` Metadata
record at open and again at close (before the last chunk, as rosbag2 does); Message records
with logTime = receive time, publishTime = send time, sequence 0; message indexes, chunk
indexes, statistics, repeated schemas and channels, metadata index, summary offsets.

CRCs.  The library's ``enable_crcs`` switches the chunk CRC and the summary CRC together;
rosbag2 writes the summary CRC but no chunk CRC.  We keep both on: the file is valid MCAP that
every reader accepts, a reader may check every chunk, and the cost (one ``zlib.crc32`` per
chunk) is small.  The data-section CRC stays off, as in rosbag2.

Crash safety.  The Writer writes into :class:`_ChunkedOutput`, which only collects bytes (and
counts them for ``tell()``); everything collected goes to the OS in one ``os.write`` when a
chunk has been closed: after every ``add_message`` that closed a chunk by size, and on
``Writer.flush()``.  So a SIGKILL loses at most the open chunk, and the file on disk always
ends after a complete chunk with its message indexes.  A chunk is also closed on wall time:
every message may wait in the open chunk at most its topic's ``flush_period_s`` (see
:meth:`BagWriter.add_topic`); the chunk is closed by the first :meth:`BagWriter.write` or
:meth:`BagWriter.flush_due` after the first of those waits has run out.  :meth:`flush_due` is
what a wall-time timer calls: it writes nothing while nothing has waited long enough, so a node
whose only traffic is ``/diagnostics`` at 1 Hz, added with ``flush_period_s=10``, writes one
chunk per 10 s, while a topic with 1 s reaches disk within about 1 s.  ``metadata.yaml`` is
written at open, on every new topic (not by a batch writer, ``flush_period_s=None``), after a
chunk (at most once per writer flush period) and on :meth:`flush`, always describing only data
already on disk; :meth:`close` finishes the MCAP (summary, statistics, footer) and writes the
final ``metadata.yaml``.

What is ours and why: the library's Writer writes each piece of a chunk to its stream in
several calls and closes chunks only by size, and knows nothing of rosbag2's metadata.yaml;
so the one-write-per-chunk output, the wall-time rule, the per-topic counts behind
metadata.yaml and the argument checks (BagError naming the topic) are kept here.
Throughput: ``Writer.add_message`` costs about 4 us a message in Python, about twice the old
hand-written writer's whole ``write`` (``benchmarks/bench_bag.py``).
"""
from __future__ import annotations

import dataclasses
import math
import os
import threading
import time
from pathlib import Path

from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, IndexType, Writer

from fst_ros import __version__
from fst_ros.bag.common import (DEFAULT_CHUNK_SIZE, INT64_MAX, MESSAGE_ENCODING, METADATA_FILE,
                                METADATA_RECORD, PROFILE, RIHS01_RE, SCHEMA_ENCODING, BagError,
                                check_message)
from fst_ros.bag.metadata import (Span, bag_metadata, default_distro, metadata_yaml,
                                  topic_metadata, write_text_atomic)
from fst_ros.bag.msgdefs import ROS_TYPE_RE, message_definition
from fst_ros.bag.qos import normalize_qos, qos_profiles_yaml
from fst_ros.bag.yamlio import yaml_dump

__all__ = ['BagWriter', 'LIBRARY']

#: Header.library: who wrote the file (rosbag2 itself writes 'libmcap 1.3.0')
LIBRARY = f'fst_ros {__version__} via {LIBRARY_IDENTIFIER} (rosbag2 jazzy layout)'
_NEVER = math.inf


class _ChunkedOutput:
    """The output stream of ``mcap.writer.Writer``: collects its writes, hands them over at once.

    ``write`` only keeps the bytes and ``tell`` counts them; ``flush`` gives everything kept to
    the OS in one ``os.write`` (then fsyncs if asked).
    """

    def __init__(self, path, fsync):
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        #: the bytes kept for the next flush (list of bytes; the same list object throughout)
        self.parts = []
        self._pos = 0
        self._fsync = fsync

    def write(self, data):
        """Keep ``data`` (bytes) for the next flush; returns its length."""
        self.parts.append(data if type(data) is bytes else bytes(data))
        self._pos += len(data)
        return len(data)

    def tell(self):
        """Return the file offset after everything written so far (int bytes)."""
        return self._pos

    def flush(self):
        """Write everything kept in one OS write; returns nothing."""
        if not self.parts:
            return
        data = memoryview(b''.join(self.parts))
        self.parts.clear()
        while data:
            data = data[os.write(self._fd, data):]
        if self._fsync:
            os.fsync(self._fd)

    def close(self):
        """Close the file (without flushing); returns nothing."""
        os.close(self._fd)


@dataclasses.dataclass
class _WriterTopic:
    """State of one topic in a BagWriter (counts in messages, wait in seconds or None)."""

    channel_id: int
    type_name: str
    qos: list
    type_hash: str
    wait: float | None
    count: int = 0
    flushed: int = 0


def _check_period(value, what):
    if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float))
                              or not value > 0 or value == math.inf):
        raise BagError(f'{what} must be > 0 (seconds) or None, got {value!r}')
    return value


class BagWriter:
    """Write a rosbag2 bag directory (metadata v9, one uncompressed chunked MCAP file).

    ``bag_dir`` must not exist or be empty.  ``chunk_size``: bytes after which a chunk is
    closed.  ``flush_period_s``: default of :meth:`add_topic`'s ``flush_period_s``, the longest
    a message may wait in the open chunk (wall time, s; None: until the chunk is full or
    :meth:`flush`); also the least time between two ``metadata.yaml`` rewrites after chunks.
    ``fsync=True`` also fsyncs every chunk and metadata.yaml.  ``ros_distro`` (default
    $ROS_DISTRO, else 'jazzy') and ``custom_data`` (str -> str) go into the metadata.  Every
    public method takes an internal lock, so callbacks of a multi-threaded executor may write
    concurrently.

    When data reaches the disk (each time: the closed chunk and its message indexes in one OS
    write; a SIGKILL loses at most the open chunk):

    - the open chunk reaches ``chunk_size`` bytes (checked by every :meth:`write`);
    - a message in it has waited its topic's flush period: the open chunk must be closed by
      min(arrival + period) over its messages; :meth:`write` and :meth:`flush_due` (call it
      from a wall-time timer) close it once that time has passed, and do nothing otherwise;
    - :meth:`flush` (at once) and :meth:`close` (then the summary and footer).

    ``metadata.yaml`` describes only data on disk: rewritten at open, on a new topic, after a
    chunk (at most once per writer flush period) and by :meth:`flush`, never when unchanged.
    A batch writer (``flush_period_s=None``: the replay, the simulator, recovery) writes it
    at open and at :meth:`close` only (as rosbag2 does at close), saving a YAML dump per topic.
    """

    def __init__(self, bag_dir, *, chunk_size=DEFAULT_CHUNK_SIZE, flush_period_s=1.0,
                 ros_distro=None, custom_data=None, fsync=False):
        if isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size <= 0:
            raise BagError(f'chunk_size must be a positive int (bytes), got {chunk_size!r}')
        _check_period(flush_period_s, 'flush_period_s')
        custom_data = dict(custom_data or {})
        if not all(isinstance(k, str) and isinstance(v, str) for k, v in custom_data.items()):
            raise BagError('custom_data must map str to str')
        self.path = Path(bag_dir)
        if self.path.exists() and (not self.path.is_dir() or any(self.path.iterdir())):
            raise BagError(f'{self.path}: exists and is not an empty directory, not overwriting')
        self.path.mkdir(parents=True, exist_ok=True)
        self.mcap_path = self.path / f'{self.path.resolve().name}_0.mcap'
        self.metadata_path = self.path / METADATA_FILE
        self._flush_period = flush_period_s
        self._yaml_period = flush_period_s or 1.0
        self._fsync = bool(fsync)
        self._custom_data = custom_data
        self._ros_distro = default_distro(ros_distro)
        self._lock = threading.Lock()
        self._topics = {}
        self._schemas = {}          # type name -> (schema id, encoding, data)
        self._span = Span()         # every message written
        self._flushed = Span()      # the messages in chunks on disk
        self._deadline = _NEVER     # time.monotonic() by which the open chunk must be closed
        self._yaml_written = 0.0
        self._yaml_state = None
        self._closed = False
        self._out = _ChunkedOutput(self.mcap_path, self._fsync)
        self._pending = self._out.parts     # non-empty: bytes wait for the OS (a closed chunk)
        try:
            self._mcap = Writer(self._out, chunk_size=chunk_size,
                                compression=CompressionType.NONE, index_types=IndexType.ALL,
                                repeat_channels=True, repeat_schemas=True, use_chunking=True,
                                use_statistics=True, use_summary_offsets=True, enable_crcs=True,
                                enable_data_crcs=False)
            self._add_message = self._mcap.add_message
            self._mcap.start(PROFILE, LIBRARY)
            serialized = self._add_metadata_record(final=False)
            self._out.flush()
            self._write_metadata_yaml(serialized)
        except BaseException:
            self._out.close()
            raise

    # -- public API ---------------------------------------------------------------------------
    @property
    def closed(self):
        """True once :meth:`close` has run."""
        return self._closed

    @property
    def message_count(self):
        """Number of messages written so far (int)."""
        return self._span.count

    @property
    def flushed_message_count(self):
        """Number of messages in completed chunks handed to the OS (survive SIGKILL)."""
        return self._flushed.count

    @property
    def topics(self):
        """Names of the topics added so far, in order (list of str)."""
        return list(self._topics)

    def add_topic(self, name, type_name, qos=None, type_hash='', *, definition=None,
                  schema_encoding=SCHEMA_ENCODING, flush_period_s=None):
        """Create topic ``name`` of ``type_name`` (``pkg/msg/Type``); returns nothing.

        ``qos``: see :func:`~fst_ros.bag.qos.normalize_qos` (None -> ``DEFAULT_QOS``).
        ``type_hash``: ``RIHS01_<64 hex>`` or ''.  ``definition``, ``schema_encoding``: schema
        text and encoding to store instead of the ros2msg text built from the installed .msg
        files.  ``flush_period_s``: the longest a message of this topic may wait in the open
        chunk (wall time, s; None: the writer's ``flush_period_s``).  Adding an identical topic
        again is a no-op.
        """
        with self._lock:
            self._check_open()
            if not isinstance(name, str) or not name.startswith('/'):
                raise BagError(f'{self.mcap_path}: topic name must start with "/", got {name!r}')
            if not isinstance(type_name, str) or not ROS_TYPE_RE.fullmatch(type_name):
                raise BagError(f'{self.mcap_path}: topic {name}: type must be pkg/msg/Type, '
                               f'got {type_name!r}')
            profiles = normalize_qos(qos)
            if not isinstance(type_hash, str) or (
                    type_hash and not RIHS01_RE.fullmatch(type_hash)):
                raise BagError(f'topic {name}: type_hash must be "RIHS01_<64 hex>" or "", '
                               f'got {type_hash!r}')
            wait = _check_period(flush_period_s, f'topic {name}: flush_period_s')
            old = self._topics.get(name)
            if old is not None:
                if (old.type_name, old.qos, old.type_hash) == (type_name, profiles, type_hash):
                    return
                raise BagError(f'{self.mcap_path}: topic {name} exists already as '
                               f'{old.type_name} with other QoS or type hash')
            schema_id = self._schema(type_name, definition, schema_encoding)
            channel_id = self._mcap.register_channel(
                name, MESSAGE_ENCODING, schema_id,
                {'offered_qos_profiles': qos_profiles_yaml(profiles),
                 'topic_type_hash': type_hash})
            self._topics[name] = _WriterTopic(channel_id, type_name, profiles, type_hash,
                                              self._flush_period if wait is None else wait)
            if self._pending:               # a large schema filled the chunk
                self._chunk_on_disk()
            if self._flush_period is not None:      # live: the topic is on disk at once
                self._write_metadata_yaml()

    def write(self, topic, data, log_time_ns, publish_time_ns=None):
        """Write one already-serialised CDR message (bytes); returns nothing.

        ``log_time_ns``: receive time, ``publish_time_ns``: send time (default: receive time),
        both int nanoseconds.  Any order of log times is accepted.
        """
        # the hot path: checks on exact types first, everything else in _slow_checks
        with self._lock:
            entry = self._topics.get(topic)
            if (entry is None or self._closed or type(data) is not bytes
                    or type(log_time_ns) is not int or not 0 <= log_time_ns <= INT64_MAX
                    or (publish_time_ns is not None and (
                        type(publish_time_ns) is not int
                        or not 0 <= publish_time_ns <= INT64_MAX))):
                entry, data, log_time_ns, publish_time_ns = self._slow_checks(
                    topic, data, log_time_ns, publish_time_ns)
            self._add_message(entry.channel_id, log_time_ns, data,
                              log_time_ns if publish_time_ns is None else publish_time_ns)
            entry.count += 1
            span = self._span
            span.count += 1
            if span.start is None or log_time_ns < span.start:
                span.start = log_time_ns
            if span.end is None or log_time_ns > span.end:
                span.end = log_time_ns
            if self._pending:               # add_message closed a full chunk
                self._chunk_on_disk()
            elif entry.wait is not None or self._deadline is not _NEVER:
                now = time.monotonic()
                if entry.wait is not None and now + entry.wait < self._deadline:
                    self._deadline = now + entry.wait
                if now >= self._deadline:
                    self._close_chunk()

    def flush_due(self):
        """Close the open chunk if a message in it has waited its topic's flush period.

        Call it from a wall-time timer (period: the shortest topic flush period or less).  Also
        rewrites a metadata.yaml that lags behind the data on disk (at most once per writer
        flush period).  Returns True if it closed a chunk.
        """
        with self._lock:
            if self._closed:
                return False
            now = time.monotonic()
            if now >= self._deadline:
                self._close_chunk()
                return True
            if (self._yaml_state != self._state()
                    and now - self._yaml_written >= self._yaml_period):
                self._write_metadata_yaml()
            return False

    def flush(self):
        """Close the open chunk and hand everything to the OS now; returns nothing."""
        with self._lock:
            self._check_open()
            self._mcap.flush()
            self._after_chunk()
            if self._yaml_state != self._state():
                self._write_metadata_yaml()

    def close(self):
        """Finish the MCAP (summary, statistics, footer), write metadata.yaml; returns nothing.

        A second call does nothing.
        """
        with self._lock:
            if self._closed:
                return
            self._closed = True
            try:
                serialized = self._add_metadata_record(final=True)
                self._mcap.finish()
                self._out.flush()
            finally:
                self._out.close()
            self._after_chunk()
            self._write_metadata_yaml(serialized)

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

    def _slow_checks(self, topic, data, log_time_ns, publish_time_ns):
        """Return (topic entry, bytes, log ns, publish ns) or raise BagError naming the fault."""
        self._check_open()
        return check_message(self._topics, self.mcap_path, topic, data, log_time_ns,
                             publish_time_ns)

    def _schema(self, type_name, definition, encoding):
        """Return the schema id of ``type_name``, registering it on first use."""
        known = self._schemas.get(type_name)
        if definition is None:
            definition = (known[2].decode('utf-8') if known is not None
                          else message_definition(type_name))
        if not isinstance(definition, str) or not isinstance(encoding, str):
            raise BagError(f'type {type_name}: definition and schema_encoding must be str')
        data = definition.encode('utf-8')
        if known is not None:
            if known[1:] != (encoding, data):
                raise BagError(f'{self.mcap_path}: type {type_name} already has another schema')
            return known[0]
        schema_id = self._mcap.register_schema(type_name, encoding, data)
        self._schemas[type_name] = (schema_id, encoding, data)
        return schema_id

    def _close_chunk(self):
        """Close the open chunk now (one OS write) and note what is on disk."""
        self._mcap.flush()
        self._chunk_on_disk()

    def _chunk_on_disk(self):
        """A chunk was closed: write it out, note it, maybe refresh metadata.yaml."""
        self._out.flush()
        self._after_chunk()
        if time.monotonic() - self._yaml_written >= self._yaml_period:
            self._write_metadata_yaml()

    def _after_chunk(self):
        """Everything written so far is on disk: update the flushed counts."""
        self._flushed = dataclasses.replace(self._span)
        for entry in self._topics.values():
            entry.flushed = entry.count
        self._deadline = _NEVER

    def _state(self):
        """What metadata.yaml describes: (messages on disk, topics, closed)."""
        return self._flushed.count, len(self._topics), self._closed

    def _metadata(self, final):
        """BagMetadata of everything written (final) or of what is on disk already."""
        span = self._span if final else self._flushed
        topics = [(topic_metadata(name, t.type_name, t.qos, t.type_hash),
                   t.count if final else t.flushed) for name, t in self._topics.items()]
        files = [(self.mcap_path.name, span.count, span.start, span.end)]
        return bag_metadata(topics, files, self._custom_data, self._ros_distro)

    def _add_metadata_record(self, final):
        """Add the ``rosbag2`` record; returns its text (the same map as metadata.yaml's)."""
        serialized = yaml_dump(self._metadata(final=final))
        self._mcap.add_metadata(METADATA_RECORD, {'serialized_metadata': serialized})
        return serialized

    def _write_metadata_yaml(self, serialized=None):
        """Write metadata.yaml (``serialized``: the dump of the same map, if at hand)."""
        if serialized is None:
            serialized = yaml_dump(self._metadata(final=self._closed))
        write_text_atomic(self.metadata_path, metadata_yaml(None, serialized), self._fsync)
        self._yaml_written = time.monotonic()
        self._yaml_state = self._state()
