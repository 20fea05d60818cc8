"""Spectra of the roughness-induced contact force: slab-phase-averaged PSD, third octaves, rms.

For stationary random roughness with the one-sided wavenumber PSD ``G(k)`` (m^2/(rad/m),
:mod:`fst_ros.roughness.spectra`) the force on the slab-periodic track is **cyclostationary**
with the period L/v: a roughness line at wavenumber k drives the force harmonics at
``f = |k v + q v / L|`` (Hz), q = -band..band, with the transfer ``T_q(k)`` (N/m) of
:func:`transfer_lines`. Averaged over the slab phase (over one period) the lines of independent
random phase add in power, so the one-sided force PSD is

    G_F(f) = sum over lines k and harmonics q with |k v / (2 pi) + q v / L| = f of
             |T_q(k)|^2 G(k) dk / df       (N^2/Hz),   df = v dk / (2 pi).

It is computed on lines ``k = 2 pi (mu_l + m) / L`` with ``mu_l = (l + 1/2) / n_mu``, so every
output lands on the frequency grid of spacing ``v / (n_mu L)`` (:func:`force_psd`). On jointless
track only q = 0 remains and ``G_F = G(k) / |alpha_w + alpha_r + 1/kH|^2 (2 pi / v)``.

Third-octave band levels (:func:`third_octave_levels`) are ``10 log10(sum of the mean square
in the band / (1 N)^2)`` dB re 1 N over base-ten bands (centres 10^(n/10) Hz, edges
10^(+-1/20) times the centre), as vibration engineers report them.

Units: N, m, m/s, Hz; contact force compressive positive; roughness downward positive.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fst_ros.roughness import response as rr
from fst_ros.roughness.bloch import wheelset_phases
from fst_ros.vehicle.train import VehicleModel

DEFAULT_N_MU = 32


def transfer_lines(track, train, speed, k, *, band=rr.DEFAULT_BAND, settings=None,
                   progress=None, receptance=None):
    """Force per unit roughness amplitude of every line: ``T`` (n_c, n_w, 2 band + 1), N/m.

    A rail roughness ``Re exp(i k x)`` (m) drives wheelset j's force at ``k + 2 pi q / L``
    (rad/m of wheelset 1's chainage) with the complex amplitude ``T[c, j, q + band]``; k in
    rad/m (> 0).
    """
    model = VehicleModel.from_params(train)
    k = np.atleast_1d(np.asarray(k, dtype=float))
    exc = rr.Excitation(k=k, R=wheelset_phases(model.offsets, k).T)
    return rr.solve_lines(track, model, float(speed), exc, band=band, settings=settings,
                          progress=progress, receptance=receptance)[0]


@dataclass
class ForceSpectrum:
    """Slab-phase-averaged one-sided force PSD of every wheelset at one speed."""

    speed: float                 #: m/s
    f: np.ndarray                #: (n_f,) Hz, uniform grid (bin centres)
    psd: np.ndarray              #: (n_w, n_f) N^2/Hz
    df: float                    #: Hz, bin width
    band: tuple                  #: (lambda_min, lambda_max) of the roughness, m
    info: dict = field(default_factory=dict)

    def rms(self):
        """(n_w,) rms of the roughness-induced force, N."""
        return np.sqrt(self.psd.sum(axis=1) * self.df)

    def third_octaves(self, f_lo=1.0, f_hi=None):
        """(centres Hz, levels (n_w, n_b) dB re 1 N) (:func:`third_octave_levels`)."""
        return third_octave_levels(self.f, self.psd * self.df, f_lo=f_lo, f_hi=f_hi)


def third_octave_levels(f, power, *, f_lo=1.0, f_hi=None):
    """Third-octave band levels of a line spectrum.

    Parameters
    ----------
    f : ndarray (n_f,)
        Line frequencies, Hz.
    power : ndarray (..., n_f)
        Mean square of each line, N^2.
    f_lo, f_hi : float
        Range of band centres, Hz (default up to the highest line).

    Returns
    -------
    centres : ndarray (n_b,)
        Band centre frequencies 10^(n/10) Hz.
    levels : ndarray (..., n_b)
        10 log10(band mean square / 1 N^2), dB re 1 N (-inf for an empty band).
    """
    f = np.asarray(f, dtype=float)
    power = np.asarray(power, dtype=float)
    f_hi = float(f.max()) if f_hi is None else float(f_hi)
    n = np.arange(math.ceil(10 * math.log10(f_lo) - 1e-9),
                  math.floor(10 * math.log10(f_hi) + 1e-9) + 1)
    centres = 10.0 ** (n / 10.0)
    edges = 10.0 ** ((n[:, None] + np.array([-0.5, 0.5])) / 10.0)
    levels = np.empty(power.shape[:-1] + (centres.size,))
    for b, (lo, hi) in enumerate(edges):
        sel = (f >= lo) & (f < hi)
        with np.errstate(divide='ignore'):
            levels[..., b] = 10.0 * np.log10(power[..., sel].sum(axis=-1))
    return centres, levels


def line_grid(lambda_min, lambda_max, f_max, speed, L, n_mu):
    """The roughness lines of a PSD evaluation: indices j, wavenumbers k = (j + 1/2) dk
    (rad/m) and dk = 2 pi / (n_mu L) (rad/m), for the band lambda_min..lambda_max (m) and
    frequencies k v / 2 pi <= f_max (Hz, None: no limit) at speed v (m/s)."""
    k_lo = 2.0 * math.pi / lambda_max
    k_hi = 2.0 * math.pi / lambda_min
    if f_max is not None:
        k_hi = min(k_hi, 2.0 * math.pi * f_max / speed)
    dk = 2.0 * math.pi / (n_mu * L)
    j = np.arange(math.ceil(k_lo / dk - 0.5), math.floor(k_hi / dk - 0.5) + 1)
    j = j[j >= 0]
    return j, (j + 0.5) * dk, dk


def force_psd(track, train, speed, spectrum, *, lambda_min=rr.DEFAULT_LAMBDA_MIN,
              lambda_max=rr.DEFAULT_LAMBDA_MAX, f_max=None, n_mu=DEFAULT_N_MU,
              band=rr.DEFAULT_BAND, settings=None, progress=None, receptance=None):
    """Slab-phase-averaged PSD of every wheelset's force for a stationary random roughness.

    Parameters
    ----------
    track : TrackParams
    train : TrainParams, VehicleParams or VehicleModel
    speed : float
        m/s (> 0).
    spectrum : object with ``psd(k)``
        One-sided roughness PSD, m^2/(rad/m) over k in rad/m.
    lambda_min, lambda_max : float
        Roughness wavelength band, m.
    f_max : float, optional
        Highest excitation frequency kept, Hz.
    n_mu : int
        Lines per slab wavenumber 2 pi / L (frequency resolution v / (n_mu L)).

    Returns
    -------
    ForceSpectrum
    """
    speed = float(speed)
    if not (math.isfinite(speed) and speed > 0.0):
        raise ValueError(f'the force spectrum needs a speed > 0 m/s, got {speed}')
    model = VehicleModel.from_params(train)
    L = track.L
    j, k, dk = line_grid(lambda_min, lambda_max, f_max, speed, L, n_mu)
    T = transfer_lines(track, model, speed, k, band=band, settings=settings, progress=progress,
                       receptance=receptance)
    G = np.asarray(spectrum.psd(k), dtype=float)
    q = np.arange(-band, band + 1)
    # output line index on the grid of spacing dk: (j + 1/2) + q n_mu, folded to f > 0
    idx = (j[:, None] + 0.5 + q[None, :] * n_mu)
    idx = np.abs(idx) - 0.5
    n_f = int(idx.max()) + 1 if idx.size else 1
    power = (np.abs(T) ** 2 * (G * dk)[:, None, None])               # (n_c, n_w, nb) N^2
    psd_power = np.zeros((model.n_wheelsets, n_f))
    for w in range(model.n_wheelsets):
        np.add.at(psd_power[w], idx.astype(int).ravel(), power[:, w, :].ravel())
    df = speed * dk / (2.0 * math.pi)
    f = (np.arange(n_f) + 0.5) * df
    return ForceSpectrum(speed=speed, f=f, psd=psd_power / df, df=df,
                         band=(float(lambda_min), float(lambda_max)),
                         info=dict(n_lines=int(k.size), n_mu=int(n_mu)))
