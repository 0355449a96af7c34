"""Solver robustness: line search, extrapolated predictor, PARDISO pattern reuse."""

from types import SimpleNamespace

import felupe as fem
import numpy as np
import pytest
import scipy.sparse as sp

from footfe import materials as mats
from footfe.mesh import FootMesh
from footfe.solve import (TissueBodies, LinearSolver, PrincipalStretchMaterial, SolveFailed, Solver, RampStep,
                          pardiso_available)
from footfe.solve.linear import _embed


class ArctanSpring:
    """A FElupe-protocol item on one dof: r = arctan(u - root) (N). Newton from
    |u - root| > 1.39 overshoots further every iteration (the textbook divergence)."""

    def __init__(self, field, dof, root):
        self.field, self.dof, self.root = field, dof, root
        n = int(np.sum(field.fieldsizes))
        self.results = SimpleNamespace()

        def value():
            return field[0].values.ravel()[dof] - root

        def vector(field=None):
            return sp.csr_matrix(([np.arctan(value())], ([dof], [0])), shape=(n, 1))

        def matrix(field=None):
            return sp.csr_matrix(([1.0 / (1.0 + value() ** 2)], ([dof], [dof])), shape=(n, n))

        self.assemble = SimpleNamespace(vector=vector, matrix=matrix)


def _arctan_problem(root=3.0):
    mesh = fem.Cube(n=2)
    field = fem.FieldContainer([fem.Field(fem.RegionHexahedron(mesh), dim=3)])
    free = 3 * 7  # x of the last node
    mask = np.ones(mesh.npoints, dtype=bool)
    bcs = {"rest": fem.Boundary(field[0], mask=mask, skip=(1, 0, 0)),
           "others": fem.Boundary(field[0], mask=np.arange(mesh.npoints) != 7, skip=(0, 1, 1))}
    return field, [ArctanSpring(field, free, root=root)], bcs, free


def test_line_search_rescues_a_diverging_newton_iteration():
    field, items, bcs, free = _arctan_problem()
    with pytest.raises(SolveFailed) as err:
        Solver(field, items, bcs, line_search=0, max_cutbacks=0, max_iter=4).solve([RampStep("s")])
    r = err.value.history[-1]["residuals"]
    assert r == sorted(r)  # plain Newton: |r| grows every iteration
    field, items, bcs, free = _arctan_problem()
    s = Solver(field, items, bcs, line_search=3, max_cutbacks=0, max_iter=40)
    s.solve([RampStep("s")])
    assert field[0].values.ravel()[free] == pytest.approx(3.0, abs=1e-8)
    assert s.timings["line_searches"] >= 1


def test_a_stalled_increment_is_cut_back_before_max_iter():
    """Plain Newton on the arctan spring from far off: |r| grows every iteration, so after
    ``stall_iterations`` iterations without a lower residual the increment stops."""
    field, items, bcs, free = _arctan_problem()
    with pytest.raises(SolveFailed) as err:
        Solver(field, items, bcs, line_search=0, max_cutbacks=0, max_iter=40, stall_iterations=4).solve([RampStep("s")])
    last = err.value.history[-1]
    assert "stalled" in last["reason"] and len(last["residuals"]) == 5


@pytest.mark.parametrize("bad", [{"extrapolate": "yes"}, {"stall_iterations": 0}])
def test_new_step_options_are_checked(bad):
    field, items, bcs, _ = _arctan_problem()
    with pytest.raises(ValueError, match=next(iter(bad))):
        Solver(field, items, bcs, **bad)


def _squeezed_soft_block(increments=1):
    """A 2x2x2-cell block of a soft stiffening tissue (Ogden mu 0.01 MPa, alpha 6; units
    mm, N), bottom clamped, top face prescribed in z, a lateral point load on a side node.
    One increment of "top -0.1 mm, load 0.03 N" moves prescribed dofs and its first full
    Newton step inverts an element: the linearization at the unloaded state sends the
    loaded node far, where the stiffening material holds it at 1.24 mm."""
    mesh = fem.Cube(n=3)
    field = fem.FieldContainer([fem.Field(fem.RegionHexahedron(mesh), dim=3)])
    body = fem.SolidBodyNearlyIncompressible(PrincipalStretchMaterial.ogden(0.01, 6.0), field, bulk=0.3)
    p = mesh.points
    side = np.flatnonzero((p[:, 0] == 1) & (p[:, 1] == 0.5) & (p[:, 2] == 0.5))
    load = fem.PointLoad(field, side)
    bcs = {"bottom": fem.Boundary(field[0], mask=p[:, 2] == 0),
           "top": fem.Boundary(field[0], mask=p[:, 2] == 1, skip=(1, 1, 0))}
    return field, [body, load], bcs, RampStep("squeeze", {load: [0.03, 0.0, 0.0], bcs["top"]: -0.1}, increments)


def test_an_inadmissible_first_step_of_a_prescribed_move_is_cut_back_to_the_same_state():
    """The first full step of an increment that moves prescribed dofs inverts an element:
    it is cut back (not searched: a search there took the 40k barefoot gait instant from
    58 to 100 Newton iterations, docs/solve.md), and the cut-back path ends in the same
    equilibrium as a finely incremented one."""
    field, items, bcs, step = _squeezed_soft_block()
    with pytest.raises(SolveFailed) as err:  # the full first step inverts an element
        Solver(field, items, bcs, max_cutbacks=0).solve([step])
    assert "inverted element" in err.value.history[-1]["reason"]
    assert err.value.history[-1]["residuals"] == []  # in the first iteration
    field, items, bcs, step = _squeezed_soft_block()
    res = Solver(field, items, bcs).solve([step])
    assert len(res.steps[0].increments) > 1
    u = field[0].values.copy()
    field, items, bcs, step = _squeezed_soft_block(increments=64)
    fine = Solver(field, items, bcs, max_cutbacks=0)
    fine.solve([step])
    assert np.abs(u).max() > 1.0
    assert np.allclose(u, field[0].values, rtol=0, atol=1e-8)


def _tension(extrapolate):
    box = fem.Cube(n=4)
    model = TissueBodies(FootMesh(box.points, box.cells, tissue=np.full(box.ncells, "toe")), {"toe": mats.get("toe")})
    p = model.mesh.points
    b = {f"{a}0": model.boundary(np.flatnonzero(p[:, i] == 0), i) for i, a in enumerate("xyz")}
    top = np.flatnonzero(p[:, 2] == 1)
    load = fem.PointLoad(model.field, top, values=np.zeros((len(top), 3)))
    force = np.zeros((len(top), 3))
    force[:, 2] = 0.02 / len(top)
    s = Solver(model.field, model.items + [load], b, extrapolate=extrapolate)
    res = s.solve([RampStep("pull", {load: force}, increments=5)])
    return res, s


def test_extrapolated_predictor_saves_iterations_and_changes_nothing():
    plain, _ = _tension(False)
    pred, s = _tension(True)
    assert s.timings["extrapolated"] == 4  # every increment after the first
    assert pred.steps[0].iterations < plain.steps[0].iterations
    assert np.allclose(pred.steps[0].u, plain.steps[0].u, rtol=0, atol=1e-9)


def test_a_descent_predictor_is_kept_where_it_lowers_the_residual():
    """``extrapolate="descent"`` decides each increment after the first: on the tension
    ramp it keeps the guess in two of the four increments (in the other two the guess,
    though closer, has the larger residual norm), every later increment being no worse than
    without a predictor, to the same state."""
    plain, _ = _tension(False)
    pred, s = _tension("descent")
    assert s.timings["extrapolated"] + s.timings["extrapolation_rejected"] == 4
    assert s.timings["extrapolated"] >= 1 and s.timings["extrapolation_rejected"] >= 1
    assert pred.steps[0].iterations <= plain.steps[0].iterations
    assert np.allclose(pred.steps[0].u, plain.steps[0].u, rtol=0, atol=1e-9)


def test_embed_keeps_values_and_builds_the_union():
    rng = np.random.default_rng(0)
    A = sp.random(40, 40, density=0.1, random_state=1, format="csr")
    P = sp.random(40, 40, density=0.2, random_state=2, format="csr")
    for M in (A, P):
        M.sum_duplicates()
        M.sort_indices()
    B, same = _embed(A, P)
    assert not same
    assert np.allclose(B.toarray(), A.toarray())
    pattern = (abs(A) + abs(P)) != 0
    assert B.nnz == pattern.nnz
    # a matrix inside the pattern keeps exactly that pattern
    C = P.copy()
    C.data = rng.standard_normal(C.nnz)
    C2, same = _embed(C, B)
    assert same and np.array_equal(C2.indices, B.indices) and np.allclose(C2.toarray(), C.toarray())


def test_embed_cache_gives_the_uncached_result():
    """The cached positions are used only for a pattern seen last, in the same analysed
    pattern: a new pattern inside it, one outside it and a changed analysed pattern all
    give what the uncached search gives."""
    rng = np.random.default_rng(3)
    P = sp.random(50, 50, density=0.3, random_state=4, format="csr")
    P.sum_duplicates()
    P.sort_indices()
    inside = [P.multiply(sp.random(50, 50, density=0.6, random_state=s, format="csr") != 0).tocsr() for s in (5, 6)]
    outside = sp.random(50, 50, density=0.1, random_state=7, format="csr")
    cache = {}
    for A in [inside[0], inside[0], inside[1], inside[0], outside, inside[1]]:
        A = A.copy()
        A.sum_duplicates()
        A.sort_indices()
        A.data = rng.standard_normal(A.nnz)
        want, same0 = _embed(A, P)
        got, same = _embed(A, P, cache)
        assert same == same0
        assert np.array_equal(got.indptr, want.indptr) and np.array_equal(got.indices, want.indices)
        assert np.array_equal(got.data, want.data)
    P2 = (abs(P) + abs(outside)).tocsr()  # a new analysed pattern: no stale positions
    A = inside[1].copy()
    A.data = rng.standard_normal(A.nnz)
    got, same = _embed(A, P2, cache)
    want, _ = _embed(A, P2)
    assert same and np.array_equal(got.indices, want.indices) and np.array_equal(got.data, want.data)


@pytest.mark.skipif(not pardiso_available(), reason="PARDISO not available")
@pytest.mark.parametrize("symmetric", [True, False])
def test_seeded_pattern_is_analysed_once(symmetric):
    n = 60
    base = sp.diags([np.full(n - 1, -1.0), np.full(n, 4.0), np.full(n - 1, -1.0)], [-1, 0, 1], format="csr")
    couple = sp.csr_matrix((np.full(n - 1, 0.5), (np.zeros(n - 1, int), np.arange(1, n))), shape=(n, n))
    seed = abs(base) + abs(couple) + abs(couple.T)
    ls = LinearSolver("pardiso", symmetric=symmetric)
    ls.seed = seed
    b = np.arange(n, dtype=float)
    for k in (0, 10, 30, n - 1):  # coupling of dof 0 to a growing set (contact growing)
        c = couple.copy().tolil()
        c[0, k + 1:] = 0
        c = c.tocsr()
        A = (base + c + c.T).tocsr()
        ls.factorize(A)
        assert np.allclose(ls.solve(b), np.linalg.solve(A.toarray(), b), rtol=1e-10, atol=1e-12)
    assert ls.n_analysis == 1 and ls.n_factorize == 4


def test_adaptive_increments_grow_after_easy_ones_and_reach_the_same_state():
    out = {}
    for grow in (False, True):
        box = fem.Cube(n=3)
        model = TissueBodies(FootMesh(box.points, box.cells, tissue=np.full(box.ncells, "toe")), {"toe": mats.get("toe")})
        p = model.mesh.points
        b = {f"{a}0": model.boundary(np.flatnonzero(p[:, i] == 0), i) for i, a in enumerate("xyz")}
        b["top"] = model.boundary(np.flatnonzero(p[:, 2] == 1), 2)
        res = Solver(model.field, model.items, b).solve([RampStep("c", {b["top"]: -0.3}, increments=8, grow=grow)])
        out[grow] = res.steps[0]
    assert len(out[False].increments) == 8
    # 1/8, then doubled after every easy increment: 1/8 + 1/4 + 1/2 + the rest (1/8)
    assert [round(i["t"], 6) for i in out[True].increments] == [0.125, 0.375, 0.875, 1.0]
    assert np.allclose(out[True].u, out[False].u, rtol=0, atol=1e-9)


def test_matrix_sum_equals_pairwise_sum_bit_for_bit():
    """MatrixSum (the Assembler's tangent sum) against scipy's pairwise sum: same values
    bit for bit over calls with repeated, changed and differently many patterns."""
    from footfe.solve.assembly import MatrixSum

    rng = np.random.default_rng(8)
    mats = [sp.random(60, 60, density=d, random_state=s, format="csr") for s, d in ((1, 0.1), (2, 0.05), (3, 0.2))]
    s = MatrixSum()
    for case in range(6):
        ms = [M.copy() for M in (mats if case != 3 else mats[:2])]
        if case == 4:  # a pattern change (a contact node enters)
            ms[1] = (ms[1] + sp.csr_matrix(([1.0], ([5], [7])), shape=(60, 60))).tocsr()
        for M in ms:
            M.data = rng.standard_normal(M.nnz)
        want = ms[0]
        for M in ms[1:]:
            want = want + M
        got = s.add(ms)
        assert np.array_equal(got.toarray(), want.toarray())


class LinearSpring:
    """A FElupe-protocol item on one dof: r = k (u - target) (N), ``target`` ramped
    through ``update`` (a prescribed rest length moving the dof, mm)."""

    def __init__(self, field, dof, k=10.0):
        self.field, self.dof, self.k, self.target = field, dof, k, 0.0
        n = int(np.sum(field.fieldsizes))
        self.results = SimpleNamespace()

        def vector(field=None):
            u = self.field[0].values.ravel()[dof]
            return sp.csr_matrix(([self.k * (u - self.target)], ([dof], [0])), shape=(n, 1))

        def matrix(field=None):
            return sp.csr_matrix(([self.k], ([dof], [dof])), shape=(n, n))

        self.assemble = SimpleNamespace(vector=vector, matrix=matrix)

    def update(self, value):
        self.target = float(value)


@pytest.mark.parametrize("first_only", [False, True])
def test_the_step_cap_can_be_limited_to_the_first_increment(first_only):
    """A linear spring moved 2 mm in 2 increments with a 0.25 mm Newton step cap: a capped
    step has the right direction, so an increment takes exactly 1 mm / 0.25 mm = 4
    iterations under the cap and 1 without it; ``cap_first_increment_only`` leaves the cap
    on the first increment (4 + 1 = 5 iterations, not 8), and both end at the spring's
    target."""
    field, _, bcs, free = _arctan_problem()
    spring = LinearSpring(field, free)
    s = Solver(field, [spring], bcs, max_step=0.25, extrapolate=False, cap_first_increment_only=first_only)
    res = s.solve([RampStep("move", {spring: 2.0}, increments=2)])
    assert [e["iterations"] for e in res.history if e.get("converged")] == ([4, 1] if first_only else [4, 4])
    assert field[0].values.ravel()[free] == pytest.approx(2.0, abs=1e-12)
