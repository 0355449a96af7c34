"""The intensity objective (Eq. 3.3), its exact derivative, exclusions, and E_u."""

import doctest

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from footfe.imaging import DisplacementField, Image, sample
from footfe.inverse import objective
from footfe.inverse.objective import (IntensityObjective, displacement_objective, sample_with_gradient,
                                      toe_node_mask)
from footfe.mesh.core import FootMesh
from footfe.phantom import Forefoot
from footfe.imaging.warp import warp_image
from footfe.phantom.images import phantom_images


def _image(seed=0):
    """A random image on an anisotropic, rotated grid (mm)."""
    rng = np.random.default_rng(seed)
    D = Rotation.from_rotvec([0.3, -0.2, 0.5]).as_matrix()
    return Image(rng.uniform(0, 100, (7, 6, 5)), spacing=(1.0, 0.7, 2.0), origin=(3.0, -2.0, 1.0), direction=D)


def _points(img, n, rng, lo=-0.5, hi=0.5):
    idx = rng.uniform(lo, np.asarray(img.shape) - 1 + hi, (n, 3))
    return img.index_to_physical(idx)


def test_values_equal_footfe_sample():
    img = _image()
    rng = np.random.default_rng(1)
    X = _points(img, 500, rng, lo=-0.49, hi=0.49)
    v, _ = sample_with_gradient(img, X)
    assert np.allclose(v, sample(img, X, order=1), atol=1e-10)


def test_gradient_equals_central_differences_of_the_interpolant():
    img = _image()
    rng = np.random.default_rng(2)
    X = _points(img, 300, rng, lo=0.05, hi=-0.05)
    _, g = sample_with_gradient(img, X)
    h = 1e-6
    fd = np.column_stack([(sample(img, X + h * e) - sample(img, X - h * e)) / (2 * h) for e in np.eye(3)])
    # points within h of a voxel face would differ (one-sided there): none at this h
    assert np.allclose(g, fd, rtol=1e-6, atol=1e-5)


@pytest.mark.parametrize("order", [1, 3])
def test_drdu_and_jacobian_match_finite_differences(order):
    img = _image(3)
    rng = np.random.default_rng(4)
    X = _points(img, 80, rng, lo=1.0, hi=-1.0)
    obj = IntensityObjective(img, X, [img, img], order=order)
    U = rng.normal(0, 0.3, (2, len(X), 3))  # displacement per unit parameter, two levels
    V = rng.normal(0, 0.3, (2, len(X), 3))
    p = np.array([0.7, -0.4])
    us = lambda p: [p[0] * U[f] + p[1] * V[f] for f in range(2)]  # noqa: E731
    res = obj.evaluate(us(p))
    h = 1e-6
    for f in range(2):
        lv = res.levels[f]
        J = lv.jacobian(np.stack([U[f], V[f]], axis=-1))
        for k in range(2):
            dp = np.zeros(2)
            dp[k] = h
            rp = obj.evaluate(us(p + dp)).levels[f]
            rm = obj.evaluate(us(p - dp)).levels[f]
            both = lv.used & rp.used & rm.used
            fd = (rp.residual - rm.residual) / (2 * h)
            assert np.allclose(J[both[lv.used], k], fd[both], rtol=1e-5, atol=1e-4)
        # dE/du against a directional finite difference of E (per level)
        W = rng.normal(size=X.shape)
        ep = obj.evaluate([u + (h * W if g == f else 0) for g, u in enumerate(us(p))]).levels[f].energy
        em = obj.evaluate([u - (h * W if g == f else 0) for g, u in enumerate(us(p))]).levels[f].energy
        assert np.sum(lv.gradient_u() * W) == pytest.approx((ep - em) / (2 * h), rel=1e-5)


def test_cubic_reading_of_a_translated_smooth_image_leaves_a_far_smaller_residual():
    """I0 = f sampled on a 1 mm grid, I_1 = f(x - t) on the same grid (a smooth image moved
    by t); nodes displaced by exactly t: the residual is interpolation error only, O(h^2)
    read trilinearly, O(h^4) by cubic B-spline."""
    grid = Image(np.zeros((24, 22, 20)))
    G = grid.index_to_physical(np.indices(grid.shape).reshape(3, -1).T)

    def f(P):
        return 100.0 * np.sin(0.7 * P[:, 0]) * np.cos(0.6 * P[:, 1]) + 50.0 * np.sin(0.5 * P[:, 2])

    t = np.array([0.43, -0.31, 0.27])
    I0, I1 = grid.with_array(f(G).reshape(grid.shape)), grid.with_array(f(G - t).reshape(grid.shape))
    X = np.random.default_rng(8).uniform(4.0, 15.0, (200, 3))
    rms = {o: np.sqrt(IntensityObjective(I0, X, [I1], order=o).evaluate([np.tile(t, (len(X), 1))]).energy / len(X))
           for o in (1, 3)}
    assert rms[3] < 0.1 * rms[1], rms
    with pytest.raises(ValueError, match="order"):
        IntensityObjective(I0, X, [I1], order=2)


def test_stacked_jacobian_matches_residuals():
    img = _image(5)
    rng = np.random.default_rng(6)
    X = _points(img, 60, rng, lo=1.0, hi=-1.0)
    obj = IntensityObjective(img, X, [img, img, img])
    U = rng.normal(0, 0.3, (3, len(X), 3, 2))
    us = lambda p: [U[f] @ p for f in range(3)]  # noqa: E731
    p = np.array([0.2, -0.1])
    res = obj.evaluate(us(p))
    J = res.jacobian([U[f] for f in range(3)])
    h = 1e-6
    fd = np.column_stack([(obj.evaluate(us(p + h * e)).residuals() - obj.evaluate(us(p - h * e)).residuals()) / (2 * h)
                          for e in np.eye(2)])
    assert J.shape == (res.residuals().size, 2)
    assert np.allclose(J, fd, rtol=1e-5, atol=1e-4)


def test_outside_and_excluded_nodes_are_left_out_and_counted():
    img = Image(np.ones((10, 10, 10)))  # voxel centres 0..9 mm: imaged region -0.5..9.5 mm
    X = np.array([[1.0, 1, 1], [5.0, 5, 5], [8.5, 5, 5], [20.0, 5, 5], [4.0, 4, 4]])
    obj = IntensityObjective(img, X, [img, img], exclude=[False, False, False, False, True])
    res = obj.evaluate([np.zeros_like(X), np.tile([1.2, 0, 0], (5, 1))])
    assert res.excluded == 1 and res.outside_reference == 1
    assert [lv.outside for lv in res.levels] == [0, 1]  # 8.5 + 1.2 = 9.7 mm leaves the image
    assert res.levels[0].used.tolist() == [True, True, True, False, False]
    assert res.levels[1].used.tolist() == [True, True, False, False, False]
    assert res.residuals().shape == (5,)
    assert "outside the loaded image per level: 0, 1" in res.report()
    with pytest.raises(ValueError, match="one per level"):
        obj.evaluate([np.zeros_like(X)])


def test_toe_node_mask():
    pts = np.array([[x, y, z] for z in (0, 1) for y in (0, 1) for x in (0, 1, 2)], float)
    # two hexes side by side sharing the face x = 1
    def hexa(x0):
        idx = lambda x, y, z: z * 6 + y * 3 + x  # noqa: E731
        return [idx(x0, 0, 0), idx(x0 + 1, 0, 0), idx(x0 + 1, 1, 0), idx(x0, 1, 0),
                idx(x0, 0, 1), idx(x0 + 1, 0, 1), idx(x0 + 1, 1, 1), idx(x0, 1, 1)]
    mesh = FootMesh(pts, np.array([hexa(0), hexa(1)]), tissue=np.array(["fat", "toe"]))
    mask = toe_node_mask(mesh)
    assert np.flatnonzero(mask).tolist() == [2, 5, 8, 11]  # the x = 2 face only


@pytest.fixture(scope="module")
def phantom_case():
    ff = Forefoot()
    imgs = phantom_images(ff, spacing=(2.0, 2.0, 2.0), subvoxel=2.0)
    b = ff.bounds()
    axes = [np.arange(b[0][a] + 2, b[1][a] - 1, 3.0) for a in range(3)]
    nodes = np.array(np.meshgrid(*axes, indexing="ij")).reshape(3, -1).T
    nodes = nodes[ff.label_at(nodes) > 0]
    F = np.array([0.02, 0.01, -0.1])  # u = (F - I) X, a compression
    field = DisplacementField.from_function(lambda X: X * F, imgs["recoloured"])
    loaded = {"recoloured": warp_image(imgs["recoloured"], field)}
    return imgs, nodes, nodes * F, loaded


def test_phantom_objective_is_smallest_at_the_true_displacement(phantom_case):
    """The loaded image comes from footfe's warper; E is lowest near the displacement it used."""
    imgs, nodes, u, loaded = phantom_case
    obj = IntensityObjective(imgs["recoloured"], nodes, [loaded["recoloured"]])
    e = {s: obj.evaluate([s * u]).energy for s in (0.0, 0.5, 0.9, 1.0, 1.1, 1.5)}
    assert min(e, key=e.get) == 1.0, e
    assert e[1.0] < 0.3 * e[0.0]


def test_displacement_objective_gradient():
    grid = Image(np.zeros((6, 6, 6)), spacing=(2.0,) * 3)
    field = DisplacementField.from_function(lambda X: np.sin(X / 5.0), grid)
    rng = np.random.default_rng(5)
    X = rng.uniform(1, 9, (30, 3))
    u = rng.normal(size=X.shape)
    e, r = displacement_objective(X, u, field)
    W = rng.normal(size=X.shape)
    h = 1e-6
    fd = (displacement_objective(X, u + h * W, field)[0] - displacement_objective(X, u - h * W, field)[0]) / (2 * h)
    assert np.sum(2 * r * W) == pytest.approx(fd, rel=1e-6)
    assert e == pytest.approx(np.sum((u - field.at(X)) ** 2))
    ex = np.zeros(len(X), bool)
    ex[:10] = True
    e2, r2 = displacement_objective(X, u, field, exclude=ex)
    assert np.all(r2[:10] == 0) and e2 == pytest.approx(np.sum(r[10:] ** 2))


def test_docstring_examples():
    res = doctest.testmod(objective, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert res.attempted > 0 and res.failed == 0
