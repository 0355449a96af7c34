"""Backward warping against closed-form inverse maps; trilinear sampling against scipy."""

import numpy as np
import pytest
from scipy.interpolate import RegularGridInterpolator

from footfe.imaging import DisplacementField, Image, sample, warp_image


def _grid(n=(30, 26, 22), spacing=(1.0, 1.2, 1.5), origin=(-15.0, -14.0, -16.0)):
    return Image(np.zeros(n), spacing=spacing, origin=origin)


def _linear_image(grid):
    """f(X) = a.X + b: trilinear interpolation reproduces it exactly."""
    a = np.array([0.7, -0.4, 1.3])
    X = grid.index_to_physical(np.indices(grid.shape).reshape(3, -1).T)
    return grid.with_array((X @ a + 5.0).reshape(grid.shape)), (lambda P: P @ a + 5.0)


def _check_warp(field, exact_inverse, atol):
    grid = _grid()
    ref, f = _linear_image(grid)
    out = warp_image(ref, field, fill_value=np.nan)
    x = grid.index_to_physical(np.indices(grid.shape).reshape(3, -1).T)
    X = exact_inverse(x)
    # compare where the exact reference point lies well inside the reference image
    idx = grid.physical_to_index(X)
    ok = np.all((idx >= 1) & (idx <= np.array(grid.shape) - 2), axis=1)
    assert ok.mean() > 0.3
    err = np.abs(out.array.ravel()[ok] - f(X[ok]))
    assert err.max() <= atol, err.max()
    Xn, res = field.inverse_map(x[ok])
    assert res < 1e-5
    return np.abs(Xn - X[ok]).max()


def test_translation_is_exact():
    t = np.array([2.3, -1.7, 0.9])
    field = DisplacementField.from_function(lambda X: np.tile(t, (len(X), 1)), _grid())
    assert _check_warp(field, lambda x: x - t, 1e-9) < 1e-9


def test_rotation_is_exact():
    th = np.radians(12.0)
    R = np.array([[np.cos(th), -np.sin(th), 0], [np.sin(th), np.cos(th), 0], [0, 0, 1.0]])
    c = np.array([1.0, -2.0, 0.5])
    field = DisplacementField.from_function(lambda X: (X - c) @ R.T + c - X, _grid())
    assert _check_warp(field, lambda x: (x - c) @ R + c, 1e-6) < 1e-6


def test_affine_stretch_is_exact():
    F = np.array([[1.12, 0.05, 0.0], [0.0, 0.93, 0.04], [0.02, 0.0, 1.05]])
    b = np.array([0.5, 0.0, -1.0])
    field = DisplacementField.from_function(lambda X: X @ F.T + b - X, _grid())
    Finv = np.linalg.inv(F)
    assert _check_warp(field, lambda x: (x - b) @ Finv.T, 1e-6) < 1e-6


def _nonaffine(a=0.004, amp=1.5, k=2 * np.pi / 25.0):
    """u = (a X^2, 0, amp sin(k X)): x = X + a X^2 inverts in closed form."""
    def u(X):
        return np.column_stack([a * X[:, 0] ** 2, np.zeros(len(X)), amp * np.sin(k * X[:, 0])])

    def inv(x):
        X0 = (-1.0 + np.sqrt(1.0 + 4.0 * a * x[:, 0])) / (2.0 * a)
        return np.column_stack([X0, x[:, 1], x[:, 2] - amp * np.sin(k * X0)])

    return u, inv


def test_smooth_nonaffine_field_to_interpolation_error():
    """Error is the trilinear interpolation error of the field: O(h^2), ~4x smaller at h/2."""
    u, inv = _nonaffine()
    errs = []
    for h in (1.0, 0.5):
        n = (int(30 / h), 4, int(22 / h))
        g = Image(np.zeros(n), spacing=(h, 1.0, h), origin=(-15.0, -2.0, -16.0))
        field = DisplacementField.from_function(u, g)
        x = np.column_stack([np.linspace(-10, 10, 400), np.zeros(400), np.linspace(-5, 5, 400)])
        Xn, res = field.inverse_map(x)
        assert res < 1e-5
        errs.append(np.abs(Xn - inv(x)).max())
    # bound: h^2/8 * max|u''| (max|u''| = amp k^2 ~ 0.095 mm/mm^2) -> 0.012 mm at h = 1 mm
    assert errs[0] < 0.0125
    assert 3.0 < errs[0] / errs[1] < 5.0
    # and the warped image follows, to the same error times |grad f|
    _check_warp(DisplacementField.from_function(u, _grid()), inv, 0.0125 * 1.6 * 1.5)


def test_field_from_mesh_nodes_is_exact_for_affine():
    rng = np.random.default_rng(0)
    nodes = np.array(np.meshgrid(*[np.linspace(-12, 12, 7)] * 3, indexing="ij")).reshape(3, -1).T
    nodes = nodes + rng.normal(0, 0.3, nodes.shape)
    F = np.array([[1.0, 0.08, 0.0], [0.0, 1.0, 0.0], [0.0, -0.05, 0.9]])
    u = nodes @ F.T - nodes
    field = DisplacementField.from_mesh(nodes, u, spacing=1.0, margin=2.0)
    inner = rng.uniform(-9, 9, (500, 3))
    assert np.allclose(field.at(inner), inner @ F.T - inner, atol=1e-9)
    Xn, res = field.inverse_map(inner @ F.T)
    assert np.allclose(Xn, inner, atol=1e-6)


def test_labels_warp_nearest_keeps_values():
    g = _grid()
    lab = g.with_array(np.zeros(g.shape, dtype=np.uint8))
    lab.array[10:20, 8:18, 5:15] = 12
    field = DisplacementField.from_function(lambda X: np.tile([3.0, 0, 0], (len(X), 1)), g)
    out = warp_image(lab, field, order=0)
    assert out.array.dtype == np.uint8
    assert set(np.unique(out.array).tolist()) == {0, 12}
    assert out.array.sum() == lab.array.sum()
    assert np.array_equal(out.array[13:23], lab.array[10:20])


def test_divergent_field_warns():
    g = _grid(n=(10, 10, 10), spacing=(1, 1, 1), origin=(0, 0, 0))
    # |du/dX| up to 3: the map folds and the fixed-point iteration cannot converge
    field = DisplacementField.from_function(
        lambda X: np.column_stack([2.5 * np.sin(1.2 * X[:, 0]), 0 * X[:, 1], 0 * X[:, 2]]), g)
    with pytest.warns(RuntimeWarning, match="residual"):
        warp_image(g, field, max_iter=20)


def test_sample_matches_scipy_interpolator():
    rng = np.random.default_rng(4)
    img = Image(rng.normal(size=(9, 8, 7)), spacing=(0.5, 0.7, 2.0), origin=(3.0, -1.0, 2.0))
    axes = [img.origin[a] + np.arange(img.shape[a]) * img.spacing[a] for a in range(3)]
    ref = RegularGridInterpolator(axes, img.array, method="linear")
    nearest = RegularGridInterpolator(axes, img.array, method="nearest")
    pts = np.column_stack([rng.uniform(ax[0], ax[-1], 300) for ax in axes])
    assert np.allclose(sample(img, pts), ref(pts), atol=1e-12)
    assert np.allclose(img.sample(pts, order=0), nearest(pts))
    far = np.array([[100.0, 0.0, 0.0]])
    assert np.isnan(sample(img, far, fill_value=np.nan))[0]
    with pytest.raises(ValueError, match="shape"):
        sample(img, np.zeros((3, 2)))


def _hex_lattice(n=(6, 5, 4), h=4.0):
    """Structured hexahedra (VTK order) on a lattice, node positions bent non-affinely."""
    ii, jj, kk = np.meshgrid(*[np.arange(m + 1) for m in n], indexing="ij")
    P = np.column_stack([ii.ravel(), jj.ravel(), kk.ravel()]) * h
    P = P + np.column_stack([0.6 * np.sin(P[:, 1] / 5.0), 0.5 * np.cos(P[:, 0] / 7.0), 0.3 * np.sin(P[:, 0] / 4.0)])
    idx = np.arange(P.shape[0]).reshape(ii.shape)
    c = []
    for i in range(n[0]):
        for j in range(n[1]):
            for k in range(n[2]):
                c.append([idx[i, j, k], idx[i + 1, j, k], idx[i + 1, j + 1, k], idx[i, j + 1, k],
                          idx[i, j, k + 1], idx[i + 1, j, k + 1], idx[i + 1, j + 1, k + 1], idx[i, j + 1, k + 1]])
    return P, np.array(c)


def test_field_from_hex_mesh_is_the_fe_interpolation():
    """Affine nodal displacements on distorted hexahedra: exact everywhere inside; the
    grid points found inside cover the mesh volume."""
    from footfe.mesh.quality import cell_volumes

    P, cells = _hex_lattice()
    F = np.array([[1.05, 0.1, 0.0], [0.0, 0.97, 0.03], [0.02, 0.0, 0.9]])
    b = np.array([0.3, -0.2, 0.1])
    u = P @ F.T + b - P
    g = Image(np.zeros((60, 50, 40), np.uint8), spacing=(0.5, 0.5, 0.5), origin=(-2.0, -2.0, -2.0))
    field = DisplacementField.from_mesh(P, u, cells=cells, grid=g)
    from footfe.imaging.warp import _locate_hex

    where, _, w = _locate_hex(P, cells, g)
    assert np.allclose(w.sum(axis=1), 1.0)
    X = g.index_to_physical(np.column_stack(np.unravel_index(where, g.shape)))
    assert np.allclose(field.vectors.reshape(-1, 3)[where], X @ F.T + b - X, atol=1e-9)
    vol = len(where) * 0.125
    assert vol == pytest.approx(cell_volumes(P, cells, "hexahedron").sum(), rel=0.03)
    # a warp with it inverts the affine map exactly inside
    rng = np.random.default_rng(1)
    Xin = X[rng.choice(len(X), 300)]
    Xn, res = field.inverse_map(Xin @ F.T + b)
    inner = np.all((Xn > 1) & (Xn < P.max(axis=0) - 1), axis=1)
    assert np.allclose(Xn[inner], Xin[inner], atol=1e-6)


def test_field_from_hex_mesh_nonaffine_converges():
    """A smooth field sampled at the nodes: the FE interpolation error is O(h^2)."""
    errs = []
    for n, h in (((6, 5, 4), 4.0), ((12, 10, 8), 2.0)):
        P, cells = _hex_lattice(n, h)
        f = lambda X: np.column_stack([0.01 * X[:, 0] ** 2, np.sin(X[:, 1] / 6.0), 0.0 * X[:, 2]])
        g = Image(np.zeros((40, 30, 24), np.uint8), spacing=(0.5, 0.5, 0.5), origin=(4.0, 4.0, 2.0))
        field = DisplacementField.from_mesh(P, f(P), cells=cells, grid=g)
        X = g.index_to_physical(np.indices(g.shape).reshape(3, -1).T)
        errs.append(np.abs(field.vectors.reshape(-1, 3) - f(X)).max())
    assert errs[0] / errs[1] > 3.0


def test_field_on_a_voxel_grid_round_trips_through_component_images(tmp_path):
    from footfe.imaging import read_image, write_image

    g = _grid(n=(8, 7, 6))
    field = DisplacementField.from_function(lambda X: 0.1 * X[:, [1, 2, 0]], g)
    paths = [write_image(c, tmp_path / f"u{i}.nii.gz") for i, c in enumerate(field.component_images())]
    back = DisplacementField.from_images(*[read_image(p) for p in paths])
    assert np.allclose(back.vectors, field.vectors) and np.allclose(back.origin, field.origin)
    other = Image(np.zeros((8, 7, 5)))
    with pytest.raises(ValueError, match="uy"):
        DisplacementField.from_images(read_image(paths[0]), other, read_image(paths[2]))


def test_mesh_deformation_inverts_a_kinked_fe_field_exactly():
    """Two stacked hexahedra compressed by 30 % (lower) and 5 % (upper) in z: the FE map is
    piecewise affine with a kink at z = 4.5 (between the 1 mm field grid's points);
    MeshDeformation's pre-images equal the closed-form inverse inside the deformed mesh,
    where the grid field's inverse is off near the kink."""
    from footfe.imaging.warp import MeshDeformation

    X = np.array([[i, j, k] for k in (0.0, 4.5, 8.0) for j in (0.0, 4.0) for i in (0.0, 4.0)])
    cells = np.array([[0, 1, 3, 2, 4, 5, 7, 6], [4, 5, 7, 6, 8, 9, 11, 10]])
    z = X[:, 2]
    zd = np.where(z <= 4.5, 0.7 * z, 3.15 + 0.95 * (z - 4.5))  # deformed z of the nodes
    u = np.zeros_like(X)
    u[:, 2] = zd - z
    grid = Image(np.zeros((4, 4, 14)), (1.0, 1.0, 0.5), (0.5, 0.5, 0.3))
    m = MeshDeformation(X, u, cells)
    pre, _ = m.preimages(grid)
    x = grid.index_to_physical(np.indices(grid.shape).reshape(3, -1).T)
    inside = x[:, 2] <= 3.15 + 0.95 * 3.5
    exact = x[:, 2] / 0.7
    upper = x[:, 2] > 3.15
    exact[upper] = 4.5 + (x[upper, 2] - 3.15) / 0.95
    np.testing.assert_allclose(pre[inside, 2], exact[inside], atol=1e-9)
    np.testing.assert_allclose(pre[inside, :2], x[inside, :2], atol=1e-9)
    grid_inverse, _ = m.field.inverse_map(x[inside])
    assert np.abs(grid_inverse[:, 2] - exact[inside]).max() > 0.02  # what the exact map avoids
    # warp_image with it: a ramp image I = Z reads the exact pre-image's z
    ref = Image(np.broadcast_to(np.arange(12.0)[None, None, :], (6, 6, 12)).copy(), origin=(0.0, 0.0, 0.0))
    out = warp_image(ref, m, output_grid=grid)
    np.testing.assert_allclose(out.array.reshape(-1)[inside], exact[inside], atol=1e-9)


def test_spline_deformation_maps_the_deformed_control_points_back_exactly():
    """The thin-plate spline passes through every control point's displacement, so the
    pre-image of a deformed control point is the point itself; the spline's 2 mm grid copy
    misses it where the field bends on the grid's scale, SplineDeformation does not."""
    from footfe.imaging.spline_deformation import SplineDeformation

    rng = np.random.default_rng(4)
    X = rng.uniform(0.0, 12.0, (60, 3))
    u = 0.15 * np.sin(1.5 * X[:, [1, 2, 0]])
    coarse = SplineDeformation(X, u, spacing=2.0, exact=False, inverse="trilinear")
    exact = SplineDeformation(X, u, spacing=2.0, exact=True, indicator_mm=1e-5, refine_tol_mm=1e-8, max_refine=60,
                              inverse="trilinear")
    off = np.abs(coarse.inverse_map(X + u)[0] - X).max()
    P, res = exact.inverse_map(X + u)
    assert off > 1e-2
    np.testing.assert_allclose(P, X, atol=1e-6)
    assert res < 1e-3 and 0 < exact.refined <= len(X)
    # without refinement it is the grid copy's own fixed point
    np.testing.assert_allclose(coarse.inverse_map(X + u)[0], coarse.field.inverse_map(X + u)[0], atol=0)
    # the cubic recipe: the cubic copy alone is closer than the trilinear one; its exact
    # Newton steps at the flagged points bring them back to the points themselves
    cubic_only = np.abs(SplineDeformation(X, u, spacing=2.0, exact=False).inverse_map(X + u)[0] - X).max()
    cubic = SplineDeformation(X, u, spacing=2.0, indicator_mm=1e-5, exact_steps=4)
    P, res = cubic.inverse_map(X + u)
    assert 1e-4 < cubic_only < off, (cubic_only, off)  # 0.097 vs 0.126 mm: a field bent on 4 mm
    np.testing.assert_allclose(P, X, atol=1e-6)
    assert 0 < cubic.refined <= len(X)
    with pytest.raises(ValueError, match="inverse"):
        SplineDeformation(X, u, inverse="nearest")
    with pytest.raises(ValueError, match="indicator_mm"):
        SplineDeformation(X, u, indicator_mm=0.0)


def test_cubic_warp_of_a_smooth_image_beats_trilinear_against_the_closed_form():
    """A smooth image shifted by a non-integer translation: out(x) = f(x - t); the cubic
    B-spline rendering is far closer to the closed form than the trilinear one."""
    grid = Image(np.zeros((30, 26, 22)), spacing=(1.0, 1.0, 1.0), origin=(0.0, 0.0, 0.0))
    X = grid.index_to_physical(np.indices(grid.shape).reshape(3, -1).T)

    def f(P):
        return np.sin(0.6 * P[:, 0]) * np.cos(0.5 * P[:, 1]) + np.sin(0.4 * P[:, 2])

    ref = grid.with_array(f(X).reshape(grid.shape))
    t = np.array([0.37, -0.21, 0.55])
    shift = DisplacementField.from_function(lambda P: np.tile(t, (len(P), 1)), grid)
    inner = np.all((X > 4.0) & (X < np.array(grid.shape) - 5.0), axis=1)
    err = {o: np.abs(warp_image(ref, shift, order=o).array.reshape(-1) - f(X - t))[inner].max() for o in (1, 3)}
    assert err[3] < 0.1 * err[1], err
    with pytest.raises(ValueError, match="order"):
        warp_image(ref, shift, order=2)


def test_spline_series_equals_one_spline_per_level_to_round_off():
    """SplineDeformation.series (one thin-plate fit and one grid copy for every level) warps
    as one SplineDeformation per level, to round-off (the kernel solve and products with 6
    columns instead of 3: ~1e-14 of the image's range measured; the criterion is 1e-10): a
    small twin-like field, a bone-like cluster of control points moving rigidly next to
    soft points, so that the refinement runs."""
    from footfe.imaging.spline_deformation import SplineDeformation

    rng = np.random.default_rng(5)
    X = np.concatenate([rng.uniform(0.0, 14.0, (50, 3)), rng.uniform(5.0, 8.0, (20, 3))])
    levels = []
    for a in (0.5, 1.0):
        u = a * 0.2 * np.sin(1.2 * X[:, [1, 2, 0]])
        u[50:] = a * np.array([0.1, -0.2, 0.4])  # the cluster: a rigid shift
        levels.append(u)
    grid = Image(np.zeros((16, 15, 14)), spacing=(1.0, 1.0, 1.0), origin=(-1.0, -0.5, -1.0))
    img = grid.with_array(np.sin(0.4 * np.indices(grid.shape).sum(axis=0)))
    series = SplineDeformation.series(X, levels, spacing=2.0)
    for s, u in zip(series, levels):
        one = SplineDeformation(X, u, spacing=2.0)
        np.testing.assert_allclose(s.field.vectors, one.field.vectors, rtol=0, atol=1e-12)
        a, b = warp_image(img, s, order=3), warp_image(img, one, order=3)
        assert one.refined > 100 and s.refined == one.refined
        assert np.abs(a.array - b.array).max() <= 1e-10 * np.ptp(b.array)


def test_warp_series_maps_each_grid_once_and_equals_warp_image():
    """warp_series computes a field's pre-images once for the images of one grid; the
    images are those of warp_image, one by one."""
    from footfe.imaging import warp_series

    grid = _grid()
    ref, _ = _linear_image(grid)
    labels = grid.with_array((ref.array > 5.0).astype(np.uint8))
    field = DisplacementField.from_function(lambda X: 0.05 * np.sin(0.2 * X[:, [1, 2, 0]]), grid)
    calls = []
    inverse = field.inverse_map
    field.inverse_map = lambda x, **kw: calls.append(len(x)) or inverse(x, **kw)
    (out,) = warp_series({"mri": ref, "labels": labels}, [field])
    assert calls == [grid.array.size]
    assert np.array_equal(out["mri"].array, warp_image(ref, field).array)
    assert np.array_equal(out["labels"].array, warp_image(labels, field, order=0).array)
    assert out["labels"].array.dtype == np.uint8


def test_axis_aligned_index_conversion_equals_the_general_product():
    """The identity-direction shortcut of Image.physical_to_index / index_to_physical
    gives the general formula's numbers bit for bit."""
    grid = _grid()
    P = np.random.default_rng(2).uniform(-20.0, 20.0, (1000, 3))
    s, o = np.asarray(grid.spacing), np.asarray(grid.origin)
    assert np.array_equal(grid.physical_to_index(P), (P - o) @ np.eye(3) / s)
    assert np.array_equal(grid.index_to_physical(P), P * s @ np.eye(3).T + o)
