"""Cubic Hermite interpolation on one interval: the basis and the interval lookup.

The one helper behind the harmonic table's interpolation in speed
(:class:`fst_ros.vehicle.table.HarmonicTable`, :mod:`fst_ros.vehicle.online`) and the shape
functions of the finite beam elements (:mod:`fst_ros.timedomain.elements`). On an interval of
width ``h`` with local coordinate ``u`` in [0, 1], a function with values ``f0, f1`` and
derivatives ``d0, d1`` at its ends is ``w0 f0 + w1 d0 + w2 f1 + w3 d1`` with the weights of
:func:`basis` (as scipy's ``CubicHermiteSpline`` on that interval).
"""
from __future__ import annotations

import bisect

import numpy as np


def basis(u, h):
    """Cubic Hermite weights at local coordinate ``u`` of an interval of width ``h``.

    Parameters
    ----------
    u : float or array_like
        Position in the interval, 0 at its left end, 1 at its right end (-).
    h : float
        Width of the interval, in the unit of the abscissa (m, m/s, ...).

    Returns
    -------
    numpy.ndarray
        Shape ``(..., 4)``: the weights of (value left, derivative left, value right,
        derivative right); units -, h, -, h. A Python float ``u`` takes a fast scalar path
        (the online solver calls this on every update) with the same arithmetic.
    """
    if isinstance(u, float):
        u2, u3 = u * u, u * u * u
        return np.array([2 * u3 - 3 * u2 + 1, (u3 - 2 * u2 + u) * h, -2 * u3 + 3 * u2,
                         (u3 - u2) * h])
    u = np.asarray(u, dtype=float)
    u2, u3 = u * u, u * u * u
    return np.stack([2 * u3 - 3 * u2 + 1, (u3 - 2 * u2 + u) * h, -2 * u3 + 3 * u2,
                     (u3 - u2) * h], axis=-1)


def locate(grid, x):
    """The interval of a sorted grid holding ``x``: returns ``(i, u, h)``.

    Parameters
    ----------
    grid : sequence of float
        Strictly increasing abscissae, at least two (a list is fastest).
    x : float
        Abscissa. Outside the grid the first or last interval is used (``u`` < 0 or > 1,
        i.e. extrapolation); clamp ``x`` first to hold the end values.

    Returns
    -------
    tuple
        ``i`` (int, the interval [grid[i], grid[i+1]]), ``u`` (float, (x - grid[i]) / h) and
        ``h`` (float, grid[i+1] - grid[i]).
    """
    i = min(max(bisect.bisect_right(grid, x) - 1, 0), len(grid) - 2)
    h = grid[i + 1] - grid[i]
    return i, (x - grid[i]) / h, h
