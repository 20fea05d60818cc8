"""The force on the invert per unit moving load: equilibrium, the stiff limit, closed forms.

Measured (the assertions hold about 3x these): static equilibrium of the slab forces summed
over 51 slabs 1.9e-11 (stationary) and 4.7e-11 (80 km/h, constant load) at rtol 1e-9 (the
requirement: 1e-9); the summed slab forces against the exact lines 7.3e-12; the lines
T[m, n] equal the cross-section transmissibility to 1.9e-14, off-diagonal terms 5.6e-16; the
stiff limit (EI2, k1, c1 x 1e3) within 3.7e-5 of the single-mass transmissibility's peak,
about 10x closer per decade of stiffness; the continuous slab's patch force against the
residue closed form 1.4e-12; the distributed force integrated over the slab against the slab
integral 3.4e-11; direct fixation's residue receptance against the Periodic-Fourier track
with a clamped massless slab 8.2e-7 (the clamp's compliance, 1e-6 of the pads').
"""
import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import trapezoid

from fst_ros.invert import bearing, uniform
from fst_ros.track import continuous
from fst_ros.track.params import TrackParams
from fst_ros.track.periodic_fourier import QuadratureSettings, moving_load_response

V80 = 80 / 3.6
TIGHT = QuadratureSettings(rtol=1e-9)


@pytest.fixture(scope='module')
def track():
    return TrackParams.reference()


@pytest.mark.parametrize('speed', [0.0, V80])
def test_slab_forces_sum_to_the_load(track, speed):
    """Static equilibrium: the bearing forces of all slabs sum to the applied load (1e-9)."""
    for s0 in (0.0, 1.3, 4.9):
        s = s0 - track.L * np.arange(-25, 26)
        G = bearing.slab_force_receptance(track, speed, s, settings=TIGHT).value[:, 0]
        assert abs(G.sum() - 1.0) < 1.5e-10
        # and the load is shared: the loaded slab carries most, its neighbours the rest
        assert 0.5 < G[25].real < 1.0 and np.abs(G[:20]).max() < 1e-3


def test_total_invert_lines_are_the_cross_section_transmissibility(track):
    """T[m, n] = delta_mn T(w0 + w_n): joints and bending drop out of the total force."""
    for tr in (track, dataclasses.replace(track, slab_joints='continuous')):
        for speed, w0 in ((0.0, 0.0), (V80, 0.0), (V80, 60.0), (10.0, 150.0)):
            T = bearing.total_invert_transfer(tr, speed, 4, omega0=w0)
            w = w0 + 2 * math.pi * np.arange(-4, 5) * speed / tr.L
            assert np.abs(np.diag(T) - uniform.transmissibility(tr, w)).max() < 6e-14
            assert np.abs(T - np.diag(np.diag(T))).max() < 2e-15
    assert bearing.total_invert_transfer(track, 0.0, 0)[0, 0] == pytest.approx(1.0, abs=1e-15)


def test_the_summed_slab_forces_are_the_total_invert_lines(track):
    """The quadrature route (slab by slab) against the exact lines, harmonic moving loads."""
    w0 = 2 * math.pi * 20.0
    T = bearing.total_invert_transfer(track, V80, 2, omega0=w0)
    for s0 in (0.4, 3.0):
        s = s0 - track.L * np.arange(-40, 41)
        G = bearing.slab_force_receptance(track, V80, s, omega0=w0, harmonics=[0, 1],
                                          settings=TIGHT).value
        # load harmonic n at s0 puts sum_m T[m, n] exp(2 pi i (m - n) s0 / L) (only m = n)
        assert np.abs(G.sum(axis=0) - np.diag(T)[[2, 3]]).max() < 2.5e-11


def test_stiff_slab_and_pads_tend_to_the_single_mass_transmissibility(track):
    """Very stiff slab and pads: the invert force per unit load tends to that of the track mass
    (m1 + m2) on the bearings, resonance sqrt(k2/(m1 + m2))/2 pi = 18.76 Hz."""
    f0 = uniform.track_on_bearings_hz(track)
    assert f0 == pytest.approx(18.76, abs=0.01)
    f = np.array([5.0, f0, 60.0])
    errs = {}
    for fac in (1e2, 1e3):
        stiff = dataclasses.replace(track, EI2=track.EI2 * fac, k1=track.k1 * fac,
                                    c1=track.c1 * fac)
        e = []
        for speed in (0.0, V80):
            for ff in f:
                s = 1.7 - track.L * np.arange(-12, 13)
                G = bearing.slab_force_receptance(stiff, speed, s, omega0=2 * math.pi * ff,
                                                  settings=TIGHT).value[:, 0]
                sdof = uniform.sdof_transmissibility(track, 2 * math.pi * ff)
                e.append(abs(G.sum() - sdof) / abs(uniform.sdof_transmissibility(
                    track, 2 * math.pi * f0)))
        errs[fac] = np.array(e)
    assert errs[1e3].max() < 1.1e-4
    # it converges: ten times stiffer, about ten times closer
    ratio = errs[1e2] / errs[1e3]
    assert np.all(ratio > 5) and np.median(ratio) > 8
    # and the peak is the resonance
    assert abs(uniform.sdof_transmissibility(track, 2 * math.pi * f0)) > 8.0


def test_continuous_slab_patch_force_is_the_residue_closed_form(track):
    """Continuous slab: the force on a slab-length patch of invert from the closed-form slab
    displacement, q = k2 y2 + c2 dy2/dt, y2 = exp(i w0 t) g2(x - v t)."""
    tr = dataclasses.replace(track, slab_joints='continuous')
    w0 = 2 * math.pi * 12.0
    s = np.array([-7.0, -1.0, 0.0, 2.5, 6.0, 11.0])
    G = bearing.slab_force_receptance(tr, V80, s, omega0=w0, settings=TIGHT).value[:, 0]
    xg, wg = np.polynomial.legendre.leggauss(80)

    def g2(r):
        return continuous.point_receptance(tr, r, omega0=w0, speed=V80, component='slab')

    K2 = tr.k2 + 1j * tr.c2 * w0
    ref = []
    for si in s:
        # integral over x in [0, L) of g2(x - s), split at the load (r = 0)
        cuts = sorted({0.0, tr.L, min(max(si, 0.0), tr.L)})
        total = 0.0
        for a, b in zip(cuts, cuts[1:]):
            x = 0.5 * (b - a) * xg + 0.5 * (a + b)
            total += 0.5 * (b - a) * np.sum(wg * g2(x - si))
        # d/dt of g2(x - v t) = -v g2': its patch integral is -v [g2(L - s) - g2(-s)]
        ref.append(K2 * total - tr.c2 * V80 * (g2(tr.L - si) - g2(-si)))
    assert np.abs(G - np.array(ref)).max() < 5e-12 * np.abs(ref).max()


def test_distributed_force_integrates_to_the_slab_force(track):
    """q(x) from the field projection, integrated over the slab, against the slab integral."""
    w0 = 2 * math.pi * 25.0
    s = 2.2
    xg, wg = np.polynomial.legendre.leggauss(40)
    x = 0.5 * track.L * (xg + 1.0)
    q = bearing.bearing_force_density(track, V80, s, x, omega0=w0, harmonics=[1],
                                      settings=TIGHT).value[:, 0]
    F = bearing.slab_force_receptance(track, V80, [s], omega0=w0, harmonics=[1],
                                      settings=TIGHT).value[0, 0]
    assert abs(0.5 * track.L * np.sum(wg * q) - F) < 1e-10 * abs(F)


@pytest.mark.noble_smoke
def test_direct_fixation_is_the_track_with_a_clamped_slab(track):
    """The residue receptance of rail on pads on the invert against the Periodic-Fourier
    solver with a massless slab on bearings 1e6 times stiffer than the pads."""
    clamp = dataclasses.replace(track, EI2=0.0, m2=1e-6, k2=track.k1 * 1e6,
                                c2=track.c1 * 1e6, slab_joints='continuous')
    for speed, w0 in ((0.0, 0.0), (V80, 2 * math.pi * 30.0)):
        r = np.array([0.0, 1.5, -2.0])
        ref = np.array([moving_load_response(clamp, speed, w0, [0.7], offset=d,
                                             settings=TIGHT).value[0] for d in r])
        df = uniform.direct_fixation_receptance(track, r, omega0=w0, speed=speed)
        assert np.abs(df - ref).max() < 2.5e-6 * np.abs(df).max()
    # statics: the rail deflection integrates to 1/k1 (all the load through the pads)
    r = np.linspace(-40, 40, 80001)
    g = uniform.direct_fixation_receptance(track, r)
    assert trapezoid(g.real, r) * track.k1 == pytest.approx(1.0, abs=1e-9)
