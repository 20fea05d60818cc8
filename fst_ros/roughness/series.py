"""Series of roughness lines against chainage: the force, rail and wheelset records of
:mod:`fst_ros.roughness.response` summed from their line amplitudes.

A line at wavenumber k (rad/m) with the slab harmonics q (|q| <= B) is the series
``Re sum_q amp[q] exp(i (k + 2 pi q / L) (x - joint))`` in chainage x (m); units those of
the amplitudes (N, m).
"""
from __future__ import annotations

import math

import numpy as np


def line_series_uniform(k, amp, L, period, x0, n, joint=0.0):
    """:func:`line_series` on the uniform grid ``x0 + j period / n`` (j < n) by one inverse FFT:
    every line and harmonic must lie on the lines 2 pi i / period (period a whole number of
    slabs, k on its grid). Returns (x (n,), values (n_w, n))."""
    n_c, n_w, nb = amp.shape
    B = (nb - 1) // 2
    n_s = int(round(period / L))
    i = np.rint(k * period / (2.0 * math.pi)).astype(np.int64)
    if np.abs(i * 2.0 * math.pi / period - k).max(initial=0.0) > 1e-9 * max(1.0, k.max()):
        raise ValueError('the lines are not on the grid of the period')
    idx = (i[:, None] + n_s * np.arange(-B, B + 1)[None, :]).ravel()
    if np.abs(idx).max(initial=0) >= n // 2:
        raise ValueError(f'{n} points do not resolve the highest line (index {idx.max()})')
    # phases of the grid origin relative to the joint
    kk = 2.0 * math.pi * idx / period
    a = amp.transpose(1, 0, 2).reshape(n_w, -1) * np.exp(1j * kk * (x0 - joint))[None, :]
    spec = np.zeros((n_w, n), dtype=complex)
    for w in range(n_w):
        np.add.at(spec[w], idx % n, a[w])
    values = (np.fft.ifft(spec, axis=1) * n).real
    return x0 + period / n * np.arange(n), values


def on_period_grid(exc, L):
    """True when every line is on the grid 2 pi i / period and the period is whole slabs."""
    n_s = exc.period / L
    i = exc.k * exc.period / (2.0 * math.pi)
    return (abs(n_s - round(n_s)) < 1e-9 * max(1.0, n_s)
            and np.abs(i - np.rint(i)).max() < 1e-6)


def line_series(k, amp, L, x, joint=0.0):
    """Real series ``Re sum_i sum_q amp[i, j, q] exp(i (k_i + 2 pi q / L) x')`` at x (m),
    x' = x - joint, for amp (n_c, n_w, 2B+1): (n_w, len(x))."""
    x = np.asarray(x, dtype=float) - joint
    n_c, n_w, nb = amp.shape
    B = (nb - 1) // 2
    kk = (k[:, None] + 2.0 * math.pi * np.arange(-B, B + 1)[None, :] / L).ravel()
    a = amp.transpose(1, 0, 2).reshape(n_w, -1)
    out = np.zeros((n_w, x.size))
    step = max(16, int(2 ** 22 // max(1, kk.size)))          # <= 64 MB of exponentials
    for c in range(0, x.size, step):
        e = np.exp(1j * np.outer(kk, x[c:c + step]))
        out[:, c:c + step] = (a @ e).real
    return out
