"""Sampling an :class:`~footfe.imaging.image.Image` at physical points (mm).

Trilinear (``order=1``), cubic B-spline (``order=3``) or nearest-voxel (``order=0``)
interpolation at arbitrary points,
vectorised with :func:`scipy.ndimage.map_coordinates`. The inverse-identification stage
samples intensities at deformed node positions with it; the warper samples images and
displacement fields with it.

Points up to half a voxel beyond the outermost voxel centres take the value of the edge
voxel (the voxel's own extent); points farther outside get ``fill_value``.

Example
-------
>>> import numpy as np
>>> from footfe.imaging import Image, sample
>>> img = Image(np.arange(8.0).reshape(2, 2, 2), spacing=(2.0, 2.0, 2.0))
>>> sample(img, [[1.0, 0.0, 0.0], [0.0, 0.0, 0.0], [50.0, 0.0, 0.0]], fill_value=-1).tolist()
[2.0, 0.0, -1.0]
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from .image import Image


def sample(image: Image, points, order: int = 1, fill_value: float = 0.0) -> np.ndarray:
    """Values of ``image`` at physical ``points`` (n, 3) in mm.

    Parameters
    ----------
    image : Image
        Scalar image or label volume.
    points : (n, 3) array_like
        Physical positions in mm (the image's world frame).
    order : {0, 1, 3}
        0 = nearest voxel (use for label volumes), 1 = trilinear, 3 = cubic B-spline
        (interpolating; resampling a smooth image moves it without the trilinear blur that
        varies with the sub-voxel offset).
    fill_value : float
        Value for points more than half a voxel outside the image.

    Returns
    -------
    (n,) ndarray
        Float values for ``order`` 1 and 3; the image's dtype for ``order=0``.

    >>> img = Image(np.tile(np.sin(np.arange(16.0) / 2)[:, None, None], (1, 2, 2)))  # sin(3.75) = -0.572
    >>> sample(img, [[7.5, 0, 0]], order=3).round(2).tolist(), sample(img, [[7.5, 0, 0]]).round(2).tolist()
    ([-0.57], [-0.55])
    """
    if order not in (0, 1, 3):
        raise ValueError(f"sample: order must be 0 (nearest), 1 (trilinear) or 3 (cubic), got {order!r}")
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"sample: points must have shape (n, 3) in mm, got {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise ValueError("sample: points contain NaN or inf")
    idx = image.physical_to_index(pts)
    n = np.asarray(image.shape)
    inside = np.all((idx >= -0.5) & (idx <= n - 0.5), axis=1)
    arr = image.array
    if order == 0:
        ii = np.clip(np.rint(idx).astype(np.int64), 0, n - 1)
        out = arr[ii[:, 0], ii[:, 1], ii[:, 2]].copy()
        out[~inside] = fill_value
        return out
    if order == 3:  # one cubic interpolant in footfe: the cached one with exact gradients
        from .bspline import BSplineImage

        return BSplineImage(image).values(pts, fill_value=fill_value)
    data = arr if np.issubdtype(arr.dtype, np.floating) else arr.astype(float)
    vals = ndimage.map_coordinates(data, idx.T, order=1, mode="nearest", prefilter=False)
    vals = vals.astype(float)
    vals[~inside] = fill_value
    return vals
