"""fst-bag: inspect and repair rosbag2 MCAP bags (written by fst_ros or by rosbag2).

``fst-bag info BAG [--verify]`` prints what ``ros2 bag info`` prints, from metadata.yaml (a bare
.mcap: from its summary); ``--verify`` re-counts the records of the .mcap file(s) and reports
every difference (exit code 1).  ``fst-bag recover BAG`` turns a bag whose writer was killed into
a finalised one and keeps the original files in the sibling directory ``BAG.orig/`` (see
:func:`fst_ros.bag.recover`).  Bad input gives one ``fst-bag: error: ...`` line and exit code 2.
"""
import argparse
import sys
import time
from pathlib import Path

from fst_ros.bag import (METADATA_FILE, BagError, BagReader, metadata_mismatches, orig_dir,
                         read_metadata, recover)

_INDENT = ' ' * 19  # width of the longest label, 'Topic information: '


def format_size(size):
    """Return a byte count as rosbag2 prints it ('15.8 KiB', '512 B')."""
    value, units = float(size), ('B', 'KiB', 'MiB', 'GiB', 'TiB')
    index = 0
    while value >= 1024 and index < len(units) - 1:
        value /= 1024
        index += 1
    return f'{value:.0f} {units[index]}' if index == 0 else f'{value:.1f} {units[index]}'


def format_seconds(ns):
    """Return int nanoseconds as seconds with 9 decimals ('2.997599421')."""
    sign = '-' if ns < 0 else ''
    sec, frac = divmod(abs(ns), 1_000_000_000)
    return f'{sign}{sec}.{frac:09d}'


def format_time_point(ns):
    """Return a time in int ns since the epoch as local date, time and seconds."""
    sec, frac = divmod(ns, 1_000_000_000)
    try:
        t = time.localtime(sec)
    except (OverflowError, OSError, ValueError):
        return f'({format_seconds(ns)})'
    stamp = f'{time.strftime("%b", t)} {t.tm_mday:>2} {t.tm_year} {time.strftime("%H:%M:%S", t)}'
    return f'{stamp}.{frac:09d} ({format_seconds(ns)})'


def _map(value):
    """``value`` if it is a map, else an empty one (metadata.yaml may be hand-edited)."""
    return value if isinstance(value, dict) else {}


def _int(value):
    """``value`` if it is an int (not a bool), else 0."""
    return value if isinstance(value, int) and not isinstance(value, bool) else 0


def format_info(metadata, bag_size):
    """Return the `ros2 bag info` text of a BagMetadata map (``bag_size`` in bytes)."""
    metadata = _map(metadata)
    start = _int(_map(metadata.get('starting_time')).get('nanoseconds_since_epoch', 0))
    duration = _int(_map(metadata.get('duration')).get('nanoseconds', 0))
    if not metadata.get('message_count'):
        start = duration = 0                 # no messages: no time span (not int64 max)
    files = metadata.get('relative_file_paths') or []
    files = files if isinstance(files, list) else [files]
    lines = ['',
             'Files:             ' + ('\n' + _INDENT).join(str(f) for f in files),
             f'Bag size:          {format_size(bag_size)}',
             f'Storage id:        {metadata.get("storage_identifier", "")}',
             f'ROS Distro:        {metadata.get("ros_distro") or "unknown"}',
             f'Duration:          {format_seconds(duration)}s',
             f'Start:             {format_time_point(start)}',
             f'End:               {format_time_point(start + duration)}',
             f'Messages:          {metadata.get("message_count", 0)}']
    topics = []
    entries = metadata.get('topics_with_message_count') or []
    for entry in entries if isinstance(entries, list) else []:
        entry = _map(entry)
        meta = _map(entry.get('topic_metadata'))
        topics.append(f'Topic: {meta.get("name")} | Type: {meta.get("type")} | '
                      f'Count: {entry.get("message_count")} | '
                      f'Serialization Format: {meta.get("serialization_format")}')
    lines.append('Topic information: ' + ('\n' + _INDENT).join(topics))
    return '\n'.join(lines)


def _load_metadata(bag):
    """Return (BagMetadata map, bag size in bytes, note or None) for a bag dir or .mcap."""
    if bag.is_dir() and (bag / METADATA_FILE).is_file():
        metadata = read_metadata(bag)
        names = metadata.get('relative_file_paths') or []
        files = [bag / Path(str(f)).name for f in (names if isinstance(names, list) else [])]
        return metadata, sum(f.stat().st_size for f in files if f.is_file()), None
    reader = BagReader(bag)
    notes = [] if bag.is_file() else [f'{bag}: no metadata.yaml, read from the .mcap data']
    notes += [f'warning: {w}' for w in reader.warnings]     # e.g. truncated mid-write
    return (reader.bag_metadata(), sum(p.stat().st_size for p in reader.files),
            '; '.join(notes) or None)


def _verify(bag, metadata):
    """Return (problems, summary line) after re-counting the .mcap record by record."""
    reader = BagReader(bag, scan=True)
    actual = reader.bag_metadata()
    problems = list(reader.warnings)
    problems += reader.statistics_mismatches()
    problems += metadata_mismatches(metadata, actual)
    if not reader.recovered.complete:
        problems.append('not finalised (no valid summary/footer): run `fst-bag recover`')
    done = (f're-counted {reader.message_count} messages in {reader.recovered.chunks} chunks '
            f'of {", ".join(p.name for p in reader.files)}')
    return problems, done


def _info(args):
    bag = Path(args.bag)
    metadata, size, note = _load_metadata(bag)
    if note:
        print(f'fst-bag: {note}', file=sys.stderr)
    print(format_info(metadata, size))
    if not args.verify:
        return 0
    problems, done = _verify(bag, metadata)
    if not problems:
        print(f'Verify:            OK ({done})')
        return 0
    print(f'Verify:            {len(problems)} problem(s) ({done})')
    for problem in problems:
        print(_INDENT + problem)
    return 1


def _recover(args):
    report = recover(args.bag)
    if not report.changed:
        print(f'{report.bag_dir}: finalised and metadata.yaml matches the data, nothing to do')
        return 0
    if not report.rewrote_mcap:
        print(f'{report.bag_dir}: .mcap is finalised; rewrote metadata.yaml '
              f'({report.messages} messages)')
    else:
        topics = ', '.join(f'{name} {count}' for name, count in report.topics.items())
        print(f'{report.bag_dir}: recovered {report.messages} messages into '
              f'{report.mcap_path.name} ({topics})')
        print(f'original file(s) kept in {orig_dir(report.bag_dir)}/: '
              f'{", ".join(p.name for p in report.originals)}; '
              f'{report.dropped_bytes} bytes of incomplete data dropped')
    for warning in report.warnings:
        print(f'  note: {warning}')
    return 0


def build_parser():
    """Return the argparse parser of fst-bag."""
    parser = argparse.ArgumentParser(
        prog='fst-bag', description='Inspect and repair rosbag2 MCAP bags.')
    sub = parser.add_subparsers(dest='command', required=True, metavar='COMMAND')
    info = sub.add_parser('info', help='print what `ros2 bag info` prints (from metadata.yaml)',
                          description='Print bag information from metadata.yaml (a bare .mcap: '
                                      'from its summary), as `ros2 bag info` does.')
    info.add_argument('bag', metavar='BAG', help='bag directory or .mcap file')
    info.add_argument('--verify', action='store_true',
                      help='re-count the .mcap records and report mismatches (exit code 1)')
    info.set_defaults(func=_info)
    rec = sub.add_parser('recover', help='finalise a bag whose writer was killed',
                         description='Rewrite a killed bag in place into a finalised bag with '
                                     'summary and a correct metadata.yaml; the original files '
                                     'move to the sibling directory BAG.orig/ (refused if it '
                                     'exists).')
    rec.add_argument('bag', metavar='BAG', help='bag directory')
    rec.set_defaults(func=_recover)
    return parser


def main(args=None):
    """Run fst-bag; returns the process exit code (0 ok, 1 verify found problems, 2 error)."""
    parsed = build_parser().parse_args(args)
    try:
        return parsed.func(parsed)
    except BagError as exc:
        print(f'fst-bag: error: {exc}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
