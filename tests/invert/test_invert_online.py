"""The online invert table (fst_ros.invert.online) against the direct slab force history.

The direct reference is :func:`fst_ros.invert.history.slab_force_history` (its own steady
solution with directly computed receptances, the slab-force receptance per harmonic, rtol
1e-8). The table interpolates one passage curve per grid speed (the table's P), quintic in s
and cubic in v. Measured (max over the loaded range, off-grid positions, / the static
wheelset load W): half vehicle 6.4e-8 W at the grid speed 40 km/h and 1.07e-6 W at 40.5 km/h
between the 1 km/h grid speeds (the interpolation in v); the car 6.8e-8 W at 40 km/h; the
tests assert three times that. The sum over all slabs is the exact total-invert force to
5.9e-7 W at 0 and 40 km/h (2.3e-6 W at worst over the 0-90 km/h grid); at v = 0 both are the
sum of the static loads.
"""
import math

import numpy as np
import pytest

from fst_ros.invert.history import slab_force_history
from fst_ros.invert.online import (InvertTable, cached_invert_table_path, empty_table,
                                   get_or_build_invert_table, save_merged)
from fst_ros.track.periodic_fourier import QuadratureSettings
from fst_ros.vehicle.grid import TableError
from fst_ros.vehicle.table import HarmonicTable, build_table
from fst_ros.vehicle.train_table import TrainTable

KMH = 1 / 3.6
#: 1 km/h steps around 40 km/h (as the node's default table) on a short grid from 0
GRID_KMH = (0, 20, 36, 37, 38, 39, 40, 41, 42, 43, 44)
DIRECT = QuadratureSettings(rtol=1e-8)


@pytest.fixture(scope='module')
def fine_table(track, vehicle):
    """A harmonic table with 1 km/h steps at 36-44 km/h, S = 8 (only the last interval
    checked: the checks are not what is tested)."""
    return build_table(track, vehicle, np.array(GRID_KMH) * KMH, S=8, check_every=100,
                       workers=2)


def _positions(table, speed):
    """Off-grid positions (m) of wheelset 1 over the loaded range, and the support."""
    lo, hi = table.support(speed)
    return np.arange(lo + 0.037, hi, 0.61), (lo, hi)


def _direct(track, model, speed, s, S):
    """F_0 (N) of slab 0 with wheelset 1 at s (m) from its left joint: the direct history."""
    return slab_force_history(track, model, speed, s, slabs=(0,), joint=0.0, S=S,
                              settings=DIRECT).smooth[0]


def test_half_vehicle_at_and_between_grid_speeds(fine_table, track, vehicle):
    inv = empty_table(fine_table)
    with pytest.raises(ValueError, match='not computed'):
        inv.slab_forces(40 * KMH, [0.0])
    assert inv.ensure(40.5 * KMH, fine_table) == 6            # 38-43 km/h: the stencil
    assert inv.computed.sum() == 6 and inv.ready(40.5 * KMH) and not inv.ready(37.5 * KMH)
    W = vehicle.weight
    errs = {}
    for kmh in (40.0, 40.5):
        v = kmh * KMH
        s, (lo, hi) = _positions(inv, v)
        assert -25 < lo < -15 and 20 < hi < 45                 # ~20 m ahead, ~25-40 m behind
        errs[kmh] = np.abs(inv.slab_forces(v, s) - _direct(track, vehicle, v, s, 8)).max() / W
    print(f'half vehicle: {errs[40.0]:.2e} W at 40 km/h, {errs[40.5]:.2e} W at 40.5 km/h')
    assert errs[40.0] < 2e-7
    assert errs[40.5] < 3.3e-6 and errs[40.5] > errs[40.0]   # the v interpolation shows


def test_car_at_a_grid_speed_and_the_series_path(small_train_table_file, track, train):
    table = TrainTable.load(small_train_table_file)
    inv, _ = get_or_build_invert_table(table, complete=False, log=lambda m: None)
    v = 40 * KMH
    inv.ensure(v, table)
    s, (lo, hi) = _positions(inv, v)
    assert hi > 15 + 20                                        # behind the last wheelset
    W = float(table.model.static_loads.max())
    err = np.abs(inv.slab_forces(v, s) - _direct(track, train, v, s, table.S)).max() / W
    print(f'car: {err:.2e} W at 40 km/h')
    assert err < 2e-7
    first = lo + 0.25                   # slabs one slab length apart: the online fast path
    n = int((hi - first) // track.L) + 1
    series = inv.slab_series(v, first, n)
    assert np.abs(series - inv.slab_forces(v, first + track.L * np.arange(n))).max() < 1e-6
    with pytest.raises(ValueError, match='outside the s grid'):
        inv.slab_series(v, inv.s0 - 1.0, 2)


def test_closure_and_the_static_total(small_table_file, vehicle):
    """Sum over every slab = the exact total (per line, T(w_n) P_n); at v = 0 both are W."""
    table = HarmonicTable.load(small_table_file)
    inv, _ = get_or_build_invert_table(table, complete=False, log=lambda m: None)
    W, L = vehicle.weight, table.track.L
    for kmh in (0.0, 40.0):
        v = kmh * KMH
        inv.ensure(v, table)
        lo, hi = inv.support(v)
        for s1 in (0.0, 1.234, 4.9):
            s = s1 + L * np.arange(math.floor((inv.s0 - s1) / L) + 1,
                                   math.floor((inv.s0 + inv.ds * (inv.n_s - 1) - s1) / L))
            total = inv.total_force(v, s1)
            assert abs(inv.slab_forces(v, s).sum() - total) < 5e-6 * W
            if kmh == 0.0:
                assert total == pytest.approx(W, rel=1e-12)     # T(0) = 1
    done = inv.computed
    assert (inv.errors[done, 3] < 5e-6).all() and (inv.errors[done, 2] < 1e-5).all()
    print(f'closure <= {inv.errors[done, 3].max():.1e} W')


def test_files_cache_and_refusals(small_table_file, small_train_table_file, tmp_path):
    table = HarmonicTable.load(small_table_file)
    inv = empty_table(table)
    inv.ensure(20 * KMH, table)
    path = inv.save(tmp_path / 'inv.npz')
    back = InvertTable.load(path, source=table)
    assert (back.computed == inv.computed).all() and np.array_equal(back.curves, inv.curves)
    assert back.slab_forces(20 * KMH, [0.5, 3.0]).tolist() == \
        inv.slab_forces(20 * KMH, [0.5, 3.0]).tolist()
    other = TrainTable.load(small_train_table_file)
    with pytest.raises(TableError, match='built for harmonic table'):
        InvertTable.load(path, source=other)
    with pytest.raises(TableError, match='not an invert table'):
        InvertTable.load(small_table_file)
    bad = tmp_path / 'bad.npz'
    bad.write_bytes(path.read_bytes()[:1000])
    with pytest.raises(TableError, match='truncated or corrupt'):
        InvertTable.load(bad)
    # a user's file is used as it is (missing speeds in memory) and never written
    before = path.read_bytes()
    got, where = get_or_build_invert_table(table, path=path, complete=False, log=lambda m: None)
    got.ensure(60 * KMH, table)
    assert where == path and path.read_bytes() == before
    # the cache entry keeps what two processes computed (save_merged)
    cache = cached_invert_table_path(table)
    a, b = empty_table(table), empty_table(table)
    a.ensure(0.0, table)
    b.ensure(85 * KMH, table)
    mine = a.computed | b.computed
    assert not (a.computed & b.computed).any()
    save_merged(a, cache)
    save_merged(b, cache)
    merged = InvertTable.load(cache, source=table)
    assert (merged.computed >= mine).all() and merged.ready(0.0) and merged.ready(85 * KMH)
