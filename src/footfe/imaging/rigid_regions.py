"""A deformation that moves labelled regions of the reference image rigidly (units mm).

A smooth deformation through control points (e.g. the thin-plate
:class:`~footfe.imaging.spline_deformation.SplineDeformation`) is rigid only *at* the
points a bone carries: between them, and out to the bone's surface, it bends with the
tissue around it. In a scan a bone moves rigidly all the way to its surface.
:class:`RigidRegions` keeps a base deformation for the voxels outside the moved regions
and gives every voxel inside a moved region (a labelled region of the reference label
image, carried by its rigid motion) its exact rigid pre-image. Both are pre-image maps
for :func:`~footfe.imaging.warp.warp_image`, so a label volume and an intensity image
warped with one :class:`RigidRegions` agree voxel for voxel, and the warped region equals
the reference region moved rigidly, up to the output grid's sampling.

A voxel of the output grid takes a region's rigid pre-image when that pre-image lies in
the region (nearest voxel of ``labels``), and also when its base pre-image does: the
base map's departure from the rigid motion at the region's surface would otherwise leave
a layer of the region outside its rigid image; that voxel reads what lies next to the
region, carried with it. So a warped label volume holds each region exactly where its
rigid motion puts it. Where two moved regions claim a voxel, the later label in
``motions`` wins; the base map is kept everywhere else.

Example
-------
A 4 x 4 x 4 mm block (label 7) shifted by 1 mm in x while the base field moves
everything by 0.3 mm: the block lands one voxel on, exactly, and a voxel read inside it
is the reference's value 1 mm back.

>>> import numpy as np
>>> from footfe.imaging import Image
>>> from footfe.imaging.warp import DisplacementField, warp_image
>>> labels = Image(np.zeros((16, 16, 8), dtype=np.uint8))
>>> labels.array[6:10, 6:10, 2:6] = 7
>>> base = DisplacementField.from_function(lambda X: np.tile([0.3, 0.0, 0.0], (len(X), 1)), labels)
>>> moved = RigidRegions(base, labels, {7: (np.eye(3), [1.0, 0.0, 0.0])})
>>> out = warp_image(labels, moved, order=0)
>>> bool(np.array_equal(out.array == 7, np.roll(labels.array == 7, 1, axis=0))), moved.moved
(True, 80)
>>> ramp = Image(np.broadcast_to(np.arange(16.0)[:, None, None] ** 2, (16, 16, 8)).copy())
>>> round(float(warp_image(ramp, moved).array[8, 7, 3]), 9), round(float(warp_image(ramp, base).array[11, 7, 3]), 9)
(49.0, 114.7)
"""

from __future__ import annotations

import numpy as np

from .image import Image
from .sample import sample

__all__ = ["RigidRegions"]


class RigidRegions:
    """``base`` outside, each region of ``labels`` moved rigidly (module docstring).

    Parameters
    ----------
    base : DisplacementField, MeshDeformation or SplineDeformation
        The deformation outside the moved regions (anything :func:`warp_image` accepts).
    labels : Image
        Integer label volume of the reference configuration (mm grid).
    motions : dict label -> (R, t)
        Each region's rigid motion ``x = R X + t``: ``R`` a (3, 3) rotation matrix or a (3,)
        rotation vector (rad), ``t`` (3,) mm. Labels absent from ``labels`` move nothing.
    """

    def __init__(self, base, labels: Image, motions: dict):
        from scipy.spatial.transform import Rotation

        self.base, self.labels = base, labels
        self.motions = {}
        for lab, (R, t) in motions.items():
            R = np.asarray(R, dtype=float)
            R = Rotation.from_rotvec(R).as_matrix() if R.shape == (3,) else R
            if R.shape != (3, 3) or not np.allclose(R @ R.T, np.eye(3), atol=1e-9):
                raise ValueError(f"RigidRegions: label {lab}: R must be a rotation (3, 3) or a rotation vector (3,)")
            self.motions[int(lab)] = (R, np.asarray(t, dtype=float).reshape(3))
        self.moved = 0  # voxels given their rigid pre-image by the last preimages()
        self._cached = None

    def preimages(self, grid: Image, max_iter: int = 100, tol: float = 1e-6) -> tuple[np.ndarray, float]:
        """Reference points (n_voxels, 3) of the voxel centres of ``grid`` (flat, C order)
        and the largest residual (mm) of the base map (the rigid pre-images are exact)."""
        from .warp import preimages

        key = (grid.shape, tuple(grid.spacing), tuple(grid.origin), max_iter, tol)
        if self._cached is not None and self._cached[0] == key:  # warp_series: several images, one grid
            return self._cached[1]
        X0, res = preimages(self.base, grid, max_iter, tol)
        X = np.array(X0, dtype=float)
        at0 = np.asarray(sample(self.labels, X0, order=0, fill_value=0))
        x = grid.index_to_physical(np.indices(grid.shape).reshape(3, -1).T)
        self.moved = 0
        for lab, (R, t) in self.motions.items():
            Xr = (x - t) @ R  # R^T (x - t), row by row
            inside = np.asarray(sample(self.labels, Xr, order=0, fill_value=0)) == lab
            inside |= at0 == lab
            X[inside] = Xr[inside]
            self.moved += int(inside.sum())
        self._cached = (key, (X, res))
        return X, res
