"""The bearing force of every slab on the invert in the FE simulators (issue 14).

Slab j (chainage [j L, (j + 1) L), the FE puts the joints at x = j L) presses on the invert
with ``F_j(t) = integral over the slab of k2 y2 + c2 dy2/dt dx`` [N] (positive downward; y2 the
slab displacement, positive downward, from the track's static equilibrium under its own
weight), exact for the Hermite interpolation (:func:`fst_ros.timedomain.mesh.
slab_integral_matrix`). :class:`SlabForces` records it at every recorded step of
:func:`fst_ros.timedomain.simulate.simulate` and :func:`fst_ros.timedomain.train.
simulate_train`, following the moving window; the results carry ``slab_force`` (n_slabs, nt)
and ``slab_index`` (n_slabs,).
"""
from __future__ import annotations

import numpy as np

from fst_ros.timedomain import mesh as fe_mesh


def slab_history(result, j):
    """Bearing force [N] (nt,) of slab j of an FEResult or FETrainResult (NaN where slab j
    is not meshed, all NaN for a slab never meshed)."""
    i = int(j) - int(result.slab_index[0])
    if 0 <= i < len(result.slab_index):
        return result.slab_force[i]
    return np.full(result.t.shape, np.nan)


def slab_force_arrays(result):
    """Column name -> array: t [s], x [m] (leading wheelset), slab_force_<j> [N] per slab."""
    out = {'t': result.t, 'x': result.x}
    for j, row in zip(result.slab_index, result.slab_force):
        out[f'slab_force_{j}'] = row
    return out


class SlabForces:
    """Recorder of the bearing force [N] of every slab of the mesh on the invert (positive
    downward): ``k2 S q + c2 S v`` with S = :func:`fst_ros.timedomain.mesh.
    slab_integral_matrix`, kept per mesh slab with the number of the mesh's first slab;
    :meth:`shift` follows a one-slab move of the window, :meth:`result` gives
    (slab_index (n_slabs,), slab_force (n_slabs, n_rec) NaN where not meshed).

    Free joints give every slab its own block of consecutive DOFs with the same weights (the
    mesh and the numbering repeat slab by slab): then the forces are two dense products on a
    reshaped view of q and v (in the time loop a third of the cost of the sparse products,
    measured: 8 against 28 us per step), else S is used.
    """

    def __init__(self, mesh, track, offset, n_rec):
        S = fe_mesh.slab_integral_matrix(mesh)
        k2, c2 = float(track.k2), float(track.c2)
        self.n_ms = S.shape[0]
        self.blocks = _uniform_blocks(S)
        if self.blocks is not None:
            start, width, w = self.blocks
            self.blocks = (start, start + self.n_ms * width, width)
            self.wk, self.wc = k2 * w, c2 * w
        else:
            self.Sk, self.Sc = (k2 * S).tocsr(), (c2 * S).tocsr()
        self.first = int(round((mesh.x_min + offset) / mesh.slab_length))
        self.slots = np.empty((n_rec, self.n_ms))
        self.firsts = np.empty(n_rec, dtype=np.int64)

    def shift(self):
        """The window moved one slab forward."""
        self.first += 1

    def record(self, k, q, v):
        """Record sample k: the forces for the DOF displacements q [m, -] and velocities v
        [m/s, 1/s]."""
        if self.blocks is not None:
            i0, i1, width = self.blocks
            self.slots[k] = (q[i0:i1].reshape(self.n_ms, width) @ self.wk
                             + v[i0:i1].reshape(self.n_ms, width) @ self.wc)
        else:
            self.slots[k] = self.Sk @ q + self.Sc @ v
        self.firsts[k] = self.first

    def result(self):
        """(slab_index (n_slabs,) int, slab_force (n_slabs, n_rec) [N])."""
        n_rec, n_ms = self.slots.shape
        lo = int(self.firsts.min())
        index = np.arange(lo, int(self.firsts.max()) + n_ms)
        force = np.full((index.size, n_rec), np.nan)
        rows = (self.firsts - lo)[None, :] + np.arange(n_ms)[:, None]
        force[rows, np.arange(n_rec)[None, :]] = self.slots.T
        return index, force


def _uniform_blocks(S):
    """(start, width, w) when row s of the CSR matrix S is zero outside the DOFs
    [start + s width, start + (s + 1) width) and equal to w (width,) on them; else None."""
    S = S.tocsr()
    S.sort_indices()
    n = S.shape[0]
    counts = np.diff(S.indptr)
    if n < 1 or np.any(counts == 0):
        return None
    lo = S.indices[S.indptr[:-1]]
    hi = S.indices[S.indptr[1:] - 1]
    width = int(lo[1] - lo[0]) if n > 1 else int(hi[0] - lo[0] + 1)
    if width < 1 or np.any(lo != lo[0] + width * np.arange(n)) or np.any(hi - lo >= width):
        return None
    rows = np.repeat(np.arange(n), counts)
    B = np.zeros((n, width))
    B[rows, S.indices - lo[rows]] = S.data
    if not np.array_equal(B, np.broadcast_to(B[0], B.shape)):
        return None
    return int(lo[0]), width, B[0].copy()
