"""Globally adaptive Gauss-Kronrod (7/15) quadrature of vector-valued integrands on the real line.

The integrand is evaluated on whole batches of panels at once and returns the Kronrod and Gauss
weighted sums of every output itself (so an integrand that is a sum of matrix products can
contract the node axis inside one large matrix product instead of materialising every node's
output); every output shares the nodes.
The real line is mapped onto (-1, 1) by ``xi = X t / (1 - t^2)``: linear (``xi ~ X t``) in the
core |xi| < X and algebraic in the tails, where integrands decaying like ``xi^-4`` or faster
become smooth functions of t vanishing at t = +-1. Panels are refined by bisection in t until
the sum of the per-panel error estimates |K15 - G7| (a conservative estimate of the Kronrod
result's error) is below the requested tolerance.

Memory: the Kronrod sums of every output are kept per panel (a split panel's are replaced by
its halves'), the error estimate only as one number per panel (:class:`PanelNorm`): a pass
holds about twice ``n_panels x outputs`` complex values (the old and the new panel set at a
refinement step) plus one batch of the integrand's own arrays.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from fst_ros.blas import one_blas_thread

# QUADPACK qk15 abscissae (Kronrod) and weights; Gauss 7-point weights at the odd nodes.
_XGK = np.array([0.991455371120812639206854697526329, 0.949107912342758524526189684047851,
                 0.864864423359769072789712788640926, 0.741531185599394439863864773280788,
                 0.586087235467691130294144845693013, 0.405845151377397166906606412076961,
                 0.207784955007898467600689403773245, 0.0])
_WGK = np.array([0.022935322010529224963732008058970, 0.063092092629978553290700663189204,
                 0.104790010322250183839876322541518, 0.140653259715525918745189590510238,
                 0.169004726639267902826583426598550, 0.190350578064785409913256402421014,
                 0.204432940075298892414161999234649, 0.209482141084727828012999174891714])
_WG = np.array([0.129484966168869693270611432679082, 0.279705391489276667901467771423780,
                0.381830050505118944950369775488975, 0.417959183673469387755102040816327])

NODES = np.concatenate([-_XGK[:-1], _XGK[::-1]])                     # 15 nodes on [-1, 1]
W_KRONROD = np.concatenate([_WGK[:-1], _WGK[::-1]])
_wg_full = np.zeros(8)
_wg_full[1::2] = _WG
W_GAUSS = np.concatenate([_wg_full[:-1], _wg_full[::-1]])


@dataclass(frozen=True)
class PanelNorm:
    """An ``error_norm`` that separates into a per-panel reduction and a scale of the integral.

    ``norm(abs_err, value) = reduce(abs_err) / scale(value)``: ``reduce`` maps the absolute
    errors ``(n_panels,) + out_shape`` to one non-negative number per panel (units of the
    outputs) and does not depend on the integral; ``scale`` maps the current integral
    (``out_shape``) to a positive number. :func:`integrate_real_line` then stores only the
    reduced error of each panel, when it is evaluated, and divides by the scale of the
    current integral at every step: the same panel errors as the full norm, exactly.
    """

    reduce: Callable[[np.ndarray], np.ndarray]
    scale: Callable[[np.ndarray], float]

    def __call__(self, abs_err, value):
        return self.reduce(abs_err) / self.scale(value)


def _max_per_panel(abs_err):
    """Largest absolute error of each panel over all outputs, (n_panels,)."""
    return abs_err.reshape(abs_err.shape[0], -1).max(axis=1)


def _max_modulus(value):
    """Largest modulus of the integral over all outputs (1 if the integral is 0)."""
    ref = np.abs(value).max()
    return ref if ref > 0 else 1.0


#: Error norm of vector outputs: per panel, the largest absolute error over all outputs
#: relative to the largest modulus of the current integral (a :class:`PanelNorm`).
relative_max_norm = PanelNorm(reduce=_max_per_panel, scale=_max_modulus)


def xi_of_t(t, scale):
    """Map t in (-1, 1) to xi on the real line (units of ``scale``)."""
    return scale * t / (1.0 - t * t)


def dxi_dt(t, scale):
    """Jacobian d xi / d t of :func:`xi_of_t`."""
    tt = t * t
    return scale * (1.0 + tt) / (1.0 - tt) ** 2


def t_of_xi(xi, scale):
    """Inverse of :func:`xi_of_t` (dimensionless t in (-1, 1))."""
    xi = np.asarray(xi, dtype=float)
    return 2.0 * xi / (scale + np.sqrt(scale * scale + 4.0 * xi * xi))


@dataclass
class QuadratureResult:
    """Integral over the real line with its error estimate and the work it took."""

    value: np.ndarray          #: integral of every output (shape of the integrand's outputs)
    error: float               #: estimated error, in units of the caller's error norm
    n_nodes: int               #: integrand evaluations
    n_panels: int              #: final number of panels
    converged: bool            #: error <= tolerance within the node budget


def pointwise(func):
    """Wrap ``func(xi) -> (len(xi),) + out_shape`` as a panel function for integrate_real_line."""
    def panel_sums(xi, wk, wg):
        values = func(xi.ravel())
        values = values.reshape(xi.shape + values.shape[1:])
        extra = (None,) * (values.ndim - 2)
        return ((values * wk[(...,) + extra]).sum(axis=1),
                (values * wg[(...,) + extra]).sum(axis=1))
    return panel_sums


@one_blas_thread
def integrate_real_line(panel_func, xi_breaks, *, scale, tol, error_norm, max_nodes=200_000,
                        batch_panels=64, tail_panels=4, progress=None):
    """Integrate over the real line, adaptively, to ``sum(error_norm(err)) <= tol``.

    Parameters
    ----------
    panel_func : callable
        ``panel_func(xi, wk, wg)`` with node abscissae ``xi`` and the Kronrod and Gauss
        weights (Jacobian included) ``wk``, ``wg``, all of shape ``(n_panels, 15)``, returns
        the two weighted sums over the node axis, each of shape ``(n_panels,) + out_shape``
        (see :func:`pointwise` for an integrand given node by node).
    xi_breaks : array_like
        Increasing initial breakpoints in xi (their span is the core, beyond it the tails).
    scale : float
        Scale X of the map ``xi = X t / (1 - t^2)`` (same unit as xi).
    tol : float
        Tolerance on the summed panel errors, measured with ``error_norm``.
    error_norm : PanelNorm or callable
        ``error_norm(abs_err, value)`` maps the per-panel absolute errors ``|K15 - G7|`` of
        shape ``(n_panels,) + out_shape`` (and the current integral) to per-panel scalars.
        A :class:`PanelNorm` (e.g. :data:`relative_max_norm`) is reduced to one error per
        panel as soon as the panel is evaluated (``reduce``, in the outputs' units: for
        :data:`relative_max_norm` the panel's largest absolute error over all outputs) and
        divided by ``scale`` of the current integral at every step; any other callable
        keeps the full error arrays of all panels (memory ``n_panels x outputs`` more).
    progress : callable, optional
        Called as ``progress(n_nodes)`` after each batch.

    Returns
    -------
    QuadratureResult
    """
    if isinstance(error_norm, PanelNorm):
        reduce, combine = error_norm.reduce, lambda e, v: e / error_norm.scale(v)
    else:
        reduce, combine = None, error_norm
    t_breaks = t_of_xi(np.asarray(xi_breaks, dtype=float), scale)
    left = np.linspace(-1.0, t_breaks[0], tail_panels + 1)
    right = np.linspace(t_breaks[-1], 1.0, tail_panels + 1)
    edges = np.unique(np.concatenate([left, t_breaks, right]))
    a, b = edges[:-1], edges[1:]

    kron, err = _evaluate_panels(panel_func, a, b, scale, batch_panels, reduce)
    n_nodes = a.size * NODES.size
    if progress:
        progress(n_nodes)
    while True:
        value = kron.sum(axis=0)
        panel_err = combine(err, value)
        total = float(panel_err.sum())
        if total <= tol or n_nodes >= max_nodes:
            break
        # bisect the worst panels until the rest would be within half the tolerance
        order = np.argsort(panel_err)[::-1]
        remaining = total - np.cumsum(panel_err[order])
        n_split = int(np.searchsorted(-remaining, -0.5 * tol) + 1)
        n_split = max(1, min(n_split, order.size,
                             (max_nodes - n_nodes) // (2 * NODES.size) or 1))
        split = order[:n_split]
        keep = np.ones(a.size, dtype=bool)
        keep[split] = False
        mid = 0.5 * (a[split] + b[split])
        na = np.concatenate([a[split], mid])
        nb = np.concatenate([mid, b[split]])
        k_new, e_new = _evaluate_panels(panel_func, na, nb, scale, batch_panels, reduce)
        n_nodes += na.size * NODES.size
        if progress:
            progress(n_nodes)
        a = np.concatenate([a[keep], na])
        b = np.concatenate([b[keep], nb])
        kron = _replace_rows(kron, keep, k_new)
        err = _replace_rows(err, keep, e_new)
        del k_new, e_new
    return QuadratureResult(value=value, error=total, n_nodes=n_nodes, n_panels=a.size,
                            converged=total <= tol)


def _replace_rows(old, keep, new):
    """``concatenate([old[keep], new])`` without the temporary copy of ``old[keep]``."""
    n_keep = int(np.count_nonzero(keep))
    out = np.empty((n_keep + new.shape[0],) + old.shape[1:], dtype=np.result_type(old, new))
    # mode='clip' (the indices are valid): 'raise' would buffer the output, a full copy
    np.take(old, np.flatnonzero(keep), axis=0, out=out[:n_keep], mode='clip')
    out[n_keep:] = new
    return out


def _evaluate_panels(panel_func, a, b, scale, batch_panels, reduce=None):
    """Kronrod integrals (n_panels, *out) and the errors |Kronrod - Gauss| of the panels:
    reduced per panel by ``reduce`` (n_panels,) as each batch is evaluated, or all of them
    (n_panels, *out) when ``reduce`` is None."""
    kron = err = None
    for start in range(0, a.size, batch_panels):
        pa, pb = a[start:start + batch_panels], b[start:start + batch_panels]
        half = 0.5 * (pb - pa)
        t = 0.5 * (pa + pb)[:, None] + half[:, None] * NODES[None, :]
        jac = dxi_dt(t, scale) * half[:, None]                        # (np, 15)
        k, g = panel_func(xi_of_t(t, scale), W_KRONROD[None, :] * jac, W_GAUSS[None, :] * jac)
        e = np.abs(k - g)
        del g
        if reduce is not None:
            e = np.asarray(reduce(e), dtype=float)
        if kron is None:
            kron = np.empty((a.size,) + k.shape[1:], dtype=k.dtype)
            err = np.empty((a.size,) + e.shape[1:], dtype=e.dtype)
        elif not np.can_cast(k.dtype, kron.dtype):                  # e.g. real, then complex
            kron = kron.astype(np.result_type(kron, k))
        kron[start:start + pa.size] = k
        err[start:start + pa.size] = e
    return kron, err
