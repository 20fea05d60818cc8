"""What one MCAP file holds, read with the ``mcap`` library, whether finalised or killed.

The library does the reading: ``mcap.reader.make_reader`` (a SeekingReader) gives the Header,
the summary (schemas, channels, statistics, chunk indexes, metadata indexes) and the metadata
records of a finalised file; ``mcap.stream_reader.StreamReader`` reads a file record by record;
``get_chunk_data_stream`` gives a chunk's records (decompressed, chunk CRC checked when the
writer stored one) and the record classes parse Schema, Channel, Metadata and Footer records.
What only we need, and the library does not do, is kept:

- deciding whether a file is finalised: the library reads whatever the footer points at and
  never checks the summary CRC; a damaged or partial summary must send us to the scan, not to
  wrong chunk offsets (:func:`load`);
- reading a killed file (no Data End, summary or footer): StreamReader raises at the first
  truncated record; we keep every record before it, take a chunk only when all its records
  parse, and note where the usable data ends (``valid_bytes``) and why, so that the reader can
  report the dropped bytes and :func:`~fst_ros.bag.recovery.recover` can rewrite the file;
- framing the records inside a chunk: ``breakup_chunk`` trusts their lengths, so a damaged
  length reads past its record; every length is checked against the chunk first;
- the Message records of a chunk for the log-time merge (:func:`chunk_messages`):
  ``SeekingReader.iter_messages`` yields the same order but builds a Message object per
  record and compares heap entries in Python, about 4x slower, which would slow ``fst-replay``.
"""
from __future__ import annotations

import dataclasses
import io
import struct
import zlib
from pathlib import Path

import yaml
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, DataEnd, Footer, Message, Metadata, Schema, Statistics
from mcap.stream_reader import StreamReader, get_chunk_data_stream

from fst_ros.bag.common import MAGIC, METADATA_RECORD, PROFILE, BagError
from fst_ros.bag.metadata import Span
from fst_ros.bag.yamlio import safe_load, yaml_problem

__all__ = ['ChunkRef', 'McapFile', 'chunk_messages', 'load']

_RECORD_HEADER = struct.Struct('<BQ')
_MESSAGE_HEADER = struct.Struct('<HIQQ')      # channel id, sequence, log time, publish time
_FOOTER_RECORD = 9 + 8 + 8 + 4
_TAIL = _FOOTER_RECORD + len(MAGIC)
_OP_MESSAGE = int(Opcode.MESSAGE)


class _Corrupt(Exception):
    """A complete record whose contents make no sense."""


try:
    from zstandard import ZstdError as _ZstdError
except ImportError:                                 # pragma: no cover - zstd is a dependency
    class _ZstdError(Exception):
        """Stand-in when zstandard is not installed."""

#: what reading damaged bytes with the library can raise
READ_ERRORS = (McapError, _Corrupt, struct.error, UnicodeDecodeError, ValueError, RuntimeError,
               OverflowError, zlib.error, _ZstdError)


@dataclasses.dataclass
class ChunkRef:
    """A chunk: first log time (ns), record offset (bytes), channels (None: unknown).

    ``loose``: Message records outside any chunk, as (log, channel, publish, data offset,
    data size), instead of a chunk.
    """

    start: int
    offset: int
    channel_ids: frozenset | None
    loose: list | None = None


@dataclasses.dataclass
class McapFile:
    """Everything read from one MCAP file (sizes in bytes, times in ns)."""

    path: Path
    size: int
    profile: str = ''
    library: str = ''
    schemas: dict = dataclasses.field(default_factory=dict)
    channels: dict = dataclasses.field(default_factory=dict)
    chunks: list = dataclasses.field(default_factory=list)
    counts: dict = dataclasses.field(default_factory=dict)
    span: Span = dataclasses.field(default_factory=Span)
    rosbag2: dict | None = None
    complete: bool = False
    valid_bytes: int = 0
    statistics: Statistics | None = None

    def count(self, channel_id, log_time):
        """Count one message of ``channel_id`` at ``log_time``; returns nothing."""
        self.counts[channel_id] = self.counts.get(channel_id, 0) + 1
        self.span.add(log_time)


def _opname(opcode):
    try:
        return Opcode(opcode).name
    except ValueError:
        return f'opcode 0x{opcode:02x}'


def _rosbag2_map(record, where, warnings):
    """Return the BagMetadata map of a ``rosbag2`` Metadata record (None if unreadable)."""
    text = record.metadata.get('serialized_metadata')
    if text is None:
        return None
    try:
        loaded = safe_load(text)
    except yaml.YAMLError as exc:
        warnings.append(f'{where}: rosbag2 metadata record is not valid YAML: '
                        f'{yaml_problem(exc)}')
        return None
    return loaded if isinstance(loaded, dict) else None


def load(path, scan, warnings):
    """Return the McapFile of ``path``; problems are appended to ``warnings`` (list of str).

    A finalised file is read through its summary (``scan=True``: its Statistics only, the
    rest is counted record by record); any other file is scanned from the start.  Raises
    BagError if the file is not MCAP at all.
    """
    mfile = McapFile(path=path, size=path.stat().st_size)
    with open(path, 'rb') as f:
        head = f.read(len(MAGIC))
        if head != MAGIC:
            if len(head) < len(MAGIC) and MAGIC.startswith(head):
                warnings.append(f'{path}: truncated to {len(head)} bytes, no records')
                return mfile
            raise BagError(f'{path}: not an MCAP file (bad magic {head!r})')
        mfile.valid_bytes = len(MAGIC)
        if not _read_header(mfile, f, warnings):
            return mfile
        summary = _read_summary(mfile, f, warnings)
        if summary is not None and not scan and _use_summary(mfile, f, summary, warnings):
            mfile.complete = True
            mfile.valid_bytes = mfile.size
            return mfile
        mfile.statistics = summary[0].statistics if summary is not None else None
        reached_end = _scan(mfile, f, warnings)
    mfile.complete = reached_end and summary is not None
    if reached_end and summary is None:
        warnings.append(f'{path}: all data present but the summary/footer is missing or '
                        'damaged (writer did not finish)')
    if mfile.complete:
        mfile.valid_bytes = mfile.size
    return mfile


def _peek(f, pos, size):
    """Return (opcode, length) of the record at ``pos``, or None if its header is cut."""
    f.seek(pos)
    head = f.read(_RECORD_HEADER.size)
    return _RECORD_HEADER.unpack(head) if len(head) == _RECORD_HEADER.size else None


def _read_header(mfile, f, warnings):
    """Read the Header record with the library; False if the file ends inside it."""
    path, size = mfile.path, mfile.size
    peeked = _peek(f, len(MAGIC), size)
    if peeked is None or len(MAGIC) + 9 + peeked[1] > size:
        warnings.append(f'{path}: truncated inside the Header record')
        return False
    if peeked[0] != Opcode.HEADER:
        raise BagError(f'{path}: corrupt MCAP, first record is {_opname(peeked[0])}, '
                       'not Header')
    try:
        f.seek(0)
        header = make_reader(f).get_header()
    except READ_ERRORS as exc:
        raise BagError(f'{path}: corrupt MCAP Header: {exc}') from None
    mfile.profile, mfile.library = header.profile, header.library
    if header.profile != PROFILE:
        warnings.append(f'{path}: MCAP profile is {header.profile!r}, not {PROFILE!r}')
    mfile.valid_bytes = f.tell()
    return True


def _read_summary(mfile, f, warnings):
    """Return (library Summary, summary offset) of a finalised file, or None."""
    path, size = mfile.path, mfile.size
    data_start = mfile.valid_bytes
    if size < data_start + _TAIL:
        return None
    f.seek(size - _TAIL)
    tail = f.read(_TAIL)
    if tail[-len(MAGIC):] != MAGIC or _RECORD_HEADER.unpack_from(tail) != (Opcode.FOOTER, 20):
        return None
    footer = Footer.read(ReadDataStream(io.BytesIO(tail[9:_FOOTER_RECORD])))
    footer_at = size - _TAIL
    if footer.summary_start == 0:
        return None
    if not data_start <= footer.summary_start <= footer_at:
        warnings.append(f'{path}: footer points outside the file')
        return None
    f.seek(footer.summary_start)
    data = f.read(footer_at - footer.summary_start)
    if footer.summary_crc and zlib.crc32(tail[:25], zlib.crc32(data)) != footer.summary_crc:
        warnings.append(f'{path}: summary CRC mismatch, scanning the data')
        return None
    try:
        f.seek(0)
        summary = make_reader(f).get_summary()
    except READ_ERRORS as exc:
        warnings.append(f'{path}: unreadable summary ({exc}), scanning the data')
        return None
    return (summary, footer.summary_start) if summary is not None else None


def _use_summary(mfile, f, found, warnings):
    """Take schemas, channels, chunks and counts from the summary; False if incomplete."""
    summary, summary_start = found
    stats = summary.statistics
    if stats is None or (stats.message_count and not summary.chunk_indexes):
        return False
    if any(cid not in summary.channels for cid in stats.channel_message_counts):
        return False
    if any(ch.schema_id and ch.schema_id not in summary.schemas
           for ch in summary.channels.values()):
        return False
    with_indexes = any(ci.message_index_offsets for ci in summary.chunk_indexes)
    chunks = []
    for ci in summary.chunk_indexes:
        if ci.chunk_start_offset + ci.chunk_length > summary_start:
            return False
        ids = frozenset(ci.message_index_offsets) if with_indexes else None
        chunks.append(ChunkRef(ci.message_start_time, ci.chunk_start_offset, ids))
    mfile.schemas, mfile.channels, mfile.chunks = summary.schemas, summary.channels, chunks
    mfile.statistics = stats
    mfile.counts = dict(stats.channel_message_counts)
    if stats.message_count:
        mfile.span = Span(stats.message_count, stats.message_start_time, stats.message_end_time)
    try:
        f.seek(0)
        for record in make_reader(f).iter_metadata():
            if record.name == METADATA_RECORD:
                mfile.rosbag2 = _rosbag2_map(record, mfile.path, warnings) or mfile.rosbag2
    except READ_ERRORS as exc:
        warnings.append(f'{mfile.path}: unreadable rosbag2 metadata record: {exc}')
    return True


def _scan(mfile, f, warnings):
    """Read records after the Header with StreamReader; return True if Data End was reached."""
    path, size = mfile.path, mfile.size
    pos = mfile.valid_bytes
    f.seek(pos)
    records = StreamReader(f, skip_magic=True, emit_chunks=True).records
    loose = []
    reached_end = False
    while True:
        try:
            record = next(records)
        except StopIteration:
            break
        except READ_ERRORS as exc:
            warnings.append(_stop_reason(f, pos, size, path, exc))
            break
        end = f.tell()
        opcode, length = _peek(f, pos, size)
        f.seek(end)
        try:
            if end != pos + 9 + length:
                raise _Corrupt(f'its fields take {end - pos - 9} of its {length} bytes')
            _take(mfile, record, pos, end, loose, warnings)
        except READ_ERRORS as exc:
            warnings.append(f'{path}: corrupt {_opname(opcode)} record at byte {pos} ({exc}); '
                            'ignored with the rest')
            break
        mfile.valid_bytes = pos = end
        if isinstance(record, (DataEnd, Footer)):
            reached_end = True
            break
    if loose:
        loose.sort(key=lambda m: m[0])
        mfile.chunks.append(ChunkRef(loose[0][0], 0, frozenset(m[1] for m in loose), loose))
    return reached_end


def _stop_reason(f, pos, size, path, exc):
    """Return the warning for the record at ``pos`` that StreamReader could not read."""
    peeked = _peek(f, pos, size)
    if peeked is None:
        where = 'inside a record header' if size > pos else 'after the last record'
        return (f'{path}: file ends at byte {size} {where}, without Data End/summary '
                '(writer did not finish)')
    opcode, length = peeked
    if pos + 9 + length > size:
        return (f'{path}: {_opname(opcode)} record at byte {pos} is truncated '
                f'({size - pos - 9} of {length} bytes); ignored with the rest')
    return f'{path}: corrupt {_opname(opcode)} record at byte {pos} ({exc}); ignored with the rest'


def _take(mfile, record, pos, end, loose, warnings):
    """Add one record read by StreamReader (``pos``..``end`` in the file) to ``mfile``."""
    if isinstance(record, Chunk):
        _take_chunk(mfile, record, pos)
    elif isinstance(record, Schema):
        mfile.schemas[record.id] = record
    elif isinstance(record, Channel):
        mfile.channels[record.id] = record
    elif isinstance(record, Message):
        loose.append((record.log_time, record.channel_id, record.publish_time,
                      end - len(record.data), len(record.data)))
        mfile.count(record.channel_id, record.log_time)
    elif isinstance(record, Metadata) and record.name == METADATA_RECORD:
        mfile.rosbag2 = _rosbag2_map(record, mfile.path, warnings) or mfile.rosbag2


def _chunk_data(chunk):
    """Return the records of a library Chunk (decompressed, CRC checked), as bytes."""
    if chunk.compression == '' and len(chunk.data) != chunk.uncompressed_size:
        raise _Corrupt(f'chunk holds {len(chunk.data)} bytes, header says '
                       f'{chunk.uncompressed_size}')
    stream, size = get_chunk_data_stream(chunk, validate_crc=True)
    raw = stream.read(size)
    if len(raw) != chunk.uncompressed_size:
        raise _Corrupt(f'chunk holds {len(raw)} bytes, header says {chunk.uncompressed_size}')
    return raw


def _records(raw):
    """Yield (opcode, body start, body end) of the records in ``raw``; _Corrupt on overrun.

    (The library's ``breakup_chunk`` trusts the lengths inside a chunk: a damaged one makes it
    read past its record or fail deep inside; here every length is checked first.)
    """
    pos, size = 0, len(raw)
    while pos < size:
        if pos + 9 > size:
            raise _Corrupt(f'record header overruns chunk at {pos}')
        opcode, length = _RECORD_HEADER.unpack_from(raw, pos)
        end = pos + 9 + length
        if end > size:
            raise _Corrupt(f'record of {length} bytes overruns chunk at {pos}')
        yield opcode, pos + 9, end
        pos = end


def _read_record(cls, raw, lo, hi):
    """Parse one Schema or Channel with the library; _Corrupt if it needs more than its bytes."""
    stream = ReadDataStream(io.BytesIO(raw[lo:hi]))
    record = cls.read(stream)
    if stream.count != hi - lo:
        raise _Corrupt(f'{cls.__name__} record fields do not fill the record')
    return record


def _take_chunk(mfile, chunk, pos):
    """Take a chunk's schemas, channels and message counts, only if all its records parse."""
    raw = _chunk_data(chunk)
    span, schemas, channels, counted = Span(), {}, {}, []
    for opcode, lo, hi in _records(raw):
        if opcode == _OP_MESSAGE:
            if hi - lo < _MESSAGE_HEADER.size:
                raise _Corrupt('message record too short')
            cid, _, log, _ = _MESSAGE_HEADER.unpack_from(raw, lo)
            counted.append((cid, log))
            span.add(log)
        elif opcode == Opcode.SCHEMA:
            record = _read_record(Schema, raw, lo, hi)
            schemas[record.id] = record
        elif opcode == Opcode.CHANNEL:
            record = _read_record(Channel, raw, lo, hi)
            channels[record.id] = record
    mfile.schemas.update(schemas)
    mfile.channels.update(channels)
    for cid, log in counted:
        mfile.count(cid, log)
    mfile.chunks.append(ChunkRef(span.start or 0, pos, frozenset(c for c, _ in counted)))


def chunk_messages(path, ref):
    """Return [(log ns, channel id, publish ns, data)] of one chunk in file order.

    Raises one of :data:`READ_ERRORS` or OSError if the chunk cannot be read.
    """
    with open(path, 'rb') as f:
        if ref.loose is not None:
            out = []
            for log, cid, pub, offset, size in ref.loose:
                f.seek(offset)
                out.append((log, cid, pub, f.read(size)))
            return out
        f.seek(ref.offset + _RECORD_HEADER.size)
        chunk = Chunk.read(ReadDataStream(f))
    raw = _chunk_data(chunk)
    out = []
    pos, size = 0, len(raw)
    record_header, message_header = _RECORD_HEADER.unpack_from, _MESSAGE_HEADER.unpack_from
    while pos < size:
        if pos + 9 > size:
            raise _Corrupt(f'record header overruns chunk at {pos}')
        opcode, length = record_header(raw, pos)
        end = pos + 9 + length
        if end > size:
            raise _Corrupt(f'record of {length} bytes overruns chunk at {pos}')
        if opcode == _OP_MESSAGE:
            if length < _MESSAGE_HEADER.size:
                raise _Corrupt('message record too short')
            cid, _, log, pub = message_header(raw, pos + 9)
            out.append((log, cid, pub, raw[pos + 9 + _MESSAGE_HEADER.size:end]))
        pos = end
    return out
