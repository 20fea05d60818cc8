"""Read a rosbag2 MCAP bag (directory or bare .mcap), finalised or killed mid-write.

A bag directory is read as rosbag2 does: ``metadata.yaml`` names the .mcap files (without it,
every ``*.mcap`` of the directory is read, with a warning).  Each file is read by
:func:`fst_ros.bag.mcapfile.load` (the ``mcap`` library; a killed file is scanned and every
complete chunk kept).  What the library does not do and this module adds: merging the
channels of all files with the topics of ``metadata.yaml`` (a topic without messages has no
channel in a killed file), the rosbag2 view of the data (:class:`TopicInfo`, QoS maps, type
hashes, :meth:`BagReader.bag_metadata`), what could be read (:class:`RecoveryInfo`), checking
the Statistics record against the records (``fst-bag info --verify``), and messages in
log-time order across files with a fixed tie order (file, chunk, position in the chunk), which
the offline replay needs to be byte-deterministic.  All times are int nanoseconds.
"""
from __future__ import annotations

import dataclasses
import heapq
import re
from pathlib import Path, PurePath
from typing import NamedTuple

from fst_ros.bag import mcapfile
from fst_ros.bag.common import METADATA_FILE, STORAGE_IDENTIFIER, BagError
from fst_ros.bag.metadata import Span, bag_metadata, default_distro, read_metadata, topic_metadata
from fst_ros.bag.qos import normalize_qos

__all__ = ['BagMessage', 'BagReader', 'RecoveryInfo', 'TopicInfo']


class TopicInfo(NamedTuple):
    """One topic of a bag: name, type, message count, offered QoS (list of v9 maps)."""

    name: str
    type: str
    message_count: int
    offered_qos_profiles: list


class BagMessage(NamedTuple):
    """One serialised (CDR) message; times in int nanoseconds."""

    topic: str
    type_name: str
    data: bytes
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


class BagReader:
    """Read a rosbag2 MCAP bag (directory or bare .mcap), finalised or killed mid-write.

    A finalised file is read through its summary; a file without a valid summary (SIGKILL) is
    scanned from the start, keeping every complete chunk and stopping at the first incomplete
    record: see :attr:`recovered` and :attr:`warnings`.  ``scan=True`` always scans (re-counts
    every record; the Statistics record is kept for :meth:`statistics_mismatches`).  Raises
    BagError if the path is missing, is not MCAP, or metadata.yaml names missing files.
    """

    def __init__(self, path, *, scan=False):
        self.path = Path(path)
        #: problems met while reading (list of str); truncation is reported here, not raised
        self.warnings = []
        #: metadata.yaml's rosbag2_bagfile_information map (None for a bare .mcap)
        self.metadata = None
        #: the MCAP files read (list of Path)
        self.files = self._resolve_files()
        self._files = [mcapfile.load(p, scan, self.warnings) for p in self.files]
        self._topics = self._merge_topics()
        #: what could be read (RecoveryInfo)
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

        Equal log times keep file order (file, chunk, position in the chunk).  ``topics``: a
        topic name or an iterable of names (None: all); unknown names raise BagError at once.
        A chunk that has become unreadable since opening is skipped with a warning.
        """
        return self._iter_messages(self._wanted(topics))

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
        topics = [(topic_metadata(t.name, t.type_name, t.qos, t.type_hash), t.count)
                  for t in self._topics.values()]
        files = [(f.path.name, f.span.count, f.span.start, f.span.end) for f in self._files]
        custom = source.get('custom_data') if isinstance(source.get('custom_data'), dict) else {}
        distro = source.get('ros_distro') if isinstance(source.get('ros_distro'), str) else ''
        return bag_metadata(topics, files, custom, distro or default_distro(None))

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
            if not isinstance(names, list):
                names = []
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
        entries = (self.metadata or {}).get('topics_with_message_count') or []
        for entry in entries if isinstance(entries, list) else []:
            try:
                meta = entry['topic_metadata']
                name, type_name = meta['name'], meta['type']
                if name in topics:
                    continue
                qos = normalize_qos(meta.get('offered_qos_profiles') or [])
                topics[name] = _ReaderTopic(name, type_name, qos,
                                            meta.get('type_description_hash', '') or '',
                                            None, None)
            except (KeyError, TypeError, AttributeError, BagError) as exc:
                self.warnings.append(f'{self.path}: unreadable topic in metadata.yaml: {exc}')
        return topics

    def _channel_qos(self, mfile, channel):
        text = channel.metadata.get('offered_qos_profiles', '')
        try:
            return normalize_qos(text)
        except BagError as exc:
            self.warnings.append(f'{mfile.path}: topic {channel.topic}: {exc}')
            return []

    # -- messages -----------------------------------------------------------------------------
    def _span(self):
        span = Span()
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

    def _iter_messages(self, wanted):
        # one heap of chunks (keyed by their first log time) and of the messages of the chunks
        # opened so far: a chunk is opened when no message before its first log time is left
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

    @staticmethod
    def _schema_name(mfile, channel):
        schema = mfile.schemas.get(channel.schema_id)
        return schema.name if schema is not None else ''

    def _chunk_messages(self, mfile, ref):
        try:
            return mcapfile.chunk_messages(mfile.path, ref)
        except (OSError,) + mcapfile.READ_ERRORS as exc:
            self.warnings.append(f'{mfile.path}: chunk at byte {ref.offset} unreadable '
                                 f'({exc}); skipped')
            return []


def _split_index(path):
    """Sort key of ``<bag>_<N>.mcap`` files: (N, name)."""
    match = re.search(r'_(\d+)\.mcap$', path.name)
    return (int(match.group(1)) if match else -1, path.name)
