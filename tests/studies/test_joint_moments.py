"""The joint moments of the gait instant (the "moments that hold the angles" of the
bone-configuration study) checked against the static equilibrium of each bone and
against a moment-controlled re-solve, on the small foot block (mm, N, N mm)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from small_foot import MATERIALS

from footfe.analysis import FieldCollector, Job, WarmStart, compile
from footfe.studies.scenarios import gait_instant_model

GRF = (0.0, 0.0, 20.0)
ANGLES = {"TMT2": np.radians(-2.0), "MTP2": np.radians(3.0)}


def _solve(model, plugins=()):
    problem = compile(model)
    rec = Job(problem, [FieldCollector(), *plugins]).run().steps[0]
    return problem, rec.summary, rec.u


def _nodal_forces_on_bones(problem):
    """Force (N) that everything but the joint chain (tissue bodies, floor contact) exerts
    on each node: minus the sum of their residuals, so the chain's own bookkeeping is not
    used."""
    n = problem.field[0].values.size
    r = np.zeros(n)
    loads = [id(item) for item in problem.loads.values()]
    for item in problem.items:
        if item is problem.chain or id(item) in loads:
            continue
        r += np.asarray(item.assemble.vector().toarray()).ravel()[:n]
    return -r.reshape(-1, 3)


def _moment_on_subtree(problem, summary, joint, subtree):
    """Moment (N mm) about the current axis of ``joint`` of the forces on the nodes of the
    bones in ``subtree``; the joint must apply its negative to hold the angle."""
    u = problem.field[0].values
    X = problem.mesh.points
    joints = {j.name: j for j in problem.chain.joints}
    t = u[problem.refpoint]
    j = joints[joint]
    pivot, axis = np.asarray(j.pivot) + t, np.asarray(j.axis)
    if j.parent is not None:  # MTP: pivot and axis are carried by the metatarsal's rotation
        tmt = joints[f"TMT{joint[-1]}"]
        R = Rotation.from_rotvec(np.asarray(tmt.axis) * summary["joint_angle_rad"][tmt.name]).as_matrix()
        pivot = np.asarray(tmt.pivot) + t + R @ (np.asarray(j.pivot) - tmt.pivot)
        axis = R @ axis
    f = _nodal_forces_on_bones(problem)
    nodes = np.concatenate([problem.bone_nodes[b] for b in subtree])
    return float(np.cross(X[nodes] + u[nodes] - pivot, f[nodes]).sum(axis=0) @ axis)


@pytest.fixture(scope="module")
def held():
    from small_foot import small_foot

    foot = small_foot()
    problem, s, u = _solve(gait_instant_model(foot, GRF, joint_angles=ANGLES, materials=MATERIALS, increments=3))
    return foot, problem, s, u


def test_reported_moments_balance_the_forces_on_each_bone(held):
    _, problem, s, _ = held
    m_tmt = _moment_on_subtree(problem, s, "TMT2", ["MT2", "PH2"])
    m_mtp = _moment_on_subtree(problem, s, "MTP2", ["PH2"])
    assert s["joint_moment_Nmm"]["TMT2"] == pytest.approx(-m_tmt, rel=1e-6)
    assert s["joint_moment_Nmm"]["MTP2"] == pytest.approx(-m_mtp, rel=1e-6)
    # the floor pushes the plantarflexed metatarsal up (dorsiflexing, +): the joint holds
    # it with a plantarflexing (-) moment, at most the GRF times the block's length (24 mm)
    assert -GRF[2] * 24.0 < s["joint_moment_Nmm"]["TMT2"] < 0.0


def test_moment_control_from_the_held_state_stays_there(held):
    """Released at the reported moments from the angle-controlled solution (one increment,
    as a moment-controlled case should start, docs/bone_config.md), the joints stay put;
    a moment of the wrong sign or size would turn them."""
    foot, _, s, u = held
    model = gait_instant_model(foot, GRF, joint_moments=s["joint_moment_Nmm"], materials=MATERIALS, increments=1)
    _, s2, _ = _solve(model, [WarmStart([u])])
    for j, a in ANGLES.items():
        assert s2["joint_angle_rad"][j] == pytest.approx(a, abs=np.radians(1e-3))


@pytest.mark.slow
def test_moment_control_at_the_reported_moments_keeps_the_angles(held):
    foot, _, s, _ = held
    model = gait_instant_model(foot, GRF, joint_moments=s["joint_moment_Nmm"], materials=MATERIALS, increments=3)
    _, s2, _ = _solve(model)
    for j, a in ANGLES.items():
        assert s2["joint_angle_rad"][j] == pytest.approx(a, abs=np.radians(0.01))
