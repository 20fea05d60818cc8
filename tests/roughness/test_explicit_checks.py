"""Nothing silent (issue 23, defect 7): what the roughness response cannot honour is an error
with a one-line message, and what it used is recorded in the result.

- a roughness table's band, lambda_min and f_max: an explicit request the table cannot honour
  is refused; the defaults are the table's, recorded in ``info``;
- chainages outside a record's valid range (the lines repeat with the analysis period) are
  refused; periodic profiles and components are valid everywhere;
- a generated profile whose samples were edited after its components were generated is
  refused (the components would be solved, contradicting the samples).
"""
import dataclasses
import math

import numpy as np
import pytest

from fst_ros.roughness import bloch
from fst_ros.roughness.profile import (HarmonicComponents, ProfileError, RoughnessProfile,
                                       harmonic_components)
from fst_ros.roughness.response import DEFAULT_PAD, roughness_response
from fst_ros.roughness.spectra import generate_profile
from fst_ros.track.params import TrackParams
from fst_ros.vehicle.params import VehicleParams

V50 = 50 / 3.6


class PowerLaw:
    """G(k) = 1e-9 k^-3 m^2/(rad/m)."""

    def psd(self, k):
        return 1e-9 * np.asarray(k, dtype=float) ** -3.0


@pytest.fixture(scope='module')
def track():
    return TrackParams.reference()


@pytest.fixture(scope='module')
def veh():
    return VehicleParams.reference()


class DirectTable:
    """The interface of a RoughnessTable that roughness_response uses, its receptances
    solved directly (a real table takes ~20 s to build)."""

    def __init__(self, track, band=4, lambda_min=0.5, f_max=40.0):
        self.track, self.offsets = track, np.array([0.0])
        self.band, self.lambda_min, self.f_max = band, lambda_min, f_max
        self.v_crossover = 0.0

    def receptance(self, speed, mu, centre, S):
        return bloch.bloch_receptance(self.track, speed, mu, S, self.offsets, centre=centre,
                                      band=self.band).value

    def describe(self):
        return 'direct'


def _line(wavelength, amplitude=1e-4, phase=0.0):
    return HarmonicComponents(k=np.array([2 * math.pi / wavelength]),
                              amplitude=np.array([amplitude]), phase=np.array([phase]))


def _record(x0=100.0, length=12.0, dx=0.25, seed=1):
    """A zero-outside record: a band-limited random profile's samples without components."""
    prof = generate_profile(PowerLaw(), length, dx, lambda_min=1.0, lambda_max=3.0,
                            seed=seed)
    return RoughnessProfile(x0=x0, dx=dx, r=prof.r)


def _one_line(message):
    assert message and '\n' not in message, message
    return message


# -- the roughness table ------------------------------------------------------------------

@pytest.mark.parametrize('kw, match', [
    (dict(band=6), r'band 6 .*table.* 4'),
    (dict(lambda_min=0.3), r'lambda_min 0\.3 m .*table.* 0\.5 m'),
    (dict(f_max=60.0), r'f_max 60 Hz .*table.* 40 Hz'),
])
def test_table_refuses_a_band_lambda_min_or_f_max_it_cannot_honour(track, veh, kw, match):
    """Before: the table's band replaced band, lambda_min was raised and f_max capped,
    without a word."""
    with pytest.raises(ValueError, match=match) as err:
        roughness_response(track, veh, V50, _line(2.0), x=[0.0], table=DirectTable(track),
                           parametric=False, **kw)
    _one_line(str(err.value))


def test_table_defaults_are_the_tables_and_recorded(track, veh):
    table = DirectTable(track)
    res = roughness_response(track, veh, V50, _line(2.0), x=np.linspace(0.0, 6.0, 7),
                             table=table, parametric=False)
    assert res.band == (0.5, 6.0) and res.f_max == 40.0
    assert res.info['band'] == 4 and res.info['lambda_min'] == 0.5
    assert res.info['table'] == dict(band=4, lambda_min=0.5, f_max=40.0)
    assert res.method == 'periodic-fourier table'
    # requests inside what the table covers are kept as asked
    sub = roughness_response(track, veh, V50, _line(2.0), x=[0.0], table=table, band=4,
                             lambda_min=0.8, f_max=30.0, parametric=False)
    assert sub.band[0] == 0.8 and sub.f_max == 30.0 and sub.info['band'] == 4
    direct = roughness_response(track, veh, V50, _line(2.0), x=[0.0], parametric=False)
    assert direct.info['band'] == 8 and direct.info['table'] is None


# -- the valid chainages of a record --------------------------------------------------------

@pytest.mark.parametrize('x', [99.0, 100.0 + 12.0 + DEFAULT_PAD + 1.0, 100.0 + 72.0 + 5.0])
def test_chainages_outside_a_records_valid_range_are_refused(track, veh, x):
    """A record [100, 112) m, zero outside: its lines repeat with the analysis period 72 m
    (12 slabs >= 12 m + 60 m of pad); x = 177 m used to return the answer at 105 m."""
    with pytest.raises(ValueError, match=r'outside .*\[100, 172\] m') as err:
        roughness_response(track, veh, V50, _record(), x=[105.0, x], lambda_min=1.0,
                           parametric=False)
    _one_line(str(err.value))


def test_lead_in_extends_the_valid_range_before_the_span(track, veh):
    """lead_in m of smooth rail before the span join the analysis period: the approach is
    valid; the range used is recorded."""
    rec = _record()
    res = roughness_response(track, veh, V50, rec, x=[95.0, 105.0, 171.0], lambda_min=1.0,
                             lead_in=5.0, parametric=False)
    assert res.info['valid_x'] == (95.0, 172.0)
    assert res.info['period'] == 78.0                # 5 + 12 + 60 m: 13 slabs
    with pytest.raises(ValueError, match='outside'):
        roughness_response(track, veh, V50, rec, x=[94.0], lambda_min=1.0, lead_in=5.0,
                           parametric=False)
    with pytest.raises(ValueError, match='lead_in'):
        roughness_response(track, veh, V50, rec, lead_in=-1.0)


def test_periodic_profiles_and_components_are_valid_everywhere(track, veh):
    prof = generate_profile(PowerLaw(), 6.0, 0.25, lambda_min=1.0, lambda_max=3.0,
                            seed=2)
    a = roughness_response(track, veh, V50, prof, x=[1.0, 1.0 + 600.0], lambda_min=1.0,
                           parametric=False)
    assert a.info['valid_x'] is None
    assert np.allclose(a.force[:, 0], a.force[:, 1], rtol=1e-9, atol=0.0)
    b = roughness_response(track, veh, V50, _line(2.0), x=[-1e4, 1e4], parametric=False)
    assert b.info['valid_x'] is None


# -- a profile edited after generation -----------------------------------------------------

def _generated():
    return generate_profile(PowerLaw(), 6.0, 0.25, lambda_min=1.0, lambda_max=3.0,
                            seed=4)


@pytest.mark.parametrize('edit', ['in place', 'reassigned', 'x0'])
def test_profile_edited_after_generation_is_refused(track, veh, edit):
    """Before: the components were solved, the edit ignored."""
    prof = _generated()
    if edit == 'in place':
        prof.r[5] += 1e-4                            # a dip added to the generated rail
    elif edit == 'reassigned':
        prof.r = 2.0 * prof.r
    else:
        prof.x0 = 3.0
    with pytest.raises(ProfileError, match='changed after its components') as err:
        roughness_response(track, veh, V50, prof, x=[0.0], lambda_min=1.0)
    _one_line(str(err.value))
    with pytest.raises(ProfileError, match='changed after its components'):
        harmonic_components(prof)
    with pytest.raises(ProfileError, match='changed after its components'):
        prof.band_limited(1.0, 2.0)
    # without the components the samples are solved
    res = roughness_response(track, veh, V50, dataclasses.replace(prof, components=None),
                             x=[prof.x0 + 1.0], lambda_min=1.0, parametric=False)
    assert np.all(np.isfinite(res.force))


def test_components_that_do_not_describe_the_samples_are_refused():
    """Paired at construction: a copy with another x0 or other samples but the same
    components is refused at once."""
    prof = _generated()
    assert prof.components_match
    with pytest.raises(ProfileError, match='do not describe') as err:
        dataclasses.replace(prof, x0=1.0)
    _one_line(str(err.value))
    with pytest.raises(ProfileError, match='do not describe'):
        RoughnessProfile(x0=0.0, dx=prof.dx, r=np.roll(prof.r, 3), components=prof.components)
    # the operations that keep the pairing still work
    assert prof.band_limited(1.0, 2.0).components_match
    assert dataclasses.replace(prof, name='renamed').components_match
