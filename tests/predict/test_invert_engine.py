"""The engine's loaded slabs on the invert (fst_ros.predict.invert) as the train moves through
layout sections, both directions; the replay's MCAP output with the invert topics, read by
the mcap reader and rosbags; the invert parameters' one-line errors."""
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from fst_ros.bag import read_metadata, type_description_hash
from fst_ros.paramset import ParameterError
from fst_ros.predict.engine import EngineConfig, PredictorEngine
from fst_ros.predict.invert import STATUS_NAME, load_invert
from fst_ros.predict.parameters import resolve_parameters
from fst_ros.predict.replay import replay
from fst_ros.track.layout import Section, TrackLayout
from fst_ros.vehicle.table import HarmonicTable
from fst_ros.vehicle.train_table import TrainTable

BAGS = Path(__file__).resolve().parents[2] / 'bags'
V = 40 / 3.6                       # a grid speed of the small tables (5 km/h steps)
T0 = 10 ** 18
PARAMS = {'invert.enabled': True, 'invert.table_file': '', 'invert.build': 'lazy'}


@pytest.fixture(autouse=True)
def fresh_cache(tmp_path, monkeypatch):
    """Each test computes its invert speeds into its own cache (what it asserts about lazy
    computation must not depend on what other tests put in the session's cache)."""
    monkeypatch.setenv('FST_ROS_CACHE', str(tmp_path / 'cache'))


def _run(engine, xs, speed):
    outs = []
    for k, x in enumerate(xs):
        stamp = T0 + k * 10 ** 8
        engine.on_speed(stamp, '', speed, stamp)
        outs.append(engine.on_position(stamp, '', float(x), stamp))
    return outs


def _engine(table, layout):
    inv = load_invert(PARAMS, table, log=lambda m: None)
    return PredictorEngine(table, EngineConfig(layout=layout), invert=inv), inv


def test_half_vehicle_through_a_section_both_ways(small_table_file):
    table = HarmonicTable.load(small_table_file)
    layout = TrackLayout((Section('A', 100.0, 160.0, 100.0),))
    engine, inv = _engine(table, layout)
    L = table.track.L
    xs = np.arange(80.0, 180.0, 1.3)
    fwd = _run(engine, xs, V)
    lo, hi = inv.table.support(V)
    seen = set()
    for x, out in zip(xs, fwd):
        if not 100.0 <= x < 160.0:                      # off floating slab: nothing
            assert out.invert is None
            continue
        load = out.invert
        j = np.arange(10)                               # the section's slabs A/0 .. A/9
        s = x - 100.0 - j * L
        want = j[(s >= lo) & (s <= hi)]
        assert load.names == tuple(f'A/{k}' for k in want) and load.sections == 'A'
        assert load.joints.tolist() == (100.0 + L * want).tolist()
        direct = inv.table.slab_forces(V, x - 100.0 - L * want)
        assert np.abs(load.forces - direct).max() < 1e-6 and load.total == load.forces.sum()
        seen |= set(load.names)
    assert seen == {f'A/{k}' for k in range(10)}
    # travel towards decreasing chainage is the mirror image (about the section's centre)
    back = _run(engine, 260.0 - xs, -V)
    for f, b in zip(fwd, back):
        assert (f.invert is None) == (b.invert is None)
        if f.invert is not None:
            mirrored = tuple(f'A/{9 - int(n[2:])}' for n in f.invert.names)
            assert tuple(reversed(b.invert.names)) == mirrored
            np.testing.assert_allclose(b.invert.forces[::-1], f.invert.forces, rtol=1e-9,
                                       atol=1e-6)
    _check_slots(inv, xs, fwd, L)
    _check_slots(inv, 260.0 - xs, back, L)
    name, level, message, values = inv.status()
    vals = dict(values)
    assert name == STATUS_NAME and level == 1 and 'computed on demand' in message
    assert 'roughness not included' in message and vals['parts'].endswith('not included')
    assert int(vals['outputs_total']) == sum(o.invert is not None for o in fwd + back)
    assert inv.status()[1] == 0                            # the next window: OK
    # mid-section the loaded slabs are all there: their sum is the exact total
    mid = _run(engine, [130.0], V)[0].invert
    vals = dict(inv.status()[3])
    assert float(vals['closure_N']) < 5e-6 * table.vehicle.weight
    assert float(vals['exact_total_force_N']) == pytest.approx(mid.total, abs=1.0)


def test_train_across_two_sections_and_off_slab(small_train_table_file):
    table = TrainTable.load(small_train_table_file)
    layout = TrackLayout((Section('A', 100.0, 160.0, 100.0), Section('B', 160.0, 220.0, 160.0)))
    engine, inv = _engine(table, layout)
    last = float(table.model.offsets[-1])                       # -15 m
    outs = _run(engine, [90.0, 150.0, 165.0, 230.0, 240.0], V)
    assert outs[0].invert is None                                # nothing on slab yet
    both = outs[2].invert                                        # wheelset 1 on B, 4 on A
    assert both.sections == 'A + B' and any(n.startswith('A/') for n in both.names)
    assert list(both.joints) == sorted(both.joints) and np.allclose(np.diff(both.joints), 6.0)
    leaving = outs[3]                                # wheelsets 1, 2 off slab, 3, 4 on B
    assert leaving.section == '' and leaving.invert.sections == 'B'
    assert all(n.startswith('B/') for n in leaving.invert.names)
    assert leaving.invert.names[-1] == 'B/9'                     # B's last slab
    vals = dict(inv.status()[3])
    assert vals['closure_N'] == 'n/a'                            # at a section's end
    assert outs[4].invert is None and 240.0 + last > 220.0       # every wheelset off slab
    _check_slots(inv, [90.0, 150.0, 165.0, 230.0, 240.0], outs, 6.0)


def _check_slots(inv, xs, outs, L):
    """The relative slots (invert/slab_forces_relative) of engine outputs: fixed names from
    ahead to behind, every loaded slab in the slot of its midpoint's distance ahead of the
    leading wheelset in slab lengths, the same total."""
    k_lo, k_hi = inv.slots
    assert k_lo < 0 < k_hi and inv.slot_names[k_hi] == 'slab_+0'
    assert inv.slot_names[0] == f'slab_+{k_hi}' and inv.slot_names[-1] == f'slab_{k_lo}'
    for x, out in zip(xs, outs):
        load = out.invert
        if load is None:
            continue
        assert load.slot_names == inv.slot_names
        ahead = 1.0 if out.speed >= 0 else -1.0
        lead = 0.0 if ahead > 0 else inv.lead
        k = np.rint(ahead * (load.joints + 0.5 * L - (x + lead)) / L).astype(int)
        assert np.array_equal(load.slot_joints[k_hi - k], load.joints)
        assert np.isfinite(load.slot_joints).sum() == len(load.names)
        assert load.slot_forces.sum() == pytest.approx(load.total, rel=1e-12, abs=1e-9)


def test_replay_writes_the_invert_topics_readable_by_mcap_and_rosbags(small_table_file,
                                                                      tmp_path):
    layout = BAGS / 'tracks' / 'underground_run.yaml'
    params = resolve_parameters({'layout_file': str(layout),
                                 'table_file': str(small_table_file)})
    out = tmp_path / 'out'
    res = replay(BAGS / 'underground_run', out, params, log=lambda m: None)
    n = len(res.invert)
    on_slab = sum(1 for y in res.rail if np.isfinite(y))
    assert n == on_slab > 500                    # every output on floating slab has slabs
    slabs, relative = '/invert/slab_forces', '/invert/slab_forces_relative'
    with AnyReader([out]) as reader:
        conns = {c.topic: c for c in reader.connections}
        assert conns[slabs].msgtype == conns[relative].msgtype == 'sensor_msgs/msg/JointState'
        assert conns['/invert/total_force'].msgtype == 'geometry_msgs/msg/WrenchStamped'
        assert conns[slabs].msgcount == conns['/invert/total_force'].msgcount == n
        assert conns[relative].msgcount == n
        got = [reader.deserialize(raw, c.msgtype)
               for c, _, raw in reader.messages([conns[slabs], conns['/invert/total_force'],
                                                 conns[relative]])]
    js, totals, rel = got[0::3], got[1::3], got[2::3]
    _check_relative(js, rel, res, L=6.0)
    for m, w, (x, total, biggest, count) in zip(js, totals, res.invert):
        assert len(m.name) == len(m.position) == len(m.effort) == count and not len(m.velocity)
        assert m.header == w.header and m.header.frame_id == 'track'
        assert -m.effort.sum() == pytest.approx(total, rel=1e-12)
        assert w.wrench.force.z == -total and -m.effort.min() == biggest
        assert all(name.startswith('fst_underground/') for name in m.name)
        assert np.allclose(np.diff(m.position), 6.0) and m.effort.min() < -0.4 * res.weight
    assert 0.9 * res.weight < max(t for _, t, _, _ in res.invert) < 1.1 * res.weight
    with open(next(out.glob('*.mcap')), 'rb') as f:
        mcap = make_reader(f, decoder_factories=[DecoderFactory()])
        decoded = [d for _, _, _, d in mcap.iter_decoded_messages(topics=[slabs])]
        channels = {c.topic: c for c in mcap.get_summary().channels.values()}
    assert len(decoded) == n and list(decoded[0].name) == list(js[0].name)
    assert channels[slabs].metadata['topic_type_hash'] == \
        type_description_hash('sensor_msgs/msg/JointState')
    stated = {t['topic_metadata']['name']: t for t in
              read_metadata(out)['topics_with_message_count']}
    assert stated[slabs]['message_count'] == n
    assert stated[slabs]['topic_metadata']['offered_qos_profiles'][0]['reliability'] == \
        'reliable'
    from fst_ros.predict.replay import summarize
    summary = summarize(res)['invert']
    assert summary['outputs'] == n and 'roughness not included' in summary['parts']


def _check_relative(js, rel, res, L):
    """invert/slab_forces_relative: the same names in every message (a tool can plot one
    slot over time), and the same slabs as invert/slab_forces (+x travel: from ahead to
    behind is decreasing chainage), each in the slot of its distance ahead of wheelset 1."""
    names = list(rel[0].name)
    ks = [int(n.removeprefix('slab_')) for n in names]
    assert names[0] == 'slab_+6' and ks == list(range(6, ks[-1] - 1, -1)) and ks[-1] < -8
    assert all(list(m.name) == names for m in rel)               # fixed, in every message
    moved = set()
    for m, r, (x, total, _, count) in zip(js, rel, res.invert):
        assert r.header == m.header and not len(r.velocity)
        assert len(r.position) == len(r.effort) == len(names)
        loaded = np.isfinite(r.position)
        assert loaded.sum() == count                             # one slab per slot
        assert np.array_equal(r.position[loaded], m.position[::-1])   # the same slabs
        assert np.array_equal(r.effort[loaded], m.effort[::-1])
        assert np.all(r.effort[~loaded] == 0.0)
        k = np.array(ks)[loaded]
        mid = r.position[loaded] + 0.5 * L
        assert np.all(np.abs(mid - (x + k * L)) <= 0.5 * L + 1e-9)
        moved.add(tuple(m.name))
    assert len(moved) > 20                 # while the slab names of slab_forces changed


def test_invert_disabled_and_bad_table_files(small_table_file, tmp_path):
    layout = str(BAGS / 'tracks' / 'faulty_run.yaml')
    base = {'layout_file': layout, 'table_file': str(small_table_file)}
    res = replay(BAGS / 'faulty_run', tmp_path / 'off', resolve_parameters(
        dict(base, **{'invert.enabled': False})), log=lambda m: None)
    assert not res.invert
    with AnyReader([tmp_path / 'off']) as reader:
        assert not any(c.topic.startswith('/invert/') for c in reader.connections)
    missing = tmp_path / 'nope.npz'
    with pytest.raises(ParameterError, match=r'^invert.table_file .*nope.npz: no such table'):
        replay(BAGS / 'faulty_run', tmp_path / 'a', resolve_parameters(
            dict(base, **{'invert.table_file': str(missing)})), log=lambda m: None)
    # an invert table of another harmonic table: refused after that table is loaded
    from fst_ros.invert.online import empty_table
    from fst_ros.vehicle.table import build_table
    other = build_table(HarmonicTable.load(small_table_file).track,
                        HarmonicTable.load(small_table_file).vehicle, np.array([0.0, 1.0]),
                        S=2, check_every=100, workers=1)
    wrong = empty_table(other).save(tmp_path / 'wrong.npz')
    with pytest.raises(ParameterError, match='built for harmonic table') as exc:
        replay(BAGS / 'faulty_run', tmp_path / 'b', resolve_parameters(
            dict(base, **{'invert.table_file': str(wrong)})), log=lambda m: None)
    assert '\n' not in str(exc.value)
