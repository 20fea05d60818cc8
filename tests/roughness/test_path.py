"""fst_ros.roughness.path: the speed profile (constant acceleration between its points, time
from v = 0 ends), the section grid subset, the tiled record and quasi_steady_path's combining
(with stand-in solver and section: the real ones are exercised by the fst-roughness tests)."""
import math
from types import SimpleNamespace

import numpy as np
import pytest

from fst_ros.roughness.online import section_speeds
from fst_ros.roughness.path import (SpeedProfile, quasi_steady_path, read_speed_profile,
                                    section_speed_subset, tile_profile)
from fst_ros.roughness.profile import ProfileError, RoughnessProfile


def test_constant_deceleration_to_a_stop_has_a_finite_time():
    """v^2 linear in x: a = -v0^2 / (2 d), t = 2 d / v0 to stop; v = v0 sqrt(1 - x / d)."""
    sp = SpeedProfile([0.0, 50.0], [20.0, 0.0])
    x = np.linspace(0.0, 50.0, 11)
    assert sp.acceleration(x) == pytest.approx(np.full(11, -4.0))
    assert sp.speed(x) == pytest.approx(20.0 * np.sqrt(1 - x / 50.0))
    assert sp.time(x) == pytest.approx((20.0 - sp.speed(x)) / 4.0)
    assert sp.time(50.0) == pytest.approx(5.0)
    start = SpeedProfile([0.0, 50.0, 60.0], [0.0, 20.0, 20.0])
    assert start.time(60.0) == pytest.approx(5.0 + 0.5)
    assert start.acceleration(55.0) == 0.0


def test_read_speed_profile(tmp_path):
    p = tmp_path / 's.csv'
    p.write_text('chainage_m,speed_kmh\n0,36\n10,72\n')
    sp = read_speed_profile(p, max_kmh=80)
    assert sp.v == pytest.approx([10.0, 20.0]) and sp.span == (0.0, 10.0)
    with pytest.raises(ProfileError, match="above the table's top speed 70 km/h"):
        read_speed_profile(p, max_kmh=70)


def test_section_speed_subset_is_part_of_the_node_grid():
    top = 70 / 3.6
    grid = section_speeds(top)
    sub = section_speed_subset(top, 30 / 3.6, 40 / 3.6)
    i = int(np.flatnonzero(grid == sub[0])[0])
    assert np.array_equal(sub, grid[i:i + sub.size])
    assert sub[2] <= 30 / 3.6 and sub[-3] >= 40 / 3.6
    assert section_speed_subset(top, 0.0, 10.0)[0] == grid[0]        # v^2 scaling from v_low
    assert section_speed_subset(top, 40 / 3.6, 40 / 3.6).size >= 4


def test_tile_profile_repeats_whole_periods():
    r = np.sin(2 * math.pi * np.arange(8) / 8)
    prof = RoughnessProfile(x0=0.0, dx=0.5, r=r)
    t = tile_profile(prof, -3.0, 9.0)
    assert t.x0 == -4.0 and t.r.size == 8 * 4 and np.array_equal(t.r[8:16], r)


class _Solver:
    """Stand-in online solver: force W + 10 v, rail 1e-3; records its calls."""

    def __init__(self):
        self.kernel = SimpleNamespace(tau=0.5)
        self.calls = []

    def update(self, speed, position, time):
        self.calls.append((speed, position, time))
        return SimpleNamespace(force=1e5 + 10 * speed, rail_displacement=1e-3, flags=0)


class _Section:
    """Stand-in section on 10-20 m: F = v sin x, dF/dv = sin x."""

    def evaluate(self, x1, speed):
        if not 10.0 <= x1 <= 20.0:
            return None
        return (np.array([speed * math.sin(x1)]), np.array([1e-6]),
                np.array([math.sin(x1)]))


@pytest.mark.noble_smoke
def test_quasi_steady_path_combines_the_parts():
    sp = SpeedProfile([0.0, 10.0, 30.0], [10.0, 10.0, 0.0])      # brake from 10 m
    solver = _Solver()
    res = quasi_steady_path(sp, _Section(), solver, offsets=[0.0], static_loads=[1e5],
                            joint=1.5, step=0.5)
    assert res.x.size == 61 and res.x[-1] == 30.0
    v, x = res.speed, res.x
    assert [c[1] for c in solver.calls] == pytest.approx(x - 1.5)          # x - joint
    assert [c[2] for c in solver.calls] == pytest.approx(sp.time(x))
    on = (x >= 10.0) & (x <= 20.0)
    assert np.array_equal(res.on_section, on)
    assert res.roughness_force[0] == pytest.approx(np.where(on, v * np.sin(x), 0.0))
    assert res.force[0] == pytest.approx(1e5 + 10 * v + res.roughness_force[0])
    assert res.rail[0] == pytest.approx(1e-3 + np.where(on, 1e-6, 0.0))
    a = -100.0 / 40.0
    assert res.quasi_steady_error[0] == pytest.approx(
        np.where(on & (x >= 10.0), abs(a) * 0.5 * np.abs(np.sin(x)), 0.0))
    assert np.all(res.quasi_steady_error[0][x < 10.0] == 0.0)
    assert res.flagged().shape == (1, 61)
