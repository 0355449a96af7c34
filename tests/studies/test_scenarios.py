"""Scenarios A (MRI experiment) and B (gait instant) on a small hand-made foot block:
force and moment balance, exact bone poses and joint angles, files written, errors."""

import json

import numpy as np
import pytest
from small_foot import MATERIALS

from footfe.solve.items.rigid_contact import NoContactError
from footfe.model.kinematics import rotation_matrix
from footfe.model.spec import BonePose, FoamMat, Plate
from footfe.studies import gait_instant, mri_experiment


def _fit_rotation(X, x):
    X0, x0 = X - X.mean(0), x - x.mean(0)
    U, _, Vt = np.linalg.svd(X0.T @ x0)
    d = np.sign(np.linalg.det(Vt.T @ U.T))
    return Vt.T @ np.diag([1, 1, d]) @ U.T


def test_mri_experiment_balances_the_plate_and_poses_the_bones(foot, tmp_path):
    pose = {"MT2": BonePose(rotation=(0.0, -0.03, 0.0), translation=(0.0, 0.0, 0.1))}
    res = mri_experiment(foot, loads_N=(2.0, 4.0), bone_poses=[{}, pose], materials=MATERIALS,
                         plate=Plate(diameter=60.0), increments=2, out_dir=tmp_path)
    assert [s["name"] for s in res.summaries] == ["2N", "4N"]
    for s in res.summaries:
        assert s["plate_force_balance_rel"] <= 1e-3
        assert max(s["bone_rigidity_rel"].values()) <= 1e-9  # exact (prescribed) rigid poses
        assert s["contacts"]["plate"]["contact_area_mm2"] > 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert len(summary["steps"]) == 2
    assert len(list(tmp_path.glob("mri_*.vtu"))) == 2


def test_mri_experiment_rotation_is_reproduced(foot):
    from footfe.analysis import compile
    from footfe.solve import Solver
    from footfe.studies import mri_experiment_model

    angle = np.radians(3.0)
    pose = {"MT2": BonePose(rotation=(0.0, angle, 0.0))}
    built = compile(mri_experiment_model(foot, loads_N=(1.0,), bone_poses=[pose], materials=MATERIALS,
                                       plate=Plate(diameter=60.0), increments=2))
    Solver(built.field, built.items, built.boundaries, symmetric=False).solve(built.steps)
    nodes = built.bone_nodes["MT2"]
    X = built.mesh.points[nodes]
    R = _fit_rotation(X, X + built.field[0].values[nodes])
    assert np.allclose(R, rotation_matrix([0, 1, 0], angle), atol=1e-9)


def test_gait_instant_balances_grf_and_moments(foot, tmp_path):
    grf = (0.3, 0.4, 6.0)  # medio-lateral, antero-posterior, vertical (N)
    angles = {"TMT2": 0.02, "MTP2": 0.05}
    res = gait_instant(foot, grf_N=grf, joint_angles=angles, materials=MATERIALS, increments=3, out_dir=tmp_path)
    s = res.steps[0].summary
    assert s["grf_balance_rel"] <= 1e-3
    assert s["moment_balance_rel"] <= 1e-3
    for j, a in angles.items():
        assert abs(s["joint_angle_rad"][j] - a) <= 1e-6
    assert max(s["bone_rigidity_rel"].values()) <= 1e-6
    assert set(s["joint_moment_Nmm"]) == {"TMT2", "MTP2"}
    assert (tmp_path / "summary.json").is_file()


def test_gait_instant_foam_mat_model_is_built_under_the_foot(foot):
    # the model the builder makes (the solves on the mat: test_foam_mat.py)
    from footfe.materials.models import Hyperfoam
    from footfe.analysis import compile
    from footfe.solve.items.surface_contact import NodeToSurfaceContact
    from footfe.studies import gait_instant_model

    mats = dict(MATERIALS, mat=Hyperfoam(mu=0.5, alpha=4.0, beta=0.05))
    built = compile(gait_instant_model(foot, grf_N=(0.0, 0.0, 4.0), materials=mats,
                                     mat=FoamMat(thickness=4.0, layers=2, margin=2.0)))
    mat_cells = built.mesh.cells[built.mesh.tissue == "mat"]
    z = built.mesh.points[np.unique(mat_cells), 2]
    assert z.max() == pytest.approx(foot.points[foot.node_sets["plantar"], 2].min())
    assert z.max() - z.min() == pytest.approx(4.0)
    contact = built.contacts["mat"]
    assert isinstance(contact, NodeToSurfaceContact)
    assert np.allclose(contact.gaps(), 0.0, atol=1e-12)  # the plantar skin rests on the mat


def test_plate_that_misses_the_foot_is_a_clear_error(foot):
    with pytest.raises(NoContactError, match="none of the"):
        mri_experiment(foot, loads_N=(1.0,), materials=MATERIALS, plate=Plate(diameter=5.0, centre_xy=(200.0, 0.0)))


def test_bad_scenario_input(foot):
    with pytest.raises(ValueError, match="loads_N"):
        mri_experiment(foot, loads_N=(-1.0,), materials=MATERIALS)
    with pytest.raises(ValueError, match="unknown joint"):
        gait_instant(foot, joint_angles={"MTP9": 0.1}, materials=MATERIALS)
