"""Label volumes as tissue *classes* on an axis-aligned grid, with signed distances.

The mesher works on a :class:`LabelField`: the label image turned into integer classes
(0 background, then one class per soft tissue and one per bone id, see
:attr:`LabelField.names`), axis-aligned with the foot frame (x, y, z in mm; for 2D
sections x, z), plus lazily computed signed-distance fields (negative inside, mm) of any
union of classes. Signed distances come from :func:`scipy.ndimage.distance_transform_edt`
with the voxel spacing (so anisotropic MRI voxels, e.g. 0.27 x 0.27 x 2 mm, are measured
in mm) as ``edt(outside) - edt(inside)``, whose zero level lies on the voxel faces; values
between voxel centres are trilinear (:func:`scipy.ndimage.map_coordinates`).

A label volume whose foreground stops abruptly at its smallest x (the proximal cut through
the midfoot) is detected (its first foreground slice has at least 10 % of the largest
slice area); that slice is then replicated towards -x, so the distance fields see no
surface at the cut and the mesh ends on the exact plane ``x_cut``.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from ..anatomy import BONES, SOFT_TISSUES, LabelTable

#: Fraction of the largest x-slice area above which the first slice counts as a cut.
CUT_AREA_FRACTION = 0.10
#: Spacing ratio above which a label volume is resampled to a near-isotropic grid.
ANISOTROPY = 1.5


def _check_labels(labels, table: LabelTable, source: str) -> np.ndarray:
    from ..imaging.image import Image

    if not isinstance(labels, Image):
        raise TypeError(f"{source}: labels must be a footfe.imaging.Image, got {type(labels).__name__}")
    if not isinstance(table, LabelTable):
        raise TypeError(f"{source}: table must be a footfe.anatomy.LabelTable, got {type(table).__name__}")
    arr = np.asarray(labels.array)
    if arr.dtype.kind == "f":
        if not np.all(np.isfinite(arr)) or not np.all(arr == np.round(arr)):
            raise ValueError(f"{source}: label image must hold integer labels, found non-integer values")
        arr = arr.astype(np.int64)
    elif arr.dtype.kind not in "iub":
        raise ValueError(f"{source}: label image must hold integer labels, got dtype {arr.dtype}")
    present = np.unique(arr)
    unknown = [int(v) for v in present if v != 0 and int(v) not in table.labels]
    if unknown:
        raise ValueError(f"{source}: label value(s) {unknown} are not in the label table")
    if not np.any(arr != 0):
        raise ValueError(f"{source}: label image is empty (only background 0)")
    return arr


class LabelField:
    """Class volume on an axis-aligned grid (mm) with cached signed-distance fields.

    Parameters
    ----------
    classes : nd int array
        Class per voxel (0 = background, ``k`` = ``names[k - 1]``).
    names : list of str
        Class names: soft tissue names (``"skin"``, ``"fat"``, ...) and bone ids.
    origin, spacing : (nd,) float
        Physical centre of voxel 0 and voxel size along each axis (mm).
    x_cut : float or None
        Position of the proximal cut plane (mm), if the foreground is cut there.
    label_volume : dict
        Volume (mm^3, or mm^2 in 2D) per class name and per tissue of the input labels.

    Example
    -------
    >>> import numpy as np
    >>> from footfe.imaging import Image
    >>> from footfe.anatomy import LabelTable
    >>> a = np.zeros((10, 10, 10), np.uint8); a[2:8, 2:8, 2:8] = 2
    >>> f = LabelField.from_image(Image(a, spacing=(1, 1, 2)), LabelTable.default())
    >>> f.names, round(f.label_volume["fat"], 1)
    (['fat'], 432.0)
    >>> round(float(f.phi(["fat"], [[5.0, 5.0, 10.0]])[0]), 1)  # centre: 3 mm from the walls
    -3.0
    """

    def __init__(self, classes, names, origin, spacing, x_cut=None, label_volume=None, pad_mm=12.0):
        classes = np.asarray(classes)
        self.dim = classes.ndim
        self.names = list(names)
        spacing = np.asarray(spacing, dtype=float)
        origin = np.asarray(origin, dtype=float)
        self.x_cut = x_cut
        self.label_volume = dict(label_volume or {})
        # Pad: background all round, replicated first slice before a proximal cut.
        nbg = 2
        nrep = int(np.ceil(pad_mm / spacing[0])) if x_cut is not None else 0
        pad = [(nbg, nbg)] * self.dim
        pad[0] = (nbg if x_cut is None else 0, nbg)
        arr = np.pad(classes, pad)
        if nrep:
            first = arr[:1]
            arr = np.concatenate([np.repeat(first, nrep, axis=0), arr], axis=0)
            arr = np.pad(arr, [(nbg, 0)] + [(0, 0)] * (self.dim - 1))
            shift = nrep + nbg
        else:
            shift = nbg
        self.classes = arr.astype(np.uint8 if len(self.names) < 255 else np.int32)
        self.spacing = spacing
        self.origin = origin - spacing * np.array([shift] + [nbg] * (self.dim - 1))
        self._phi: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}
        #: Gaussian smoothing (voxels per axis) of the distance fields, or None.
        self.sigma: np.ndarray | None = None

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_image(cls, labels, table: LabelTable, source: str = "labels") -> "LabelField":
        """Classes of a 3D label :class:`~footfe.imaging.Image` in the foot frame."""
        arr = _check_labels(labels, table, source)
        arr, origin, spacing = _axis_align(arr, labels)
        volume = None
        if spacing.max() > ANISOTROPY * spacing.min():
            volume = cls.from_array(arr, table, origin, spacing, source=source).label_volume
            orig = spacing
            arr, origin, spacing = _isotropic(arr, origin, spacing)
            out = cls.from_array(arr, table, origin, spacing, source=source, label_volume=volume)
            out.sigma = 0.5 * orig / spacing  # smooth the terraces of thick slices
            out.sigma[orig <= spacing * 1.01] = 0.0
            return out
        return cls.from_array(arr, table, origin, spacing, source=source, label_volume=volume)

    @classmethod
    def from_array(cls, arr, table: LabelTable, origin, spacing, source: str = "labels",
                   label_volume: dict | None = None) -> "LabelField":
        """Classes of an axis-aligned label array (2D or 3D) with origin / spacing (mm).

        ``label_volume`` overrides the volumes counted from ``arr`` (used when ``arr`` is
        a resampled version of the real labels).
        """
        arr = np.asarray(arr)
        present = [int(v) for v in np.unique(arr) if v != 0]
        order = list(SOFT_TISSUES) + list(BONES)
        keyed = {}
        for v in present:
            t, b = table.labels[v]
            keyed.setdefault(b if t == "bone" else t, []).append(v)
        names = [n for n in order if n in keyed]
        lut = np.zeros(int(arr.max()) + 1, dtype=np.int32)
        for k, n in enumerate(names, start=1):
            lut[keyed[n]] = k
        classes = lut[arr]
        # crop to the foreground box (keeps the arrays small)
        nz = np.nonzero(classes)
        lo = np.array([i.min() for i in nz])
        hi = np.array([i.max() for i in nz]) + 1
        classes = classes[tuple(slice(a, b) for a, b in zip(lo, hi))]
        origin = np.asarray(origin, float) + lo * np.asarray(spacing, float)
        spacing = np.asarray(spacing, float)
        cell = float(np.prod(spacing))
        counts = np.bincount(classes.ravel(), minlength=len(names) + 1)
        vol = {n: float(counts[k]) * cell for k, n in enumerate(names, start=1)}
        bone_total = sum(v for n, v in vol.items() if n in BONES)
        if bone_total:
            vol["bone"] = bone_total
        areas = np.count_nonzero(classes.reshape(classes.shape[0], -1), axis=1)
        x_cut = None
        if areas[0] >= CUT_AREA_FRACTION * areas.max():
            x_cut = float(origin[0] - 0.5 * spacing[0])
        return cls(classes, names, origin, spacing, x_cut=x_cut, label_volume=label_volume or vol)

    # ------------------------------------------------------------------ queries
    def class_id(self, name: str) -> int:
        """Class number of a tissue name or bone id (0 if absent)."""
        return self.names.index(name) + 1 if name in self.names else 0

    @property
    def bbox(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) corner (mm) of the foreground voxels' faces (cut side: the cut)."""
        nz = np.nonzero(self.classes)
        lo = np.array([i.min() for i in nz]) - 0.5
        hi = np.array([i.max() for i in nz]) + 0.5
        lo_mm = self.origin + lo * self.spacing
        if self.x_cut is not None:
            lo_mm[0] = self.x_cut
        return lo_mm, self.origin + hi * self.spacing

    def sample(self, points) -> np.ndarray:
        """Class of the voxel nearest to each point (0 outside the volume)."""
        pts = np.asarray(points, float)
        idx = np.rint((pts - self.origin) / self.spacing).astype(np.int64)
        shape = np.array(self.classes.shape)
        inside = np.all((idx >= 0) & (idx < shape), axis=1)
        out = np.zeros(len(pts), dtype=np.int64)
        ii = idx[inside]
        out[inside] = self.classes[tuple(ii.T)]
        return out

    def _field(self, ids: tuple[int, ...]):
        if ids not in self._phi:
            mask = np.isin(self.classes, ids)
            if not mask.any():
                raise ValueError(f"no voxels of class(es) {[self.names[i - 1] for i in ids]}")
            # work on a crop around the classes (bones are small)
            nz = np.nonzero(mask)
            m = np.ceil(8.0 / self.spacing).astype(int)
            lo = np.maximum(np.array([i.min() for i in nz]) - m, 0)
            hi = np.minimum(np.array([i.max() for i in nz]) + m + 1, mask.shape)
            sub = mask[tuple(slice(a, b) for a, b in zip(lo, hi))]
            d_out = ndimage.distance_transform_edt(~sub, sampling=self.spacing)
            d_in = ndimage.distance_transform_edt(sub, sampling=self.spacing)
            phi = d_out - d_in
            if self.sigma is not None and np.any(self.sigma > 0):
                phi = ndimage.gaussian_filter(phi, self.sigma, mode="nearest")
            self._phi[ids] = (phi.astype(np.float32), lo)
        return self._phi[ids]

    def _ids(self, names) -> tuple[int, ...]:
        ids = tuple(sorted(self.class_id(n) for n in names if self.class_id(n)))
        if not ids:
            raise ValueError(f"none of the classes {list(names)} is in the labels (have {self.names})")
        return ids

    def phi(self, names, points) -> np.ndarray:
        """Signed distance (mm, negative inside) to the union of the named classes."""
        phi, lo = self._field(self._ids(names))
        pts = np.atleast_2d(np.asarray(points, float))
        return _multilinear(phi, (pts - self.origin) / self.spacing - lo, None)[0]

    def phi_grad(self, names, points) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance and its gradient (central differences of the trilinear field,
        step half the smallest voxel size; all 1 + 2 dim samples in one interpolation).
        Smoother than the interpolant's exact, piecewise derivative, which stalled the
        surface fit at the tips of toes on 2 mm labels."""
        phi, lo = self._field(self._ids(names))
        pts = np.atleast_2d(np.asarray(points, float))
        eps = 0.5 * float(self.spacing.min())
        offsets = np.concatenate([np.zeros((1, self.dim)), eps * np.eye(self.dim), -eps * np.eye(self.dim)])
        allp = (pts[None] + offsets[:, None]).reshape(-1, self.dim)
        v = _multilinear(phi, (allp - self.origin) / self.spacing - lo, None)[0].reshape(len(offsets), len(pts))
        grad = ((v[1: 1 + self.dim] - v[1 + self.dim:]) / (2 * eps)).T
        return v[0], np.ascontiguousarray(grad)


def _multilinear(values: np.ndarray, idx: np.ndarray, spacing=None) -> tuple[np.ndarray, None]:
    """Multilinear interpolation of ``values`` at fractional voxel indices ``idx`` (n, d),
    clamped to the array like ``map_coordinates(order=1, mode="nearest")``. Written out
    (a gather of the 2^d corner values) because ``map_coordinates``' per-call overhead
    dominated the mesher's many small queries. Returns ``(values, None)``."""
    shape = np.array(values.shape)
    dim = len(shape)
    x = np.clip(idx, 0.0, shape - 1.0)
    i0 = np.minimum(np.floor(x).astype(np.int64), np.maximum(shape - 2, 0))
    t = x - i0
    flat = values.ravel()
    strides = np.array([int(np.prod(shape[a + 1:])) for a in range(dim)])
    base = i0 @ strides
    val = np.zeros(len(idx))
    for corner in range(2 ** dim):
        bits = [(corner >> (dim - 1 - a)) & 1 for a in range(dim)]
        off = int(sum(b * st for b, st in zip(bits, strides)))
        w = np.ones(len(idx))
        for a, b in enumerate(bits):
            w *= t[:, a] if b else 1.0 - t[:, a]
        val += w * flat[np.minimum(base + off, flat.size - 1)]
    return val, None


def _axis_align(arr: np.ndarray, labels) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Reorder / flip the array so its axes are +x, +y, +z (signed-permutation directions)."""
    d = np.asarray(labels.direction, float)
    spacing = np.asarray(labels.spacing, float)
    perm = np.argmax(np.abs(d), axis=1)  # physical axis r <- index axis perm[r]
    if sorted(perm) != [0, 1, 2] or not np.allclose(np.abs(d[np.arange(3), perm]), 1.0, atol=1e-6):
        return _resample_oblique(arr, labels)
    arr = np.transpose(arr, perm)
    sp = spacing[perm]
    n = np.array(arr.shape)
    flips = [r for r in range(3) if d[r, perm[r]] < 0]
    origin = np.asarray(labels.origin, float).copy()
    for r in flips:
        arr = np.flip(arr, axis=r)
        origin[r] -= (n[r] - 1) * sp[r]
    return np.ascontiguousarray(arr), origin, sp


def _isotropic(arr: np.ndarray, origin: np.ndarray, spacing: np.ndarray):
    """Nearest-neighbour resampling of an anisotropic volume to a near-isotropic grid.

    The new spacing is ``max(min spacing, min(0.5 mm, max spacing / 2))`` (0.5 mm for MRI
    of 0.27 x 0.27 x 2 mm); the first voxel faces stay where they were, so a proximal
    cut and the plate plane are kept. Done so the signed distances see voxel faces
    symmetrically in every direction (an EDT on 2 mm slices cuts convex corners).
    """
    w = max(float(spacing.min()), min(0.5, float(spacing.max()) / 2))
    lo = origin - spacing / 2
    n = np.maximum(1, np.round(np.array(arr.shape) * spacing / w).astype(int))
    new_origin = lo + w / 2
    idx = [np.clip(np.floor((new_origin[a] + np.arange(n[a]) * w - lo[a]) / spacing[a]).astype(int), 0,
                   arr.shape[a] - 1) for a in range(arr.ndim)]
    return arr[np.ix_(*idx)], new_origin, np.full(arr.ndim, w)


def _resample_oblique(arr: np.ndarray, labels) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nearest-neighbour resampling of an oblique label volume onto an axis-aligned grid."""
    s = float(min(labels.spacing))
    corners = np.array(np.meshgrid(*[[0, n - 1] for n in arr.shape], indexing="ij")).reshape(3, -1).T
    phys = labels.index_to_physical(corners)
    lo, hi = phys.min(0), phys.max(0)
    shape = np.ceil((hi - lo) / s).astype(int) + 1
    if np.prod(shape) > 2e8:
        raise ValueError(f"labels: oblique volume would resample to {tuple(shape)} voxels; resample it first")
    out = np.zeros(shape, dtype=arr.dtype)
    for i in range(shape[0]):
        g = np.stack(np.meshgrid([i], np.arange(shape[1]), np.arange(shape[2]), indexing="ij"), -1).reshape(-1, 3)
        idx = np.rint(labels.physical_to_index(lo + g * s)).astype(int)
        ok = np.all((idx >= 0) & (idx < np.array(arr.shape)), axis=1)
        vals = np.zeros(len(g), dtype=arr.dtype)
        vals[ok] = arr[tuple(idx[ok].T)]
        out[i] = vals.reshape(shape[1], shape[2])
    return out, lo, np.full(3, s)
