"""Building blocks: Gauss-Kronrod rule, real-line map, free waves, exact unit means."""
import math
import tracemalloc

import numpy as np
import pytest
from scipy import integrate

from fst_ros.track import quadrature as q
from fst_ros.track.params import TrackParams
from fst_ros.track.periodic_fourier import wave_means
from fst_ros.track.waves import diagonal_terms, wave_reference, wave_roots


def test_kronrod_exact_to_degree_22_gauss_to_13():
    for deg in range(0, 24, 2):
        exact = 2.0 / (deg + 1)
        k = np.sum(q.W_KRONROD * q.NODES ** deg)
        g = np.sum(q.W_GAUSS * q.NODES ** deg)
        if deg <= 22:
            assert k == pytest.approx(exact, rel=1e-14)
        if deg <= 13:
            assert g == pytest.approx(exact, rel=1e-14)
    # and the Gauss rule is not exact beyond: the error estimate |K - G| is informative
    assert abs(np.sum(q.W_GAUSS * q.NODES ** 14) - 2.0 / 15) > 1e-6


def test_map_round_trip():
    xi = np.array([-1e3, -2.5, 0.0, 1e-3, 7.0, 1e4])
    assert np.allclose(q.xi_of_t(q.t_of_xi(xi, 3.0), 3.0), xi, rtol=1e-12, atol=1e-14)


def test_adaptive_integral_of_lorentzian_and_tail():
    """A narrow resonance far from the breakpoints and an algebraic tail, against closed forms."""
    width, centre = 1e-3, 3.3

    def f(xi):
        return np.stack([width / ((xi - centre) ** 2 + width ** 2), 1.0 / (1.0 + xi ** 4)], -1)

    def norm(err, value):
        return err.max(axis=1) / np.abs(value).max()

    res = q.integrate_real_line(q.pointwise(f), np.linspace(-10, 10, 81), scale=10.0,
                                tol=1e-10, error_norm=norm)
    assert res.converged
    assert res.value[0] == pytest.approx(math.pi, rel=1e-9)
    assert res.value[1] == pytest.approx(math.pi / math.sqrt(2.0), rel=1e-9)


def test_a_panel_norm_keeps_one_error_per_panel_with_the_same_result():
    """relative_max_norm (a PanelNorm) stores each panel's largest |K15 - G7| when the panel
    is evaluated and divides by the current max |value| at every step: exactly the quadrature
    of the full error arrays passed to the same norm as a plain function."""
    width, centre = 1e-3, 3.3
    cols = 1.0 + 0.1 * np.arange(40)

    def f(xi):
        lor = width / ((xi - centre) ** 2 + width ** 2)
        return lor[:, None] * cols + (1.0 / (1.0 + xi ** 4))[:, None] * cols[::-1]

    kw = dict(scale=10.0, tol=1e-10)
    res = q.integrate_real_line(q.pointwise(f), np.linspace(-10, 10, 81),
                                error_norm=q.relative_max_norm, **kw)
    full = q.integrate_real_line(q.pointwise(f), np.linspace(-10, 10, 81),
                                 error_norm=lambda err, value: q.relative_max_norm(err, value),
                                 **kw)
    assert res.converged and res.n_panels > 100              # it did refine
    assert np.array_equal(res.value, full.value)
    assert (res.error, res.n_panels, res.n_nodes) == (full.error, full.n_panels, full.n_nodes)
    want = math.pi * cols + math.pi / math.sqrt(2.0) * cols[::-1]
    assert np.abs(res.value - want).max() < 1e-9 * want.max()


def test_the_quadrature_holds_its_panel_sums_about_twice_not_errors_and_copies():
    """Many outputs (2000) on 1000 panels: the pass holds the Kronrod sums of the panels, twice
    at a refinement step, one error per panel and a batch (measured peak 2.1 x the final
    sums); the per-output errors and the copies at every step took 4.1 x."""
    a = np.linspace(0.0, 4.0, 2000)
    width = 1e-3

    def panel_func(xi, wk, wg):
        k = np.zeros((xi.shape[0], a.size))
        g = np.zeros_like(k)
        for j in range(xi.shape[1]):
            x = xi[:, j, None]
            f = np.exp(-x * x) * np.cos(x * a) + width / ((x - 0.3) ** 2 + width ** 2)
            k += wk[:, j, None] * f
            g += wg[:, j, None] * f
        return k, g

    tracemalloc.start()
    try:
        res = q.integrate_real_line(panel_func, np.linspace(-6, 6, 1001), scale=6.0, tol=1e-10,
                                    error_norm=q.relative_max_norm)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert res.converged and res.n_panels > 1008             # refined near the resonance
    want = math.sqrt(math.pi) * np.exp(-a ** 2 / 4) + math.pi
    assert np.abs(res.value - want).max() < 1e-12 * want.max()
    stored = res.n_panels * a.size * 8
    assert peak < 2.5 * stored


@pytest.mark.parametrize('EI2', [0.0, 1430e6])
@pytest.mark.parametrize('f_hz', [0.0, 19.0, 250.0])
def test_free_waves_solve_the_beam_equations(EI2, f_hz):
    track = TrackParams.reference().replace(EI2=EI2)
    omega = np.array([2 * math.pi * f_hz])
    lam, u = wave_roots(track, omega)
    K1, a1, a2 = diagonal_terms(track, omega)
    l4 = lam[0] ** 4
    rail = track.EI1 * l4 * u[0, 0] + a1 * u[0, 0] - K1 * u[0, 1]
    slab = track.EI2 * l4 * u[0, 1] + a2 * u[0, 1] - K1 * u[0, 0]
    scale = np.abs(track.EI1 * l4).max() + abs(K1[0])
    assert np.abs(rail).max() < 1e-11 * scale
    assert np.abs(slab).max() < 1e-11 * scale * (1 if EI2 else 1)
    assert np.allclose(np.abs(u[0]).max(axis=0), 1.0)
    assert lam.shape[-1] == (8 if EI2 else 4)
    # waves come in +- pairs: as many grow as decay
    assert (lam.real > 0).sum() == (lam.real < 0).sum()


def test_wave_means_match_numerical_quadrature():
    track = TrackParams.reference()
    lam, _ = wave_roots(track, np.array([2 * math.pi * 30.0]))
    xi = np.array([0.37])
    p = np.array([-3, 0, 2])
    E = wave_means(lam, xi, p, track.L)[0]
    xref = wave_reference(lam[0], track.L)
    for i, pp in enumerate(p):
        for j in range(lam.shape[1]):
            def g(x, part):
                val = np.exp(lam[0, j] * (x - xref[j]) + 1j * (xi[0] - 2 * math.pi * pp / 6) * x)
                return val.real if part == 0 else val.imag
            re = integrate.quad(g, 0, 6, args=(0,), limit=200)[0] / 6
            im = integrate.quad(g, 0, 6, args=(1,), limit=200)[0] / 6
            assert E[i, j] == pytest.approx(re + 1j * im, rel=1e-9, abs=1e-13)


def test_wave_means_removable_singularity():
    """lam + i gamma -> 0: the mean tends to 1 (the wave is constant on the unit)."""
    xi = np.array([0.5])
    for eps in (1e-3, 1e-7, 1e-11):
        lam = np.array([[-1j * 0.5 - eps]])
        E = wave_means(lam, xi, np.array([0]), 6.0)
        assert E[0, 0, 0] == pytest.approx(-np.expm1(-eps * 6) / (eps * 6), rel=1e-12)
