"""Precomputed tables (file checks, S selection, interpolation bound) and the online solver."""
import json
import math
import zipfile

import numpy as np
import pytest

from fst_ros.track import periodic_fourier as pf
from fst_ros.track.sweep import receptance_sweep
from fst_ros.vehicle import coupling as cp
from fst_ros.vehicle.online import Flags, OnlineSolver, SolverConfig
from fst_ros.vehicle.table import (FORMAT_VERSION, HarmonicTable, TableError, build_table,
                                   check_speeds, derivative_weights, direct_receptance,
                                   hermite_tangents, interpolation_check, speed_grid)

KMH = 1 / 3.6


# -- files ------------------------------------------------------------------------------------

def test_round_trip_and_parameter_checks(tmp_path, small_table, track, vehicle):
    path = small_table.save(tmp_path / 't.npz')
    back = HarmonicTable.load(path, track=track, vehicle=vehicle)
    assert back.digest() == small_table.digest()
    assert back.S == small_table.S and np.array_equal(back.H, small_table.H)
    with pytest.raises(TableError, match=r"other track parameters.*'k2'"):
        HarmonicTable.load(path, track=track.replace(k2=60e6))
    with pytest.raises(TableError, match=r"other vehicle parameters.*'zeta'"):
        HarmonicTable.load(path, vehicle=vehicle.replace(zeta=0.5))


def test_truncated_and_corrupt_files_are_refused(tmp_path, small_table):
    path = small_table.save(tmp_path / 't.npz')
    data = path.read_bytes()
    for cut in (10, len(data) // 3, len(data) - 30):
        bad = tmp_path / f'cut{cut}.npz'
        bad.write_bytes(data[:cut])
        with pytest.raises(TableError, match='truncated or corrupt|missing'):
            HarmonicTable.load(bad)
    flipped = bytearray(data)
    flipped[len(data) // 2] ^= 0xFF          # inside the H member: zip CRC or our checksum
    bad = tmp_path / 'flip.npz'
    bad.write_bytes(bytes(flipped))
    with pytest.raises(TableError):
        HarmonicTable.load(bad)
    not_a_table = tmp_path / 'x.npz'
    not_a_table.write_text('hello')
    with pytest.raises(TableError):
        HarmonicTable.load(not_a_table)
    with pytest.raises(TableError, match='no such table'):
        HarmonicTable.load(tmp_path / 'missing.npz')


def _rewrite(path, out, **changes):
    with zipfile.ZipFile(path) as z:
        members = {n: z.read(n) for n in z.namelist()}
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    header = json.loads(str(arrays['header']))
    for k, v in changes.items():
        if k in header:
            header[k] = v
        else:
            arrays[k] = v
    arrays['header'] = np.array(json.dumps(header))
    np.savez(out, **arrays)
    return members


def test_version_and_grid_checks(tmp_path, small_table):
    path = small_table.save(tmp_path / 't.npz')
    _rewrite(path, tmp_path / 'v.npz', format_version=FORMAT_VERSION + 1)
    with pytest.raises(TableError, match='format version'):
        HarmonicTable.load(tmp_path / 'v.npz')
    speeds = small_table.speeds.copy()
    speeds[5], speeds[6] = speeds[6], speeds[5]
    _rewrite(path, tmp_path / 'g.npz', speeds=speeds)
    with pytest.raises(TableError, match='not strictly increasing at index 6'):
        HarmonicTable.load(tmp_path / 'g.npz')
    kw = dict(track=small_table.track, vehicle=small_table.vehicle, quadrature_errors=None,
              truncation_errors=None, interpolation_error=0.0,
              interpolation_displacement_error=0.0, interpolation_checks=None)
    with pytest.raises(TableError, match='start at 0'):
        HarmonicTable(speeds=small_table.speeds + 1.0, H=small_table.H, **kw)
    H = small_table.H.copy()
    H[3, 0, 0] = np.nan
    with pytest.raises(TableError, match='NaN'):
        HarmonicTable(speeds=small_table.speeds, H=H, **kw)


# -- accuracy statements -------------------------------------------------------------------

def test_interpolation_bound_holds_off_grid(small_table):
    """Online (interpolated H) vs direct solves at speeds off the grid and off the checks."""
    t = small_table
    assert 0.0 < t.interpolation_error < 1e-4
    rng = np.random.default_rng(3)
    worst = 0.0
    for v in rng.uniform(t.speeds[1], t.max_speed, 6):
        direct = cp.solve_periodic(t.vehicle, direct_receptance(t, v), v, t.track.L)
        online = OnlineSolver(t)
        s = direct.phase_grid(2)
        f = np.array([online.update(v, x).force for x in s])
        worst = max(worst, np.abs(f - direct.contact_force(s)).max() / t.vehicle.weight)
    # a bound over every interval (midpoint check of every interval times the factor)
    assert worst <= t.interpolation_error


def test_tangents_are_exact_for_quartics_on_a_non_uniform_grid():
    """Five-point tangents: exact for polynomials up to degree 4 at every point, the two first
    and two last (shifted stencils) included; not for degree 5 (fourth order, no more)."""
    rng = np.random.default_rng(7)
    v = np.concatenate([[0.0], np.cumsum(rng.uniform(0.2, 1.5, 11))])
    for degree in range(6):
        c = rng.normal(size=degree + 1) + 1j * rng.normal(size=degree + 1)
        H = np.polyval(c, v)[:, None, None] * np.array([[1.0, 2.0], [-1.0, 0.5]])
        exact = np.polyval(np.polyder(c), v)
        T = hermite_tangents(v, H)
        assert T.shape == H.shape
        err = np.abs(T[:, 0, 0] - exact).max() / np.abs(np.polyval(c, v)).max()
        assert np.allclose(T[:, 1, 0], -T[:, 0, 0], rtol=0, atol=1e-12)
        if degree <= 4:
            assert err < 1e-11, degree
        else:
            assert err > 1e-6
    index, w = derivative_weights(v)
    assert index.shape == w.shape == (v.size, 5)
    assert index[:3, 0].tolist() == [0, 0, 0] and index[-3:, -1].tolist() == [v.size - 1] * 3
    assert index[5].tolist() == [3, 4, 5, 6, 7]                     # centred inside
    assert np.allclose(w.sum(axis=1), 0.0, atol=1e-10)              # constants: no slope


@pytest.mark.parametrize('n', [1, 2, 3, 4])
def test_short_grids_fall_back_to_the_highest_order_they_allow(n):
    """n speeds: the tangents are exact for polynomials of degree n - 1 (one speed: zero)."""
    v = np.array([0.0, 0.7, 1.1, 2.0][:n])
    c = np.array([0.3 - 0.2j, -1.0, 2.0 + 1j, 0.5][-n:])
    H = np.polyval(c, v)[:, None, None] * np.ones((1, 3, 3))
    T = hermite_tangents(v, H)
    exact = np.polyval(np.polyder(c), v) if n > 1 else np.zeros(1)
    assert np.allclose(T[:, 1, 2], exact, rtol=0, atol=1e-12)
    if n == 2:
        assert np.allclose(T[:, 0, 0], (H[1, 0, 0] - H[0, 0, 0]) / 0.7, rtol=0, atol=1e-14)


def test_every_interval_is_checked_including_the_last():
    v = speed_grid(10.0, 1.0)
    intervals, at = check_speeds(v)
    assert intervals.tolist() == list(range(10))
    assert at.shape == (10, 1) and np.allclose(at[:, 0], np.arange(10) + 0.5)   # midpoints
    sparse, _ = check_speeds(v, check_every=4)
    assert sparse.tolist() == [0, 4, 8, 9]


def _scan_intervals(t):
    """First, second, last two and the two intervals where H changes most (resonances)."""
    n = t.speeds.size - 1
    change = np.abs(np.diff(t.H, axis=0)).max(axis=(1, 2))
    return sorted({0, 1, n - 2, n - 1, *np.argsort(change)[-2:].tolist()})


def test_stated_interpolation_error_bounds_a_dense_scan(small_table):
    """Dense off-grid scan (9 speeds per interval, first/last/resonance intervals) against
    direct solves: never above the stated errors, and these are not grossly conservative."""
    t = small_table
    u = np.linspace(0.1, 0.9, 9)
    speeds = np.array([t.speeds[i] + x * (t.speeds[i + 1] - t.speeds[i])
                       for i in _scan_intervals(t) for x in u])
    H, *_ = receptance_sweep(t.track, speeds, t.S, workers=2)
    force, disp = interpolation_check(t, speeds, H[:, 0])
    assert force <= t.interpolation_error
    assert disp <= t.interpolation_displacement_error
    assert t.interpolation_error <= 3 * force
    assert t.interpolation_displacement_error <= 3 * disp


def test_auto_S_meets_the_tolerance(track, vehicle):
    tol = 1e-4
    speeds = speed_grid(200 / 3.6, 40 / 3.6)
    table = build_table(track, vehicle, speeds, S='auto', tol=tol, check_every=2, workers=2)
    assert table.truncation_errors.max() <= tol
    # measured, not assumed: against a solution with many more harmonics
    for v in (speeds[2], speeds[-1]):
        H = pf.harmonic_receptance(track, v, 3 * table.S).value[0]
        true = cp.truncation_errors(vehicle, H, v, track.L, [table.S])[0]
        assert true <= tol
    assert table.S < 32


def test_raised_S_does_not_redo_the_checks(track, vehicle, monkeypatch):
    """S='auto' whose pilot speeds chose too few harmonics: the grid is recomputed with more,
    the checks are computed once, at the final S; the table equals a fixed-S build."""
    from fst_ros.vehicle import table as tb
    monkeypatch.setattr(tb, 'choose_S', lambda *a, **k: (4, {}))   # 2.3e-4 W at S = 4
    sweeps, calls = [], []
    real = tb.receptance_sweep

    def counting(track, speeds, S, **kw):
        sweeps.append((len(speeds), S))
        return real(track, speeds, S, **kw)
    monkeypatch.setattr(tb, 'receptance_sweep', counting)
    speeds = speed_grid(40 / 3.6, 10 / 3.6)
    table = build_table(track, vehicle, speeds, S='auto', tol=1e-4, workers=1,
                        progress=lambda done, total: calls.append((done, total)))
    assert table.S == 6 and [r['S'] for r in table.meta['s_selection']['raised']] == [4]
    assert sweeps == [(5, 4), (5, 6), (4, 6)]
    assert calls[-1] == (14, 14) and calls[0] == (1, 9)
    assert all(a[0] < b[0] and a[1] <= b[1] for a, b in zip(calls, calls[1:]))
    fixed = build_table(track, vehicle, speeds, S=6, workers=1)
    assert sweeps[-1] == (9, 6)                              # fixed S: one sweep
    assert np.array_equal(fixed.H, table.H)
    assert fixed.interpolation_error == table.interpolation_error


# -- online solver --------------------------------------------------------------------------

def test_online_equals_direct_coupling_at_grid_speeds(small_table):
    t = small_table
    solver = OnlineSolver(t)
    for i in (0, 3, 17, len(t.speeds) - 1):
        v = float(t.speeds[i])
        sol = cp.solve_periodic(t.vehicle, t.H[i], v, t.track.L)
        for x in (0.3, 2.2, 5.9, 125.4):
            p = solver.update(v, x)
            s = math.fmod(x, t.track.L)
            assert p.force == pytest.approx(float(sol.contact_force(s)), abs=1e-6 * sol.weight)
            assert p.rail_displacement == pytest.approx(float(sol.rail_displacement(s)),
                                                        rel=1e-6)


def test_warm_started_refinement_matches_fresh_solves(small_table):
    t = small_table
    warm = OnlineSolver(t, SolverConfig(speed_tol=0.0))   # re-solve at every update
    rng = np.random.default_rng(0)
    v = 10.0
    for k in range(300):
        v = min(max(v + rng.normal(0, 0.05), 0.0), t.max_speed)
        x = 0.7 * k
        p = warm.update(v, x)
        q = OnlineSolver(t).update(v, x)
        # refinement stops at a residual of 1e-7 W: far below the interpolation error
        assert abs(p.force - q.force) < 5e-6 * t.vehicle.weight
        assert abs(p.rail_displacement - q.rail_displacement) < 5e-6 * abs(q.rail_displacement)
    assert warm.state.n_factorisations < warm.state.n_solves / 3
    assert 5e-6 < t.interpolation_error


def test_reuse_within_speed_tolerance(small_table):
    solver = OnlineSolver(small_table, SolverConfig(speed_tol=0.01))
    assert solver.update(10.0, 1.0).resolved
    reused = solver.update(10.009, 1.1)
    assert not reused.resolved
    assert solver.update(10.02, 1.2).resolved
    assert solver.state.n_solves == 2
    # what reuse costs: the default tolerance keeps the force within 2e-5 W of a fresh solve
    fresh = OnlineSolver(small_table).update(10.009, 1.1)
    assert abs(reused.force - fresh.force) < 2e-5 * small_table.vehicle.weight


def test_stopped_train_still_loads_the_rail(small_table, track, vehicle):
    solver = OnlineSolver(small_table)
    s = np.array([0.0, 1.0, 3.0])
    static = pf.moving_load_response(track, 0.0, 0.0, s).value.real * vehicle.weight
    preds = [solver.update(0.0, x) for x in s]
    assert all(p.flags & Flags.STATIONARY for p in preds)
    assert [p.force for p in preds] == pytest.approx([vehicle.weight] * 3, rel=1e-12)
    # 10 harmonics of the static deflection profile
    assert np.allclose([p.rail_displacement for p in preds], static, rtol=2e-3)
    assert solver.state.n_solves == 1


def test_reverse_travel_mirrors_the_phase(small_table):
    a, b = OnlineSolver(small_table), OnlineSolver(small_table)
    for x in (0.4, 1.7, 4.0):
        fwd = a.update(15.0, x)
        back = b.update(-15.0, 6.0 - x)
        assert back.flags & Flags.REVERSED
        assert back.phase == pytest.approx(x)
        assert back.force == pytest.approx(fwd.force, rel=1e-12)


def test_speed_beyond_table_is_clamped_and_flagged(small_table):
    solver = OnlineSolver(small_table)
    p = solver.update(small_table.max_speed + 10.0, 2.0)
    q = OnlineSolver(small_table).update(small_table.max_speed, 2.0)
    assert p.flags & Flags.SPEED_CLAMPED and not q.flags & Flags.SPEED_CLAMPED
    assert p.force == pytest.approx(q.force, rel=1e-12) and p.speed == small_table.max_speed


@pytest.mark.parametrize('speed, pos', [(math.nan, 1.0), (10.0, math.inf), (-math.inf, 0.0)])
def test_non_finite_input_is_flagged_and_changes_nothing(small_table, speed, pos):
    solver = OnlineSolver(small_table)
    good = solver.update(12.0, 2.0)
    bad = solver.update(speed, pos)
    assert bad.flags == Flags.INVALID_INPUT and not bad.valid
    assert math.isnan(bad.force) and math.isnan(bad.rail_displacement)
    again = solver.update(12.0, 2.0)
    assert again.force == good.force and not again.resolved


def test_absurd_speed_is_rejected(small_table):
    p = OnlineSolver(small_table).update(500.0, 1.0)
    assert p.flags & Flags.ABSURD_SPEED and not p.valid


def test_quasi_steady_flag_follows_the_acceleration(small_table):
    """Constant speed: no estimated error; braking hard: flagged, in proportion to |a|."""
    def run(decel, n=60):
        solver = OnlineSolver(small_table, SolverConfig(quasi_steady_tol=1e-3))
        end = 12.0                      # every run ends at the same speed
        preds = [solver.update(end + decel * 0.05 * (n - 1 - k), 0.7 * k, time=0.05 * k)
                 for k in range(n)]
        return preds[-1]
    steady = run(0.0)
    assert steady.quasi_steady_error == 0.0 and not steady.flags & Flags.NOT_QUASI_STEADY
    soft, hard = run(0.2), run(2.0)
    assert hard.quasi_steady_error == pytest.approx(10 * soft.quasi_steady_error, rel=0.3)
    assert hard.flags & Flags.NOT_QUASI_STEADY and not soft.flags & Flags.NOT_QUASI_STEADY


def test_loss_of_contact_flag(track, vehicle):
    harsh = track.replace(EI2=1e8, k1=4e8, k2=1e7, L=3.0)
    speeds = np.array([0.0, 390 * KMH, 400 * KMH])
    H = np.stack([pf.harmonic_receptance(harsh, v, 12).value[0] for v in speeds])
    table = HarmonicTable(speeds=speeds, H=H, track=harsh, vehicle=vehicle.replace(zeta=0.05),
                          quadrature_errors=np.zeros(3), truncation_errors=np.zeros(3),
                          interpolation_error=0.0, interpolation_displacement_error=0.0,
                          interpolation_checks=np.array([]))
    p = OnlineSolver(table).update(400 * KMH, 1.0)
    assert p.flags & Flags.LOSS_OF_CONTACT and p.min_force < 0
    assert not OnlineSolver(table).update(0.0, 1.0).flags & Flags.LOSS_OF_CONTACT
