"""The force on one slab as a vehicle passes, as a spectrum: what a fixed point of the tunnel sees.

The total force on the invert (:mod:`.spectrum`) is the source seen from afar; a point of the
tunnel near the track sees the force under it, i.e. on one slab (length L, from a joint) as
the vehicle approaches, crosses and leaves: a transient of finite energy. Its Fourier
transform is exact without quadrature: a contact force ``A exp(i (w0 + w_n) t)`` of the
wheelset at ``v t + a`` puts on slab 0 the force ``A exp(i (w0 + w_n) t) G_n(v t + a)``
(:mod:`.bearing`), and with ``G_n(s) = exp(-2 pi i n s / L) (1/2 pi) int B_n(xi) exp(i xi s)
dxi`` its transform at Omega (``F(t) = 1/(2 pi) int F^(Omega) exp(i Omega t) dOmega``) is

    F^(Omega) = A exp(-2 pi i n a / L) B_n(xi) exp(i xi a) / v,   xi = (Omega - w0) / v,

one unit (node) solution per frequency. On the continuous slab the "slab" is a slab length of
it; on direct fixation a slab length of invert under the pads, ``B = K1 L mean(exp(-i kappa
x)) / (EI1 kappa^4 + K1 - m1 Omega^2)``, kappa = xi - 2 pi n / L.

The **energy spectral density** (one-sided, N^2 s/Hz) of the passage is ``E(f) =
2 |F^(2 pi f)|^2`` (Parseval: its integral over f > 0 is that of F(t)^2 over t); the smooth
part (static loads over the joints, deterministic) and, for a random roughness of PSD G(k)
(lines of independent random phase, the wheelsets coherent), the expected roughness part
``sum_lines G(k) dk (|Z(Omega)|^2 + |Z(-Omega)|^2)``, Z the transform per unit roughness
amplitude. Band levels are ``10 log10(band energy / (1 N^2 s))``, dB re 1 N^2 s.

Units: N, m, m/s, s, Hz; forces downward on the invert positive.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fst_ros.invert.bearing import mean_exp, slab_force_density
from fst_ros.invert.spectrum import contact_lines, track_variant
from fst_ros.roughness import response as rr
from fst_ros.roughness.force_spectrum import line_grid, third_octave_levels
from fst_ros.track import periodic_fourier as pf
from fst_ros.vehicle.train import VehicleModel
from fst_ros.vehicle.train_coupling import steady_response

#: frequency step of the passage spectra, Hz (a passage lasts about (vehicle + 4 L) / v)
DEFAULT_DF = 0.05


def patch_force_density(track, speed, omega, omega0, harmonics, kind='slab'):
    """B_n(xi) (n_omega, Nn) at xi = (omega - omega0) / v: the force on slab 0 per unit
    travelling rail load (N per N/m over the unit); ``kind`` 'slab' (the track's slabs,
    discrete or continuous) or 'direct' (a slab length of invert under the pads)."""
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    harm = np.atleast_1d(np.asarray(harmonics, dtype=int))
    xi = (omega - float(omega0)) / float(speed)
    if kind == 'direct':
        L = track.L
        kappa = xi[:, None] - 2.0 * math.pi * harm[None, :] / L
        K1 = track.k1 + 1j * omega[:, None] * track.c1
        d = track.EI1 * kappa ** 4 + K1 - track.m1 * omega[:, None] ** 2
        return K1 / d * L * mean_exp(-1j * kappa * L)
    sol = pf.solve_nodes(track, xi, float(omega0), float(speed), harm)
    return slab_force_density(track, sol, float(speed), float(omega0))


def smooth_harmonics(track, model, speed, kind, settings=None, solution=None):
    """(harmonics n, contact force harmonics P (n_w, Nn) N) of the smooth rail: the steady
    solution on discrete slabs (``solution``, a TrainSolution, if already solved at this
    speed), the static loads on uniform track."""
    if kind != 'discrete':
        return np.array([0]), model.static_loads[:, None].astype(complex)
    sol = (solution if solution is not None
           else steady_response(track, model, speed, settings=settings))
    return np.arange(-sol.S, sol.S + 1), sol.force


def passage_transform(track, speed, omega, omega0, amp, harmonics, offsets, kind='slab'):
    """Transform F^(omega) (n_omega,) N s of slab 0's force from the contact forces
    ``amp[w, j] exp(i (omega0 + w_n) t)`` (N, harmonics n = ``harmonics[j]``) of the wheelsets
    at ``v t + offsets[w]`` (module docstring)."""
    harm = np.asarray(harmonics, dtype=int)
    B = patch_force_density(track, speed, omega, omega0, harm, kind)       # (n_o, Nn)
    xi = (np.asarray(omega, dtype=float) - omega0) / speed
    a = np.asarray(offsets, dtype=float)
    ph = np.exp(-2j * math.pi * np.outer(a, harm) / track.L) * amp          # (n_w, Nn)
    return np.einsum('wn,on,ow->o', ph, B, np.exp(1j * np.outer(xi, a))) / speed


@dataclass
class PassageSpectrum:
    """Energy spectral density of one slab's force during a passage, at one speed."""

    speed: float                 #: m/s
    track: str                   #: 'discrete', 'continuous' or 'direct'
    f: np.ndarray                #: (n_f,) Hz, uniform bin centres
    df: float                    #: Hz
    smooth: np.ndarray           #: (n_f,) N^2 s/Hz, static loads (and joints)
    roughness: np.ndarray        #: (n_f,) N^2 s/Hz, expected roughness part
    info: dict = field(default_factory=dict)

    def third_octaves(self, f_lo=2.0, f_hi=None, parts=('roughness', 'smooth')):
        """(centres Hz, levels dB re 1 N^2 s) of the band energies of the chosen parts."""
        e = self.roughness * ('roughness' in parts) + self.smooth * ('smooth' in parts)
        return third_octave_levels(self.f, e * self.df, f_lo=f_lo, f_hi=f_hi or self.f[-1])

    def energy(self):
        """(smooth, roughness) energy of the passage, N^2 s."""
        return float(self.smooth.sum() * self.df), float(self.roughness.sum() * self.df)


def passage_spectrum(track, train, speed, spectrum, *, kind='discrete',
                     lambda_min=rr.DEFAULT_LAMBDA_MIN, lambda_max=rr.DEFAULT_LAMBDA_MAX,
                     f_max=None, n_mu=8, band=rr.DEFAULT_BAND, df=DEFAULT_DF, settings=None,
                     lines=None, solution=None):
    """One slab's force on the invert during a passage, as energy spectral densities.

    Parameters as :func:`fst_ros.invert.spectrum.invert_psd` (``kind`` 'discrete',
    'continuous' or 'direct'); ``df`` the frequency step (Hz); ``lines`` the contact forces
    of :func:`~fst_ros.invert.spectrum.contact_lines` and ``solution`` the smooth-rail
    TrainSolution (discrete slabs) if computed. The roughness part is the
    expectation over the random phases of a stationary roughness of PSD ``spectrum.psd(k)``
    (m^2/(rad/m)); the output grid reaches the highest roughness frequency plus the joints'
    band.

    Returns
    -------
    PassageSpectrum
    """
    speed = float(speed)
    if not (math.isfinite(speed) and speed > 0.0):
        raise ValueError(f'the passage spectrum needs a speed > 0 m/s, got {speed}')
    model = VehicleModel.from_params(train)
    tr = track_variant(track, kind)
    L = tr.L
    tkind = 'direct' if kind == 'direct' else 'slab'
    j, k, dk = line_grid(lambda_min, lambda_max, f_max, speed, L, n_mu)
    harm, P = smooth_harmonics(tr, model, speed, kind, settings, solution)
    # the grid holds the roughness lines and every harmonic they and the joints drive
    k_top = max(k.max() if k.size else 0.0, 2.0 * math.pi * (harm.max() + 1) / L)
    f_top = (k_top + 2.0 * math.pi * (band + 1) / L) * speed / (2.0 * math.pi)
    f = (np.arange(int(math.ceil(f_top / df))) + 0.5) * df
    omega = 2.0 * math.pi * f
    both = np.concatenate([omega, -omega])
    Zs = passage_transform(tr, speed, omega, 0.0, P, harm, model.offsets, tkind)
    smooth = 2.0 * np.abs(Zs) ** 2
    # roughness: the lines' contact forces, grouped by Bloch parameter
    A = (contact_lines(tr, model, speed, k, kind, kind != 'discrete', band, settings)
         if lines is None else lines)
    G = np.asarray(spectrum.psd(k), dtype=float) * dk
    q = np.arange(-band, band + 1)
    rough = np.zeros(f.size)
    omega_L = 2.0 * math.pi * speed / L
    for mu_g, idx, m_g in rr.group_by_mu(k, L):
        hg = np.unique((m_g[:, None] + q[None, :]).ravel())
        B = patch_force_density(tr, speed, both, mu_g * omega_L, hg, tkind)   # (2 n_f, Nn)
        xi = (both - mu_g * omega_L) / speed
        E = np.exp(1j * np.outer(xi, model.offsets))                          # (2 n_f, n_w)
        ph = np.exp(-2j * math.pi * np.outer(model.offsets, hg) / L)          # (n_w, Nn)
        col = np.searchsorted(hg, m_g[:, None] + q[None, :])
        amp = np.zeros((model.n_wheelsets, hg.size, idx.size), dtype=complex)
        for i, cols in enumerate(col):
            amp[:, cols, i] = A[idx[i]]
        amp *= ph[:, :, None]
        Z = sum((B * E[:, w, None]) @ amp[w] for w in range(model.n_wheelsets)) / speed
        rough += (np.abs(Z[:f.size]) ** 2 + np.abs(Z[f.size:]) ** 2) @ G[idx]
    return PassageSpectrum(speed=speed, track=kind, f=f, df=float(df), smooth=smooth,
                           roughness=rough, info=dict(n_lines=int(k.size), n_mu=int(n_mu)))


def smooth_passage(track, train, speed, x, *, kind='discrete', df=DEFAULT_DF, f_top=None,
                   settings=None, solution=None):
    """Slab 0's force on the invert (N) on smooth rail against wheelset 1's chainage x (m, from
    the joint starting slab 0), from the exact transform (module docstring) by a direct
    inverse Fourier sum: ``F(t) = df sum_k F^(2 pi f_k) exp(2 pi i f_k t)`` over
    ``f_k = (k + 1/2) df``, |f_k| <= ``f_top`` (default: every harmonic of the steady solution
    and the static loads' passage, until the transform is negligible), t = x / v.

    ``kind`` 'discrete', 'continuous' (a slab length of it) or 'direct' (a slab length of
    invert under the pads). The sum is periodic in t over 1/df (20 s at the default): x must
    span less than v / df. ``solution``: the steady TrainSolution at this speed, if solved.
    """
    speed = float(speed)
    if not (math.isfinite(speed) and speed > 0.0):
        raise ValueError(f'the passage needs a speed > 0 m/s, got {speed}')
    model = VehicleModel.from_params(train)
    tr = track_variant(track, kind)
    tkind = 'direct' if kind == 'direct' else 'slab'
    x = np.atleast_1d(np.asarray(x, dtype=float))
    if np.ptp(x) >= speed / df:
        raise ValueError(f'x spans {np.ptp(x):g} m, more than v / df = {speed / df:g} m')
    harm, P = smooth_harmonics(tr, model, speed, kind, settings, solution)
    if f_top is None:
        # the harmonics plus the static passage's band (wavenumbers of the track, ~ 4 rad/m)
        f_top = (harm.max() + 1) * speed / tr.L + 8.0 * speed / (2.0 * math.pi)
    f = (np.arange(int(math.ceil(f_top / df))) + 0.5) * df
    w = 2.0 * math.pi * np.concatenate([-f[::-1], f])
    Z = passage_transform(tr, speed, w, 0.0, P, harm, model.offsets, tkind)
    t = x / speed
    step = max(1, int(2 ** 22 // w.size))
    out = np.empty(x.size)
    for c in range(0, x.size, step):
        out[c:c + step] = (np.exp(1j * np.outer(t[c:c + step], w)) @ Z).real * df
    return out
