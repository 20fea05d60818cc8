"""Cubic Hermite beam elements: shape functions and consistent element matrices.

An element of length ``h`` has the degrees of freedom ``(w1, t1, w2, t2)``: the displacement
``w`` [m] (positive downward) and the slope ``t = dw/dx`` [-] at its left and right node. All
matrices follow from the same shape functions (:func:`hermite_shape`), so the stiffness, mass,
foundation and damping matrices are mutually consistent.
"""
from __future__ import annotations

import numpy as np

from fst_ros import hermite


def hermite_shape(xi, h):
    """Hermite shape functions at local coordinates ``xi`` in [0, 1] of an element of length
    ``h`` [m]; returns an array (..., 4) [-, m, -, m] weighting ``(w1, t1, w2, t2)``
    (:func:`fst_ros.hermite.basis`)."""
    return hermite.basis(np.asarray(xi, dtype=float), h)


def hermite_shape_dx2(xi, h):
    """Second x-derivatives of the Hermite shape functions at ``xi``; array (..., 4) in
    [1/m^2, 1/m, 1/m^2, 1/m] (curvature of the interpolated displacement per DOF)."""
    xi = np.asarray(xi, dtype=float)
    return np.stack([(-6.0 + 12.0 * xi) / h**2,
                     (-4.0 + 6.0 * xi) / h,
                     (6.0 - 12.0 * xi) / h**2,
                     (6.0 * xi - 2.0) / h], axis=-1)


def bending_stiffness(h):
    """Element bending-stiffness matrix per unit EI, int N''^T N'' dx, 4x4 in units of
    1/m^3 (w-w block) to 1/m (t-t block); multiply by EI [N m^2]."""
    return np.array([[12.0, 6.0 * h, -12.0, 6.0 * h],
                     [6.0 * h, 4.0 * h * h, -6.0 * h, 2.0 * h * h],
                     [-12.0, -6.0 * h, 12.0, -6.0 * h],
                     [6.0 * h, 2.0 * h * h, -6.0 * h, 4.0 * h * h]]) / h**3


def consistent_layer(h):
    """Element matrix int N^T N dx of a uniform layer per unit coefficient, 4x4 in units of m
    (w-w block) to m^3 (t-t block); times m [kg/m] gives the consistent mass matrix, times
    k [N/m^2] the consistent Winkler stiffness, times c [N s/m^2] the consistent damping."""
    return np.array([[156.0, 22.0 * h, 54.0, -13.0 * h],
                     [22.0 * h, 4.0 * h * h, 13.0 * h, -3.0 * h * h],
                     [54.0, 13.0 * h, 156.0, -22.0 * h],
                     [-13.0 * h, -3.0 * h * h, -22.0 * h, 4.0 * h * h]]) * h / 420.0


def shape_integral(h):
    """int N dx over the element, shape (4,) in [m, m^2, m, m^2]: the work-equivalent weights
    of a uniform distributed load (bearing reaction of a displacement field)."""
    return np.array([h / 2.0, h * h / 12.0, h / 2.0, -h * h / 12.0])


def bubble_compliance(xi, h, EI):
    """Deflection [m/N] under a unit point force at local coordinate ``xi`` of a beam element
    of length ``h`` [m] and bending stiffness ``EI`` [N m^2] with all four nodal DOFs held:
    h^3 xi^3 (1 - xi)^3 / (3 EI). It is the part of the exact deflection under a point load
    that the cubic Hermite interpolation misses (zero at the nodes)."""
    xi = np.asarray(xi, dtype=float)
    return h**3 * (xi * (1.0 - xi)) ** 3 / (3.0 * EI)
