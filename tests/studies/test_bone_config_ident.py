"""The bone configuration's identifiability section against closed forms (no FE solve): the
intervals of a known linear map, the noise level, the flag of a residual above the sensors'
resolution, the JSON and the checks. The FE twin check is in test_bone_config.py."""

import json

import numpy as np
import pytest
from scipy import stats

from footfe.studies.bone_config_ident import PRESSURE_STEP_KPA, angle_identifiability, default_noise_kpa


def test_intervals_are_the_linear_closed_form():
    """Two joints seen by different masks (kPa/deg): se_i = s / |column i|, half-width 1.96 se."""
    J = np.zeros((10, 2))
    J[:3, 0] = [30.0, 40.0, 0.0]  # |column| 50 kPa/deg
    J[5, 1] = 0.8
    a = angle_identifiability(J, np.zeros(10), [1.5, -1.0], ("TMT2", "MTP4"), noise_kpa=2.0)
    q = stats.norm.ppf(0.975)
    assert np.allclose(a.half_width_deg, [q * 2.0 / 50.0, q * 2.0 / 0.8])
    assert a.determined.tolist() == [True, False]
    assert np.allclose(a.singular_values, [50.0, 0.8])
    v = a.verdict()
    assert "The mask peaks determine: TMT2 (+/- 0.078 deg)" in v and "Poorly determined: MTP4 (+/- 4.9 deg)" in v
    d = json.loads(json.dumps(a.to_dict()))
    assert d["determined"] == {"TMT2": True, "MTP4": False} and d["noise_source"] == "given"
    assert "| MTP4 | -1.00 | +/- 4.9 | no |" in a.table()


def test_a_joint_no_mask_sees_is_not_determined_at_all():
    J = np.zeros((10, 2))
    J[0, 0] = 10.0
    a = angle_identifiability(J, np.zeros(10), [0.0, 0.0], ("TMT1", "MTP5"))
    assert a.determined.tolist() == [True, False] and not np.isfinite(a.half_width_deg[1])
    assert "Not determined at all (flat directions of the objective): MTP5" in a.verdict()
    assert a.to_dict()["half_width_deg"]["MTP5"] is None
    assert "| MTP5 | 0.00 | unbounded | no |" in a.table()


def test_noise_is_the_sensors_step_or_the_residual_whichever_is_larger():
    quant = PRESSURE_STEP_KPA / np.sqrt(12.0)  # a uniform error of one 5 kPa step
    assert default_noise_kpa(np.zeros(10)) == (pytest.approx(quant), "the sensors' resolution")
    assert default_noise_kpa(np.full(10, 3.0)) == (pytest.approx(3.0), "the RMS residual")
    J = np.eye(10, 2) * 20.0
    far = angle_identifiability(J, np.full(10, 4.0), [0.0, 0.0], ("TMT1", "TMT2"))
    near = angle_identifiability(J, np.full(10, 0.1), [0.0, 0.0], ("TMT1", "TMT2"))
    assert not far.at_noise_floor and near.at_noise_floor
    assert far.verdict().startswith("The optimum's RMS residual (4 kPa) exceeds the sensors' resolution")
    assert np.allclose(far.half_width_deg / near.half_width_deg, 4.0 / quant)


def test_checks_in_the_users_words():
    J = np.zeros((10, 2))
    with pytest.raises(ValueError, match="must be \\(masks, joints\\) = \\(10, 3\\)"):
        angle_identifiability(J, np.zeros(10), [0.0, 0.0, 0.0], ("TMT1", "TMT2", "TMT3"))
    with pytest.raises(ValueError, match="noise level must be > 0 kPa"):
        angle_identifiability(J, np.zeros(10), [0.0, 0.0], ("TMT1", "TMT2"), noise_kpa=-1.0)
