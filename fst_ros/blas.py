"""One BLAS thread around the many tiny dense products of the quadratures.

The Periodic-Fourier quadratures (every :func:`fst_ros.track.quadrature.integrate_real_line`:
harmonic and cross receptances, Bloch receptances, slab forces, passage curves) and the Bloch
coupling solves make thousands of small batched complex products and solves (a few tens of
rows each). A multi-threaded BLAS (OpenBLAS starts one thread per core) only adds its
hand-over cost to each of them, and on shared cores it oversubscribes: measured, the reference
car's roughness response 6.8 s with the default threads against 1.1 s with one, on 2 loaded
cores (issue 23 measured 9.8 s against 2.2 s for a car pass; 57x for the products alone).
One thread also fixes the summation order, so the bits do not depend on how many cores the
process was given.

:data:`one_blas_thread` is that limit as a context manager and a decorator, applied once
where the small products are made (the quadrature, the harmonic balance and the Bloch solve),
so that every caller (the public API, the CLIs, the node's table builds) gets it without a
limit of its own. Each entry is a ``threadpoolctl`` limit of its own, so nesting restores the
limits found at each level, and the semantics across Python threads are threadpoolctl's: with
OpenBLAS' process-wide pool the limit is set by one thread at a time, another thread's limit
meanwhile being ignored (it then runs with the limit in force). ``threadpool_limits`` itself
would serve but inspects every loaded library at each entry (about 1 ms); here the
:class:`threadpoolctl.ThreadpoolController` is kept and built again only after new modules
were imported (a new BLAS may have been loaded: threadpoolctl's own ``get_cached_controller``
rule, which its 3.1 on Ubuntu Noble lacks), which makes an entry about 20 us.
"""
from __future__ import annotations

import functools
import sys
import threading

from threadpoolctl import ThreadpoolController

_cache = {'controller': None, 'n_modules': -1}


def _controller():
    """The kept :class:`ThreadpoolController`, built again after new imports."""
    if _cache['controller'] is None or _cache['n_modules'] != len(sys.modules):
        _cache['controller'] = ThreadpoolController()
        _cache['n_modules'] = len(sys.modules)
    return _cache['controller']


class _OneThread:
    """Context manager and decorator: BLAS and OpenMP limited to one thread inside."""

    def __init__(self):
        self._limiters = threading.local()

    def __enter__(self):
        limiter = _controller().limit(limits=1)
        limiter.__enter__()
        stack = getattr(self._limiters, 'stack', None)
        if stack is None:
            stack = self._limiters.stack = []
        stack.append(limiter)
        return self

    def __exit__(self, *exc):
        self._limiters.stack.pop().__exit__(*exc)
        return False

    def __call__(self, func):
        @functools.wraps(func)
        def limited(*args, **kwargs):
            with self:
                return func(*args, **kwargs)
        return limited


#: ``with one_blas_thread:`` or ``@one_blas_thread``
one_blas_thread = _OneThread()


def blas_threads():
    """The number of threads of each loaded BLAS / OpenMP library now (list of ints)."""
    return [info['num_threads'] for info in ThreadpoolController().info()]


__all__ = ['blas_threads', 'one_blas_thread']
