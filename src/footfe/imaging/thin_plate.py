"""The thin-plate spline through control-point displacements (mm): one fit for several
displacement sets, evaluation in chunks, and sampling on a voxel grid.

Used by :meth:`footfe.imaging.warp.DisplacementField.smooth_series_from_nodes` and
:class:`footfe.imaging.spline_deformation.SplineDeformation`; scipy's
:class:`~scipy.interpolate.RBFInterpolator` does the fit and the kernel sums.

Example
-------
>>> import numpy as np
>>> from footfe.imaging.thin_plate import fit, evaluate
>>> X = np.random.default_rng(0).uniform(0.0, 5.0, (10, 3))
>>> s = fit(X, [0.1 * X], "example")
>>> bool(np.allclose(evaluate(s, X), 0.1 * X))
True
"""

from __future__ import annotations

import numpy as np

from .image import Image

__all__ = ["evaluate", "fit", "grid_values"]


def fit(X, displacements, what: str):
    """The thin-plate spline (:class:`scipy.interpolate.RBFInterpolator`) through every
    displacement set of ``displacements`` (a sequence of (n, 3), mm) at the points ``X``
    (n >= 5, 3), mm, as one interpolator whose columns are the sets' components: the
    kernel matrix is factorised, and built at evaluation points, once for all sets (each
    set's columns come out as from its own interpolator up to round-off, and the cost of an
    evaluation hardly grows with the columns: the kernel, not the product, dominates); ``what`` names the caller in errors."""
    from scipy.interpolate import RBFInterpolator

    if X.ndim != 2 or X.shape[1] != 3 or len(X) < 5:
        raise ValueError(f"{what}: need (n >= 5, 3) points in mm, got {X.shape}")
    us = [np.asarray(u, dtype=float) for u in displacements]
    if not us:
        raise ValueError(f"{what}: no displacement set given")
    for i, u in enumerate(us):
        if u.shape != X.shape:
            raise ValueError(f"{what}: displacements[{i}] {u.shape} do not match points {X.shape}")
    return RBFInterpolator(X, np.concatenate(us, axis=1), kernel="thin_plate_spline")


def evaluate(spline, points, chunk: int = 50_000, columns: slice = slice(None)) -> np.ndarray:
    """``spline`` at ``points`` (n, 3) in chunks (its kernel matrix is chunk x centres);
    ``columns`` of its value."""
    if len(points) == 0:
        return np.zeros((0, 3))
    return np.concatenate([spline(points[k:k + chunk])[:, columns] for k in range(0, len(points), chunk)])


def grid_values(spline, X, spacing: float, margin: float, chunk: int = 50_000) -> tuple[Image, np.ndarray]:
    """``spline`` (:func:`fit`) sampled on one grid of ``spacing`` mm reaching ``margin`` mm
    beyond the points ``X``: the grid (an :class:`Image` of zeros) and the values
    (n_voxels, columns) at its voxel centres (C order)."""
    if not spacing > 0:
        raise ValueError(f"DisplacementField.smooth_series_from_nodes: spacing must be > 0 mm, got {spacing!r}")
    lo = X.min(axis=0) - margin
    n = np.maximum(2, np.ceil((X.max(axis=0) + margin - lo) / spacing).astype(int) + 1)
    grid = Image(np.zeros(tuple(n), dtype=np.uint8), (spacing,) * 3, tuple(lo))
    G = grid.index_to_physical(np.indices(grid.shape).reshape(3, -1).T)
    return grid, evaluate(spline, G, chunk)
