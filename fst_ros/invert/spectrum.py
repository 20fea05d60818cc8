"""Third-octave spectra of the force on the tunnel invert; the insertion loss of a floating slab.

**What is compared.** The source a rigid tunnel receives is the total force the track puts on
its invert under the train, ``sum_j F_j(t)`` (N). It is exact per line: a contact force
``P exp(i w t)`` of any wheelset puts ``T(w) P exp(i w t)`` on the invert, with the
cross-section transmissibility T of :func:`fst_ros.invert.uniform.transmissibility` (slab
joints and bending drop out of the *total*; they shape its distribution over the slabs, see
:mod:`fst_ros.invert.history`). So the three tracks differ by T (floating slab or direct
fixation) and by the contact forces their receptances produce.

**Parts.** For a stationary random rail roughness of one-sided PSD G(k) (m^2/(rad/m)) the
roughness part is the slab-phase-averaged PSD (as :mod:`fst_ros.roughness.force_spectrum`):
a line k drives the force harmonics ``k + 2 pi q / L`` (rad/m of wheelset 1's chainage,
frequencies ``(k v + 2 pi q v / L) / 2 pi`` Hz, folded to f > 0), each wheelset's complex
amplitude ``A[c, w, q]`` per unit roughness, and the invert line
``T(w) sum_w A[c, w, q]`` (the wheelsets add coherently: they meet the same rail),

    G_inv(f) = sum of |T sum_w A|^2 G(k) dk / df     (N^2/Hz),  df = v dk / (2 pi).

On discrete slabs the static loads crossing the joints add deterministic lines at the
slab-passing harmonics ``n v / L`` (the smooth-rail solution: mean square ``2 |T(w_n) sum_w
P_wn|^2``); on uniform track there are none (the moving static load puts a constant total
on the invert). Band levels (:func:`fst_ros.roughness.force_spectrum.third_octave_levels`)
are ``10 log10(mean square in the band / 1 N^2)`` dB re 1 N of both parts.

**Insertion loss** of a track against direct fixation (the same rail on the same pads on the
rigid invert): ``IL = L_direct - L_track`` per band (dB; positive = the slab isolates).

Units: N, m, m/s, Hz, dB re 1 N.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from fst_ros.invert.uniform import transmissibility, uniform_transfer_lines
from fst_ros.roughness import response as rr
from fst_ros.roughness.force_spectrum import line_grid, third_octave_levels, transfer_lines
from fst_ros.vehicle.train import VehicleModel
from fst_ros.vehicle.train_coupling import steady_response

#: the tracks of an insertion-loss study
TRACKS = ('discrete', 'continuous', 'direct')
DEFAULT_N_MU = 8
#: lowest third-octave band centre reported, Hz
DEFAULT_F_LO = 2.0


@dataclass
class InvertSpectrum:
    """Force on the invert (total under the train) and contact forces at one speed."""

    speed: float                 #: m/s
    track: str                   #: 'discrete', 'continuous' or 'direct'
    f: np.ndarray                #: (n_f,) Hz, bin centres of the roughness part
    df: float                    #: Hz, bin width
    psd: np.ndarray              #: (n_f,) N^2/Hz, roughness part of the invert force
    contact_psd: np.ndarray      #: (n_w, n_f) N^2/Hz, roughness part of each contact force
    line_f: np.ndarray           #: (n_l,) Hz, slab-passing harmonics n v / L (n >= 1)
    line_power: np.ndarray       #: (n_l,) N^2, mean square of the invert force at each
    contact_line_power: np.ndarray   #: (n_w, n_l) N^2, the same for each contact force
    info: dict = field(default_factory=dict)

    def third_octaves(self, f_lo=DEFAULT_F_LO, f_hi=None, parts=('roughness', 'joints')):
        """(centres Hz, levels dB re 1 N) of the invert force over third-octave bands.

        ``parts`` selects the roughness part and/or the slab-joint lines.
        """
        f, p = self._power(self.psd[None] * self.df, self.line_power[None], parts)
        return third_octave_levels(f, p[0], f_lo=f_lo, f_hi=f_hi or self.f_top)

    def contact_third_octaves(self, f_lo=DEFAULT_F_LO, f_hi=None,
                              parts=('roughness', 'joints')):
        """(centres Hz, levels (n_w, n_b) dB re 1 N) of each wheelset's contact force."""
        f, p = self._power(self.contact_psd * self.df, self.contact_line_power, parts)
        return third_octave_levels(f, p, f_lo=f_lo, f_hi=f_hi or self.f_top)

    def _power(self, rough, lines, parts):
        f = np.concatenate([self.f, self.line_f])
        use_r = 'roughness' in parts
        use_l = 'joints' in parts
        p = np.concatenate([rough * use_r, lines * use_l], axis=-1)
        return f, p

    @property
    def f_top(self):
        """Highest frequency with roughness power, Hz."""
        nz = np.flatnonzero(self.psd > 0)
        return float(self.f[nz[-1]] + 0.5 * self.df) if nz.size else float(self.f[-1])

    def rms(self):
        """(roughness part, slab-joint lines) rms of the invert force, N."""
        return (math.sqrt(float(self.psd.sum() * self.df)),
                math.sqrt(float(self.line_power.sum())))


def track_variant(track, name):
    """The track of an insertion-loss study: 'discrete' (slab_joints 'free'), 'continuous'
    (the same slab without joints) or 'direct' (direct fixation: returned as the track itself,
    only its rail and pads are used)."""
    if name == 'discrete':
        return dataclasses.replace(track, slab_joints='free')
    if name == 'continuous':
        return dataclasses.replace(track, slab_joints='continuous')
    if name == 'direct':
        return track
    raise ValueError(f'track must be one of {TRACKS}, got {name!r}')


def invert_psd(track, train, speed, spectrum, *, kind='discrete', method='periodic-fourier',
               lambda_min=rr.DEFAULT_LAMBDA_MIN, lambda_max=rr.DEFAULT_LAMBDA_MAX, f_max=None,
               n_mu=DEFAULT_N_MU, band=rr.DEFAULT_BAND, settings=None, progress=None,
               lines=None, solution=None):
    """Spectrum of the force on the invert for a random roughness, at one constant speed.

    Parameters
    ----------
    track : TrackParams
        The floating-slab track (its ``slab_joints`` is overridden by ``kind``).
    train : TrainParams, VehicleParams or VehicleModel
    speed : float
        m/s (> 0).
    spectrum : object with ``psd(k)``
        One-sided roughness PSD, m^2/(rad/m) over k in rad/m
        (:func:`fst_ros.roughness.spectra.spectrum`).
    kind : str
        'discrete' (the slabs with free ends), 'continuous' or 'direct' (direct fixation).
    method : str
        'periodic-fourier' (the Bloch coupling, any slab track) or 'closed-form' (uniform track
        only: 'continuous' by residues; 'direct' always uses it).
    lambda_min, lambda_max : float
        Roughness wavelength band, m. ``f_max``: highest excitation frequency kept, Hz.
    n_mu : int
        Lines per slab wavenumber 2 pi / L (resolution v / (n_mu L) Hz).
    band : int
        Harmonics coupled by the joints, |p - n| <= band.
    lines : ndarray, optional
        The contact force per unit roughness of the lines (:func:`contact_lines` on the same
        grid), when already computed.
    solution : TrainSolution, optional
        The smooth-rail steady solution at this speed (discrete slabs), when already solved.

    Returns
    -------
    InvertSpectrum
    """
    speed = float(speed)
    if not (math.isfinite(speed) and speed > 0.0):
        raise ValueError(f'the invert-force spectrum needs a speed > 0 m/s, got {speed}')
    if method not in ('periodic-fourier', 'closed-form'):
        raise ValueError(f"method must be 'periodic-fourier' or 'closed-form', got {method!r}")
    model = VehicleModel.from_params(train)
    tr = track_variant(track, kind)
    L = tr.L
    j, k, dk = line_grid(lambda_min, lambda_max, f_max, speed, L, n_mu)
    closed = kind == 'direct' or (kind == 'continuous' and method == 'closed-form')
    if kind == 'discrete' and method == 'closed-form':
        raise ValueError('the closed form is for uniform track (continuous or direct)')
    tkind = 'direct' if kind == 'direct' else 'slab'
    A = (contact_lines(tr, model, speed, k, kind, closed, band, settings, progress)
         if lines is None else lines)
    q = np.arange(-band, band + 1)
    kq = k[:, None] + 2.0 * math.pi * q[None, :] / L                     # (n_c, nb) rad/m
    T = transmissibility(tr, kq * speed, tkind)
    inv = T * A.sum(axis=1)                                               # (n_c, nb)
    G = np.asarray(spectrum.psd(k), dtype=float) * dk                     # m^2 per line
    idx = (np.abs(j[:, None] + 0.5 + q[None, :] * n_mu) - 0.5).astype(int)
    n_f = int(idx.max()) + 1 if idx.size else 1
    df = speed * dk / (2.0 * math.pi)
    psd = np.zeros(n_f)
    np.add.at(psd, idx.ravel(), (np.abs(inv) ** 2 * G[:, None]).ravel())
    cpsd = np.zeros((model.n_wheelsets, n_f))
    for w in range(model.n_wheelsets):
        np.add.at(cpsd[w], idx.ravel(), (np.abs(A[:, w]) ** 2 * G[:, None]).ravel())
    line_f, line_p, cline_p, S = _joint_lines(tr, model, speed, kind, tkind, settings,
                                              solution)
    return InvertSpectrum(speed=speed, track=kind, f=(np.arange(n_f) + 0.5) * df, df=df,
                          psd=psd / df, contact_psd=cpsd / df, line_f=line_f,
                          line_power=line_p, contact_line_power=cline_p,
                          info=dict(n_lines=int(k.size), n_mu=int(n_mu), band=int(band),
                                    lambda_min=float(lambda_min),
                                    lambda_max=float(lambda_max), f_max=f_max,
                                    method='closed-form' if closed else 'periodic-fourier',
                                    S_smooth=S))


def contact_lines(tr, model, speed, k, kind, closed, band, settings=None, progress=None):
    """Contact force per unit roughness amplitude of the lines k (rad/m): (n_c, n_w, 2 band +
    1) N/m, by the closed form on uniform track (``closed``) or the Bloch coupling."""
    if closed:
        A = np.zeros((k.size, model.n_wheelsets, 2 * band + 1), dtype=complex)
        A[:, :, band] = uniform_transfer_lines(tr, model, speed, k,
                                               kind='direct' if kind == 'direct' else 'slab')
        return A
    return transfer_lines(tr, model, speed, k, band=band, settings=settings, progress=progress)


def _joint_lines(tr, model, speed, kind, tkind, settings, solution=None):
    """Slab-passing lines (f Hz, invert mean square N^2, contact mean square (n_w, n) N^2)."""
    if kind != 'discrete':
        z = np.zeros(0)
        return z, z, np.zeros((model.n_wheelsets, 0)), 0
    sol = (solution if solution is not None
           else steady_response(tr, model, speed, settings=settings))
    n = np.arange(1, sol.S + 1)
    P = sol.force[:, sol.S + n]                                           # (n_w, n)
    w = 2.0 * math.pi * n * speed / tr.L
    inv = transmissibility(tr, w, tkind) * P.sum(axis=0)
    return n * speed / tr.L, 2.0 * np.abs(inv) ** 2, 2.0 * np.abs(P) ** 2, int(sol.S)


@dataclass
class InsertionLoss:
    """Third-octave levels of the invert force of each track and the insertion losses."""

    speed: float                 #: m/s
    centres: np.ndarray          #: (n_b,) Hz
    levels: dict                 #: track name -> (n_b,) dB re 1 N (roughness + joints)
    roughness_levels: dict       #: track name -> (n_b,) dB re 1 N, roughness part only
    spectra: dict                #: track name -> InvertSpectrum
    #: track name -> (n_b,) dB re 1 N^2 s: one slab's force during the passage (band energy)
    slab_levels: dict = field(default_factory=dict)
    passages: dict = field(default_factory=dict)   #: track name -> PassageSpectrum
    solution: object = None      #: the discrete slabs' smooth-rail TrainSolution (or None)

    def insertion_loss(self, name, parts='all'):
        """(n_b,) dB: L_direct - L_name (positive: isolation); ``parts`` 'all' or
        'roughness' (the total force on the invert) or 'slab' (one slab's force during the
        passage, both parts). NaN where a band holds no force."""
        lv = {'all': self.levels, 'roughness': self.roughness_levels,
              'slab': self.slab_levels}[parts]
        with np.errstate(invalid='ignore'):
            out = lv['direct'] - lv[name]
        return np.where(np.isfinite(out), out, np.nan)


def insertion_loss(track, train, speed, spectrum, *, tracks=TRACKS, f_lo=DEFAULT_F_LO,
                   f_hi=None, passage=True, lambda_min=rr.DEFAULT_LAMBDA_MIN,
                   lambda_max=rr.DEFAULT_LAMBDA_MAX, f_max=None, n_mu=DEFAULT_N_MU,
                   band=rr.DEFAULT_BAND, method='periodic-fourier', settings=None,
                   progress=None):
    """Invert-force spectra of ``tracks`` at one speed and their insertion loss.

    The roughness and numerical parameters are those of :func:`invert_psd` (``method``
    applies to the continuous slab; the discrete slabs always take the Periodic-Fourier
    coupling, direct fixation the closed form); ``f_lo``,
    ``f_hi`` (Hz) the range of band centres (default up to the highest roughness frequency).
    With ``passage`` also one slab's passage spectra
    (:func:`fst_ros.invert.passage.passage_spectrum`) from the same contact-force lines.
    ``progress(name)`` is called after each track. Returns an :class:`InsertionLoss`;
    'direct' is always computed (the reference).
    """
    from fst_ros.invert.passage import passage_spectrum     # (it imports this module)
    names = list(dict.fromkeys(list(tracks) + ['direct']))
    model = VehicleModel.from_params(train)
    common = dict(lambda_min=lambda_min, lambda_max=lambda_max, f_max=f_max, n_mu=n_mu,
                  band=band, settings=settings)
    spectra, passages = {}, {}
    solution = None
    for name in names:
        tr = track_variant(track, name)
        closed = name == 'direct' or (name == 'continuous' and method == 'closed-form')
        k = line_grid(lambda_min, lambda_max, f_max, float(speed), tr.L, n_mu)[1]
        A = contact_lines(tr, model, float(speed), k, name, closed, band, settings)
        if name == 'discrete':
            solution = steady_response(tr, model, float(speed), settings=settings)
        sol = solution if name == 'discrete' else None
        spectra[name] = invert_psd(track, model, speed, spectrum, kind=name,
                                   method='closed-form' if closed else 'periodic-fourier',
                                   lines=A, solution=sol, **common)
        if passage:
            passages[name] = passage_spectrum(track, model, speed, spectrum, kind=name,
                                              lines=A, solution=sol, **common)
        if progress is not None:
            progress(name)
    top = f_hi or min(s.f_top for s in spectra.values())
    levels, rough = {}, {}
    for name, sp in spectra.items():
        centres, levels[name] = sp.third_octaves(f_lo, top)
        rough[name] = sp.third_octaves(f_lo, top, parts=('roughness',))[1]
    slab = {name: ps.third_octaves(f_lo, top)[1] for name, ps in passages.items()}
    return InsertionLoss(speed=float(speed), centres=centres, levels=levels,
                         roughness_levels=rough, spectra=spectra, slab_levels=slab,
                         passages=passages, solution=solution)
