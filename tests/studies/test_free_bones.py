"""Scenario A with the bones free on the joint chain (``bones="free"``) on the small foot
block: the bones turn until plate, dorsal cast and tissue balance, the cast carries load,
the plate force equals cast plus midfoot reaction, and every bone is in moment
equilibrium about its joint axis, from forces the chain does not report (mm, N, N mm)."""

import dataclasses

import numpy as np
import pytest
from bone_balance import moment_on_subtree
from small_foot import MATERIALS

from footfe.analysis import Job, compile
from footfe.analysis.job import Plugin
from footfe.model.kinematics import rigid_displacements
from footfe.model.spec import BonePose, Plate
from footfe.studies.scenarios import mri_experiment_model
from footfe.studies.twin import solved_poses

LOADS = (4.0, 8.0)
LENGTH = 24.0  # the block's length, mm


class _Balance(Plugin):
    """Per level: midfoot reaction (N) from the residuals at the clamped degrees of freedom,
    and the moment about each joint axis of the forces on its subtree."""

    def __init__(self):
        self.levels = []

    def step(self, job, index, record):
        p = job.problem
        r = np.zeros(p.field[0].values.size)
        loads = [id(item) for item in p.loads.values()]
        for item in p.items:
            if id(item) not in loads:
                r += np.asarray(item.assemble.vector().toarray()).ravel()[: r.size]
        dof = np.asarray(p.boundaries["midfoot"].dof)
        if p.reduction is not None:
            # eliminated bones assemble no chain forces: what the tissue and the contacts
            # exert on the bone nodes goes through the rigid bones (and the joints, which
            # transmit any force) to the clamped reference point, so it is part of the
            # support's reaction there
            bones = np.concatenate(list(p.bone_nodes.values()))
            dof = np.union1d(dof, p.field[0].indices.dof[bones].ravel())
        reaction = np.array([r[dof[dof % 3 == k]].sum() for k in range(3)])
        moments = {"TMT2": moment_on_subtree(p, record.summary, "TMT2", ["MT2", "PH2"]),
                   "MTP2": moment_on_subtree(p, record.summary, "MTP2", ["PH2"])}
        self.levels.append((record.summary, reaction, moments, p.field[0].values.copy()))


def _solve_free(foot, plate, rigid_bones="eliminate"):
    model = mri_experiment_model(foot, loads_N=LOADS, materials=MATERIALS, plate=plate, increments=2, bones="free")
    problem = compile(dataclasses.replace(model, rigid_bones=rigid_bones))
    balance = _Balance()
    Job(problem, [balance]).run()
    return problem, balance.levels


@pytest.fixture(scope="module")
def free():
    from small_foot import small_foot

    foot = small_foot()
    problem, levels = _solve_free(foot, Plate(diameter=60.0))
    return foot, problem, levels


@pytest.fixture(scope="module")
def frictionless():
    """The free bones under a frictionless plate, eliminated and on the penalty chain: a
    path-independent equilibrium (the plate's friction remembers the path, so two methods
    or a posed re-run that approach the same load differently end measurably apart)."""
    from small_foot import small_foot

    foot = small_foot()
    return foot, {rb: _solve_free(foot, Plate(diameter=60.0, friction=0.0), rb) for rb in ("eliminate", "penalty")}


def test_the_cast_carries_load_and_the_forces_balance(free):
    _, _, levels = free
    for f, (s, reaction, _, _) in zip(LOADS, levels):
        plate = np.asarray(s["contacts"]["plate"]["total_force_N"])
        cast = np.asarray(s["contacts"]["cast"]["total_force_N"])
        assert plate[2] == pytest.approx(f, rel=1e-6)
        assert cast[2] < -0.03 * f  # the dorsum is pressed into the cast (bones at rest: ~0)
        # the foot in equilibrium: plate + cast + midfoot support = 0, to 1e-6 of the load
        assert np.abs(plate + cast + reaction).max() <= 1e-6 * f, (plate, cast, reaction)
        # the summary's reaction (the solver's reduced residual) is the same force
        assert np.abs(np.asarray(s["midfoot_reaction_N"]) - reaction).max() <= 1e-9 * f


def test_every_bone_is_in_moment_equilibrium_at_zero_joint_moment(free):
    _, _, levels = free
    for f, (s, _, moments, _) in zip(LOADS, levels):
        assert s["joint_angle_rad"]["TMT2"] > np.radians(0.05)  # the plate lifts the metatarsal
        for j, m in moments.items():
            assert abs(m) <= 1e-6 * f * LENGTH, (j, m)
            assert abs(s["joint_moment_Nmm"][j]) <= 1e-6 * f * LENGTH


def test_eliminated_bones_match_the_penalty_chain(frictionless):
    """The same equilibrium by both ways of keeping the bones rigid: displacements and
    support reactions agree to the penalty chain's own violation of rigidity; the
    eliminated bones are rigid to round-off and balance the forces to round-off."""
    foot, runs = frictionless
    n = len(foot.points)
    (pe, elim), (pp, pen) = runs["eliminate"], runs["penalty"]
    for f, (se, re, _, ue), (sp_, rp, _, up) in zip(LOADS, elim, pen):
        violation = max(sp_["bone_rigidity_rel"].values()) * LENGTH  # mm, the penalty's own error
        assert max(se["bone_rigidity_rel"].values()) < 1e-12
        # measured 0.58 of the violation at both levels (5.2e-5 / 9.3e-5 mm)
        assert np.abs(ue[:n] - up[:n]).max() <= 2 * violation, (np.abs(ue[:n] - up[:n]).max(), violation)
        # measured 1.0e-5 of the load at 8 N: the penalty's compliance moves that much of the
        # load between the cast and the support (the cast force differs by the same)
        assert np.abs(re - rp).max() <= 1e-4 * f
        for s, reaction in ((se, re), (sp_, rp)):
            plate = np.asarray(s["contacts"]["plate"]["total_force_N"])
            cast = np.asarray(s["contacts"]["cast"]["total_force_N"])
            assert np.abs(plate + cast + reaction).max() <= 1e-6 * f
        plate = np.asarray(se["contacts"]["plate"]["total_force_N"])
        cast = np.asarray(se["contacts"]["cast"]["total_force_N"])
        assert np.abs(plate + cast + re).max() <= 1e-9 * f
        for j in ("TMT2", "MTP2"):
            assert se["joint_angle_rad"][j] == pytest.approx(sp_["joint_angle_rad"][j], rel=1e-3)


def test_solved_poses_reproduce_the_bones_and_drive_the_posed_scenario(frictionless):
    """The fitted poses move the bone nodes as the chain did; prescribed in the posed
    scenario they give back the free run's displacements (the identification's forward
    model with perfect registration). Under the frictionless plate the equilibrium does
    not depend on the path, so the posed run, which ramps the poses with the load, must
    end where the free run did, to the Newton tolerance."""
    from footfe.analysis import FieldCollector

    foot, runs = frictionless
    problem, levels = runs["eliminate"]
    n = len(foot.points)
    us = [u[:n] for *_, u in levels]
    poses = solved_poses(foot, problem.bone_nodes, us)
    X = foot.points
    for lv, u in zip(poses, us):
        for b, pose in lv.items():
            assert isinstance(pose, BonePose)
            nodes = problem.bone_nodes[b]
            got = rigid_displacements(X[nodes], pose.rotation, pose.centre, pose.translation)
            assert np.abs(got - u[nodes]).max() < 1e-10  # eliminated bones: rigid to round-off
    posed = compile(mri_experiment_model(foot, loads_N=LOADS, materials=MATERIALS,
                                         plate=Plate(diameter=60.0, friction=0.0), increments=2, bone_poses=poses))
    res = Job(posed, [FieldCollector()]).run()
    for rec, u in zip(res.steps, us):
        # measured 2.7e-12 of the largest displacement (the penalty chain's poses: 3-5e-5)
        assert np.abs(rec.u[:n] - u).max() < 1e-8 * np.abs(u).max()


def test_free_bones_input_errors(foot):
    with pytest.raises(ValueError, match="bones must be 'poses'"):
        mri_experiment_model(foot, bones="loose", build_mesh=False)
    with pytest.raises(ValueError, match="with bones='free' the bones find their own"):
        mri_experiment_model(foot, loads_N=(1.0,), bone_poses=[{}], bones="free", build_mesh=False)


def test_posed_bones_with_shared_nodes_follow_the_chain():
    """On the 8 mm phantom two metatarsals share nodes (the coarse mesh closes the joint
    gap). A shared node moves with one bone in the free chain (``chain_bones``: the one
    taken first); the posed scenario must give it the same bone's pose, or prescribing a
    free run's own poses moves that node by the difference of the two poses there (measured
    before: 0.10-0.27 mm at 75-150 N). Frictionless plate: no path memory (see above)."""
    from footfe.analysis import FieldCollector
    from footfe.analysis.geometry import foot_nodes
    from footfe.studies.scenarios import default_mesh

    mesh = default_mesh(element_size=8.0, spacing=1.0)
    every = foot_nodes(mesh).bone_nodes
    counts = np.bincount(np.concatenate(list(every.values())), minlength=len(mesh.points))
    assert (counts > 1).any()  # the case under test: some node belongs to two bones
    plate = Plate(friction=0.0)
    free = compile(mri_experiment_model(mesh, loads_N=(75.0,), plate=plate, bones="free"))
    n = len(mesh.points)
    u = Job(free, [FieldCollector()]).run().steps[0].u[:n]
    poses = solved_poses(mesh, free.bone_nodes, [u])
    posed = compile(mri_experiment_model(mesh, loads_N=(75.0,), plate=plate, bone_poses=poses))
    got = Job(posed, [FieldCollector()]).run().steps[0].u[:n]
    shared = np.flatnonzero(counts > 1)
    assert np.abs(got[shared] - u[shared]).max() < 1e-6
    assert np.abs(got - u).max() < 1e-6 * np.abs(u).max() + 1e-6
