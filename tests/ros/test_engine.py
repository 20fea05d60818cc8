"""PredictorEngine logic without DDS: speed/position pairing, layout, counters."""
import math

import pytest

from fst_ros.paramset import ParameterError
from fst_ros.ros.engine import EngineConfig, PredictorEngine, TrackLayout
from fst_ros.vehicle.table import HarmonicTable

S = 10 ** 9


@pytest.fixture
def engine(small_table_file):
    return PredictorEngine(HarmonicTable.load(small_table_file), EngineConfig())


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
