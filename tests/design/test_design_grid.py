"""Grids over track parameters: parsing, checks (one-line messages) and the designs."""
import math

import pytest

from fst_ros.design import grid as g
from fst_ros.paramset import ParameterError
from fst_ros.track.params import TrackParams


def test_lists_and_ranges_in_si_units():
    assert g.parse_spec('k2=25e6,50e6,100e6') == ('k2', (25e6, 50e6, 100e6))
    name, values = g.parse_spec('L=4:8:5')
    assert name == 'L' and values == (4.0, 5.0, 6.0, 7.0, 8.0)
    assert g.parse_spec(' c2 = 1e5:2e4:3 ') == ('c2', (1e5, 6e4, 2e4))     # descending
    assert set(g.PARAMETERS) == {'L', 'k2', 'm2', 'EI2', 'k1', 'c2'}
    # every sweepable name is a TrackParams field
    assert set(g.PARAMETERS) <= set(TrackParams.__dataclass_fields__)


def test_designs_are_the_product_first_parameter_slowest():
    base = TrackParams.reference()
    grid = g.parse_grid(['L=5,6', 'k2=25e6,50e6,100e6'])
    assert g.n_designs(grid) == 6
    tracks = g.designs(base, grid)
    assert [(t.L, t.k2) for t in tracks] == [(5, 25e6), (5, 50e6), (5, 100e6),
                                            (6, 25e6), (6, 50e6), (6, 100e6)]
    assert all(t.m2 == base.m2 and t.slab_joints == 'free' for t in tracks)
    assert g.designs(base, g.parse_grid([])) == [base]           # no grid: the base design


def test_trackparams_checks_pass_through():
    with pytest.raises(ParameterError, match='TrackParams.k2'):
        g.designs(TrackParams.reference(), {'k2': (-1.0,)})


@pytest.mark.parametrize('specs, message', [
    (['k3=1,2'], "unknown parameter 'k3' (known: L, k2, m2, EI2, k1, c2)"),
    (['k2'], 'expected NAME=v1,v2,... or NAME=start:stop:n'),
    (['k2='], 'expected NAME=v1,v2,...'),
    (['k2=1e6,x'], "'x' is not a number"),
    (['k2=1e6,nan'], 'values must be finite, got nan'),
    (['k2=1e6,inf'], 'values must be finite, got inf'),
    (['k2=0,1e6'], 'values must be > 0 (k2 in N/m^2), got 0'),
    (['L=-6'], 'values must be > 0 (L in m), got -6'),
    (['k2=1e6,1e6'], 'the value 1e+06 is given more than once'),
    (['L=5,6', 'L=7'], '--grid L is given more than once'),
    (['L=4:8'], 'a range is start:stop:n'),
    (['L=4:8:1'], 'n of start:stop:n must be in 2..1000, got 1'),
    (['L=4:8:2.5'], "must be an integer, got '2.5'"),
    (['L=4:4:2'], 'the value 4 is given more than once'),
    (['L=1:200:200', 'k2=1e6:1e8:100'], 'spans 20000 designs (200 x 100), more than the 10000'),
])
def test_bad_grids_are_one_line_value_errors(specs, message):
    with pytest.raises(ValueError) as exc:
        g.parse_grid(specs)
    text = str(exc.value)
    assert message in text and '\n' not in text, text


def test_the_cap():
    assert g.n_designs(g.parse_grid(['L=1:100:100', 'k2=1e6:1e8:100'])) == g.MAX_DESIGNS
    assert math.isclose(g.parse_spec('k1=1:2:1000')[1][-1], 2.0)
