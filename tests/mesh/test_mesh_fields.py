"""LabelField sampling against scipy's interpolation and finite differences."""

import numpy as np
from scipy import ndimage

from footfe.anatomy import LabelTable
from footfe.imaging import Image
from footfe.mesh.fields import LabelField, _multilinear


def test_multilinear_matches_map_coordinates_including_outside():
    rng = np.random.default_rng(0)
    for shape in ((7, 9, 5), (7, 9), (1, 5, 4)):
        a = rng.standard_normal(shape).astype(np.float32)
        idx = rng.uniform(-1, np.array(shape) + 1, (500, len(shape)))
        ref = ndimage.map_coordinates(a.astype(float), idx.T, order=1, mode="nearest")
        np.testing.assert_allclose(_multilinear(a, idx)[0], ref, atol=1e-6)


def test_ball_distance_and_gradient():
    # ball of radius 8 mm on 0.5 mm voxels: phi ~ r - 8, grad ~ radial unit vector
    n = 48
    c = (n - 1) / 2 * 0.5
    x = np.arange(n) * 0.5
    X, Y, Z = np.meshgrid(x, x, x, indexing="ij")
    r = np.sqrt((X - c) ** 2 + (Y - c) ** 2 + (Z - c) ** 2)
    a = np.where(r < 8.0, 2, 0).astype(np.uint8)
    f = LabelField.from_image(Image(a, spacing=(0.5, 0.5, 0.5)), LabelTable.default())
    rng = np.random.default_rng(1)
    d = rng.standard_normal((50, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    rad = rng.uniform(5.0, 9.0, 50)  # inside the label array (the field is clamped beyond it)
    pts = c + d * rad[:, None]
    val, grad = f.phi_grad(["fat"], pts)
    np.testing.assert_allclose(val, rad - 8.0, atol=0.4)  # voxel staircase: < 1 voxel
    # direction radial (its length reaches 2 within half a voxel of the surface, where the
    # EDT difference jumps from -1/2 to +1/2 voxel across one voxel spacing)
    cos = np.sum(grad * d, axis=1) / np.linalg.norm(grad, axis=1)
    assert np.median(cos) > 0.98 and cos.min() > 0.7  # voxel staircase tilts a few
    length = np.linalg.norm(grad, axis=1)
    assert np.all((length > 0.7) & (length < 2.9)) and abs(np.median(length) - 1.0) < 0.1
