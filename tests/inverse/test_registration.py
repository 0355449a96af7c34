"""Rigid bone registration recovers known poses applied to the analytic phantom's bones."""

import doctest

import numpy as np
import pytest
from phantom_poses import TABLE, bone_segment, posed_labels, posed_scans
from scipy.spatial.transform import Rotation

from footfe.imaging import sample

from footfe.inverse import registration
from footfe.inverse.registration import joint_centre, pose_matrix, register_bone, register_bones, scenario_poses
from footfe.model.kinematics import rigid_displacements
from footfe.model.spec import BonePose
from footfe.phantom import Forefoot
from footfe.imaging import Image

DEG = np.pi / 180
# rotation vectors (rad) about the joint centre and translations (mm), 1-4 deg and 1-3 mm
TRUE = {"MT2": ([2 * DEG, -1 * DEG, 3 * DEG], [1.5, -1.0, -2.0]),
        "MT3": ([-1 * DEG, 3 * DEG, 1 * DEG], [-1.0, 2.0, 1.0]),
        "PH2": ([0.0, 4 * DEG, -2 * DEG], [2.5, 1.0, -1.5]),
        "PH3": ([1 * DEG, -2 * DEG, 3 * DEG], [-2.0, -1.0, 3.0])}


@pytest.fixture(scope="module")
def case():
    ff = Forefoot()
    lm = ff.landmarks()
    # rays 2 and 3 (right foot: y < 0) at 0.5 mm, starting at the proximal cut x = 0
    grid = ff.grid((0.5,) * 3, bounds=[[0, -48, 0], [82, -12, 42]])
    poses = {b: (r, t, joint_centre(b, lm)) for b, (r, t) in TRUE.items()}
    unloaded, loaded = posed_labels(ff, grid, poses)
    fits = register_bones(unloaded, loaded, lm, TABLE, bones=list(TRUE) + ["PH5"])
    return ff, lm, unloaded, fits


def _bone_axis(ff, bone):
    a, e = bone_segment(ff, bone)
    return (e - a) / np.linalg.norm(e - a)


def test_poses_recovered(case):
    ff, lm, unloaded, fits = case
    assert set(fits) == set(TRUE)  # PH5 lies outside the image: skipped
    for b, (rv, t) in TRUE.items():
        fit = fits[b]
        assert np.allclose(fit.pose.centre, joint_centre(b, lm))
        assert np.allclose(fit.pose.translation, t, atol=0.1), (b, fit.pose.translation)
        err = (Rotation.from_rotvec(fit.pose.rotation) * Rotation.from_rotvec(rv).inv()).as_rotvec() / DEG
        axis = _bone_axis(ff, b)
        perp = np.linalg.norm(err - (err @ axis) * axis)
        # rotations off the bone's axis to 0.2 deg; the roll about the axis of these
        # (nearly) axisymmetric bones is not determined by a mask (0.2-0.4 deg measured)
        assert perp < 0.2, (b, err)
        assert abs(err @ axis) < 0.6, (b, err)
        # what the model uses: the displacement of every bone voxel, to 0.1 mm
        X = unloaded.index_to_physical(np.argwhere(unloaded.array == TABLE.label_of_bone(b)))
        got = rigid_displacements(X, fit.pose.rotation, fit.pose.centre, fit.pose.translation)
        want = rigid_displacements(X, rv, joint_centre(b, lm), t)
        assert np.abs(got - want).max() < 0.1, b
    # the non-axisymmetric MT2 head fixes its roll too
    err = Rotation.from_rotvec(fits["MT2"].pose.rotation) * Rotation.from_rotvec(TRUE["MT2"][0]).inv()
    assert err.magnitude() < 0.2 * DEG


def test_scenario_poses_one_dict_per_level(case):
    _, lm, unloaded, _ = case
    levels = scenario_poses(unloaded, [unloaded], lm, bones=["PH2"])  # unloaded again: identity
    assert list(levels[0]) == ["PH2"]
    pose = levels[0]["PH2"]
    assert np.abs(pose.translation).max() < 1e-3 and np.abs(pose.rotation).max() < 1e-4


def test_pose_matrix_matches_the_model_convention():
    pose = BonePose((0.02, -0.03, 0.05), (1.0, 2.0, -0.5), (10.0, -20.0, 5.0))
    X = np.random.default_rng(0).uniform(-30, 30, (20, 3))
    m = pose_matrix(pose)
    x = X @ m[:3, :3].T + m[:3, 3]
    assert np.allclose(x - X, rigid_displacements(X, pose.rotation, pose.centre, pose.translation), atol=1e-12)


def test_missing_label_is_a_clear_error(case):
    _, _, unloaded, _ = case
    with pytest.raises(ValueError, match="label 99 is absent from the unloaded image"):
        register_bone(unloaded, unloaded, 99, (0, 0, 0))
    with pytest.raises(KeyError, match="MTH4_centre"):
        joint_centre("PH4", {})


def _errors(ff, unloaded, fit, bone, rv, t, centre):
    """(largest bone-voxel displacement error mm, rotation error deg, its part off the bone's axis deg)."""
    X = unloaded.index_to_physical(np.argwhere(unloaded.array == TABLE.label_of_bone(bone)))
    got = rigid_displacements(X, fit.pose.rotation, fit.pose.centre, fit.pose.translation)
    err = (Rotation.from_rotvec(fit.pose.rotation) * Rotation.from_rotvec(rv).inv()).as_rotvec() / DEG
    axis = _bone_axis(ff, bone)
    return (float(np.abs(got - rigid_displacements(X, rv, centre, t)).max()), float(np.linalg.norm(err)),
            float(np.linalg.norm(err - (err @ axis) * axis)))


@pytest.mark.parametrize("spacing", [(0.5, 0.5, 2.0), (0.27, 0.27, 2.0)])
def test_intensity_refinement_on_the_study_slices(spacing):
    """At the study's 2 mm slices the masks alone leave up to 0.26 mm and 1.7 deg
    (docs/inverse.md); refined on scans of the moved anatomy (Gaussian point spread 1 mm)
    every bone is within 0.1 mm, every rotation off a bone's axis within 0.2 deg, and the
    metatarsals' whole rotation too (a phalanx's roll about its own axis is not in the
    image: it stays where the masks put it)."""
    ff = Forefoot()
    lm = ff.landmarks()
    grid = ff.grid(spacing, bounds=[[0, -48, 0], [82, -12, 42]])
    poses = {b: (r, t, joint_centre(b, lm)) for b, (r, t) in TRUE.items()}
    unloaded, loaded = posed_labels(ff, grid, poses)
    scans = posed_scans(ff, grid, poses)
    fits = register_bones(unloaded, loaded, lm, TABLE, bones=list(TRUE), images=scans)
    for b, (rv, t) in TRUE.items():
        disp, rot, off_axis = _errors(ff, unloaded, fits[b], b, rv, t, joint_centre(b, lm))
        assert disp < 0.1 and off_axis < 0.2, (b, disp, off_axis)
        if b.startswith("MT"):
            assert rot < 0.2, (b, rot)


def test_intensity_refinement_on_a_nearest_resampled_mask():
    """The twin's failure mode: the loaded mask is the unloaded one resampled (nearest) by
    the pose, so its staircase does not move with the bone; the masks alone leave 0.4-0.7
    mm and 2.6-3 deg at 1 mm voxels, the refinement on the scans recovers the pose."""
    ff = Forefoot()
    lm = ff.landmarks()
    grid = ff.grid((1.0,) * 3, bounds=[[0, -48, 0], [82, -12, 42]])
    x = grid.index_to_physical(np.indices(grid.shape).reshape(3, -1).T)
    for b in ("MT2", "MT3"):
        rv, t = TRUE[b]
        c = joint_centre(b, lm)
        unloaded, _ = posed_labels(ff, grid, {b: (rv, t, c)})
        pre = c + (x - c - np.asarray(t)) @ Rotation.from_rotvec(rv).as_matrix()  # R^T (x - c - t) + c
        loaded = unloaded.with_array(sample(unloaded, pre, order=0).reshape(grid.shape))
        masks = register_bone(unloaded, loaded, TABLE.label_of_bone(b), c)
        fit = register_bone(unloaded, loaded, TABLE.label_of_bone(b), c, images=posed_scans(ff, grid, {b: (rv, t, c)}))
        disp, rot, _ = _errors(ff, unloaded, fit, b, rv, t, c)
        assert disp < 0.1 and rot < 0.2, (b, disp, rot)
        assert _errors(ff, unloaded, masks, b, rv, t, c)[0] > 2 * disp  # the case the refinement is for


def test_refinement_holds_what_the_image_does_not_determine():
    """A body of revolution (a smooth ball): only its translation is in the image, the
    rotation stays at its start, the translation is found."""
    x = np.indices((30, 30, 30)).reshape(3, -1).T * 0.5
    centre = np.array([7.5, 7.5, 7.5])

    def scan(shift):
        return Image(np.exp(-(((x - centre - shift) / 3.0) ** 2).sum(axis=1)).reshape(30, 30, 30), spacing=(0.5,) * 3)

    start = BonePose((0.01, -0.02, 0.01), (0.0, 0.0, 0.0), tuple(centre))
    inside = x[np.linalg.norm(x - centre, axis=1) < 4.0]
    fit = registration.refine_on_intensity(scan(0.0), scan(np.array([0.3, -0.2, 0.4])), inside, start)
    assert np.allclose(fit.pose.rotation, start.rotation, atol=1e-6)
    assert np.allclose(fit.pose.translation, [0.3, -0.2, 0.4], atol=1e-3)


def test_docstring_examples():
    res = doctest.testmod(registration, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert res.attempted > 0 and res.failed == 0
