"""FE track in the static limit: element matrices, exact infinite-track solutions, equilibrium,
the mirror symmetry of a slab, and a very slow moving vehicle."""
import numpy as np
import pytest
from scipy import integrate

from fst_ros.timedomain import elements, exact
from fst_ros.timedomain import mesh as fe_mesh
from fst_ros.timedomain.profile import SpeedProfile, kmh
from fst_ros.timedomain.simulate import FESettings, simulate, static_deflection
from fst_ros.vehicle.params import VehicleParams

LOAD = 1.0e5  # N


@pytest.fixture(scope='module')
def uniform(track):
    return track.replace(slab_joints='continuous')


def _gauss(h, f, n=8):
    """int_0^h f(x) dx by Gauss-Legendre (f returns arrays over the last axis of points)."""
    t, w = np.polynomial.legendre.leggauss(n)
    x = 0.5 * h * (t + 1.0)
    return 0.5 * h * np.tensordot(w, f(x), axes=(0, 0))


@pytest.mark.parametrize('h', [0.0625, 0.5, 1.7])
def test_element_matrices_follow_from_the_shape_functions(h):
    shape = lambda x: elements.hermite_shape(x / h, h)  # noqa: E731
    curv = lambda x: elements.hermite_shape_dx2(x / h, h)  # noqa: E731
    layer = _gauss(h, lambda x: shape(x)[:, :, None] * shape(x)[:, None, :])
    bend = _gauss(h, lambda x: curv(x)[:, :, None] * curv(x)[:, None, :])
    np.testing.assert_allclose(elements.consistent_layer(h), layer, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(elements.bending_stiffness(h), bend, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(elements.shape_integral(h), _gauss(h, shape), rtol=1e-12)
    # the shape functions interpolate any cubic exactly from (w, dw/dx) at the nodes
    p = np.polynomial.Polynomial([0.3, -1.1, 0.7, 2.0])
    xi = np.linspace(0.0, 1.0, 11)
    dofs = np.array([p(0.0), p.deriv()(0.0), p(h), p.deriv()(h)])
    np.testing.assert_allclose(elements.hermite_shape(xi, h) @ dofs, p(xi * h), rtol=1e-12,
                               atol=1e-12)
    np.testing.assert_allclose(elements.hermite_shape_dx2(xi, h) @ dofs,
                               p.deriv(2)(xi * h), rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize('EI2', [1430.0e6, 0.0])
def test_closed_form_matches_the_wavenumber_integral(uniform, EI2):
    """The residue evaluation of the static two-beam solution equals direct quadrature of
    (1/pi) int_0^inf Y1(xi) cos(xi x) d xi."""
    tr = uniform.replace(EI2=EI2)
    edges = np.linspace(0.0, 300.0, 151)
    for x in (0.0, 0.4, 1.3, 3.0, 7.5):
        head = sum(integrate.quad(lambda k: exact.static_symbol(tr, k) * np.cos(k * x), a, b,
                                  epsabs=1e-24, epsrel=1e-12)[0]
                   for a, b in zip(edges[:-1], edges[1:]))
        if x == 0.0:
            tail = integrate.quad(lambda k: exact.static_symbol(tr, k), edges[-1], np.inf,
                                  epsabs=0.0, epsrel=1e-12)[0]
        else:
            tail = integrate.quad(lambda k: exact.static_symbol(tr, k), edges[-1], np.inf,
                                  weight='cos', wvar=x)[0]
        ref = (head + tail) / np.pi
        assert exact.static_rail_deflection(tr, x) == pytest.approx(ref, rel=1e-7, abs=1e-18)


@pytest.mark.parametrize('EI2', [1430.0e6, 0.0])
def test_continuous_slab_static_deflection_matches_closed_form(uniform, EI2):
    """Infinite two-beam Winkler track (continuous slab; EI2 = 0: slab as a mass layer):
    rail and slab deflection along the track and the rail deflection under the load."""
    tr = uniform.replace(EI2=EI2)
    mesh = fe_mesh.build_mesh(tr, -90.0, 96.0, 48)
    x_load = 0.3 * mesh.h  # inside an element
    q = static_deflection(mesh, x_load, LOAD)
    x = x_load + np.linspace(-15.0, 15.0, 121)
    x = x[np.abs(x - x_load) > mesh.h]  # the loaded element: see rail_under_load below
    rail = fe_mesh.rail_displacement(mesh, q, x)
    slab = fe_mesh.slab_displacement(mesh, q, x)
    ref_rail = exact.static_rail_deflection(tr, x - x_load, LOAD)
    ref_slab = exact.static_slab_deflection(tr, x - x_load, LOAD)
    y0 = exact.static_rail_deflection(tr, 0.0, LOAD)
    err_rail = np.abs(rail - ref_rail).max() / y0
    err_slab = np.abs(slab - ref_slab).max() / exact.static_slab_deflection(tr, 0.0, LOAD)
    under = fe_mesh.rail_under_load(mesh, q, x_load, LOAD)
    print(f'EI2 = {EI2:g}: field errors rail {err_rail:.1e}, slab {err_slab:.1e}, '
          f'under the load {under / y0 - 1.0:.1e}')
    assert err_rail < 5e-6 and err_slab < 5e-6
    assert under == pytest.approx(y0, rel=1e-5)
    # the bubble matters: without it the FE is visibly stiffer under the load
    interp = fe_mesh.rail_displacement(mesh, q, x_load)[0]
    assert abs(interp / y0 - 1.0) > 5.0 * abs(under / y0 - 1.0)


def test_static_mesh_convergence_under_the_load(uniform):
    """Error of the rail deflection under a mid-element load falls like h^4 (with the
    bubble)."""
    y0 = exact.static_rail_deflection(uniform, 0.0, LOAD)
    errors = []
    for n in (12, 24, 48):
        mesh = fe_mesh.build_mesh(uniform, -90.0, 96.0, n)
        x_load = 0.5 * mesh.h
        q = static_deflection(mesh, x_load, LOAD)
        errors.append(abs(fe_mesh.rail_under_load(mesh, q, x_load, LOAD) / y0 - 1.0))
    print('static error under the load (h = L/12, L/24, L/48):', errors)
    assert errors[0] / errors[1] > 10.0 and errors[1] / errors[2] > 10.0
    assert errors[2] < 1e-5


@pytest.mark.parametrize('s', [0.0, 0.7, 3.0, 5.2])
def test_discontinuous_static_equilibrium(track, s):
    """Free slab joints: the bearings carry the whole load, the pads too, for any phase."""
    mesh = fe_mesh.build_mesh(track, -30.0, 42.0, 48)
    q = static_deflection(mesh, s, LOAD)
    assert fe_mesh.bearing_reaction(mesh, track, q) == pytest.approx(LOAD, rel=1e-10)
    rail_w = np.zeros(mesh.n_dof)
    np.add.at(rail_w, mesh.elem_rail,
              np.broadcast_to(elements.shape_integral(mesh.h), mesh.elem_rail.shape))
    pad = track.k1 * (rail_w @ q - mesh.bearing_weights @ q)
    assert pad == pytest.approx(LOAD, rel=1e-10)


def test_discontinuous_static_symmetry(track):
    """Deflection under a static load at phase s equals that at L - s (on a stretch that is
    not itself symmetric about the loaded slab), and differs from the continuous slab."""
    L = track.L
    mesh = fe_mesh.build_mesh(track, -5 * L, 8 * L, 48)
    solve = fe_mesh_factor(mesh)
    under = {}
    for s in (0.0, 0.45, 1.0, 1.9, 2.6, 3.0, 3.4, 4.1, 5.0, 5.55, L):
        q = static_deflection(mesh, s, LOAD, solve=solve)
        under[s] = fe_mesh.rail_under_load(mesh, q, s, LOAD)
    for s in (0.0, 0.45, 1.0, 1.9, 2.6):
        assert under[s] == pytest.approx(under[round(L - s, 10)], rel=1e-8)
    # the slab end is softer than its middle: the joint is visible
    assert under[0.0] > 1.05 * under[3.0]
    cont = track.replace(slab_joints='continuous')
    mesh_c = fe_mesh.build_mesh(cont, -5 * L, 8 * L, 48)
    q = static_deflection(mesh_c, 0.0, LOAD)
    assert fe_mesh.rail_under_load(mesh_c, q, 0.0, LOAD) < 0.95 * under[0.0]


def fe_mesh_factor(mesh):
    from scipy.sparse.linalg import factorized
    return factorized(mesh.K.tocsc())


@pytest.mark.parametrize('joints', ['free', 'continuous'])
def test_very_slow_vehicle_reproduces_the_static_deflection(track, joints):
    """At 1 km/h the rail displacement under the wheel follows the static deflection under the
    static wheel load over a whole slab, and the contact force stays the static load."""
    tr = track.replace(slab_joints=joints)
    vehicle = VehicleParams.reference()
    settings = FESettings(elements_per_slab=48, dt_max=4e-3, margin=18.0, absorber_length=6.0)
    v = kmh(1.0)
    duration = tr.L / v
    res = simulate(tr, vehicle, SpeedProfile(v, x0=0.0), duration=duration, settings=settings)
    mesh = fe_mesh.build_mesh(tr, -30.0, 36.0, 48)
    solve = fe_mesh_factor(mesh)
    pick = np.linspace(0, len(res.x) - 1, 25).astype(int)
    ref = []
    for x in res.x[pick]:
        q = static_deflection(mesh, x, vehicle.weight, solve=solve)
        ref.append(fe_mesh.rail_under_load(mesh, q, x, vehicle.weight))
    ref = np.array(ref)
    err = np.abs(res.rail[pick] / ref - 1.0).max()
    print(f'{joints}: 1 km/h vs static, max relative error {err:.2e}')
    assert err < 2e-4
    assert np.abs(res.force / vehicle.weight - 1.0).max() < 2e-4
    if joints == 'continuous':
        exact_y = exact.static_rail_deflection(tr, 0.0, vehicle.weight)
        assert np.abs(res.rail / exact_y - 1.0).max() < 2e-4
    else:
        # the joint makes the static deflection vary by several per cent along the slab
        assert np.ptp(ref) > 0.05 * ref.mean()


def test_mass_layer_slab_has_no_joints(track):
    """EI2 = 0: the slab is a mass layer, so free joints and a continuous slab are the same
    track; both match the closed form of the rail on the series stiffness k1 k2/(k1 + k2)."""
    L = track.L
    y0 = exact.static_rail_deflection(track.replace(EI2=0.0), 0.0, LOAD)
    for s in (0.0, 0.02, 1.3, 3.0):
        under = []
        for joints in ('free', 'continuous'):
            tr = track.replace(EI2=0.0, slab_joints=joints)
            mesh = fe_mesh.build_mesh(tr, -8 * L, 9 * L, 48)
            q = static_deflection(mesh, s, LOAD)
            under.append(fe_mesh.rail_under_load(mesh, q, s, LOAD))
        assert under[0] == pytest.approx(under[1], rel=2e-5)
        assert under[0] == pytest.approx(y0, rel=2e-5)


def test_moving_load_solution_tends_to_the_static_one(uniform):
    """The wavenumber-integral moving-load solution at a crawling speed is the closed-form
    static one; at speed the bowl deepens and trails behind the load."""
    y0 = exact.static_rail_deflection(uniform, 0.0)
    for r in (0.0, 0.7, -2.0, 3.0):
        crawl = exact.moving_load_deflection(uniform, 1e-3, r)
        assert crawl == pytest.approx(exact.static_rail_deflection(uniform, r), abs=2e-7 * y0)
    v = kmh(300.0)
    assert exact.moving_load_deflection(uniform, v, 0.0) > 1.005 * y0
    assert exact.moving_load_deflection(uniform, v, -1.0) > exact.moving_load_deflection(
        uniform, v, 1.0)
