"""The bundled train-run bags (bags/) and their generator fst_ros.sim (fst-make-bags).

Every bag is read back by independent readers (rosbags AnyReader without a default typestore,
mcap's reader, rclpy's deserialiser) and checked against metadata.yaml, the generator's own
account (counts, faults) and the physics of the run; the bundled files must be byte-identical
to what the code writes, in this process and in a fresh one.
"""
import functools
import math
import os
import subprocess
import sys
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytest
from scipy.integrate import trapezoid
import yaml
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader

from fst_ros.bag import BagError
from fst_ros.cli.make_bags import main
from fst_ros.sim.bagfiles import make_bags
from fst_ros.sim.bundled import run_specs
from fst_ros.sim.kinematics import ProfileBuilder, speed_change
from fst_ros.sim.runs import simulate, start_time_ns
from fst_ros.sim.sensors import SpeedSensor, measure_speed

REPO = Path(__file__).resolve().parents[2]
BAGS = REPO / 'bags'
SPECS = run_specs()
NAMES = list(SPECS)
TYPES = {'/speed': 'geometry_msgs/msg/TwistStamped',
         '/position': 'geometry_msgs/msg/PointStamped', '/odom': 'nav_msgs/msg/Odometry'}
MB5 = 5 * 1024 * 1024
NS = 1_000_000_000


class Msg(NamedTuple):
    """One decoded message: times (ns), frame, speed (m/s), chainage (m), the other fields."""

    log: int
    stamp: int
    frame: str
    speed: float
    chainage: float
    child: str
    others: tuple


def _decode(topic, m):
    """Return (speed, chainage, child frame, other fields) of a decoded message."""
    if topic == '/speed':
        lin, ang = m.twist.linear, m.twist.angular
        return lin.x, math.nan, '', (lin.y, lin.z, ang.x, ang.y, ang.z)
    if topic == '/position':
        return math.nan, m.point.x, '', (m.point.y, m.point.z)
    pose, twist = m.pose.pose, m.twist.twist
    q = pose.orientation
    cov_p, cov_t = list(m.pose.covariance), list(m.twist.covariance)
    others = (pose.position.y, pose.position.z, q.x, q.y, q.z, q.w - 1.0, *cov_p[1:],
              twist.linear.y, twist.linear.z, twist.angular.x, twist.angular.y,
              twist.angular.z, *cov_t[1:])
    return twist.linear.x, pose.position.x, m.child_frame_id, others


@functools.lru_cache(maxsize=None)
def bundled(name):
    """{topic: [Msg] in log-time order} and {topic: type} of a bundled bag (rosbags)."""
    out, types = {}, {}
    with AnyReader([BAGS / name]) as reader:
        for conn in reader.connections:
            types[conn.topic] = conn.msgtype
            out[conn.topic] = []
        for conn, log, raw in reader.messages():
            m = reader.deserialize(raw, conn.msgtype)
            stamp = m.header.stamp.sec * NS + m.header.stamp.nanosec
            out[conn.topic].append(Msg(log, stamp, m.header.frame_id,
                                       *_decode(conn.topic, m)))
    return out, types


def _metadata(name):
    return yaml.safe_load((BAGS / name / 'metadata.yaml').read_text())[
        'rosbag2_bagfile_information']


def _layout(spec):
    return yaml.safe_load((BAGS / spec.layout_file).read_text())['sections']


def _faults(name, kind=None, topic=None):
    doc = yaml.safe_load((BAGS / 'tracks' / f'{name}_faults.yaml').read_text())
    return [f for f in doc['faults'] if (kind is None or f['kind'] == kind)
            and (topic is None or f['topic'] == topic)]


def _arrays(msgs):
    """(stamp s, speed, chainage) arrays of the messages in the track frame."""
    good = [m for m in msgs if m.frame == 'track']
    return (np.array([m.stamp for m in good]) / NS, np.array([m.speed for m in good]),
            np.array([m.chainage for m in good]))


@pytest.fixture(scope='module')
def generated(tmp_path_factory):
    """(out dir, {name: RunRecord}) of a fresh make_bags run in this process."""
    out = tmp_path_factory.mktemp('gen') / 'bags'
    return out, make_bags(out)


# -- files, counts, types, frames, stamps -----------------------------------------------------

@pytest.mark.parametrize('name', NAMES)
def test_bag_directory_is_small_rosbag2_mcap(name):
    bag = BAGS / name
    assert sorted(p.name for p in bag.iterdir()) == sorted([f'{name}_0.mcap', 'metadata.yaml'])
    assert sum(p.stat().st_size for p in bag.iterdir()) < MB5
    meta = _metadata(name)
    assert (meta['version'], meta['storage_identifier'], meta['ros_distro']) == (9, 'mcap',
                                                                                'jazzy')
    assert meta['relative_file_paths'] == [f'{name}_0.mcap']


@pytest.mark.parametrize('name', NAMES)
def test_counts_types_and_qos_agree(name, generated):
    msgs, types = bundled(name)
    spec, record = SPECS[name], generated[1][name]
    assert list(types) == list(spec.topics)
    assert types == {t: TYPES[t] for t in spec.topics}
    meta = _metadata(name)
    stated = {e['topic_metadata']['name']: e['message_count']
              for e in meta['topics_with_message_count']}
    read = {t: len(m) for t, m in msgs.items()}
    assert read == stated == record.counts
    assert meta['message_count'] == sum(read.values())
    assert all(n > 500 for n in read.values())
    for entry in meta['topics_with_message_count']:
        (qos,) = entry['topic_metadata']['offered_qos_profiles']
        # as rosbag2 records a default reliable publisher (the graph's view, no history)
        assert (qos['history'], qos['depth'], qos['reliability']) == ('unknown', 0,
                                                                      'reliable')
        assert qos['deadline'] == {'sec': 9223372036, 'nsec': 854775807}
        assert entry['topic_metadata']['type'] == TYPES[entry['topic_metadata']['name']]


@pytest.mark.parametrize('name', NAMES)
def test_frames_and_unused_fields(name):
    msgs, _ = bundled(name)
    wrong = {(f.topic, f.stamp_ns, f.note) for f in _generated_faults(name, 'wrong_frame')}
    found = {(t, m.stamp, m.frame) for t, ms in msgs.items() for m in ms if m.frame != 'track'}
    assert found == wrong
    assert (len(wrong) == 2) == (name == 'faulty_run')
    for topic, ms in msgs.items():
        assert all(not any(m.others) for m in ms), topic
        if topic == '/odom':
            assert {m.child for m in ms} == {'base_link'}


def _generated_faults(name, kind):
    """The faults of run ``name`` of ``kind`` as the generator reports them."""
    return [f for f in simulate(SPECS[name]).faults if f.kind == kind]


@pytest.mark.parametrize('name', NAMES)
def test_stamps_increase_rates_latency_publish_time(name):
    msgs, _ = bundled(name)
    spec = SPECS[name]
    late = {(f.topic, f.stamp_ns): f.value for f in _generated_faults(name, 'out_of_order')}
    with open(BAGS / name / f'{name}_0.mcap', 'rb') as f:
        publish = [(c.topic, m.publish_time, m.log_time)
                   for _, c, m in make_reader(f).iter_messages(log_time_order=False)]
    logs = [lg for _, _, lg in publish]
    assert logs == sorted(logs)                       # written in receive order
    for topic, ms in msgs.items():
        stamps = np.array([m.stamp for m in ms])
        top = np.maximum.accumulate(stamps)
        older = {(topic, int(s)) for s in stamps[1:][stamps[1:] < top[:-1]]}
        assert older == {k for k in late if k[0] == topic}
        assert {(t, p) for t, p, _ in publish if t == topic} == {(topic, m.stamp) for m in ms}
        for m in ms:
            delay = (m.log - m.stamp) / NS
            if (topic, m.stamp) in late:
                assert delay == pytest.approx(late[topic, m.stamp], abs=1e-9)
                assert delay > 0.05
            else:
                assert 0.0005 <= delay <= 0.003
        rate = spec.position.rate_hz if topic != '/speed' else spec.speed.rate_hz
        period = np.median(np.diff(np.sort(stamps))) / NS
        assert period == pytest.approx(1 / rate, rel=0.01)
        assert stamps[0] >= start_time_ns(spec.start_utc)
    if not spec.odometry:                             # two sensors, two clocks
        speed = {m.stamp for m in msgs['/speed']}
        assert not speed & {m.stamp for m in msgs['/position']}
    assert SPECS[name].start_utc.startswith('2026-03-02T')


@pytest.mark.parametrize('name', NAMES)
def test_cdr_is_what_rclpy_reads_and_writes(name):
    from rclpy.serialization import deserialize_message, serialize_message
    from fst_ros.bag import BagReader
    from fst_ros.ros.messages import message_class
    msgs, _ = bundled(name)
    reader = BagReader(BAGS / name)
    seen = {}
    for message in reader.messages():
        k = seen.setdefault(message.topic, 0)
        seen[message.topic] += 1
        if k % 97:
            continue
        m = deserialize_message(message.data, message_class(message.type_name))
        stamp = m.header.stamp.sec * NS + m.header.stamp.nanosec
        ref = msgs[message.topic][k]
        got = Msg(message.log_time_ns, stamp, m.header.frame_id, *_decode(message.topic, m))
        assert got[:3] == ref[:3]
        assert np.allclose(got[3:5], ref[3:5], equal_nan=True, rtol=0, atol=0)
        again = serialize_message(m)
        assert len(again) == len(message.data)
        # only alignment padding may differ: ours is zero, rclpy's is whatever memory held
        diff = [i for i, (a, b) in enumerate(zip(message.data, again)) if a != b]
        assert all(message.data[i] == 0 for i in diff) and len(diff) <= 7


# -- physics ----------------------------------------------------------------------------------

@pytest.mark.noble_smoke
def test_underground_run_physics():
    spec = SPECS['underground_run']
    msgs, _ = bundled('underground_run')
    ts, v, _ = _arrays(msgs['/speed'])
    tp, _, x = _arrays(msgs['/position'])
    t0 = start_time_ns(spec.start_utc) / NS
    ts, tp = ts - t0, tp - t0
    assert 60 <= v.max() * 3.6 <= 80
    assert np.all(v >= 0)
    distance = x[-20:].mean() - x[:20].mean()
    assert distance == pytest.approx(1500, abs=3)
    assert trapezoid(v, ts) == pytest.approx(distance, rel=0.005)
    end = ts[-1]
    for still in (ts <= 15.0, ts >= end - 15.0):
        assert still.sum() >= 15 * 20 - 3
        assert np.all(v[still] == 0.0) and not np.any(np.signbit(v[still]))
    for still in (tp <= 15.0, tp >= end - 15.0):
        assert np.ptp(x[still]) < 0.5
    moving = np.flatnonzero(v > 0)
    assert ts[moving[0]] > 19.0 and end - ts[moving[-1]] > 19.0
    # the true profile: jerk-limited, within metro limits, x the integral of v
    prof = spec.profile
    assert prof.max_accel_mps2 <= 1.3 and prof.max_jerk_mps3 <= 1.0
    truth = prof.sample(0.005)
    assert np.abs(truth.a_mps2).max() <= 1.3 + 1e-9
    assert np.abs(np.diff(truth.a_mps2) / 0.005).max() <= 1.0 + 1e-6
    assert np.abs(np.gradient(truth.v_mps, truth.t_s) - truth.a_mps2).max() < 0.01
    integral = np.concatenate([[0], np.cumsum(np.diff(truth.t_s) * (truth.v_mps[1:]
                                                                     + truth.v_mps[:-1]) / 2)])
    assert np.abs(truth.x_m - truth.x_m[0] - integral).max() < 1e-3
    assert truth.x_m[0] == 120.0 and truth.x_m[-1] == pytest.approx(1620.0, abs=1e-6)
    # the measurements follow the truth within noise + scale error + quantisation
    _, vt, _, _ = prof.state(ts)
    xt, _, _, _ = prof.state(tp)
    assert np.abs(v - vt).max() < 4 * 0.03 + 0.0015 * 20 + 0.006
    assert np.abs(v - vt).std() == pytest.approx(0.03, rel=0.2)
    assert np.abs(x - xt).max() < 4 * 0.05 + 0.0015 * 500 + 0.006
    # over the floating slab of its layout, and not only there
    (sec,) = _layout(spec)
    assert set(sec) == {'name', 'start_m', 'end_m', 'joint_m'}
    assert 600 <= sec['end_m'] - sec['start_m'] <= 800
    assert sec['start_m'] <= sec['joint_m'] < sec['end_m']
    assert ((sec['end_m'] - sec['start_m']) / 6.0).is_integer()
    on = (x >= sec['start_m']) & (x < sec['end_m'])
    assert on.sum() > 500 and (~on).sum() > 500
    assert x.min() < sec['start_m'] and x.max() > sec['end_m']


@pytest.mark.parametrize('name', NAMES)
def test_layout_files_read_back_as_the_runs_sections(name):
    from fst_ros.track.layout import TrackLayout
    spec = SPECS[name]
    assert TrackLayout.from_yaml(BAGS / spec.layout_file).sections == spec.sections


def test_high_speed_run_reaches_300_kmh_over_2_km_of_floating_slab():
    spec = SPECS['high_speed_run']
    msgs, _ = bundled('high_speed_run')
    ts, v, _ = _arrays(msgs['/speed'])
    tp, _, x = _arrays(msgs['/position'])
    kmh = v * 3.6
    assert kmh.max() == pytest.approx(300, abs=1.5)
    assert np.allclose(kmh * 10, np.round(kmh * 10), atol=1e-6)   # 0.1 km/h encoder ticks
    (sec,) = _layout(spec)
    assert sec['end_m'] - sec['start_m'] >= 2000
    x_at_v = np.interp(ts, tp, x)
    on = (x_at_v >= sec['start_m']) & (x_at_v < sec['end_m'])
    assert np.median(kmh[on]) == pytest.approx(300, abs=0.2)
    _, v_true, _, _ = spec.profile.state(ts[on] - start_time_ns(spec.start_utc) / NS)
    assert np.all(v_true * 3.6 == pytest.approx(300, abs=1e-9))
    assert spec.profile.max_accel_mps2 <= 0.5 and spec.profile.max_jerk_mps3 <= 1.0
    assert kmh[on].min() >= 299
    covered = x_at_v[on]
    assert covered.max() - covered.min() >= 2000
    assert x.max() - x.min() == pytest.approx(4800, abs=2 * 300 / 3.6 / 50 + 0.5)
    assert np.median(np.diff(tp)) == pytest.approx(0.02, rel=0.01)
    assert kmh.min() >= 289


def test_faulty_run_has_each_documented_fault_at_its_time(generated):
    name = 'faulty_run'
    spec, record = SPECS[name], generated[1][name]
    msgs, _ = bundled(name)
    start = start_time_ns(spec.start_utc)
    documented = _faults(name)
    assert documented == [f.as_dict() for f in record.faults]
    assert len(documented) == len(spec.faults)
    for f, want in zip(sorted(documented, key=lambda f: f['t_s']),
                       sorted(spec.faults, key=lambda f: f.t_s)):
        assert f['kind'] == want.kind and 0 <= f['t_s'] - want.t_s < 0.11
        assert f['stamp_ns'] == start + round(f['t_s'] * NS)
    assert 60 <= spec.profile.duration_s <= 120
    speed, position = msgs['/speed'], msgs['/position']
    # NaN samples
    for topic, field in (('/speed', 'speed'), ('/position', 'chainage')):
        nan = {m.stamp for m in msgs[topic] if math.isnan(getattr(m, field))}
        assert nan == {f['stamp_ns'] for f in _faults(name, 'nan', topic)}
    assert len(_faults(name, 'nan', '/speed')) == 3 and len(_faults(name, 'nan', '/position')) == 2
    # the absurd speed
    (absurd,) = _faults(name, 'absurd_speed')
    fast = [(m.stamp, m.speed) for m in speed if m.speed > 30]
    assert fast == [(absurd['stamp_ns'], 900.0)]
    # wrong frames
    wrong = {(t, m.stamp, m.frame) for t, ms in msgs.items() for m in ms if m.frame != 'track'}
    assert wrong == {(f['topic'], f['stamp_ns'], 'map') for f in _faults(name, 'wrong_frame')}
    # the position jump: the one sample whose step disagrees with the speed by > 5 m
    (jump,) = _faults(name, 'position_jump')
    ts, v, _ = _arrays([m for m in speed if math.isfinite(m.speed) and m.speed < 100])
    good = [m for m in position if m.frame == 'track' and math.isfinite(m.chainage)]
    good.sort(key=lambda m: m.stamp)
    tp = np.array([m.stamp for m in good]) / NS
    x = np.array([m.chainage for m in good])
    residual = np.diff(x) - np.interp(tp[1:], ts, v) * np.diff(tp)
    big = np.flatnonzero(np.abs(residual) > 5)
    assert [good[i + 1].stamp for i in big] == [jump['stamp_ns']]
    assert residual[big[0]] == pytest.approx(jump['value'], abs=1.0) and jump['value'] == 25
    # the gap on every topic
    (gap,) = _faults(name, 'gap')
    logs = np.sort([m.log for ms in msgs.values() for m in ms])
    gaps = np.diff(logs) / NS
    (where,) = np.flatnonzero(gaps > 0.5)
    assert gap['value'] == 2.0 and 2.0 - 0.003 <= gaps[where] <= 2.0 + 0.11
    assert 0 <= gap['stamp_ns'] - logs[where] < 0.11 * NS
    # out-of-order stamps: as documented, two on /speed and one on /position
    late = _faults(name, 'out_of_order')
    for topic, ms in msgs.items():
        older = [b.stamp for a, b in zip(ms, ms[1:]) if b.stamp < a.stamp]
        assert older == [f['stamp_ns'] for f in late if f['topic'] == topic]
    assert len(late) == 3
    # floating slab over most of the run
    (sec,) = _layout(spec)
    assert sec['end_m'] - sec['start_m'] >= 0.8 * spec.profile.distance_m


# -- determinism, CLI, README -----------------------------------------------------------------

def _tree(root):
    """{relative path: bytes} of every file under ``root``."""
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob('*'))
            if p.is_file()}


def test_bags_are_reproducible_byte_for_byte(generated, tmp_path):
    first, _ = generated
    second = tmp_path / 'again'
    env = dict(os.environ, PYTHONHASHSEED='12345')
    proc = subprocess.run([sys.executable, '-m', 'fst_ros.cli.make_bags', '--out', str(second),
                           '--no-progress'], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    a, b = _tree(first), _tree(second)
    assert sorted(a) == sorted(b) and all(a[k] == b[k] for k in a)
    bundled_files = {k: v for k, v in _tree(BAGS).items() if k != 'README.md'}
    assert sorted(bundled_files) == sorted(a)
    assert [k for k in a if a[k] != bundled_files[k]] == []
    assert sum(k.endswith('.mcap') for k in a) == len(NAMES)


def test_cli_only_and_help(tmp_path, capsys):
    assert main(['--out', str(tmp_path), '--only', 'faulty_run', '--no-progress']) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ['faulty_run', 'tracks']
    assert sorted(p.name for p in (tmp_path / 'tracks').iterdir()) == [
        'faulty_run.yaml', 'faulty_run_faults.yaml']
    assert 'faulty_run' in capsys.readouterr().out
    # rewriting replaces the bag; a foreign directory is refused
    assert main(['--out', str(tmp_path), '--only', 'faulty_run', '--no-progress']) == 0
    (tmp_path / 'high_speed_run').mkdir()
    (tmp_path / 'high_speed_run' / 'notes.txt').write_text('mine')
    with pytest.raises(BagError, match='not a bag directory'):
        main(['--out', str(tmp_path), '--only', 'high_speed_run', '--no-progress'])
    with pytest.raises(SystemExit) as exc:
        main(['--help'])
    assert exc.value.code == 0 and '--only' in capsys.readouterr().out


def test_readme_has_one_line_per_bag(generated):
    text = (BAGS / 'README.md').read_text()
    assert text.startswith('# Bundled bags\n')
    for name, record in generated[1].items():
        items = [item for item in text.split('\n- ') if item.startswith(f'`{name}/`')]
        assert len(items) == 1, name
        assert f'{sum(record.counts.values())} messages' in items[0]


# -- the model's pieces -----------------------------------------------------------------------

def test_profile_builder_stops_exactly_and_runs_both_ways():
    for direction in (1, -1):
        prof = (ProfileBuilder(1000.0, direction=direction).hold(5.0)
                .change_speed(15.0, 1.2, 0.9).stop_at(1000.0 + direction * 800.0, 1.0, 0.7)
                .hold(3.0).build())
        tr = prof.sample(0.01)
        assert tr.x_m[-1] == pytest.approx(1000.0 + direction * 800.0, abs=1e-6)
        assert np.all(direction * tr.v_mps >= 0) and np.all(direction * np.diff(tr.x_m) >= 0)
        assert prof.max_speed_mps == pytest.approx(15.0)
        assert np.abs(tr.a_mps2).max() == pytest.approx(1.2, abs=1e-9)
        assert np.abs(tr.j_mps3).max() == pytest.approx(0.9)
        assert tr.v_mps[-1] == 0.0 and tr.a_mps2[-1] == 0.0
    # a small change never reaches the acceleration limit (triangle)
    segs = speed_change(10.0, 10.5, 1.0, 0.8)
    assert len(segs) == 2 and sum(j * d for d, j in segs) == pytest.approx(0.0)
    with pytest.raises(ValueError):
        ProfileBuilder(0.0).change_speed(20.0, 1.0, 0.8).stop_at(100.0, 1.0, 0.8)


def test_tachometer_reads_zero_at_standstill_and_quantises():
    import random
    prof = ProfileBuilder(0.0).hold(10.0).change_speed(5.0, 1.0, 1.0).cruise_to(200).build()
    t = np.arange(0, int(prof.duration_s * NS), NS // 20)
    v = measure_speed(prof, t, SpeedSensor(), random.Random(1))
    still = t < 10 * NS
    assert np.all(v[still] == 0.0) and not np.any(np.signbit(v[still]))
    assert np.allclose(v * 100, np.round(v * 100), atol=1e-9)
    assert np.abs(v[-20:] - 5.0 * (1 - 0.0015)).max() <= 4 * 0.03 + 0.005


def test_unwritable_output_is_a_one_line_error(tmp_path, capsys):
    blocker = tmp_path / 'file'
    blocker.write_text('x')
    assert main(['--out', str(blocker / 'bags'), '--no-progress']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('fst-make-bags: ') and 'cannot write' in err[0]
