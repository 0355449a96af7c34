"""Deformable-deformable node-to-surface contact: force transfer between two blocks,
Coulomb stick/slip, tangent against finite differences."""

import felupe as fem
import numpy as np
import pytest

from footfe.solve.items.contact_output import ContactOutput, tributary_areas
from footfe.solve.items.surface_contact import NodeToSurfaceContact


def _two_blocks(gap=-0.01, mu=0.0, k=5.0):
    """A 4 x 4 x 2 mat (lower) and a 2 x 2 x 1 pad (upper) whose bottom overlaps the
    mat's top by ``-gap`` mm; the mat's bottom is fixed, the pad's top tied to a point."""
    mat = fem.Cube(a=(0, 0, 0), b=(4, 4, 2), n=(5, 5, 3))
    # the pad's nodes are off the diagonals of the mat's split quads (no kinks in FD)
    pad = fem.Cube(a=(1.1, 1.05, 2 + gap), b=(3.1, 3.05, 3 + gap), n=(4, 4, 2))
    pts = np.vstack([mat.points, pad.points, [[2.1, 2.05, 3 + gap]]])
    cells = np.vstack([mat.cells, pad.cells + mat.npoints])
    mesh = fem.Mesh(pts, cells, "hexahedron")
    field = fem.FieldContainer([fem.Field(fem.RegionHexahedron(mesh), dim=3)])
    solid = fem.SolidBody(fem.NeoHooke(mu=0.1, bulk=1.0), field)
    top = mat.cells[:, 4:][np.all(np.isclose(mat.points[mat.cells[:, 4:], 2], 2.0), axis=1)]
    slaves = mat.npoints + np.flatnonzero(np.isclose(pad.points[:, 2], 2 + gap))
    contact = NodeToSurfaceContact(field, slaves, top, friction=mu, multiplier=k)
    tie_pts = mat.npoints + np.flatnonzero(np.isclose(pad.points[:, 2], 3 + gap))
    ref = mesh.npoints - 1
    tie = fem.MultiPointConstraint(field, tie_pts, ref, multiplier=1e3)
    idx = np.arange(mesh.npoints)
    bc = {"bottom": fem.Boundary(field[0], mask=np.isclose(pts[:, 2], 0.0) & (idx < mat.npoints))}
    load = fem.PointLoad(field, [ref])
    pad_bottom = pad.cells[:, :4][np.all(np.isclose(pad.points[pad.cells[:, :4], 2], 2 + gap), axis=1)] + mat.npoints
    return mesh, field, solid, contact, tie, load, bc, ref, pad_bottom


def test_pad_on_mat_transfers_the_load():
    mesh, field, solid, contact, tie, load, bc, ref, facets = _two_blocks()
    N = 0.2
    # frictionless: hold the pad's tie point in x and y (no rigid in-plane motion)
    bc["xy"] = fem.Boundary(field[0], mask=np.arange(mesh.npoints) == ref, skip=(0, 0, 1))
    step = fem.Step([solid, contact, tie, load], ramp={load: [[0, 0, -N * s] for s in (0.5, 1.0)]}, boundaries=bc)
    fem.Job([step]).evaluate(verbose=0)
    f = contact.nodal_forces()
    assert f[:, 2].sum() == pytest.approx(N, rel=1e-6)
    # the fixed mat bottom carries the load (reaction = internal force there)
    r = solid.assemble.vector().toarray()[:, 0].reshape(-1, 3)
    assert r[bc["bottom"].points, 2].sum() == pytest.approx(N, rel=1e-4)
    x = mesh.points + field[0].values
    area = tributary_areas(x, facets)[contact.points]
    out = ContactOutput.from_forces(x[contact.points], f, contact.normals(), area=area)
    # the whole pad bottom (4 mm^2 undeformed) touches; it spreads by Poisson expansion
    assert 4.0 <= out.contact_area <= 5.0
    # the tie holds the pad's rotation, so the CoP may sit slightly off the load line
    assert np.allclose(out.centre_of_pressure[:2], [2.1, 2.05], atol=0.02)
    assert contact.gaps().min() > -N / contact.multiplier  # penetration ~ f / k per node


def test_friction_on_the_mat_sticks_then_slides():
    mu, N = 0.4, 0.2
    mesh, field, solid, contact, tie, load, bc, ref, _ = _two_blocks(mu=mu)
    items = [solid, contact, tie, load]
    press = fem.Step(items, ramp={load: [[0, 0, -N * s] for s in (0.5, 1.0)]}, boundaries=bc)
    push = fem.Step(items, ramp={load: [[0.7 * mu * N * s, 0, -N] for s in (0.5, 1.0)]}, boundaries=bc)
    fem.Job([press, push]).evaluate(verbose=0)
    # below the limit the pad holds: its centre sticks (edge nodes may slip partially,
    # as in Cattaneo-Mindlin partial slip of an elastic contact)
    active = contact.results.active
    assert np.any(~contact.results.slip[active])
    f = contact.nodal_forces()
    assert f[:, 0].sum() == pytest.approx(-0.7 * mu * N, rel=1e-4)
    # drive the pad sideways: it slides, the friction force saturates at mu N
    idx = np.arange(mesh.npoints)
    drive = dict(bc, x=fem.Boundary(field[0], mask=idx == ref, skip=(0, 1, 1), value=field[0].values[ref, 0]))
    x0 = field[0].values[ref, 0]
    slide = fem.Step(items, ramp={drive["x"]: x0 + np.array([0.2, 0.4, 0.6])}, boundaries=drive)
    fem.Job([slide]).evaluate(verbose=0)
    assert np.all(contact.results.slip[contact.results.active])
    f = contact.nodal_forces()
    n = contact.normals()
    fn = np.einsum("ij,ij->i", f, n)
    ft = np.linalg.norm(f - fn[:, None] * n, axis=1)
    on = contact.results.active
    assert np.allclose(ft[on], mu * fn[on], rtol=1e-9)  # every node on the Coulomb cone
    # the resultant opposes the drive; the slip directions of the deformed pad fan out
    # a little, so the x-resultant is close to, not equal to, mu N
    assert -f[:, 0].sum() == pytest.approx(mu * N, rel=0.15)


def test_sparsity_seeded_before_sliding_holds_every_later_tangent():
    mu, N = 0.4, 0.2
    mesh, field, solid, contact, tie, load, bc, ref, _ = _two_blocks(mu=mu)
    pattern = contact.sparsity()  # the solver analyses this once, before any load
    items = [solid, contact, tie, load]
    press = fem.Step(items, ramp={load: [[0, 0, -N * s] for s in (0.5, 1.0)]}, boundaries=bc)
    fem.Job([press]).evaluate(verbose=0)
    idx = np.arange(mesh.npoints)
    x0 = field[0].values[ref, 0]
    drive = dict(bc, x=fem.Boundary(field[0], mask=idx == ref, skip=(0, 1, 1), value=x0))
    seen, start = 0, contact.results.statevars["tri"].copy()
    for dx in (0.2, 0.4, 0.6):  # a slide of 0.6 master edges: slaves change triangles
        drive["x"].value = x0 + dx
        fem.Job([fem.Step(items, boundaries=drive)]).evaluate(verbose=0)
        K = contact.assemble.matrix().tocoo()
        on = K.data != 0
        seen += on.sum()
        assert np.all(pattern[K.row[on], K.col[on]] == 1.0)
    assert seen > 0 and np.any(contact.results.statevars["tri"] != start)  # slaves moved on
    # the slaves' candidate triangles, not cliques of all of them: the pattern stays
    # near the mesh's own (a 7-node contact stencil per slave in 3-D is 441 entries)
    assert pattern.nnz <= 441 * len(contact.points) + 9 * 25 * len(contact.triangles)


@pytest.mark.parametrize("state", ["stick", "slide"])
def test_tangent_matches_finite_differences_for_slave_motion(state):
    mesh, field, solid, contact, tie, load, bc, ref, _ = _two_blocks(mu=0.3)
    u = field[0].values
    s = contact.points
    u[s, 2] -= 0.02  # penetrate
    contact.assemble.vector()
    contact.results.update_statevars()  # anchors at the projections
    u[s, 0] += 0.001 if state == "stick" else 0.05
    contact.assemble.vector()
    assert np.all(contact.results.slip[contact.results.active] == (state == "slide"))
    K = contact.assemble.matrix().toarray()
    dofs = field[0].indices.dof[s].ravel()
    h = 1e-7
    base = u.copy()
    for d in dofs:
        up = base.ravel().copy()
        up[d] += h
        u[:] = up.reshape(u.shape)
        rp = contact.assemble.vector().toarray()[:, 0]
        up[d] -= 2 * h
        u[:] = up.reshape(u.shape)
        rm = contact.assemble.vector().toarray()[:, 0]
        u[:] = base
        assert np.allclose((rp - rm) / (2 * h), K[:, d], atol=1e-5 * np.abs(K).max())


SHIFT = {"stick": (0.0005, 0.00025), "slide": (0.05, 0.02)}
# trial friction force ~ the Coulomb limit: inside the C1 stick-slip transition
BAND_SHIFT = {None: (0.0104, 0.0042), 0.02: (0.0186, 0.0074)}


@pytest.mark.parametrize("mu, slip, state", [(0.0, None, "stick"), (0.3, None, "stick"), (0.3, None, "slide"),
                                            (0.3, 0.02, "stick"), (0.3, 0.02, "slide"), (0.3, None, "band"),
                                            (0.3, 0.02, "band")])
def test_tangent_matches_finite_differences_for_every_node_on_a_tilted_mat(mu, slip, state):
    """All 21 node dofs of each contact (slave, projection triangle, anchor triangle) on a
    mat whose top is tilted and warped, so its normal rotates and the projection
    weights move with the masters (the terms a slave-only check misses)."""
    mesh, field, _, pad, *_ = _two_blocks(mu=mu)
    u = field[0].values
    X = mesh.points
    mat_top = np.flatnonzero(np.isclose(X[:, 2], 2.0) & (np.arange(len(X)) < 75))
    # tilt by ~6 deg about x, with a smooth warp: no triangle is flat or coplanar with another
    u[mat_top, 2] += 0.1 * (X[mat_top, 1] - 2.0) + 0.03 * np.sin(1.3 * X[mat_top, 0])
    u[mat_top, 0] += 0.02 * np.cos(X[mat_top, 1])
    s = pad.points
    u[s, 2] += 0.1 * (X[s, 1] - 2.0) + 0.03 * np.sin(1.3 * X[s, 0]) - 0.03  # penetrate the tilted top
    # made in the penetrated state: each slave's triangle and anchor are chosen there
    contact = NodeToSurfaceContact(field, s, _mat_top_quads(), friction=mu, multiplier=5.0, elastic_slip=slip,
                                   slip_smoothing=0.1 if state == "band" else 0.0)
    contact.assemble.vector()
    contact.results.update_statevars()  # anchors at the projections
    shift = BAND_SHIFT[slip] if state == "band" else SHIFT[state]
    u[s, 0] += shift[0]
    u[s, 1] += shift[1]
    contact.assemble.vector()
    on = contact.results.active
    assert on.sum() == len(s)
    if state == "band":  # partial slip: friction force between 1 - 0.1 and 1 of mu fn
        sl = contact.results.slip & on
        f, n = contact.nodal_forces()[sl], contact.normals()[sl]
        fn = np.einsum("ij,ij->i", f, n)
        ratio = np.linalg.norm(f - fn[:, None] * n, axis=1) / (mu * fn)
        assert sl.sum() >= on.sum() // 2 and np.all((ratio > 0.9) & (ratio <= 1 + 1e-12)), ratio
        assert np.sum(ratio < 0.999) >= sl.sum() // 2, ratio
    else:
        assert np.all(contact.results.slip[on] == (state == "slide")) or mu == 0
    K = contact.assemble.matrix().toarray()
    dofs = np.flatnonzero(np.abs(K).sum(axis=0) > 0)
    h = 1e-7
    base = u.copy()
    fd = np.zeros((K.shape[0], len(dofs)))
    for j, d in enumerate(dofs):
        r = []
        for sign in (1, -1):
            up = base.ravel().copy()
            up[d] += sign * h
            u[:] = up.reshape(u.shape)
            r.append(contact.assemble.vector().toarray()[:, 0])
        fd[:, j] = (r[0] - r[1]) / (2 * h)
    u[:] = base
    assert np.abs(fd).max() > 1.0  # the check sees real stiffness
    assert np.allclose(fd, K[:, dofs], atol=1e-6 * np.abs(K).max())


def _mat_top_quads():
    mat = fem.Cube(a=(0, 0, 0), b=(4, 4, 2), n=(5, 5, 3))
    return mat.cells[:, 4:][np.all(np.isclose(mat.points[mat.cells[:, 4:], 2], 2.0), axis=1)]


def test_bad_input_is_reported():
    mesh, field, *_ = _two_blocks()
    with pytest.raises(ValueError, match="facets"):
        NodeToSurfaceContact(field, [0], np.zeros((2, 5), int))
    with pytest.raises(ValueError, match="slave nodes must not"):
        NodeToSurfaceContact(field, [0], [[0, 1, 2, 3]])


def test_node_under_a_fold_touches_and_node_past_the_border_does_not():
    """A node sunk under a valley of the faceted master surface has its closest point on
    the valley's (inner) edge; it must be resisted like its neighbours, while a node past
    the master's outer border must not touch (its closest point is on the border). On the
    default selection the first is taken for the second and sinks in unresisted (issue
    11/12); ``reselect_before_accepting`` tells them apart."""
    mat = fem.Cube(a=(0, 0, 0), b=(2, 2, 1), n=3)
    pts = mat.points.copy()
    valley = np.isclose(pts[:, 2], 1.0) & np.isclose(pts[:, 0], 1.0)
    pts[valley, 2] = 0.8  # a fold along x = 1 (the faces slope 0.2 mm over 1 mm)
    # slaves: under the valley line (0.05 mm in), beside it on a face (0.15 mm in) and
    # past the border at x = 2 (below the top plane's extension)
    slave_xyz = np.array([[1.0, 1.0, 0.75], [0.5, 1.0, 0.75], [2.3, 1.0, 0.9]])
    pad = fem.Cube(a=(0, 0, 0), b=(0.2, 0.2, 0.2), n=3)  # gives the slaves cells
    blocks = [pad.points + x - [0.1, 0.1, 0.0] for x in slave_xyz]
    points = np.vstack([pts] + blocks)
    cells = np.vstack([mat.cells] + [pad.cells + mat.npoints + i * pad.npoints for i in range(3)])
    mesh = fem.Mesh(points, cells, "hexahedron")
    field = fem.FieldContainer([fem.Field(fem.RegionHexahedron(mesh), dim=3)])
    top = mat.cells[:, 4:][np.all(np.isclose(mat.points[mat.cells[:, 4:], 2], 1.0), axis=1)]
    base = np.flatnonzero(np.all(np.isclose(pad.points, [0.1, 0.1, 0.0]), axis=1))[0]
    slaves = mat.npoints + np.arange(3) * pad.npoints + base
    assert np.allclose(points[slaves], slave_xyz)
    contact = NodeToSurfaceContact(field, slaves, top, multiplier=1.0, search=2.0, reselect_before_accepting=True)
    contact.assemble.vector()
    f = contact.nodal_forces()
    assert list(contact.results.active) == [True, True, False]
    # penalty force k * penetration along the normal of the slave's triangle
    assert np.linalg.norm(f[0]) == pytest.approx(0.05 / np.sqrt(1.04), rel=1e-9)
    assert np.linalg.norm(f[1]) == pytest.approx(0.15 / np.sqrt(1.04), rel=1e-9)
