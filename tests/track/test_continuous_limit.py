"""Continuous slab (no joints): closed form by residues, and both solvers reproduce it."""
import math

import numpy as np
import pytest
from scipy import integrate

from fst_ros.track import continuous, periodic_fourier as pf, stationary
from fst_ros.track.params import TrackParams

KMH = 1 / 3.6
CASES = [(0.0, 0.0), (0.0, 20.0), (80 * KMH, 0.0), (40 * KMH, 20.0), (300 * KMH, 30.0),
         (400 * KMH, 5.0)]


@pytest.fixture(scope='module')
def track():
    return TrackParams.reference().replace(slab_joints='continuous')


def _direct_integral(track, r, omega0, speed, component):
    """The wavenumber integral by adaptive quadrature (independent of the residue sums)."""
    def integrand(k, part):
        W = omega0 + speed * k
        K1 = track.k1 + 1j * W * track.c1
        K2 = track.k2 + 1j * W * track.c2
        d1 = track.EI1 * k ** 4 + K1 - track.m1 * W ** 2
        d2 = track.EI2 * k ** 4 + K1 + K2 - track.m2 * W ** 2
        num = d2 if component == 'rail' else K1
        val = num / (d1 * d2 - K1 ** 2) * np.exp(-1j * k * r) / (2 * math.pi)
        return val.real if part == 0 else val.imag
    parts = [integrate.quad(integrand, -np.inf, np.inf, args=(p,), epsabs=1e-16,
                            epsrel=1e-11, limit=2000)[0] for p in (0, 1)]
    return parts[0] + 1j * parts[1]


@pytest.mark.parametrize('speed, f_hz', CASES)
@pytest.mark.parametrize('component', ['rail', 'slab'])
def test_residues_equal_the_wavenumber_integral(track, speed, f_hz, component):
    for r in (0.0, 1.7, -2.4):
        g = continuous.point_receptance(track, r, omega0=2 * math.pi * f_hz, speed=speed,
                                        component=component)
        ref = _direct_integral(track, r, 2 * math.pi * f_hz, speed, component)
        assert abs(g - ref) <= 1e-8 * abs(ref)


@pytest.mark.parametrize('speed, f_hz', CASES)
@pytest.mark.parametrize('component', ['rail', 'slab'])
def test_periodic_fourier_continuous_option_equals_closed_form(track, speed, f_hz, component):
    w0 = 2 * math.pi * f_hz
    for offset in (0.0, 1.3, -2.0):
        res = pf.moving_load_response(track, speed, w0, [0.0, 1.0, 4.5], component=component,
                                      offset=offset)
        g = continuous.point_receptance(track, offset, omega0=w0, speed=speed,
                                        component=component)
        assert res.converged
        # no joints: the response does not depend on where the load is in the unit
        assert np.abs(res.value - g).max() <= 1e-5 * abs(g)


@pytest.mark.noble_smoke
def test_harmonic_receptance_of_continuous_track_is_diagonal(track):
    S, v = 4, 60 * KMH
    H = pf.harmonic_receptance(track, v, S, outputs=(('rail', 0.0), ('slab', 0.5))).value
    for k, (comp, d) in enumerate((('rail', 0.0), ('slab', 0.5))):
        diag = np.array([continuous.point_receptance(track, d, omega0=2 * math.pi * n * v / 6,
                                                     speed=v, component=comp)
                         for n in range(-S, S + 1)])
        assert np.allclose(np.diag(H[k]), diag, rtol=1e-5, atol=0)
        off = H[k] - np.diag(np.diag(H[k]))
        assert np.abs(off).max() < 1e-9 * np.abs(diag).max()


@pytest.mark.parametrize('f_hz', [0.0, 5.0, 19.0, 100.0, 500.0])
def test_stationary_model_continuous_option_equals_closed_form(track, f_hz):
    w = 2 * math.pi * f_hz
    model = stationary.StationaryModel(track, w)
    for x0, x in ((0.0, 0.0), (2.0, 2.0), (1.0, 3.5), (5.0, 0.5)):
        ref = continuous.point_receptance(track, x - x0, omega0=w)
        assert abs(model.receptance(x0, x) - ref) <= 1e-9 * abs(ref)


def test_slab_as_mass_layer_has_no_joint_effect():
    """EI2 = 0: the slab is a mass layer, joints cannot matter; equals the uniform closed form."""
    base = TrackParams.reference().replace(EI2=0.0)
    s = np.linspace(0, 6, 9)
    for speed, f_hz in ((0.0, 0.0), (80 * KMH, 20.0)):
        w0 = 2 * math.pi * f_hz
        free = pf.moving_load_response(base, speed, w0, s).value
        g = continuous.point_receptance(base, 0.0, omega0=w0, speed=speed)
        assert np.abs(free - g).max() <= 1e-5 * abs(g)
