"""Cubic B-spline interpolation of an image, with its exact gradient (mm).

A sampled image of a band-limited signal (an MRI, limited by its point spread; a
segmentation smoothed on the voxel scale) is reconstructed far better by the cubic
B-spline interpolant than by trilinear interpolation: the interpolation error falls from
``O(h^2 |I''|)`` to ``O(h^4 |I''''|)``, and its gradient is continuous (trilinear
interpolation's gradient jumps on every voxel face). The interpolant is
``I(x) = sum_k c_k beta3(idx(x) - k)`` with the coefficients ``c`` from
:func:`scipy.ndimage.spline_filter` (the interpolant passes through every voxel value);
beyond the image the edge values are continued (as :func:`footfe.imaging.sample` clamps).

Example
-------
>>> import numpy as np
>>> from footfe.imaging import Image
>>> from footfe.imaging.bspline import BSplineImage
>>> x = np.arange(12.0)
>>> img = Image(np.broadcast_to((x**3)[:, None, None], (12, 6, 6)).copy(), spacing=(0.5, 1.0, 1.0))
>>> v, g = BSplineImage(img).values_and_gradients([[2.25, 2.0, 2.0]])   # index 4.5 -> 91.125
>>> round(float(v[0]), 1), round(float(g[0, 0]), 0), abs(float(g[0, 1])) < 1e-9  # d/dx = 3 * 4.5^2 / 0.5
(91.1, 122.0, True)
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from .image import Image

#: Voxels of edge continuation around the coefficients (the cubic stencil reaches 2).
_PAD = 4


def _weights(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cubic B-spline weights (4, ...) of the stencil offsets -1, 0, 1, 2 at fractions ``t``
    in [0, 1), and their derivatives."""
    w = np.stack([(1 - t) ** 3, 3 * t**3 - 6 * t**2 + 4, -3 * t**3 + 3 * t**2 + 3 * t + 1, t**3]) / 6.0
    d = np.stack([-(1 - t) ** 2 / 2, 1.5 * t**2 - 2 * t, -1.5 * t**2 + t + 0.5, t**2 / 2])
    return w, d


class BSplineImage:
    """The cubic B-spline interpolant of ``image`` (coefficients computed once).

    Parameters
    ----------
    image : Image
        Scalar image (any intensity units; the grid's spacing / origin / direction in mm).
    components : sequence of (ni, nj, nk) arrays, optional
        Several scalar fields on ``image``'s grid (e.g. the three components of a
        displacement field, mm) interpolated together: values (n, c) and gradients
        (n, c, 3), each component bit for bit as its own :class:`BSplineImage` would give
        it, for one stencil computation instead of ``c`` (``image.array`` is then unused).

    >>> import numpy as np
    >>> from footfe.imaging import Image
    >>> grid = Image(np.zeros((8, 8, 8)))
    >>> a, b = np.random.default_rng(0).normal(size=(2, 8, 8, 8))
    >>> P = [[3.3, 4.1, 2.7]]
    >>> v = BSplineImage(grid, components=[a, b]).values(P)
    >>> v.shape, bool(v[0, 1] == BSplineImage(grid.with_array(b)).values(P)[0])
    ((1, 2), True)
    """

    def __init__(self, image: Image, components=None):
        self.image = image
        arrays = [image.array] if components is None else list(components)
        for a in arrays:
            if np.shape(a) != image.shape:
                raise ValueError(f"BSplineImage: a component of shape {np.shape(a)} is not on the image's grid "
                                 f"{image.shape}")
        coefficients = [ndimage.spline_filter(np.pad(np.asarray(a, dtype=float), _PAD, mode="edge"), order=3,
                                              mode="mirror") for a in arrays]
        self.components = None if components is None else len(arrays)
        # one flat table, (points, components): a stencil reads every component with one gather
        self.coefficients = coefficients[0] if components is None else np.stack(coefficients, axis=-1)
        self._flat = self.coefficients.reshape(-1, len(arrays))  # a view

    def _stencil(self, points):
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise ValueError(f"BSplineImage: points must have shape (n, 3) in mm, got {pts.shape}")
        if not np.all(np.isfinite(pts)):
            raise ValueError("BSplineImage: points contain NaN or inf")
        n = np.asarray(self.image.shape)
        idx = np.clip(self.image.physical_to_index(pts), -1.0, n)  # beyond: the continued edge
        base = np.floor(idx).astype(np.int64)
        return base + _PAD - 1, idx - base

    def values(self, points, fill_value: float | None = None) -> np.ndarray:
        """Interpolated values (n,) (or (n, c) with ``components``) at physical ``points``
        (n, 3), mm; with ``fill_value``, points more than half a voxel beyond the outermost
        voxel centres take it (the rule of :func:`footfe.imaging.sample`)."""
        val = self.values_and_gradients(points, gradient=False)[0]
        if fill_value is not None:
            idx = self.image.physical_to_index(np.asarray(points, dtype=float))
            inside = np.all((idx >= -0.5) & (idx <= np.asarray(self.image.shape) - 0.5), axis=1)
            val[~inside] = fill_value
        return val

    def values_and_gradients(self, points, gradient: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
        """Values (n,) and their exact physical gradient (n, 3), per mm (None without
        ``gradient``), at ``points`` (n, 3), mm; with ``components`` (n, c) and (n, c, 3)."""
        lo, t = self._stencil(points)
        w, d = _weights(t)  # (4, n, 3)
        nj, nk = self.coefficients.shape[1], self.coefficients.shape[2]
        base = (lo[:, 0] * nj + lo[:, 1]) * nk + lo[:, 2]
        table = self._flat
        ncomp = table.shape[1]
        val = np.zeros((len(t), ncomp))
        gidx = np.zeros((len(t), ncomp, 3))
        for a in range(4):
            for b in range(4):
                wab = (w[a, :, 0] * w[b, :, 1])[:, None]
                if gradient:
                    dab0 = (d[a, :, 0] * w[b, :, 1])[:, None]
                    dab1 = (w[a, :, 0] * d[b, :, 1])[:, None]
                row = base + (a * nj + b) * nk
                for k in range(4):
                    v = table[row + k]  # (n, ncomp)
                    wk = w[k, :, 2][:, None]
                    val += wab * wk * v
                    if gradient:
                        gidx[:, :, 0] += dab0 * wk * v
                        gidx[:, :, 1] += dab1 * wk * v
                        gidx[:, :, 2] += wab * d[k, :, 2][:, None] * v
        if self.components is None:
            val, gidx = val[:, 0], gidx[:, 0]
        if not gradient:
            return val, None
        # idx = (x - origin) D / s  ->  d idx_k / d x_j = D[j, k] / s_k
        return val, (gidx / np.asarray(self.image.spacing)) @ np.asarray(self.image.direction).T
