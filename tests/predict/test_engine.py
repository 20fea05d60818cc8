"""PredictorEngine logic without DDS: speed/position pairing, layout, counters."""
import math

import pytest

from fst_ros.paramset import ParameterError
from fst_ros.predict.engine import EngineConfig, PredictorEngine
from fst_ros.track.layout import TrackLayout
from fst_ros.vehicle.table import HarmonicTable

S = 10 ** 9


@pytest.fixture
def engine(small_table_file):
    return PredictorEngine(HarmonicTable.load(small_table_file), EngineConfig())


@pytest.mark.noble_smoke
def test_position_uses_the_speed_sampled_at_or_before_it(engine, small_table_file):
    ref = PredictorEngine(HarmonicTable.load(small_table_file), EngineConfig())
    ref.on_speed(1 * S, 'track', 10.0, 1 * S)
    expected = ref.on_position(1 * S, 'track', 3.0, 1 * S)
    # the speed sampled later arrives first: the position still pairs with its own speed
    engine.on_speed(1 * S, 'track', 10.0, 1 * S)
    engine.on_speed(2 * S, 'track', 20.0, 2 * S)
    out = engine.on_position(1 * S, 'track', 3.0, 2 * S)
    assert out.speed == 10.0 and out.force == expected.force


def test_layout_sections_and_off_slab_output(small_table_file, tmp_path):
    path = tmp_path / 'layout.yaml'
    path.write_text('sections:\n  - {name: A, start_m: 100, end_m: 200, joint_m: 103}\n')
    layout = TrackLayout.from_yaml(path)
    engine = PredictorEngine(HarmonicTable.load(small_table_file), EngineConfig(layout=layout))
    engine.on_speed(0, 'track', 10.0, 0)
    off = engine.on_position(0, 'track', 50.0, 0)
    on = engine.on_position(S, 'track', 150.0, S)
    assert off.force == engine.weight and math.isnan(off.rail_displacement)
    assert off.section == '' and on.section == 'A'
    assert on.phase == pytest.approx((150.0 - 103.0) % 6.0)
    assert engine.totals['off_slab'] == 1


def test_bad_layout_files_are_clear_errors(tmp_path):
    for text, msg in (('sections: 3\n', 'sections'),
                      ('sections:\n  - {start_m: 5, end_m: 1}\n', 'start_m < end_m'),
                      ('sections:\n  - {start_m: 0, end_m: 10}\n  - {start_m: 5, end_m: 20}\n',
                       'overlap')):
        path = tmp_path / 'l.yaml'
        path.write_text(text)
        with pytest.raises(ParameterError, match=msg):
            TrackLayout.from_yaml(path)


# ---------------------------------------------------------------------------------------------
# stamps: no single stamp can freeze an input (each of these froze it before)

DT = 20_000_000                 # 50 Hz
T0 = 1_700_000_000 * S


def _run(engine, n, *, t0=T0, recv0=None, v=10.0, latency=1_000_000, every=1):
    """Feed n paired samples (speed then position, 50 Hz from stamp t0, received from recv0)
    through feed(), the chainage continuous at speed v from T0; returns the outputs (each
    position's speed came first: every position is answered at once, one output each)."""
    recv0 = t0 if recv0 is None else recv0
    outs = []
    for k in range(0, n, every):
        stamp, recv = t0 + k * DT, recv0 + k * DT + latency
        assert engine.feed('speed', _twist(stamp, v), recv) == []
        out, = engine.feed('position', _point(stamp, v * (stamp - T0) / S), recv)
        outs.append(out)
    return outs


def _twist(stamp, v, frame='track'):
    from geometry_msgs.msg import TwistStamped
    from rclpy.serialization import serialize_message
    msg = TwistStamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, S)
    msg.header.frame_id = frame
    msg.twist.linear.x = float(v)
    return serialize_message(msg)


def _point(stamp, x, frame='track'):
    from fst_ros.msgs import cdr
    return cdr.point_stamped(stamp, frame, (x, 0.0, 0.0))


def _status(engine, now, name='inputs'):
    for st_name, level, message, values in engine.diagnostics(now):
        if st_name.endswith(name):
            return level, message, dict(values)
    raise KeyError(name)


def test_one_far_future_speed_stamp_does_not_freeze_the_speed(engine):
    _run(engine, 20, v=10.0)
    t = T0 + 20 * DT
    engine.feed('speed', _twist(t + 3600 * S, 25.0), t)        # stamped an hour ahead
    outs = _run(engine, 20, t0=t + DT, v=15.0)
    assert all(o.speed == 15.0 for o in outs)                     # the new speeds are used
    level, message, values = _status(engine, t + 30 * DT)
    assert values['bad_stamp_speed'] == '1' and 'far from the node clock' in message
    assert values['out_of_order_speed'] == '0'


def test_one_far_future_position_stamp_keeps_the_motion_checks(engine):
    _run(engine, 20)
    t = T0 + 20 * DT
    out, = engine.feed('position', _point(t + 3600 * S, 2.0), t)   # answered at once
    assert out.stamp == t + 3600 * S                              # answered, not lost
    _run(engine, 5, t0=t + DT)
    assert engine.totals['jumps'] == 0                # the bad stamp is no jump either
    engine.feed('position', _point(t + 6 * DT, 500.0), t + 6 * DT)   # a real jump
    engine.flush()                                                # (its speed never comes)
    assert engine.totals['jumps'] == 1
    assert engine.solver.state.last_time is not None              # acceleration still tracked


def test_a_new_run_over_the_same_stamps_reanchors_after_a_few_samples(engine):
    """A simulation reset: the stamps start again, the receive clock goes on."""
    _run(engine, 50, v=10.0)
    recv = T0 + 60 * DT
    outs = _run(engine, 20, t0=T0, recv0=recv, v=5.0)
    after = engine.config.reanchor_after
    assert all(o.speed == 5.0 for o in outs[after:])              # the new run's speeds
    level, message, values = _status(engine, recv + 20 * DT)
    assert values['reanchored_speed'] == '1' and values['reanchored_position'] == '1'
    assert values['bad_stamp_speed'] == str(after - 1)
    assert 're-anchoring' in message
    # the re-anchored samples were kept: the early positions of the new run pair with them
    assert engine.speed_at(T0 + 2 * DT) == (T0 + 2 * DT, 5.0)


def test_far_future_first_sample_is_forgotten_after_a_few_samples(engine):
    engine.feed('speed', _twist(T0 + 3600 * S, 25.0), T0)
    outs = _run(engine, 20, t0=T0 + DT, v=12.0)
    assert all(o.speed == 12.0 for o in outs[engine.config.reanchor_after:])


def test_clock_jump_back_resets_the_inputs_at_once(engine):
    """/clock jumps back (sim restart): stamps and receive clock both start again."""
    _run(engine, 50, v=10.0)
    outs = _run(engine, 10, t0=T0 - 100 * S, v=5.0)
    assert all(o.speed == 5.0 for o in outs)
    level, message, values = _status(engine, T0 - 100 * S + 10 * DT)
    assert values['clock_resets'] == '1' and 'clock jumped' in message
    assert values['out_of_order_speed'] == '0' and values['bad_stamp_speed'] == '0'
    assert engine.totals['jumps'] == 0                           # no jump across the reset


def test_reordered_speed_is_put_in_its_place(engine):
    _run(engine, 10, v=10.0)
    t = T0 + 10 * DT
    engine.feed('speed', _twist(t + DT, 11.0), t + DT)
    engine.feed('speed', _twist(t, 10.5), t + DT + 1)              # arrives late
    assert engine.speed_at(t) == (t, 10.5) and engine.speed_at(t + DT) == (t + DT, 11.0)
    _, _, values = _status(engine, t + 2 * DT)
    assert values['out_of_order_speed'] == '1' and values['lost_speed'] == '0'


# ---------------------------------------------------------------------------------------------
# glitches: the level follows the window, the totals stay


def test_status_recovers_after_one_glitch_and_totals_stay(engine):
    _run(engine, 10)
    t = T0 + 10 * DT
    engine.feed('speed', _twist(t, 10.0, frame='map'), t)
    engine.feed('position', _point(t, 10.0 * (t - T0) / S), t)
    engine.feed('speed', _twist(t + DT, math.nan), t + DT)
    engine.feed('position', _point(t + DT, 10.0 * (t + DT - T0) / S), t + DT)
    engine.feed('position', _point(t - 2 * DT, 1.0), t + DT)       # out of order
    level, message, values = _status(engine, t + 2 * DT)
    assert level == 1 and 'frame' in message and 'invalid' in message
    _run(engine, 10, t0=t + 2 * DT)
    level, message, values = _status(engine, t + 12 * DT)
    assert (level, message) == (0, 'inputs OK')                   # recovered
    assert values['wrong_frame_speed'] == '1' and values['invalid_speed'] == '1'
    assert values['out_of_order_position'] == '1' and values['lost_speed'] == '0'


def test_a_huge_rejected_frame_is_echoed_short(engine):
    from fst_ros.msgs.payloads import diagnostics_payload
    _run(engine, 5)
    t = T0 + 5 * DT
    engine.feed('speed', _twist(t, 10.0, frame='f' * 100_000), t)
    level, message, _ = _status(engine, t + DT)
    assert level == 1 and '100000 characters' in message and len(message) < 600
    payload = diagnostics_payload(engine.diagnostics(t + 2 * DT), t + 2 * DT, 'x')
    assert len(payload) < 4000


def test_bad_stamp_field_and_absurd_chainage_are_invalid_not_fatal(engine):
    from geometry_msgs.msg import PointStamped
    from rclpy.serialization import serialize_message
    _run(engine, 5)
    msg = PointStamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = 2 ** 31 - 1, 2 ** 32 - 1
    msg.header.frame_id = 'track'
    assert engine.feed('position', serialize_message(msg), T0 + 5 * DT) == []
    t = T0 + 6 * DT
    assert engine.feed('position', _point(t, 1e300), t) == []
    assert engine.flush() == [] and not engine.held             # nothing held either
    assert engine.position_in.totals['invalid'] == 2 and engine.totals['jumps'] == 0


# ---------------------------------------------------------------------------------------------
# loss: stamps reveal the samples that never arrived


def test_dropped_samples_are_counted_as_suspected_loss(engine):
    _run(engine, 30)
    t = T0 + 30 * DT
    _run(engine, 60, t0=t, every=3)                 # two of every three samples dropped
    level, message, values = _status(engine, t + 60 * DT)
    assert values['lost_speed'] == values['lost_position'] == str(2 * 19)
    assert 'suspected loss' in message and 'input_reliability:=reliable' in message
    assert float(values['speed_stamp_rate_hz']) == pytest.approx(50.0, rel=1e-6)


def test_an_overflowed_queue_is_loss_a_pause_of_the_source_is_a_gap(engine):
    _run(engine, 30)
    # a pause of 2 s: nothing stamped, nothing received -> a gap, not a loss
    t = T0 + 30 * DT + 2 * S
    _run(engine, 10, t0=t)
    _, _, values = _status(engine, t + 10 * DT)
    assert values['gaps_speed'] == '1' and values['lost_speed'] == '0'
    # the node stalls for 3 s while the source goes on: its queue keeps the last 100 samples
    # (received late, then in quick succession), the 50 before them are lost
    last = t + 9 * DT
    for k in range(51, 151):
        engine.feed('speed', _twist(last + k * DT, 10.0), last + 150 * DT + k * 10_000)
    level, message, values = _status(engine, last + 200 * DT)
    assert values['lost_speed'] == '50' and values['gaps_speed'] == '1'
    assert 'suspected loss' in message
