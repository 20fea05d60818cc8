"""Turn a bag whose writer was killed into a finalised one (``fst-bag recover``).

rosbag2 has no equivalent (``ros2 bag reindex`` needs readable chunks and redoes only the
metadata) and the mcap library has none either, so this stays ours; it uses only the public
API of :class:`~fst_ros.bag.reader.BagReader` and :class:`~fst_ros.bag.writer.BagWriter`.

A killed bag is read (every complete chunk), rewritten into a new finalised bag beside it,
checked, and swapped in: afterwards ``<bag>/`` holds only the new ``<bag>_0.mcap`` and
``metadata.yaml``, and the original files (the damaged .mcap file(s) and the old metadata.yaml)
are kept, byte for byte, in the sibling directory ``<bag>.orig/`` (itself readable as a bag);
:func:`recover` refuses to run if ``<bag>.orig`` exists already.  A finalised .mcap with a wrong
or missing metadata.yaml only gets a new metadata.yaml; a healthy bag is left untouched.
"""
from __future__ import annotations

import dataclasses
import os
import shutil
from pathlib import Path

from fst_ros.bag.common import METADATA_FILE, SCHEMA_ENCODING, BagError
from fst_ros.bag.metadata import metadata_mismatches, metadata_yaml, write_text_atomic
from fst_ros.bag.msgdefs import message_definition
from fst_ros.bag.reader import BagReader
from fst_ros.bag.writer import BagWriter

__all__ = ['RecoverReport', 'orig_dir', 'recover']


@dataclasses.dataclass(frozen=True)
class RecoverReport:
    """Outcome of :func:`recover`: whether the bag changed, what it now holds, what was lost.

    ``originals``: where the replaced files are now (paths in :func:`orig_dir`);
    ``dropped_bytes``: bytes of incomplete data at the end of the damaged file(s).
    """

    bag_dir: Path
    changed: bool
    rewrote_mcap: bool
    messages: int
    topics: dict
    dropped_bytes: int
    mcap_path: Path
    originals: tuple
    warnings: tuple


def orig_dir(bag_dir):
    """Return the directory where :func:`recover` keeps the originals: ``<bag>.orig`` beside it."""
    bag = Path(bag_dir).resolve()
    return bag.with_name(bag.name + '.orig')


def recover(bag_dir):
    """Rewrite a killed bag in place into a finalised one; returns a RecoverReport.

    The original files move to ``<bag>.orig/`` (see the module docstring).  Raises BagError if
    ``bag_dir`` is not a bag directory, if ``<bag>.orig`` exists, or if the rewritten bag does
    not read back as the original did (the originals are then left untouched).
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
            write_text_atomic(bag / METADATA_FILE, metadata_yaml(actual), False)
        return RecoverReport(bag, bool(problems), False, reader.message_count,
                             dict(reader.recovered.topics), 0, reader.files[0], (),
                             tuple(reader.warnings + problems))
    originals = orig_dir(bag)
    if originals.exists() or originals.is_symlink():
        raise BagError(f'{originals}: exists (the originals of an earlier recovery?); '
                       'move it away first, not overwriting')
    return _rewrite(bag, reader, actual, originals)


def _copy_into(writer, reader, warnings):
    """Write every topic and message of ``reader`` with ``writer``; returns the topics kept."""
    definitions = reader.definitions()
    hashes = reader.type_hashes()
    kept = []
    for topic in reader.topics():
        encoding, definition = definitions.get(topic.type, (None, None))
        if definition is None:
            try:
                encoding, definition = SCHEMA_ENCODING, message_definition(topic.type)
            except BagError as exc:
                warnings.append(f'{topic.name} dropped: {exc}')
                continue
        writer.add_topic(topic.name, topic.type, topic.offered_qos_profiles, hashes[topic.name],
                         definition=definition, schema_encoding=encoding or SCHEMA_ENCODING)
        kept.append(topic.name)
    for message in reader.messages(kept):
        writer.write(message.topic, message.data, message.log_time_ns, message.publish_time_ns)
    return kept


def _rewrite(bag, reader, actual, originals):
    """Write what ``reader`` read into a new finalised bag replacing the damaged files."""
    warnings = list(reader.warnings)
    name = bag.resolve().name
    work = originals.with_name(f'.{name}.recover-{os.getpid()}')
    if work.exists():
        shutil.rmtree(work)
    work.mkdir()
    try:
        writer = BagWriter(work / name, flush_period_s=None, ros_distro=actual['ros_distro'],
                           custom_data=actual['custom_data'])
        with writer:
            kept = _copy_into(writer, reader, warnings)
        check = BagReader(writer.path)
        expected = {n: c for n, c in reader.recovered.topics.items() if n in kept}
        if not check.recovered.complete or check.recovered.topics != expected:
            raise BagError(f'{bag}: recovered bag does not verify, originals left untouched')
        originals.mkdir()
        moved = []
        for path in [*reader.files, bag / METADATA_FILE, bag / (METADATA_FILE + '.tmp')]:
            if path.is_file():      # metadata.yaml.tmp: left by a writer killed while renaming
                os.replace(path, originals / path.name)
                moved.append(originals / path.name)
        target = bag / writer.mcap_path.name
        os.replace(writer.mcap_path, target)
        os.replace(writer.metadata_path, bag / METADATA_FILE)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return RecoverReport(bag, True, True, check.message_count, dict(check.recovered.topics),
                         reader.recovered.dropped_bytes, target, tuple(moved), tuple(warnings))
