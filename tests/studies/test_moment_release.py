"""The moment-controlled case's start (``with_joint_moments(start=)``, warm-started from an
angle-held solve) closes the loop on the rigid floor: released from the neutral angles'
state to the moments that held other angles, the joints turn to those angles (small foot
block, mm, N, N mm)."""

import numpy as np
import pytest
from small_foot import MATERIALS, small_foot

from footfe.model import Floor
from footfe.studies.cases import RELEASE_STEP, ModelCase, solve_model_case, with_joint_moments
from footfe.studies.scenarios import gait_instant_model

GRF = (0.0, 0.0, 20.0)
ANGLES = {"TMT2": np.radians(-2.0), "MTP2": np.radians(3.0)}


def _model(angles):
    return gait_instant_model(small_foot(), GRF, joint_angles=angles, materials=MATERIALS, increments=2,
                              floor=Floor(friction=0.0))


@pytest.fixture(scope="module")
def loop():
    turned = solve_model_case(ModelCase("turned", _model(ANGLES)))
    neutral = solve_model_case(ModelCase("neutral", _model({}), keep_displacements=True))
    target = turned["joints"]["moment_Nmm"]
    model = with_joint_moments(_model({}), target, start=neutral["joints"]["moment_Nmm"])
    freed = solve_model_case(ModelCase("freed", model, warm=neutral["displacements_mm"] + [None]))
    return turned, neutral, freed, model


def test_release_from_the_neutral_state_reaches_the_angles_of_the_target_moments(loop):
    turned, neutral, freed, model = loop
    assert [s.name for s in model.steps][-1] == RELEASE_STEP
    # the two held states need different moments, so the release has work to do
    assert abs(neutral["joints"]["moment_Nmm"]["TMT2"] - turned["joints"]["moment_Nmm"]["TMT2"]) > 1.0
    for j, a in ANGLES.items():
        assert freed["joints"]["angle_rad"][j] == pytest.approx(a, abs=np.radians(0.01)), j
        assert freed["joints"]["moment_Nmm"][j] == pytest.approx(turned["joints"]["moment_Nmm"][j], rel=1e-5)


def test_released_case_carries_the_grf(loop):
    freed = loop[2]
    assert np.allclose(freed["plantar_pressure"]["contact_force_N"], GRF, atol=1e-6 * GRF[2])
    assert "displacements_mm" not in freed
