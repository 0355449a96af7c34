"""Rigid contacts: force balance of a force-controlled plate, Coulomb stick/slip, a
clear error without contact, the arbitrary rigid surface and the contact outputs."""

import felupe as fem
import numpy as np
import pytest

from footfe.solve.items.rigid_contact import (
    NoContactError,
    RigidDiskContact,
    RigidPlaneContact,
    RigidSurfaceContact,
    SignedDistanceGrid,
    TriangleSurface,
    solve_augmented,
)
from footfe.solve.items.contact_output import ContactOutput, sensors_per_cm2_to_pitch


def _block(n=(5, 5, 3), size=(4.0, 4.0, 2.0), extra=((2.0, 2.0, 0.0),)):
    cube = fem.Cube(b=size, n=n)
    pts = np.vstack([cube.points, np.array(extra, dtype=float)])
    mesh = fem.Mesh(pts, cube.cells, "hexahedron")
    field = fem.FieldContainer([fem.Field(fem.RegionHexahedron(mesh), dim=3)])
    solid = fem.SolidBody(fem.NeoHooke(mu=0.1, bulk=1.0), field)
    bottom = np.flatnonzero(np.isclose(cube.points[:, 2], 0.0))
    return cube, mesh, field, solid, bottom


def _tangent_error(item, u, dofs, h=1e-7):
    """Largest difference between the columns ``dofs`` of ``item``'s tangent and central
    differences of its residual in the displacements ``u`` (changed in place, restored)."""
    K = item.assemble.matrix().toarray()
    base, worst = u.copy(), 0.0
    for d in dofs:
        x = base.ravel().copy()
        x[d] += h
        u[:] = x.reshape(u.shape)
        rp = item.assemble.vector().toarray()[:, 0]
        x[d] -= 2 * h
        u[:] = x.reshape(u.shape)
        rm = item.assemble.vector().toarray()[:, 0]
        u[:] = base
        worst = max(worst, float(np.abs((rp - rm) / (2 * h) - K[:, d]).max()))
    return worst


def _bottom_facets(cube):
    """Quad facets of the z = 0 face."""
    z0 = np.isclose(cube.points[:, 2], 0.0)
    cells = cube.cells
    # hexahedron face 0-1-2-3 is the bottom face of fem.Cube cells
    f = cells[:, :4]
    return f[np.all(z0[f], axis=1)]


@pytest.mark.parametrize("augmented, smoothing", [(False, 0.0), (True, 0.0), (False, 0.02)])
def test_force_controlled_plate_balances_the_load(augmented, smoothing):
    cube, mesh, field, solid, bottom = _block()
    plate = RigidDiskContact(
        field, bottom, cube.npoints, diameter=114.3, friction=0.5, multiplier=5.0,
        force_controlled=True, augmented=augmented, smoothing=smoothing,
    )
    # start the plate just in contact with the block (0.01 mm overlap)
    field[0].values[cube.npoints, 2] = 0.01
    load = fem.PointLoad(field, [cube.npoints])
    idx = np.arange(mesh.npoints)
    bc = {
        "top": fem.Boundary(field[0], fz=2.0),
        "plate": fem.Boundary(field[0], mask=idx == cube.npoints, skip=(0, 0, 1)),
    }
    F = 0.3
    step = fem.Step([solid, plate, load], ramp={load: [[0, 0, F * s] for s in (0.25, 0.5, 0.75, 1.0)]}, boundaries=bc)
    job = fem.Job([step])
    if augmented:
        history = solve_augmented(lambda: job.evaluate(verbose=0), [plate], tol=1e-5)
        assert history[-1] <= 1e-5 < history[0]
    else:
        job.evaluate(verbose=0)
    out = ContactOutput.from_contact(plate, facets=_bottom_facets(cube))
    assert out.normal_force == pytest.approx(F, rel=1e-3)
    # the support of the fixed top face pushes down with the same load (the reaction
    # is the internal force of the block at the supported nodes)
    r = solid.assemble.vector().toarray()[:, 0].reshape(-1, 3)
    top = np.isclose(mesh.points[:, 2], 2.0)
    assert r[top, 2].sum() == pytest.approx(-F, rel=1e-3)
    # symmetric block: centre of pressure on the axis; sensor grid conserves force
    assert np.allclose(out.centre_of_pressure[:2], [2.0, 2.0], atol=1e-6)
    grid = out.sensor_grid(sensors_per_cm2=25)
    assert grid.pitch == pytest.approx(2.0)
    assert grid.total_force == pytest.approx(out.normal_force, rel=1e-12)
    assert out.contact_area == pytest.approx(16.0, rel=0.05)


def test_smoothed_penalty_tangent_matches_finite_differences():
    cube, mesh, field, solid, bottom = _block()
    plate = RigidPlaneContact(field, bottom, cube.npoints, friction=0.0, multiplier=5.0, smoothing=0.05)
    u = field[0].values
    u[bottom, 2] = np.linspace(-0.1, 0.06, len(bottom))  # deep, in the band and free nodes
    assert _tangent_error(plate, u, field[0].indices.dof[bottom, 2]) < 1e-6
    # force-gap law: k s for s >= eps, k eps / 4 at s = 0, zero above eps
    f = plate.nodal_forces()[:, 2]
    s = -u[bottom, 2]
    eps = 0.05
    expect = np.where(s >= eps, 5.0 * s, np.where(s > -eps, 5.0 * (s + eps) ** 2 / (4 * eps), 0.0))
    assert np.allclose(f, expect, atol=1e-12)


def test_plate_outside_the_foot_gives_a_clear_error():
    cube, mesh, field, solid, bottom = _block(extra=((200.0, 0.0, 0.0),))
    with pytest.raises(NoContactError, match="none of the"):
        RigidDiskContact(field, bottom, cube.npoints, diameter=20.0, force_controlled=True)


def test_force_controlled_plate_that_loses_contact_raises():
    cube, mesh, field, solid, bottom = _block()
    plate = RigidDiskContact(field, bottom, cube.npoints, diameter=114.3, multiplier=5.0, force_controlled=True)
    load = fem.PointLoad(field, [cube.npoints], values=[0, 0, 0.1])
    idx = np.arange(mesh.npoints)
    field[0].values[cube.npoints, 2] = -0.5  # plate 0.5 mm below the block: no contact
    bc = {"top": fem.Boundary(field[0], fz=2.0),
          "plate": fem.Boundary(field[0], mask=idx == cube.npoints, skip=(0, 0, 1))}
    with pytest.raises(NoContactError, match="touches none"):
        fem.Job([fem.Step([solid, plate, load], boundaries=bc)]).evaluate(verbose=0)


def _friction_setup(mu):
    """A block pressed by its (rigidly tied) top face on a fixed frictional floor."""
    # the floor starts 0.01 mm into the block, so the first tangent has contact stiffness
    cube, mesh, field, solid, bottom = _block(extra=((2.0, 2.0, 0.01), (2.0, 2.0, 2.0)))
    floor = RigidPlaneContact(field, bottom, cube.npoints, friction=mu, multiplier=5.0, multiplier_tangential=5.0)
    top = np.flatnonzero(np.isclose(cube.points[:, 2], 2.0))
    tie = fem.MultiPointConstraint(field, top, cube.npoints + 1, multiplier=1e3)
    load = fem.PointLoad(field, [cube.npoints + 1])
    idx = np.arange(mesh.npoints)
    bc = {"floor": fem.Boundary(field[0], mask=idx == cube.npoints)}
    return cube, mesh, field, solid, floor, tie, load, bc


def test_friction_sticks_below_and_slides_above_the_coulomb_limit():
    mu, N = 0.5, 0.4
    cube, mesh, field, solid, floor, tie, load, bc = _friction_setup(mu)
    items = [solid, floor, tie, load]
    # (1) press, (2) push sideways with 80 % of mu N: the block sticks
    press = fem.Step(items, ramp={load: [[0, 0, -N * s] for s in (0.5, 1.0)]}, boundaries=bc)
    push = fem.Step(items, ramp={load: [[0.8 * mu * N * s, 0, -N] for s in (0.5, 1.0)]}, boundaries=bc)
    fem.Job([press, push]).evaluate(verbose=0)
    out = ContactOutput.from_contact(floor, facets=_bottom_facets(cube))
    assert not np.any(floor.results.slip)
    assert out.shear_force[0] == pytest.approx(-0.8 * mu * N, rel=1e-3)  # opposes the push
    assert out.normal_force == pytest.approx(N, rel=1e-3)
    slip_stick = field[0].values[cube.npoints + 1, 0]

    # (3) drive the top sideways by displacement: it slides, shear = mu * normal force
    cube, mesh, field, solid, floor, tie, load, bc = _friction_setup(mu)
    items = [solid, floor, tie, load]
    press = fem.Step(items, ramp={load: [[0, 0, -N * s] for s in (0.5, 1.0)]}, boundaries=bc)
    fem.Job([press]).evaluate(verbose=0)
    idx = np.arange(mesh.npoints)
    drive = dict(bc, x=fem.Boundary(field[0], mask=idx == cube.npoints + 1, skip=(0, 1, 1)))
    load.update([0, 0, -N])
    slide = fem.Step(items, ramp={drive["x"]: [0.5, 1.0, 1.5, 2.0]}, boundaries=drive)
    fem.Job([slide]).evaluate(verbose=0)
    # flags of the converged iteration (re-evaluating the contact resets them)
    assert np.all(floor.results.slip[floor.results.active])
    out = ContactOutput.from_contact(floor, facets=_bottom_facets(cube))
    on = out.active
    assert np.allclose(np.linalg.norm(out.shear_nodal[on], axis=1), mu * out.normal_nodal[on], rtol=1e-6)
    assert out.normal_force == pytest.approx(N, rel=1e-3)
    assert abs(out.shear_force[0]) == pytest.approx(mu * N, rel=1e-6)
    assert 2.0 > slip_stick  # sanity: the sticking block moved less than the slid one


def test_signed_distance_and_triangle_surfaces_agree_on_a_plane():
    # a tilted plane z = 0.1 x as an SDF grid and as two triangles
    n = np.array([-0.1, 0.0, 1.0]) / np.sqrt(1.01)
    sdf = SignedDistanceGrid.from_function(lambda p: p @ n, (-5, -5, -5), (5, 5, 5), 0.5)
    tri = TriangleSurface([[-50, -50, -5], [50, -50, 5], [50, 50, 5], [-50, 50, -5]], [[0, 1, 2], [0, 2, 3]])
    x = np.random.default_rng(1).uniform(-3, 3, (20, 3))
    g1, n1 = sdf.evaluate(x)
    g2, n2 = tri.evaluate(x)
    assert np.allclose(g1, x @ n, atol=1e-12) and np.allclose(g2, x @ n, atol=1e-9)
    assert np.allclose(n1, n) and np.allclose(n2, n)


def test_rigid_surface_presses_block_like_a_plane():
    # a fixed rigid surface (triangles) under the block, the top face pushed down
    cube, mesh, field, solid, bottom = _block()
    surf = TriangleSurface([[-10, -10, 0], [10, -10, 0], [10, 10, 0], [-10, 10, 0]], [[0, 1, 2], [0, 2, 3]])
    contact = RigidSurfaceContact(field, bottom, cube.npoints, surf, multiplier=5.0)
    idx = np.arange(mesh.npoints)
    bc = {"top": fem.Boundary(field[0], fz=2.0, skip=(1, 1, 0)),
          "xy": fem.Boundary(field[0], fz=2.0, skip=(0, 0, 1)),
          "surf": fem.Boundary(field[0], mask=idx == cube.npoints)}
    step = fem.Step([solid, contact], ramp={bc["top"]: [-0.05, -0.1]}, boundaries=bc)
    fem.Job([step]).evaluate(verbose=0)
    out = ContactOutput.from_contact(contact, facets=_bottom_facets(cube))
    r = solid.assemble.vector().toarray()[:, 0].reshape(-1, 3)
    top = np.isclose(mesh.points[:, 2], 2.0)
    assert out.normal_force == pytest.approx(-r[top, 2].sum(), rel=1e-6)
    assert out.normal_force > 0


def test_sensor_pitch_and_bad_input():
    assert sensors_per_cm2_to_pitch(4) == pytest.approx(5.0)
    with pytest.raises(ValueError, match="diameter"):
        cube, mesh, field, solid, bottom = _block()
        RigidDiskContact(field, bottom, cube.npoints, diameter=-1.0)
    with pytest.raises(ValueError, match="exactly one"):
        ContactOutput.from_forces(np.zeros((1, 3)), np.zeros((1, 3)), [0, 0, 1], area=[1.0]).sensor_grid()


def test_grf_medio_lateral_component_points_lateral():
    """The medio-lateral GRF component is positive towards lateral: -y for a right foot in
    footfe's right-handed frame, +y for a left one (read off the MTH1/MTH5 landmarks)."""
    from footfe.mesh import FootMesh
    from footfe.model.spec import LoadStep, lateral_y

    pts = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1.0]])
    right = FootMesh(pts, np.arange(8)[None], ["fat"], landmarks={"MTH1_centre": [30, 0, 15], "MTH5_centre": [15, -60, 12]})
    left = FootMesh(pts, np.arange(8)[None], ["fat"], landmarks={"MTH1_centre": [30, 0, 15], "MTH5_centre": [15, 60, 12]})
    step = LoadStep("g", grf=(11.0, 13.0, 485.0))
    np.testing.assert_allclose(step.grf_xyz(lateral_y(right)), [13.0, -11.0, 485.0])
    np.testing.assert_allclose(step.grf_xyz(lateral_y(left)), [13.0, 11.0, 485.0])
    lateral_right = right.landmarks["MTH5_centre"] - right.landmarks["MTH1_centre"]
    assert np.dot(step.grf_xyz(lateral_y(right))[:2], lateral_right[:2] * [0, 1]) > 0


def _press_on_sphere(small_sliding):
    """The block's bottom pressed onto a large fixed rigid sphere (SDF grid) below it."""
    cube, mesh, field, solid, bottom = _block()
    R, c = 20.0, np.array([2.0, 2.0, -20.0])
    sdf = SignedDistanceGrid.from_function(lambda p: np.linalg.norm(p - c, axis=1) - R, (-2, -2, -3), (6, 6, 2), 0.1)
    contact = RigidSurfaceContact(field, bottom, cube.npoints, sdf, multiplier=5.0, small_sliding=small_sliding)
    idx = np.arange(mesh.npoints)
    bc = {"top": fem.Boundary(field[0], fz=2.0, skip=(1, 1, 0)), "xy": fem.Boundary(field[0], fz=2.0, skip=(0, 0, 1)),
          "surf": fem.Boundary(field[0], mask=idx == cube.npoints)}
    step = fem.Step([solid, contact], ramp={bc["top"]: [-0.1, -0.2]}, boundaries=bc)
    fem.Job([step]).evaluate(verbose=0)
    return ContactOutput.from_contact(contact, facets=_bottom_facets(cube)), field[0].values.copy()


def test_small_sliding_cast_agrees_with_finite_sliding_when_slip_is_small():
    small, u_small = _press_on_sphere(True)
    finite, u_finite = _press_on_sphere(False)
    # nodes barely slide on a R = 20 mm sphere: the tangent planes are exact to slip^2 / 2R
    assert small.normal_force > 0
    assert small.normal_force == pytest.approx(finite.normal_force, rel=5e-3)  # measured 0.24 %
    assert np.abs(u_small - u_finite).max() < 1e-3
    with pytest.raises(ValueError, match="frictionless"):
        surf = TriangleSurface([[-10, -10, 0], [10, -10, 0], [10, 10, 0]], [[0, 1, 2]])
        cube, mesh, field, solid, bottom = _block()
        RigidSurfaceContact(field, bottom, cube.npoints, surf, friction=0.5, small_sliding=True)


def test_a_rounded_plate_rim_has_a_continuous_gap_whose_derivatives_are_its_normal_and_curvature():
    """The gap of a rounded rim (edge radius 1 mm on a 10 mm disk) is continuous where
    the face meets the rim; its normal and curvature are the gap's gradient and Hessian
    (central differences); a node beside the plate, below the rim, is far; and the sharp
    rim (edge radius 0) is the plane inside the disk, far outside it."""
    cube, mesh, field, solid, bottom = _block()
    plate = RigidDiskContact(field, bottom, cube.npoints, diameter=10.0, edge_radius=1.0)
    sharp = RigidDiskContact(field, bottom, cube.npoints, diameter=10.0)
    gap = lambda p, x: p._surface(np.atleast_2d(x))[0]  # noqa: E731
    # the face meets the rim at rho = 4 mm: the same gap from both sides
    for gn in (0.3, 0.0, -0.05):
        lo, hi = gap(plate, [4.0 - 1e-9, 0.0, gn])[0], gap(plate, [4.0 + 1e-9, 0.0, gn])[0]
        assert lo == pytest.approx(gn, abs=1e-12) and hi == pytest.approx(gn, abs=1e-8)
    # over the rim: the distance to the torus' surface (core circle rho 4, 1 mm below)
    assert gap(plate, [5.5, 0.0, 0.0])[0] == pytest.approx(np.hypot(1.5, 1.0) - 1.0)
    assert gap(plate, [3.0, 3.0, 0.2])[0] == pytest.approx(np.hypot(np.hypot(3, 3) - 4, 1.2) - 1.0)
    assert gap(plate, [5.5, 0.0, -1.5])[0] > 1e5  # beside the plate
    assert gap(sharp, [4.9, 0.0, -0.05])[0] == pytest.approx(-0.05) and gap(sharp, [5.1, 0.0, -0.05])[0] > 1e5
    # normal = grad gap, curvature = Hessian, at points over the rim (sizes in mm)
    h = 1e-6
    for x in ([4.6, 0.3, 0.1], [-3.2, 3.0, -0.2], [0.5, -4.9, 0.4]):
        x = np.array(x)
        g, n, c = (a[0] for a in plate._surface(x[None]))
        grad = [(gap(plate, x + h * e)[0] - gap(plate, x - h * e)[0]) / (2 * h) for e in np.eye(3)]
        hess = np.array([(plate._surface((x + h * e)[None])[1][0] - plate._surface((x - h * e)[None])[1][0]) / (2 * h)
                         for e in np.eye(3)])
        assert np.allclose(n, grad, atol=1e-7) and np.linalg.norm(n) == pytest.approx(1.0)
        assert np.allclose(c, hess, atol=1e-5) and np.allclose(c, c.T, atol=1e-12)
    with pytest.raises(ValueError, match="edge_radius"):
        RigidDiskContact(field, bottom, cube.npoints, diameter=10.0, edge_radius=5.0)


@pytest.mark.parametrize("friction, smoothing", [(0.0, 0.0), (0.0, 0.05), (0.5, 0.05)])
def test_the_rounded_rim_with_trial_curvature_has_the_derivative_of_its_forces_as_tangent(friction, smoothing):
    """Nodes pressed into a rounded rim (a 5 mm disk with a 1 mm edge radius under a 4 mm
    block: most bottom nodes lie over the quarter torus): with ``curvature="trial"`` the
    contact's tangent equals central differences of its forces, with the smoothed penalty
    (whose share of the curvature term footfe adds) and with friction; the lagged term
    (FElupe's "converged", the default) does not, so the comparison can tell."""
    def tangent_error(curvature):
        cube, mesh, field, solid, bottom = _block()
        plate = RigidDiskContact(field, bottom, cube.npoints, diameter=5.0, edge_radius=1.0, friction=friction,
                                 multiplier=5.0, multiplier_tangential=5.0, smoothing=smoothing,
                                 curvature=curvature)
        u = field[0].values
        rng = np.random.default_rng(3)
        u[bottom, 2] = -np.linspace(0.05, 0.4, len(bottom))  # on the face and deep into the rim
        u[bottom, :2] = rng.uniform(-1e-3, 1e-3, (len(bottom), 2))  # a small slip (sticking)
        assert np.sum(plate.gaps() < 0) >= 12 and np.sum(np.abs(plate.normals()[:, 2]) < 0.99) >= 6
        return _tangent_error(plate, u, field[0].indices.dof[bottom].ravel())

    assert tangent_error("trial") < 1e-6
    assert tangent_error("converged") > 1e-3
