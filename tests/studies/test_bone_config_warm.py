"""Warm probes and trial steps of the bone-configuration search (mm, N, rad): started from
the base solve at other joint angles, they continue from that state (never from rest) and
reach the cold solve at the same angles to the search's tolerance."""

import numpy as np
import pytest
from small_foot import MATERIALS, small_foot

from footfe.analysis import FieldCollector, Job, WarmStart, compile
from footfe.studies.bone_config import SEARCH_OPTIONS
from footfe.studies.scenarios import gait_instant_model

GRF = (0.0, 0.0, 20.0)
BASE = {"TMT2": np.radians(-1.0), "MTP2": np.radians(1.0)}


def _solve(foot, angles, warm=None):
    problem = compile(gait_instant_model(foot, GRF, joint_angles=angles, materials=MATERIALS, increments=3))
    res = Job(problem, [FieldCollector()] + ([WarmStart([warm])] if warm is not None else []),
              options=SEARCH_OPTIONS).run()
    rec = res.steps[0]
    return rec.u, rec.summary, res.solver["timings"]


@pytest.fixture(scope="module")
def base():
    foot = small_foot()
    return foot, _solve(foot, BASE)


@pytest.mark.parametrize("change_deg", [{"TMT2": 0.1}, {"TMT2": 2.0, "MTP2": -3.0}], ids=["probe", "trial"])
def test_warm_solve_equals_the_cold_one(base, change_deg):
    foot, (u0, s0, _) = base
    angles = {j: a + np.radians(change_deg.get(j, 0.0)) for j, a in BASE.items()}
    u_cold, s_cold, _ = _solve(foot, angles)
    u_warm, s_warm, t_warm = _solve(foot, angles, warm=u0)
    assert "warm_start_failed" not in t_warm  # continued from the base state
    assert s_warm["newton_iterations"] < s_cold["newton_iterations"]
    # the same equilibrium: against a change of the state that is far larger
    change = np.abs(u_cold - u0).max()
    assert change > 1e-3
    assert np.abs(u_warm - u_cold).max() < 1e-6 * change
    for j in BASE:
        assert s_warm["joint_angle_rad"][j] == pytest.approx(angles[j], abs=1e-12)
        assert s_warm["joint_moment_Nmm"][j] == pytest.approx(s_cold["joint_moment_Nmm"][j], rel=1e-6)

