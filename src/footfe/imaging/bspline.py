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
    """

    def __init__(self, image: Image):
        self.image = image
        padded = np.pad(np.asarray(image.array, dtype=float), _PAD, mode="edge")
        self.coefficients = ndimage.spline_filter(padded, order=3, mode="mirror")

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
        """Interpolated values (n,) at physical ``points`` (n, 3), mm; with ``fill_value``,
        points more than half a voxel beyond the outermost voxel centres take it (the rule
        of :func:`footfe.imaging.sample`)."""
        val = self.values_and_gradients(points, gradient=False)[0]
        if fill_value is not None:
            idx = self.image.physical_to_index(np.asarray(points, dtype=float))
            inside = np.all((idx >= -0.5) & (idx <= np.asarray(self.image.shape) - 0.5), axis=1)
            val[~inside] = fill_value
        return val

    def values_and_gradients(self, points, gradient: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
        """Values (n,) and their exact physical gradient (n, 3), per mm (None without
        ``gradient``), at ``points`` (n, 3), mm."""
        lo, t = self._stencil(points)
        w, d = _weights(t)  # (4, n, 3)
        c = self.coefficients
        val = np.zeros(len(t))
        gidx = np.zeros((len(t), 3))
        for a in range(4):
            for b in range(4):
                wab = w[a, :, 0] * w[b, :, 1]
                for k in range(4):
                    v = c[lo[:, 0] + a, lo[:, 1] + b, lo[:, 2] + k]
                    val += wab * w[k, :, 2] * v
                    if gradient:
                        gidx[:, 0] += d[a, :, 0] * w[b, :, 1] * w[k, :, 2] * v
                        gidx[:, 1] += w[a, :, 0] * d[b, :, 1] * w[k, :, 2] * v
                        gidx[:, 2] += wab * d[k, :, 2] * v
        if not gradient:
            return val, None
        # idx = (x - origin) D / s  ->  d idx_k / d x_j = D[j, k] / s_k
        return val, (gidx / np.asarray(self.image.spacing)) @ np.asarray(self.image.direction).T
