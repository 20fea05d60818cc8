"""Periodic-Fourier solver on the discontinuous (free slab ends) track."""
import math

import numpy as np
import pytest

from fst_ros.track import periodic_fourier as pf, stationary

KMH = 1 / 3.6
S_GRID = np.linspace(0.0, 6.0, 25)


def test_static_response_is_real_symmetric_periodic(track):
    res = pf.moving_load_response(track, 0.0, 0.0, S_GRID)
    w, scale = res.value, np.abs(res.value).max()
    assert np.abs(w.imag).max() < max(res.rel_error, 1e-12) * scale   # real within quadrature
    assert np.abs(w.real - w.real[::-1]).max() < 1e-9 * scale   # x0 <-> L - x0
    assert abs(w[0] - w[-1]) < 1e-9 * scale                # periodic over one slab
    # the joints matter: stiffness under the wheel varies along the slab by several percent
    assert np.ptp(w.real) / w.real.mean() > 0.05


def test_moving_constant_load_breaks_the_mirror_symmetry_with_speed(track):
    """Slow motion keeps the static shape; fast motion skews it in the direction of travel."""
    asym = []
    for speed in (1 * KMH, 80 * KMH, 300 * KMH):
        res = pf.moving_load_response(track, speed, 0.0, S_GRID)
        w = res.value
        # constant load: real response (within the quadrature error)
        assert np.abs(w.imag).max() < max(res.rel_error, 1e-12) * np.abs(w).max()
        asym.append(np.abs(w - w[::-1]).max() / np.abs(w).max())
    assert asym[0] < 1e-4 < asym[1] < asym[2]
    assert asym[2] > 0.05


@pytest.mark.parametrize('f_hz', [0.0, 5.0, 19.0, 20.0, 66.0, 102.0, 500.0])
def test_zero_speed_equals_the_stationary_model(track, f_hz):
    w0 = 2 * math.pi * f_hz
    ys = stationary.stationary_receptance(track, w0, S_GRID)
    res = pf.moving_load_response(track, 0.0, w0, S_GRID)
    assert res.converged
    assert np.abs(res.value - ys).max() <= 1e-6 * np.abs(ys).max()


def test_small_speed_converges_to_the_stationary_model(track):
    w0 = 2 * math.pi * 10.0
    ys = stationary.stationary_receptance(track, w0, S_GRID)
    errs = [np.abs(pf.moving_load_response(track, v, w0, S_GRID).value - ys).max()
            for v in (1.0, 0.1, 0.01)]
    # the moving-load correction is first order in v
    assert errs[1] < 0.15 * errs[0] and errs[2] < 0.15 * errs[1]
    assert errs[2] < 1e-5 * np.abs(ys).max()


def test_static_equilibrium_bearing_reactions_sum_to_the_load(track):
    """Integrate k2 * y2 over 9 slabs on either side of a static load (field at offsets).

    The static deflection decays by e^-16 over 54 m, below the 1e-6 asserted here.
    """
    s0 = 1.0
    nodes, weights = np.polynomial.legendre.leggauss(12)
    slabs = np.arange(-9, 9)
    x = (slabs[:, None] * 6.0 + 3.0 * (nodes[None, :] + 1.0)).ravel()   # y2 jumps at joints
    y2 = pf.moving_load_response(track, 0.0, 0.0, np.full(x.size, s0), component='slab',
                                 offset=x - s0).value
    total = np.sum(np.tile(weights, slabs.size) * 3.0 * track.k2 * y2.real)
    assert total == pytest.approx(1.0, rel=1e-6)


@pytest.mark.parametrize('f_hz', [0.0, 12.0, 19.0, 70.0])
def test_stationary_model_dynamic_equilibrium(track, f_hz):
    """Bearing reactions minus track inertia over the whole track equal the load (all units)."""
    w = 2 * math.pi * f_hz
    model = stationary.StationaryModel(track, w)
    for x0 in (0.0, 0.8, 3.0):
        i1, i2 = model.integrated_response(x0)
        total = (track.k2 + 1j * w * track.c2) * i2 - w ** 2 * (track.m1 * i1 + track.m2 * i2)
        assert abs(total - 1.0) < 1e-9


def test_stationary_model_symmetry_and_joint_continuity(track):
    model = stationary.StationaryModel(track, 2 * math.pi * 19.0)
    a = model.receptances([0.7, 2.0])
    b = model.receptances([6.0 - 0.7, 4.0])
    assert np.allclose(a, b, rtol=1e-9)
    # a load at the joint belongs to either unit: x0 = 0 and x0 = L give the same response
    assert model.receptance(0.0) == pytest.approx(model.receptance(6.0), rel=1e-9)


def test_phase_modification_agrees_away_from_cut_on_and_fails_near_it(track):
    """Hussein & Hunt Fig. 4 at 40 km/h: match at 5, 10, 30 Hz, visible difference at 20 Hz.

    Tolerance: phase modification neglects the Doppler spread +-v*kappa of the frequency the
    track sees, a first-order error in v proportional to how fast the receptance changes with
    frequency. Away from resonances this is below 1 % (5, 10 Hz) and 3 % (30 Hz, nearer the
    slab bending band at 66 Hz) of the peak displacement; at 20 Hz the load sits on a cut-on
    frequency of the track (a pass-band edge, see the cut-on test) and the error exceeds 10 %.
    """
    v = 40 * KMH
    err = {}
    for f_hz in (5.0, 10.0, 20.0, 30.0):
        w0 = 2 * math.pi * f_hz
        ys = stationary.phase_modified_response(track, v, w0, S_GRID)
        w = pf.moving_load_response(track, v, w0, S_GRID).value
        err[f_hz] = np.abs(w - ys).max() / np.abs(ys).max()
    assert err[5.0] < 0.01 and err[10.0] < 0.01 and err[30.0] < 0.03
    assert err[20.0] > 0.10
    # first order in v: halving the speed halves the error (away from cut-on)
    w0 = 2 * math.pi * 5.0
    ys = stationary.phase_modified_response(track, v, w0, S_GRID)
    half = pf.moving_load_response(track, v / 2, w0, S_GRID).value
    ratio = (np.abs(half - ys).max() / np.abs(ys).max()) / err[5.0]
    assert 0.35 < ratio < 0.65


def test_cut_on_frequencies_bracket_twenty_hertz(track):
    edges = stationary.cut_on_frequencies(track, 30.0, n_grid=300)
    # the whole track bouncing on the bearings: sqrt(k2 / (m1 + m2)) = 18.76 Hz
    assert edges[0] == pytest.approx(track.uncoupled_frequencies()['track_on_bearings'],
                                     rel=1e-3)
    assert any(abs(e - 20.0) < 0.5 for e in edges)


# -- harmonic receptance matrix ----------------------------------------------------------------

@pytest.fixture(scope='module')
def H_case(track):
    S, v = 10, 50 * KMH
    res = pf.harmonic_receptance(track, v, S, outputs=(('rail', 0.0), ('rail', 2.0),
                                                       ('slab', 0.0)))
    return S, v, res


def test_receptance_matrix_is_real_in_time_and_reciprocal(H_case):
    S, _, res = H_case
    for H in res.value:
        # y real for real loads: h[-p, -n] = conj(h[p, n])
        assert np.abs(H[::-1, ::-1] - H.conj()).max() < 1e-12 * np.abs(H).max()
    # moving-load reciprocity with the mirror symmetry of the unit: H = H^T under the load
    H = res.value[0]
    assert np.abs(H - H.T).max() < 1e-10 * np.abs(H).max()


def test_receptance_matrix_matches_direct_field_evaluation(track, H_case):
    """Column n of H is the Fourier series of w_n(s); evaluate it and compare with the field."""
    S, v, res = H_case
    s = np.linspace(0.5, 5.5, 6)   # not at a joint: the slab displacement jumps there
    p = np.arange(-S, S + 1)
    for k, (comp, d) in enumerate((('rail', 0.0), ('rail', 2.0), ('slab', 0.0))):
        for n in (0, 2):
            w0 = 2 * math.pi * n * v / 6
            field = pf.moving_load_response(track, v, w0, s, component=comp, offset=d).value
            series = (res.value[k][:, n + S][None, :] *
                      np.exp(2j * math.pi * np.outer(s, p - n) / 6)).sum(axis=1)
            # the series is truncated at |p| <= S: its tail is what separates the two; the slab
            # displacement under the load jumps when the load crosses a joint (slow 1/q tail)
            tol = 1e-2 if comp == 'slab' else 1e-3
            assert np.abs(series - field).max() < tol * np.abs(field).max()


def test_fourier_series_of_the_field_converges_with_harmonics(track):
    s = np.linspace(0, 6, 13)
    v = 60 * KMH
    field = pf.moving_load_response(track, v, 0.0, s).value
    errs = []
    for S in (2, 4, 8, 16):
        col = pf.harmonic_receptance(track, v, S).value[0][:, S]
        p = np.arange(-S, S + 1)
        series = (col[None, :] * np.exp(2j * math.pi * np.outer(s, p) / 6)).sum(axis=1)
        errs.append(np.abs(series - field).max() / np.abs(field).max())
    assert all(b < 0.5 * a for a, b in zip(errs, errs[1:]))
    assert errs[-1] < 1e-4


def test_zero_speed_matrix_is_toeplitz_of_the_static_profile(track):
    S = 6
    H = pf.harmonic_receptance(track, 0.0, S).value[0]
    w = pf.moving_load_response(track, 0.0, 0.0,
                                np.linspace(0, 6, 256, endpoint=False)).value
    c = np.fft.fft(w) / w.size
    for p in range(-S, S + 1):
        for n in range(-S, S + 1):
            assert H[p + S, n + S] == pytest.approx(c[(p - n) % w.size], abs=1e-8 * abs(c[0]))


# -- numerical parameters: convergence by refinement -----------------------------------------

@pytest.mark.parametrize('speed, f_hz', [(0.0, 19.0), (120 * KMH, 0.0), (300 * KMH, 30.0)])
def test_integration_converges_with_tolerance_range_and_step(track, speed, f_hz):
    w0 = 2 * math.pi * f_hz
    ref = pf.moving_load_response(track, speed, w0, S_GRID,
                                  settings=pf.QuadratureSettings(rtol=1e-11)).value
    scale = np.abs(ref).max()
    errs = []
    for rtol in (1e-4, 1e-6, 1e-8):
        res = pf.moving_load_response(track, speed, w0, S_GRID,
                                      settings=pf.QuadratureSettings(rtol=rtol))
        err = np.abs(res.value - ref).max() / scale
        assert err <= max(res.rel_error, 1e-12) * 1.0 + 1e-12   # the estimate bounds the error
        errs.append(err)
    assert errs[2] < errs[0]
    # the answer does not depend on the core width or the initial panel width
    for settings in (pf.QuadratureSettings(rtol=1e-9, core_factor=3.0),
                     pf.QuadratureSettings(rtol=1e-9, core_factor=12.0),
                     pf.QuadratureSettings(rtol=1e-9, step_factor=0.2),
                     pf.QuadratureSettings(rtol=1e-9, step_factor=2.0)):
        val = pf.moving_load_response(track, speed, w0, S_GRID, settings=settings).value
        assert np.abs(val - ref).max() < 1e-8 * scale


@pytest.mark.slow
@pytest.mark.parametrize('L', [1.0, 6.0, 30.0])
@pytest.mark.parametrize('EI2', [0.0, 1e-3, 1e3, 1430e6, 1e11])
def test_stable_over_the_parameter_envelope(track, L, EI2):
    """L 1-30 m, EI2 0-1e11 N m^2, 0-500 Hz, 0-400 km/h: finite, converged, v = 0 exact."""
    t = track.replace(L=L, EI2=EI2)
    s = np.array([0.0, 0.37, 0.5]) * L
    for f_hz in (0.0, 19.0, 500.0):
        w0 = 2 * math.pi * f_hz
        ys = stationary.stationary_receptance(t, w0, s)
        res = pf.moving_load_response(t, 0.0, w0, s)
        assert res.converged
        assert np.abs(res.value - ys).max() <= 1e-6 * np.abs(ys).max()
        fast = pf.moving_load_response(t, 400 * KMH, w0, s)
        assert fast.converged and np.isfinite(fast.value).all()


def test_slab_bending_stiffness_to_zero_is_continuous(track):
    s = np.linspace(0, 6, 7)
    w_zero = pf.moving_load_response(track.replace(EI2=0.0), 0.0, 0.0, s).value
    gaps = [np.abs(pf.moving_load_response(track.replace(EI2=e), 0.0, 0.0, s).value -
                   w_zero).max() for e in (1e3, 1e1, 1e-1)]
    assert gaps[0] > gaps[1] > gaps[2]
    assert gaps[2] < 1e-9 * abs(w_zero[0])


def test_rejects_bad_speed_and_harmonics(track):
    for bad in (-1.0, float('nan'), float('inf')):
        with pytest.raises(ValueError, match='speed'):
            pf.moving_load_response(track, bad, 0.0, [0.0])
    with pytest.raises(ValueError, match='S must be'):
        pf.harmonic_receptance(track, 1.0, -1)
    with pytest.raises(ValueError, match='component'):
        pf.moving_load_response(track, 1.0, 0.0, [0.0], component='tunnel')


def test_shared_unit_matrices_equal_column_by_column_solves(track, H_case):
    """All harmonics share each node's factorised unit matrix: same as one column at a time."""
    S, v, res = H_case
    for n in (-3, 0, 5):
        col = pf.harmonic_receptance(track, v, S, columns=[n], outputs=(('rail', 0.0),)).value
        assert np.allclose(col[0][:, 0], res.value[0][:, n + S], rtol=0,
                           atol=1e-6 * np.abs(res.value[0]).max())


def test_a_load_frequency_next_to_zero_keeps_the_quadrature_layout_finite(track):
    """A free wave with |lam| -> 0 at omega0 -> 0 (a roughness line with mu just below 1
    rounds to omega0 ~ 1e-13 rad/s) once asked for 3e9 initial panels here (7.5e9, 56 GiB, in
    the case found); the initial width is now floored at MIN_PANEL_FRACTION of X, and the
    result is continuous in omega0 (measured 6.1e-15 of max |H| against omega0 = 0)."""
    v = 40 / 3.6
    settings = pf.QuadratureSettings()
    X, breaks = pf.quadrature_layout(track, v, 8.3e-14, 8, settings)
    assert breaks.size - 1 <= math.ceil(2.0 / pf.MIN_PANEL_FRACTION)
    near = pf.harmonic_receptance(track, v, 3, omega0=8.3e-14).value
    zero = pf.harmonic_receptance(track, v, 3, omega0=0.0).value
    assert np.abs(near - zero).max() < 2e-14 * np.abs(zero).max()


@pytest.mark.parametrize('speed, omega0, measured', [
    (80 * KMH, 2 * math.pi * 80 * KMH / 6.0 / 60, 3.1e-10),   # a Bloch group at mu = 1/60
    (0.0, 2 * math.pi * 0.05, 3.6e-10)])                       # the PM row's first 0.05 Hz
def test_a_small_load_frequency_takes_the_panels_of_omega0_zero(track, speed, omega0, measured):
    """The dynamic wavenumbers (m w^2 / EI)^(1/4), which go to 0 with omega0, once set the
    initial panel width: 1029 initial panels at mu = 1/60 at 80 km/h (15615 nodes) and 1144 at
    0.05 Hz standing (17340 nodes, the roughness table's phase-modification row), against 59
    at omega0 = 0. They are no feature of the integrand: on the 59 panels of omega0 = 0 the
    receptances have the same error against a tight quadrature (measured 3.1e-10 and 3.6e-10
    of max |H|, both layouts alike) in the nodes of omega0 = 0 (1095 and 1065)."""
    from fst_ros.track.cross import offset_receptances
    settings = pf.QuadratureSettings()
    assert (pf.quadrature_layout(track, speed, omega0, 3, settings)[1].size
            == pf.quadrature_layout(track, speed, 0.0, 3, settings)[1].size)
    zero = offset_receptances(track, speed, 3, [0.0, -2.5], omega0=0.0, band=2)
    res = offset_receptances(track, speed, 3, [0.0, -2.5], omega0=omega0, band=2)
    tight = offset_receptances(track, speed, 3, [0.0, -2.5], omega0=omega0, band=2,
                               settings=pf.QuadratureSettings(rtol=1e-11, max_nodes=10 ** 6))
    assert res.converged and res.n_nodes <= 1.1 * zero.n_nodes
    err = np.abs(res.value - tight.value).max() / np.abs(tight.value).max()
    assert err < min(res.rel_error, 3 * measured)
