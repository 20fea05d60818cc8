"""The FE simulators' bearing force of each slab on the invert (issue 14): exactness of the slab
integral, static equilibrium, the static distribution against the frequency domain, and the
bookkeeping of the moving window.

The comparisons of the force histories with the frequency domain at 80 km/h (smooth and rough
rail, half vehicle and car) reuse the FE runs of
tests/timedomain/test_fe_roughness_vs_frequency_domain.py and live there.
"""
import numpy as np
import pytest

from fst_ros.invert.history import slab_force_history
from fst_ros.timedomain import FESettings, SpeedProfile, kmh, simulate, simulate_train
from fst_ros.timedomain import mesh as fe_mesh
from fst_ros.timedomain.simulate import window_layout
from fst_ros.timedomain.slab_force import SlabForces
from fst_ros.vehicle.params import TrainParams

#: measured |sum_j F_j - load| / load at the static state (the static solve's round-off;
#: max over the cases of each test): half vehicle 1.4e-10 (wheel at 2.5 m), car 1.3e-10
STATIC_SUM = dict(half=1.4e-10, car=1.3e-10)
#: measured max_j |F_j FE - F_j FD| / W of the static slab forces against the frequency
#: domain at v = 0 (its quadrature tolerance 1e-7): 8.3e-9
STATIC_FD = 8.3e-9
#: measured max |F_j window - F_j whole stretch| / W over the slabs crossed, 120 km/h, 0.6 s
WINDOW_VS_FULL = 1.2e-6
MARGIN = 3.0


@pytest.mark.parametrize('joints', ['free', 'continuous'])
def test_slab_integral_is_exact_for_cubics(track, joints):
    """S @ q integrates the slab displacement over each slab exactly when it is a cubic per slab
    (free joints: a different cubic on every slab, through the duplicated joint DOFs)."""
    mesh = fe_mesh.build_mesh(track.replace(slab_joints=joints), -12.0, 18.0, 7)
    S = fe_mesh.slab_integral_matrix(mesh)
    L, n_per = track.L, mesh.elements_per_slab
    n_slabs = mesh.n_elements // n_per
    assert S.shape == (n_slabs, mesh.n_dof) and n_slabs == 5
    rng = np.random.default_rng(3)
    coef = rng.normal(size=(n_slabs, 4)) * np.array([1e-3, 1e-4, 1e-5, 1e-6])
    if joints == 'continuous':
        coef[:] = coef[0]
    q = np.full(mesh.n_dof, np.nan)
    q[mesh.rail_dof.ravel()] = 0.0
    x = mesh.x_nodes
    for s in range(n_slabs):
        p = np.polynomial.Polynomial(coef[s])
        for i in range(s * n_per, (s + 1) * n_per + 1):
            table = mesh.slab_right if i < (s + 1) * n_per else mesh.slab_left
            if table[i, 0] >= 0:
                q[table[i]] = p(x[i]), p.deriv()(x[i])
    assert not np.isnan(q).any()
    exact = np.array([np.polynomial.Polynomial(c).integ()(x[0] + np.array([s + 1, s]) * L)
                      @ [1.0, -1.0] for s, c in enumerate(coef)])
    np.testing.assert_allclose(S @ q, exact, rtol=1e-12, atol=0.0)


@pytest.mark.parametrize('joints', ['free', 'continuous'])
def test_recorder_equals_the_slab_integral(track, joints):
    """The recorder's forces equal k2 S q + c2 S v (free joints: through its dense blocks, the
    continuous slab: through S itself)."""
    tr = track.replace(slab_joints=joints)
    mesh = fe_mesh.build_mesh(tr, 0.0, 30.0, 8)
    S = fe_mesh.slab_integral_matrix(mesh)
    rec = SlabForces(mesh, tr, -12.0, 3)
    assert (rec.blocks is not None) == (joints == 'free')
    rng = np.random.default_rng(5)
    q, v = rng.normal(size=(2, mesh.n_dof)) * [[1e-3], [1e-2]]
    rec.record(1, q, v)
    expected = tr.k2 * (S @ q) + tr.c2 * (S @ v)
    np.testing.assert_allclose(rec.slots[1], expected, rtol=1e-12,
                               atol=1e-13 * np.abs(expected).max())
    rec.record(0, q, v)
    rec.record(2, q, v)
    index, force = rec.result()
    np.testing.assert_array_equal(index, np.arange(-2, 3))
    np.testing.assert_array_equal(force[:, 1], rec.slots[1])


@pytest.mark.noble_smoke
def test_static_slab_forces_sum_to_the_wheel_loads(track, vehicle):
    """At the static state (the first sample) the bearings carry the whole wheel load(s):
    half vehicle at three phases (windowed and whole-stretch meshes), reference car."""
    worst = dict(half=0.0, car=0.0)
    for x0 in (0.0, 2.5, 4.9):
        for window in (True, False):
            res = simulate(track, vehicle, SpeedProfile(kmh(80.0), x0=x0), duration=1e-4,
                           settings=FESettings(window=window))
            F = res.slab_force[:, 0]
            assert np.isfinite(F).all()
            worst['half'] = max(worst['half'], abs(F.sum() / vehicle.weight - 1.0))
    car = simulate_train(track, TrainParams.reference(), SpeedProfile(kmh(80.0), x0=0.3),
                         duration=1e-4)
    load = car.static_loads.sum()
    worst['car'] = abs(car.slab_force[:, 0].sum() / load - 1.0)
    print(f'static: |sum F_j / load - 1| half vehicle {worst["half"]:.1e}, car '
          f'{worst["car"]:.1e}')
    for kind in worst:
        assert worst[kind] <= MARGIN * STATIC_SUM[kind]


def test_static_slab_forces_match_the_frequency_domain(track, vehicle):
    """The static distribution over the slabs (wheel over a joint: two slabs carry 0.516 W each
    and their neighbours lift by 0.017 W; mid-slab: 0.993 W) equals the frequency domain's
    stationary load (v = 0, :func:`fst_ros.invert.history.slab_force_history`)."""
    W = vehicle.weight
    x0s = (0.0, 2.5, 4.9)
    runs = [simulate(track, vehicle, SpeedProfile(kmh(80.0), x0=x0), duration=1e-4)
            for x0 in x0s]
    slabs = runs[0].slab_index
    fd = slab_force_history(track, vehicle, 0.0, x0s, slabs=slabs)
    worst = 0.0
    for k, res in enumerate(runs):
        np.testing.assert_array_equal(res.slab_index, slabs)
        worst = max(worst, np.abs(res.slab_force[:, 0] - fd.smooth[:, k]).max() / W)
    np.testing.assert_allclose(runs[0].slab_history(0)[0] / W, 0.51612, atol=1e-5)
    np.testing.assert_allclose(runs[0].slab_history(1)[0] / W, -0.01672, atol=1e-5)
    np.testing.assert_allclose(runs[1].slab_history(0)[0] / W, 0.99301, atol=1e-5)
    print(f'static slab forces FE - FD: {worst:.1e} W')
    assert worst <= MARGIN * STATIC_FD


def test_slab_forces_follow_the_moving_window(track, vehicle):
    """Window run: slab j is reported exactly while it lies in the window (NaN before it enters
    and after it leaves), the slab numbers cover every slab meshed, and the accessors agree."""
    settings = FESettings(elements_per_slab=12, dt_max=1e-3)
    x0 = 0.31                 # the samples never fall on a slab joint
    res = simulate(track, vehicle, SpeedProfile(kmh(120.0), x0=x0), duration=0.6,
                   settings=settings)
    L = track.L
    length, back = window_layout(track, settings)
    n_ms = round(length / L)
    first = np.floor((res.x - back) / L).astype(int)      # the window's first slab
    assert res.info['window_shifts'] == first[-1] - first[0] > 0
    np.testing.assert_array_equal(res.slab_index, np.arange(first[0], first[-1] + n_ms))
    j = res.slab_index[:, None]
    inside = (j >= first[None, :]) & (j < first[None, :] + n_ms)
    np.testing.assert_array_equal(np.isfinite(res.slab_force), inside)
    assert res.slab_force.shape == (res.slab_index.size, res.t.size)
    cols = res.slab_force_arrays()
    j0 = int(res.slab_index[3])
    np.testing.assert_array_equal(cols[f'slab_force_{j0}'], res.slab_history(j0))
    assert np.isnan(res.slab_history(res.slab_index[-1] + 1)).all()
    assert 'slab_force' not in ''.join(res.arrays())       # the run CSV is unchanged
    # the loaded slab carries most of the load
    i = int(np.floor(res.x[-1] / L)) - res.slab_index[0]
    assert 0.5 < res.slab_force[i, -1] / vehicle.weight < 1.1
    # the slabs the wheel crosses as on the whole-stretch mesh (no window)
    full = simulate(track, vehicle, SpeedProfile(kmh(120.0), x0=x0), duration=0.6,
                    settings=FESettings(elements_per_slab=12, dt_max=1e-3, window=False))
    crossed = range(int(np.floor(x0 / L)), int(np.floor(res.x[-1] / L)) + 1)
    diff = max(np.abs(res.slab_history(j) - full.slab_history(j)).max() for j in crossed)
    print(f'window vs whole stretch, slabs {list(crossed)}: {diff / vehicle.weight:.1e} W')
    assert diff <= MARGIN * WINDOW_VS_FULL * vehicle.weight
