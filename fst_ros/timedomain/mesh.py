"""Finite-element mesh of the two-beam floating-slab track and its sparse global matrices.

The rail beam and the slab beam share the node positions ``x_i = x_min + i h`` with
``h = L / elements_per_slab``; the stretch starts and ends at slab joints. With
``slab_joints='free'`` every interior joint carries two slab nodes (the right end of one slab and
the left end of the next: no shear or moment transfer); the rail is continuous everywhere. DOFs
are numbered node by node (rail ``w, t``, then slab ``w, t`` of each slab copy), so the global
matrices are narrowly banded. Displacements are positive downward.

End zones of length ``absorber_length`` at both ends of the stretch carry extra dashpots to
ground on rail and slab (consistent matrices, quadratically graded coefficient
``2 m rate ((d / absorber_length) ** 2)`` at depth ``d`` into the zone) that absorb waves
travelling to the ends.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from fst_ros.timedomain import elements


@dataclass(frozen=True)
class TrackMesh:
    """Discretised track: node positions [m], DOF maps and sparse global matrices (SI).

    ``M`` [kg, kg m, kg m^2], ``C`` [N s/m ...] and ``K`` [N/m ...] act on the DOF vector
    (displacements [m] and slopes [-], positive downward). ``rail_dof[i]`` are the rail DOFs
    ``(w, t)`` of node ``i``; ``slab_left[i]`` / ``slab_right[i]`` the slab DOFs of the slab
    ending / starting at node ``i`` (equal except at free joints, -1 where there is no slab).
    """

    x_nodes: np.ndarray
    h: float
    elements_per_slab: int
    slab_length: float
    rail_dof: np.ndarray
    slab_left: np.ndarray
    slab_right: np.ndarray
    elem_rail: np.ndarray
    elem_slab: np.ndarray
    n_dof: int
    M: sp.csr_matrix
    C: sp.csr_matrix
    K: sp.csr_matrix
    bearing_weights: np.ndarray
    absorber_length: float
    absorber_rate: float
    rail_EI: float

    @property
    def x_min(self):
        """Left end of the stretch in m."""
        return float(self.x_nodes[0])

    @property
    def x_max(self):
        """Right end of the stretch in m."""
        return float(self.x_nodes[-1])

    @property
    def n_elements(self):
        """Number of elements along the stretch (per beam)."""
        return len(self.x_nodes) - 1

    @property
    def length(self):
        """Length of the meshed stretch in m."""
        return self.x_max - self.x_min


def build_mesh(track, x_min, x_max, elements_per_slab, absorber_length=0.0,
               absorber_rate=0.0):
    """Mesh of the stretch [x_min, x_max] m (both rounded outward to slab joints) of ``track``
    (a TrackParams) with ``elements_per_slab`` cubic elements per slab; returns a TrackMesh."""
    L = track.L
    n_per = int(elements_per_slab)
    if n_per < 1:
        raise ValueError(f'elements_per_slab must be >= 1, got {elements_per_slab}')
    j0 = math.floor(x_min / L + 1e-9)
    j1 = math.ceil(x_max / L - 1e-9)
    if j1 <= j0:
        j1 = j0 + 1
    h = L / n_per
    n_el = (j1 - j0) * n_per
    x_nodes = j0 * L + h * np.arange(n_el + 1)
    rail_dof, slab_left, slab_right, n_dof = _number_dofs(n_el, n_per,
                                                          free=not track.continuous)
    elem_rail = np.hstack([rail_dof[:-1], rail_dof[1:]])
    elem_slab = np.hstack([slab_right[:-1], slab_left[1:]])
    x_mid = 0.5 * (x_nodes[:-1] + x_nodes[1:])
    grade = absorber_grade(x_mid, x_nodes[0], x_nodes[-1], absorber_length)
    c_abs = 2.0 * absorber_rate * grade
    M, C, K = _assemble(track, h, elem_rail, elem_slab, c_abs, n_dof)
    weights = np.zeros(n_dof)
    np.add.at(weights, elem_slab, np.broadcast_to(elements.shape_integral(h),
                                                  elem_slab.shape))
    return TrackMesh(x_nodes=x_nodes, h=h, elements_per_slab=n_per, slab_length=L,
                     rail_dof=rail_dof, slab_left=slab_left, slab_right=slab_right,
                     elem_rail=elem_rail, elem_slab=elem_slab, n_dof=n_dof, M=M, C=C, K=K,
                     bearing_weights=weights, absorber_length=float(absorber_length),
                     absorber_rate=float(absorber_rate), rail_EI=float(track.EI1))


def absorber_grade(x, x_min, x_max, length):
    """Absorber grade in [0, 1] at positions ``x`` [m]: ((depth into the end zone) / length)^2,
    zero outside the end zones of ``length`` m at both ends of [x_min, x_max]."""
    x = np.asarray(x, dtype=float)
    if length <= 0.0:
        return np.zeros_like(x)
    depth = np.maximum(x_min + length - x, 0.0) + np.maximum(x - (x_max - length), 0.0)
    return np.minimum(depth / length, 1.0) ** 2


def _number_dofs(n_el, n_per, free):
    """Node-by-node DOF numbering; returns rail_dof, slab_left, slab_right (n_nodes, 2), n."""
    n_nodes = n_el + 1
    rail = np.empty((n_nodes, 2), dtype=np.int64)
    left = np.full((n_nodes, 2), -1, dtype=np.int64)
    right = np.full((n_nodes, 2), -1, dtype=np.int64)
    k = 0
    for i in range(n_nodes):
        rail[i] = (k, k + 1)
        k += 2
        joint = free and i % n_per == 0
        if i > 0:
            left[i] = (k, k + 1)
            k += 2
        if i < n_el:
            if joint or i == 0:
                right[i] = (k, k + 1)
                k += 2
            else:
                right[i] = left[i]
    return rail, left, right, k


def _assemble(track, h, elem_rail, elem_slab, c_abs, n_dof):
    """Global sparse M, C, K (CSR) from the 8x8 rail+slab element matrices."""
    hb = elements.bending_stiffness(h)
    hl = elements.consistent_layer(h)
    z = np.zeros((4, 4))
    me = np.block([[track.m1 * hl, z], [z, track.m2 * hl]])
    ke = np.block([[track.EI1 * hb + track.k1 * hl, -track.k1 * hl],
                   [-track.k1 * hl, track.EI2 * hb + (track.k1 + track.k2) * hl]])
    ce = np.block([[track.c1 * hl, -track.c1 * hl],
                   [-track.c1 * hl, (track.c1 + track.c2) * hl]])
    # absorber dashpots to ground: mass-proportional per element, scaled by the grade
    ca = np.block([[track.m1 * hl, z], [z, track.m2 * hl]])
    dofs = np.hstack([elem_rail, elem_slab])
    rows = np.repeat(dofs, 8, axis=1).ravel()
    cols = np.tile(dofs, (1, 8)).ravel()
    n_el = len(dofs)

    def glob(blocks):
        return sp.csr_matrix((blocks.ravel(), (rows, cols)), shape=(n_dof, n_dof))

    M = glob(np.broadcast_to(me, (n_el, 8, 8)))
    K = glob(np.broadcast_to(ke, (n_el, 8, 8)))
    C = glob(ce[None] + c_abs[:, None, None] * ca[None])
    return M, C, K


def locate(mesh, x):
    """Element index and local coordinate in [0, 1) of position ``x`` [m]; (int, float).
    A node belongs to the element on its right (the last node to the last element)."""
    u = (x - mesh.x_min) / mesh.h
    e = int(math.floor(u + 1e-12))
    if e < 0 or e > mesh.n_elements or (e == mesh.n_elements and u > e + 1e-9):
        raise ValueError(f'position {x} m outside the meshed stretch '
                         f'[{mesh.x_min}, {mesh.x_max}] m')
    e = min(e, mesh.n_elements - 1)
    return e, min(max(u - e, 0.0), 1.0)


def rail_shape(mesh, x):
    """Rail DOF indices (4,) and Hermite weights (4,) giving the rail displacement [m] at
    ``x`` [m] as weights @ q[indices]; the same weights distribute a point load there."""
    e, xi = locate(mesh, x)
    return mesh.elem_rail[e], elements.hermite_shape(xi, mesh.h)


def contact_compliance(mesh, x):
    """Local rail compliance [m/N] under a point force at ``x`` [m] missing from the Hermite
    interpolation (the element bubble, zero at nodes): add ``R`` times it to the interpolated
    rail displacement under a load ``R`` to get the displacement under the load."""
    e, xi = locate(mesh, x)
    return float(elements.bubble_compliance(xi, mesh.h, mesh.rail_EI))


def rail_under_load(mesh, q, x, load):
    """Rail displacement [m] (positive downward) under a point force ``load`` [N] acting on
    the rail at ``x`` [m]: Hermite interpolation of q plus the element bubble."""
    idx, n = rail_shape(mesh, x)
    return float(n @ q[idx]) + load * contact_compliance(mesh, x)


def slab_shape(mesh, x):
    """Slab DOF indices (4,) and Hermite weights (4,) for the slab displacement [m] at ``x``
    [m]; at a joint the slab starting there (phase s = 0) is used."""
    e, xi = locate(mesh, x)
    return mesh.elem_slab[e], elements.hermite_shape(xi, mesh.h)


def _interpolate(shape, mesh, q, x):
    x = np.atleast_1d(np.asarray(x, dtype=float))
    out = np.empty_like(x)
    for k, xk in enumerate(x):
        idx, n = shape(mesh, xk)
        out[k] = n @ q[idx]
    return out


def rail_displacement(mesh, q, x):
    """Rail displacement [m] (positive downward) at positions ``x`` [m] for DOF vector q."""
    return _interpolate(rail_shape, mesh, q, x)


def slab_displacement(mesh, q, x):
    """Slab displacement [m] (positive downward) at positions ``x`` [m] for DOF vector q."""
    return _interpolate(slab_shape, mesh, q, x)


def point_load(mesh, x, load):
    """Global load vector [N, N m] of a downward point force ``load`` [N] on the rail at x."""
    f = np.zeros(mesh.n_dof)
    idx, n = rail_shape(mesh, x)
    f[idx] += load * n
    return f


def bearing_reaction(mesh, track, q):
    """Total force of the bearing layer on the ground, k2 * int y2 dx, in N (positive when
    the slab pushes the ground down)."""
    return float(track.k2 * (mesh.bearing_weights @ q))


def slab_integral_matrix(mesh):
    """Sparse CSR matrix S (n_slabs, n_dof) [m, m^2] with ``S @ q`` the integral of the slab
    displacement over each slab of the mesh (row s: slab s, from x_min + s L to
    x_min + (s + 1) L), exact for the Hermite interpolation: per element
    h / 2 (w1 + w2) + h^2 / 12 (t1 - t2). The bearing force of the slabs on the ground [N]
    (positive downward) is then ``k2 S q + c2 S dq/dt``."""
    n_el = mesh.n_elements
    n_per = mesh.elements_per_slab
    rows = np.repeat(np.arange(n_el) // n_per, 4)
    w = np.broadcast_to(elements.shape_integral(mesh.h), mesh.elem_slab.shape)
    S = sp.csr_matrix((w.ravel(), (rows, mesh.elem_slab.ravel())),
                      shape=(n_el // n_per, mesh.n_dof))
    S.sum_duplicates()
    return S


def banded_upper(A):
    """Upper banded storage (LAPACK 'U', kd+1 rows) of a symmetric sparse matrix; returns
    (ab, kd)."""
    A = sp.coo_matrix(A)
    upper = A.row <= A.col
    r, c, v = A.row[upper], A.col[upper], A.data[upper]
    kd = int(np.max(c - r)) if len(r) else 0
    ab = np.zeros((kd + 1, A.shape[0]))
    np.add.at(ab, (kd + r - c, c), v)
    return ab, kd


def slab_shift_map(mesh):
    """DOF maps (dst, src) for moving the mesh one slab in +x: the state of node i + n_per
    moves to node i, i.e. ``new[dst] = old[src]``; DOFs not in dst (the new last slab) start
    at rest. Valid because the mesh is identical slab by slab."""
    n_per = mesh.elements_per_slab
    n_nodes = len(mesh.x_nodes)
    dst, src = [], []
    for table in (mesh.rail_dof, mesh.slab_left, mesh.slab_right):
        new = table[:n_nodes - n_per].ravel()
        old = table[n_per:].ravel()
        keep = (new >= 0) & (old >= 0)
        dst.append(new[keep])
        src.append(old[keep])
    dst = np.concatenate(dst)
    src = np.concatenate(src)
    _, first = np.unique(dst, return_index=True)  # shared left/right copies appear twice
    return dst[first], src[first]
