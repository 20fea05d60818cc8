"""The modules of fst_ros.bag one by one: yaml-cpp YAML, RIHS01 hashes, layering, the writer's
flush rule and one-write-per-chunk, the reader's tie order, recovery beside the bag."""
import ast
import io
import json
import struct
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from mcap.exceptions import EndOfFile
from mcap.records import Chunk, MessageIndex
from mcap.stream_reader import StreamReader

import fst_ros.bag.writer as writer_module
from fst_ros.bag import (BagError, BagReader, BagWriter, metadata_yaml, orig_dir, recover,
                         rihs01_hash, type_description_hash, yaml_dump)
from fst_ros.cli import bag as bag_cli
from fst_ros.msgs import topics

REPO = Path(__file__).resolve().parents[2]
BASE = 1_700_000_000_000_000_000
#: every message type fst_ros reads or writes
TYPES = sorted({topics.SPEED_TYPE, topics.POSITION_TYPE, topics.ODOMETRY_TYPE, topics.FORCE_TYPE,
                topics.DISPLACEMENT_TYPE, topics.DIAGNOSTICS_TYPE, topics.CLOCK_TYPE,
                'std_msgs/msg/Float64'})


# -- yamlio -----------------------------------------------------------------------------------

@pytest.mark.parametrize('path', sorted(REPO.glob('bags/*/metadata.yaml')),
                         ids=lambda p: p.parent.name)
def test_yaml_dump_reproduces_the_bundled_metadata_yaml_byte_for_byte(path):
    text = path.read_text(encoding='utf-8')
    assert yaml_dump(yaml.safe_load(text)) == text
    # metadata.yaml from the rosbag2 record's text without dumping twice: the same bytes
    metadata = yaml.safe_load(text)['rosbag2_bagfile_information']
    assert metadata_yaml(metadata) == metadata_yaml(None, yaml_dump(metadata)) == text


EDGE = ['', 'plain text', 'null', '~', 'true', 'No', '1.0', '1_000', '0x1f', '-a', 'a:b', 'a #b',
        'a"b\\c', 'line\nnext\ttab', '\x00\x07\x1b\x7f', '\x85\xa0\xe9', '\u2028\ufeff',
        '\U0001F600', ' lead', 'trail ', 'x' * 130, '/odom', "it's", '2001-12-14', '.inf']
#: what bagio.yaml_dump (the hand-written yaml-cpp emitter of b7d890a) wrote for EDGE
EDGE_YAML = [
    'custom_data:',
    '  "": ""',
    '  plain text: plain text',
    '  "null": "null"',
    '  "~": "~"',
    '  "true": "true"',
    '  "No": "No"',
    '  "1.0": "1.0"',
    '  "1_000": "1_000"',
    '  "0x1f": "0x1f"',
    '  "-a": "-a"',
    '  "a:b": "a:b"',
    '  "a #b": "a #b"',
    '  "a\\"b\\\\c": "a\\"b\\\\c"',
    '  "line\\nnext\\ttab": "line\\nnext\\ttab"',
    '  "\\x00\\x07\\x1b\\x7f": "\\x00\\x07\\x1b\\x7f"',
    '  "\\x85\\xa0\xe9": "\\x85\\xa0\xe9"',
    '  "\\u2028\\ufeff": "\\u2028\\ufeff"',
    '  "\U0001f600": "\U0001f600"',
    '  " lead": " lead"',
    '  "trail ": "trail "',
    '  ' + 'x' * 130 + ': ' + 'x' * 130,
    '  /odom: /odom',
    '  "it\'s": "it\'s"',
    '  "2001-12-14": "2001-12-14"',
    '  ".inf": ".inf"',
    'list:',
    '  - ""',
    '  - plain text',
    '  - "null"',
    '  - "~"',
    '  - "true"',
    '  - "No"',
    '  - "1.0"',
    '  - "1_000"',
    '  - "0x1f"',
    '  - "-a"',
    '  - "a:b"',
    '  - "a #b"',
    '  - "a\\"b\\\\c"',
    '  - "line\\nnext\\ttab"',
    '  - "\\x00\\x07\\x1b\\x7f"',
    '  - "\\x85\\xa0\xe9"',
    '  - "\\u2028\\ufeff"',
    '  - "\U0001f600"',
    '  - " lead"',
    '  - "trail "',
    '  - ' + 'x' * 130,
    '  - /odom',
    '  - "it\'s"',
    '  - "2001-12-14"',
    '  - ".inf"',
    'nested:',
    '  - k:',
    '      - ""',
    '      - "": []',
    '  - k:',
    '      - plain text',
    '      - plain text: []',
    '  - k:',
    '      - "null"',
    '      - "null": []',
    '  - []',
    '  - {}',
    '  - ~',
    '  - true',
    '  - 7',
]


def test_yaml_dump_quotes_escapes_and_indents_as_the_old_emitter():
    node = {'custom_data': {s: s for s in EDGE}, 'list': EDGE,
            'nested': [{'k': [s, {s: []}]} for s in EDGE[:3]] + [[], {}, None, True, 7]}
    text = yaml_dump(node)
    assert text == '\n'.join(EDGE_YAML)
    assert yaml.safe_load(text) == node
    # bare scalars and empty collections: no final newline, no document end marker
    assert [yaml_dump(x) for x in ('abc', '', None, 5, [], {}, ['a'])] == [
        'abc', '""', '~', '5', '[]', '{}', '- a']
    for bad in (1.5, object(), {'k': [2.0]}):
        with pytest.raises(TypeError):
            yaml_dump(bad)


# -- type hashes ------------------------------------------------------------------------------

def _installed_hash(type_name):
    pkg, _, name = type_name.split('/')
    path = Path(sys.prefix) / 'share' / pkg / 'msg' / f'{name}.json'
    hashes = json.loads(path.read_text())['type_hashes']
    return next(h['hash_string'] for h in hashes if h['type_name'] == type_name)


@pytest.mark.parametrize('type_name', TYPES)
def test_type_hash_is_computed_as_rosidl_does(type_name):
    assert type_description_hash(type_name) == _installed_hash(type_name)
    assert type_description_hash(type_name).startswith('RIHS01_')


def test_type_hash_ignores_default_values_and_reference_order():
    pkg, _, name = topics.FORCE_TYPE.split('/')
    description = json.loads((Path(sys.prefix) / 'share' / pkg / 'msg' / f'{name}.json')
                             .read_text())['type_description_msg']
    want = rihs01_hash(description)
    description['referenced_type_descriptions'].reverse()
    description['type_description']['fields'][0]['default_value'] = '42'
    assert rihs01_hash(description) == want
    description['type_description']['fields'][0]['name'] = 'renamed'
    assert rihs01_hash(description) != want
    assert type_description_hash('std_msgs/msg/NoSuchType') == ''
    with pytest.raises(BagError, match='pkg/msg/Type'):
        type_description_hash('not a type')


def test_type_hash_equals_what_rclpy_announces_in_the_graph(ros_domain_id):
    import time

    import rclpy
    from rclpy.context import Context

    from fst_ros.ros.messages import message_class
    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain_id)
    node = rclpy.create_node('type_hash_probe', context=ctx)
    try:
        for k, type_name in enumerate(TYPES):
            node.create_publisher(message_class(type_name), f'/probe_{k}', 1)
        deadline = time.monotonic() + 10
        announced = {}
        while len(announced) < len(TYPES) and time.monotonic() < deadline:
            for k, type_name in enumerate(TYPES):
                infos = node.get_publishers_info_by_topic(f'/probe_{k}')
                if infos:
                    announced[type_name] = str(infos[0].topic_type_hash)
            time.sleep(0.01)
        assert announced == {t: type_description_hash(t) for t in TYPES}
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)


# -- layering ---------------------------------------------------------------------------------

def test_the_bag_package_never_imports_rclpy():
    for path in sorted((REPO / 'fst_ros' / 'bag').glob('*.py')) + [REPO / 'fst_ros/cli/bag.py']:
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ''] if isinstance(node, ast.ImportFrom) else [])
            assert not any(n.split('.')[0] in ('rclpy', 'fst_ros.ros') or
                           n.startswith('fst_ros.ros') for n in names), (path, names)
    code = ('import sys, fst_ros.bag, fst_ros.cli.bag; '
            'print(sorted(m for m in sys.modules if m.split(".")[0] in ("rclpy", "mcap_ros2")))')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True, cwd=REPO).stdout
    assert out.strip() == '[]'


# -- writer -----------------------------------------------------------------------------------

class _Clock:
    """A fake time.monotonic for the writer module (seconds)."""

    def __init__(self):
        self.now = 1000.0

    def __call__(self):
        return self.now


@pytest.fixture
def clock(monkeypatch):
    fake = _Clock()
    monkeypatch.setattr(writer_module.time, 'monotonic', fake)
    return fake


def _float64(value):
    return b'\x00\x01\x00\x00' + struct.pack('<d', value)


def test_idle_node_writes_one_chunk_per_diagnostics_period(tmp_path, clock):
    """/diagnostics at 1 Hz for 10 min, waiting up to 10 s: 60 chunks (it was 614 for 614)."""
    bag = tmp_path / 'idle'
    with BagWriter(bag) as writer:
        writer.add_topic('/diagnostics', topics.DIAGNOSTICS_TYPE, flush_period_s=10.0)
        writer.add_topic('/position', topics.POSITION_TYPE)     # the writer default: 1 s
        for second in range(600):
            writer.write('/diagnostics', b'\x00\x01\x00\x00' + bytes(200),
                         BASE + second * 10**9)
            for tick in range(8):       # the node's 8 Hz wall-time timer (exact binary steps)
                clock.now += 0.125
                writer.flush_due()
            # on disk: everything that has waited 10 s
            assert writer.message_count - writer.flushed_message_count < 10
    reader = BagReader(bag)
    assert reader.recovered.chunks == 60 and reader.message_count == 600

    # an input message waits at most its 1 s, however long /diagnostics may wait
    bag = tmp_path / 'busy'
    with BagWriter(bag) as writer:
        writer.add_topic('/diagnostics', topics.DIAGNOSTICS_TYPE, flush_period_s=10.0)
        writer.add_topic('/position', topics.POSITION_TYPE)
        writer.write('/diagnostics', b'\x00\x01\x00\x00', BASE)
        clock.now += 5
        writer.write('/position', b'\x00\x01\x00\x00', BASE + 1)
        clock.now += 0.9
        assert not writer.flush_due() and writer.flushed_message_count == 0
        clock.now += 0.1
        assert writer.flush_due() and writer.flushed_message_count == 2
        assert not writer.flush_due()               # nothing new: nothing written


def _records(data):
    """The MCAP records of ``data`` (a piece of a file without magic)."""
    out = []
    try:
        for record in StreamReader(io.BytesIO(data), skip_magic=True, emit_chunks=True).records:
            out.append(record)
    except EndOfFile:
        pass
    return out


def test_each_chunk_goes_to_the_os_in_one_write(tmp_path, monkeypatch):
    writes = []
    real_write = writer_module.os.write

    def spy(fd, data):
        writes.append(bytes(data))
        return real_write(fd, data)
    monkeypatch.setattr(writer_module.os, 'write', spy)
    bag = tmp_path / 'w'
    writer = BagWriter(bag, chunk_size=2000, flush_period_s=None)
    writer.add_topic('/a', 'std_msgs/msg/Float64')
    writer.add_topic('/b', 'std_msgs/msg/Float64')
    assert len(writes) == 1                         # magic, Header, rosbag2 record
    for i in range(400):
        writer.write('/a' if i % 2 else '/b', _float64(i), BASE + i)
        # the file always ends after a complete chunk and its message indexes
        assert sum(map(len, writes)) == writer.mcap_path.stat().st_size
    chunk_writes = writes[1:]
    assert len(chunk_writes) > 5
    for data in chunk_writes:
        records = _records(data)
        assert isinstance(records[0], Chunk) and len(records) == 3
        assert all(isinstance(r, MessageIndex) for r in records[1:])
    flushed = writer.flushed_message_count
    before = len(writes)
    writer.flush()
    assert len(writes) == before + 1 and writer.flushed_message_count == 400 > flushed
    writer.flush()                                  # nothing new: no write
    assert len(writes) == before + 1
    writer.close()
    assert BagReader(bag).message_count == 400


def test_metadata_yaml_is_not_rewritten_when_nothing_changed(tmp_path, clock, monkeypatch):
    rewrites = []
    real = writer_module.write_text_atomic

    def spy(path, text, fsync):
        rewrites.append(text)
        real(path, text, fsync)
    monkeypatch.setattr(writer_module, 'write_text_atomic', spy)
    writer = BagWriter(tmp_path / 'm')
    writer.add_topic('/a', 'std_msgs/msg/Float64')
    assert len(rewrites) == 2                       # at open, on the new topic
    for _ in range(5):
        clock.now += 2
        assert not writer.flush_due()
        writer.flush()
    assert len(rewrites) == 2
    writer.write('/a', _float64(1.0), BASE)
    clock.now += 1
    assert writer.flush_due() and len(rewrites) == 3
    assert yaml.safe_load(rewrites[-1])['rosbag2_bagfile_information']['message_count'] == 1
    writer.close()
    assert len(rewrites) == 4


def test_flush_periods_are_checked(tmp_path):
    with pytest.raises(BagError, match='flush_period_s'):
        BagWriter(tmp_path / 'a', flush_period_s=0)
    with BagWriter(tmp_path / 'b') as writer:
        for bad in (-1, 'soon', float('inf'), True):
            with pytest.raises(BagError, match='/x: flush_period_s'):
                writer.add_topic('/x', 'std_msgs/msg/Float64', flush_period_s=bad)


# -- reader -----------------------------------------------------------------------------------

def test_equal_log_times_keep_file_order_across_chunks(tmp_path):
    """The replay is byte-deterministic only if ties keep one order: (chunk, position)."""
    bag = tmp_path / 'ties'
    written = []
    with BagWriter(bag, chunk_size=300, flush_period_s=None) as writer:
        for name in ('/a', '/b', '/c'):
            writer.add_topic(name, 'std_msgs/msg/Float64')
        for i in range(600):
            log = BASE + (i * 37 % 50) * 1000      # many messages share a log time
            topic = ('/a', '/b', '/c')[i % 3]
            writer.write(topic, _float64(i), log)
            written.append((topic, log, _float64(i)))
    reader = BagReader(bag)
    assert reader.recovered.chunks > 20
    got = [(m.topic, m.log_time_ns, m.data) for m in reader.messages()]
    assert got == sorted(written, key=lambda m: m[1])      # stable: write order within a tie
    assert [m for m in got if m[0] == '/b'] == sorted(
        [m for m in written if m[0] == '/b'], key=lambda m: m[1])
    scanned = BagReader(bag, scan=True)
    assert [(m.topic, m.log_time_ns, m.data) for m in scanned.messages()] == got
    assert scanned.statistics_mismatches() == []


# -- recovery ---------------------------------------------------------------------------------

def _killed_bag(path, n=200):
    writer = BagWriter(path, chunk_size=1000, flush_period_s=None)
    writer.add_topic('/a', 'std_msgs/msg/Float64')
    for i in range(n):
        writer.write('/a', _float64(i), BASE + i)
    writer.flush()
    writer.write('/a', _float64(-1.0), BASE + n)    # in the open chunk: lost
    return writer.flushed_message_count             # the "SIGKILL": never closed


def test_recover_keeps_the_originals_beside_the_bag_and_refuses_to_overwrite(tmp_path, capsys):
    bag = tmp_path / 'run'
    flushed = _killed_bag(bag)
    with open(bag / 'run_0.mcap', 'ab') as f:
        f.write(b'\x06\x00\x01')                  # half a record header after the last chunk
    before = {p.name: p.read_bytes() for p in bag.iterdir()}
    assert bag_cli.main(['recover', str(bag)]) == 0
    out = capsys.readouterr().out
    assert f'recovered {flushed} messages into run_0.mcap' in out
    assert f'original file(s) kept in {tmp_path / "run.orig"}/: run_0.mcap, metadata.yaml' in out
    assert orig_dir(bag) == tmp_path / 'run.orig'
    assert {p.name: p.read_bytes() for p in orig_dir(bag).iterdir()} == before
    assert sorted(p.name for p in bag.iterdir()) == ['metadata.yaml', 'run_0.mcap']
    assert sorted(p.name for p in tmp_path.iterdir()) == ['run', 'run.orig']   # no work dir
    assert BagReader(bag).recovered.complete and BagReader(bag).message_count == flushed
    assert BagReader(orig_dir(bag)).message_count == flushed   # the originals read as a bag

    other = tmp_path / 'other'
    _killed_bag(other)
    (tmp_path / 'other.orig').mkdir()
    before = {p.name: p.read_bytes() for p in other.iterdir()}
    with pytest.raises(BagError, match='other.orig: exists'):
        recover(other)
    assert bag_cli.main(['recover', str(other)]) == 2
    err = capsys.readouterr().err
    assert err.startswith('fst-bag: error: ') and err.count('\n') == 1 and 'other.orig' in err
    assert {p.name: p.read_bytes() for p in other.iterdir()} == before
    assert list((tmp_path / 'other.orig').iterdir()) == []


@pytest.mark.parametrize('line', ['  topics_with_message_count: 5', '  files: 7',
                                  '  relative_file_paths: 7', '  duration: 5', '    - 5',
                                  '  starting_time: [1]', '  storage_identifier: [a]',
                                  '        offered_qos_profiles: 3', '  x: [1'])
def test_cli_reports_a_hand_edited_metadata_yaml_without_a_traceback(tmp_path, capsys, line):
    bag = tmp_path / 'edited'
    _killed_bag(bag)
    lines = (bag / 'metadata.yaml').read_text().split('\n')
    key = line.strip().split(':')[0]
    at = next((k for k, text in enumerate(lines) if text.strip().startswith(key)), 5)
    lines[at] = line
    (bag / 'metadata.yaml').write_text('\n'.join(lines))
    assert bag_cli.main(['info', str(bag), '--verify']) in (1, 2)
    assert bag_cli.main(['recover', str(bag)]) in (0, 2)
    err = capsys.readouterr().err
    assert 'Traceback' not in err and all(e.startswith('fst-bag: ') for e in err.splitlines())
