"""The patch optimiser (footfe.mesh.untangle) on cells with known validity."""

import felupe as fem
import numpy as np
import pytest

from footfe.mesh.quality import cell_volumes, corner_jacobians, scaled_jacobian
from footfe.mesh.untangle import _sj_energy, point_jacobians, untangle_patch


def _cube(n=4):
    m = fem.Cube(n=n)
    return m.points.copy(), m.cells.copy()


def test_point_jacobians_of_a_box_are_its_half_edges():
    # box a x b x c: dx/dxi = diag(a, b, c) / 2 at every corner and Gauss point
    pts = np.array([[0, 0, 0], [2, 0, 0], [2, 3, 0], [0, 3, 0], [0, 0, 5], [2, 0, 5], [2, 3, 5], [0, 3, 5.0]])
    j = point_jacobians(pts, np.arange(8)[None])
    assert j.shape == (1, 16, 3, 3)
    np.testing.assert_allclose(j[0], np.broadcast_to(np.diag([1.0, 1.5, 2.5]), (16, 3, 3)), atol=1e-14)
    # the 8 Gauss-point determinants integrate the volume exactly (weights 1)
    assert np.linalg.det(j[0, 8:]).sum() == pytest.approx(cell_volumes(pts, np.arange(8)[None])[0])


def test_corner_measure_is_the_verdict_scaled_jacobian():
    rng = np.random.default_rng(3)
    pts, cells = _cube(3)
    inner = np.all((pts > 0.01) & (pts < 0.99), axis=1)
    pts[inner] += 0.15 * rng.standard_normal((inner.sum(), 3))
    a = point_jacobians(pts, cells)[:, :8]
    s = np.linalg.det(a) / np.prod(np.linalg.norm(a, axis=2), axis=-1)
    np.testing.assert_allclose(s, corner_jacobians(pts, cells), atol=1e-12)


def test_energy_gradient_matches_finite_differences():
    rng = np.random.default_rng(0)
    pts, cells = _cube(3)
    pts += 0.12 * rng.standard_normal(pts.shape)
    e, g, _ = _sj_energy(pts, cells, 0.9)
    assert e > 0
    fd = np.zeros_like(pts)
    for i in range(len(pts)):
        for k in range(3):
            d = np.zeros_like(pts)
            d[i, k] = 1e-6
            fd[i, k] = (_sj_energy(pts + d, cells, 0.9)[0] - _sj_energy(pts - d, cells, 0.9)[0]) / 2e-6
    np.testing.assert_allclose(g, fd, atol=1e-5 * np.abs(fd).max())


def test_untangles_a_randomly_folded_block_with_fixed_boundary():
    rng = np.random.default_rng(1)
    pts, cells = _cube(5)
    inner = np.all((pts > 0.01) & (pts < 0.99), axis=1)
    pts[inner] += 0.1 * rng.standard_normal((inner.sum(), 3))
    det0 = np.linalg.det(point_jacobians(pts, cells))
    assert (det0 <= 0).any()  # really tangled
    new = untangle_patch(pts, cells, inner, stop=0.2)
    np.testing.assert_array_equal(new[~inner], pts[~inner])  # boundary untouched
    assert np.linalg.det(point_jacobians(new, cells)).min() > 0
    assert scaled_jacobian(new, cells).min() >= 0.2
    # volume is a boundary quantity: unchanged by moving interior nodes
    assert cell_volumes(new, cells).sum() == pytest.approx(1.0, rel=1e-12)


def test_normal_penalty_keeps_a_surface_node_near_its_plane():
    pts, cells = _cube(3)
    top = np.isclose(pts[:, 2], 1.0) & ~np.isclose(pts[:, 0], 0) & ~np.isclose(pts[:, 0], 1) \
        & ~np.isclose(pts[:, 1], 0) & ~np.isclose(pts[:, 1], 1)
    (i,) = np.flatnonzero(top)
    pts[i] += [0.45, 0.4, 0.0]  # slid along the top face: cells fold
    assert scaled_jacobian(pts, cells).min() < 0.2
    normals = np.zeros_like(pts)
    normals[i] = [0, 0, 1]
    free = np.zeros(len(pts), bool)
    free[i] = True
    new = untangle_patch(pts, cells, free, normals=normals, weights=np.full(len(pts), 1e3), stop=0.2)
    assert scaled_jacobian(new, cells).min() >= 0.2
    assert abs(new[i, 2] - 1.0) < 1e-3  # stayed on the face z = 1


def test_planar_nodes_keep_x_and_bad_free_mask_is_rejected():
    pts, cells = _cube(3)
    pts[13] += [0.3, 0.3, 0.3]
    free = np.zeros(len(pts), bool)
    free[13] = True
    planar = np.zeros(len(pts), bool)
    planar[13] = True
    new = untangle_patch(pts, cells, free, planar=planar)
    assert new[13, 0] == pts[13, 0]
    with pytest.raises(ValueError, match="free"):
        untangle_patch(pts, cells, free[:-1])
