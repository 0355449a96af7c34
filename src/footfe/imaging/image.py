"""Images and label volumes on a physical grid (mm).

``Image`` carries a voxel array together with its grid, so that sampling and meshing are
in millimetres whatever the voxel spacing. Array axes are (i, j, k) = the image's index
axes; the physical position of voxel centre ``(i, j, k)`` is
``origin + direction @ (spacing * (i, j, k))`` (the ITK / SimpleITK convention, the same as
a NIfTI affine with ``affine[:3, :3] = direction * spacing`` in the footfe foot frame).

Example
-------
>>> import numpy as np
>>> from footfe.imaging.image import Image
>>> img = Image(np.zeros((4, 5, 6)), spacing=(0.5, 0.5, 2.0), origin=(10.0, 0.0, 0.0))
>>> img.index_to_physical([[1, 2, 3]]).tolist()
[[10.5, 1.0, 6.0]]
>>> img.physical_to_index([[10.5, 1.0, 6.0]]).tolist()
[[1.0, 2.0, 3.0]]
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Image:
    """A 3D scalar image (or label volume) on a physical grid.

    Parameters
    ----------
    array : (ni, nj, nk) ndarray
        Voxel values (intensities, or integer labels for a label volume).
    spacing : (3,) float
        Voxel size in mm along i, j, k.
    origin : (3,) float
        Physical position (mm) of the centre of voxel (0, 0, 0).
    direction : (3, 3) float
        Orthonormal direction cosines; column c is the physical direction of index axis c.
    """

    array: np.ndarray
    spacing: tuple[float, float, float] = (1.0, 1.0, 1.0)
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    direction: np.ndarray = field(default_factory=lambda: np.eye(3))

    def __post_init__(self) -> None:
        self.array = np.asarray(self.array)
        if self.array.ndim != 3:
            raise ValueError(f"image array must be 3-D, got shape {self.array.shape}")
        sp = np.asarray(self.spacing, dtype=float).reshape(-1)
        if sp.shape != (3,) or not np.all(sp > 0) or not np.all(np.isfinite(sp)):
            raise ValueError(f"spacing must be three positive numbers (mm), got {self.spacing!r}")
        self.spacing = tuple(float(s) for s in sp)
        og = np.asarray(self.origin, dtype=float).reshape(-1)
        if og.shape != (3,) or not np.all(np.isfinite(og)):
            raise ValueError(f"origin must be three finite numbers (mm), got {self.origin!r}")
        self.origin = tuple(float(o) for o in og)
        d = np.asarray(self.direction, dtype=float)
        if d.shape != (3, 3) or not np.allclose(d.T @ d, np.eye(3), atol=1e-6):
            raise ValueError("direction must be an orthonormal 3x3 matrix")
        self.direction = d

    @property
    def shape(self) -> tuple[int, int, int]:
        return self.array.shape

    @property
    def affine(self) -> np.ndarray:
        """4x4 index -> physical (mm) matrix."""
        a = np.eye(4)
        a[:3, :3] = self.direction * np.asarray(self.spacing)[None, :]
        a[:3, 3] = self.origin
        return a

    def index_to_physical(self, ijk) -> np.ndarray:
        """(n, 3) continuous voxel indices -> (n, 3) physical points in mm."""
        ijk = np.atleast_2d(np.asarray(ijk, dtype=float))
        if self._axis_aligned():  # x @ I == x exactly: skip the (n, 3) product
            return ijk * np.asarray(self.spacing) + np.asarray(self.origin)
        return ijk * np.asarray(self.spacing) @ self.direction.T + np.asarray(self.origin)

    def physical_to_index(self, xyz) -> np.ndarray:
        """(n, 3) physical points in mm -> (n, 3) continuous voxel indices."""
        xyz = np.atleast_2d(np.asarray(xyz, dtype=float))
        if self._axis_aligned():
            return (xyz - np.asarray(self.origin)) / np.asarray(self.spacing)
        return (xyz - np.asarray(self.origin)) @ self.direction / np.asarray(self.spacing)

    def _axis_aligned(self) -> bool:
        """True if the direction is exactly the identity (the product with it is then exact)."""
        return bool(np.array_equal(self.direction, np.eye(3)))

    def same_grid(self, other: "Image", rtol: float = 1e-6) -> bool:
        """True if ``other`` has the same shape, spacing, origin and direction."""
        return (
            self.shape == other.shape
            and np.allclose(self.spacing, other.spacing, rtol=rtol)
            and np.allclose(self.origin, other.origin, rtol=rtol, atol=1e-6)
            and np.allclose(self.direction, other.direction, atol=1e-6)
        )

    def with_array(self, array: np.ndarray) -> "Image":
        """A new image with the same grid and other voxel values."""
        return Image(array, self.spacing, self.origin, self.direction.copy())

    def sample(self, points, order: int = 1, fill_value: float = 0.0) -> np.ndarray:
        """Values at physical ``points`` (n, 3) in mm, trilinear (``order=1``) or nearest
        (``order=0``); see :func:`footfe.imaging.sample.sample`."""
        from .sample import sample

        return sample(self, points, order=order, fill_value=fill_value)
