"""Scenario A with the bones free on the joint chain (``bones="free"``) on the small foot
block: the bones turn until plate, dorsal cast and tissue balance, the cast carries load,
the plate force equals cast plus midfoot reaction, and every bone is in moment
equilibrium about its joint axis, from forces the chain does not report (mm, N, N mm)."""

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
        reaction = np.array([r[dof[dof % 3 == k]].sum() for k in range(3)])
        moments = {"TMT2": moment_on_subtree(p, record.summary, "TMT2", ["MT2", "PH2"]),
                   "MTP2": moment_on_subtree(p, record.summary, "MTP2", ["PH2"])}
        self.levels.append((record.summary, reaction, moments, p.field[0].values.copy()))


@pytest.fixture(scope="module")
def free():
    from small_foot import small_foot

    foot = small_foot()
    problem = compile(mri_experiment_model(foot, loads_N=LOADS, materials=MATERIALS, plate=Plate(diameter=60.0),
                                           increments=2, bones="free"))
    balance = _Balance()
    Job(problem, [balance]).run()
    return foot, problem, balance.levels


def test_the_cast_carries_load_and_the_forces_balance(free):
    _, _, levels = free
    for f, (s, reaction, _, _) in zip(LOADS, levels):
        plate = np.asarray(s["contacts"]["plate"]["total_force_N"])
        cast = np.asarray(s["contacts"]["cast"]["total_force_N"])
        assert plate[2] == pytest.approx(f, rel=1e-6)
        assert cast[2] < -0.03 * f  # the dorsum is pressed into the cast (bones at rest: ~0)
        # the foot in equilibrium: plate + cast + midfoot support = 0, to 1e-6 of the load
        assert np.abs(plate + cast + reaction).max() <= 1e-6 * f, (plate, cast, reaction)


def test_every_bone_is_in_moment_equilibrium_at_zero_joint_moment(free):
    _, _, levels = free
    for f, (s, _, moments, _) in zip(LOADS, levels):
        assert s["joint_angle_rad"]["TMT2"] > np.radians(0.05)  # the plate lifts the metatarsal
        for j, m in moments.items():
            assert abs(m) <= 1e-6 * f * LENGTH, (j, m)
            assert abs(s["joint_moment_Nmm"][j]) <= 1e-6 * f * LENGTH


def test_solved_poses_reproduce_the_bones_and_drive_the_posed_scenario(free):
    """The fitted poses move the bone nodes as the chain did; prescribed in the posed
    scenario they give back the free run's displacements (the identification's forward
    model with perfect registration)."""
    from footfe.analysis import FieldCollector

    foot, problem, levels = free
    n = len(foot.points)
    us = [u[:n] for *_, u in levels]
    poses = solved_poses(foot, problem.bone_nodes, us)
    X = foot.points
    for lv, u in zip(poses, us):
        for b, pose in lv.items():
            assert isinstance(pose, BonePose)
            nodes = problem.bone_nodes[b]
            got = rigid_displacements(X[nodes], pose.rotation, pose.centre, pose.translation)
            assert np.abs(got - u[nodes]).max() < 1e-4  # the penalty chain: rigid to ~5e-5 mm here
    posed = compile(mri_experiment_model(foot, loads_N=LOADS, materials=MATERIALS, plate=Plate(diameter=60.0),
                                         increments=2, bone_poses=poses))
    res = Job(posed, [FieldCollector()]).run()
    for rec, u in zip(res.steps, us):
        # not to the Newton tolerance: the posed run ramps the poses with the load, the free
        # run follows its own path, and the plate's friction (0.5) remembers the path:
        # measured 3.5 % here, 3-5e-5 with a frictionless plate
        assert np.abs(rec.u[:n] - u).max() < 0.05 * np.abs(u).max()


def test_free_bones_input_errors(foot):
    with pytest.raises(ValueError, match="bones must be 'poses'"):
        mri_experiment_model(foot, bones="loose", build_mesh=False)
    with pytest.raises(ValueError, match="with bones='free' the bones find their own"):
        mri_experiment_model(foot, loads_N=(1.0,), bone_poses=[{}], bones="free", build_mesh=False)
