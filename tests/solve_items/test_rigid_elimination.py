"""Rigid bones by elimination (RigidElimination): the reduced tangent against central
differences of the reduced residual, a closed-form pendulum, and the gait instant of the
small foot against the penalty chain (mm, N, rad, N mm)."""

import dataclasses
import sys
from pathlib import Path

import felupe as fem
import numpy as np
import pytest

from footfe.model.joints import RevoluteJoint
from footfe.solve import RampStep, Solver
from footfe.solve.assembly import Assembler
from footfe.solve.items import RigidChain
from footfe.solve.reduction import RigidElimination

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "studies"))
from small_foot import MATERIALS, small_foot  # noqa: E402


def _block_chain(moment=False):
    """A 5 x 2 x 2 mm neo-Hookean block whose nodes at x = 1 are a metatarsal (TMT hinge)
    and at x = 3 a phalanx (MTP hinge carried by it), plus the reference and joint points."""
    box = fem.Cube(a=(0, 0, 0), b=(5, 2, 2), n=(6, 3, 3))
    X = box.points
    pts = np.vstack([X, [[0, 1, 1], [1, 1, 1], [3, 1, 1]]])
    mesh = fem.Mesh(pts, box.cells, "hexahedron")
    ref, jp = len(X), [len(X) + 1, len(X) + 2]
    mesh.points_without_cells = np.array([ref, *jp])
    field = fem.FieldContainer([fem.Field(fem.RegionHexahedron(mesh), dim=3)])
    solid = fem.SolidBody(fem.NeoHooke(mu=1.0, bulk=5.0), field)
    joints = [RevoluteJoint("TMT", "MT", pivot=(1, 1, 1), axis=(0.1, 1, 0.2)),
              RevoluteJoint("MTP", "PH", pivot=(3, 1, 1), axis=(0, 1, -0.3), parent="MT")]
    bodies = {"MT": np.flatnonzero(np.isclose(X[:, 0], 1)), "PH": np.flatnonzero(np.isclose(X[:, 0], 3))}
    chain = RigidChain(field, bodies, joints, ref, jp, multiplier=None)
    return field, solid, chain, ref, jp


def _deformed(seed, t, q):
    """The block chain at random tissue displacements, reference translation ``t`` (mm) and
    joint angles ``q`` (rad), bones placed: ``(chain, elimination, assembler, state)``."""
    field, solid, chain, ref, jp = _block_chain()
    elim = RigidElimination(chain)
    asm = Assembler(field, [solid, chain], reduction=elim)
    x0 = 0.05 * np.random.default_rng(seed).normal(size=asm.ndof)
    x0[3 * ref : 3 * ref + 3] = t
    x0[3 * jp[0]], x0[3 * jp[1]] = q
    asm.set_values(x0)
    return chain, elim, asm, asm.values()


def test_reduced_tangent_matches_central_differences_of_the_reduced_residual():
    chain, elim, asm, x0 = _deformed(1, [0.1, -0.2, 0.15], [0.3, -0.4])
    asm.assemble_vector()
    K = asm.assemble_matrix().toarray()
    K_no_geometric = elim.reduce_matrix(_full_tangent(asm), np.zeros(asm.ndof))
    free = np.setdiff1d(np.arange(asm.ndof), elim.slaves())
    assert len(free) == asm.ndof - 3 * sum(len(n) for n in chain.bodies.values()) - 4
    h = 1e-6
    fd = np.zeros((asm.ndof, len(free)))
    for c, i in enumerate(free):
        for s in (1, -1):
            x = x0.copy()
            x[i] += s * h
            asm.set_values(x)
            fd[:, c] += s * asm.assemble_vector() / (2 * h)
    asm.set_values(x0)
    scale = np.abs(K[np.ix_(free, free)]).max()
    err = np.abs(K[np.ix_(free, free)] - fd[free]).max() / scale
    assert err < 1e-6
    # the geometric term of the finite rotations is needed for that: without it the
    # joint-angle columns are off by far more than the tolerance
    err_no_g = np.abs(K_no_geometric.toarray()[np.ix_(free, free)] - fd[free]).max() / scale
    assert err_no_g > 1e3 * err
    # slave rows of the reduced system are empty, and the nodes are exactly rigid
    assert np.all(K[elim.slaves()] == 0)
    _, _, _, _, per_body = chain.kinematics()
    assert max(float(np.abs(gap).max()) for _, gap, _, _ in per_body.values()) < 1e-14


def _full_tangent(asm):
    """The unreduced tangent at the assembler's current state."""
    r = asm.reduction
    asm.reduction = None
    try:
        asm.assemble_vector()
        return asm.assemble_matrix()
    finally:
        asm.reduction = r
        asm.assemble_vector()


def test_expand_is_the_derivative_of_place():
    """``expand`` (``T du``) is the directional derivative of the rigid placement."""
    chain, elim, asm, x0 = _deformed(2, [0.0, 0.0, 0.0], [0.5, 0.2])
    d = np.random.default_rng(3).normal(size=asm.ndof)
    h = 1e-6
    asm.set_values(x0 + h * d)
    xp = asm.values()
    asm.set_values(x0 - h * d)
    xm = asm.values()
    asm.set_values(x0)
    assert np.allclose(asm.expand(d), (xp - xm) / (2 * h), rtol=0, atol=1e-7 * np.abs(d).max())


def _pendulum(L):
    """A bar of length ``L`` (mm, its nodes 8, 9) on a z-hinge at the origin (joint point 11,
    reference point 10) beside a free unit cube (nodes 0-7): ``(mesh, field, solid, chain)``."""
    cube = fem.Cube(n=2)
    pts = np.vstack([cube.points + 50.0, [[0, -L, 0], [0, -L, 1], [0, 0, 0], [0, 0, 0]]])
    mesh = fem.Mesh(pts, cube.cells, "hexahedron")
    field = fem.FieldContainer([fem.Field(fem.RegionHexahedron(mesh), dim=3)])
    solid = fem.SolidBody(fem.NeoHooke(mu=1, bulk=10), field)
    chain = RigidChain(field, {"bar": [8, 9]}, [RevoluteJoint("j", "bar", (0, 0, 0), (0, 0, 1))], 10, [11], None)
    return mesh, field, solid, chain


def test_a_step_is_measured_in_mm_on_the_nodes_its_angles_move():
    """The Newton step cap's measure (the largest displacement component): a joint angle
    step of dq rad moves the bar's nodes by L dq mm (first order), and that, not dq, is the
    step's size; the reference translation adds to it, a tissue dof counts as is."""
    L, dq = 10.0, 0.02
    mesh, field, solid, chain = _pendulum(L)
    asm = Assembler(field, [solid, chain], reduction=RigidElimination(chain))
    asm.dof0, asm.dof1 = asm.partition({"cube": fem.Boundary(field[0], mask=np.arange(mesh.npoints) < 0)})
    du = np.zeros(asm.ndof)
    du[3 * 11] = dq
    assert asm.largest_move(du[asm.dof1]) == pytest.approx(L * dq, rel=1e-12)
    du[3 * 10 + 2] = 1.5 * L * dq  # the reference point moves the bar too: (-L dq, 0, 1.5 L dq)
    assert asm.largest_move(du[asm.dof1]) == pytest.approx(1.5 * L * dq, rel=1e-12)
    du[5] = 3.0  # a tissue node
    assert asm.largest_move(du[asm.dof1]) == 3.0
    plain = Assembler(field, [solid])
    plain.dof1 = np.arange(plain.ndof)
    assert plain.largest_move(du) == 3.0


def test_moment_controlled_pendulum_is_exact():
    """A 10 mm bar with 2 N at its tip on a z-hinge: equilibrium M = f L sin(theta); with the
    bar eliminated the tip lies exactly on its circle (the penalty chain's tip sags by f/k)."""
    f, L, theta = 2.0, 10.0, np.radians(25.0)
    mesh, field, solid, chain = _pendulum(L)
    load, moment = fem.PointLoad(field, [8], values=[0, -f, 0]), fem.PointLoad(field, [11])
    idx = np.arange(mesh.npoints)
    bc = {"cube": fem.Boundary(field[0], mask=idx < 8), "t": fem.Boundary(field[0], mask=idx == 10)}
    solver = Solver(field, [solid, chain, load, moment], bc, linear_solver="scipy", reduction=RigidElimination(chain))
    solver.solve([RampStep("turn", {moment: [f * L * np.sin(theta), 0, 0]}, increments=3)])
    assert abs(field[0].values[11, 0] - theta) < 1e-12
    tip = mesh.points[8] + field[0].values[8]
    assert np.allclose(tip, [L * np.sin(theta), -L * np.cos(theta), 0.0], rtol=0, atol=1e-12)
    assert chain.results.joint_moment["j"] == pytest.approx(f * L * np.sin(theta), rel=1e-10)
    # held at that angle instead (no moment load), the reduced residual at the angle --
    # the reaction of a prescribed angle -- is the same moment
    held = Assembler(field, [solid, chain, load], reduction=RigidElimination(chain))
    assert held.assemble_vector()[3 * 11] == pytest.approx(f * L * np.sin(theta), rel=1e-10)


def test_penalty_chain_cannot_be_eliminated():
    field, solid, chain, ref, jp = _block_chain()
    chain.multiplier = 1e3
    with pytest.raises(ValueError, match="multiplier=None"):
        RigidElimination(chain)


def test_boundary_on_an_eliminated_bone_is_refused():
    field, solid, chain, ref, jp = _block_chain()
    asm = Assembler(field, [solid, chain], reduction=RigidElimination(chain))
    mt = chain.bodies["MT"]
    with pytest.raises(ValueError, match="eliminated rigid body"):
        asm.partition({"b": fem.Boundary(field[0], mask=np.isin(np.arange(field.region.mesh.npoints), mt))})


@pytest.fixture(scope="module")
def both():
    from footfe.analysis import FieldCollector, Job, compile
    from footfe.model import Floor
    from footfe.studies.scenarios import gait_instant_model

    foot = small_foot()
    angles = {"TMT2": np.radians(-2.0), "MTP2": np.radians(3.0)}
    # the force ramp (not the floor's travel probes): under the floor's friction the state
    # depends on the load path, and the probes' path (their carried shares) follows each
    # method's round-off (7.9e-4 mm apart here, within the path spread in docs/solve.md);
    # on one path the two methods must agree to the penalty's own error
    base = gait_instant_model(foot, (1.0, 2.0, 20.0), joint_angles=angles, materials=MATERIALS, increments=3,
                              floor=Floor(approach="force"))
    out = {}
    for mode in ("penalty", "eliminate"):
        problem = compile(dataclasses.replace(base, rigid_bones=mode))
        rec = Job(problem, [FieldCollector()]).run().steps[0]
        out[mode] = (problem, rec.summary, rec.u)
    return out


def test_eliminated_gait_instant_is_rigid_and_equals_the_penalty_solution(both):
    (pp, sp_, up), (pe, se, ue) = both["penalty"], both["eliminate"]
    assert pe.penalties.bones is None and pp.penalties.bones > 0
    assert max(se["bone_rigidity_rel"].values()) < 1e-12
    assert se["rigid_violation_mm"] < 1e-12
    # the penalty's own error: its violation (~1e-7 mm here)
    viol = sp_["rigid_violation_mm"]
    assert viol > 1e-9
    n = pe.n_foot_points
    assert np.abs(ue[:n] - up[:n]).max() < 100 * viol
    for j, m in se["joint_moment_Nmm"].items():
        assert m == pytest.approx(sp_["joint_moment_Nmm"][j], rel=1e-6)
    assert se["contacts"]["floor"]["peak_pressure_MPa"] == pytest.approx(sp_["contacts"]["floor"]["peak_pressure_MPa"],
                                                                         rel=1e-6)
    assert se["grf_balance_rel"] < 1e-9 and se["moment_balance_rel"] < 1e-9


def test_bone_nodes_leave_the_system(both):
    pe = both["eliminate"][0]
    n_bone = sum(len(v) for k, v in pe.chain.bodies.items())
    assert len(pe.reduction.slaves()) == 3 * n_bone + 2 * len(pe.chain.joints)


def test_sensitivity_through_the_elimination_matches_finite_differences():
    """du/dp of the Sensitivity plugin (exact dR/dp, reduced and expanded through T) against
    central differences of complete solves, at a bone node and a free joint angle."""
    from footfe.analysis import Job, Sensitivity, compile
    from footfe.studies.scenarios import gait_instant_model

    tol = dict(rtol_force=1e-12, atol_force=1e-13)
    model = gait_instant_model(small_foot(), (0.0, 0.0, 20.0), joint_angles={"TMT2": np.radians(-2.0)},
                               joint_moments={"MTP2": -30.0}, materials=MATERIALS, increments=3)
    base = compile(dataclasses.replace(model, rigid_bones="eliminate"))
    res = Job(base, [Sensitivity(["fat.mu"])], options=tol).run()
    du = res.steps[-1].sensitivity["fat.mu"]
    node = base.bone_nodes["PH2"][0]
    q = base.points["joint:MTP2"]

    def observe(u):
        return np.array([u[base.refpoint, 2], u[node, 0], u[node, 2], u[q, 0]])

    forward = observe(du)
    mat = MATERIALS["fat"]
    h = 1e-3 * mat.mu
    obs = [observe(Job(base.with_materials({"fat": dataclasses.replace(mat, mu=v)}), options=tol).run().steps[-1].u)
           for v in (mat.mu + h, mat.mu - h)]
    central = (obs[0] - obs[1]) / (2 * h)
    assert np.all(np.abs(forward) > 0)
    assert np.allclose(central, forward, rtol=1e-5, atol=0), (central, forward)


def test_checkpoint_resume_of_eliminated_bones_matches_an_uninterrupted_run(tmp_path):
    """Stopped after its first load step and resumed from the checkpoint, a gait instant with
    eliminated bones ends where an uninterrupted run does, its bones still rigid."""
    from footfe.analysis import Plugin, run
    from footfe.analysis.summary import bone_rigidity
    from footfe.studies.scenarios import gait_instant_model

    class Stop(Plugin):
        def step(self, job, index, record):
            if index == 0:
                raise RuntimeError("stopped")

    model = gait_instant_model(small_foot(), (0.0, 0.0, 20.0), joint_angles={"TMT2": np.radians(-2.0)},
                               joint_moments={"MTP2": -30.0}, materials=MATERIALS, increments=2)
    full = model.steps[0]
    model = dataclasses.replace(model, rigid_bones="eliminate",
                                steps=[dataclasses.replace(full, name="half", grf=(0.0, 0.0, 10.0),
                                                           joint_moments={"MTP2": -15.0}), full])
    with pytest.raises(RuntimeError, match="stopped"):
        run(model, checkpoint=tmp_path, plugins=[Stop()])
    resumed = run(model, checkpoint=tmp_path)
    plain = run(model)
    assert resumed.resumed_from == 1
    u_r, u_p = resumed.steps[-1].u, plain.steps[-1].u
    assert np.abs(u_r - u_p).max() < 1e-8 * np.abs(u_p).max()
    pts = model.mesh.points
    ph = np.unique(model.mesh.cells[model.mesh.bone == "PH2"])
    assert bone_rigidity(pts, u_r[: len(pts)], ph) < 1e-12


def test_frictionless_floor_holds_the_midfoot_sideways_and_the_hold_carries_nothing():
    """On a frictionless floor with a vertical GRF nothing resists the foot's sideways
    translation: compile holds it (the reduced system is singular otherwise, and Newton let
    the foot drift 12 mm on the 6 mm phantom). The hold must change nothing physical: its
    reaction (the residual at the held dofs, read on the penalty chain, where the reference
    point's residual is the full one) is zero, because the floor pushes vertically."""
    from footfe.analysis import Job, compile
    from footfe.model.spec import Floor
    from footfe.studies.scenarios import gait_instant_model

    angles = {"TMT2": np.radians(-2.0), "MTP2": np.radians(3.0)}
    model = gait_instant_model(small_foot(), (0.0, 0.0, 20.0), joint_angles=angles, materials=MATERIALS,
                               floor=Floor(friction=0.0), increments=3)
    for mode in ("eliminate", "penalty"):
        problem = compile(dataclasses.replace(model, rigid_bones=mode))
        assert "midfoot:horizontal" in problem.boundaries
        assert any("horizontal translation held" in n for n in problem.notes)
        job = Job(problem)
        rec = job.run().steps[0]
        if mode == "eliminate":
            assert rec.summary["grf_balance_rel"] < 1e-8  # the penalty chain's is ~1e-5, with or without the hold
        else:
            ref = problem.points["midfoot"]
            assert np.abs(job.solver.r[3 * ref:3 * ref + 2]).max() < 1e-8 * 20.0
    # with friction or a horizontal GRF something resists it: no hold
    for other in (dataclasses.replace(model, contacts=[Floor(friction=0.5)]),
                  gait_instant_model(small_foot(), (1.0, 2.0, 20.0), materials=MATERIALS, floor=Floor(friction=0.0))):
        assert "midfoot:horizontal" not in compile(other).boundaries
