"""The joint moments of the gait instant (the "moments that hold the angles" of the
bone-configuration study) checked against the static equilibrium of each bone and
against a moment-controlled re-solve, on the small foot block (mm, N, N mm)."""

import numpy as np
import pytest
from bone_balance import moment_on_subtree
from small_foot import MATERIALS

from footfe.analysis import FieldCollector, Job, WarmStart, compile
from footfe.studies.scenarios import gait_instant_model

GRF = (0.0, 0.0, 20.0)
ANGLES = {"TMT2": np.radians(-2.0), "MTP2": np.radians(3.0)}


def _solve(model, plugins=()):
    problem = compile(model)
    rec = Job(problem, [FieldCollector(), *plugins]).run().steps[0]
    return problem, rec.summary, rec.u


@pytest.fixture(scope="module")
def held():
    from small_foot import small_foot

    foot = small_foot()
    problem, s, u = _solve(gait_instant_model(foot, GRF, joint_angles=ANGLES, materials=MATERIALS, increments=3))
    return foot, problem, s, u


def test_reported_moments_balance_the_forces_on_each_bone(held):
    _, problem, s, _ = held
    m_tmt = moment_on_subtree(problem, s, "TMT2", ["MT2", "PH2"])
    m_mtp = moment_on_subtree(problem, s, "MTP2", ["PH2"])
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
