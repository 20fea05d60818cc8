"""Roughness excitation of the moving vehicle on the periodic track: one Bloch parameter at a time.

A rail-roughness component ``r(x) = R exp(i k x)`` (m, downward positive) is met by wheelset j,
at chainage ``x_j = v t + a_j``, as ``R exp(i k a_j) exp(i k v t)``: a displacement excitation at
``w0 = k v``. On the slab-periodic track the response to it contains only the frequencies
``w0 + w_n``, ``w_n = 2 pi n v / L`` (Hussein & Hunt 2004, eq. 1, any w0). With the slab-passing
frequency ``Omega_L = 2 pi v / L`` write the reduced wavenumber ``kappa = k L / (2 pi)`` as

    kappa = mu + m,   mu in [0, 1) (the Bloch parameter),  m an integer,

so that ``w0 + w_n = (mu + m + n) Omega_L``: every component whose wavenumber differs from k by
a multiple of ``2 pi / L`` shares the harmonic set ``(mu + n) Omega_L``, |n| <= S, and the
cross-receptance matrices ``H(v, mu)`` of :func:`fst_ros.track.cross.cross_receptance` with
``omega0 = mu Omega_L`` (the load harmonic n at ``(mu + n) Omega_L``). Shifting mu by 1 only
shifts the harmonic indices: ``H(v, mu + 1)[p, n] = H(v, mu)[p + 1, n + 1]``
(:func:`shift_identity_error`), so ``mu in [0, 1)`` covers every wavenumber.

**Coupling.** With the vehicle's contact stiffness V (``F = V Z``, the weight excluded,
:meth:`fst_ros.vehicle.train.VehicleModel.contact_stiffness`) at ``(mu + n) Omega_L``, the rail
under every wheelset ``Y = H F`` and contact with roughness ``Z = Y + R + F / kH`` (rigid contact:
kH = None; the roughness R enters the contact spring's compression ``Z - Y - R``),

    (I - V (H + I / kH)) F = V R,

one linear system of n_w (2S + 1) unknowns (wheelset-major, index ``j (2S+1) + n + S``) per mu,
the same matrix as the smooth harmonic balance (:mod:`fst_ros.vehicle.train_coupling`) at
shifted frequencies. The system is linear: the roughness force adds to the parametric solution of
the static load. On the jointless track it reduces to the classical
``F = R / (alpha_w + alpha_r + 1 / kH)`` with the wheel receptance ``alpha_w = -1 / V``
(:func:`fst_ros.roughness.closed_form.jointless_force`).

At v = 0 every roughness frequency is 0 and V(0) = 0 (a statically determinate vehicle): the
roughness of a standing train puts no dynamic force into the contact, and the functions here
return zeros.

Conventions: N, m, m/s, rad/s; contact force compressive positive; displacements and roughness
downward positive; time factor exp(+i w t); s measured from a slab joint.
"""
from __future__ import annotations

import math

import numpy as np

from fst_ros.blas import one_blas_thread
from fst_ros.track.cross import cross_receptance
from fst_ros.vehicle.train import VehicleModel
from fst_ros.vehicle.train_coupling import block_matrix

#: contact stiffness entries below this (N/m) at w = 0 are round-off (statically determinate)
V_ZERO = 1e-9


def block_shape(H):
    """(n_w, m) of cross-receptance blocks of shape (n_w, n_w, m, m)."""
    if H.ndim != 4 or H.shape[0] != H.shape[1] or H.shape[2] != H.shape[3]:
        raise ValueError(f'H must have shape (n_w, n_w, m, m), got {H.shape}')
    return H.shape[0], H.shape[2]


def bloch_parameter(k, L):
    """Split wavenumbers k (rad/m) into (mu, m): ``k L / (2 pi) = mu + m``, mu in [0, 1).

    Returns ``mu`` (float array, dimensionless) and ``m`` (int array).
    """
    kappa = np.asarray(k, dtype=float) * L / (2.0 * math.pi)
    m = np.floor(kappa)
    mu = kappa - m
    # round-off just below an integer belongs to mu = 0 of the next index
    close = mu > 1.0 - 1e-12
    mu = np.where(close, 0.0, mu)
    m = np.where(close, m + 1, m)
    return mu, m.astype(int)


def bloch_frequencies(speed, L, mu, S):
    """Angular frequencies ``(mu + n) 2 pi v / L`` (rad/s) for n = -S..S."""
    return 2.0 * math.pi * (float(mu) + np.arange(-S, S + 1)) * float(speed) / L


def bloch_receptance(track, speed, mu, S, offsets, *, centre=0, band=None, settings=None,
                     progress=None):
    """Cross-receptances H(v, mu + centre) (m/N) of the wheelsets at ``offsets`` (m).

    The :class:`~fst_ros.track.cross.CrossReceptance` of loads at ``(mu + c + n) 2 pi v / L``
    (c = ``centre``, an integer: by the shift identity the harmonics c - S .. c + S of
    H(v, mu)): ``value[j, k, p + S, n + S]`` is the rail displacement harmonic
    ``(mu + c + p) Omega_L`` under wheelset j per unit load harmonic ``(mu + c + n) Omega_L``
    at wheelset k. ``band``: only |p - n| <= band is computed, the rest is 0.
    """
    mu = float(mu)
    if not (math.isfinite(mu) and 0.0 <= mu < 1.0):
        raise ValueError(f'the Bloch parameter mu must lie in [0, 1), got {mu}')
    omega0 = 2.0 * math.pi * (mu + int(centre)) * float(speed) / track.L
    return cross_receptance(track, speed, S, offsets, omega0=omega0, settings=settings,
                            progress=progress, band=band)


def contact_stiffness_bloch(model, speed, L, mu, S):
    """V at ``(mu + n) Omega_L`` (N/m), shape (2S+1, n_w, n_w); exactly 0 at w = 0."""
    w = bloch_frequencies(speed, L, mu, S)
    V = model.contact_stiffness(w)
    still = np.abs(w) < 1e-12
    if still.any():
        Vs = V[still]
        Vs[np.abs(Vs) < V_ZERO] = 0.0
        V[still] = Vs
    return V


def coupling_matrix(model, H, speed, L, mu):
    """``A = I - V (H + I / kH)`` (dimensionless, (n_w m) square) at Bloch parameter mu.

    H: (n_w, n_w, m, m) cross-receptances at (v, mu) in m/N. Returns (A, V) with V (m, n_w,
    n_w) the contact stiffness (N/m) per harmonic (:func:`apply_block_diagonal` applies it).
    """
    n, m = block_shape(H)
    S = (m - 1) // 2
    V = contact_stiffness_bloch(model, speed, L, mu, S)                 # (m, n, n)
    G = block_matrix(H)
    if model.kH is not None:
        G = G + np.eye(n * m) / model.kH
    return np.eye(n * m) - apply_block_diagonal(V, G), V


def apply_block_diagonal(V, X):
    """``Vb @ X`` for the block-diagonal V (m, n_w, n_w) in the wheelset-major ordering, without
    forming Vb: O(n_w^2 m) per column instead of O((n_w m)^2). X (n_w m, ...)."""
    m, n, _ = V.shape
    Xr = X.reshape(n, m, -1)
    return np.einsum('pjk,kpx->jpx', V, Xr).reshape(X.shape)


@one_blas_thread
def solve_bloch(model, H, speed, L, mu, R):
    """Roughness-induced contact forces, rail and wheelset displacements at Bloch parameter mu.

    Parameters
    ----------
    model : VehicleModel, TrainParams or VehicleParams
    H : ndarray, shape (n_w, n_w, 2S+1, 2S+1)
        Cross-receptances at (v, mu) in m/N (:func:`bloch_receptance`).
    speed : float
        m/s (> 0 for a dynamic force).
    L : float
        Slab length, m.
    mu : float
        Bloch parameter in [0, 1).
    R : array_like, shape (n_w, 2S+1) or (n_w, 2S+1, n_rhs)
        Roughness amplitude (m, downward) met by each wheelset at ``(mu + n) Omega_L``.

    Returns
    -------
    F, Y, Z : ndarray, the shape of R
        Contact force amplitudes (N, compressive), rail displacement under each wheelset and
        wheelset displacement (m, downward) at ``(mu + n) Omega_L``.
    """
    model = VehicleModel.from_params(model)
    n, m = block_shape(H)
    if n != model.n_wheelsets:
        raise ValueError(f'H is for {n} wheelsets, the vehicle has {model.n_wheelsets}')
    R = np.asarray(R, dtype=complex)
    if R.shape[:2] != (n, m):
        raise ValueError(f'R must have shape ({n}, {m}, ...), got {R.shape}')
    rhs_shape = R.shape
    Rf = R.reshape(n * m, -1)
    A, V = coupling_matrix(model, H, speed, L, mu)
    F = np.linalg.solve(A, apply_block_diagonal(V, Rf))
    Y = block_matrix(H) @ F
    Z = Y + Rf if model.kH is None else Y + Rf + F / model.kH
    return F.reshape(rhs_shape), Y.reshape(rhs_shape), Z.reshape(rhs_shape)


def wheelset_phases(offsets, k):
    """``exp(i k a_j)`` (n_w, len(k)): the phase at which wheelset j meets ``exp(i k x)``."""
    return np.exp(1j * np.multiply.outer(np.asarray(offsets, dtype=float), np.atleast_1d(k)))


def shift_identity_error(H_mu, H_mu_plus_1):
    """max |H(v, mu + 1)[p, n] - H(v, mu)[p + 1, n + 1]| / max |H| (dimensionless).

    Both (..., 2S+1, 2S+1); ``H_mu_plus_1`` is the receptance computed with
    ``omega0 = (mu + 1) Omega_L`` directly (outside the Bloch range, for the test of the
    identity).
    """
    a = np.asarray(H_mu)[..., 1:, 1:]
    b = np.asarray(H_mu_plus_1)[..., :-1, :-1]
    return float(np.abs(a - b).max() / np.abs(a).max())
