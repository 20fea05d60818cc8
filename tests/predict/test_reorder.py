"""Outputs depend on the stamps and values of the inputs, never on how the speed and position
topics interleaved on arrival (issue 24, defect 8)."""
import random
from pathlib import Path

import numpy as np
import pytest

from fst_ros.bag import BagReader
from fst_ros.msgs import cdr
from fst_ros.predict.engine import PredictorEngine, engine_config
from fst_ros.predict.parameters import load_table, physical, resolve_parameters
from fst_ros.predict.replay import replay

BAGS = Path(__file__).resolve().parents[2] / 'bags'
MS = 1_000_000


@pytest.fixture(scope='module')
def faulty(small_table_file):
    """(parameters, the faulty run's input messages (topic, data, log time ns) in log order)."""
    params = resolve_parameters(dict(layout_file=str(BAGS / 'tracks' / 'faulty_run.yaml'),
                                     table_file=str(small_table_file)))
    msgs = [(m.topic, m.data, m.log_time_ns)
            for m in BagReader(BAGS / 'faulty_run').messages(['/speed', '/position'])]
    return params, msgs


def _engine(params):
    track, vehicle = physical(params)
    table, _ = load_table(params, track, vehicle, log=lambda m: None)
    return PredictorEngine(table, engine_config(params))


def _deliver(msgs, delay):
    """The messages as a node receives them: each delayed by delay(topic) ns after its log
    time, each topic keeping its own order (a topic's receive times never go back); merged
    by receive time. Returns [(topic, data, recv)]."""
    out, last = [], {}
    for topic, data, log in msgs:
        recv = max(log + delay(topic), last.get(topic, 0))
        last[topic] = recv
        out.append((recv, len(out), topic, data))
    return [(topic, data, recv) for recv, _, topic, data in sorted(out)]


def _run(engine, delivered):
    """Every output of the engine fed ``delivered``, and the wait of each (ns)."""
    outs = []
    for topic, data, recv in delivered:
        outs += engine.feed(topic.lstrip('/'), data, recv)
    outs += engine.flush()
    return outs


def _twist(stamp, v):
    return cdr.twist_stamped(stamp, 'track', (v, 0.0, 0.0), (0.0, 0.0, 0.0))


def _bits(outs):
    return np.array([(o.stamp, o.chainage, o.speed, o.force, o.rail_displacement, o.phase,
                      o.flags) for o in outs], dtype=float).tobytes()


def test_every_interleaving_of_the_two_topics_gives_the_replays_bits(faulty, tmp_path):
    params, msgs = faulty
    res = replay(BAGS / 'faulty_run', tmp_path / 'offline', params, log=lambda m: None)
    reference = np.column_stack([res.stamps, res.chainage, res.speed, res.force, res.rail])
    rng = random.Random(24)
    cases = {
        'log order': lambda t: 0,
        # every position before the speed stamped with it (the bag's latency is 0.5-3 ms)
        'positions first': lambda t: 30 * MS if t == '/speed' else 0,
        'speeds first': lambda t: 30 * MS if t == '/position' else 0,
        # random transport delays, 0-60 ms per message, each topic in its own order
        'random 1': lambda t: rng.randrange(60 * MS),
        'random 2': lambda t: rng.randrange(60 * MS),
    }
    bits = {}
    for name, delay in cases.items():
        engine = _engine(params)
        outs = _run(engine, _deliver(msgs, delay))
        got = np.array([(o.stamp, o.chainage, o.speed, o.force, o.rail_displacement)
                        for o in outs])
        assert got.shape == reference.shape, name
        assert np.array_equal(got, reference, equal_nan=True), name      # bit for bit
        bits[name] = _bits(outs)
        assert engine.totals['reorder_timeouts'] == res.totals['reorder_timeouts'], name
    assert len(set(bits.values())) == 1
    # the old rule (no wait: the newest speed received) fails this test
    engine = _engine(dict(params, reorder_timeout_s=0.0))
    outs = _run(engine, _deliver(msgs, cases['positions first']))
    assert [o.speed for o in outs] != res.speed
    # the run's faults are all there (NaN, wrong frames, out-of-order stamps on both topics,
    # a jump, an absurd speed, a 2 s gap on both topics): none needed the timeout
    assert res.monitors['speed']['out_of_order'] >= 2 and res.totals['jumps'] >= 1
    assert res.totals['reorder_timeouts'] == 0


def test_a_position_waits_for_its_speed_and_no_longer_than_the_timeout(faulty):
    params, msgs = faulty
    engine = _engine(params)
    S = 10 ** 9
    t0 = 1_700_000_000 * S
    assert engine.feed('speed', _twist(t0, 10.0), t0) == []
    assert engine.feed('position', cdr.point_stamped(t0 + 10 * MS, 'track', (5200.0, 0, 0)),
                       t0 + 11 * MS) == []                 # held: its speed may still come
    out, = engine.feed('speed', _twist(t0 + 10 * MS, 12.0), t0 + 12 * MS)
    assert out.speed == 12.0 and engine.reorder_waits[-1] == 1 * MS
    # a speed that never comes: released after reorder_timeout_s with the latest speed
    timeout = int(engine.config.reorder_timeout_s * S)
    assert engine.feed('position', cdr.point_stamped(t0 + 60 * MS, 'track', (5200.6, 0, 0)),
                       t0 + 61 * MS) == []
    assert engine.flush(t0 + 61 * MS + timeout - 1) == []
    out, = engine.flush(t0 + 61 * MS + timeout)
    assert out.speed == 12.0 and engine.totals['reorder_timeouts'] == 1
    _, level, message, values = engine.diagnostics(t0 + S)[0]
    values = dict(values)
    assert values['reorder_timeouts'] == '1' and 'reorder_timeout_s' in message
    assert values['positions_held'] == '0'


def test_the_added_latency_on_the_bundled_bags(small_table_file):
    """The wait a position adds (receive time of the speed that decides it minus its own) on
    the bundled bags delivered in log order: at most one speed sample interval (50 ms at
    20 Hz) plus the transport jitter, two after a lost speed; never more than the timeout."""
    waits = {}
    for name in ('underground_run', 'high_speed_run', 'faulty_run'):
        params = resolve_parameters(dict(layout_file=str(BAGS / 'tracks' / f'{name}.yaml'),
                                         table_file=str(small_table_file)))
        msgs = [(m.topic, m.data, m.log_time_ns)
                for m in BagReader(BAGS / name).messages(['/speed', '/position'])]
        engine = _engine(params)
        engine.reorder_waits = []                      # keep them all
        for topic, data, recv in msgs:
            engine.feed(topic.lstrip('/'), data, recv)
        w = np.array(engine.reorder_waits) / MS
        waits[name] = (np.median(w), np.percentile(w, 99), w.max(),
                       engine.totals['reorder_timeouts'])
    print({k: tuple(round(float(x), 2) for x in v) for k, v in waits.items()})
    for name, (med, p99, top, timeouts) in waits.items():
        # measured p99 37-50 ms, max 86-97 ms (a single lost speed: two intervals), none
        # timed out
        assert med <= 40.0 and p99 <= 60.0 and top <= 110.0 and timeouts == 0, name
