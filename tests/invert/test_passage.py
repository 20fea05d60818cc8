"""One slab's force during a passage as a spectrum, against the force history (Parseval).

The spectrum (:mod:`fst_ros.invert.passage`: one unit solution per frequency) and the history
(:mod:`fst_ros.invert.history`: Filon quadrature per position) share only the unit solver.
Measured: smooth passage energy 3.6e-11 (discrete and continuous slab, 60 km/h, history
sampled every 0.1 m); a single 2.5 m roughness line 2.7e-10; direct fixation's closed-form
patch force against the Periodic-Fourier track with a clamped massless slab 2.0e-8.
"""
import dataclasses
import math

import numpy as np
import pytest

from fst_ros.invert.history import slab_force_history
from fst_ros.invert.passage import passage_spectrum, passage_transform, patch_force_density
from fst_ros.invert.spectrum import track_variant
from fst_ros.roughness.bloch import bloch_parameter
from fst_ros.roughness.force_spectrum import transfer_lines
from fst_ros.roughness.profile import HarmonicComponents
from fst_ros.roughness.spectra import spectrum
from fst_ros.track.params import TrackParams
from fst_ros.vehicle.params import VehicleParams
from fst_ros.vehicle.train import VehicleModel

V60 = 60 / 3.6
STEP = 0.1                                    # m, history samples (a smooth signal)


@pytest.fixture(scope='module')
def track():
    return TrackParams.reference()


@pytest.mark.parametrize('kind', ['discrete', 'continuous'])
def test_smooth_passage_energy_is_the_history_energy(track, kind):
    veh = VehicleParams.reference()
    ps = passage_spectrum(track, veh, V60, spectrum('cnossos-iso3095'), kind=kind, n_mu=1,
                          lambda_min=1.0, lambda_max=2.0)
    x = np.arange(-40.0, 46.0, STEP)
    h = slab_force_history(track_variant(track, kind), veh, V60, x, slabs=[0])
    energy = np.sum(h.smooth[0] ** 2) * STEP / V60
    assert ps.energy()[0] == pytest.approx(energy, rel=1.1e-10)
    # the discrete slab takes the load nearly alone: more energy than a continuous patch
    if kind == 'discrete':
        assert ps.energy()[0] > 1.3 * (veh.weight ** 2 * (track.L / V60) * 0.5)


def test_a_roughness_line_passage_is_the_history(track):
    """A single 2.5 m line of known phase (6.7 Hz: below the cut-on, the passage is over
    within the history's 86 m): F^ = (Z(W) + conj Z(-W)) / 2 against the roughness
    part of the history; energy and the spectrum's phase-averaged expectation."""
    veh = VehicleParams.reference()
    model = VehicleModel.from_params(veh)
    k = 2 * math.pi / 2.5
    R = 1e-4 * np.exp(0.3j)
    prof = HarmonicComponents(k=np.array([k]), amplitude=np.array([1e-4]),
                              phase=np.array([0.3]))
    x = np.arange(-40.0, 46.0, 0.1)
    h = slab_force_history(track, veh, V60, x, slabs=[0], profile=prof)
    energy = np.sum(h.roughness[0] ** 2) * 0.1 / V60
    A = transfer_lines(track, model, V60, [k])[0]                      # (n_w, 2 band + 1)
    mu, m = bloch_parameter(np.array([k]), track.L)
    band = (A.shape[1] - 1) // 2
    harm = m[0] + np.arange(-band, band + 1)
    df = 0.01
    f = (np.arange(int(120 / df)) + 0.5) * df
    w = 2 * math.pi * f
    w0 = mu[0] * 2 * math.pi * V60 / track.L
    Zp = passage_transform(track, V60, w, w0, R * A, harm, model.offsets)
    Zm = passage_transform(track, V60, -w, w0, R * A, harm, model.offsets)
    F = 0.5 * (Zp + np.conj(Zm))
    assert np.sum(2 * np.abs(F) ** 2) * df == pytest.approx(energy, rel=8e-10)


def test_direct_fixation_patch_is_the_clamped_slab(track):
    clamp = dataclasses.replace(track, EI2=0.0, m2=1e-6, k2=track.k1 * 1e6,
                                c2=track.c1 * 1e6, slab_joints='continuous')
    w = 2 * math.pi * np.array([0.5, 5.0, 30.0, 90.0])
    for w0, harm in ((0.0, [0]), (40.0, [-1, 0, 2])):
        ref = patch_force_density(clamp, V60, w, w0, harm, 'slab')
        df = patch_force_density(track, V60, w, w0, harm, 'direct')
        assert np.abs(df - ref).max() < 6e-8 * np.abs(df).max()


@pytest.mark.parametrize('kind', ['discrete', 'continuous'])
def test_smooth_passage_by_inverse_transform_is_the_history(track, kind):
    """The passage's force history by the inverse Fourier sum of the exact transform against
    the Filon history, sample by sample (measured 1.4e-8 discrete, 1.4e-10 continuous, of the
    peak at 80 km/h); direct fixation's slab length carries more than the wheel load (the
    rail's uplift beyond it: 1 + exp(-3) cos 3 ... = 1.049 W statically)."""
    from fst_ros.invert.passage import smooth_passage
    veh = VehicleParams.reference()
    v = 80 / 3.6
    x = np.arange(-18.0, 24.0, 0.25)
    p = smooth_passage(track, veh, v, x, kind=kind)
    h = slab_force_history(track_variant(track, kind), veh, v, x, slabs=[0])
    tol = 4.5e-8 if kind == 'discrete' else 5e-10
    assert np.abs(p - h.smooth[0]).max() < tol * h.smooth.max()
    direct = smooth_passage(track, veh, v, x, kind='direct')
    assert 1.03 < direct.max() / veh.weight < 1.07
    with pytest.raises(ValueError, match='more than v / df'):
        smooth_passage(track, veh, v, np.array([0.0, 500.0]), kind=kind)
