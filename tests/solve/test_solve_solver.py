"""Newton solver: consistent tangent, cutback, failure, methods, Item protocol, locking."""

import numpy as np
import pytest
import scipy.sparse as sp

import felupe as fem
from footfe import materials as mats
from footfe.mesh import FootMesh
from footfe.solve import TissueBodies, LinearSolver, SolveFailed, Solver, RampStep, pardiso_available


def _block(n=3, tissue="toe", distortion=0.0, seed=0):
    box = fem.Cube(n=n + 1)
    pts = box.points.copy()
    if distortion:
        inner = np.all((pts > 1e-9) & (pts < 1 - 1e-9), axis=1)
        pts[inner] += distortion / n * np.random.default_rng(seed).uniform(-1, 1, (inner.sum(), 3))
    return FootMesh(pts, box.cells, tissue=np.full(box.ncells, tissue))


def _slip(model, top_axis=2):
    p = model.mesh.points
    b = {f"{a}0": model.boundary(np.flatnonzero(p[:, i] == 0), i) for i, a in enumerate("xyz")}
    top = np.flatnonzero(np.isclose(p[:, top_axis], 1.0))
    b["top"] = model.boundary(top, top_axis)
    return b, top


@pytest.mark.parametrize("name", ["skin", "poron_printed"])
def test_assembled_tangent_matches_finite_differences(name):
    mesh = _block(3, name, distortion=0.3)
    model = TissueBodies(mesh, {name: mats.get(name)})
    rng = np.random.default_rng(1)
    x0 = 0.08 * rng.standard_normal(model.ndof)
    solver = Solver(model.field, model.items)

    def residual(x):
        solver.set_values(x)
        solver.assemble_vector()  # twice: internal mean-dilatation fields consistent
        return solver.assemble_vector()

    residual(x0)
    K = solver.assemble_matrix()
    v = rng.standard_normal(model.ndof)
    h = 1e-6
    fd = (residual(x0 + h * v) - residual(x0 - h * v)) / (2 * h)
    assert np.linalg.norm(K @ v - fd) < 1e-6 * np.linalg.norm(fd)
    assert abs(K - K.T).max() < 1e-12 * abs(K).max()  # symmetric: justifies mtype=-2


def test_methods_agree_and_reuse_factorizations():
    out = {}
    for method in ("newton", "modified", "bfgs"):
        model = TissueBodies(_block(4), {"toe": mats.get("toe")})
        b, top = _slip(model)
        s = Solver(model.field, model.items, b, method=method, reaction_sets={"top": top})
        res = s.solve([RampStep("c", {b["top"]: -0.4}, increments=4)])
        out[method] = (res.steps[0].reactions["top"][2], res.timings["n_factorize"])
    exact = mats.uniaxial(mats.get("toe"), [0.6]).nominal[0, 0]
    for method, (R, nf) in out.items():
        assert abs(R - exact) < 1e-6 * abs(exact), method
    assert out["bfgs"][1] < out["newton"][1] and out["modified"][1] < out["newton"][1]


def test_converged_tangent_for_adjoints():
    """tangent() at the solution: K11 du = -dR at fixed u reproduces the re-solved change
    of the free dofs for a small change of mu (first-order adjoint/direct sensitivity)."""
    import dataclasses

    from footfe.solve.sensitivity import residual_sensitivity

    def solve(mu):
        mat = dataclasses.replace(mats.get("toe"), mu=mu)
        model = TissueBodies(_block(2, distortion=0.2), {"toe": mat})
        p = model.mesh.points
        b = {"bottom": model.boundary(np.flatnonzero(p[:, 2] == 0)), "top": model.boundary(np.flatnonzero(p[:, 2] == 1))}
        top_nodes = np.flatnonzero(p[:, 2] == 1)
        s = Solver(model.field, model.items, b, method="bfgs", rtol_force=1e-12, rtol_energy=None)
        # shear the top: a non-homogeneous state whose displacements depend on mu (K fixed)
        s.solve([RampStep("shear", {b["top"]: np.tile([0.3, 0.0, -0.2], (len(top_nodes), 1)).ravel()}, increments=3)])
        return s, model

    mu = 0.0143
    s, model = solve(mu)
    K, dof1, dof0 = s.tangent()
    dR = residual_sensitivity(s, model, "toe", "mu")
    from scipy.sparse.linalg import spsolve

    du_pred = spsolve(K[dof1][:, dof1].tocsc(), -dR[dof1])
    h = 1e-4 * mu
    sp_, mp_ = solve(mu + h)
    sm_, mm_ = solve(mu - h)
    du_fd = (mp_.field[0].values.ravel()[dof1] - mm_.field[0].values.ravel()[dof1]) / (2 * h)
    assert np.abs(du_fd).max() > 0
    assert np.linalg.norm(du_pred - du_fd) < 1e-5 * np.linalg.norm(du_fd)


def test_cutback_recovers_a_too_large_step():
    model = TissueBodies(_block(2, "skin"), {"skin": mats.get("skin")})
    b, top = _slip(model)
    s = Solver(model.field, model.items, b, method="newton", max_iter=6, reaction_sets={"top": top})
    res = s.solve([RampStep("c", {b["top"]: -0.5}, increments=1)])
    failed = [h for h in res.history if not h["converged"]]
    assert failed, "expected at least one cutback"
    exact = mats.uniaxial(mats.get("skin"), [0.5]).nominal[0, 0]
    assert abs(res.steps[0].reactions["top"][2] - exact) < 1e-6 * abs(exact)


def test_impossible_step_raises_solve_failed():
    model = TissueBodies(_block(2, "toe"), {"toe": mats.get("toe")})
    b, _ = _slip(model)
    s = Solver(model.field, model.items, b, max_cutbacks=3, max_iter=8)
    with pytest.raises(SolveFailed) as info:
        s.solve([RampStep("crush", {b["top"]: -1.2}, increments=1)])  # beyond zero thickness
    err = info.value
    assert err.step == "crush" and 0 <= err.fraction < 1
    # the last max_cutbacks + 1 attempts failed, each with its reason
    assert len(err.history) >= 4 and not any(h["converged"] for h in err.history[-4:])
    assert all(h["reason"] for h in err.history[-4:])
    assert any(h["residuals"] for h in err.history[-4:])  # residual history of failed tries
    # a converged state up to `fraction`: 1.2 * fraction < 1 (the element is not inverted)
    assert 1.2 * err.fraction < 1.0
    assert np.all(np.isfinite(model.field[0].values))  # restored to the last converged state


def test_multi_step_with_felupe_point_load_item():
    """Force-driven tension with FElupe PointLoad items (Item protocol, ramped by update)."""
    n = 3
    model = TissueBodies(_block(n), {"toe": mats.get("toe")})
    p = model.mesh.points
    b = {f"{a}0": model.boundary(np.flatnonzero(p[:, i] == 0), i) for i, a in enumerate("xyz")}
    top = np.flatnonzero(p[:, 2] == 1)
    # consistent nodal forces of a uniform dead load t per unit undeformed area
    w = np.ones(len(top))
    for c in (0, 1):
        edge = np.isclose(p[top, c], 0) | np.isclose(p[top, c], 1)
        w[edge] *= 0.5
    w /= n * n
    load = fem.PointLoad(model.field, top, values=np.zeros((len(top), 3)))
    t1, t2 = 0.01, 0.02
    unit = np.outer(w, [0, 0, 1.0])
    s = Solver(model.field, model.items + [load], b, reaction_sets={"top": top})
    res = s.solve([RampStep("load1", {load: t1 * unit}, increments=2), RampStep("load2", {load: t2 * unit}, increments=2)])
    for step, t in zip(res.steps, (t1, t2)):
        lam = 1 + step.u[top, 2].mean()
        P = mats.uniaxial(mats.get("toe"), [lam]).nominal[0, 0]
        assert abs(P - t) < 1e-7 * t
        assert np.ptp(step.u[top, 2]) < 1e-10


def test_linear_solvers_agree():
    A = sp.random(200, 200, density=0.05, random_state=0)
    A = (A + A.T + 20 * sp.eye(200)).tocsr()
    b = np.arange(200.0)
    ref = np.linalg.solve(A.toarray(), b)
    backends = ["scipy"] + (["pardiso"] if pardiso_available() else [])
    for backend in backends:
        for sym in (True, False):
            ls = LinearSolver(backend, symmetric=sym)
            ls.factorize(A)
            assert np.allclose(ls.solve(b), ref, rtol=1e-10, atol=1e-12), ls.name


def test_orphan_nodes_give_a_clear_error():
    box = fem.Cube(n=3)
    tissue = np.array(["toe"] * (box.ncells - 1) + ["bone"])
    model = TissueBodies(FootMesh(box.points, box.cells, tissue), {"toe": mats.get("toe"), "bone": mats.Rigid()})
    assert "bone" not in model.bodies and model.notes
    b, _ = _slip(model)
    s = Solver(model.field, model.items, b)
    with pytest.raises(ValueError, match="no stiffness"):
        s.solve([RampStep("c", {b["top"]: -0.1})])


def test_missing_material_and_bad_options():
    with pytest.raises(ValueError, match="no material"):
        TissueBodies(_block(1), {"fat": mats.get("fat")})
    model = TissueBodies(_block(1), {"toe": mats.get("toe")})
    with pytest.raises(ValueError, match="method"):
        Solver(model.field, model.items, method="lbfgs")
    with pytest.raises(ValueError, match="not a FElupe item"):
        Solver(model.field, [object()])
    with pytest.raises(ValueError, match="increments"):
        RampStep("s", increments=0)


def test_confined_compression_no_locking():
    """Confined compression (l, 1, 1) of a nearly incompressible Ogden, K/mu = 1e3: the
    mean-dilatation Hex8 matches the closed form (displacement Hex8 would too here; the
    bending test below is the locking-sensitive one)."""
    mat = mats.Ogden(mu=0.1, alpha=5.0, D=2 / 100.0)
    model = TissueBodies(_block(3, "t", distortion=0.2), {"t": mat})
    p = model.mesh.points
    b = {f"{a}{v}": model.boundary(np.flatnonzero(p[:, i] == v), i) for i, a in enumerate("xyz") for v in (0, 1) if (a, v) != ("z", 1)}
    top = np.flatnonzero(p[:, 2] == 1)
    b["top"] = model.boundary(top, 2)
    res = Solver(model.field, model.items, b, reaction_sets={"top": top}).solve([RampStep("c", {b["top"]: -0.1}, increments=3)])
    exact = mats.nominal_stress(mat, [1.0, 1.0, 0.9])[2]
    assert abs(res.steps[0].reactions["top"][2] - exact) < 1e-8 * abs(exact)


def _cantilever_tip(nx, ny, nearly_incompressible=True):
    """Plane-strain cantilever 10 x 1 mm, clamped at x=0, tip shear load 1e-4 N/mm."""
    mat = mats.NeoHooke(mu=1.0, D=2 / 5000.0)  # nu ~ 0.4999
    r = fem.Rectangle(b=(10, 1), n=(nx + 1, ny + 1))
    mesh = FootMesh(r.points, r.cells, tissue=np.full(r.ncells, "t"), cell_type="quad")
    model = TissueBodies(mesh, {"t": mat})
    items = model.items
    if not nearly_incompressible:
        umat = fem.NeoHookeCompressible(mu=1.0, lmbda=5000.0 - 2 / 3)
        items = [fem.SolidBody(umat, model.field)]
    p = mesh.points
    tip = np.flatnonzero(np.isclose(p[:, 0], 10))
    clamp = model.boundary(np.flatnonzero(p[:, 0] == 0))
    load = fem.PointLoad(model.field, tip, values=np.zeros((len(tip), 2)))
    f = np.zeros((len(tip), 2))
    f[:, 1] = 1e-4 / len(tip)
    Solver(model.field, items + [load], {"clamp": clamp}).solve([RampStep("load", {load: f})])
    return model.field[0].values[tip, 1].mean()


def test_cantilever_bending_no_locking():
    ref = _cantilever_tip(80, 8)  # refined mean-dilatation reference
    coarse = _cantilever_tip(20, 4)
    locked = _cantilever_tip(20, 4, nearly_incompressible=False)
    # mean dilatation on 20 x 4: ~4 % low (ordinary Q1 bending error); the
    # displacement-only Q1 with the same K/mu locks: ~2 % of the reference deflection
    assert abs(coarse - ref) < 0.06 * abs(ref)
    assert abs(locked) < 0.05 * abs(ref)
    # Euler-Bernoulli plane strain, E' = 4 mu (nu = 1/2): w = F L^3 / (3 E' I), I = 1/12
    eb = 1e-4 * 10**3 / (3 * 4.0 * (1 / 12))
    assert abs(ref - eb) < 0.05 * eb


def test_residual_sensitivity_against_closed_form():
    """dR/dmu summed on the loaded face = dP1/dmu * area, P_iso linear in mu (closed form)."""
    from footfe.solve.sensitivity import residual_sensitivity

    mat = mats.get("toe")
    model = TissueBodies(_block(2), {"toe": mat})
    b, top = _slip(model)
    s = Solver(model.field, model.items, b, reaction_sets={"top": top})
    s.solve([RampStep("c", {b["top"]: -0.3}, increments=3)])
    dR = residual_sensitivity(s, model, "toe", "mu")
    dRz = dR.reshape(-1, 3)[top, 2].sum()
    st = mats.uniaxial(mat, [0.7]).stretches[0][[1, 2, 0]]  # FE loads z
    import dataclasses

    P2 = mats.nominal_stress(dataclasses.replace(mat, mu=2 * mat.mu[0]), st)[2]
    P1 = mats.nominal_stress(mat, st)[2]
    assert abs(dRz - (P2 - P1) / mat.mu[0]) < 1e-7 * abs(P1 / mat.mu[0])
    # alpha and D by finite differences: finite and restoring the body afterwards
    r0 = s.assemble_vector().copy()
    for param in ("alpha", "D"):
        d = residual_sensitivity(s, model, "toe", param)
        assert np.all(np.isfinite(d)) and np.abs(d).max() > 0
    assert np.allclose(s.assemble_vector(), r0, atol=1e-14)
    with pytest.raises(ValueError, match="no parameter"):
        residual_sensitivity(s, model, "toe", "beta")


def test_singular_matrix_is_reported():
    A = sp.csr_matrix(np.array([[1.0, 1.0], [1.0, 1.0]]))
    with pytest.raises(np.linalg.LinAlgError, match="singular"):
        LinearSolver("scipy").factorize(A)
    if pardiso_available():  # PARDISO perturbs the pivot and says so
        ls = LinearSolver("pardiso")
        ls.factorize(A)
        assert ls.perturbed_pivots > 0


def test_step_boundaries_switch_releases_the_load():
    """Step 2 drops the top boundary: the block springs back stress-free."""
    model = TissueBodies(_block(2), {"toe": mats.get("toe")})
    b, top = _slip(model)
    s = Solver(model.field, model.items, b, reaction_sets={"top": top})
    free_top = {k: v for k, v in b.items() if k != "top"}
    res = s.solve([RampStep("press", {b["top"]: -0.2}, increments=2), RampStep("release", boundaries=free_top)])
    assert res.steps[0].reactions["top"][2] < 0
    assert np.abs(res.steps[1].u).max() < 1e-8


def test_rigid_placeholder_and_incompressible_penalty():
    box = fem.Cube(n=3)  # 8 cells; cell 0 is "bone"
    tissue = np.array(["bone"] + ["toe"] * 7)
    model = TissueBodies(FootMesh(box.points, box.cells, tissue), {"toe": mats.get("toe"), "bone": mats.Rigid()},
                    rigid="stiff")
    assert set(model.bodies) == {"bone", "toe"} and any("placeholder" in n for n in model.notes)
    b, top = _slip(model)
    Solver(model.field, model.items, b).solve([RampStep("c", {b["top"]: -0.2}, increments=2)])
    from footfe.solve.results import evaluate

    F = evaluate(model).cell["F"]
    strain = np.abs(F - np.eye(3)).max(axis=(1, 2))
    assert strain[0] < 0.05 * strain[1:].min()  # the placeholder hardly deforms (1.6 % here)
    # D = 0: nearly incompressible with K = 1e4 mu0, close to the incompressible closed form
    inc = mats.Ogden(mu=0.0143, alpha=7.3, D=0.0)
    model = TissueBodies(_block(1, "t"), {"t": inc})
    assert any("D=0" in n for n in model.notes)
    b, top = _slip(model)
    res = Solver(model.field, model.items, b, reaction_sets={"top": top}).solve([RampStep("c", {b["top"]: -0.3}, increments=3)])
    exact = mats.uniaxial(inc, [0.7]).nominal[0, 0]
    assert abs(res.steps[0].reactions["top"][2] - exact) < 1e-3 * abs(exact)


def test_single_precision_factorization_converges_to_the_same_answer():
    if not pardiso_available():
        pytest.skip("single precision is a PARDISO option")  # SciPy-only machines
    out = {}
    for precision in ("double", "single"):
        model = TissueBodies(_block(3), {"toe": mats.get("toe")})
        b, top = _slip(model)
        s = Solver(model.field, model.items, b, method="bfgs", precision=precision, reaction_sets={"top": top})
        res = s.solve([RampStep("c", {b["top"]: -0.3}, increments=2)])
        out[precision] = res.steps[0].reactions["top"][2]
        assert ("single" in res.linear_solver) == (precision == "single")
    exact = mats.uniaxial(mats.get("toe"), [0.7]).nominal[0, 0]
    assert abs(out["single"] - exact) < 1e-6 * abs(exact) and abs(out["double"] - exact) < 1e-6 * abs(exact)


@pytest.mark.parametrize("precision", ["double", "single"])
def test_pardiso_keeps_one_analysis_per_matrix_size(precision):
    """Alternating between two system sizes (a probe with one dof more prescribed, then
    the full system) re-uses each size's symbolic analysis; the solutions stay exact."""
    if not pardiso_available():
        pytest.skip("PARDISO not available")
    from scipy.sparse.linalg import spsolve

    rng = np.random.default_rng(3)

    def spd(n):
        M = sp.random(n, n, density=0.05, random_state=rng) + sp.eye(n) * n
        return sp.csr_matrix(M + M.T)

    A, B = spd(60), spd(59)
    lin = LinearSolver("pardiso", symmetric=True, precision=precision)
    for _ in range(3):
        for M in (A, B):
            lin.factorize(M)
            b = rng.standard_normal(M.shape[0])
            assert np.allclose(lin.solve(b), spsolve(M.tocsc(), b), rtol=1e-10, atol=1e-12)
    assert lin.n_analysis == 2 and lin.n_factorize == 6
    one = LinearSolver("pardiso", symmetric=True, precision=precision, shapes=1)
    for M in (A, B, A):
        one.factorize(M)
    assert one.n_analysis == 3  # one kept size: every switch is a new analysis
    lin.release()
    with pytest.raises(RuntimeError, match="before factorize"):
        lin.solve(np.ones(60))


@pytest.mark.parametrize("precision", ["double", "single"])
def test_pardiso_without_matching_solves_an_unsymmetric_system(precision):
    """Matching and scaling off (``iparm(11) = iparm(13) = 0``) on an unsymmetric matrix
    with a weak diagonal (a frictional tangent's coupling): the solution still matches
    SuperLU's; the settings are those asked for."""
    if not pardiso_available():
        pytest.skip("PARDISO not available")
    from scipy.sparse.linalg import spsolve

    from footfe.solve import asymmetry

    rng = np.random.default_rng(5)
    n = 80
    A = sp.random(n, n, density=0.08, random_state=rng) + sp.eye(n) * 2.0
    A = sp.csr_matrix(A + 0.5 * sp.random(n, n, density=0.02, random_state=rng).T)
    assert asymmetry(A) > 0.1
    b = rng.standard_normal(n)
    exact = spsolve(A.tocsc(), b)
    for matching in (False, True, None):
        lin = LinearSolver("pardiso", symmetric=False, precision=precision, matching=matching)
        lin.factorize(A)
        x = lin.solve(b)
        assert np.linalg.norm(x - exact) < 1e-10 * np.linalg.norm(exact), (matching, lin.name)
        ip = lin.iparm()
        if matching is None:
            assert ("matching" not in lin.name) and ip.get(12, None) in (None, 1)
        else:
            assert ip[10] == ip[12] == int(matching) and ("no matching" in lin.name) == (not matching)
        lin.release()


def test_a_dropped_pardiso_solver_frees_every_kept_factorization():
    """MKL keeps PARDISO's factors outside Python's heap: a solver that is dropped (a
    probe's Problem going out of scope) must free each kept size's factors, or a search of
    many solves grows without bound (docs/bone_config.md, session 10)."""
    if not pardiso_available():
        pytest.skip("PARDISO not available")
    import gc

    lin = LinearSolver("pardiso", symmetric=True, shapes=2)
    for n in (30, 31):
        lin.factorize(sp.csr_matrix(sp.eye(n) * 2.0 + sp.diags(np.ones(n - 1), 1) * 0.1 + sp.diags(np.ones(n - 1), -1) * 0.1))
    handles = [h for h, _ in lin._slots.values()]
    assert len(handles) == 2
    freed = []
    for h in handles:
        h.free_memory = lambda everything=False, h=h: freed.append((id(h), everything))
    del lin
    gc.collect()
    assert sorted(freed) == sorted((id(h), True) for h in handles)
