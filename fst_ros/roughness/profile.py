"""Rail roughness profiles: uniformly sampled r(x), its band-limited interpolation, CSV input.

Conventions (fst_ros): SI units; chainage x in m; roughness r(x) in m, positive **downward**
(a dip in the rail head lowers the contact point).

A :class:`RoughnessProfile` holds N uniform samples ``r[n] = r(x0 + n dx)`` and is read as a
**band-limited periodic** signal of period ``N dx``: between the samples it is evaluated by
trigonometric (DFT) interpolation, never piecewise-linearly. With rigid wheel-rail contact the
wheel follows ``r`` and its second derivative enters the contact force; a piecewise-linear
profile has a slope kink at every sample, i.e. a Dirac impulse in ``r''`` (see the tests).

Fourier form (:meth:`RoughnessProfile.fourier_coefficients`): with ``k_q = 2 pi q / (N dx)``,
q = 0 .. N//2,

    r(x) = Re sum_q R_q exp(i k_q x),

exact at every sample. ``R_0`` is the mean, ``R_q = 2 X_q exp(-i k_q x0) / N`` for
0 < q < N/2 (``X = numpy.fft.rfft(r)``) and, for even N, the Nyquist term is taken as the real
cosine ``X_{N/2} / N cos(k_{N/2} (x - x0))`` (the symmetric choice of the real interpolant).

A measured profile is not periodic: its periodic extension jumps from the last sample to the
first, which the interpolant would smear into a spurious oscillation near both ends. Call
:meth:`RoughnessProfile.detrended` first: it removes the mean and the linear trend (track
geometry, not roughness) and optionally applies a raised-cosine taper over a given length at
each end, so that the periodic extension is continuous with continuous slope.
"""
from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

HEADER = 'chainage_m,roughness_m'

#: above this |r| (m) a CSV value is taken for a unit mistake (mm or um written as m)
MAX_ROUGHNESS_M = 0.01

#: bound on the (points x lines) block evaluated at once by RoughnessProfile.evaluate and
#: HarmonicComponents.evaluate: 2e6 elements, 32 MB of complex exponentials or 16 MB per
#: float64 temporary (72k points x 36k lines at once would be 20 GB per temporary)
_CHUNK_ELEMENTS = 2_000_000

#: samples at which a profile's components are compared with its samples at construction
_PAIRING_SAMPLES = 8
#: their allowed difference, relative to the sum of the component amplitudes
_PAIRING_RTOL = 1e-8


class ProfileError(ValueError):
    """A roughness profile (file or arguments) that cannot be used; one-line message."""


@dataclass(frozen=True)
class HarmonicComponents:
    """A profile as a finite sum of cosines: ``r(x) = sum a_j cos(k_j x + phase_j)``.

    Attributes
    ----------
    k : numpy.ndarray
        Angular wavenumbers k_j > 0 (rad/m).
    amplitude : numpy.ndarray
        Amplitudes a_j >= 0 (m, downward positive).
    phase : numpy.ndarray
        Phases (rad), referred to the chainage origin x = 0 (not to ``x0``).
    """

    k: np.ndarray
    amplitude: np.ndarray
    phase: np.ndarray

    def evaluate(self, x, nu=0):
        """The sum of cosines or its ``nu``-th derivative at chainages ``x`` (m).

        Returns m, m/m or 1/m for nu = 0, 1, 2 (same shape as ``x``). Evaluated in blocks of
        at most :data:`_CHUNK_ELEMENTS` (points x lines), each point's sum over the lines as
        one row: the same values as all at once, bit for bit.
        """
        _check_nu(nu)
        x = np.asarray(x, dtype=float)
        flat = x.ravel()
        out = np.empty(flat.size)
        step = max(1, _CHUNK_ELEMENTS // max(self.k.size, 1))
        scale = self.k ** nu
        for i in range(0, flat.size, step):
            # in place: d = +-cos or -sin of the phases, times the amplitude, times k^nu
            d = np.multiply.outer(flat[i:i + step], self.k)
            d += self.phase
            (np.sin if nu == 1 else np.cos)(d, out=d)
            if nu:
                np.negative(d, out=d)
            d *= self.amplitude
            d *= scale
            out[i:i + step] = d.sum(axis=-1)
            del d                                   # before the next block is allocated
        return out.reshape(x.shape)[()]

    @property
    def variance(self):
        """Sum of a_j^2 / 2 (m^2): the mean square of the sum over any common period."""
        return float(np.sum(self.amplitude ** 2) / 2)


def _check_nu(nu):
    if nu not in (0, 1, 2):
        raise ProfileError(f'derivative order nu={nu!r}: must be 0, 1 or 2')
    return nu


@dataclass
class RoughnessProfile:
    """A uniformly sampled rail roughness profile.

    Attributes
    ----------
    x0 : float
        Chainage of the first sample (m).
    dx : float
        Sample spacing (m), > 0.
    r : numpy.ndarray
        Roughness samples (m, positive downward), ``r[n] = r(x0 + n dx)``.
    name : str
        Optional label (e.g. the CSV file stem or the spectrum name).
    components : HarmonicComponents or None
        The exact sum of cosines the profile was synthesised from, if any
        (:func:`fst_ros.roughness.spectra.generate_profile`); see :func:`harmonic_components`.

    Notes
    -----
    **Components and samples are paired.** Where a profile holds components they, not the
    samples, are solved (:func:`fst_ros.roughness.response.roughness_response`), so they must
    describe the samples. At construction the components are compared with the samples at
    :data:`_PAIRING_SAMPLES` of them (a :class:`ProfileError` if they differ by more than
    :data:`_PAIRING_RTOL` of the sum of the amplitudes: e.g. ``dataclasses.replace(profile,
    x0=...)`` keeping them), and a digest of ``x0``, ``dx``, ``r`` and the components is
    stored. The dataclass is mutable: where the samples are edited afterwards (in place, or
    ``r``, ``x0``, ``dx`` or ``components`` reassigned), every use of the components
    (:meth:`check_components`: the response, :func:`harmonic_components`,
    :meth:`band_limited`) raises a :class:`ProfileError` rather than solve components that
    contradict the samples; ``dataclasses.replace(profile, components=None)`` solves the
    edited samples instead. :attr:`components_match` tells.
    """

    x0: float
    dx: float
    r: np.ndarray
    name: str = ''
    components: HarmonicComponents | None = field(default=None, repr=False)
    #: digest of (x0, dx, r, components) when they were paired (None: no components)
    _pairing: str | None = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self):
        self.r = np.asarray(self.r, dtype=float)
        if self.r.ndim != 1 or self.r.size < 2:
            raise ProfileError(f'roughness samples must be a 1-D array of at least 2 values, '
                               f'got shape {self.r.shape}')
        if not (math.isfinite(self.dx) and self.dx > 0):
            raise ProfileError(f'sample spacing dx={self.dx!r} m must be finite and positive')
        if not math.isfinite(self.x0):
            raise ProfileError(f'first chainage x0={self.x0!r} m must be finite')
        if not np.all(np.isfinite(self.r)):
            raise ProfileError('roughness samples must be finite')
        if self.components is not None:
            self._verify_components()
            self._pairing = self._digest()

    def _label(self):
        return f'profile {self.name!r}' if self.name else 'the profile'

    def _verify_components(self):
        """ProfileError unless the components reproduce the samples at a few of them."""
        c = self.components
        n = self.r.size
        idx = np.unique(np.linspace(0, n - 1, min(n, _PAIRING_SAMPLES)).astype(int))
        x = self.x0 + self.dx * idx
        diff = np.abs(np.asarray(c.evaluate(x), dtype=float) - self.r[idx])
        scale = float(np.sum(np.abs(c.amplitude)))
        if diff.max(initial=0.0) > _PAIRING_RTOL * scale:
            i = int(np.argmax(diff))
            raise ProfileError(f'{self._label()}: its components do not describe its samples '
                               f'(at x = {x[i]:g} m they give {c.evaluate(x[i:i + 1])[0]:.6g} '
                               f'm, the sample is {self.r[idx[i]]:.6g} m): pass components=None '
                               f'to keep the samples only')

    def _digest(self):
        h = hashlib.sha256(np.array([self.x0, self.dx], dtype=float).tobytes())
        h.update(np.ascontiguousarray(self.r, dtype=float).tobytes())
        c = self.components
        if c is not None:
            for a in (c.k, c.amplitude, c.phase):
                h.update(np.ascontiguousarray(a, dtype=float).tobytes())
        return h.hexdigest()

    @property
    def components_match(self):
        """True when the profile holds no components, or x0, dx, r and the components are
        unchanged since they were paired at construction (class notes)."""
        return self.components is None or self._pairing == self._digest()

    def check_components(self):
        """The components (None if none), checked to still describe the samples.

        Raises
        ------
        ProfileError
            If r (in place or reassigned), x0, dx or the components changed after
            construction (class notes): one line.
        """
        if not self.components_match:
            raise ProfileError(f'{self._label()}: r, x0, dx or the components were changed '
                               f'after its components were generated for its samples (the '
                               f'components, not the samples, would be solved): use '
                               f'dataclasses.replace(profile, components=None) to solve the '
                               f'samples, or generate the profile again')
        return self.components

    @property
    def x(self):
        """Chainages of the samples (m)."""
        return self.x0 + self.dx * np.arange(self.r.size)

    @property
    def length(self):
        """Period of the band-limited interpretation, N dx (m)."""
        return self.r.size * self.dx

    @property
    def nyquist_wavelength(self):
        """Shortest wavelength the samples represent, 2 dx (m)."""
        return 2 * self.dx

    def fourier_coefficients(self):
        """Wavenumbers and complex amplitudes of the profile's Fourier series.

        Returns
        -------
        k : numpy.ndarray
            ``k_q = 2 pi q / (N dx)`` for q = 0 .. N//2 (rad/m).
        R : numpy.ndarray
            Complex amplitudes (m) such that ``r(x) = Re sum_q R_q exp(i k_q x)`` for every
            chainage x (m); exact at the samples. One-sided form: R_q (0 < q < N/2) carries
            the energy of both +k_q and -k_q, so the mean square is
            ``|R_0|^2 + sum |R_q|^2 / 2``.
        """
        n = self.r.size
        X = np.fft.rfft(self.r)
        k = 2 * np.pi * np.arange(X.size) / self.length
        R = 2 * X / n
        R[0] = X[0] / n
        if n % 2 == 0:
            R[-1] = X[-1].real / n
        return k, R * np.exp(-1j * k * self.x0)

    def evaluate(self, x, nu=0):
        """Roughness or its derivative at arbitrary chainages by band-limited interpolation.

        Parameters
        ----------
        x : float or array_like
            Chainages (m); outside [x0, x0 + N dx) the profile repeats with period N dx.
        nu : int
            Derivative order: 0 (r, m), 1 (dr/dx, m/m) or 2 (d2r/dx2, 1/m).

        Returns
        -------
        numpy.ndarray or float
            Same shape as ``x``; positive downward (m, m/m, 1/m). Exact (to rounding) at the
            samples; the trigonometric interpolant of the samples elsewhere. Vectorised,
            evaluated in chunks of bounded memory.
        """
        _check_nu(nu)
        k, R = self.fourier_coefficients()
        coef = R * (1j * k) ** nu
        n = self.r.size
        xs = np.asarray(x, dtype=float)
        flat = xs.ravel()
        out = np.empty(flat.size)
        nyq = n % 2 == 0
        # coefficients referred to x0: r = Re sum c_q exp(i k_q u), u = x - x0 reduced
        # modulo the period (k_q N dx = 2 pi q), which keeps the phases k_q u small
        c = coef * np.exp(1j * k * self.x0)
        last = (R[-1] * np.exp(1j * k[-1] * self.x0)).real  # X_{N/2} / N (even N)
        deriv = {0: np.cos, 1: lambda a: -np.sin(a), 2: lambda a: -np.cos(a)}[nu]
        kk, cc = (k[:-1], c[:-1]) if nyq else (k, c)
        # lines at the FFT's rounding level (those a band limit or a synthesis left empty)
        # are skipped: below 1e-15 of the largest line, each changes r by < 1e-15 of it
        nz = np.abs(cc) > 1e-15 * np.abs(cc).max(initial=0.0)
        kk, cc = kk[nz], cc[nz]
        step = max(1, _CHUNK_ELEMENTS // max(kk.size, 1))
        for i in range(0, flat.size, step):
            u = np.mod(flat[i:i + step] - self.x0, self.length)
            val = (np.exp(1j * np.multiply.outer(u, kk)) @ cc).real
            if nyq:
                # the Nyquist line as the real cosine X_{N/2}/N cos(k u) and its derivatives
                val = val + last * k[-1] ** nu * deriv(k[-1] * u)
            out[i:i + step] = val
        out = out.reshape(xs.shape)
        return float(out) if out.ndim == 0 else out

    def band_limited(self, lambda_min, lambda_max):
        """A new profile keeping only wavelengths in [lambda_min, lambda_max] (m).

        Brick-wall filter on the DFT lines ``lambda_q = N dx / q``: lines outside the band are
        set to zero exactly (the mean, q = 0, is always removed). Stored ``components`` are
        filtered by the same rule.

        Raises
        ------
        ProfileError
            If lambda_min < 2 dx (below the Nyquist wavelength) or lambda_min >= lambda_max,
            or the components no longer describe the samples (:meth:`check_components`).
        """
        if not lambda_min >= self.nyquist_wavelength * (1 - 1e-12):
            raise ProfileError(f'lambda_min {lambda_min!r} m is below the Nyquist wavelength '
                               f'2 dx = {self.nyquist_wavelength:g} m of this profile')
        if not lambda_max > lambda_min:
            raise ProfileError(f'lambda_max {lambda_max!r} m must exceed lambda_min '
                               f'{lambda_min!r} m')
        comps = self.check_components()
        n = self.r.size
        X = np.fft.rfft(self.r)
        q = np.arange(X.size)
        with np.errstate(divide='ignore'):
            lam = np.where(q > 0, self.length / np.maximum(q, 1), np.inf)
        keep = (q > 0) & _in_band(lam, lambda_min, lambda_max)
        r = np.fft.irfft(np.where(keep, X, 0), n=n)
        if comps is not None:
            sel = _in_band(2 * np.pi / comps.k, lambda_min, lambda_max)
            comps = HarmonicComponents(comps.k[sel], comps.amplitude[sel], comps.phase[sel])
        return replace(self, r=r, components=comps)

    def detrended(self, taper_length=0.0):
        """A new profile with mean and linear trend removed, optionally tapered at both ends.

        Parameters
        ----------
        taper_length : float
            Length (m) of a raised-cosine (Hann half-window) taper applied at each end; 0 for
            none. Use about the longest wavelength of interest so that the periodic extension
            of a measured (non-periodic) profile has neither a jump nor a slope kink.

        Returns
        -------
        RoughnessProfile
            Same sampling, ``components`` dropped (no longer exact).
        """
        x = self.x - self.x0
        slope, intercept = np.polyfit(x, self.r, 1)
        r = self.r - (slope * x + intercept)
        if taper_length > 0:
            if 2 * taper_length > self.length:
                raise ProfileError(f'taper length {taper_length:g} m is more than half the '
                                   f'profile length {self.length:g} m')
            w = np.ones_like(r)
            m = int(round(taper_length / self.dx))
            if m > 0:
                ramp = 0.5 * (1 - np.cos(np.pi * np.arange(m) / m))
                w[:m] = ramp
                w[-m:] = ramp[::-1]
            r = r * w
        return replace(self, r=r, components=None)

    def to_csv(self, path):
        """Write ``chainage_m,roughness_m`` with full double precision; returns the path."""
        path = Path(path)
        data = np.column_stack([self.x, self.r])
        comment = f'# {self.name}\n' if self.name else ''
        with open(path, 'w', encoding='utf-8') as f:
            f.write(comment + HEADER + '\n')
            np.savetxt(f, data, fmt='%.17g', delimiter=',')
        return path


def _in_band(lam, lambda_min, lambda_max):
    tol = 1e-12
    return (lam >= lambda_min * (1 - tol)) & (lam <= lambda_max * (1 + tol))


def harmonic_components(profile):
    """The profile as a sum of cosines ``r(x) = sum a cos(k x + phase)``.

    Parameters
    ----------
    profile : RoughnessProfile

    Returns
    -------
    HarmonicComponents
        The stored synthesis components if the profile has them (exact), otherwise those of
        its Fourier series (the lines 0 < q < N/2 above 1e-12 of the largest; the mean and, for
        even N, the Nyquist line are left out, so the sum equals the samples only if those
        are zero). Wavenumbers in rad/m, amplitudes in m, phases in rad referred to x = 0.

    Raises
    ------
    ProfileError
        If the stored components no longer describe the samples
        (:meth:`RoughnessProfile.check_components`).
    """
    if profile.check_components() is not None:
        return profile.components
    k, R = profile.fourier_coefficients()
    top = k.size - 1 if profile.r.size % 2 == 0 else k.size
    k, R = k[1:top], R[1:top]
    nz = np.abs(R) > 1e-12 * np.abs(R).max(initial=0.0)   # drop lines that are rounding
    return HarmonicComponents(k[nz], np.abs(R[nz]), np.angle(R[nz]))


def read_profile_csv(path, *, spacing_rtol=1e-6, min_samples=16):
    """Read a measured or generated profile from ``chainage_m,roughness_m`` CSV.

    Parameters
    ----------
    path : str or Path
        The file: a header line ``chainage_m,roughness_m``, then one ``x,r`` pair per line
        (m, m, roughness positive downward); blank lines and lines starting with ``#`` are
        ignored.
    spacing_rtol : float
        Allowed relative deviation of each chainage step from the first one (-). The
        band-limited interpretation needs uniform samples.
    min_samples : int
        Fewest samples accepted.

    Returns
    -------
    RoughnessProfile
        ``x0`` the first chainage, ``dx`` the mean spacing, ``name`` the file stem.

    Raises
    ------
    ProfileError
        One line naming the file and the offending line.
    """
    path = Path(path)
    where = path.name
    try:
        text = path.read_text(encoding='utf-8')
    except FileNotFoundError:
        raise ProfileError(f'{where}: no such file ({path})') from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ProfileError(f'{where}: cannot read the file: {exc}') from None
    xs, rs, lines = [], [], []
    header_seen = False
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith('#'):
            continue
        if not header_seen:
            if line.replace(' ', '').lower() != HEADER:
                raise ProfileError(f'{where} line {lineno}: expected the header '
                                   f'{HEADER!r}, got {line!r}')
            header_seen = True
            continue
        fields = [s.strip() for s in line.split(',')]
        if len(fields) != 2:
            raise ProfileError(f'{where} line {lineno}: expected 2 comma-separated numbers '
                               f'(chainage_m,roughness_m), got {len(fields)} fields')
        values = []
        for label, s in zip(('chainage', 'roughness'), fields):
            try:
                v = float(s)
            except ValueError:
                raise ProfileError(f'{where} line {lineno}: {label} {s!r} is not a '
                                   f'number') from None
            if not math.isfinite(v):
                raise ProfileError(f'{where} line {lineno}: {label} {s!r} is not finite')
            values.append(v)
        x, r = values
        if xs and not x > xs[-1]:
            raise ProfileError(f'{where} line {lineno}: chainage {x:g} m is not above the '
                               f'previous {xs[-1]:g} m')
        if abs(r) >= MAX_ROUGHNESS_M:
            raise ProfileError(f'{where} line {lineno}: roughness {r:g} m: roughness must be '
                               f'in metres (|r| < {MAX_ROUGHNESS_M:g} m)')
        xs.append(x)
        rs.append(r)
        lines.append(lineno)
    if not header_seen:
        raise ProfileError(f'{where}: empty file, expected the header {HEADER!r}')
    x = np.array(xs)
    if x.size >= 2:
        steps = np.diff(x)
        dev = np.abs(steps / steps[0] - 1)
        bad = np.flatnonzero(dev > spacing_rtol)
        if bad.size:
            i = bad[0]
            raise ProfileError(f'{where} line {lines[i + 1]}: spacing varies by '
                               f'{100 * dev[i]:.3g} % ({steps[i]:g} m against {steps[0]:g} '
                               f'm): resample the profile to a uniform spacing (band-limited '
                               f'interpolation needs uniform samples)')
    if len(xs) < max(min_samples, 2):
        raise ProfileError(f'{where}: {len(xs)} samples, at least {min_samples} needed')
    dx = (x[-1] - x[0]) / (x.size - 1)
    return RoughnessProfile(x0=float(x[0]), dx=float(dx), r=np.array(rs), name=path.stem)


@dataclass(frozen=True)
class WheelPolygon:
    """Out-of-roundness of one wheel: ``p`` lobes around the circumference.

    ``d(s) = amplitude cos(p s / wheel_radius + phase)`` is the **radius deficit** (m) at the
    contact point after the wheel has rolled a distance s (m). A radius deficit lets the wheel
    centre come down exactly as a dip in the rail does, so it enters the contact like a rail
    roughness ``r = +d`` (positive downward); a flat or undersized region is positive.

    Unlike the rail profile, which every wheelset sees at its own chainage, the polygon is
    seen by its own wheelset only and moves with it: evaluate it at that wheelset's rolled
    distance (for steady running s = x_wheel - x_wheel(0)).

    Attributes
    ----------
    order : int
        Number of lobes p >= 1.
    amplitude : float
        Amplitude of the radius deficit (m).
    wheel_radius : float
        Nominal rolling radius R (m).
    phase : float
        Phase at s = 0 (rad).
    """

    order: int
    amplitude: float
    wheel_radius: float = 0.46
    phase: float = 0.0

    def __post_init__(self):
        if not (isinstance(self.order, (int, np.integer)) and self.order >= 1):
            raise ProfileError(f'polygon order {self.order!r} must be an integer >= 1')
        if not (math.isfinite(self.wheel_radius) and self.wheel_radius > 0):
            raise ProfileError(f'wheel radius {self.wheel_radius!r} m must be positive')

    @property
    def wavelength(self):
        """Rolled distance per lobe, 2 pi R / p (m)."""
        return 2 * math.pi * self.wheel_radius / self.order

    def frequency(self, speed):
        """Excitation frequency p v / (2 pi R) (Hz) at rolling speed ``speed`` (m/s)."""
        return np.asarray(speed, dtype=float) / self.wavelength

    def evaluate(self, s, nu=0):
        """Radius deficit d(s) or its ``nu``-th derivative in s (m, m/m, 1/m)."""
        _check_nu(nu)
        kappa = self.order / self.wheel_radius
        arg = kappa * np.asarray(s, dtype=float) + self.phase
        d = {0: np.cos(arg), 1: -np.sin(arg), 2: -np.cos(arg)}[nu]
        return self.amplitude * kappa ** nu * d
