"""The phase modification of the stationary receptance against the Periodic-Fourier method
for the roughness-induced force: the measured error that sets the table's crossover speed
(docs/roughness.md, "Low speeds: the phase modification").

A random profile (G = 1e-9 k^-3 m^2/(rad/m), wavelengths 0.1-4 m, 18 m period), the reference
half vehicle; the error is rms(F_PM - F_PF) / rms(F_PF). Measured: 9.8e-4 at 5 km/h (below
the first cut-on, 18.75 Hz, which the band reaches at 6.75 km/h) and 2.4e-2 at 10 km/h, for
the documented 60 m profile; this 18 m one gives 1.03e-3 and 2.58e-2 (asserted within a
factor of 3).
"""
import math

import numpy as np
import pytest

from fst_ros.roughness import response as rr
from fst_ros.roughness.spectra import generate_profile
from fst_ros.track.cross import assemble, offset_differences, offset_receptances
from fst_ros.track.params import TrackParams
from fst_ros.vehicle.params import VehicleParams
from fst_ros.vehicle.train import VehicleModel

pytestmark = pytest.mark.slow
BAND = 8


class PowerLaw:
    def psd(self, k):
        return 1e-9 * np.asarray(k, dtype=float) ** -3.0


def _pm_receptance(track, model, speed):
    """receptance(mu, c, S) of the phase modification, exact per frequency."""
    cache = {}
    omega_l = 2 * math.pi * speed / track.L
    diffs, index = offset_differences(model.offsets)

    def coefficients(w):
        key = round(w, 9)
        if key not in cache:
            cache[key] = offset_receptances(track, 0.0, 0, diffs, omega0=w,
                                            band=BAND).value[:, :, 0]
        return cache[key]

    def receptance(mu, c, S):
        m = 2 * S + 1
        Hd = np.zeros((diffs.size, m, m), dtype=complex)
        for i, w in enumerate((mu + c + np.arange(-S, S + 1)) * omega_l):
            cq = coefficients(w)
            for iq, q in enumerate(range(-BAND, BAND + 1)):
                if 0 <= i + q < m:
                    Hd[:, i + q, i] = cq[:, iq]
        return assemble(Hd, index, model.offsets, track.L)
    return receptance


@pytest.mark.parametrize('kmh, lo, hi', [(5.0, 3.4e-4, 3.1e-3), (10.0, 8.6e-3, 7.7e-2)])
def test_phase_modification_error_sets_the_crossover(kmh, lo, hi):
    track = TrackParams.reference()
    model = VehicleModel.from_params(VehicleParams.reference())
    prof = generate_profile(PowerLaw(), 18.0, 0.02, lambda_min=0.1, lambda_max=4.0, seed=1)
    v = kmh / 3.6
    exc = rr.select_band(rr.excitation_from_components(model, prof.components), v, 0.1, 4.0,
                         None)
    x = np.linspace(0.0, 18.0, 721)
    F_pf = rr.solve_lines(track, model, v, exc, band=BAND)[0]
    F_pm = rr.solve_lines(track, model, v, exc, band=BAND,
                          receptance=_pm_receptance(track, model, v))[0]
    f_pf = rr.line_series(exc.k, F_pf, track.L, x)
    f_pm = rr.line_series(exc.k, F_pm, track.L, x)
    err = np.std(f_pm - f_pf) / np.std(f_pf)
    print(f'{kmh} km/h: phase modification error {err:.2e} of the rms force')
    assert lo < err < hi
