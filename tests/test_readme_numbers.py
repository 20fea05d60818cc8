"""The README's reference numbers are the code's.

Every figure of "Reference results", the decay times of "When the node's quasi-steady
assumption holds" and the table "Validation against the time-domain model" (docs/physics.md,
found by heading through tests/userdocs.py) is read from the text (regular expressions on its
sentences) and compared with the value the
library computes for the reference parameter set, to the precision printed: a number printed
with d decimals must be the computed value rounded to d decimals. The FE columns of the
validation table are compared with the figures the FE test measures and asserts
(tests/timedomain/test_fe_vs_frequency_domain.py), so the FE model is not run here.
Units as printed: nm/N, Hz, km/h, s; DMF = contact force / (M1 + M2) g.
"""
import importlib.util
import math
import re
from pathlib import Path

import numpy as np
import pytest
import userdocs

from fst_ros.track import continuous, stationary
from fst_ros.track import periodic_fourier as pf
from fst_ros.vehicle import dmf

REPO = Path(__file__).resolve().parents[1]
KMH = 1 / 3.6
NM = 1e9
NUM = r'(\d+(?:\.\d+)?)'


def _text(heading):
    """The documented section under ``heading``, whitespace collapsed to single spaces."""
    return ' '.join(userdocs.section(heading).split())


REFERENCE = _text('Reference results')
VALIDATION = _text('Validation against the time-domain model')


def _find(pattern, text=REFERENCE):
    """Groups of the one match of ``pattern`` (with NUM for numbers) in the README text."""
    found = re.findall(pattern, text)
    assert len(found) == 1, f'README: expected one match of {pattern!r}, found {len(found)}'
    return found[0]


def _rounds_to(value, printed):
    """True when ``value`` rounded to the decimals of the string ``printed`` equals it."""
    decimals = len(printed.split('.')[1]) if '.' in printed else 0
    return abs(value - float(printed)) <= 0.5 * 10.0 ** -decimals * (1 + 1e-12)


def _check(value, printed, what):
    assert _rounds_to(value, printed), f'README {what}: {printed}, computed {value:.7g}'


# -- track ---------------------------------------------------------------------------------------

def test_static_rail_receptance_along_the_slab(track):
    """Static profile (0.1 m grid) between its minimum mid-slab and its maximum about 1 m from
    a joint, the joint, the jointless track; the moving constant load up to 80 km/h."""
    mid, top, top_at, joint, jointless, v_kmh, within = _find(
        rf'between {NUM} nm/N \(mid-slab\) and {NUM} nm/N \({NUM} m from a joint\), {NUM} '
        rf'nm/N on the joint; the jointless track gives {NUM} nm/N\. Up to {NUM} km/h the '
        rf'moving constant load gives the same profile within {NUM} %')
    s = np.linspace(0.0, track.L, 61)
    w0 = pf.moving_load_response(track, 0.0, 0.0, s).value.real * NM
    i_mid = int(np.argmin(np.abs(s - track.L / 2)))
    assert np.argmin(w0) == i_mid                        # the profile's minimum is mid-slab
    _check(w0[i_mid], mid, 'mid-slab receptance')
    _check(w0.max(), top, 'largest receptance')
    _check(s[np.argmax(w0[: i_mid + 1])], top_at, 'distance of the largest from the joint')
    _check(w0[np.argmin(np.abs(s - float(top_at)))], top, 'receptance at the printed distance')
    _check(w0[0], joint, 'receptance on the joint')
    _check(continuous.point_receptance(track, 0.0).real * NM, jointless, 'jointless track')
    v_max = float(v_kmh) * KMH
    diffs = []
    for v in np.linspace(v_max / 4, v_max, 4):
        w = pf.moving_load_response(track, v, 0.0, s).value.real * NM
        diffs.append(100.0 * np.abs(w - w0).max() / w0.max())
    print(f'moving constant load: max difference {", ".join(f"{d:.3f}" for d in diffs)} % '
          f'at {v_max / KMH / 4:g}..{v_max / KMH:g} km/h')
    assert max(diffs) <= float(within)
    assert diffs[-1] > float(within) - 0.1             # the printed bound is the rounded-up one


def test_cut_on_frequencies(track):
    printed = _find(rf'Cut-on \(pass-band\) frequencies of the track: {NUM} Hz \(.*?\), '
                    rf'{NUM} Hz, {NUM} Hz \(slab bending\), {NUM} Hz \(rail on pads\)')
    edges = stationary.cut_on_frequencies(track, 110.0)
    print('cut-on frequencies', [f'{e:.3f}' for e in edges], 'Hz')
    for edge, text in zip(edges, printed):
        _check(edge, text, 'cut-on frequency')


def test_phase_modification_at_40_kmh(track):
    """Max over the slab (0.05 m grid) of |PF - phase-modified| / max |phase-modified|."""
    bullet = _find(r'(Phase modification against the Periodic-Fourier method .*?)- \*\*')
    v = float(_find(rf'Periodic-Fourier method at {NUM} km/h', bullet)) * KMH
    cases = re.findall(rf'{NUM} % at {NUM} Hz', bullet)
    assert len(cases) == 4
    s = np.linspace(0.0, track.L, 121)
    for percent, f_hz in cases:
        w0 = 2.0 * math.pi * float(f_hz)
        ys = stationary.phase_modified_response(track, v, w0, s)
        w = pf.moving_load_response(track, v, w0, s).value
        _check(100.0 * np.abs(w - ys).max() / np.abs(ys).max(), percent,
               f'phase-modification error at {f_hz} Hz')


# -- vehicle on the track ------------------------------------------------------------------------

@pytest.fixture(scope='module')
def natural_frequencies(track, vehicle):
    """Natural frequencies (Hz) of the vehicle on the track, as dmf.vehicle_track_resonances
    finds them: mid-slab (the sprung mass on a 0.001 Hz grid, the others on 0.01 Hz), and the
    lowest and highest unsprung frequency over the slab phase (every 0.5 m, 0.02 Hz grid)."""
    sprung = dmf.vehicle_track_resonances(track, vehicle, f_max_hz=2.5, n=2500)
    mid = dmf.vehicle_track_resonances(track, vehicle, f_max_hz=30.0, n=3000)
    assert len(sprung) == 1 and len(mid) == 3
    unsprung = [dmf.vehicle_track_resonances(track, vehicle, position=x0, f_max_hz=16.0,
                                             n=800)[1] for x0 in np.arange(0.0, 3.0, 0.5)]
    lo, hi = min(unsprung + [mid[1]]), max(unsprung + [mid[1]])
    print(f'natural frequencies {sprung[0]:.3f} Hz (sprung), {mid[1]:.2f} Hz (unsprung, '
          f'mid-slab; {lo:.2f}..{hi:.2f} Hz over the slab), {mid[2]:.2f} Hz (with the slab)')
    return dict(sprung=sprung[0], unsprung=mid[1], slab=mid[2], unsprung_range=(lo, hi))


@pytest.mark.slow
def test_natural_frequencies(vehicle, natural_frequencies):
    sprung, rigid, lo, hi, slab = _find(
        rf'natural frequencies of {NUM} Hz \(sprung mass on the suspension; `sqrt\(ku/M1\)/2π` '
        rf'= {NUM} Hz on a rigid wheel\), {NUM}–{NUM} Hz \(unsprung mass on the track, '
        rf'depending on the slab phase\) and {NUM} Hz \(unsprung mass with the slab\)')
    _check(natural_frequencies['sprung'], sprung, 'sprung-mass frequency')
    _check(vehicle.sprung_frequency(), rigid, 'sprung-mass frequency on a rigid wheel')
    _check(natural_frequencies['unsprung_range'][0], lo, 'lowest unsprung frequency')
    _check(natural_frequencies['unsprung_range'][1], hi, 'highest unsprung frequency')
    _check(natural_frequencies['slab'], slab, 'slab-coupled frequency')


@pytest.mark.slow
def test_resonance_speeds(track, natural_frequencies):
    """v = f L / n (dmf.resonance_speeds) with the mid-slab natural frequencies."""
    clause = _find(r'i\.e\. at v = f L / n: (.*?)\. The DMF')
    groups = clause.split(';')
    assert len(groups) == 3
    for mode, group in zip(('sprung', 'unsprung', 'slab'), groups):
        f = natural_frequencies[mode]
        computed = {n: v for v, n, _ in dmf.resonance_speeds([f], track.L, 1e3, n_max=6)}
        printed = re.findall(rf'{NUM} km/h \((?:n = )?(\d)\)', group)
        assert printed, group
        for v_kmh, n in printed:
            _check(computed[int(n)] / KMH, v_kmh, f'{mode} resonance speed (n = {n})')


@pytest.fixture(scope='module')
def dmf_table(track, vehicle):
    """dmf.dmf_curves (as fst-dmf), zeta = 0.1 and 0.5: at the speeds printed with 4 or 5
    decimals with S = 24 (the truncation estimate, the S - 6 solution's error, <= 2e-6
    asserted), and every 5 km/h over 200-300 km/h with S = 12 for the 2-decimal minima."""
    zetas = [0.1, 0.5]
    printed = np.array([20.0, 40.0, 80.0, 150.0, 300.0])
    sweep = np.arange(200.0, 301.0, 5.0)
    fine = dmf.dmf_curves(track, vehicle, printed * KMH, zetas, S=24, workers=2)
    coarse = dmf.dmf_curves(track, vehicle, sweep * KMH, zetas, S=12, workers=2)
    print(f'DMF truncation estimates: {fine["truncation"].max():.1e} (S = 24), '
          f'{coarse["truncation"].max():.1e} (S = 12)')
    assert fine['truncation'].max() <= 2e-6 and coarse['truncation'].max() <= 1e-4
    return dict(zetas=fine['zetas'], speeds_kmh=printed, dmf_max=fine['dmf_max'],
                dmf_min=fine['dmf_min'], sweep_min=coarse['dmf_min'])


def _dmf_at(table, zeta, speed_kmh):
    iz = int(np.flatnonzero(table['zetas'] == zeta)[0])
    k = int(np.flatnonzero(table['speeds_kmh'] == speed_kmh)[0])
    return table['dmf_max'][iz, k], table['dmf_min'][iz, k]


@pytest.mark.slow
def test_dmf_against_speed(dmf_table):
    sentence = _find(r'The DMF \(ζ = 0\.1\) grows from (.*?); ζ = 0\.5')
    printed = re.findall(rf'{NUM}/{NUM} at {NUM} km/h', sentence)
    assert len(printed) == 4
    for top, bottom, v_kmh in printed:
        got = _dmf_at(dmf_table, 0.1, float(v_kmh))
        _check(got[0], top, f'DMF max at {v_kmh} km/h')
        _check(got[1], bottom, f'DMF min at {v_kmh} km/h')
    zeta, above, heavy, light = _find(rf'ζ = {NUM} cuts the unloading above {NUM} km/h '
                                      rf'\(minimum {NUM} instead of {NUM}\)')
    assert float(above) == 200.0
    lowest = {z: dmf_table['sweep_min'][iz].min() for iz, z in enumerate(dmf_table['zetas'])}
    print(f'DMF minimum over 200-300 km/h: {lowest[0.1]:.4f} (zeta 0.1), {lowest[0.5]:.4f} '
          f'(zeta 0.5)')
    _check(lowest[float(zeta)], heavy, f'minimum DMF above 200 km/h, zeta = {zeta}')
    _check(lowest[0.1], light, 'minimum DMF above 200 km/h, zeta = 0.1')


def test_decay_times(vehicle):
    """tau = 2 M1 / cu of the sprung mass on the suspension (the online solver's lag)."""
    fast, z1, slow, z2 = _find(rf'decay time τ = 2 M1 / cu \({NUM} s at ζ = {NUM}, {NUM} s '
                               rf'at ζ = {NUM}\)', VALIDATION)
    for tau, zeta in ((fast, z1), (slow, z2)):
        veh = vehicle.replace(zeta=float(zeta))
        _check(2.0 * veh.M1 / veh.cu, tau, f'decay time at zeta = {zeta}')


# -- validation table --------------------------------------------------------------------------

def _sci(x):
    """x as the README prints it: 2 significant digits, exponent without padding (9.7e-7)."""
    mantissa, exponent = f'{x:.1e}'.split('e')
    return f'{mantissa}e{int(exponent)}'


def _validation_rows():
    """{(speed km/h, zeta): cells} of the README validation table (ranges keyed by the lower
    speed of the range text, e.g. '40–300 km/h')."""
    rows = {}
    for line in userdocs.section('Validation against the time-domain model').splitlines():
        m = re.match(r'\| (\d+)(?:–(\d+))? km/h \| ([\d.]+) \|(.*)\|\s*$', line)
        if m:
            rows[m.group(0).split('|')[1].strip(), float(m.group(3))] = [
                c.strip() for c in m.group(4).split('|')]
    return rows


def _fe_measured():
    """The MEASURED table of the FE test (loaded from its file, without running it)."""
    path = REPO / 'tests' / 'timedomain' / 'test_fe_vs_frequency_domain.py'
    spec = importlib.util.spec_from_file_location('_fe_vs_fd_measured', path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.MEASURED


def _module_of(path, name):
    spec = importlib.util.spec_from_file_location(name, REPO / 'tests' / 'timedomain' / path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_slab_force_validation_is_the_fe_tests_figures():
    """The README's FE slab-force figures are those the FE tests measure and assert."""
    fd = _module_of('test_fe_roughness_vs_frequency_domain.py', '_fe_slab_measured')
    static = _module_of('test_fe_slab_force.py', '_fe_slab_static')
    for name, label in (('half 0.8 m', 'half vehicle, 0.8 m roughness, slab 6'),
                        ('car 2.5 m', 'reference car, 2.5 m roughness, slab 4')):
        cells = _find(rf'\| {re.escape(label)} \| (\S+) \| (\S+) \| (\S+) \|', VALIDATION)
        assert list(cells) == [_sci(v) for v in fd.SLAB_MEASURED[name]]
    half, car, at_rest = _find(r'slab forces sum to the wheel loads within (\S+) \(half '
                               r'vehicle\) and (\S+) \(the car\) and agree with the frequency '
                               r'domain at v = 0 to (\S+) W', VALIDATION)
    assert [half, car, at_rest] == [_sci(static.STATIC_SUM['half']),
                                    _sci(static.STATIC_SUM['car']), _sci(static.STATIC_FD)]


def test_validation_table_fe_columns_are_the_fe_tests_figures():
    measured = _fe_measured()
    rows = _validation_rows()
    assert len(rows) == 5
    for (speed, zeta), cells in rows.items():
        if '–' in speed:      # the range row: 'same agreement', at most the largest figures
            cases = [m for (_, z), m in measured.items() if z == zeta]
            assert cells[2] == f'≤ {_sci(max(m["force"] for m in cases))} W'
            assert cells[3] == f'≤ {_sci(max(m["rail"] for m in cases))}'
            continue
        m = measured[float(speed.split()[0]), zeta]
        assert cells[0] == '{:.5f} / {:.5f}'.format(*m['fe_dmf'])
        assert cells[2] == f'{_sci(m["force"])} W'
        assert cells[3] == f'{_sci(m["rail"])}'


@pytest.mark.slow
def test_validation_table_frequency_domain_dmf(dmf_table):
    rows = {k: v for k, v in _validation_rows().items() if '–' not in k[0]}
    assert len(rows) == 4
    for (speed, zeta), cells in rows.items():
        top, bottom = cells[1].split(' / ')
        got = _dmf_at(dmf_table, zeta, float(speed.split()[0]))
        _check(got[0], top, f'frequency-domain DMF max at {speed}')
        _check(got[1], bottom, f'frequency-domain DMF min at {speed}')
