"""Slab force histories of a vehicle and the spectra of the force on the invert.

Measured (assertions about 3x): the reference half vehicle at 80 km/h with a 0.8 m roughness,
61 slabs summed against the exact total-invert lines: smooth part 1.2e-9 of the static load,
roughness part 6.5e-9 of its peak; slab j's history is slab 0's shifted by j L to 8.7e-10 of
its peak; the continuous slab's invert-force PSD by Periodic-Fourier against the residue
closed form 1.1e-14 (half vehicle) and 2.1e-11 (the car), its band levels 8.8e-10 dB; the
distributed force q(x) integrated over a slab (24 Gauss points) against the slab's force,
smooth 1.0e-9, roughness part 2.0e-8 (both at the quadrature tolerance 1e-7).
"""
import math
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from fst_ros.invert import history as history_module
from fst_ros.invert.history import slab_force_history
from fst_ros.invert.spectrum import insertion_loss, invert_psd
from fst_ros.invert.uniform import track_on_bearings_hz
from fst_ros.roughness.profile import HarmonicComponents
from fst_ros.roughness.spectra import spectrum
from fst_ros.track import cross
from fst_ros.track.params import TrackParams
from fst_ros.track.periodic_fourier import QuadratureSettings
from fst_ros.vehicle.params import TrainParams, VehicleParams

REPO = Path(__file__).resolve().parents[2]

V80 = 80 / 3.6
ROUGH = HarmonicComponents(k=np.array([2 * math.pi / 0.8]), amplitude=np.array([1e-4]),
                           phase=np.array([0.3]))


@pytest.fixture(scope='module')
def track():
    return TrackParams.reference()


@pytest.fixture(scope='module')
def history(track):
    x = np.linspace(0.0, 6.0, 7)[:-1]
    return slab_force_history(track, VehicleParams.reference(), V80, x,
                              slabs=np.arange(-30, 31), profile=ROUGH)


def test_all_slabs_carry_the_total_force_on_the_invert(history):
    W = history.static_loads.sum()
    assert np.abs(history.smooth.sum(axis=0) - history.invert_smooth).max() < 4e-9 * W
    peak = np.abs(history.invert_roughness).max()
    assert peak > 1e4                       # 0.1 mm at 0.8 m: tens of kN
    assert np.abs(history.roughness.sum(axis=0) - history.invert_roughness).max() < 2e-8 * peak
    # the loaded slab carries nearly the whole wheel load (free joints share little)
    assert history.smooth[30].max() > 0.95 * W


def test_each_slab_sees_the_same_passage_shifted(track, history):
    h = slab_force_history(track, VehicleParams.reference(), V80, history.x + track.L,
                           slabs=[1], profile=None)
    ref = history.smooth[30]
    assert np.abs(h.smooth[0] - ref).max() < 3e-9 * ref.max()
    assert np.allclose(h.slab_joints(), [[6.0, 12.0]])


def test_the_joint_lines_are_the_smooth_total_on_the_invert(track):
    """The static loads over the joints: the mean of the total invert force is the load, its
    fluctuation the spectrum's slab-passing lines (same mean square)."""
    veh = VehicleParams.reference()
    x = np.linspace(0.0, track.L, 257)[:-1]
    h = slab_force_history(track, veh, V80, x, slabs=[0])
    W = h.static_loads.sum()
    assert h.invert_smooth.mean() == pytest.approx(W, rel=1e-12)
    sp = invert_psd(track, veh, V80, spectrum('cnossos-iso3095'), n_mu=1, lambda_min=1.0,
                    lambda_max=4.0)
    ms = np.mean((h.invert_smooth - W) ** 2)
    assert sp.line_power.sum() == pytest.approx(ms, rel=1e-9)
    assert np.allclose(sp.line_f, np.arange(1, sp.line_f.size + 1) * V80 / track.L)


@pytest.mark.parametrize('train', ['half', 'car'])
def test_continuous_slab_spectrum_is_the_closed_form(track, train):
    veh = (VehicleParams.reference() if train == 'half'
           else TrainParams.from_yaml(REPO / 'config' / 'train_reference.yaml'))
    kw = dict(kind='continuous', n_mu=2, lambda_min=0.2, lambda_max=4.0)
    pf = invert_psd(track, veh, V80, spectrum('cnossos-iso3095'), **kw)
    cf = invert_psd(track, veh, V80, spectrum('cnossos-iso3095'), method='closed-form', **kw)
    assert pf.info['method'] == 'periodic-fourier' and cf.info['method'] == 'closed-form'
    tol = 4e-14 if train == 'half' else 7e-11
    assert np.abs(pf.psd - cf.psd).max() < tol * cf.psd.max()
    assert np.abs(pf.contact_psd - cf.contact_psd).max() < 3 * tol * cf.contact_psd.max()
    (_, lp), (_, lc) = pf.third_octaves(), cf.third_octaves()
    ok = np.isfinite(lc)
    assert ok.sum() >= 10 and np.abs(lp[ok] - lc[ok]).max() < 3e-9
    assert pf.line_power.size == 0          # no joints: no slab-passing lines


def test_insertion_loss_physics(track):
    """Below the track's resonance on its bearings the slab amplifies, above about twice it
    isolates, more and more; the joints add the slab-passing lines."""
    veh = VehicleParams.reference()
    il = insertion_loss(track, veh, 60 / 3.6, spectrum('cnossos-iso3095'), n_mu=2,
                        lambda_max=2.0, f_max=160.0)
    c = il.centres
    f0 = track_on_bearings_hz(track)
    for name in ('discrete', 'continuous'):
        loss = il.insertion_loss(name)
        hi = c >= 2.5 * f0
        assert np.all(loss[hi] > 5.0)
        assert np.all(np.diff(loss[c >= 40.0]) > 0)        # rising with frequency
        assert loss[c >= 100.0].min() > 20.0
        assert np.nanmin(loss[(c > 5.0) & (c < f0)]) < -5.0   # the resonance amplifies
    # discrete and continuous slabs agree well above the slab resonances ...
    d, cn = il.insertion_loss('discrete'), il.insertion_loss('continuous')
    assert np.abs(d - cn)[c >= 50.0].max() < 1.0
    # ... and the joints' lines raise the discrete slab's level in the low bands
    with np.errstate(invalid='ignore'):             # -inf - -inf in the empty bands
        lines_only = il.levels['discrete'] - il.roughness_levels['discrete']
    assert np.nanmax(lines_only[c < 12.0]) > 3.0
    assert np.abs(lines_only[c >= 50.0]).max() < 1e-6


def test_the_distributed_force_integrates_to_the_slab_force(track):
    """q(x) at Gauss points over slab 1, smooth and rough, against slab 1's force."""
    from fst_ros.invert.history import bearing_force_field
    veh = VehicleParams.reference()
    x = np.array([4.0, 7.3, 10.0])
    xg, wg = np.polynomial.legendre.leggauss(24)
    pts = track.L * (1.5 + 0.5 * xg)
    qs, qr = bearing_force_field(track, veh, V80, x, pts, profile=ROUGH)
    h = slab_force_history(track, veh, V80, x, slabs=[1], profile=ROUGH)
    Fs = 0.5 * track.L * wg @ qs
    Fr = 0.5 * track.L * wg @ qr
    assert np.abs(Fs - h.smooth[0]).max() < 3e-9 * h.smooth.max()
    assert np.abs(Fr - h.roughness[0]).max() < 6e-8 * np.abs(h.roughness).max()


def _zero_outside_record():
    """A record [0, 12) m, zero outside (analysis period 72 m: valid chainages [0, 72] m)."""
    from fst_ros.roughness.profile import RoughnessProfile
    x = np.arange(120) * 0.1
    return RoughnessProfile(x0=0.0, dx=0.1, r=1e-5 * np.sin(2 * math.pi * x / 1.5))


def test_history_checks_the_band_as_the_roughness_response(track):
    """The band logic is roughness_response's (one function): a lambda_min below the
    profile's Nyquist wavelength is refused (it used to be kept: lines of no sample), and
    chainages where the record's lines would wrap are refused. At speed 0 for speed: before
    the fix neither raised, and returned at once."""
    from fst_ros.invert.history import bearing_force_field
    veh = VehicleParams.reference()
    rec = _zero_outside_record()
    with pytest.raises(ValueError, match=r"lambda_min 0\.1 m is below the profile's Nyquist "
                                         r"wavelength 0\.2 m") as err:
        slab_force_history(track, veh, 0.0, [1.0], profile=rec, lambda_min=0.1)
    assert '\n' not in str(err.value)
    with pytest.raises(ValueError, match=r'outside .*\[0, 72\] m'):
        slab_force_history(track, veh, 0.0, [1.0, 80.0], profile=rec)
    with pytest.raises(ValueError, match=r'outside .*\[-6, 72\] m'):
        bearing_force_field(track, veh, 0.0, [-7.0], [1.0], profile=rec, lead_in=6.0)


def _spy_receptance(monkeypatch, calls, trace=()):
    """Record every slab_force_receptance call of the history: (omega0, harmonics, s, result,
    traced peak bytes or None); the calls numbered in ``trace`` under tracemalloc."""
    real = history_module.slab_force_receptance

    def spy(track, speed, s, *, omega0, harmonics, settings):
        traced = len(calls) in trace
        if traced:
            tracemalloc.start()
        try:
            res = real(track, speed, s, omega0=omega0, harmonics=harmonics, settings=settings)
            peak = tracemalloc.get_traced_memory()[1] if traced else None
        finally:
            if traced:
                tracemalloc.stop()
        calls.append((omega0, np.asarray(harmonics), np.asarray(s), res, peak))
        return res
    monkeypatch.setattr(history_module, 'slab_force_receptance', spy)
    return real


def test_a_bloch_group_is_solved_at_its_centred_harmonics(track, monkeypatch):
    """Lines at mu = 1/60 (m = 10 and 16, band 8) drive the load harmonics 2..24 of
    omega0 = mu Omega_L: the receptances are asked for the harmonics -11..11 of omega0 =
    (mu + 13) Omega_L (the same loads, the shift identity) instead, a narrower quadrature core
    and never a small omega0 (uncentred, 0.1-4 m lines took 98460 nodes and 21 MB of panel
    sums per position at mu = 1/60). They are the uncentred receptances within the quadrature
    error (measured 8.7e-9 of max |G|, stated 7.1e-8 and 6.4e-8)."""
    calls = []
    real = _spy_receptance(monkeypatch, calls)
    mu, m = 1.0 / 60.0, np.array([10, 16])
    prof = HarmonicComponents(k=2 * math.pi * (mu + m) / track.L, amplitude=np.full(2, 1e-5),
                              phase=np.array([0.1, 0.2]))
    h = slab_force_history(track, VehicleParams.reference(), V80, np.array([1.0, 2.5, 4.0]),
                           slabs=[0], profile=prof)
    assert np.abs(h.roughness).max() > 10.0                   # N: 10 um lines do load it
    omega_L = 2 * math.pi * V80 / track.L
    rough = [c for c in calls if c[0] != 0.0]
    assert len(rough) == 1
    omega0, harm, s, res, _ = rough[0]
    assert omega0 == pytest.approx((mu + 13) * omega_L, rel=1e-12)
    assert np.array_equal(harm, np.arange(-11, 12))
    direct = real(track, V80, s, omega0=mu * omega_L, harmonics=harm + 13,
                  settings=QuadratureSettings(rtol=history_module.DEFAULT_RTOL))
    err = np.abs(res.value - direct.value).max() / np.abs(direct.value).max()
    assert err < min(3 * 8.7e-9, res.rel_error + direct.rel_error)
    assert res.n_nodes < direct.n_nodes


def test_a_long_history_goes_in_passes_within_the_byte_budget(track, monkeypatch):
    """With a 40 MiB pass budget (2 MiB of Filon factors) the 60 positions of the smooth
    history go in passes of 20, 30 and 10 positions, each estimated within the budget, the
    traced ones within their estimate pass_bytes (measured peaks 22.5 and 21.7 MiB, 0.68 and
    0.61 of it), and the history is the one-pass history within the quadrature error
    (measured 9.2e-11 of the load, stated 5.2e-8)."""
    veh = VehicleParams.reference()
    x = np.linspace(-15.0, 21.0, 60)
    one = slab_force_history(track, veh, V80, x, slabs=[0])
    calls = []
    _spy_receptance(monkeypatch, calls, trace=(0, 1))
    monkeypatch.setattr(cross, 'FILON_BYTES', 2 * 2 ** 20)
    monkeypatch.setattr(history_module, 'PASS_BYTES', 40 * 2 ** 20)
    done = []
    h = slab_force_history(track, veh, V80, x, slabs=[0], progress=lambda d, n: done.append(d))
    assert len(calls) >= 3 and done[-1] == x.size
    assert sum(c[2].size for c in calls) == x.size
    for omega0, harm, s, res, peak in calls:
        est = history_module.pass_bytes(s.size, harm.size, res.info['final_panels'])
        assert est < history_module.PASS_BYTES
        if peak is not None:
            assert peak < est
    W = one.static_loads.sum()
    assert np.abs(h.smooth - one.smooth).max() < 3 * one.info['smooth_rel_error'] * W
