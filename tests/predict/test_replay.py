"""fst-replay: every bundled bag, faults, determinism, truncated/missing input, the live node."""
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from rosbags.highlevel import AnyReader

from fst_ros.bag import BagError, BagReader
from fst_ros.cli.replay import main
from fst_ros.predict.parameters import resolve_parameters
from fst_ros.predict.replay import replay
from fst_ros.ros.messages import decode

BAGS = Path(__file__).resolve().parents[2] / 'bags'
CASES = {'underground_run': {}, 'underground_run_odom': {'input_mode': 'odometry'},
         'faulty_run': {}, 'high_speed_run': {'table_max_speed_kmh': 320.0}}


def _params(name, table_file, **extra):
    layout = BAGS / 'tracks' / f'{name.replace("_odom", "")}.yaml'
    return resolve_parameters(dict(CASES[name], layout_file=str(layout),
                                   **({'table_file': str(table_file)} if table_file else {}),
                                   **extra))


def _valid_inputs(bag):
    """Independent count (rosbags) of the position samples the node must answer."""
    good_speed_seen, n = False, 0
    with AnyReader([bag]) as reader:
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            frame_ok = msg.header.frame_id in ('', 'track')
            if conn.topic == '/odom':
                v, x = msg.twist.twist.linear.x, msg.pose.pose.position.x
                if frame_ok and math.isfinite(v) and abs(v) <= 200 and math.isfinite(x):
                    n += 1
            elif conn.topic == '/speed':
                v = msg.twist.linear.x
                good_speed_seen |= frame_ok and math.isfinite(v) and abs(v) <= 200
            elif conn.topic == '/position':
                n += frame_ok and math.isfinite(msg.point.x) and good_speed_seen
    return n


@pytest.mark.parametrize('name', list(CASES))
def test_every_bundled_bag_replays_and_nothing_is_lost(name, tmp_path, small_table_file):
    table = None if name == 'high_speed_run' else small_table_file
    out = tmp_path / 'out'
    res = replay(BAGS / name, out, _params(name, table), log=lambda m: None)
    assert len(res.force) == _valid_inputs(BAGS / name)
    f, y = np.array(res.force), np.array(res.rail)
    on = np.isfinite(y)
    assert on.any() and (~on).any()                  # part of each run is floating slab
    assert np.all(f[~on] == res.weight)              # elsewhere: the static wheel load
    assert np.all(y[on] > 0) and np.all((0.6 * res.weight < f) & (f < 1.4 * res.weight))
    with AnyReader([out]) as reader:
        counts = {c.topic: (c.msgtype, c.msgcount) for c in reader.connections}
    assert counts['/contact_force'] == ('geometry_msgs/msg/WrenchStamped', len(res.force))
    assert counts['/rail_displacement'] == ('geometry_msgs/msg/PointStamped', len(res.force))
    assert counts['/diagnostics'][1] >= int(res.bag_seconds)
    for topic, n in res.inputs.items():
        assert counts[topic][1] == n                  # inputs copied as recorded


def test_faulty_bag_gives_diagnostics_not_a_crash(tmp_path, small_table_file):
    faults = yaml.safe_load((BAGS / 'tracks' / 'faulty_run_faults.yaml').read_text())['faults']

    def count(kind, topic):
        return sum(1 for f in faults if f['kind'] == kind and f['topic'] == topic)

    res = replay(BAGS / 'faulty_run', tmp_path / 'out', _params('faulty_run', small_table_file),
                 log=lambda m: None)
    sp, po = res.monitors['speed'], res.monitors['position']
    assert sp['invalid'] == count('nan', '/speed') + count('absurd_speed', '/speed')
    assert po['invalid'] == count('nan', '/position')
    assert sp['wrong_frame'] == count('wrong_frame', '/speed')
    assert po['wrong_frame'] == count('wrong_frame', '/position')
    assert sp['out_of_order'] == count('out_of_order', '/speed')
    assert po['out_of_order'] == count('out_of_order', '/position')
    assert res.totals['absurd'] == count('absurd_speed', '/speed')
    assert res.totals['jumps'] >= count('position_jump', '/position')
    # the diagnostics in the output bag say so
    reader = BagReader(tmp_path / 'out')
    levels = set()
    for msg in decode(reader.messages(['/diagnostics'])):
        levels |= {(st.name, st.level) for st in msg.msg.status}
    assert ('/fst_predictor: inputs', b'\x01') in levels
    assert ('/fst_predictor: inputs', b'\x02') in levels        # stale gap: ERROR, not STALE
    assert ('/fst_predictor: prediction', b'\x02') in levels     # the absurd speed


def _rclpy_type_hashes(domain_id, types):
    """{type: str(topic_type_hash)} as rclpy's graph reports a publisher of each type."""
    import rclpy
    from rclpy.context import Context

    from fst_ros.ros.messages import message_class
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    try:
        node = rclpy.create_node('type_hash_probe', context=ctx)
        out = {}
        for k, typ in enumerate(types):
            node.create_publisher(message_class(typ), f'/probe_{k}', 10)
            out[typ] = str(node.get_publishers_info_by_topic(f'/probe_{k}')[0].topic_type_hash)
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
    return out


@pytest.mark.parametrize('name', ['underground_run', 'underground_run_odom'])
def test_output_bag_keeps_the_recorded_type_hashes_and_hashes_the_outputs(
        name, tmp_path, small_table_file, ros_domain_id):
    from fst_ros.bag import type_description_hash
    out = tmp_path / 'out'
    replay(BAGS / name, out, _params(name, small_table_file), log=lambda m: None)
    src, dst = BagReader(BAGS / name), BagReader(out)
    types = {t.name: t.type for t in dst.topics()}
    rclpy_hashes = _rclpy_type_hashes(ros_domain_id, sorted(set(types.values())))
    for topic, typ in types.items():
        expected = type_description_hash(typ)
        assert expected.startswith('RIHS01_') and rclpy_hashes[typ] == expected, typ
        assert dst.type_hashes()[topic] == expected, topic
    src_topics = {t.name: t for t in src.topics()}
    for t in dst.topics():
        if t.name in src_topics:                     # an input, copied as recorded
            assert dst.type_hashes()[t.name] == src.type_hashes()[t.name]
            assert t.offered_qos_profiles == src_topics[t.name].offered_qos_profiles
    stated = {t['topic_metadata']['name']: t['topic_metadata']['type_description_hash']
              for t in yaml.safe_load((out / 'metadata.yaml').read_text())
              ['rosbag2_bagfile_information']['topics_with_message_count']}
    assert stated == dst.type_hashes()


def test_replay_is_deterministic_to_the_byte(tmp_path, small_table_file):
    params = _params('faulty_run', small_table_file)
    for k in (1, 2):
        replay(BAGS / 'faulty_run', tmp_path / str(k) / 'out', params, log=lambda m: None)
    a, b = (tmp_path / str(k) / 'out' / 'out_0.mcap' for k in (1, 2))
    assert a.read_bytes() == b.read_bytes()


def test_writer_in_a_child_process_gives_the_same_bytes(tmp_path, small_table_file,
                                                        monkeypatch):
    """On >1 CPU the output bag is written by a BackgroundBagWriter: same file as in-process."""
    from fst_ros import bag
    from fst_ros.predict import replay as replay_module
    params = _params('underground_run', small_table_file)
    replay(BAGS / 'underground_run', tmp_path / 'a' / 'out', params, log=lambda m: None)
    monkeypatch.setattr(replay_module, 'bag_writer', lambda d, **kw: bag.BagWriter(d, **kw))
    replay(BAGS / 'underground_run', tmp_path / 'b' / 'out', params, log=lambda m: None)
    for name in ('out_0.mcap', 'metadata.yaml'):
        assert (tmp_path / 'a' / 'out' / name).read_bytes() == \
            (tmp_path / 'b' / 'out' / name).read_bytes()


def test_ctrl_c_leaves_a_finished_bag_and_one_line(tmp_path, small_table_file, monkeypatch,
                                                   capsys):
    from fst_ros.predict import engine
    real, calls = engine.PredictorEngine.feed, []

    def feed(self, *args):
        calls.append(1)
        if len(calls) == 1500:
            raise KeyboardInterrupt
        return real(self, *args)

    monkeypatch.setattr(engine.PredictorEngine, 'feed', feed)
    out = tmp_path / 'out'
    assert main([str(BAGS / 'underground_run'), '--out', str(out), '--table',
                 str(small_table_file), '--layout', str(BAGS / 'tracks/underground_run.yaml'),
                 '--no-progress']) == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'interrupted' in err[0]
    reader = BagReader(out)
    assert reader.recovered.complete and not reader.warnings
    counts = {t.name: t.message_count for t in reader.topics()}
    assert counts['/speed'] + counts['/position'] == 1500     # every input fed before Ctrl-C
    assert 0 < counts['/contact_force'] < 1500


def test_a_foreign_bad_type_hash_is_reported_not_fatal(tmp_path, small_table_file,
                                                      monkeypatch):
    real = BagReader.type_hashes
    monkeypatch.setattr(BagReader, 'type_hashes',
                        lambda self: dict(real(self), **{'/speed': 'md5:1234'}))
    result = replay(BAGS / 'underground_run', tmp_path / 'out',
                    _params('underground_run', small_table_file), log=lambda m: None)
    assert any("/speed: recorded type hash 'md5:1234'" in w for w in result.warnings)
    monkeypatch.undo()
    assert BagReader(tmp_path / 'out').type_hashes()['/speed'] == ''
    assert result.force


def test_truncated_bag_replays_what_it_holds(tmp_path, small_table_file):
    """A bag that ends mid-write (killed recorder): the complete chunks are replayed."""
    from fst_ros.bag import BagWriter
    src = tmp_path / 'cut'
    reader = BagReader(BAGS / 'underground_run')
    with BagWriter(src, chunk_size=32_768, flush_period_s=None) as w:
        for t in reader.topics():
            w.add_topic(t.name, t.type, t.offered_qos_profiles)
        for m in reader.messages():
            w.write(m.topic, m.data, m.log_time_ns, m.publish_time_ns)
    mcap = src / 'cut_0.mcap'
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) * 2 // 3])
    res = replay(src, tmp_path / 'out', _params('underground_run', small_table_file),
                 log=lambda m: None)
    assert res.warnings and 1000 < len(res.force) < 3403
    full = replay(BAGS / 'underground_run', tmp_path / 'full',
                  _params('underground_run', small_table_file), log=lambda m: None)
    assert res.force == full.force[:len(res.force)]      # same predictions up to the cut


def test_missing_topic_is_a_clear_error(tmp_path, small_table_file, capsys):
    with pytest.raises(BagError, match='no /odom topic'):
        replay(BAGS / 'faulty_run', tmp_path / 'o', _params('underground_run_odom',
                                                            small_table_file),
               log=lambda m: None)
    rc = main([str(BAGS / 'faulty_run'), '--out', str(tmp_path / 'o2'), '--table',
               str(small_table_file), '-p', 'input_mode:=odometry', '--no-progress'])
    assert rc == 2 and 'no /odom topic' in capsys.readouterr().err


def test_cli_writes_bag_summary_and_plot(tmp_path, small_table_file):
    out = tmp_path / 'demo'
    rc = main([str(BAGS / 'underground_run'), '--out', str(out), '--table', str(small_table_file),
               '--layout', str(BAGS / 'tracks' / 'underground_run.yaml'), '--no-progress'])
    assert rc == 0
    summary = json.loads((out / 'summary.json').read_text())
    sec = summary['sections']['fst_underground']
    assert 0.98 < sec['dmf_min'] < 1.0 < sec['dmf_max'] < 1.02
    assert summary['replay']['messages_per_second'] > 0
    assert (out / 'prediction.png').stat().st_size > 20_000
    assert 'fst_underground' in (out / 'summary.txt').read_text()


def _env(domain_id):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id))
    env.pop('_ROS_WHEELS_BOOTSTRAP_COMPLETE', None)
    return env


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.parametrize('name, rate, until', [('underground_run_odom', 20.0, None),
                                               ('faulty_run', 4.0, 24.0)])
def test_live_node_fed_the_bag_matches_the_replay(name, rate, until, tmp_path,
                                                  small_table_file, ros_domain_id):
    params = _params(name, small_table_file)
    exe = Path(sys.executable).with_name('predictor')
    rec = tmp_path / 'live'
    args = [str(exe), '--ros-args', '-p', 'use_sim_time:=true', '-p', f'record_bag:={rec}',
            '-p', f'table_file:={small_table_file}', '-p', f'layout_file:={params["layout_file"]}',
            '-p', f'input_mode:={params["input_mode"]}', '-p', 'input_reliability:=reliable']
    node = subprocess.Popen(args, env=_env(ros_domain_id), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        player = subprocess.run([sys.executable, '-m', 'fst_ros.cli.replay', str(BAGS / name),
                                 '--rate', str(rate), '--no-progress']
                                + (['--until-s', str(until)] if until else []),
                                env=_env(ros_domain_id), capture_output=True, text=True,
                                timeout=300)
        assert player.returncode == 0, player.stderr
        time.sleep(1.0)
    finally:
        node.send_signal(signal.SIGINT)
        out, _ = node.communicate(timeout=30)
    assert node.returncode == 0, out
    live = [m.msg.wrench.force.z for m in decode(BagReader(rec).messages(['/contact_force']))]
    res = replay(BAGS / name, tmp_path / 'offline', params, log=lambda m: None)
    offline = [-f for f in res.force]
    assert len(live) > 100
    if until:
        offline = offline[:len(live)]
    assert live == offline                                  # bit for bit
    live_inv = [m.msg.wrench.force.z
                for m in decode(BagReader(rec).messages(['/invert/total_force']))]
    offline_inv = [-t for _, t, _, _ in res.invert][:len(live_inv)]
    assert live_inv == offline_inv and (len(live_inv) > 100 or until)   # the invert too


def _stamp_fault_bag(path, runs):
    """A bag of (speed, position) pairs at 50 Hz; runs = [(first stamp ns, speed m/s, n,
    {k: stamp override})], log times increasing throughout (the receive clock goes on)."""
    from geometry_msgs.msg import TwistStamped
    from rclpy.serialization import serialize_message

    from fst_ros.msgs import cdr
    from fst_ros.bag import BagWriter
    from fst_ros.msgs.topics import POSITION_TYPE, SPEED_TYPE
    log = 1_700_000_000 * 10 ** 9
    with BagWriter(path, flush_period_s=None) as w:
        w.add_topic('/speed', SPEED_TYPE)
        w.add_topic('/position', POSITION_TYPE)
        for t0, v, n, overrides in runs:
            for k in range(n):
                stamp = overrides.get(k, t0 + k * 20_000_000)
                msg = TwistStamped()
                msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 10 ** 9)
                msg.header.frame_id = 'track'
                msg.twist.linear.x = v
                log += 20_000_000
                w.write('/speed', serialize_message(msg), log)
                w.write('/position', cdr.point_stamped(t0 + k * 20_000_000, 'track',
                                                       (1000.0 + v * k * 0.02, 0.0, 0.0)),
                        log + 1000)


def test_replay_survives_a_far_future_stamp_and_a_simulation_reset(tmp_path, small_table_file):
    """End to end through a bag: one speed stamped an hour ahead, then the simulation restarts
    over the same stamps at another speed. Before, the speed froze at its old value for the
    rest of the run in both cases."""
    t0 = 1_700_000_000 * 10 ** 9
    bag = tmp_path / 'faults'
    _stamp_fault_bag(bag, [(t0, 10.0, 100, {50: t0 + 3600 * 10 ** 9}),
                           (t0 + 40 * 20_000_000, 12.0, 100, {}),   # re-stamped backwards
                           ])
    res = replay(bag, tmp_path / 'out', _params('underground_run', small_table_file),
                 log=lambda m: None)
    speed = np.array(res.speed)
    assert len(speed) == 200                              # every position answered
    assert np.all(speed[:100] == 10.0)
    n = 5                                                  # agreeing bad stamps to re-anchor
    assert np.all(speed[100 + n:] == 12.0)                 # the new run's speeds
    sp = res.monitors['speed']
    assert sp['bad_stamp'] == 1 + (n - 1) and sp['reanchored'] == 1
    assert sp['out_of_order'] == 0


def test_real_time_player_refuses_a_missing_bag(capsys):
    assert main(['/nonexistent/bag', '--rate', '2', '--no-progress']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'no such bag' in err[0]


def test_replay_with_a_train_writes_every_wheelset(tmp_path, small_train_table_file):
    """fst-replay -p train_file:=...: the output bag holds each wheelset's topics (the node's
    bytes), summary.json/summary.txt give each wheelset's statistics, the plot shows them."""
    out = tmp_path / 'train'
    train_file = BAGS.parent / 'config' / 'train_reference.yaml'
    rc = main([str(BAGS / 'underground_run'), '--out', str(out), '--table',
               str(small_train_table_file), '--layout',
               str(BAGS / 'tracks' / 'underground_run.yaml'), '-p',
               f'train_file:={train_file}', '--no-progress'])
    assert rc == 0
    summary = json.loads((out / 'summary.json').read_text())
    n = summary['overall']['outputs']
    with AnyReader([out]) as reader:
        counts = {c.topic: (c.msgtype, c.msgcount) for c in reader.connections}
        last = {}
        for conn, _, raw in reader.messages([c for c in reader.connections
                                             if c.topic.startswith('/wheelset_')]):
            last[conn.topic] = reader.deserialize(raw, conn.msgtype)
    for j in range(1, 5):
        assert counts[f'/wheelset_{j}/contact_force'] == ('geometry_msgs/msg/WrenchStamped', n)
        assert counts[f'/wheelset_{j}/rail_displacement'] == (
            'geometry_msgs/msg/PointStamped', n)
    assert counts['/contact_force'][1] == n
    xs = [last[f'/wheelset_{j}/rail_displacement'].point.x for j in range(1, 5)]
    assert np.allclose(np.diff(xs), [-2.4, -10.2, -2.4])          # each at its own chainage
    ws = summary['wheelsets']
    assert list(ws) == ['wheelset_1', 'wheelset_2', 'wheelset_3', 'wheelset_4']
    for stats in ws.values():
        assert stats['static_load_N'] == pytest.approx(107910.0)
        assert 0.98 < stats['dmf_min'] < 1.0 < stats['dmf_max'] < 1.02
        assert stats['outputs_on_slab'] > 0 and stats['rail_displacement_max_mm'] > 0
    text = (out / 'summary.txt').read_text()
    assert all(f'wheelset_{j} (static 107.91 kN' in text for j in range(1, 5))
    assert (out / 'prediction.png').stat().st_size > 20_000


def test_summary_gives_each_wheelset_its_roughness_rms_and_section():
    """summarize: per wheelset the rms of the roughness part over its outputs on slab that
    include one, and the section(s) it came from; 'none' / 0 for a wheelset never on a rough
    stretch; the text names them (synthetic outputs of a 2-wheelset train)."""
    from fst_ros.predict.replay import ReplayResult, summarize, summary_text
    r = ReplayResult(weight=1e5, wheelset_names=('wheelset_1', 'wheelset_2'),
                     static_loads=[1e5, 1e5])
    for k, (part, name) in enumerate((([300.0, 0.0], 'R'), ([-400.0, 0.0], 'R'),
                                      ([0.0, 0.0], ''))):
        r.stamps.append(k)
        r.chainage.append(100.0 + k)
        r.speed.append(10.0)
        r.force.append(1e5 + part[0])
        r.rail.append(-1e-3)
        r.section.append('R')
        r.flags.append(0)
        r.roughness_section.append(name)
        r.roughness_force.append(np.array(part))
        r.wheelset_force.append(np.array([1e5 + part[0], 1e5]))
        r.wheelset_rail.append(np.array([1e-3, math.nan]))      # wheelset 2 off slab
        r.wheelset_chainage.append(np.array([100.0 + k, 90.0 + k]))
        r.wheelset_section.append(('R', ''))
    ws = summarize(r)['wheelsets']
    assert ws['wheelset_1']['roughness_rms_N'] == pytest.approx(math.sqrt((300 ** 2 + 400 ** 2)
                                                                          / 2))
    assert ws['wheelset_1']['roughness_included'] == 'R'
    assert ws['wheelset_2']['roughness_rms_N'] == 0.0
    assert ws['wheelset_2']['roughness_included'] == 'none'
    text = summary_text(summarize(r))
    assert 'roughness 0.35 kN rms (R)' in text
    single = ReplayResult(weight=1e5, stamps=[0, 1], chainage=[100.0, 101.0],
                          speed=[10.0, 10.0], force=[1e5 + 200.0, 1e5], rail=[1e-3, 1e-3],
                          section=['R', 'R'], flags=[0, 0], roughness_section=['R', ''],
                          roughness_force=[200.0, 0.0])
    entry = summarize(single)['sections']['R']
    assert entry['roughness_rms_N'] == 200.0 and entry['roughness_included'] == 'R'


def test_replay_over_a_rough_section_summarizes_the_roughness_part(tmp_path, small_table_file,
                                                                  small_roughness_table_file):
    """fst-replay with a layout whose section names a roughness_file (section R 100-400 m of
    the bag's run, accelerating there; a 60 m FRA class 5 profile from 160 m, passed at about
    40-60 km/h, inside the small table's grid): the section's summary gives the rms of the
    roughness part included and the section it came from."""
    from dataclasses import replace

    from fst_ros.roughness.spectra import generate_profile, spectrum
    prof = generate_profile(spectrum('fra-5'), 60.0, 0.05, lambda_min=0.5, lambda_max=4.0,
                            seed=1)
    replace(prof, x0=160.0, components=None).to_csv(tmp_path / 'rail.csv')
    layout = tmp_path / 'layout.yaml'
    layout.write_text('sections:\n  - {name: R, start_m: 100, end_m: 400, joint_m: 100, '
                      'roughness_file: rail.csv}\n')
    out = tmp_path / 'rough'
    rc = main([str(BAGS / 'underground_run'), '--out', str(out), '--table',
               str(small_table_file), '--layout', str(layout), '-p',
               f'roughness.table_file:={small_roughness_table_file}', '--no-progress'])
    assert rc == 0
    sec = json.loads((out / 'summary.json').read_text())['sections']['R']
    print(f'replay: roughness rms {sec["roughness_rms_N"]:.0f} N')
    assert sec['roughness_included'] == 'R' and sec['roughness_rms_N'] > 100.0   # 1.71 kN
    assert 'roughness 1.' in (out / 'summary.txt').read_text()
