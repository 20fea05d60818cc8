"""The roughness-induced contact force and rail displacement of every wheelset: the public API.

:func:`roughness_response` takes a track, a vehicle (half vehicle or train), a constant speed
and a rail-roughness profile, and returns each wheelset's contact force and rail displacement
against the position of wheelset 1: the roughness part, and the total with the static load and
the slab-joint (parametric) part, which is linear and simply adds (:mod:`.bloch`).

**Profiles.** A profile is a set of cosines ``r(x) = sum a_i cos(k_i x + phi_i)`` (m, downward
positive; :class:`~fst_ros.roughness.profile.HarmonicComponents`, or the ``components`` of a
generated profile), or uniformly sampled (:class:`~fst_ros.roughness.profile.RoughnessProfile`,
e.g. from :func:`~fst_ros.roughness.profile.read_profile_csv`). Samples are a band-limited
signal: they are interpreted by band-limited interpolation, never piecewise-linearly (with
rigid contact every slope kink of a linear interpolant is an impulse of force). A sampled
profile is taken as **zero outside its span** (after the removal of its mean): its spectrum is
the continuous Fourier transform of its band-limited (sinc) interpolant, evaluated exactly at
the lines ``k_q = 2 pi q / Lambda`` of an analysis period ``Lambda = N_s L`` (a whole number of
slabs) that adds at least :data:`DEFAULT_PAD` m of smooth rail after the span, so that the
response to the span is not wrapped onto it. The force over the first metres of the span is
then the transient of a train entering the roughness (the record starts at the span's start;
``lead_in`` m of smooth rail before it can be added to the period to report the approach).
The lines repeat with the analysis period, so they give the record's answer only at the
chainages ``[start - lead_in, end + pad]`` of wheelset 1: others are refused (a ValueError,
:func:`check_chainages`), never wrapped. A profile whose span is already a whole number of
slabs can instead be taken as periodic (``periodic=True``; a generated profile is), valid at
every chainage, as are components. A generated profile whose samples were edited after
generation is refused (:meth:`~fst_ros.roughness.profile.RoughnessProfile.check_components`).

**Wavelength band.** Kept are the wavelengths ``lambda_min <= lambda <= lambda_max`` (defaults
:data:`DEFAULT_LAMBDA_MIN` and :data:`DEFAULT_LAMBDA_MAX`, or the profile's Nyquist wavelength
when that is longer) and, when ``f_max`` (Hz) is given, the frequencies ``v / lambda <= f_max``
(:func:`band_excitation`, shared with :mod:`fst_ros.invert`). With a roughness table the
table's band, lambda_min and f_max are the defaults, and a request beyond them is refused
(:func:`table_limits`); the result records what was applied.
There is no contact filter: the contact patch's attenuation of wavelengths below about its
length (~1 cm) is outside the default band.

**Numerics.** Per distinct Bloch parameter mu of the components the cross-receptances
``H(v, mu)`` are computed by the Periodic-Fourier method in the band ``|p - n| <= band``
(:data:`DEFAULT_BAND`: the coupling beyond it is below 2e-5 of max |H| on the reference track)
and centred on the components' harmonics (the shift identity), and the coupling is solved
(:func:`.bloch.solve_bloch`). Without ``f_max`` the cost grows with the number of harmonics
``L / lambda_min`` squared: about 1-10 s per mu at 0.1 m (docs/roughness.md).

Conventions: N, m, m/s; contact force compressive positive; displacements and roughness
downward positive; the slab phase of wheelset 1 is ``x - joint`` (m) with a slab joint at
chainage ``joint``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.fft import next_fast_len

from fst_ros.roughness import bloch
from fst_ros.roughness.profile import HarmonicComponents, RoughnessProfile
from fst_ros.roughness.series import line_series, line_series_uniform, on_period_grid
from fst_ros.track.periodic_fourier import QuadratureSettings
from fst_ros.vehicle.train import VehicleModel
from fst_ros.vehicle.train_coupling import steady_response

DEFAULT_LAMBDA_MIN = 0.1     #: m, shortest wavelength kept by default
DEFAULT_LAMBDA_MAX = 6.0     #: m, longest wavelength kept by default
DEFAULT_BAND = 8             #: coupled harmonics |p - n| (measured decay: 2e-5 of max|H| at 8)
DEFAULT_PAD = 60.0           #: m of smooth rail after a sampled profile in the analysis period
DEFAULT_RTOL = 1e-6          #: quadrature tolerance of H(v, mu)
MU_RESOLUTION = 1e-9         #: Bloch parameters closer than this are the same


@dataclass
class Excitation:
    """Roughness lines met by the wheelsets: ``r_j(x_1) = Re sum_i R[i, j] exp(i k_i x_1)``.

    k (n_c,) rad/m > 0; R (n_c, n_w) complex one-sided amplitudes (m) at wheelset j as a
    function of the chainage x_1 of wheelset 1 (the offset phases included).
    """

    k: np.ndarray
    R: np.ndarray
    period: float | None = None       #: m, a whole number of slabs when the lines are on it
    #: (lo, hi) m: the chainages of wheelset 1 at which the lines give the profile's answer
    #: (a zero-outside record; elsewhere they repeat with the period); None: everywhere
    valid: tuple | None = None


@dataclass
class RoughnessResponse:
    """Contact force and rail displacement of every wheelset over a stretch, at one speed.

    Arrays over wheelsets (first axis) and the positions ``x`` of wheelset 1 (chainage, m).
    """

    speed: float                  #: m/s
    L: float                      #: slab length, m
    joint: float                  #: chainage of a slab joint, m
    offsets: np.ndarray           #: (n_w,) m from wheelset 1
    static_loads: np.ndarray      #: (n_w,) N
    x: np.ndarray                 #: (N,) chainage of wheelset 1, m
    force: np.ndarray             #: (n_w, N) roughness-induced contact force, N
    rail: np.ndarray              #: (n_w, N) roughness-induced rail displacement, m
    wheelset: np.ndarray          #: (n_w, N) roughness-induced wheelset displacement, m
    roughness: np.ndarray         #: (n_w, N) band-limited roughness met by each wheelset, m
    parametric_force: np.ndarray  #: (n_w, N) static + slab-joint force (smooth rail), N
    parametric_rail: np.ndarray   #: (n_w, N) rail displacement of the smooth rail, m
    band: tuple                   #: (lambda_min, lambda_max) kept, m
    f_max: float | None           #: Hz, frequency limit (None: none)
    method: str                   #: 'periodic-fourier'
    info: dict = field(default_factory=dict)

    @property
    def n_wheelsets(self):
        """Number of wheelsets."""
        return self.offsets.size

    @property
    def positions(self):
        """(n_w, N) chainage of every wheelset, m."""
        return self.x[None, :] + self.offsets[:, None]

    @property
    def total_force(self):
        """(n_w, N) contact force: static + slab joints + roughness, N (compressive)."""
        return self.parametric_force + self.force

    @property
    def total_rail(self):
        """(n_w, N) rail displacement under each wheelset: smooth + roughness, m (downward)."""
        return self.parametric_rail + self.rail

    def dynamic_rms(self):
        """(n_w,) rms of the roughness-induced force over the record, N."""
        f = self.force - self.force.mean(axis=1, keepdims=True)
        return np.sqrt(np.mean(f * f, axis=1))

    @property
    def loss_of_contact(self):
        """(n_w,) bool: the total force drops to zero or below somewhere (linear model
        invalid: the wheel would lift off)."""
        return self.total_force.min(axis=1) <= 0.0


def excitation_from_components(model, components):
    """:class:`Excitation` of every wheelset by the cosines of ``components`` (rail profile).

    ``r(x) = sum a cos(k x + phi)``; components with k <= 0 (the mean) are dropped.
    """
    k = np.asarray(components.k, dtype=float)
    keep = k > 0.0
    k = k[keep]
    amp = (np.asarray(components.amplitude, dtype=float)
           * np.exp(1j * np.asarray(components.phase, dtype=float)))[keep]
    # wheelset j at x_1 + a_j meets a exp(i phi) exp(i k (x_1 + a_j))
    R = amp[:, None] * bloch.wheelset_phases(model.offsets, k).T
    return Excitation(k=k, R=R)


def excitation_from_samples(model, profile, L, *, periodic=False, pad=DEFAULT_PAD, lead_in=0.0):
    """:class:`Excitation` of a uniformly sampled profile (module docstring), with the
    analysis period it is exact on. Returns (excitation, span (x_start, x_end) in m).

    Zero outside its span (``periodic`` False), the period holds ``lead_in`` m of smooth
    rail before the span and at least ``pad`` m after it (a whole number of slabs), and
    ``excitation.valid`` is ``(x_start - lead_in, x_end + pad)``: the chainages of wheelset 1
    where the lines are the record's answer (they repeat with the period, so beyond it the
    answer is wrapped; :func:`check_chainages`). Periodic: valid everywhere.
    """
    for label, value in (('pad', pad), ('lead_in', lead_in)):
        if not (math.isfinite(value) and value >= 0.0):
            raise ValueError(f'{label} must be finite and >= 0 m, got {value!r}')
    r = np.asarray(profile.r, dtype=float)
    r = r - r.mean()
    n = r.size
    span = (float(profile.x0), float(profile.x0 + n * profile.dx))
    if periodic:
        n_s = profile.length / L
        if abs(n_s - round(n_s)) > 1e-9 * max(1.0, n_s):
            raise ValueError(f'a periodic profile must span a whole number of slabs '
                             f'({profile.length:g} m is {n_s:.4f} slabs of {L:g} m)')
        k, R = profile.fourier_coefficients()
        exc = Excitation(k=np.asarray(k, dtype=float), R=None, period=profile.length)
        keep = exc.k > 0.0
        exc.k, R = exc.k[keep], np.asarray(R)[keep]
    else:
        n_s = int(math.ceil((lead_in + profile.length + pad) / L))
        period = n_s * L
        q_max = int(math.floor(period / (2.0 * profile.dx)))
        q = np.arange(1, q_max + 1)
        k = 2.0 * math.pi * q / period
        n_fft = period / profile.dx
        if abs(n_fft - round(n_fft)) < 1e-9 * n_fft:
            # the period is a whole number of samples: the zero-padded record's FFT
            spec = np.fft.rfft(r, n=int(round(n_fft)))
            R = spec[q] * np.exp(-1j * k * profile.x0)
        else:
            R = np.zeros(q.size, dtype=complex)
            x = profile.x0 + profile.dx * np.arange(n)
            for c in range(0, q.size, 512):
                R[c:c + 512] = np.exp(-1j * np.outer(k[c:c + 512], x)) @ r
        R *= 2.0 * profile.dx / period                  # one-sided line amplitudes
        exc = Excitation(k=k, R=None, period=period,
                         valid=(span[0] - float(lead_in), span[1] + float(pad)))
    exc.R = R[:, None] * bloch.wheelset_phases(model.offsets, exc.k).T
    return exc, span


def select_band(exc, speed, lambda_min, lambda_max, f_max):
    """The lines of ``exc`` in the band (module docstring); returns a new Excitation."""
    k_hi = 2.0 * math.pi / lambda_min
    if f_max is not None and speed > 0.0:
        k_hi = min(k_hi, 2.0 * math.pi * f_max / speed)
    keep = (exc.k <= k_hi * (1 + 1e-12)) & (exc.k >= 2.0 * math.pi / lambda_max * (1 - 1e-12))
    return Excitation(k=exc.k[keep], R=exc.R[keep], period=exc.period, valid=exc.valid)


def group_by_mu(k, L):
    """Lines grouped by Bloch parameter: list of (mu, indices into k, harmonic m of each)."""
    mu, m = bloch.bloch_parameter(k, L)
    key = np.round(mu / MU_RESOLUTION).astype(np.int64)
    groups = []
    for kk in np.unique(key):
        idx = np.flatnonzero(key == kk)
        groups.append((float(mu[idx[0]]), idx, m[idx]))
    return groups


def solve_lines(track, model, speed, exc, *, band=DEFAULT_BAND, settings=None, progress=None,
                receptance=None):
    """Force, rail and wheelset amplitudes of every line: arrays (n_c, n_w, 2 band + 1).

    Line i excites the harmonics ``(mu + m_i + q) Omega_L``, q = -band..band, of every
    wheelset; returned are their complex amplitudes (N, m, m) and the record of the
    receptances (``info``: S, nodes and quadrature error per mu). ``receptance(mu, c, S)``,
    if given, returns H(v, mu + c) (n_w, n_w, 2S+1, 2S+1) instead of a direct solve.
    """
    L = track.L
    n_c, n_w = exc.R.shape
    out = np.zeros((3, n_c, n_w, 2 * band + 1), dtype=complex)
    info = dict(mu=[], S=[], n_nodes=[], rel_error=[])
    if speed <= 0.0 or n_c == 0:
        return out[0], out[1], out[2], info
    settings = settings or QuadratureSettings(rtol=DEFAULT_RTOL)
    for g, (mu, idx, m) in enumerate(group_by_mu(exc.k, L)):
        lo, hi = int(m.min()) - band, int(m.max()) + band
        c = (lo + hi) // 2                          # centre harmonic: H(v, mu + c)
        S = max(hi - c, c - lo)
        if receptance is None:
            res = bloch.bloch_receptance(track, speed, mu, S, model.offsets, centre=c,
                                         settings=settings, band=band)
            H = res.value
            info['n_nodes'].append(res.n_nodes)
            info['rel_error'].append(res.rel_error)
        else:
            H = receptance(mu, c, S)
        info['mu'].append(mu)
        info['S'].append(S)
        R = np.zeros((n_w, 2 * S + 1, idx.size), dtype=complex)
        cols = m - c + S
        R[:, cols, np.arange(idx.size)] = exc.R[idx].T
        F, Y, Z = bloch.solve_bloch(model, H, speed, L, mu + c, R)
        rows = cols[:, None] + np.arange(-band, band + 1)[None, :]       # (n_i, nb)
        ok = (rows >= 0) & (rows < 2 * S + 1)
        rr = np.clip(rows, 0, 2 * S)
        for a, A in enumerate((F, Y, Z)):
            vals = A[:, rr, np.arange(idx.size)[:, None]]                 # (n_w, n_i, nb)
            out[a, idx] = np.where(ok[None], vals, 0.0).transpose(1, 0, 2)
        if progress is not None:
            progress(g + 1)
    return out[0], out[1], out[2], info


def table_receptance(table, speed):
    """The ``receptance(mu, c, S)`` callback of :func:`solve_lines` from a roughness table."""
    def receptance(mu, c, S):
        return table.receptance(speed, mu, c, S)
    return receptance


def smooth_part(track, model, speed, x, joint, parametric=True):
    """The smooth-rail force (static + slab joints, N) and rail displacement (m) of every
    wheelset at wheelset 1's chainages x: (n_w, len(x)) each; only the static loads (and a
    zero rail) with ``parametric`` False."""
    if not parametric:
        return (np.repeat(model.static_loads[:, None], x.size, axis=1),
                np.zeros((model.n_wheelsets, x.size)))
    sol = steady_response(track, model, speed)
    s = np.mod(x - joint, track.L)
    return sol.contact_force(s), sol.rail_displacement(s)


def check_table(table, track, model):
    """ValueError unless ``table`` was built for this track and these wheelset offsets."""
    if table.track.digest() != track.digest():
        raise ValueError('the roughness table was built for another track')
    if (table.offsets.size != model.offsets.size
            or not np.allclose(table.offsets, model.offsets, atol=1e-9)):
        raise ValueError(f'the roughness table is for wheelsets at {table.offsets.tolist()} m, '
                         f'the vehicle has them at {model.offsets.tolist()} m')


def profile_excitation(model, profile, L, *, periodic=None, pad=DEFAULT_PAD, lead_in=0.0):
    """The lines of a profile met by the wheelsets: (Excitation, span (m) or None, Nyquist
    wavelength (m, 0 for components)); ``profile``, ``periodic``, ``pad`` and ``lead_in`` as
    in :func:`roughness_response`."""
    span = None
    if isinstance(profile, tuple):
        xs, rs = (np.asarray(a, dtype=float) for a in profile)
        dx = np.diff(xs)
        if xs.size < 2 or not np.allclose(dx, dx[0], rtol=1e-6, atol=0.0) or dx[0] <= 0:
            raise ValueError('profile samples must be at increasing, uniformly spaced chainages')
        profile = RoughnessProfile(x0=float(xs[0]), dx=float(dx[0]), r=rs)
    if isinstance(profile, RoughnessProfile):
        nyq = profile.nyquist_wavelength
        comps = profile.check_components()        # they must still describe the samples
        if periodic is None:
            periodic = comps is not None
        if periodic and comps is not None:
            exc = excitation_from_components(model, comps)
            exc.period = profile.length
            span = (profile.x0, profile.x0 + profile.length)
        else:
            exc, span = excitation_from_samples(model, profile, L, periodic=bool(periodic),
                                                pad=pad, lead_in=lead_in)
    elif isinstance(profile, HarmonicComponents):
        nyq = 0.0
        exc = excitation_from_components(model, profile)
    else:
        raise TypeError(f'profile must be HarmonicComponents, RoughnessProfile or (x, r), '
                        f'got {type(profile).__name__}')
    return exc, span, nyq


def band_excitation(model, profile, L, speed, *, lambda_min=None,
                    lambda_max=DEFAULT_LAMBDA_MAX, f_max=None, periodic=None, pad=DEFAULT_PAD,
                    lead_in=0.0, joint=0.0, lambda_default=DEFAULT_LAMBDA_MIN):
    """The lines of a profile in the wavelength band, phased from the joint: the one band
    logic of :func:`roughness_response` and the invert histories (:mod:`fst_ros.invert`).

    ``lambda_min`` None takes the larger of ``lambda_default`` (m) and the profile's Nyquist
    wavelength; an explicit ``lambda_min`` below the Nyquist wavelength, or a ``lambda_max``
    below ``lambda_min``, is a ValueError. Kept are ``lambda_min <= lambda <= lambda_max``
    and, with ``f_max`` (Hz), ``speed / lambda <= f_max`` (:func:`select_band`); the line
    amplitudes are then referred to ``x - joint``.

    Returns
    -------
    exc : Excitation
        The lines kept; ``exc.valid`` the chainages (m) where they hold (None: everywhere).
    span : tuple or None
        (start, end) of a sampled profile, m.
    used : dict
        ``lambda_min``, ``lambda_max`` (m), ``f_max`` (Hz or None) and ``nyquist`` (m, 0 for
        components): what was applied.
    """
    exc, span, nyq = profile_excitation(model, profile, L, periodic=periodic, pad=pad,
                                        lead_in=lead_in)
    lam_min = max(lambda_default, nyq) if lambda_min is None else float(lambda_min)
    if lam_min < nyq * (1 - 1e-12):
        raise ValueError(f'lambda_min {lam_min:g} m is below the profile\'s Nyquist wavelength '
                         f'{nyq:g} m')
    lam_max = float(lambda_max)
    if not lam_max >= lam_min:
        raise ValueError(f'lambda_max {lam_max:g} m is below lambda_min {lam_min:g} m: no '
                         f'wavelength would be kept')
    exc = select_band(exc, speed, lam_min, lam_max, f_max)
    exc.R = exc.R * np.exp(1j * exc.k * float(joint))[:, None]    # lines in x - joint
    return exc, span, dict(lambda_min=lam_min, lambda_max=lam_max, f_max=f_max, nyquist=nyq)


def check_chainages(x, exc):
    """ValueError (one line) unless every chainage ``x`` (m, of wheelset 1) is in
    ``exc.valid`` (closed, to 1e-9 relative): outside it the lines of a zero-outside record
    would return the answer wrapped by the analysis period."""
    if exc.valid is None:
        return
    x = np.atleast_1d(np.asarray(x, dtype=float))
    lo, hi = exc.valid
    tol = 1e-9 * max(1.0, abs(lo), abs(hi))
    bad = np.flatnonzero(~((x >= lo - tol) & (x <= hi + tol)))
    if bad.size:
        raise ValueError(f'chainage {x[bad[0]]:g} m of wheelset 1 is outside [{lo:g}, {hi:g}] '
                         f'm, the sampled profile\'s span with lead_in before it and pad after '
                         f'it: its lines repeat with the analysis period {exc.period:g} m, so '
                         f'the answer there would be wrapped (give a larger lead_in or pad, or '
                         f'periodic=True for a profile that repeats)')


def table_limits(table, band, lambda_min, f_max):
    """The band (harmonics), default lambda_min (m) and f_max (Hz) of a response from a
    roughness table: None takes the table's; a request the table cannot honour (another
    band, a lambda_min below the table's, an f_max above it) is a one-line ValueError."""
    if band is None:
        band = table.band
    elif int(band) != table.band:
        raise ValueError(f'band {band} (coupled harmonics |p - n|) differs from the roughness '
                         f'table\'s band {table.band}: the table holds the receptances of its '
                         f'own band only (omit band to use it)')
    if lambda_min is not None and float(lambda_min) < table.lambda_min * (1 - 1e-12):
        raise ValueError(f'lambda_min {float(lambda_min):g} m is below the roughness table\'s '
                         f'lambda_min {table.lambda_min:g} m: it holds no shorter wavelengths '
                         f'(omit lambda_min to use the table\'s, or build a table to it)')
    if table.f_max is not None:
        if f_max is None:
            f_max = table.f_max
        elif float(f_max) > table.f_max * (1 + 1e-12):
            raise ValueError(f'f_max {float(f_max):g} Hz is above the roughness table\'s f_max '
                             f'{table.f_max:g} Hz: it holds no higher frequencies (omit f_max '
                             f'to use the table\'s, or build a table to it)')
    return int(band), float(table.lambda_min), f_max


def roughness_response(track, train, speed, profile, *, x=None, lambda_min=None,
                       lambda_max=DEFAULT_LAMBDA_MAX, f_max=None, band=None,
                       periodic=None, joint=0.0, pad=DEFAULT_PAD, lead_in=0.0,
                       parametric=True, settings=None, progress=None, table=None):
    """Contact force and rail displacement of every wheelset over a rough rail, one speed.

    Parameters
    ----------
    track : TrackParams
    train : TrainParams, VehicleParams or VehicleModel
    speed : float
        Constant speed, m/s (>= 0; at 0 the roughness adds no force).
    profile : HarmonicComponents, RoughnessProfile or (x, r) arrays
        The rail profile (m, downward positive; chainage in m).
    x : array_like, optional
        Chainages of wheelset 1 (m) to report at; default: the profile's span (a sampled
        profile) or one analysis period, sampled at a twelfth of the shortest wavelength.
        For a sampled profile zero outside its span they must lie in
        ``[span start - lead_in, span end + pad]`` (a ValueError otherwise: its lines repeat
        with the analysis period and would return the wrapped answer there); a periodic
        profile and components are valid at every chainage.
    lambda_min, lambda_max : float, optional
        Wavelength band kept (m); lambda_min defaults to the larger of
        :data:`DEFAULT_LAMBDA_MIN` (the table's lambda_min with ``table``) and the profile's
        Nyquist wavelength; one below the Nyquist wavelength is a ValueError.
    f_max : float, optional
        Highest excitation frequency kept (Hz); default none (the table's with ``table``).
    band : int, optional
        Harmonics coupled by the slab joints, |p - n| <= band (default :data:`DEFAULT_BAND`,
        the table's with ``table``).
    periodic : bool, optional
        Take a sampled profile as periodic (default: True for a generated profile that holds
        its components, else False: zero outside its span).
    joint : float
        Chainage of a slab joint (m).
    pad, lead_in : float
        Smooth rail (m) after and before the span of a zero-outside sampled profile in its
        analysis period (a whole number of slabs, at least ``lead_in + span + pad``): the
        chainages reported on may reach ``lead_in`` before the span and ``pad`` after it.
        A wheelset ``|a|`` m behind wheelset 1 has only ``pad - |a|`` m of smooth rail after
        the previous period's span: for a long train make pad the decay length
        (:data:`DEFAULT_PAD`) plus the train's length.
    parametric : bool
        Also compute the smooth-rail (static + slab joint) force (the totals).
    table : RoughnessTable, optional
        Interpolate H(v, mu) from this table (:mod:`fst_ros.roughness.table`: the phase
        modification below its crossover speed) instead of solving each mu directly. The
        table holds one band, wavelengths down to its lambda_min and frequencies up to its
        f_max: ``band``, ``lambda_min`` and ``f_max`` left None take the table's; an
        explicit ``band`` other than the table's, ``lambda_min`` below its or ``f_max``
        above its is a ValueError naming both (:func:`table_limits`).

    Returns
    -------
    RoughnessResponse
        ``force`` / ``rail`` (roughness part), ``total_force`` / ``total_rail``, over ``x``;
        ``band`` and ``f_max`` the wavelength band and frequency limit applied; ``info``
        records ``band`` (harmonics), ``lambda_min``, ``lambda_max`` (m), ``f_max`` (Hz),
        ``nyquist`` (m), ``table`` (the table's band, lambda_min and f_max, or None),
        ``valid_x`` (the chainage range, m, or None: everywhere), ``period``, ``span``,
        ``n_lines``.
    """
    model = VehicleModel.from_params(train)
    speed = float(speed)
    if not (math.isfinite(speed) and speed >= 0.0):
        raise ValueError(f'speed must be finite and >= 0 m/s, got {speed}')
    L = track.L
    receptance = None
    method = 'periodic-fourier'
    lam_default = DEFAULT_LAMBDA_MIN
    table_info = None
    if table is not None:
        check_table(table, track, model)
        band, lam_default, f_max = table_limits(table, band, lambda_min, f_max)
        table_info = dict(band=table.band, lambda_min=table.lambda_min, f_max=table.f_max)
        method = ('phase-modification' if speed < table.v_crossover
                  else 'periodic-fourier table')
        receptance = table_receptance(table, speed)
    band = DEFAULT_BAND if band is None else int(band)
    exc, span, used = band_excitation(model, profile, L, speed, lambda_min=lambda_min,
                                      lambda_max=lambda_max, f_max=f_max, periodic=periodic,
                                      pad=pad, lead_in=lead_in, joint=joint,
                                      lambda_default=lam_default)
    lam_min, lam_max = used['lambda_min'], used['lambda_max']
    if x is not None:
        x = np.asarray(x, dtype=float)
        check_chainages(x, exc)
    F, Y, Z = solve_lines(track, model, speed, exc, band=band, settings=settings,
                          progress=progress, receptance=receptance)[:3]
    nb = 2 * band + 1
    rough = np.zeros((exc.k.size, model.n_wheelsets, nb), dtype=complex)
    rough[:, :, band] = exc.R
    series = (F, Y, Z, rough)
    values = None
    if x is None:
        if span is None:
            span = (0.0, exc.period or max(L, 2.0 * lam_max))
        k_top = (float(exc.k.max()) if exc.k.size else 2.0 * math.pi / lam_min)
        k_top += 2.0 * math.pi * band / L
        step = 2.0 * math.pi / k_top / 12.0
        on_grid = exc.period is not None and exc.k.size and on_period_grid(exc, L)
        if on_grid:
            # one inverse FFT per series on the period's grid, kept over the span
            n = next_fast_len(int(math.ceil(exc.period / step)))
            count = int(math.ceil((span[1] - span[0]) * n / exc.period))
            values = []
            for a in series:
                x, vals = line_series_uniform(exc.k, a, L, exc.period, span[0], n, joint)
                values.append(vals[:, :count])
            x = x[:count]
        else:
            x = span[0] + step * np.arange(int(math.ceil((span[1] - span[0]) / step)))
    if values is None:
        x = np.asarray(x, dtype=float)
        values = [line_series(exc.k, a, L, x, joint) for a in series]
    force, rail, wheel, r_met = values
    pf_force, pf_rail = smooth_part(track, model, speed, x, joint, parametric)
    return RoughnessResponse(
        speed=speed, L=L, joint=float(joint), offsets=model.offsets.copy(),
        static_loads=model.static_loads.copy(), x=x, force=force, rail=rail, wheelset=wheel,
        roughness=r_met, parametric_force=pf_force, parametric_rail=pf_rail,
        band=(lam_min, lam_max), f_max=f_max, method=method,
        info=dict(n_lines=int(exc.k.size), period=exc.period, span=span, band=band,
                  lambda_min=lam_min, lambda_max=lam_max, f_max=f_max, nyquist=used['nyquist'],
                  table=table_info, valid_x=exc.valid))


def polygon_response(track, train, speed, polygon, *, wheelsets=None, x=None, joint=0.0,
                     band=DEFAULT_BAND, parametric=True, settings=None):
    """Contact force and rail displacement of every wheelset with polygonal wheels.

    The wheels of the wheelsets ``wheelsets`` (0-based indices; default all) are out of round
    (:class:`~fst_ros.roughness.profile.WheelPolygon`, radius deficit ``d(s)`` acting as a
    roughness ``r = +d`` at that wheelset only, s its rolled distance taken as its chainage);
    the rail is smooth. A deterministic single line at ``k = p / R`` (rad/m) per wheelset:
    the response contains the frequencies ``k v / (2 pi) + n v / L`` (Hz). Returns a
    :class:`RoughnessResponse` over ``x`` (chainage of wheelset 1, m; default one slab
    period sampled 12 times per shortest wavelength), its ``roughness`` the deficit met by
    each wheelset.
    """
    model = VehicleModel.from_params(train)
    speed = float(speed)
    if not (math.isfinite(speed) and speed >= 0.0):
        raise ValueError(f'speed must be finite and >= 0 m/s, got {speed}')
    n_w = model.n_wheelsets
    sel = np.arange(n_w) if wheelsets is None else np.asarray(wheelsets, dtype=int)
    if sel.size == 0 or sel.min() < 0 or sel.max() >= n_w:
        raise ValueError(f'wheelsets must be indices in [0, {n_w})')
    k = polygon.order / polygon.wheel_radius
    R = np.zeros((1, n_w), dtype=complex)
    # wheelset j at x_1 + a_j meets a exp(i phi) exp(i k (x_1 + a_j))
    R[0, sel] = polygon.amplitude * np.exp(1j * polygon.phase) * np.exp(1j * k
                                                                       * model.offsets[sel])
    exc = Excitation(k=np.array([k]), R=R * np.exp(1j * k * float(joint)))
    F, Y, Z, _ = solve_lines(track, model, speed, exc, band=band, settings=settings)
    L = track.L
    if x is None:
        step = 2.0 * math.pi / (k + 2.0 * math.pi * band / L) / 12.0
        x = step * np.arange(int(math.ceil(L / step)))
    x = np.asarray(x, dtype=float)
    rough = np.zeros((1, n_w, 2 * band + 1), dtype=complex)
    rough[0, :, band] = exc.R[0]
    pf_force, pf_rail = smooth_part(track, model, speed, x, joint, parametric)
    return RoughnessResponse(
        speed=speed, L=L, joint=float(joint), offsets=model.offsets.copy(),
        static_loads=model.static_loads.copy(), x=x, force=line_series(exc.k, F, L, x, joint),
        rail=line_series(exc.k, Y, L, x, joint), wheelset=line_series(exc.k, Z, L, x, joint),
        roughness=line_series(exc.k, rough, L, x, joint), parametric_force=pf_force,
        parametric_rail=pf_rail, band=(polygon.wavelength, polygon.wavelength), f_max=None,
        method='periodic-fourier', info=dict(polygon=polygon, wheelsets=sel.tolist()))
