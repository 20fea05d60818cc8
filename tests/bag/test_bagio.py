"""fst_ros.bag writes rosbag2 (Jazzy) MCAP bags that independent readers accept.

Verified with rosbags AnyReader (no default typestore: types from the embedded schema text),
mcap + mcap-ros2-support and rclpy; crash safety with a SIGKILLed writer subprocess and with
files truncated at many byte offsets.
"""
import hashlib
import os
import shutil
import signal
import subprocess
import sys
import time
import zlib
from pathlib import Path

import pytest
import yaml
from mcap.data_stream import ReadDataStream
from mcap.reader import breakup_chunk, make_reader
from mcap.records import Chunk, Message, MessageIndex
from mcap.stream_reader import StreamReader
from mcap_ros2._dynamic import serialize_dynamic
from mcap_ros2.decoder import DecoderFactory
from rclpy.duration import Duration
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSPresetProfiles,
                       QoSProfile, ReliabilityPolicy)
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.highlevel import AnyReader

from fst_ros import bag as fst_bag
from fst_ros.bag import BagError, BagReader, BagWriter
from fst_ros.cli import bag as bag_cli
from fst_ros.ros.messages import decode, message_class

BASE = 1_700_000_000_000_000_000
N = 25
SEP = '=' * 80
INFINITE = {'sec': 9223372036, 'nsec': 854775807}
#: what `ros2 bag record` stores for a default publisher seen in the graph
RECORDER_QOS = [{'history': 'unknown', 'depth': 0, 'reliability': 'reliable',
                 'durability': 'volatile', 'deadline': INFINITE, 'lifespan': INFINITE,
                 'liveliness': 'automatic', 'liveliness_lease_duration': INFINITE,
                 'avoid_ros_namespace_conventions': False}]
CLOCK_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
TOPICS = [  # name, type, qos, type hash, writes
    ('/cmd_vel', 'geometry_msgs/msg/TwistStamped', None, '', N),
    ('/contact_point', 'geometry_msgs/msg/PointStamped',
     QoSPresetProfiles.SENSOR_DATA.value, '', N),
    ('/odom', 'nav_msgs/msg/Odometry', RECORDER_QOS,
     fst_bag.type_description_hash('nav_msgs/msg/Odometry'), N),
    ('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', None, '', N),
    ('/clock', 'rosgraph_msgs/msg/Clock', CLOCK_QOS, '', N),
    ('/rail_displacement', 'std_msgs/msg/Float64', None, '', N),
    ('/unused', 'geometry_msgs/msg/PointStamped', None, '', 0),
]
TOPIC_NAMES = [t[0] for t in TOPICS]
COUNTS = {t[0]: t[4] for t in TOPICS}
TYPES = {t[0]: t[1] for t in TOPICS}


def _write_msg(writer, topic, msg, log_time, publish_time=None):
    """Serialise ``msg`` with rclpy and write it (the bag package itself never imports rclpy)."""
    writer.write(topic, serialize_message(msg), log_time, publish_time)


def _msg(topic, i):
    """The i-th message of ``topic`` (rclpy object; values follow from i)."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import PointStamped, TwistStamped
    from nav_msgs.msg import Odometry
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64
    if topic == '/cmd_vel':
        m = TwistStamped()
        m.header.stamp.sec, m.header.stamp.nanosec = i, 7 * i
        m.header.frame_id = 'base_link'
        m.twist.linear.x, m.twist.angular.z = 0.5 * i, -0.25 * i
    elif topic == '/contact_point':
        m = PointStamped()
        m.header.frame_id = 'rail'
        m.point.x, m.point.y, m.point.z = float(i), 2.0 * i, -1e-3 * i
    elif topic == '/odom':
        m = Odometry()
        m.header.stamp.sec = 100 + i
        m.header.frame_id, m.child_frame_id = 'odom', 'base_link'
        m.pose.pose.position.x = 1.5 * i
        m.pose.covariance[0], m.pose.covariance[35] = float(i), -float(i)
        m.twist.twist.linear.x = 10.0 + i
    elif topic == '/diagnostics':
        m = DiagnosticArray()
        m.header.stamp.sec = i
        m.status = [DiagnosticStatus(level=bytes([i % 3]), name=f'fst/{i}', message='ok',
                                     hardware_id='hw', values=[KeyValue(key='k', value=str(i))])]
    elif topic == '/clock':
        m = Clock()
        m.clock.sec, m.clock.nanosec = i, 3 * i
    else:
        m = Float64(data=1e-4 * i)
    return m


def _values(topic, m):
    """The checked fields of a decoded message (rclpy, rosbags or mcap_ros2 object)."""
    if topic == '/cmd_vel':
        return (m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id,
                m.twist.linear.x, m.twist.angular.z)
    if topic in ('/contact_point', '/unused'):
        return (m.header.frame_id, m.point.x, m.point.y, m.point.z)
    if topic == '/odom':
        return (m.header.stamp.sec, m.header.frame_id, m.child_frame_id,
                m.pose.pose.position.x, float(m.pose.covariance[0]),
                float(m.pose.covariance[35]), m.twist.twist.linear.x)
    if topic == '/diagnostics':
        s = m.status[0]
        level = s.level[0] if isinstance(s.level, bytes) else int(s.level)
        return (m.header.stamp.sec, level, s.name, s.message, s.hardware_id,
                [(kv.key, kv.value) for kv in s.values])
    if topic == '/clock':
        return (m.clock.sec, m.clock.nanosec)
    return (m.data,)


def _times(k, i):
    """(log, publish) ns of message i of topic number k; /rail_displacement runs backwards."""
    step = (N - 1 - i) if TOPIC_NAMES[k] == '/rail_displacement' else i
    log = BASE + step * 10_000_000 + k * 1000
    return log, log - 500_000 - k


@pytest.fixture(scope='module')
def expected():
    """[(topic, i, log, publish, raw CDR)] of the sample bag, in write order."""
    out = []
    for i in range(N):
        for k, (name, _, _, _, count) in enumerate(TOPICS):
            if i < count:
                log, pub = _times(k, i)
                out.append((name, i, log, pub, serialize_message(_msg(name, i))))
    return out


@pytest.fixture(scope='module')
def sample_bag(tmp_path_factory, expected):
    """A finalised bag with all TOPICS written in several small chunks; returns its dir."""
    bag = tmp_path_factory.mktemp('bags') / 'sample'
    with BagWriter(bag, chunk_size=4096, ros_distro='jazzy') as writer:
        for name, type_name, qos, type_hash, _ in TOPICS:
            writer.add_topic(name, type_name, qos, type_hash)
        for n, (name, i, log, pub, raw) in enumerate(expected):
            if n % 2:
                writer.write(name, raw, log, pub)
            else:
                _write_msg(writer, name, _msg(name, i), log, pub)
    return bag


def _mcap(bag):
    return bag / f'{bag.name}_0.mcap'


def _expected_qos(qos):
    return fst_bag.normalize_qos(qos)


# -- independent readers ----------------------------------------------------------------------

def test_rosbags_anyreader_reads_all_topics_types_counts_times_and_values(sample_bag, expected):
    with AnyReader([sample_bag]) as reader:
        conns = {c.topic: c for c in reader.connections}
        assert {t: (c.msgtype, c.msgcount) for t, c in conns.items()} == {
            t: (TYPES[t], COUNTS[t]) for t in TOPIC_NAMES}
        assert reader.message_count == len(expected)
        assert reader.start_time == min(e[2] for e in expected)
        assert reader.end_time == max(e[2] for e in expected) + 1
        got = []
        for conn, log_time, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            # the schema text describes all the bytes: re-encoding gives as many back (rclpy
            # leaves garbage in alignment padding, so the bytes themselves may differ)
            assert len(reader.typestore.serialize_cdr(msg, conn.msgtype)) == len(raw)
            got.append((conn.topic, log_time, _values(conn.topic, msg)))
    want = sorted(((t, log, _values(t, _msg(t, i))) for t, i, log, _, _ in expected),
                  key=lambda e: e[1])
    assert got == want


def test_mcap_reader_sees_the_rosbag2_layout(sample_bag, expected):
    with open(_mcap(sample_bag), 'rb') as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        header, summary = reader.get_header(), reader.get_summary()
        assert header.profile == 'ros2'
        schemas = summary.schemas.values()
        assert sorted(s.name for s in schemas) == sorted(set(TYPES.values()))
        assert {s.encoding for s in schemas} == {'ros2msg'}
        for s in schemas:
            assert s.data.decode() == fst_bag.message_definition(s.name)
        by_topic = {c.topic: c for c in summary.channels.values()}
        assert list(by_topic) == TOPIC_NAMES
        for name, type_name, qos, type_hash, _ in TOPICS:
            channel = by_topic[name]
            assert channel.message_encoding == 'cdr'
            assert summary.schemas[channel.schema_id].name == type_name
            assert set(channel.metadata) == {'offered_qos_profiles', 'topic_type_hash'}
            assert yaml.safe_load(channel.metadata['offered_qos_profiles']) == \
                _expected_qos(qos)
            assert channel.metadata['topic_type_hash'] == type_hash
        assert by_topic['/odom'].metadata['topic_type_hash'].startswith('RIHS01_')
        stats = summary.statistics
        assert stats.message_count == len(expected)
        assert stats.channel_message_counts == {by_topic[t].id: n
                                                for t, n in COUNTS.items() if n}
        assert stats.message_start_time == min(e[2] for e in expected)
        assert stats.message_end_time == max(e[2] for e in expected)
        assert stats.chunk_count == len(summary.chunk_indexes) > 3
        assert stats.metadata_count == 2 and stats.schema_count == 6
        assert all(ci.compression == '' and ci.message_index_offsets
                   for ci in summary.chunk_indexes if ci.message_end_time)
        records = [r.metadata['serialized_metadata'] for r in reader.iter_metadata()]
        assert [r.name for r in reader.iter_metadata()] == ['rosbag2', 'rosbag2']
        first, last = (yaml.safe_load(r) for r in records)
        assert first['message_count'] == 0 and first['topics_with_message_count'] == []
        assert last == fst_bag.read_metadata(sample_bag)
        decoded = [(c.topic, m.log_time, m.publish_time, m.sequence, _values(c.topic, d))
                   for s, c, m, d in reader.iter_decoded_messages()]
        # two independent encoders driven by the embedded schema text agree byte for byte
        # (both zero the padding) and use exactly as many bytes as the recorded message
        encoders = {s.name: serialize_dynamic(s.name, s.data.decode()) for s in schemas}
        with AnyReader([sample_bag]) as anyreader:
            for s, c, m, d in reader.iter_decoded_messages():
                ours = encoders[s.name][s.name](d)
                theirs = anyreader.typestore.serialize_cdr(
                    anyreader.deserialize(m.data, s.name), s.name)
                assert ours == bytes(theirs) and len(ours) == len(m.data)
    assert decoded == sorted(((t, log, pub, 0, _values(t, _msg(t, i)))
                              for t, i, log, pub, _ in expected), key=lambda e: e[1])
    for chunk in _chunks(_mcap(sample_bag)):
        # rosbag2 writes no chunk CRC; the mcap library writes it with the summary CRC (kept on)
        assert chunk.uncompressed_crc == zlib.crc32(chunk.data) and chunk.compression == ''


def _chunks(path):
    return [r for r in StreamReader(open(path, 'rb'), emit_chunks=True).records
            if isinstance(r, Chunk)]


def test_rclpy_deserialises_every_message_exactly(sample_bag, expected):
    reader = BagReader(sample_bag)
    assert reader.recovered.complete and reader.warnings == []
    got = []
    for topic, type_name, data, log, pub in reader.messages():
        cls = message_class(type_name)
        msg = deserialize_message(data, cls)
        again = serialize_message(msg)
        assert len(again) == len(data) and deserialize_message(again, cls) == msg
        got.append((topic, log, pub, _values(topic, msg)))
    assert got == sorted(((t, log, pub, _values(t, _msg(t, i)))
                          for t, i, log, pub, _ in expected), key=lambda e: e[1])
    decoded = [(d.topic, d.log_time_ns, _values(d.topic, d.msg))
               for d in decode(reader.messages(['/odom', '/clock']))]
    assert decoded == [(t, log, v) for t, log, _, v in got if t in ('/odom', '/clock')]
    assert [(t.name, t.type, t.message_count) for t in reader.topics()] == [
        (t, TYPES[t], COUNTS[t]) for t in TOPIC_NAMES]
    assert BagReader(_mcap(sample_bag)).topics() == reader.topics()


# -- schema text ------------------------------------------------------------------------------

def _share(pkg, name):
    return (Path(sys.prefix) / 'share' / pkg / 'msg' / f'{name}.msg').read_text()


def test_schema_text_of_point_stamped_built_by_hand():
    expected = (_share('geometry_msgs', 'PointStamped')
                + '\n' + SEP + '\nMSG: geometry_msgs/Point\n' + _share('geometry_msgs', 'Point')
                + '\n' + SEP + '\nMSG: std_msgs/Header\n' + _share('std_msgs', 'Header')
                + '\n' + SEP + '\nMSG: builtin_interfaces/Time\n'
                + _share('builtin_interfaces', 'Time'))
    assert fst_bag.message_definition('geometry_msgs/msg/PointStamped') == expected
    assert expected.count('\n\n' + SEP + '\nMSG: ') == 3  # blank line before each separator


def test_schema_dependencies_sorted_depth_first_each_once():
    text = fst_bag.message_definition('nav_msgs/msg/Odometry')
    msg_lines = [line[5:] for line in text.split('\n') if line.startswith('MSG: ')]
    assert msg_lines == ['geometry_msgs/PoseWithCovariance', 'geometry_msgs/Pose',
                         'geometry_msgs/Point', 'geometry_msgs/Quaternion',
                         'geometry_msgs/TwistWithCovariance', 'geometry_msgs/Twist',
                         'geometry_msgs/Vector3', 'std_msgs/Header', 'builtin_interfaces/Time']
    assert text.count(SEP + '\n') == len(msg_lines)
    assert '/msg/' not in ''.join(msg_lines)
    # nav_msgs/Path needs std_msgs/Header twice (directly and via PoseStamped): emitted once
    text = fst_bag.message_definition('nav_msgs/msg/Path')
    assert [line[5:] for line in text.split('\n') if line.startswith('MSG: ')] == [
        'geometry_msgs/PoseStamped', 'geometry_msgs/Pose', 'geometry_msgs/Point',
        'geometry_msgs/Quaternion', 'std_msgs/Header', 'builtin_interfaces/Time']


def test_schema_text_matches_rosbag2_test_oracle(tmp_path, monkeypatch):
    msg_dir = tmp_path / 'share' / 'rosbag2_test_msgdefs' / 'msg'
    msg_dir.mkdir(parents=True)
    (msg_dir / 'BasicMsg.msg').write_text('float32 c\n')
    (msg_dir / 'ComplexMsg.msg').write_text('rosbag2_test_msgdefs/BasicMsg b\n')
    (msg_dir / 'RelativeMsg.msg').write_text('# BasicMsg in a comment\nBasicMsg[] a\n'
                                             'BasicMsg[3] b\nuint8 C=1\n')
    monkeypatch.setenv('AMENT_PREFIX_PATH', str(tmp_path))
    assert fst_bag.message_definition('rosbag2_test_msgdefs/msg/ComplexMsg') == (
        'rosbag2_test_msgdefs/BasicMsg b\n\n' + SEP
        + '\nMSG: rosbag2_test_msgdefs/BasicMsg\nfloat32 c\n')
    assert fst_bag.message_definition('rosbag2_test_msgdefs/msg/RelativeMsg') == (
        '# BasicMsg in a comment\nBasicMsg[] a\nBasicMsg[3] b\nuint8 C=1\n\n' + SEP
        + '\nMSG: rosbag2_test_msgdefs/BasicMsg\nfloat32 c\n')
    (msg_dir / 'Broken.msg').write_text('rosbag2_test_msgdefs/Missing m\n')
    with pytest.raises(BagError, match='Missing'):
        fst_bag.message_definition('rosbag2_test_msgdefs/msg/Broken')


# -- metadata.yaml ----------------------------------------------------------------------------

def test_metadata_yaml_key_order_counts_and_times(sample_bag, expected):
    text = (sample_bag / 'metadata.yaml').read_text()
    outer = yaml.safe_load(text)
    assert list(outer) == ['rosbag2_bagfile_information']
    meta = outer['rosbag2_bagfile_information']
    assert list(meta) == ['version', 'storage_identifier', 'duration', 'starting_time',
                          'message_count', 'topics_with_message_count', 'compression_format',
                          'compression_mode', 'relative_file_paths', 'files', 'custom_data',
                          'ros_distro']
    start, end = min(e[2] for e in expected), max(e[2] for e in expected)
    assert meta['version'] == 9 and meta['storage_identifier'] == 'mcap'
    assert meta['starting_time'] == {'nanoseconds_since_epoch': start}
    assert meta['duration'] == {'nanoseconds': end - start}
    assert meta['message_count'] == len(expected)
    assert meta['compression_format'] == meta['compression_mode'] == ''
    assert meta['relative_file_paths'] == ['sample_0.mcap']
    assert meta['files'] == [{'path': 'sample_0.mcap',
                              'starting_time': {'nanoseconds_since_epoch': start},
                              'duration': {'nanoseconds': end - start},
                              'message_count': len(expected)}]
    assert list(meta['files'][0]) == ['path', 'starting_time', 'duration', 'message_count']
    assert meta['custom_data'] is None and '\n  custom_data: ~\n' in text
    assert meta['ros_distro'] == 'jazzy'
    topics = meta['topics_with_message_count']
    assert [(t['topic_metadata']['name'], t['message_count']) for t in topics] == [
        (t, COUNTS[t]) for t in TOPIC_NAMES]
    channels = {c.topic: c for c in make_reader(open(_mcap(sample_bag), 'rb'))
                .get_summary().channels.values()}
    for entry, (name, type_name, qos, type_hash, _) in zip(topics, TOPICS):
        tm = entry['topic_metadata']
        assert list(entry) == ['topic_metadata', 'message_count']
        assert list(tm) == ['name', 'type', 'serialization_format', 'offered_qos_profiles',
                            'type_description_hash']
        assert (tm['type'], tm['serialization_format'], tm['type_description_hash']) == (
            type_name, 'cdr', type_hash)
        assert [list(q) for q in tm['offered_qos_profiles']] == [list(fst_bag.QOS_KEYS)]
        # rosbags drops a topic silently unless both QoS copies are equal
        assert tm['offered_qos_profiles'] == yaml.safe_load(
            channels[name].metadata['offered_qos_profiles']) == _expected_qos(qos)
    assert '    - topic_metadata:\n        name: /cmd_vel\n' in text
    assert '        type_description_hash: ""\n' in text


def test_metadata_matches_a_rosbags_written_golden_bag(tmp_path, sample_bag, expected):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.metadata import parse_qos
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    golden = tmp_path / 'golden'
    with Writer(golden, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {name: writer.add_connection(name, type_name, typestore=store,
                                             offered_qos_profiles=parse_qos(
                                                 _expected_qos(qos)))
                 for name, type_name, qos, _, _ in TOPICS}
        for name, _, log, _, raw in expected:
            writer.write(conns[name], log, raw)
    ours, theirs = fst_bag.read_metadata(sample_bag), fst_bag.read_metadata(golden)
    # rosbags computes the RIHS01 hash itself: it must equal the installed one we store
    assert store.hash_rihs01('nav_msgs/msg/Odometry') == TOPICS[2][3]

    def comparable(meta):
        meta = dict(meta, ros_distro=None, relative_file_paths=None,
                    files=[dict(f, path=None) for f in meta['files']])
        meta['topics_with_message_count'] = [
            dict(t, topic_metadata=dict(t['topic_metadata'], type_description_hash=None))
            for t in meta['topics_with_message_count']]
        return meta
    assert comparable(ours) == comparable(theirs)
    # and our reader reads the rosbags-written bag like our own
    assert [(m.topic, m.log_time_ns, _values(m.topic, m.msg))
            for m in decode(BagReader(golden).messages())] == [
        (m.topic, m.log_time_ns, _values(m.topic, m.msg))
        for m in decode(BagReader(sample_bag).messages())]
    with AnyReader([sample_bag]) as a, AnyReader([golden]) as b:
        assert [(c.topic, t, _values(c.topic, a.deserialize(r, c.msgtype)))
                for c, t, r in a.messages()] == [
            (c.topic, t, _values(c.topic, b.deserialize(r, c.msgtype)))
            for c, t, r in b.messages()]


def test_ros_distro_from_environment_and_custom_data(tmp_path, monkeypatch):
    monkeypatch.delenv('ROS_DISTRO', raising=False)
    with BagWriter(tmp_path / 'a'):
        pass
    assert fst_bag.read_metadata(tmp_path / 'a')['ros_distro'] == 'jazzy'
    monkeypatch.setenv('ROS_DISTRO', 'rolling')
    with BagWriter(tmp_path / 'b', custom_data={'run': 'underground 7', 'v': '1.0'}):
        pass
    meta = fst_bag.read_metadata(tmp_path / 'b')
    assert meta['ros_distro'] == 'rolling'
    assert meta['custom_data'] == {'run': 'underground 7', 'v': '1.0'}
    assert meta['message_count'] == 0 and meta['topics_with_message_count'] == []
    # rosbag2 keeps starting_time = nanoseconds::max() when nothing was recorded
    assert meta['starting_time'] == {'nanoseconds_since_epoch': 2**63 - 1}
    with AnyReader([tmp_path / 'b']) as reader:
        assert reader.message_count == 0


def test_qos_forms_and_exact_yaml_text():
    assert fst_bag.qos_profiles_yaml(None) == (
        '- history: keep_last\n  depth: 10\n  reliability: reliable\n  durability: volatile\n'
        '  deadline:\n    sec: 0\n    nsec: 0\n  lifespan:\n    sec: 0\n    nsec: 0\n'
        '  liveliness: system_default\n  liveliness_lease_duration:\n    sec: 0\n    nsec: 0\n'
        '  avoid_ros_namespace_conventions: false')
    assert fst_bag.qos_profiles_yaml(QoSPresetProfiles.DEFAULT.value) == \
        fst_bag.qos_profiles_yaml(None)
    sensor = fst_bag.normalize_qos(QoSPresetProfiles.SENSOR_DATA.value)[0]
    assert (sensor['history'], sensor['depth'], sensor['reliability']) == (
        'keep_last', 5, 'best_effort')
    profile = QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=0,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL,
                         liveliness=LivelinessPolicy.MANUAL_BY_TOPIC,
                         deadline=Duration(nanoseconds=2**63 - 1),
                         lifespan=Duration(seconds=1, nanoseconds=5))
    item = fst_bag.normalize_qos(profile)[0]
    assert list(item) == list(fst_bag.QOS_KEYS)
    assert (item['history'], item['durability'], item['liveliness']) == (
        'keep_all', 'transient_local', 'manual_by_topic')
    assert item['deadline'] == INFINITE and item['lifespan'] == {'sec': 1, 'nsec': 5}
    v8 = ('- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  deadline:\n'
          '    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n'
          '    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n'
          '    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false')
    assert fst_bag.normalize_qos(v8) == RECORDER_QOS
    assert fst_bag.qos_profiles_yaml([]) == '[]'
    with pytest.raises(BagError, match='missing'):
        fst_bag.normalize_qos([{'history': 'keep_last'}])
    with pytest.raises(BagError, match='reliability'):
        fst_bag.normalize_qos([dict(RECORDER_QOS[0], reliability='sometimes')])


# -- chunks and crash safety ------------------------------------------------------------------

def test_small_chunks_have_message_indexes_and_read_in_time_order(tmp_path):
    from std_msgs.msg import Float64
    bag = tmp_path / 'chunky'
    log_times = [BASE + ((i * 7919) % 300) * 1000 for i in range(300)]  # shuffled order
    with BagWriter(bag, chunk_size=600) as writer:
        writer.add_topic('/a', 'std_msgs/msg/Float64')
        writer.add_topic('/b', 'std_msgs/msg/Float64')
        for i, log in enumerate(log_times):
            _write_msg(writer, '/a' if i % 3 else '/b', Float64(data=float(i)), log)
    records = list(StreamReader(open(_mcap(bag), 'rb'), emit_chunks=True).records)
    chunks = [r for r in records if isinstance(r, Chunk)]
    indexes = [r for r in records if isinstance(r, MessageIndex)]
    assert len(chunks) > 20
    assert sum(len(r.records) for r in indexes) == 300
    summary = make_reader(open(_mcap(bag), 'rb')).get_summary()
    assert len(summary.chunk_indexes) == len(chunks)
    assert all(ci.message_index_length > 0 for ci in summary.chunk_indexes)
    ordered = sorted(log_times)
    with open(_mcap(bag), 'rb') as f:
        assert [m.log_time for _, _, m in make_reader(f).iter_messages()] == ordered
    reader = BagReader(bag)
    assert [m.log_time_ns for m in reader.messages()] == ordered
    assert [m.log_time_ns for m in reader.messages('/b')] == sorted(log_times[::3])
    with AnyReader([bag]) as anyreader:
        assert [t for _, t, _ in anyreader.messages()] == ordered


def test_wall_time_and_flush_close_chunks_on_disk(tmp_path):
    from std_msgs.msg import Float64
    bag = tmp_path / 'live'
    writer = BagWriter(bag, flush_period_s=0.05)
    writer.add_topic('/x', 'std_msgs/msg/Float64')
    assert fst_bag.read_metadata(bag)['topics_with_message_count'][0]['message_count'] == 0
    writer.flush()  # no message yet: the library writes no chunk (schema, channel wait)
    for i in range(6):
        _write_msg(writer, '/x', Float64(data=float(i)), BASE + i)
        time.sleep(0.06)
    # writes 0, 2, 4 open a chunk; 1, 3, 5 find it older than 50 ms and close it
    assert writer.flushed_message_count == 6
    _write_msg(writer, '/x', Float64(data=6.0), BASE + 6)
    assert writer.flushed_message_count == 6  # just opened: stays in memory
    live = BagReader(bag)
    assert not live.recovered.complete and live.message_count == 6
    assert [d.msg.data for d in decode(live.messages())] == [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]
    writer.flush()
    assert writer.flushed_message_count == 7 == BagReader(bag).message_count
    assert fst_bag.read_metadata(bag)['message_count'] == 7
    writer.close()
    writer.close()
    assert len(_chunks(_mcap(bag))) == 4    # (0, 1), (2, 3), (4, 5), (6)
    assert BagReader(bag).recovered.complete


CHILD = r'''
import sys, time
from fst_ros.bag import BagWriter
from geometry_msgs.msg import PointStamped
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64
w = BagWriter(sys.argv[1], flush_period_s=0.05)
w.add_topic('/p', 'geometry_msgs/msg/PointStamped')
w.add_topic('/f', 'std_msgs/msg/Float64')
last, i = -1, 0
while True:
    m = PointStamped()
    m.point.x, m.point.y = float(i), -2.0 * i
    w.write('/p', serialize_message(m), 10**18 + 2000 * i, 10**18 + 2000 * i - 7)
    w.write('/f', serialize_message(Float64(data=0.5 * i)), 10**18 + 2000 * i + 1000)
    i += 1
    if w.flushed_message_count != last:
        last = w.flushed_message_count
        print('flushed', last, flush=True)
    time.sleep(0.001)
'''


def test_sigkilled_writer_leaves_a_readable_and_recoverable_bag(tmp_path):
    bag = tmp_path / 'killed'
    child = subprocess.Popen([sys.executable, '-c', CHILD, str(bag)], stdout=subprocess.PIPE,
                             text=True)
    flushed, reports, deadline = 0, 0, time.monotonic() + 30
    try:
        for line in child.stdout:
            flushed, reports = int(line.split()[1]), reports + 1
            if (flushed >= 300 and reports >= 5) or time.monotonic() > deadline:
                break
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=10)
    assert child.returncode == -signal.SIGKILL and flushed >= 300
    snapshot = fst_bag.read_metadata(bag)  # written while running
    assert [t['topic_metadata']['name'] for t in snapshot['topics_with_message_count']] == [
        '/p', '/f']
    reader = BagReader(bag)
    assert not reader.recovered.complete and reader.warnings
    # the child may flush (and rewrite metadata.yaml) once more between its last report and
    # the kill, so both are lower bounds
    assert reader.message_count >= max(flushed, snapshot['message_count'])
    p_msgs = list(decode(reader.messages('/p')))
    f_msgs = list(decode(reader.messages('/f')))
    assert [(d.msg.point.x, d.msg.point.y) for d in p_msgs] == [
        (float(i), -2.0 * i) for i in range(len(p_msgs))]
    assert [(d.log_time_ns, d.publish_time_ns) for d in p_msgs] == [
        (10**18 + 2000 * i, 10**18 + 2000 * i - 7) for i in range(len(p_msgs))]
    assert [d.msg.data for d in f_msgs] == [0.5 * i for i in range(len(f_msgs))]
    counts = dict(reader.recovered.topics)
    before = {p.name: p.read_bytes() for p in bag.iterdir()}

    report = fst_bag.recover(bag)
    assert report.changed and report.rewrote_mcap and report.messages == reader.message_count
    # the originals are kept beside the bag, which holds only the recovered bag
    orig = tmp_path / 'killed.orig'
    assert report.originals == tuple(orig / name for name in (
        'killed_0.mcap', 'metadata.yaml', 'metadata.yaml.tmp') if name in before)
    assert {p.name: p.read_bytes() for p in orig.iterdir()} == before   # byte for byte
    assert sorted(p.name for p in bag.iterdir()) == ['killed_0.mcap', 'metadata.yaml']
    meta = fst_bag.read_metadata(bag)
    assert meta['message_count'] == reader.message_count
    assert {t['topic_metadata']['name']: t['message_count']
            for t in meta['topics_with_message_count']} == counts
    with AnyReader([bag]) as anyreader:
        assert {c.topic: c.msgcount for c in anyreader.connections} == counts
        values = [anyreader.deserialize(raw, c.msgtype).point.x
                  for c, _, raw in anyreader.messages() if c.topic == '/p']
    assert values == [float(i) for i in range(counts['/p'])]
    digest = hashlib.sha256(_mcap(bag).read_bytes()).hexdigest()
    again = fst_bag.recover(bag)
    assert not again.changed
    assert hashlib.sha256(_mcap(bag).read_bytes()).hexdigest() == digest


def test_truncated_at_any_offset_never_raises(tmp_path, sample_bag, expected):
    data = _mcap(sample_bag).read_bytes()
    with open(_mcap(sample_bag), 'rb') as f:
        summary = make_reader(f).get_summary()
        per_chunk = []
        for ci in summary.chunk_indexes:
            f.seek(ci.chunk_start_offset + 9)
            n = sum(isinstance(r, Message)
                    for r in breakup_chunk(Chunk.read(ReadDataStream(f))))
            per_chunk.append((ci.chunk_start_offset + ci.chunk_length, n,
                              ci.message_index_length))
    first_chunk = min(ci.chunk_start_offset for ci in summary.chunk_indexes)
    summary_start = int.from_bytes(data[-37 + 9:-37 + 17], 'little')
    offsets = {0, 3, 8, 12, 20, first_chunk - 1, summary_start - 13, summary_start - 5,
               summary_start, summary_start + 7, (summary_start + len(data)) // 2,
               len(data) - 37, len(data) - 8, len(data) - 1}
    for end, _, index_length in per_chunk[:5]:
        offsets |= {end - 200, end - 1, end, end + 3, end + index_length}
    assert len(offsets) > 30
    cut = tmp_path / 'cut.mcap'
    for offset in sorted(offsets):
        cut.write_bytes(data[:offset])
        reader = BagReader(cut)
        if offset >= summary_start:  # all data and Data End present, summary damaged
            want = len(expected)
        else:
            want = sum(n for end, n, _ in per_chunk if end <= offset)
        assert reader.message_count == want, offset
        assert not reader.recovered.complete and reader.warnings, offset
        assert reader.recovered.valid_bytes <= offset
        got = list(reader.messages())
        assert len(got) == want
        assert [m.log_time_ns for m in got] == sorted(m.log_time_ns for m in got)
    # a killed bag directory cut inside a chunk recovers into a bag rosbags reads fully
    bag = tmp_path / 'sample'
    shutil.copytree(sample_bag, bag)
    end = per_chunk[3][0]
    _mcap(bag).write_bytes(data[:end - 100])
    report = fst_bag.recover(bag)
    want = sum(n for e, n, _ in per_chunk if e <= end - 100)
    assert report.messages == want and report.dropped_bytes > 0
    with AnyReader([bag]) as anyreader:
        assert anyreader.message_count == want
        assert {c.topic for c in anyreader.connections} == set(TOPIC_NAMES)


def test_file_cut_after_opening_skips_chunks_with_a_warning(tmp_path, sample_bag):
    path = tmp_path / 'shrinks.mcap'
    shutil.copy(_mcap(sample_bag), path)
    reader = BagReader(path)
    assert reader.recovered.complete
    path.write_bytes(path.read_bytes()[:20000])
    got = list(reader.messages())
    assert 0 < len(got) < reader.message_count
    assert any('unreadable' in w for w in reader.warnings)


def test_recover_leaves_healthy_bag_alone_and_fixes_only_metadata(tmp_path, sample_bag):
    bag = tmp_path / 'sample'
    shutil.copytree(sample_bag, bag)
    before = {p.name: p.read_bytes() for p in bag.iterdir()}
    report = fst_bag.recover(bag)
    assert not report.changed
    assert {p.name: p.read_bytes() for p in bag.iterdir()} == before
    (bag / 'metadata.yaml').unlink()
    report = fst_bag.recover(bag)
    assert report.changed and not report.rewrote_mcap
    assert (bag / 'metadata.yaml').read_bytes() == before['metadata.yaml']
    assert _mcap(bag).read_bytes() == before['sample_0.mcap']


# -- errors and CLI ---------------------------------------------------------------------------

def test_clear_errors(tmp_path):
    (tmp_path / 'full').mkdir()
    (tmp_path / 'full' / 'x').write_text('x')
    with pytest.raises(BagError, match='not an empty directory'):
        BagWriter(tmp_path / 'full')
    (tmp_path / 'empty').mkdir()
    writer = BagWriter(tmp_path / 'empty')
    writer.add_topic('/a', 'std_msgs/msg/Float64')
    writer.add_topic('/a', 'std_msgs/msg/Float64')  # identical again: no-op
    with pytest.raises(BagError, match='/nope'):
        writer.write('/nope', b'\x00\x01\x00\x00', 1)
    with pytest.raises(BagError, match='exists already'):
        writer.add_topic('/a', 'std_msgs/msg/Int32')
    with pytest.raises(BagError, match='pkg/msg/Type'):
        writer.add_topic('/b', 'std_msgs/Float64')
    with pytest.raises(BagError, match='no message definition'):
        writer.add_topic('/b', 'std_msgs/msg/NoSuchType')
    with pytest.raises(BagError, match='nanoseconds'):
        writer.write('/a', b'\x00\x01\x00\x00', 1.5)
    with pytest.raises(BagError, match='2\\*\\*63'):
        writer.write('/a', b'\x00\x01\x00\x00', -1)
    writer.close()
    writer.close()
    shutil.copytree(tmp_path / 'empty', tmp_path / 'empty_ok')
    with pytest.raises(BagError, match='closed'):
        writer.write('/a', b'\x00\x01\x00\x00', 1)
    with pytest.raises(BagError, match='closed'):
        writer.add_topic('/c', 'std_msgs/msg/Float64')
    assert isinstance(BagError('x'), ValueError)
    junk = tmp_path / 'junk.mcap'
    junk.write_bytes(b'this is not an MCAP file at all\n' * 4)
    with pytest.raises(BagError, match='not an MCAP file'):
        BagReader(junk)
    shutil.copy(junk, tmp_path / 'empty' / 'empty_0.mcap')
    with pytest.raises(BagError, match='not an MCAP file'):
        BagReader(tmp_path / 'empty')
    with pytest.raises(BagError, match='no such'):
        BagReader(tmp_path / 'missing')
    with pytest.raises(BagError, match='/nope'):
        BagReader(tmp_path / 'empty_ok').messages(['/a', '/nope'])


def test_cli_info_verify_and_recover(tmp_path, sample_bag, expected, capsys):
    proc = subprocess.run([sys.executable, '-m', 'fst_ros.cli.bag', '--help'],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and 'usage: fst-bag' in proc.stdout
    assert bag_cli.main(['info', str(sample_bag), '--verify']) == 0
    out = capsys.readouterr().out
    start, end = min(e[2] for e in expected), max(e[2] for e in expected)
    assert 'Files:             sample_0.mcap\n' in out
    assert f'Messages:          {len(expected)}\n' in out
    assert f'Duration:          {bag_cli.format_seconds(end - start)}s\n' in out
    assert f'({bag_cli.format_seconds(start)})' in out
    assert ('Topic information: Topic: /cmd_vel | Type: geometry_msgs/msg/TwistStamped | '
            f'Count: {N} | Serialization Format: cdr\n') in out
    assert '                   Topic: /unused | Type: geometry_msgs/msg/PointStamped | ' \
        'Count: 0 | Serialization Format: cdr' in out
    assert 'Verify:            OK' in out
    bag = tmp_path / 'sample'
    shutil.copytree(sample_bag, bag)
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())
    odom = meta['rosbag2_bagfile_information']['topics_with_message_count'][2]
    odom['message_count'] = 3
    odom['topic_metadata']['offered_qos_profiles'][0]['depth'] = 99
    (bag / 'metadata.yaml').write_text(yaml.safe_dump(meta, sort_keys=False))
    assert bag_cli.main(['info', str(bag), '--verify']) == 1
    out = capsys.readouterr().out
    assert '/odom: message count: metadata.yaml 3, .mcap 25' in out
    assert 'rosbags would skip the topic' in out
    assert bag_cli.main(['recover', str(bag)]) == 0
    assert 'rewrote metadata.yaml' in capsys.readouterr().out
    assert bag_cli.main(['info', str(bag), '--verify']) == 0
    assert 'Verify:            OK' in capsys.readouterr().out
    _mcap(bag).write_bytes(_mcap(bag).read_bytes()[:5000])
    assert bag_cli.main(['info', str(bag), '--verify']) == 1
    assert 'not finalised' in capsys.readouterr().out
    assert bag_cli.main(['recover', str(bag)]) == 0
    assert f'kept in {tmp_path / "sample.orig"}/: sample_0.mcap, metadata.yaml' in \
        capsys.readouterr().out
    assert bag_cli.main(['info', str(bag / 'nope')]) == 2
    assert 'error' in capsys.readouterr().err
    assert os.path.exists(tmp_path / 'sample.orig' / 'sample_0.mcap')
    assert sorted(p.name for p in bag.iterdir()) == ['metadata.yaml', 'sample_0.mcap']


def test_info_of_a_bag_cut_before_its_first_byte_says_so(tmp_path, capsys):
    """A 0-byte .mcap (recorder killed at once) is a truncated bag: a warning, no time span
    (it printed 'Start: Apr 11 2262', int64 max, and nothing else)."""
    empty = tmp_path / 'empty.mcap'
    empty.write_bytes(b'')
    assert bag_cli.main(['info', str(empty)]) == 0
    captured = capsys.readouterr()
    assert 'warning:' in captured.err and 'truncated to 0 bytes' in captured.err
    assert '2262' not in captured.out and 'Messages:          0' in captured.out
