"""RigidRegions: a labelled region of the reference warped by its exact rigid motion, the
rest by the base deformation; what a rigid registration of the warped image then finds."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from footfe.imaging import Image
from footfe.imaging.rigid_regions import RigidRegions
from footfe.imaging.warp import DisplacementField, preimages, warp_image
from footfe.inverse.registration import refine_on_intensity
from footfe.model.kinematics import rigid_displacements
from footfe.model.spec import BonePose

CENTRE = np.array([12.0, 12.0, 8.0])
ROT = np.radians([0.4, -0.6, 1.0])  # rad vector about CENTRE
SHIFT = np.array([0.35, 0.1, -0.25])  # mm


@pytest.fixture(scope="module")
def case():
    shape = (26, 26, 18)
    x = np.indices(shape).reshape(3, -1).T.astype(float)
    # a smooth, non-symmetric texture (wavelengths 6-9 mm): every motion shows in it
    tex = (np.sin(x[:, 0] / 1.4 + 0.3) * np.cos(x[:, 1] / 1.1) + np.sin(x[:, 2] / 0.95 + x[:, 0] / 3.0))
    image = Image(tex.reshape(shape))
    labels = Image(np.zeros(shape, dtype=np.uint8))
    labels.array[8:17, 8:17, 4:13] = 5
    R = Rotation.from_rotvec(ROT).as_matrix()
    t = CENTRE - R @ CENTRE + SHIFT  # x = R X + t

    def bend(X):  # the rigid motion at the block's centre, bending away from it (curvature 0.008 / mm)
        rigid = rigid_displacements(X, ROT, CENTRE, SHIFT)
        d = X - CENTRE
        return rigid + 0.008 * np.column_stack([d[:, 2] ** 2, d[:, 0] * d[:, 2], -(d[:, 0] ** 2)])

    base = DisplacementField.from_function(bend, image)
    inner = x[np.all((x >= [10, 10, 6]) & (x <= [14, 14, 10]), axis=1)]  # the block less its outer two voxels
    return image, labels, base, RigidRegions(base, labels, {5: (R, t)}), inner


def test_outside_the_moved_region_the_base_map_is_kept_bit_for_bit(case):
    image, labels, base, rigid, _ = case
    X0, _ = preimages(base, image)
    X1, _ = rigid.preimages(image)
    moved = np.any(X1 != X0, axis=1)
    assert moved.sum() == rigid.moved > 0
    assert np.array_equal(X1[~moved], X0[~moved])
    # every voxel given a rigid pre-image maps back onto the block or next to it
    R, t = rigid.motions[5]
    x = image.index_to_physical(np.indices(image.shape).reshape(3, -1).T)
    assert np.allclose(X1[moved], (x[moved] - t) @ R, atol=1e-12)


def test_the_warped_label_region_is_its_rigid_image(case):
    image, labels, _, rigid, _ = case
    out = warp_image(labels, rigid, order=0)
    R, t = rigid.motions[5]
    x = image.index_to_physical(np.indices(image.shape).reshape(3, -1).T)
    back = np.rint((x - t) @ R).astype(int)  # nearest reference voxel of each rigid pre-image
    ok = np.all((back >= 0) & (back < image.shape), axis=1)
    want = np.zeros(len(x), dtype=bool)
    want[ok] = labels.array[tuple(back[ok].T)] == 5
    assert np.array_equal(out.array.reshape(-1) == 5, want)


def test_registration_of_the_rigidly_moved_region_finds_its_pose(case):
    """The pose the intensity refinement finds inside the block: from the image warped with
    the region moved rigidly, to 0.005 mm of displacement at the block's inner points
    (measured 0.0026 mm: the cubic reading of the sampled texture between voxels); from the
    base map alone (rigid only at the block's centre, bending 0.1 mm across it), off by
    more than 0.02 mm (measured 0.040 mm)."""
    image, _, base, rigid, inner = case
    want = rigid_displacements(inner, ROT, CENTRE, SHIFT)
    start = BonePose((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), tuple(CENTRE))
    err = {}
    for name, deformation in (("rigid", rigid), ("base", base)):
        fit = refine_on_intensity(image, warp_image(image, deformation, order=3), inner, start)
        got = rigid_displacements(inner, fit.pose.rotation, fit.pose.centre, fit.pose.translation)
        err[name] = float(np.linalg.norm(got - want, axis=1).max())
    assert err["rigid"] < 0.005, err
    assert err["base"] > 0.02, err


def test_a_motion_that_is_not_a_rotation_is_refused(case):
    image, labels, base, _, _ = case
    with pytest.raises(ValueError, match="rotation"):
        RigidRegions(base, labels, {5: (2.0 * np.eye(3), np.zeros(3))})
