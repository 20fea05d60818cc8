"""The FE time-domain model against the frequency-domain rail-roughness solver, DISCRETE slabs.

The two share no code: FE track, HHT integration and moving contact with the roughness in the
contact condition (:mod:`fst_ros.timedomain`) on one side; the Bloch-parameter decomposition,
Periodic-Fourier cross-receptances and the coupled harmonic balance
(:func:`fst_ros.roughness.response.roughness_response`) on the other. Both put the slab joints
at chainage j L (FE: ``x = j L``; frequency domain: ``joint=0``) and the leading wheelset at
chainage 0 at t = 0, so the FE positions ``x`` are passed to the frequency domain directly.

FE runs start in static equilibrium with the roughness faded in over 10 m (``lead_in``); a
smooth run with the same settings is subtracted to give the roughness part (its start-up and
the slab-joint part removed), which is compared with ``.force``; the rough run itself is
compared with ``.total_force`` (static + slab joints + roughness), which also holds the smooth
run's start-up transient (the sprung mass, decay rate cu / (2 M1) = 1.46 1/s for the half
vehicle), hence the late windows. Figures: max |F_FE - F_FD| over the window divided by the
rms of the frequency domain's roughness force over the same window (per wheelset).

The same runs give the bearing force of one slab on the invert (``slab_force``, issue 14)
against :func:`fst_ros.invert.history.slab_force_history` as the vehicle approaches, crosses
and leaves the slab: smooth run against ``.smooth``, rough - smooth against ``.roughness``,
rough against ``.total``, each max |F_FE - F_FD| over the window divided by the peak of the
force history compared (``|.smooth|`` for the smooth run, ``|.total|`` for the rough one).
"""
import math
import time

import numpy as np
import pytest

from fst_ros.invert.history import slab_force_history
from fst_ros.roughness.profile import HarmonicComponents
from fst_ros.roughness.response import roughness_response, solve_lines
from fst_ros.roughness.response import excitation_from_components
from fst_ros.roughness.spectra import generate_profile
from fst_ros.timedomain import (FESettings, HarmonicRoughness, SpeedProfile, kmh, lead_in,
                                simulate, simulate_train)
from fst_ros.vehicle.params import TrainParams
from fst_ros.vehicle.train import VehicleModel

pytestmark = pytest.mark.slow

AMPLITUDE = 1.0e-4          # m, single wavelengths
PHASE = 0.4                 # rad
LEAD_IN = 10.0              # m: fade-in of the roughness from the start (C2, consistent at rest)
#: above the slab-on-bearing cut-on (19 Hz): long gentle absorbers; dt 1.2e-4 s for the phase
#: (dt 2.5e-4 s: phase lag 2.3e-3 rad at 27.8 Hz, 4.5e-3 of the rms force; 1.2e-4 s: 1.1e-3)
SHORT_WAVES = FESettings(elements_per_slab=48, dt_max=1.2e-4, absorber_length=96.0,
                         absorber_rate=150.0)
#: 2.5 m at 80 km/h (8.9 Hz) is below the cut-on: dt 2.5e-4 s suffices
LONG_WAVES = FESettings(elements_per_slab=48, dt_max=2.5e-4, absorber_length=96.0,
                        absorber_rate=150.0)
#: the issue's requirement: within 1 % of the rms dynamic (roughness) force
REQUIRED = 0.01
#: each case must agree within this factor of its measured figure
MARGIN = 3.0


class PowerLawSpectrum:
    """Band-limited one-sided PSD ``G(k) = a k^-p`` (m^2/(rad/m), k in rad/m) on 0.1-4 m."""

    name = 'power-law'
    lambda_min, lambda_max = 0.1, 4.0

    def __init__(self, a=1.0e-9, p=2.5):
        self.a, self.p = a, p

    def psd(self, k):
        return self.a * np.asarray(k, dtype=float) ** (-self.p)


def _single(wavelength):
    return HarmonicComponents(np.array([2.0 * math.pi / wavelength]), np.array([AMPLITUDE]),
                              np.array([PHASE]))


def _random(period, seed=7):
    """Periodic random profile of ``period`` m (whole slabs), wavelengths 0.1-4 m (rms about
    19 um), sampled at 1 cm; its components feed both models."""
    return generate_profile(PowerLawSpectrum(), period, 0.01, lambda_min=0.1, lambda_max=4.0,
                            seed=seed).components


def _fmt(a, f='%.2e'):
    return '[' + ' '.join(f % v for v in np.atleast_1d(a)) + ']'


def _run(track, vehicle, speed, comps, duration, settings, n_periods):
    """FE rough and smooth runs, the frequency domain at the FE positions, and the window of
    the last ``n_periods`` slab periods (a whole number of steps). Returns a dict."""
    train = isinstance(vehicle, TrainParams)
    sim = simulate_train if train else simulate
    rough = lead_in(HarmonicRoughness.from_components(comps.k, comps.amplitude, comps.phase),
                    0.0, LEAD_IN)
    t0 = time.perf_counter()
    fe = sim(track, vehicle, SpeedProfile(speed), duration, settings, roughness=rough)
    t_fe = time.perf_counter() - t0
    smooth = sim(track, vehicle, SpeedProfile(speed), duration, settings)
    t0 = time.perf_counter()
    fd = roughness_response(track, vehicle, speed, comps, x=fe.x, lambda_min=0.1,
                            lambda_max=4.0)
    t_fd = time.perf_counter() - t0
    force, smooth_force = np.atleast_2d(fe.force), np.atleast_2d(smooth.force)
    per_slab = round(track.L / speed / fe.info['dt'])
    assert abs(per_slab * fe.info['dt'] - track.L / speed) < 1e-9
    window = slice(fe.t.size - n_periods * per_slab, fe.t.size)
    f_fd = fd.force[:, window]
    rms = np.sqrt(np.mean((f_fd - f_fd.mean(axis=1, keepdims=True)) ** 2, axis=1))
    part = np.abs((force - smooth_force)[:, window] - f_fd).max(axis=1) / rms
    total = np.abs(force[:, window] - fd.total_force[:, window]).max(axis=1) / rms
    start_up = np.abs(smooth_force[:, window] - fd.parametric_force[:, window]).max(axis=1)
    print(f'  FE {t_fe:.1f} s per run ({fe.info["n_steps"]} steps, dt {fe.info["dt"]:.3g} s), '
          f'FD {t_fd:.1f} s ({fd.info["n_lines"]} lines); window t = {fe.t[window][0]:.3f}-'
          f'{fe.t[-1]:.3f} s; rms {_fmt(rms, "%.1f")} N; of the rms: roughness part '
          f'{_fmt(part)}, total {_fmt(total)}; smooth FE - FD {_fmt(start_up, "%.1f")} N')
    return dict(fe=fe, smooth=smooth, fd=fd, window=window, rms=rms, part=part, total=total,
                per_slab=per_slab, force=force, smooth_force=smooth_force)


@pytest.fixture(scope='module')
def half_08(track, vehicle):
    return _run(track, vehicle, kmh(80.0), _single(0.8), 2.4, SHORT_WAVES, 4)


@pytest.fixture(scope='module')
def half_25(track, vehicle):
    return _run(track, vehicle, kmh(80.0), _single(2.5), 3.0, LONG_WAVES, 2)


@pytest.fixture(scope='module')
def half_random(track, vehicle):
    return _run(track, vehicle, kmh(60.0), _random(60.0), 3.4, SHORT_WAVES, 2)


@pytest.fixture(scope='module')
def car_25(track):
    return _run(track, TrainParams.reference(), kmh(80.0), _single(2.5), 2.2, LONG_WAVES, 2)


@pytest.fixture(scope='module')
def car_random(track):
    return _run(track, TrainParams.reference(), kmh(60.0), _random(12.0), 2.4, SHORT_WAVES, 1)


#: measured (roughness part, total): max |F_FE - F_FD| over the window / rms of the roughness
#: force, max over wheelsets (the total also holds the smooth run's start-up transient, the
#: "smooth FE - FD" figure printed; the FE part improves as dt^2: 0.8 m at dt 2.5e-4 s gave
#: 4.5e-3); 'lines': largest off-line FFT bin / peak line, worst relative error of the lines
#: above 1 % of the peak, worst absolute line error / peak
MEASURED = {'half 0.8 m': (1.08e-3, 1.44e-3), 'half 2.5 m': (2.34e-4, 3.64e-3),
            'half random': (1.89e-3, 8.43e-3), 'car 2.5 m': (1.96e-4, 5.68e-3),
            'car random': (4.40e-3, 5.04e-3), 'lines': (3.8e-6, 9.2e-4, 6.8e-4)}


def _check(case, name):
    part, total = MEASURED[name]
    assert case['part'].max() <= min(MARGIN * part, REQUIRED)
    assert case['total'].max() <= min(MARGIN * total, REQUIRED)


def test_half_vehicle_single_wavelength_08(half_08):
    """Half vehicle (zeta 0.1), 80 km/h, 0.8 m (27.8 Hz, above the cut-on), 0.1 mm, over 4
    slab periods after 1.32 s: measured roughness part 1.1e-3, total 1.4e-3 of the rms force
    (25.5 kN); asserted 3x (and the 1 % requirement)."""
    _check(half_08, 'half 0.8 m')


def test_half_vehicle_single_wavelength_25(half_25):
    """Half vehicle (zeta 0.1), 80 km/h, 2.5 m (8.9 Hz), 0.1 mm, 2 slab periods after 2.46 s:
    measured roughness part 2.3e-4, total 3.6e-3 of the rms force (994 N; the total is the
    smooth run's start-up transient, 3.6 N); asserted 3x (and 1 %)."""
    _check(half_25, 'half 2.5 m')


def test_half_vehicle_random_profile(half_random):
    """Half vehicle, 60 km/h, random profile of period 60 m (10 slabs, 586 lines, 0.1-4 m,
    rms 19 um), 2 slab periods after 2.68 s: measured roughness part 1.9e-3, total 8.4e-3 of
    the rms force (905 N; the total is dominated by the smooth start-up transient, 6.3 N):
    asserted 3x the part and the 1 % requirement for the total."""
    _check(half_random, 'half random')


def test_car_single_wavelength(car_25):
    """Reference car (4 wheelsets), 80 km/h, 2.5 m, 0.1 mm, per wheelset, 2 slab periods
    after 1.66 s (the rear wheelset is past the lead-in at 1.13 s): measured roughness part
    1.3e-4 to 2.0e-4, total 3.2e-3 to 5.7e-3 of the rms force (295-361 N); 3x (and 1 %)."""
    _check(car_25, 'car 2.5 m')


def test_car_random_profile(car_random):
    """Reference car, 60 km/h, random profile of period 12 m (2 slabs, 118 lines, 0.1-4 m;
    the 60 m profile's 10 Bloch solves of the car would cost ~1-3 min), one slab period after
    2.04 s: measured roughness part 3.3e-3 to 4.4e-3, total 3.6e-3 to 5.0e-3 of the rms force
    (703-928 N); asserted 3x capped at 1 %. Not a transient (the same in every window from
    1.7 s) but the FE time step: at dt 6e-5 s the part is 0.85e-3 to 1.1e-3 (dt^2)."""
    _check(car_random, 'car random')


def test_force_lines_sit_at_the_bloch_harmonics(track, vehicle, half_08):
    """0.8 m at 80 km/h: the FFT of the FE roughness-part force over 4 slab periods has lines
    only at w0 + n Omega_L (w0 / Omega_L = L / lambda = 7.5, i.e. every 4th bin from bin 30),
    with the amplitudes of the frequency domain's harmonics (solve_lines). Measured: the
    largest off-line bin 3.8e-6 of the peak line (35.6 kN at w0); the 6 lines above 1 % of the
    peak within 9.2e-4 of their own amplitude; every line within 6.8e-4 of the peak."""
    case = half_08
    fe, w = case['fe'], case['window']
    d = (case['force'] - case['smooth_force'])[0, w]
    n = d.size
    X = 2.0 * np.fft.rfft(d) / n                            # one-sided complex amplitudes
    bins = np.arange(X.size)
    n_per = 4                                               # slab periods in the window
    speed = kmh(80.0)
    Omega = 2.0 * math.pi * speed / track.L
    k = 2.0 * math.pi / 0.8
    # frequency-domain harmonics: line q at (k + 2 pi q / L) v, amplitude F[0, 0, q + B]
    model = VehicleModel.from_params(vehicle)
    exc = excitation_from_components(model, _single(0.8))
    F = solve_lines(track, model, speed, exc)[0][0, 0]
    B = (F.size - 1) // 2
    t_start = fe.t[w][0]
    lines = {}
    for q in range(-B, B + 1):
        omega = k * speed + q * Omega
        m = round(omega / Omega * n_per)
        assert abs(m - omega / Omega * n_per) < 1e-9
        amp = F[q + B] * np.exp(1j * omega * t_start)       # at the window's time origin
        if m < 0:
            m, amp = -m, np.conj(amp)
        lines[m] = lines.get(m, 0.0) + amp
    on = np.array(sorted(lines))
    fd_amp = np.array([lines[m] for m in on])
    peak = np.abs(fd_amp).max()
    off = np.setdiff1d(bins, on)
    off_fraction = np.abs(X[off]).max() / peak
    big = np.abs(fd_amp) > 1e-2 * peak
    line_err = np.abs(X[on] - fd_amp)[big] / np.abs(fd_amp[big])
    line_abs = np.abs(X[on] - fd_amp).max() / peak
    print(f'  lines: {big.sum()} above 1 % of the peak {peak:.0f} N; largest off-line bin '
          f'{off_fraction:.1e} of the peak; line errors relative {line_err.max():.1e} (of '
          f'each line), absolute {line_abs:.1e} of the peak')
    assert off_fraction <= MARGIN * MEASURED['lines'][0]
    assert line_err.max() <= MARGIN * MEASURED['lines'][1]
    assert line_abs <= MARGIN * MEASURED['lines'][2]


#: the slab force histories: (smooth, roughness part, total), max |F_FE - F_FD| over the
#: window / peak |F_FD| (smooth: of the smooth history; the others: of the rough one, total);
#: the issue's requirement: 1 % of the peak
SLAB_MEASURED = {'half 0.8 m': (9.0e-5, 2.0e-4, 2.5e-4), 'car 2.5 m': (9.7e-6, 1.6e-6, 8.9e-6)}


def _slab_check(track, vehicle, case, comps, j, x_lo, x_hi, every, name):
    """Slab j's force history over wheelset 1's chainage [x_lo, x_hi] m (every ``every``-th FE
    sample) against the frequency domain; asserts SLAB_MEASURED[name] within MARGIN."""
    fe, smooth = case['fe'], case['smooth']
    sel = np.flatnonzero((fe.x >= x_lo) & (fe.x <= x_hi))[::every]
    assert np.isfinite(fe.slab_history(j)[sel]).all()
    t0 = time.perf_counter()
    fd = slab_force_history(track, vehicle, kmh(80.0), fe.x[sel], slabs=[j], joint=0.0,
                            profile=comps, lambda_min=0.1, lambda_max=4.0)
    t_fd = time.perf_counter() - t0
    f_rough, f_smooth = fe.slab_history(j)[sel], smooth.slab_history(j)[sel]
    peak, peak_smooth = np.abs(fd.total[0]).max(), np.abs(fd.smooth[0]).max()
    err = (np.abs(f_smooth - fd.smooth[0]).max() / peak_smooth,
           np.abs(f_rough - f_smooth - fd.roughness[0]).max() / peak,
           np.abs(f_rough - fd.total[0]).max() / peak)
    print(f'  slab {j}, x = {fe.x[sel][0]:.1f}-{fe.x[sel][-1]:.1f} m (t = {fe.t[sel][0]:.2f}-'
          f'{fe.t[sel][-1]:.2f} s, {sel.size} samples, FD {t_fd:.1f} s): peak smooth '
          f'{peak_smooth:.0f} N, rough {peak:.0f} N (roughness part '
          f'{np.abs(fd.roughness[0]).max():.0f} N); of the peak: smooth {err[0]:.1e}, roughness '
          f'part {err[1]:.1e}, total {err[2]:.1e}')
    for e, m in zip(err, SLAB_MEASURED[name]):
        assert e <= min(MARGIN * m, REQUIRED)


def test_slab_force_half_vehicle_08(track, vehicle, half_08):
    """The force of slab 6 (36-42 m) on the invert as the half vehicle runs from 1.5 slabs
    before it to 1.5 slabs after it (x = 27-51 m, t = 1.22-2.29 s, after the start-up as in
    the window of the contact force), smooth and with the 0.8 m roughness: measured smooth
    9.0e-5 of its peak (108.5 kN; mostly the start-up transient, 1.7e-4 on slab 4), roughness
    part 2.0e-4 and total 2.5e-4 of the rough peak (154 kN; roughness part up to 49 kN);
    asserted 3x (and the 1 % requirement)."""
    L = track.L
    _slab_check(track, vehicle, half_08, _single(0.8), 6, 4.5 * L, 8.5 * L, 12, 'half 0.8 m')


def test_slab_force_car_25(track, car_25):
    """The reference car over slab 4 (24-30 m), x_1 = 18-48 m (the front wheelset a slab
    before it to the rear one 3 m past it; t = 0.81-2.16 s), smooth and with the 2.5 m
    roughness (4 wheelsets): measured smooth 9.7e-6, roughness part 1.6e-6, total 8.9e-6 of
    the peak (210 kN, a bogie on the slab; roughness part 1.1 kN); asserted 3x (and 1 %)."""
    L = track.L
    _slab_check(track, TrainParams.reference(), car_25, _single(2.5), 4, 3 * L, 8 * L, 24,
                'car 2.5 m')
