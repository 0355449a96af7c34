"""Cubic B-spline image interpolation against scipy, finite differences and convergence
on a smooth closed-form function."""

import numpy as np
import pytest
from scipy import ndimage

from footfe.imaging import Image
from footfe.imaging.bspline import BSplineImage


def _smooth(h):
    """f(x) = sin(0.5 x) cos(0.4 y) + 0.2 z sampled every h mm on a 24 x 20 x 16 mm box."""
    n = (int(round(24 / h)) + 1, int(round(20 / h)) + 1, int(round(16 / h)) + 1)
    img = Image(np.zeros(n), spacing=(h, h, h), origin=(-3.0, 1.0, 2.0))
    X = img.index_to_physical(np.indices(n).reshape(3, -1).T)
    return img.with_array(_f(X).reshape(n))


def _f(X):
    return np.sin(0.5 * X[:, 0]) * np.cos(0.4 * X[:, 1]) + 0.2 * X[:, 2]


def test_values_equal_scipy_cubic_spline_and_pass_through_the_voxels():
    rng = np.random.default_rng(3)
    a = ndimage.gaussian_filter(rng.normal(size=(14, 11, 9)), 1.2)
    img = Image(a, spacing=(0.5, 1.0, 2.0), origin=(1.0, -2.0, 3.0))
    b = BSplineImage(img)
    idx = rng.uniform(2.0, 6.0, (200, 3))
    ref = ndimage.map_coordinates(a, idx.T, order=3, mode="nearest")
    np.testing.assert_allclose(b.values(img.index_to_physical(idx)), ref, atol=1e-6)
    every = np.argwhere(np.ones(a.shape, bool))
    np.testing.assert_allclose(b.values(img.index_to_physical(every)), a.ravel(), atol=1e-12)


def test_gradient_equals_central_differences():
    img = _smooth(1.0)
    b = BSplineImage(img)
    P = np.random.default_rng(0).uniform([0.0, 4.0, 5.0], [18.0, 17.0, 15.0], (100, 3))
    _, g = b.values_and_gradients(P)
    h = 1e-5
    fd = np.stack([(b.values(P + h * e) - b.values(P - h * e)) / (2 * h) for e in np.eye(3)], axis=1)
    np.testing.assert_allclose(g, fd, atol=1e-7)


def test_interpolation_error_falls_as_h4_where_trilinear_falls_as_h2():
    from footfe.imaging import sample

    P = np.random.default_rng(1).uniform([2.0, 5.0, 6.0], [18.0, 17.0, 14.0], (400, 3))
    cubic, linear = [], []
    for h in (1.0, 0.5):
        img = _smooth(h)
        cubic.append(np.abs(BSplineImage(img).values(P) - _f(P)).max())
        linear.append(np.abs(sample(img, P, order=1) - _f(P)).max())
    assert 2.5 < linear[0] / linear[1] < 6.0  # O(h^2)
    assert cubic[0] / cubic[1] > 10.0  # O(h^4)
    assert cubic[0] < 0.1 * linear[0]


def test_fill_value_beyond_half_a_voxel_and_bad_points():
    img = _smooth(1.0)
    b = BSplineImage(img)
    far = img.index_to_physical(np.array([[-0.6, 3.0, 3.0], [-0.4, 3.0, 3.0]]))
    v = b.values(far, fill_value=-1.0)
    assert v[0] == -1.0 and v[1] != -1.0
    with pytest.raises(ValueError, match="shape"):
        b.values(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="NaN"):
        b.values(np.full((1, 3), np.nan))


def test_components_read_together_equal_each_component_alone_bit_for_bit():
    """Three fields interpolated in one stencil pass (the displacement field's components)
    give each component's values and gradients exactly as its own interpolant does, on a
    rotated grid and beyond its edge (the continued edge values)."""
    rng = np.random.default_rng(8)
    c, s = np.cos(0.3), np.sin(0.3)
    grid = Image(np.zeros((12, 10, 9)), spacing=(0.7, 1.1, 1.6), origin=(2.0, -1.0, 0.5),
                 direction=np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]))
    arrays = [ndimage.gaussian_filter(rng.normal(size=grid.shape), 1.0) for _ in range(3)]
    P = grid.index_to_physical(rng.uniform(-3.0, 13.0, (500, 3)))
    both = BSplineImage(grid, components=arrays)
    v, g = both.values_and_gradients(P)
    assert v.shape == (500, 3) and g.shape == (500, 3, 3)
    for k, a in enumerate(arrays):
        vk, gk = BSplineImage(grid.with_array(a)).values_and_gradients(P)
        assert np.array_equal(v[:, k], vk) and np.array_equal(g[:, k], gk)
    assert np.array_equal(both.values(P, fill_value=-1.0)[:, 1], BSplineImage(grid.with_array(arrays[1])).values(
        P, fill_value=-1.0))
    with pytest.raises(ValueError, match="grid"):
        BSplineImage(grid, components=[np.zeros((3, 3, 3))])
