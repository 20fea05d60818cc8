"""One design point of a sweep: a track, a vehicle and a speed, evaluated as one task.

:func:`evaluate_point` is the sweep's task function (module level, so that worker processes
can run it): it takes one job tuple (:func:`point_job`) of plain values and dataclasses and
returns a dict of plain data (floats, ints, str, numpy arrays), with every roughness line and
Bloch parameter of the point inside it, computed in the calling process.

**Metrics** (units and sign):

- ``dmf`` (n_w,): max over one slab period of each wheelset's contact force / its static
  load (smooth rail, static loads + slab joints, harmonic balance of the whole vehicle: the
  ``dmf_max`` of :func:`fst_ros.vehicle.train_dmf.train_dmf_curves`); ``dmf_min`` the min;
- ``invert_level_dB``: the overall level of the total force on the invert under the vehicle
  on the discrete slabs, ``10 log10(sum of the third-octave band mean squares / 1 N^2)``
  dB re 1 N, the bands of :func:`fst_ros.invert.spectrum.insertion_loss` from ``f_lo`` up to
  the top band (roughness + slab-joint lines, as ``fst-invert`` computes them);
  ``invert_level_continuous_dB``, ``invert_level_direct_dB`` the same for the continuous slab
  and direct fixation;
- ``il_dB``: the single-number insertion loss of the discrete slabs against direct fixation,
  ``invert_level_direct_dB - invert_level_dB`` (dB, positive = isolation);
  ``il_continuous_dB`` the same for the continuous slab (both come from the same
  insertion_loss call: it computes the three tracks);
- ``band_il_dB``, ``band_il_continuous_dB``: the insertion loss of one third-octave band
  (dB, NaN when no band was asked for or it holds no force).

Units: m, m/s, N, Hz, dB re 1 N.
"""
from __future__ import annotations

import math
import time

import numpy as np

from fst_ros.invert.spectrum import DEFAULT_F_LO, DEFAULT_N_MU, TRACKS, insertion_loss
from fst_ros.roughness.response import DEFAULT_LAMBDA_MAX, DEFAULT_LAMBDA_MIN
from fst_ros.roughness.spectra import spectrum as roughness_spectrum
from fst_ros.track.params import TrackParams
from fst_ros.vehicle.params import TrainParams, VehicleParams

#: the continuous slab's contact forces by the residue closed form, as fst-invert does
CONTINUOUS_METHOD = 'closed-form'
DEFAULT_SPECTRUM = 'cnossos-iso3095'
#: a band asked for by its frequency is the third-octave band whose centre is within this
#: fraction of it (nominal centres such as 31.5 or 63 Hz are within 1.3 % of 10^(n/10))
BAND_TOLERANCE = 0.05
#: the metrics of a point a sweep maps: key -> (label, unit, the better direction)
METRICS = {
    'dmf_max': ('DMF, max over the wheelsets', '-', 'min'),
    'invert_level_dB': ('total invert-force level', 'dB re 1 N', 'min'),
    'il_dB': ('insertion loss against direct fixation', 'dB', 'max'),
}


def point_job(track, vehicle, speed, *, spectrum=DEFAULT_SPECTRUM,
              lambda_min=DEFAULT_LAMBDA_MIN, lambda_max=DEFAULT_LAMBDA_MAX, f_max=None,
              f_lo=DEFAULT_F_LO, n_mu=DEFAULT_N_MU, band_hz=None):
    """The job tuple of one point (the argument of :func:`evaluate_point`).

    Parameters
    ----------
    track : TrackParams
        The design (its ``slab_joints`` is set per compared track by insertion_loss).
    vehicle : VehicleParams or TrainParams
    speed : float
        m/s, > 0.
    spectrum : str
        Name of the roughness spectrum (:func:`fst_ros.roughness.spectra.spectrum`).
    lambda_min, lambda_max : float
        Roughness wavelength band, m.
    f_max : float, optional
        Highest excitation frequency, Hz (None: v / lambda_min).
    f_lo : float
        Lowest band centre, Hz.
    n_mu : int
        Roughness lines per slab wavenumber 2 pi / L.
    band_hz : float, optional
        Centre of the band whose insertion loss is reported, Hz.

    Returns
    -------
    tuple
        (track, vehicle, speed, spectrum, lambda_min, lambda_max, f_max, f_lo, n_mu, band_hz)
        of plain values (no NaN, so equal jobs compare equal): ``f_max`` math.inf for no
        limit, ``band_hz`` 0.0 for none.
    """
    if not isinstance(track, TrackParams):
        raise TypeError(f'track must be TrackParams, got {type(track).__name__}')
    if not isinstance(vehicle, (VehicleParams, TrainParams)):
        raise TypeError(f'vehicle must be VehicleParams or TrainParams, got '
                        f'{type(vehicle).__name__}')
    return (track, vehicle, float(speed), str(spectrum), float(lambda_min), float(lambda_max),
            math.inf if f_max is None else float(f_max), float(f_lo), int(n_mu),
            0.0 if band_hz is None else float(band_hz))


def overall_level(levels):
    """Energy sum of band levels (dB re 1 N): ``10 log10(sum 10^(L/10))``, dB re 1 N.

    Empty bands (-inf or NaN) add nothing; -inf when every band is empty."""
    levels = np.asarray(levels, dtype=float)
    power = np.where(np.isfinite(levels), 10.0 ** (levels / 10.0), 0.0).sum()
    return 10.0 * math.log10(power) if power > 0 else -math.inf


def band_index(centres, band_hz):
    """Index of the band of ``centres`` (Hz) within BAND_TOLERANCE of ``band_hz``, or None
    (also for ``band_hz`` 0, NaN or None: no band)."""
    if band_hz is None or not (math.isfinite(band_hz) and band_hz > 0):
        return None
    centres = np.asarray(centres, dtype=float)
    if centres.size == 0:
        return None
    i = int(np.argmin(np.abs(centres / band_hz - 1.0)))
    return i if abs(centres[i] / band_hz - 1.0) <= BAND_TOLERANCE else None


def evaluate_point(job):
    """DMF, invert-force levels and insertion loss of one design x vehicle x speed.

    Parameters
    ----------
    job : tuple
        :func:`point_job`'s tuple.

    Returns
    -------
    dict
        Plain data (see the module docstring for the metrics):

        - 'dmf', 'dmf_min' (n_w,): max / min contact force over one slab period / static
          load of each wheelset (wheelset 1 first); 'dmf_max' float: the largest of 'dmf';
          'static_loads_N' (n_w,) N; 'S' int: harmonics of the smooth-rail solution;
          'truncation' float: its force truncation estimate / largest static load;
          'loss_of_contact' (n_w,) bool;
        - 'invert_level_dB', 'invert_level_continuous_dB', 'invert_level_direct_dB' float,
          dB re 1 N; 'il_dB', 'il_continuous_dB' float, dB (positive = isolation);
        - 'band_il_dB', 'band_il_continuous_dB', 'band_Hz' float (NaN without a band);
        - 'centres_Hz' (n_b,) Hz; 'levels_<track>_dB' (n_b,) dB re 1 N per track of
          :data:`~fst_ros.invert.spectrum.TRACKS` (-inf for an empty band);
        - 'time_s' float: computing time of the point, s.
    """
    (track, vehicle, speed, spectrum, lambda_min, lambda_max, f_max, f_lo, n_mu,
     band_hz) = job
    t0 = time.perf_counter()
    il = insertion_loss(track, vehicle, speed, roughness_spectrum(spectrum),
                        lambda_min=lambda_min, lambda_max=lambda_max,
                        f_max=None if math.isinf(f_max) else f_max, n_mu=n_mu, f_lo=f_lo,
                        passage=False, method=CONTINUOUS_METHOD)
    sol = il.solution
    d = sol.dmf()
    out = dict(dmf=d[:, 0].copy(), dmf_min=d[:, 1].copy(), dmf_max=float(d[:, 0].max()),
               static_loads_N=np.asarray(sol.static_loads, dtype=float).copy(),
               S=int(sol.S), truncation=float(sol.truncation_error),
               loss_of_contact=np.asarray(d[:, 1] <= 0.0))
    total = {name: overall_level(il.levels[name]) for name in TRACKS}
    out.update(invert_level_dB=total['discrete'],
               invert_level_continuous_dB=total['continuous'],
               invert_level_direct_dB=total['direct'],
               il_dB=total['direct'] - total['discrete'],
               il_continuous_dB=total['direct'] - total['continuous'])
    b = band_index(il.centres, band_hz)
    out.update(band_Hz=math.nan if b is None else float(il.centres[b]),
               band_il_dB=math.nan if b is None else float(il.insertion_loss('discrete')[b]),
               band_il_continuous_dB=(math.nan if b is None else
                                      float(il.insertion_loss('continuous')[b])))
    out['centres_Hz'] = np.asarray(il.centres, dtype=float).copy()
    for name in TRACKS:
        out[f'levels_{name}_dB'] = np.asarray(il.levels[name], dtype=float).copy()
    out['time_s'] = time.perf_counter() - t0
    return out
