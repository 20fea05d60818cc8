"""One BLAS thread around the quadratures' and the harmonic balance's small dense products.

A multi-threaded BLAS made the public API up to 57x slower on shared cores (issue 23: a car
pass 9.8 s against 2.2 s; here the car's roughness response 6.8 s against 1.1 s and a slab
force history 8.2 s against 1.8 s on 2 loaded cores). Timings are not asserted: what is, is
that every small product of the public API runs with one thread, whatever the caller's
limits, and that the caller's limits are restored.
"""
import importlib
import math
import threading

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

from fst_ros.blas import blas_threads, one_blas_thread
from fst_ros.invert.history import slab_force_history
from fst_ros.roughness.profile import HarmonicComponents
from fst_ros.roughness.response import roughness_response
from fst_ros.vehicle.params import TrainParams

LINE = HarmonicComponents(k=np.array([2 * math.pi / 2.5]), amplitude=np.array([1e-5]),
                          phase=np.array([0.0]))


#: the kernels of the small dense products: the quadratures' node solves and Filon sums, the
#: harmonic balance's and the Bloch coupling's matrices (formed just before their solve)
KERNELS = ('fst_ros.track.periodic_fourier.solve_nodes', 'fst_ros.track.cross.filon_sums',
           'fst_ros.invert.bearing.filon_sums', 'fst_ros.vehicle.train_coupling.coupling_matrix',
           'fst_ros.roughness.bloch.coupling_matrix')


@pytest.fixture
def spies(monkeypatch):
    """Record the BLAS thread counts seen in every call of the kernels."""
    seen = {}
    for target in KERNELS:
        module, name = target.rsplit('.', 1)
        func = getattr(importlib.import_module(module), name)

        def spy(*args, _func=func, _name=name, **kwargs):
            seen.setdefault(_name, []).append(max(blas_threads()))
            return _func(*args, **kwargs)
        monkeypatch.setattr(target, spy)
    return seen


@pytest.mark.parametrize('call', ['roughness_response', 'slab_force_history'])
def test_the_public_api_runs_its_small_products_on_one_thread(track, spies, call):
    car = TrainParams.reference()
    with threadpool_limits(limits=2):
        if call == 'roughness_response':
            roughness_response(track, car, 60 / 3.6, LINE, x=np.linspace(0.0, 6.0, 5))
        else:
            slab_force_history(track, car, 60 / 3.6, np.linspace(-3.0, 3.0, 3), profile=LINE)
        after = blas_threads()
    assert set(spies) == {'solve_nodes', 'filon_sums', 'coupling_matrix'}
    assert {name: set(threads) for name, threads in spies.items()} == {
        'solve_nodes': {1}, 'filon_sums': {1}, 'coupling_matrix': {1}}
    assert max(after) == 2                       # the caller's limits are back


def test_one_blas_thread_is_reentrant_and_restores_the_limits():
    with threadpool_limits(limits=2):
        with one_blas_thread:
            with one_blas_thread:
                assert max(blas_threads()) == 1
            assert max(blas_threads()) == 1      # the inner exit keeps the outer limit
        assert max(blas_threads()) == 2


def test_a_thread_of_its_own_is_limited_while_inside():
    seen = []

    def worker():
        with one_blas_thread:
            seen.append(max(blas_threads()))
        seen.append(max(blas_threads()))

    with threadpool_limits(limits=2):
        pass                                     # no thread holds the limits now
    t = threading.Thread(target=worker)
    t.start()
    t.join(timeout=60)
    assert seen == [1, max(blas_threads())]


def test_the_decorator_keeps_the_function_and_its_result():
    @one_blas_thread
    def f(a, b=1):
        """doc"""
        return a + b, max(blas_threads())

    with threadpool_limits(limits=2):
        assert f(1, b=2) == (3, 1)
    assert f.__doc__ == 'doc' and f.__name__ == 'f'
