"""The roughness coupling in the frequency domain: Bloch shift identity, closed forms on the
jointless track (single wavelength, the car, the force PSD), profile inputs, bad input.

Measured figures the tolerances guard (reference track, 60-80 km/h):
shift identity 1.1e-13 (one wheelset) and 7.4e-9 (the car's offsets, Filon panels at the
quadrature tolerance); jointless single wavelength 3.8e-13 of |F|; jointless PSD 2.4e-13;
the car on jointless track 5.8e-11; a record against the periodic profile
after the entry transient 2.0e-4 (see each test).
"""
import dataclasses
import math

from pathlib import Path

import numpy as np
import pytest

from fst_ros.roughness import bloch
from fst_ros.roughness.force_spectrum import force_psd, third_octave_levels
from fst_ros.roughness.profile import HarmonicComponents, RoughnessProfile
from fst_ros.roughness.response import roughness_response
from fst_ros.roughness.spectra import generate_profile, spectrum
from fst_ros.track import continuous
from fst_ros.track.params import TrackParams
from fst_ros.vehicle.params import TrainParams, VehicleParams
from fst_ros.vehicle.train import VehicleModel

REPO = Path(__file__).resolve().parents[2]
V60 = 60 / 3.6
V80 = 80 / 3.6


@pytest.fixture(scope='module')
def track():
    return TrackParams.reference()


@pytest.fixture(scope='module')
def jointless(track):
    return dataclasses.replace(track, slab_joints='continuous')


@pytest.fixture(scope='module')
def car():
    return TrainParams.from_yaml(REPO / 'config' / 'train_reference.yaml')


def _line(wavelength, amplitude=1e-4, phase=0.0):
    return HarmonicComponents(k=np.array([2 * math.pi / wavelength]),
                              amplitude=np.array([amplitude]), phase=np.array([phase]))


def test_bloch_parameter_splits_wavenumbers():
    L = 6.0
    mu, m = bloch.bloch_parameter(2 * math.pi / np.array([0.8, 2.5, 6.0, 12.0]), L)
    assert np.allclose(mu, [0.5, 0.4, 0.0, 0.5], atol=1e-12)
    assert list(m) == [7, 2, 1, 0]
    with pytest.raises(ValueError, match=r'\[0, 1\)'):
        bloch.bloch_receptance(TrackParams.reference(), V60, 1.0, 2, [0.0])


def test_shift_of_mu_by_one_only_shifts_the_harmonic_indices(track, car):
    """H(v, mu + 1)[p, n] = H(v, mu)[p + 1, n + 1], computed independently (measured 4.8e-11
    for one wheelset, 1.0e-9 for the car's cross-receptances, within the quadrature errors
    of about 4e-7; 1.1e-13 and 7.4e-9 when small omega0 had the over-fine initial panels)."""
    H0 = bloch.bloch_receptance(track, V60, 0.3, 6, [0.0]).value[0, 0]
    H1 = bloch.bloch_receptance(track, V60, 0.3, 6, [0.0], centre=1).value[0, 0]
    assert bloch.shift_identity_error(H0, H1) < 1.5e-10
    offsets = VehicleModel.from_params(car).offsets
    H0 = bloch.bloch_receptance(track, V60, 0.3, 6, offsets, band=8).value
    H1 = bloch.bloch_receptance(track, V60, 0.3, 6, offsets, centre=1, band=8).value
    assert bloch.shift_identity_error(H0, H1) < 3e-9
    # and the identity is not trivially satisfied: mu and mu + 1/2 differ
    Hh = bloch.bloch_receptance(track, V60, 0.8, 6, [0.0]).value[0, 0]
    assert bloch.shift_identity_error(H0[0, 0], Hh) > 1e-2


@pytest.mark.parametrize('wavelength', [0.8, 2.5])
@pytest.mark.parametrize('kH', [None, 1.4e9])
def test_jointless_single_wavelength_is_the_closed_form(jointless, wavelength, kH):
    """F = R / (1/V - alpha_r + 1/kH) = -R / (alpha_w + alpha_r + 1/kH): measured 3.8e-13."""
    veh = dataclasses.replace(VehicleParams.reference(), kH=kH)
    model = VehicleModel.from_params(veh)
    k = 2 * math.pi / wavelength
    res = roughness_response(jointless, veh, V80, _line(wavelength, 1e-4, 0.3), joint=1.7)
    w0 = k * V80
    alpha_r = continuous.point_receptance(jointless, 0.0, omega0=w0, speed=V80)
    alpha_w = -1.0 / model.contact_stiffness([w0])[0, 0, 0]
    F = -1e-4 * np.exp(0.3j) / (alpha_w + alpha_r + (0.0 if kH is None else 1.0 / kH))
    expected = (F * np.exp(1j * k * res.x)).real
    assert np.abs(res.force[0] - expected).max() < 1e-11 * abs(F)
    # the rail and the wheelset: Z = Y + r + F/kH
    gap = res.wheelset[0] - res.rail[0] - res.roughness[0]
    contact = 0.0 if kH is None else res.force[0] / kH
    assert np.abs(gap - contact).max() < 1e-12 * np.abs(res.wheelset[0]).max()


def test_the_car_on_jointless_track_is_the_coupled_closed_form(jointless, car):
    """F = (I - V A)^-1 V r with A_ij = alpha(x_i - x_j): the wheelsets interact through the
    track (measured 5.8e-11 of max |F|: the offsets' Filon panels at the quadrature
    tolerance)."""
    model = VehicleModel.from_params(car)
    lam = 2.5
    k = 2 * math.pi / lam
    res = roughness_response(jointless, car, V80, _line(lam), x=np.linspace(0, 6, 97))
    w0 = k * V80
    a = model.offsets
    A = continuous.point_receptance(jointless, a[:, None] - a[None, :], omega0=w0, speed=V80)
    V = model.contact_stiffness([w0])[0]
    r = 1e-4 * np.exp(1j * k * a)
    F = np.linalg.solve(np.eye(a.size) - V @ A, V @ r)
    expected = (F[:, None] * np.exp(1j * k * res.x)[None, :]).real
    assert np.abs(res.force - expected).max() < 2e-10 * np.abs(F).max()
    # the two axles of a bogie do not see the same force (they interact through the track)
    assert abs(abs(F[0]) / abs(F[1]) - 1) > 0.05


def test_jointless_force_psd_is_the_closed_form(jointless):
    """S_F = S_rr / |alpha_w + alpha_r + 1/kH|^2 per frequency (measured 2.4e-13)."""
    veh = VehicleParams.reference()
    model = VehicleModel.from_params(veh)
    sp = spectrum('iso3095')
    fs = force_psd(jointless, veh, V60, sp, lambda_min=0.2, lambda_max=4.0, n_mu=4)
    sel = fs.psd[0] > 0
    assert sel.sum() > 50
    w = 2 * math.pi * fs.f[sel]
    alpha_r = np.array([continuous.point_receptance(jointless, 0.0, omega0=wi, speed=V60)
                        for wi in w])
    V = model.contact_stiffness(w)[:, 0, 0]
    closed = sp.psd(w / V60) / np.abs(1 / V - alpha_r) ** 2 * 2 * math.pi / V60
    assert np.abs(fs.psd[0][sel] / closed - 1).max() < 1e-11
    # rms = sqrt(integral of the PSD); third octaves hold all of it
    centres, levels = fs.third_octaves()
    total = np.sum(10 ** (levels[0][np.isfinite(levels[0])] / 10))
    assert math.isclose(math.sqrt(total), fs.rms()[0], rel_tol=1e-12)


def test_third_octave_levels_by_hand():
    f = np.array([9.0, 10.0, 11.0, 100.0])
    c, lv = third_octave_levels(f, np.array([1.0, 1.0, 2.0, 100.0]), f_lo=10.0, f_hi=100.0)
    assert np.allclose(c[[0, -1]], [10.0, 100.0])
    # 10 Hz band: 8.91-11.22 Hz holds 9, 10 and 11 Hz (power 4 N^2): 6.02 dB re 1 N
    assert math.isclose(lv[0], 10 * math.log10(4.0), rel_tol=1e-12)
    assert math.isclose(lv[-1], 20.0, rel_tol=1e-12)
    assert np.isneginf(lv[1:-1]).all()


def test_standing_train_gets_no_roughness_force(track):
    res = roughness_response(track, VehicleParams.reference(), 0.0, _line(0.8))
    assert np.all(res.force == 0.0)
    assert np.allclose(res.total_force, res.static_loads[:, None])


def test_sampled_periodic_profile_equals_its_components(track):
    """A generated profile, as samples (taken periodic) or as cosines: the same force."""
    prof = generate_profile(spectrum('iso3095'), 12.0, 0.02, lambda_min=0.25,
                            lambda_max=0.4, seed=3)
    veh = VehicleParams.reference()
    x = np.linspace(0.0, 12.0, 301)
    a = roughness_response(track, veh, V60, prof, x=x, lambda_min=0.25, lambda_max=0.4)
    samples = RoughnessProfile(x0=prof.x0, dx=prof.dx, r=prof.r)
    b = roughness_response(track, veh, V60, samples, x=x, periodic=True, lambda_min=0.25,
                           lambda_max=0.4)
    assert np.abs(a.force - b.force).max() < 1e-9 * np.abs(a.force).max()
    assert a.dynamic_rms()[0] > 100.0


def test_sampled_profile_is_zero_outside_its_span(track):
    """A non-periodic record of four periods of a periodic profile, every line of its
    spectrum kept: 30 m into the record (the entry transient decayed) the force equals the
    periodic profile's within the record's sinc tails (measured 2.0e-4 of max |F|); before the record the rail is smooth."""
    prof = generate_profile(spectrum('iso3095'), 12.0, 0.1, lambda_min=0.25,
                            lambda_max=0.4, seed=5)
    veh = VehicleParams.reference()
    long = RoughnessProfile(x0=0.0, dx=prof.dx, r=np.tile(prof.r, 4))
    x = np.linspace(30.0, 42.0, 241)
    a = roughness_response(track, veh, V60, long, x=x, periodic=False, lambda_min=0.2,
                           lambda_max=1e3)
    b = roughness_response(track, veh, V60, prof, x=x, lambda_min=0.25, lambda_max=0.4)
    scale = np.abs(b.force).max()
    assert np.abs(a.force - b.force).max() < 6e-4 * scale
    # at the samples the roughness is the record's; between them the record's band-limited
    # (sinc) interpolant has the tails of its ends (4e-4 here), the periodic one none
    on = slice(0, None, 2)
    assert np.abs(a.roughness[:, on] - b.roughness[:, on]).max() < 1e-9 * np.abs(b.roughness).max()
    # the approach: 40 m of smooth rail before the record in its analysis period (without
    # lead_in these chainages are refused: the lines would give the wrapped answer)
    before = roughness_response(track, veh, V60, long, x=np.linspace(-40.0, -30.0, 51),
                                periodic=False, lambda_min=0.2, lambda_max=1e3, lead_in=40.0)
    assert np.abs(before.force).max() < 1e-3 * scale


def test_bad_inputs_are_refused(track):
    veh = VehicleParams.reference()
    with pytest.raises(ValueError, match='speed'):
        roughness_response(track, veh, math.nan, _line(0.8))
    prof = RoughnessProfile(x0=0.0, dx=0.1, r=np.zeros(64))
    with pytest.raises(ValueError, match='Nyquist'):
        roughness_response(track, veh, V60, prof, lambda_min=0.1)
    with pytest.raises(ValueError, match='uniformly spaced'):
        roughness_response(track, veh, V60, (np.array([0.0, 0.1, 0.3]), np.zeros(3)))
    with pytest.raises(ValueError, match='whole number of slabs'):
        roughness_response(track, veh, V60, prof, periodic=True, lambda_min=0.2)
    with pytest.raises(TypeError, match='profile must be'):
        roughness_response(track, veh, V60, [0.0, 1.0])


def test_wheel_polygon_is_a_line_at_its_own_wheelset(jointless, track, car):
    """A polygonal wheel of the half vehicle is the rail line of its wavelength (to
    round-off); on the car only the polygonal wheelset is excited directly, the others
    through the track, and the jointless closed form with r at one wheelset holds (measured
    5.2e-10 of max |F|: the Filon offsets at the quadrature tolerance)."""
    from fst_ros.roughness.profile import WheelPolygon
    from fst_ros.roughness.response import polygon_response
    poly = WheelPolygon(order=12, amplitude=5e-5, wheel_radius=0.46, phase=0.4)
    veh = VehicleParams.reference()
    x = np.linspace(0.0, 6.0, 121)
    a = polygon_response(track, veh, V60, poly, x=x)
    b = roughness_response(track, veh, V60, _line(poly.wavelength, 5e-5, 0.4), x=x,
                           lambda_min=0.05)
    assert np.abs(a.force - b.force).max() < 1e-9 * np.abs(b.force).max()
    model = VehicleModel.from_params(car)
    c = polygon_response(jointless, car, V60, poly, wheelsets=[1], x=x, parametric=False)
    k = poly.order / poly.wheel_radius
    w0 = k * V60
    off = model.offsets
    A = continuous.point_receptance(jointless, off[:, None] - off[None, :], omega0=w0,
                                    speed=V60)
    V = model.contact_stiffness([w0])[0]
    r = np.zeros(off.size, dtype=complex)
    r[1] = 5e-5 * np.exp(0.4j) * np.exp(1j * k * off[1])
    F = np.linalg.solve(np.eye(off.size) - V @ A, V @ r)
    expected = (F[:, None] * np.exp(1j * k * x)[None, :]).real
    assert np.abs(c.force - expected).max() < 1.5e-9 * np.abs(F).max()
    assert np.abs(c.roughness[[0, 2, 3]]).max() == 0.0
