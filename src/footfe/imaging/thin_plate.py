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

__all__ = ["evaluate", "fit", "grid_values", "thin"]

#: Entries of the kernel block (evaluation points x centres) formed at once: 2^25 float64
#: = 256 MB, whatever the number of centres (a fixed row count would need 13 GB at 32k
#: centres, the 26k phantom's nodes).
KERNEL_BLOCK = 2 ** 25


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


def evaluate(spline, points, chunk: int | None = None, columns: slice = slice(None)) -> np.ndarray:
    """``spline`` at ``points`` (n, 3) in chunks of ``chunk`` points (its kernel matrix is
    chunk x centres; default: :data:`KERNEL_BLOCK` entries); ``columns`` of its value."""
    if len(points) == 0:
        return np.zeros((0, 3))
    if chunk is None:
        chunk = max(1, KERNEL_BLOCK // max(1, len(spline.y)))
    return np.concatenate([spline(points[k:k + chunk])[:, columns] for k in range(0, len(points), chunk)])


def grid_values(spline, X, spacing: float, margin: float, chunk: int | None = None) -> tuple[Image, np.ndarray]:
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


def thin(points, max_points: int) -> np.ndarray:
    """Indices (sorted) of at most ``max_points`` of ``points`` (n, 3), mm, spread evenly:
    in every cell of a cubic lattice the point nearest the cell's centre, on the finest
    lattice (bisection on its spacing) that keeps at most ``max_points``. All of them
    when there are no more than ``max_points``. A thin-plate fit is a dense solve in the
    number of centres (8 GB of kernel matrix at 32k), so a fine mesh's nodes are thinned
    before they become centres.

    >>> import numpy as np
    >>> P = np.random.default_rng(0).uniform(0.0, 10.0, (1000, 3))
    >>> k = thin(P, 100)
    >>> len(k) <= 100, len(k) > 50, bool(np.all(np.diff(k) > 0))
    (True, True, True)
    >>> len(thin(P, 5000))
    1000
    """
    P = np.asarray(points, dtype=float)
    if max_points < 1:
        raise ValueError(f"thin: max_points must be >= 1, got {max_points}")
    if len(P) <= max_points:
        return np.arange(len(P))
    lo = P.min(axis=0)

    def pick(h):
        cell = np.floor((P - lo) / h).astype(np.int64)
        d = np.linalg.norm(P - lo - (cell + 0.5) * h, axis=1)
        order = np.lexsort((d, cell[:, 2], cell[:, 1], cell[:, 0]))  # by cell, nearest first
        c = cell[order]
        first = np.ones(len(c), bool)
        first[1:] = np.any(c[1:] != c[:-1], axis=1)
        return np.sort(order[first])

    a, b = 0.0, float(np.ptp(P, axis=0).max()) + 1.0  # one cell keeps one point
    best = pick(b)
    for _ in range(40):
        h = 0.5 * (a + b)
        k = pick(h)
        if len(k) <= max_points:
            b, best = h, k
        else:
            a = h
    return best
