"""``fst-roughness``: the wheel-rail contact force over a rough rail, per speed (CSV, PNG, JSON).

The rail profile is a measured CSV (``--profile FILE``: ``chainage_m,roughness_m``, zero
outside its span) or a seeded synthetic profile of a standard spectrum (``--spectrum NAME``:
periodic over ``--length`` m, a whole number of slabs). The vehicle is the reference half
vehicle, ``--vehicle FILE``, or a train (``--train [FILE]``, default the reference car). The
physics is :mod:`fst_ros.roughness` (:func:`~fst_ros.roughness.response.roughness_response`,
:func:`~fst_ros.roughness.force_spectrum.force_psd`, :mod:`fst_ros.roughness.report`).

Per speed (``<v>`` = e.g. ``80kmh``), wheelset j = 1 the front one:

- ``force_vs_position_<v>.csv``: x_m (chainage of wheelset 1) and per wheelset chainage_j_m,
  roughness_j_m (band-limited roughness it meets), force_j_N (total contact force: static +
  slab joints + roughness), roughness_force_j_N (the roughness part), rail_j_m (total rail
  displacement under it, down positive); ``force_vs_position_<v>.png``;
- ``force_spectrum_<v>.csv``: f_Hz, psd_j_N2_per_Hz: the one-sided periodogram of the
  roughness force over the record (a whole number of slabs, so slab-phase averaged by
  construction); with ``--spectrum`` also ``expected_force_spectrum_<v>.csv``: the expected
  (slab-phase averaged) PSD of :func:`~fst_ros.roughness.force_spectrum.force_psd`;
- ``third_octaves_<v>.csv``: centre_Hz, level_j_dB (dB re 1 N) of the periodogram and, with
  ``--spectrum``, expected_level_j_dB, over the same bands (every line in a band);
- ``spectra.png`` (all speeds, wheelset 1), and last ``summary.json`` + ``summary.txt``: per
  speed and wheelset the rms roughness force, max/min total force, DMF (over the static load),
  loss of contact, the band kept (m and Hz), the number of lines and the computing time.
  A directory without ``summary.json`` holds an unfinished run (an old one is removed first).

With ``--speed-profile`` the tables it builds run on ``--workers`` local processes,
``--scheduler ADDRESS`` or ``--cluster local``, with shards (:mod:`fst_ros.cli.compute_options`);
those options are refused without it (the constant-speed runs build no table).
"""
from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

from fst_ros.outputs import run_dir, write_csv, write_summary
from fst_ros.cli.roughness_figures import bands as _bands
from fst_ros.cli.roughness_figures import position_figure, spectra_figure
from fst_ros.cli.compute_options import add_compute_options, compute_session
from fst_ros.cli.roughness_profile import (profile_summary, profile_text, run_speed_profile,
                                           write_profile_outputs)
from fst_ros.compute import ComputeError
from fst_ros.paramset import config_path
from fst_ros.roughness.force_spectrum import force_psd
from fst_ros.roughness.path import QS_FLAG_FRACTION
from fst_ros.roughness.profile import read_profile_csv
from fst_ros.roughness.report import PER_WAVELENGTH, periodogram, record_positions
from fst_ros.roughness.response import (DEFAULT_LAMBDA_MAX, DEFAULT_LAMBDA_MIN, DEFAULT_PAD,
                                        roughness_response)
from fst_ros.roughness.spectra import STANDARD_SPECTRA, generate_profile, spectrum
from fst_ros.roughness.table import DEFAULT_F_MAX as TABLE_F_MAX
from fst_ros.roughness.table import DEFAULT_LAMBDA_MIN as TABLE_LAMBDA_MIN
from fst_ros.roughness.table import DEFAULT_SPEEDS_KMH
from fst_ros.track.params import TrackParams
from fst_ros.vehicle.params import TrainParams, VehicleParams
from fst_ros.vehicle.train import VehicleModel

PROG = 'fst-roughness'
MAX_KMH = 400.0          #: km/h, highest speed accepted
DEFAULT_LENGTH = 60.0    #: m, synthetic profile (10 slabs of the reference track)
SAMPLES_PER_LAMBDA = 10  #: synthetic profile: dx = about lambda_min / 10
SMOOTH_STEP_KMH = 1.0    #: km/h, speed step of the cached smooth-rail table (node default)


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit code 2)."""

    def error(self, message):
        self.exit(2, f'{self.prog}: {message} (see {self.prog} --help)\n')


def build_parser():
    """The argparse parser of fst-roughness."""
    p = _Parser(prog=PROG, description=__doc__.split('\n')[0].split(': ', 1)[1])
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument('--profile', metavar='FILE.csv',
                     help='measured profile, CSV chainage_m,roughness_m (zero outside it)')
    src.add_argument('--spectrum', metavar='NAME',
                     help=f'synthetic profile of a standard spectrum: '
                          f'{", ".join(STANDARD_SPECTRA)}')
    p.add_argument('--length', type=float, metavar='M',
                   help=f'--spectrum: profile length, a whole number of slabs '
                        f'[{DEFAULT_LENGTH:g}]')
    p.add_argument('--seed', type=int, help='--spectrum: seed of the random phases [0]')
    p.add_argument('--n-mu', type=int, metavar='N',
                   help='--spectrum: lines per slab wavenumber of the expected PSD [the '
                        'slabs in the profile: the periodogram\'s resolution]')
    veh = p.add_mutually_exclusive_group()
    veh.add_argument('--train', nargs='?', const='', metavar='FILE',
                     help='a train (train: YAML; default config/train_reference.yaml) '
                          'instead of the half vehicle')
    veh.add_argument('--vehicle', metavar='FILE',
                     help='half vehicle YAML [config/vehicle_reference.yaml]')
    p.add_argument('--track', metavar='FILE', help='track YAML [config/track_reference.yaml]')
    spd = p.add_mutually_exclusive_group(required=True)
    spd.add_argument('--speed', type=float, action='append', metavar='KMH',
                     help=f'speed in km/h, 0 < v <= {MAX_KMH:g} (repeat for several)')
    spd.add_argument('--speed-profile', metavar='FILE.csv',
                     help='a braking/accelerating train: CSV chainage_m,speed_kmh (chainage '
                          'of wheelset 1, strictly increasing; 0 <= v <= the table\'s top '
                          'speed); quasi-steady, as the node online')
    sp = p.add_argument_group('--speed-profile options (the band is the roughness table\'s)')
    sp.add_argument('--step-m', type=float, metavar='M',
                    help='sample step along the path, m [the shortest force wavelength / '
                         f'{PER_WAVELENGTH}]')
    sp.add_argument('--table', metavar='FILE',
                    help='roughness table (.npz) built for this track and vehicle [the cache '
                         'entry of the --table-* settings, built when missing]')
    sp.add_argument('--table-speeds', metavar='KMH,...',
                    help=f'roughness table grid speeds, km/h [the default table: '
                         f'{",".join(map(str, DEFAULT_SPEEDS_KMH))}; a small grid, e.g. '
                         f'20,30,40,50,60,70, with a larger --table-lambda-min and a '
                         f'--table-f-max, builds in under a minute: for tests]')
    sp.add_argument('--table-lambda-min', type=float, metavar='M',
                    help=f'roughness table: shortest wavelength kept, m '
                         f'[{TABLE_LAMBDA_MIN:g}]')
    sp.add_argument('--table-f-max', type=float, metavar='HZ',
                    help=f'roughness table: highest frequency kept, Hz [{TABLE_F_MAX:g}]')
    sp.add_argument('--smooth-table', metavar='FILE',
                    help='harmonic table (.npz; a train table with --train) of the smooth-rail '
                         'part [the cache entry: 0 to the roughness table\'s top speed]')
    sp.add_argument('--smooth-step-kmh', type=float, metavar='KMH',
                    help=f'speed step of the cached smooth-rail table, km/h '
                         f'[{SMOOTH_STEP_KMH:g}, as the node]')
    p.add_argument('--lambda-min', type=float, metavar='M',
                   help=f'shortest roughness wavelength kept, m [{DEFAULT_LAMBDA_MIN:g}, or '
                        f'the profile\'s Nyquist wavelength when longer]')
    p.add_argument('--lambda-max', type=float, default=DEFAULT_LAMBDA_MAX, metavar='M',
                   help=f'longest roughness wavelength kept, m [{DEFAULT_LAMBDA_MAX:g}]')
    p.add_argument('--f-max', type=float, metavar='HZ',
                   help='highest excitation frequency kept, Hz [no limit]')
    p.add_argument('--joint', type=float, default=0.0, metavar='M',
                   help='chainage of a slab joint, m [0]')
    p.add_argument('--out', default='out/roughness', help='output directory [out/roughness]')
    p.add_argument('--no-progress', action='store_true', help='no progress bars')
    add_compute_options(p)          # the --speed-profile tables' builds
    return p


def _positive(flag, value, unit):
    if value is not None and not (math.isfinite(value) and value > 0):
        raise ValueError(f'{flag} must be finite and > 0 {unit}, got {value:g}')


def load_vehicle(opts):
    """(params, label) of the vehicle options."""
    if opts.train is not None:
        path = opts.train or config_path('train_reference.yaml')
        return TrainParams.from_yaml(path), f'train {path}'
    path = opts.vehicle or config_path('vehicle_reference.yaml')
    return VehicleParams.from_yaml(path), f'half vehicle {path}'


def check_speeds(speeds):
    """The speeds in km/h, each finite, > 0, <= MAX_KMH and given once (ValueError)."""
    for v in speeds:
        if not (math.isfinite(v) and 0.0 < v <= MAX_KMH):
            raise ValueError(f'--speed must be finite, > 0 and <= {MAX_KMH:g} km/h, got '
                             f'{v:g} km/h')
    tags = [f'{v:g}' for v in speeds]
    for t in tags:
        if tags.count(t) > 1:
            raise ValueError(f'--speed {t} given more than once')
    return list(speeds)


def prepare(opts):
    """Everything a run needs, checked before any computation (ValueError, ProfileError,
    ParameterError, KeyError with one-line messages)."""
    sp_mode = opts.speed_profile is not None
    speeds = [] if sp_mode else check_speeds(opts.speed)
    for flag, value, unit in (('--lambda-min', opts.lambda_min, 'm'),
                              ('--lambda-max', opts.lambda_max, 'm'),
                              ('--f-max', opts.f_max, 'Hz'), ('--length', opts.length, 'm'),
                              ('--step-m', opts.step_m, 'm'),
                              ('--table-lambda-min', opts.table_lambda_min, 'm'),
                              ('--table-f-max', opts.table_f_max, 'Hz'),
                              ('--smooth-step-kmh', opts.smooth_step_kmh, 'km/h')):
        _positive(flag, value, unit)
    sp_flags = (('--step-m', opts.step_m), ('--table', opts.table),
                ('--table-speeds', opts.table_speeds),
                ('--table-lambda-min', opts.table_lambda_min),
                ('--table-f-max', opts.table_f_max), ('--smooth-table', opts.smooth_table),
                ('--smooth-step-kmh', opts.smooth_step_kmh))
    if not sp_mode:
        for flag, value in sp_flags:
            if value is not None:
                raise ValueError(f'{flag} is for --speed-profile, not with --speed')
    else:
        for flag, value in (('--lambda-min', opts.lambda_min), ('--f-max', opts.f_max),
                            ('--n-mu', opts.n_mu)):
            if value is not None:
                raise ValueError(f'{flag} is for --speed; with --speed-profile the band is '
                                 f'the roughness table\'s (--table-lambda-min, --table-f-max)')
        if opts.table is not None:
            for flag, value in sp_flags[2:5]:
                if value is not None:
                    raise ValueError(f'{flag} describes a table to build, not with --table')
    if not math.isfinite(opts.joint):
        raise ValueError(f'--joint must be finite, got {opts.joint:g} m')
    if opts.n_mu is not None and opts.n_mu < 1:
        raise ValueError(f'--n-mu must be >= 1, got {opts.n_mu}')
    if opts.profile is not None:
        for flag, value in (('--length', opts.length), ('--seed', opts.seed),
                            ('--n-mu', opts.n_mu)):
            if value is not None:
                raise ValueError(f'{flag} is for --spectrum, not with --profile')
    track = TrackParams.from_yaml(opts.track) if opts.track else TrackParams.reference()
    train, vehicle_label = load_vehicle(opts)
    offsets = VehicleModel.from_params(train).offsets
    L = track.L
    table_case = prepare_tables(opts, track, offsets) if sp_mode else {}
    lam_default = table_case['lambda_min'] if sp_mode else DEFAULT_LAMBDA_MIN
    case = dict(track=track, train=train, vehicle=vehicle_label, speeds=speeds,
                track_file=str(opts.track or config_path('track_reference.yaml')),
                lambda_requested=[opts.lambda_min, opts.lambda_max], f_max=opts.f_max,
                joint=opts.joint, spectrum=None)
    if opts.profile is not None:
        prof = read_profile_csv(opts.profile)
        nyq = prof.nyquist_wavelength
        lam_lo = max(lam_default, nyq) if opts.lambda_min is None else opts.lambda_min
        if lam_lo < nyq * (1 - 1e-12):
            raise ValueError(f'--lambda-min {lam_lo:g} m is below the Nyquist wavelength '
                             f'{nyq:g} m of {opts.profile} (2 x its spacing {prof.dx:g} m)')
        lam_hi = opts.lambda_max
        # every wheelset crosses the span; the record is a whole number of slabs
        n_s = math.ceil((prof.length + offsets.max() - offsets.min()) / L - 1e-9)
        # the record must lie where the lines hold: at most pad after the span (a long train)
        case.update(profile=prof, record=(prof.x0, n_s * L), n_slabs=n_s, n_mu=None,
                    pad=max(DEFAULT_PAD, n_s * L - prof.length),
                    source=dict(kind='profile', file=str(opts.profile), x0_m=prof.x0,
                                dx_m=prof.dx, samples=int(prof.r.size),
                                span_m=[prof.x0, prof.x0 + prof.length],
                                periodic=False, outside_span='zero'))
        note = ''
    else:
        try:
            spec = spectrum(opts.spectrum)
        except KeyError as exc:
            raise ValueError(exc.args[0]) from None
        length = DEFAULT_LENGTH if opts.length is None else opts.length
        n_s = length / L
        if n_s < 1 - 1e-9 or abs(n_s - round(n_s)) > 1e-9 * max(1.0, n_s):
            raise ValueError(f'--length {length:g} m must be a whole number of slabs of '
                             f'{L:g} m (e.g. {max(1, round(n_s)) * L:g} m)')
        n_s = int(round(n_s))
        req_lo = lam_default if opts.lambda_min is None else opts.lambda_min
        lam_lo = max(req_lo, spec.lambda_min)
        lam_hi = min(opts.lambda_max, spec.lambda_max, length)
        if not lam_hi > lam_lo:
            raise ValueError(f'spectrum {spec.name} ({spec.lambda_min:.4g}-'
                             f'{spec.lambda_max:.4g} m) has no wavelength in {req_lo:g}-'
                             f'{min(opts.lambda_max, length):g} m (--lambda-min, '
                             f'--lambda-max, --length)')
        n = math.ceil(SAMPLES_PER_LAMBDA * length / lam_lo - 1e-9)
        seed = 0 if opts.seed is None else opts.seed
        prof = generate_profile(spec, length, length / n, lambda_min=lam_lo, lambda_max=lam_hi,
                                seed=seed)
        note = ('' if (lam_lo, lam_hi) == (req_lo, opts.lambda_max) else
                f'band kept {lam_lo:.4g}-{lam_hi:.4g} m: the requested {req_lo:g}-'
                f'{opts.lambda_max:g} m within the spectrum\'s {spec.lambda_min:.4g}-'
                f'{spec.lambda_max:.4g} m and the profile length {length:g} m')
        case.update(profile=prof, record=(0.0, length), n_slabs=n_s, spectrum=spec,
                    n_mu=opts.n_mu or n_s,
                    source=dict(kind='spectrum', name=spec.name, seed=seed, length_m=length,
                                dx_m=prof.dx, samples=int(prof.r.size), periodic=True,
                                spectrum_band_m=[spec.lambda_min, spec.lambda_max]))
    if sp_mode:
        case.update(table_case)
        case['f_max'] = table_case['f_max']
    elif opts.f_max is not None and opts.f_max <= min(speeds) / 3.6 / lam_hi:
        raise ValueError(f'--f-max {opts.f_max:g} Hz keeps no wavelength at '
                         f'{min(speeds):g} km/h (the longest, {lam_hi:.4g} m, is at '
                         f'{min(speeds) / 3.6 / lam_hi:.4g} Hz)')
    case.update(band=(lam_lo, lam_hi), band_note=note)
    return case


def parse_table_speeds(text):
    """--table-speeds 'KMH,KMH,...': finite, > 0, strictly increasing (ValueError)."""
    try:
        kmh = [float(w) for w in text.split(',')]
    except ValueError:
        raise ValueError(f'--table-speeds must be km/h values separated by commas, got '
                         f'{text!r}') from None
    if len(kmh) < 2 or not all(math.isfinite(v) and v > 0 for v in kmh) or \
            any(b <= a for a, b in zip(kmh, kmh[1:])):
        raise ValueError(f'--table-speeds must be at least 2 finite speeds > 0 km/h, '
                         f'increasing, got {text!r}')
    return kmh


def prepare_tables(opts, track, offsets):
    """--speed-profile: the roughness table's settings (a --table file is loaded and checked
    here) and the speed profile, read and checked against the table's top speed."""
    from fst_ros.roughness.path import read_speed_profile
    from fst_ros.roughness.table import RoughnessTable
    if opts.table is not None:
        table = RoughnessTable.load(opts.table, track=track, offsets=offsets)
        kmh = [float(v) * 3.6 for v in table.speeds]
        lam, f_max = table.lambda_min, table.f_max
    else:
        table = None
        kmh = (list(DEFAULT_SPEEDS_KMH) if opts.table_speeds is None
               else parse_table_speeds(opts.table_speeds))
        lam = TABLE_LAMBDA_MIN if opts.table_lambda_min is None else opts.table_lambda_min
        f_max = TABLE_F_MAX if opts.table_f_max is None else opts.table_f_max
    top = kmh[-1]
    prof = read_speed_profile(opts.speed_profile, max_kmh=top)
    return dict(table=table, table_file=opts.table, smooth_file=opts.smooth_table,
                table_kmh=kmh, lambda_min=lam, f_max=f_max, top_kmh=top,
                speed_profile=prof, step_m=opts.step_m,
                smooth_step_kmh=opts.smooth_step_kmh or SMOOTH_STEP_KMH)


def _bar(desc, disable):
    from tqdm import tqdm
    bar = tqdm(desc=desc, unit='mu', disable=disable, leave=False)
    return bar, (lambda count: bar.update(count - bar.n))


def run_speed(case, kmh, no_progress):
    """Response, periodogram and (spectrum) expected PSD at one speed, with timings."""
    v = kmh / 3.6
    lam_lo, lam_hi = case['band']
    x = record_positions(case['record'][0], case['record'][1], lam_lo, case['track'].L)
    bar, progress = _bar(f'{kmh:g} km/h: response', no_progress)
    t0 = time.perf_counter()
    res = roughness_response(case['track'], case['train'], v, case['profile'], x=x,
                             lambda_min=lam_lo, lambda_max=lam_hi, f_max=case['f_max'],
                             joint=case['joint'], pad=case.get('pad', DEFAULT_PAD),
                             progress=progress)
    t_res = time.perf_counter() - t0
    bar.close()
    out = dict(kmh=kmh, res=res, pgram=periodogram(res), t_res=t_res, expected=None, t_psd=0.0)
    if case['spectrum'] is not None:
        bar, progress = _bar(f'{kmh:g} km/h: expected PSD', no_progress)
        t0 = time.perf_counter()
        out['expected'] = force_psd(case['track'], case['train'], v, case['spectrum'],
                                    lambda_min=lam_lo, lambda_max=lam_hi, f_max=case['f_max'],
                                    n_mu=case['n_mu'], progress=progress)
        out['t_psd'] = time.perf_counter() - t0
        bar.close()
    return out


def write_speed(out, run):
    """The CSVs and the force-against-position PNG of one speed; returns the file names."""
    res, pg, tag = run['res'], run['pgram'], f'{run["kmh"]:g}kmh'
    n_w = res.n_wheelsets
    ws = range(1, n_w + 1)
    header = ['x_m'] + [f'{name}_{j}_{unit}' for j in ws for name, unit in (
        ('chainage', 'm'), ('roughness', 'm'), ('force', 'N'), ('roughness_force', 'N'),
        ('rail', 'm'))]
    cols = [res.x]
    for j in range(n_w):
        cols += [res.positions[j], res.roughness[j], res.total_force[j], res.force[j],
                 res.total_rail[j]]
    names = [f'force_vs_position_{tag}.csv', f'force_spectrum_{tag}.csv',
             f'third_octaves_{tag}.csv', f'force_vs_position_{tag}.png']
    write_csv(out / names[0], header, np.column_stack(cols).tolist(), digits=17)
    psd_header = ['f_Hz'] + [f'psd_{j}_N2_per_Hz' for j in ws]
    write_csv(out / names[1], psd_header, np.column_stack([pg.f, pg.psd.T]).tolist(),
              digits=17)
    bands = _bands(run)
    centres = bands[0][0]
    header = ['centre_Hz'] + [f'level_{j}_dB' for j in ws]
    table = [centres, bands[0][1].T]
    if run['expected'] is not None:
        ex = run['expected']
        names.insert(2, f'expected_force_spectrum_{tag}.csv')
        write_csv(out / names[2], psd_header, np.column_stack([ex.f, ex.psd.T]).tolist(),
                  digits=17)
        header += [f'expected_level_{j}_dB' for j in ws]
        table.append(bands[1][1].T)
    write_csv(out / f'third_octaves_{tag}.csv', header,
              np.column_stack(table).tolist() if centres.size else [], digits=17)
    position_figure(out / f'force_vs_position_{tag}.png', res, run['kmh'])
    return names


def speed_summary(case, run):
    """The summary entry of one speed (JSON-ready)."""
    res, v = run['res'], run['kmh'] / 3.6
    lam_lo, lam_hi = case['band']
    f_hi = v / lam_lo if case['f_max'] is None else min(v / lam_lo, case['f_max'])
    rms = res.dynamic_rms()
    total = res.total_force
    wheelsets = []
    for j in range(res.n_wheelsets):
        load = float(res.static_loads[j])
        w = dict(wheelset=j + 1, offset_m=float(res.offsets[j]), static_load_N=load,
                 rms_force_N=float(rms[j]), max_force_N=float(total[j].max()),
                 min_force_N=float(total[j].min()), dmf_max=float(total[j].max() / load),
                 dmf_min=float(total[j].min() / load),
                 loss_of_contact=bool(res.loss_of_contact[j]))
        if run['expected'] is not None:
            w['expected_rms_force_N'] = float(run['expected'].rms()[j])
        wheelsets.append(w)
    entry = dict(speed_kmh=run['kmh'], speed_m_s=v, band_m=[lam_lo, lam_hi],
                 band_Hz=[v / lam_hi, f_hi], n_lines=res.info['n_lines'],
                 record_m=[float(res.x[0]), case['record'][0] + case['record'][1]],
                 n_samples=int(res.x.size), periodogram_df_Hz=run['pgram'].df,
                 time_response_s=run['t_res'], wheelsets=wheelsets)
    if run['expected'] is not None:
        entry.update(n_lines_expected=run['expected'].info['n_lines'],
                     expected_df_Hz=run['expected'].df, time_expected_psd_s=run['t_psd'])
    return entry


def summary_text(summary):
    """The human-readable summary.txt."""
    s = summary
    src = s['source']
    what = (f'profile {src["file"]} ({src["samples"]} samples, dx {src["dx_m"]:g} m, zero '
            f'outside {src["span_m"][0]:g}-{src["span_m"][1]:g} m)' if src['kind'] == 'profile'
            else f'spectrum {src["name"]}, seed {src["seed"]}, {src["length_m"]:g} m periodic '
                 f'({src["samples"]} samples, dx {src["dx_m"]:.4g} m)')
    lines = [f'{PROG}: {what}', f'vehicle: {s["vehicle"]}; track: {s["track"]}',
             f'band kept: {s["band_m"][0]:.4g}-{s["band_m"][1]:.4g} m'
             + (f', f <= {s["f_max_Hz"]:g} Hz' if s['f_max_Hz'] is not None else '')]
    if s['band_note']:
        lines.append(f'note: {s["band_note"]}')
    if s.get('speed_profile'):
        lines += profile_text(s) + [f'total time {s["time_s"]:.1f} s']
        return '\n'.join(lines) + '\n'
    head = (f'{"km/h":>6} {"ws":>3} {"rms N":>10} {"expected":>10} {"max N":>10} '
            f'{"min N":>10} {"DMF max":>8} {"DMF min":>8} {"contact":>8} {"band Hz":>15} '
            f'{"lines":>6} {"time s":>7}')
    lines += ['', head]
    for e in s['speeds']:
        t = e['time_response_s'] + e.get('time_expected_psd_s', 0.0)
        for w in e['wheelsets']:
            exp = w.get('expected_rms_force_N')
            lines.append(
                f'{e["speed_kmh"]:>6g} {w["wheelset"]:>3} {w["rms_force_N"]:>10.2f} '
                f'{"-" if exp is None else f"{exp:.2f}":>10} {w["max_force_N"]:>10.0f} '
                f'{w["min_force_N"]:>10.0f} {w["dmf_max"]:>8.4f} {w["dmf_min"]:>8.4f} '
                f'{"LOST" if w["loss_of_contact"] else "ok":>8} '
                f'{e["band_Hz"][0]:>7.3g}-{e["band_Hz"][1]:<7.4g} {e["n_lines"]:>6} '
                f'{t:>7.1f}')
    lines += ['', 'rms: of the roughness force about its mean over the record; expected: '
              'the rms of the expected (slab-phase averaged) PSD; max/min/DMF: the total '
              'force', f'total time {s["time_s"]:.1f} s']
    return '\n'.join(lines) + '\n'


def main_speed_profile(case, opts, out, t_start):
    """The --speed-profile run of :func:`main` (after the checks)."""
    log = print
    try:
        session = compute_session(opts, prog=PROG, log=log)
    except (ComputeError, ValueError) as exc:
        print(f'{PROG}: {exc}', file=sys.stderr)
        return 2
    try:
        with session:
            res, info = run_speed_profile(case, opts, out, log)
    except ValueError as exc:                   # a --smooth-table file that does not fit
        print(f'{PROG}: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f'{PROG}: interrupted; {out} holds an unfinished run (no summary.json)',
              file=sys.stderr)
        return 130
    written = write_profile_outputs(out, res)
    entry = profile_summary(case, res, info)
    summary = dict(program=PROG, source=case['source'], vehicle=case['vehicle'],
                   track=case['track_file'], band_m=list(case['band']),
                   band_requested_m=[case['lambda_min'], opts.lambda_max],
                   band_note=case['band_note'], f_max_Hz=case['f_max'],
                   joint_m=case['joint'], n_slabs=case['n_slabs'], n_mu=None, speeds=[],
                   speed_profile=entry, time_s=time.perf_counter() - t_start)
    write_summary(out, summary, summary_text(summary))
    lost = [w['wheelset'] for w in entry['wheelsets'] if w['loss_of_contact']]
    if lost:
        print(f'{PROG}: warning: loss of contact, wheelset(s) {", ".join(map(str, lost))} '
              f'(the linear contact model is invalid there)', file=sys.stderr)
    print('speed profile: rms roughness force '
          + ', '.join(f'{w["rms_force_N"]:.1f}' for w in entry['wheelsets'])
          + f' N; DMF max {max(w["dmf_max"] for w in entry["wheelsets"]):.4f}; quasi-steady '
          f'estimate max {max(w["max_quasi_steady_error_N"] for w in entry["wheelsets"]):.3g}'
          f' N, above {100 * QS_FLAG_FRACTION:g} % of the rms on '
          f'{100 * max(w["quasi_steady_flagged_fraction"] for w in entry["wheelsets"]):.1f} '
          f'% of the path; {entry["n_samples"]} samples, {summary["time_s"]:.1f} s')
    print(f'wrote {out}/: {len(written) + 2} files (summary.json, summary.txt, '
          f'{", ".join(written)})')
    return 0


def main(argv=None):
    """Run fst-roughness; returns the exit code (0, or 2 for bad input)."""
    try:
        opts = build_parser().parse_args(argv)
    except SystemExit as exc:                   # --help (0) or a one-line usage error (2)
        return exc.code
    if opts.speed_profile is None and (opts.workers is not None or opts.scheduler or
                                       opts.cluster or opts.shards or opts.no_shards):
        print(f'{PROG}: --workers, --scheduler, --cluster and --shards are for the tables of '
              f'--speed-profile', file=sys.stderr)
        return 2
    try:
        case = prepare(opts)
        out = run_dir(opts.out)                 # an old run no longer looks done
    except (ValueError, OSError) as exc:        # ParameterError, ProfileError are ValueErrors
        print(f'{PROG}: {exc}', file=sys.stderr)
        return 2
    if case['band_note']:
        print(f'note: {case["band_note"]}')
    t_start = time.perf_counter()
    if opts.speed_profile is not None:
        return main_speed_profile(case, opts, out, t_start)
    runs, written = [], []
    try:
        for kmh in case['speeds']:
            run = run_speed(case, kmh, opts.no_progress)
            written += write_speed(out, run)
            runs.append(run)
            lost = [j + 1 for j in np.flatnonzero(run['res'].loss_of_contact)]
            if lost:
                print(f'{PROG}: warning: loss of contact at {kmh:g} km/h, wheelset(s) '
                      f'{", ".join(map(str, lost))} (the linear contact model is invalid '
                      f'there)', file=sys.stderr)
    except KeyboardInterrupt:
        print(f'{PROG}: interrupted; {out} holds an unfinished run (no summary.json)',
              file=sys.stderr)
        return 130
    spectra_figure(out / 'spectra.png', runs)
    summary = dict(program=PROG, source=case['source'], vehicle=case['vehicle'],
                   track=case['track_file'], band_m=list(case['band']),
                   band_requested_m=case['lambda_requested'], band_note=case['band_note'],
                   f_max_Hz=case['f_max'], joint_m=case['joint'], n_slabs=case['n_slabs'],
                   n_mu=case['n_mu'], speeds=[speed_summary(case, r) for r in runs],
                   time_s=time.perf_counter() - t_start)
    write_summary(out, summary, summary_text(summary))
    for e in summary['speeds']:
        print(f'{e["speed_kmh"]:g} km/h: rms roughness force '
              + ', '.join(f'{w["rms_force_N"]:.1f}' for w in e['wheelsets'])
              + f' N; DMF max {max(w["dmf_max"] for w in e["wheelsets"]):.4f}, min '
              f'{min(w["dmf_min"] for w in e["wheelsets"]):.4f}; {e["n_lines"]} lines, '
              f'{e["time_response_s"] + e.get("time_expected_psd_s", 0.0):.1f} s')
    print(f'wrote {out}/: {len(written) + 3} files (summary.json, summary.txt, spectra.png, '
          f'and per speed force_vs_position, force_spectrum, third_octaves)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
