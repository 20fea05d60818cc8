"""Roughness profiles: CSV input and its errors, band-limited interpolation, wheel polygon."""
import math
import tracemalloc

import numpy as np
import pytest

from fst_ros.roughness import profile as profile_module
from fst_ros.roughness.profile import (HarmonicComponents, ProfileError, RoughnessProfile,
                                       WheelPolygon, harmonic_components, read_profile_csv)

L, N = 8.0, 256                      # period (m), samples
DX = L / N
# a band-limited sum of cosines: wavelengths 8, 2, 0.5, 0.25 m (all DFT lines, < Nyquist)
AMP = np.array([2e-4, 5e-5, 1e-5, 3e-6])
K = 2 * np.pi * np.array([1, 4, 16, 32]) / L
PHASE = np.array([0.3, -1.1, 2.0, 0.7])


def cosines(x, nu=0):
    arg = np.multiply.outer(np.asarray(x, dtype=float), K) + PHASE
    d = {0: np.cos(arg), 1: -np.sin(arg), 2: -np.cos(arg)}[nu]
    return (d * AMP * K ** nu).sum(axis=-1)


@pytest.fixture
def profile():
    x0 = 1.25
    return RoughnessProfile(x0=x0, dx=DX, r=cosines(x0 + DX * np.arange(N)), name='test')


def write(tmp_path, body, name='profile.csv'):
    path = tmp_path / name
    path.write_text(body)
    return path


def good_rows(n=20, dx=0.01, r=1e-6):
    return ''.join(f'{i * dx!r},{r * math.sin(i)!r}\n' for i in range(n))


def test_csv_round_trip(tmp_path, profile):
    path = profile.to_csv(tmp_path / 'p.csv')
    back = read_profile_csv(path)
    np.testing.assert_array_equal(back.r, profile.r)
    np.testing.assert_array_equal(back.x, profile.x)
    assert back.x0 == profile.x0 and back.dx == pytest.approx(profile.dx, rel=1e-14)
    assert back.name == 'p'


def test_csv_comments_and_blank_lines(tmp_path):
    path = write(tmp_path, '# measured 2024\n\nchainage_m, roughness_m\n# note\n'
                 + good_rows(20))
    assert read_profile_csv(path).r.size == 20


@pytest.mark.parametrize('body, message', [
    ('chainage_m,roughness_m\n' + good_rows(5) + '0.05,nan\n',
     r'^profile.csv line 7: roughness \'nan\' is not finite$'),
    ('chainage_m,roughness_m\n0.0,1e-6\n0.01,1e-6\n0.005,1e-6\n',
     r'^profile.csv line 4: chainage 0.005 m is not above the previous 0.01 m$'),
    ('chainage_m,roughness_m\n0.0,1e-6\n3.5,1e-6\n3.5,2e-6\n',
     r'^profile.csv line 4: chainage 3.5 m is not above the previous 3.5 m$'),
    ('chainage_m,roughness_m\n' + good_rows(10) + '0.103,1e-6\n' + '0.113,1e-6\n',
     r'^profile.csv line 12: spacing varies by 30 % \(0.013 m against 0.01 m\): resample '
     r'the profile to a uniform spacing'),
    ('chainage_m,roughness_m\n' + good_rows(10),
     r'^profile.csv: 10 samples, at least 16 needed$'),
    (good_rows(20), r"^profile.csv line 1: expected the header 'chainage_m,roughness_m', "
                    r"got '0.0,0.0'$"),
    ('chainage_m,roughness_m\n0.0,1e-6\n0.01,abc\n',
     r"^profile.csv line 3: roughness 'abc' is not a number$"),
    ('chainage_m,roughness_m\n0.0,1e-6\n0.01,1e-6,3\n',
     r'^profile.csv line 3: expected 2 comma-separated numbers \(chainage_m,roughness_m\), '
     r'got 3 fields$'),
    ('chainage_m,roughness_m\n' + ''.join(f'{i * 0.01},{0.012 * (i % 3)}\n'
                                          for i in range(20)),
     r'^profile.csv line 3: roughness 0.012 m: roughness must be in metres '
     r'\(\|r\| < 0.01 m\)$'),
    ('', r"^profile.csv: empty file, expected the header 'chainage_m,roughness_m'$"),
])
def test_bad_csv(tmp_path, body, message):
    with pytest.raises(ProfileError, match=message) as info:
        read_profile_csv(write(tmp_path, body))
    assert '\n' not in str(info.value)


def test_missing_file(tmp_path):
    with pytest.raises(ProfileError, match=r'^nothere.csv: no such file'):
        read_profile_csv(tmp_path / 'nothere.csv')


def test_interpolation_exact_at_samples(profile):
    np.testing.assert_allclose(profile.evaluate(profile.x), profile.r, rtol=0,
                               atol=1e-13 * np.abs(profile.r).max())
    # random samples (not band-limited below Nyquist) are reproduced too, odd N as well
    rng = np.random.default_rng(0)
    for n in (64, 65):
        p = RoughnessProfile(x0=-3.0, dx=0.02, r=rng.normal(0, 1e-5, n))
        np.testing.assert_allclose(p.evaluate(p.x), p.r, rtol=0, atol=1e-18)


def test_interpolation_exact_between_samples(profile):
    rng = np.random.default_rng(1)
    x = profile.x0 + rng.uniform(-L, 2 * L, 500)       # includes the periodic repeats
    for nu, rtol in ((0, 1e-12), (1, 1e-9), (2, 1e-9)):
        want = cosines(x, nu)
        got = profile.evaluate(x, nu)
        assert np.max(np.abs(got - want)) <= rtol * np.max(np.abs(want)), nu
    assert isinstance(profile.evaluate(2.0), float)
    with pytest.raises(ProfileError, match='nu=3'):
        profile.evaluate(2.0, nu=3)


def test_fourier_coefficients_form(profile):
    k, R = profile.fourier_coefficients()
    assert k[1] == pytest.approx(2 * np.pi / L, rel=1e-15)
    x = np.linspace(0, 3, 11)
    direct = (R[None, :] * np.exp(1j * np.multiply.outer(x, k))).sum(axis=1).real
    np.testing.assert_allclose(direct, cosines(x), rtol=0, atol=1e-12 * AMP.sum())
    # the lines of the cosines: R_q = a e^{i phase}
    q = np.round(K * L / (2 * np.pi)).astype(int)
    np.testing.assert_allclose(R[q], AMP * np.exp(1j * PHASE), rtol=1e-12)
    comps = harmonic_components(profile)
    np.testing.assert_allclose(comps.k, K, rtol=1e-14)
    np.testing.assert_allclose(comps.amplitude, AMP, rtol=1e-9)


def test_linear_interpolation_is_the_wrong_model(profile):
    # at mid-samples, linear interpolation errs by about (k dx)^2 / 8 of each cosine; the
    # band-limited interpolation is exact to rounding
    xm = profile.x[:-1] + DX / 2
    lin = np.interp(xm, profile.x, profile.r)
    err_lin = np.max(np.abs(lin - cosines(xm)))
    err_trig = np.max(np.abs(profile.evaluate(xm) - cosines(xm)))
    assert err_lin > 1e-8
    assert err_trig < 1e-6 * err_lin
    # the second derivative of the linear interpolant is a train of impulses: at a sample
    # its second difference of step h < dx is (slope jump) / h, unbounded as h -> 0, while
    # that of the band-limited interpolant converges to the analytic r''
    xs = profile.x[100]
    want = cosines(xs, 2)

    def second_difference(f, h):
        return (f(xs + h) - 2 * f(xs) + f(xs - h)) / h ** 2

    def linear(x):
        return np.interp(x, profile.x, profile.r)

    lin = [second_difference(linear, h) for h in (1e-3, 1e-5)]
    trig = [second_difference(profile.evaluate, h) for h in (1e-3, 1e-5)]
    jump = (profile.r[101] - 2 * profile.r[100] + profile.r[99]) / DX
    assert lin[0] == pytest.approx(jump / 1e-3, rel=1e-6)
    assert lin[1] == pytest.approx(jump / 1e-5, rel=1e-4)     # 100 times larger
    assert abs(lin[1]) > 100 * abs(want)
    assert trig[0] == pytest.approx(want, rel=2e-4)   # truncation (k h)^2 / 12
    assert profile.evaluate(xs, nu=2) == pytest.approx(want, rel=1e-9)


def test_band_limited_removes_out_of_band_exactly(profile):
    kept = profile.band_limited(0.4, 3.0)        # keeps only the 2 m and 0.5 m lines
    x = np.linspace(0.0, 8.0, 97)
    want = (AMP[1:3] * np.cos(np.multiply.outer(x, K[1:3]) + PHASE[1:3])).sum(axis=1)
    np.testing.assert_allclose(kept.evaluate(x), want, rtol=0, atol=1e-13 * AMP.sum())
    X = np.fft.rfft(kept.r)
    assert np.count_nonzero(np.abs(X) > 1e-15 * np.abs(X).max()) == 2
    with pytest.raises(ProfileError, match=r'lambda_min 0.05 m is below the Nyquist '
                                           r'wavelength 2 dx = 0.0625 m'):
        profile.band_limited(0.05, 3.0)


def test_detrended_removes_trend_and_tapers():
    x = np.arange(100) * 0.1
    p = RoughnessProfile(x0=0.0, dx=0.1, r=1e-4 + 2e-5 * x + 1e-6 * np.sin(x))
    d = p.detrended()
    assert abs(np.polyfit(x, d.r, 1)[0]) < 1e-9 and abs(d.r.mean()) < 1e-12
    t = p.detrended(taper_length=2.0)
    assert t.r[0] == 0.0 and abs(t.r[-1]) < 1e-7
    with pytest.raises(ProfileError, match='more than half'):
        p.detrended(taper_length=6.0)


def test_wheel_polygon_by_hand():
    poly = WheelPolygon(order=20, amplitude=1e-5, wheel_radius=0.46)
    # wavelength 2 pi 0.46 / 20 = 0.14451 m; at 80 km/h (22.222 m/s): 153.78 Hz
    assert poly.wavelength == pytest.approx(2 * math.pi * 0.46 / 20, rel=1e-15)
    assert poly.wavelength == pytest.approx(0.144513, rel=1e-5)
    assert poly.frequency(80 / 3.6) == pytest.approx((80 / 3.6) / 0.144513, rel=1e-5)
    assert poly.frequency(80 / 3.6) == pytest.approx(153.77, abs=0.01)
    s = np.array([0.0, poly.wavelength / 4, poly.wavelength / 2])
    np.testing.assert_allclose(poly.evaluate(s), [1e-5, 0.0, -1e-5], atol=1e-20)
    kap = 20 / 0.46
    np.testing.assert_allclose(poly.evaluate(s, 1), [0.0, -1e-5 * kap, 0.0], atol=1e-18)
    np.testing.assert_allclose(poly.evaluate(s, 2), [-1e-5 * kap ** 2, 0.0, 1e-5 * kap ** 2],
                               atol=1e-15)
    with pytest.raises(ProfileError, match='order'):
        WheelPolygon(order=0, amplitude=1e-5)


def _random_components(n_lines, seed=3):
    rng = np.random.default_rng(seed)
    return HarmonicComponents(k=rng.uniform(2 * np.pi / 4.0, 2 * np.pi / 0.1, n_lines),
                              amplitude=rng.uniform(0.0, 1e-5, n_lines),
                              phase=rng.uniform(0.0, 2 * np.pi, n_lines))


def test_harmonic_components_evaluate_in_blocks_bit_for_bit(monkeypatch):
    """Blocks of points give exactly the values of all points at once (each point's sum over
    the lines is one row either way), for every derivative and any shape of x."""
    comps = _random_components(300)
    x = np.random.default_rng(4).uniform(-20.0, 380.0, (7, 13))
    whole = [comps.evaluate(x, nu) for nu in (0, 1, 2)]
    assert whole[0].shape == (7, 13)
    monkeypatch.setattr(profile_module, '_CHUNK_ELEMENTS', 5 * 300 + 17)   # 5 points a block
    for nu in (0, 1, 2):
        assert np.array_equal(comps.evaluate(x, nu), whole[nu])
    # by hand at one point, and a scalar stays a scalar
    x0 = 3.7
    want = np.sum(comps.amplitude * np.cos(comps.k * x0 + comps.phase))
    assert comps.evaluate(x0) == pytest.approx(want, rel=1e-12, abs=1e-20)
    assert np.ndim(comps.evaluate(x0)) == 0
    with pytest.raises(ProfileError, match='nu=3'):
        comps.evaluate(x, nu=3)


def test_harmonic_components_evaluate_in_bounded_memory():
    """4000 points x 2500 lines: one (points x lines) float64 array is 80 MB and the
    evaluation all at once peaked at 320 MB (measured); in blocks of _CHUNK_ELEMENTS, formed
    in place, the peak is one block (measured 16.2 MB for a 16 MB block)."""
    comps = _random_components(2500)
    x = np.linspace(0.0, 360.0, 4000)
    tracemalloc.start()
    try:
        r = comps.evaluate(x, nu=2)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    block = profile_module._CHUNK_ELEMENTS * 8
    assert peak < 2 * block + 2 * x.nbytes
    assert r.shape == x.shape and np.all(np.isfinite(r))
