"""The study's intensity objective (Eq. 3.3) and a displacement objective, on plain arrays.

Intensity objective: every mesh node ``n`` carries the intensity ``I0(X_n)`` of the
unloaded image at its reference position ``X_n`` (mm, trilinear). Under load level ``f``
the node sits at ``x_n = X_n + u_n`` and reads ``I_f(x_n)`` in that level's loaded image;
its residual is ``r_n = I0(X_n) - I_f(x_n)`` and

    E = sum over levels f and used nodes n of r_n^2      (intensity units squared).

Nodes left out: those in ``exclude`` (e.g. the lumped toe tissue, :func:`toe_node_mask`),
those whose reference position lies outside the unloaded image, and, per level, those
whose deformed position lies outside the loaded image (more than half a voxel beyond the
outermost voxel centres, the rule of :func:`footfe.imaging.sample`); all are counted.

The derivative of a residual with respect to the node's displacement is
``dr_n/du_n = -grad I_f(x_n)`` (intensity / mm), the exact gradient of the trilinear
interpolant (:func:`sample_with_gradient`; one-sided on voxel faces, zero across the
clamped half voxel at the border), or with ``order=3`` of the cubic B-spline interpolant
(:class:`footfe.imaging.bspline.BSplineImage`) by which both images are then read. With the FE sensitivities ``du/dp`` the residual
Jacobian is ``dr_n/dp = -grad I_f(x_n) . du_n/dp``, :meth:`LevelResult.jacobian`.

Displacement objective: ``E_u = sum_n |u_FE(X_n) - u_reg(X_n)|^2`` (mm^2) against a
displacement field from image registration (:func:`displacement_objective`).

Example
-------
>>> import numpy as np
>>> from footfe.imaging import Image
>>> from footfe.inverse.objective import IntensityObjective
>>> ramp = Image(np.broadcast_to(np.arange(10.0)[:, None, None], (10, 4, 4)).copy())  # I = x
>>> X = np.array([[2.0, 1.0, 1.0], [5.0, 2.0, 2.0], [9.2, 1.0, 1.0]])
>>> obj = IntensityObjective(ramp, X, [ramp])
>>> res = obj.evaluate([np.tile([0.5, 0.0, 0.0], (3, 1))])  # I(X + u) = I(X) + 0.5
>>> res.levels[0].residual.tolist(), res.levels[0].outside
([-0.5, -0.5, 0.0], 1)
>>> float(res.energy)
0.5
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..imaging.bspline import BSplineImage
from ..imaging.image import Image
from ..imaging.sample import sample
from ..imaging.warp import DisplacementField


def inside_image(image: Image, points) -> np.ndarray:
    """Boolean (n,): points (mm) within half a voxel of the outermost voxel centres."""
    idx = image.physical_to_index(np.asarray(points, dtype=float))
    n = np.asarray(image.shape)
    return np.all((idx >= -0.5) & (idx <= n - 0.5), axis=1)


def sample_with_gradient(image: Image, points) -> tuple[np.ndarray, np.ndarray]:
    """Trilinear values (n,) and their exact physical gradient (n, 3), per mm, at ``points``.

    The values equal :func:`footfe.imaging.sample` (``order=1``) inside the image; points
    beyond the outermost voxel centres take the clamped (edge) value, whose gradient
    along the clamped axis is zero. On a voxel face the gradient is the one of the cell
    above (one-sided).

    >>> import numpy as np
    >>> from footfe.imaging import Image
    >>> img = Image(np.arange(27.0).reshape(3, 3, 3), spacing=(2.0, 1.0, 1.0))
    >>> v, g = sample_with_gradient(img, [[1.0, 0.5, 0.5]])
    >>> float(v[0]), g[0].tolist()
    (6.5, [4.5, 3.0, 1.0])
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"sample_with_gradient: points must have shape (n, 3) in mm, got {pts.shape}")
    arr = np.asarray(image.array, dtype=float)
    n = np.asarray(arr.shape)
    idx = image.physical_to_index(pts)
    clamped = (idx < 0) | (idx > n - 1)
    idx = np.clip(idx, 0, n - 1)
    i0 = np.minimum(np.floor(idx).astype(np.int64), np.maximum(n - 2, 0))
    t = idx - i0
    i1 = np.minimum(i0 + 1, n - 1)
    w = [np.stack([1.0 - t[:, a], t[:, a]]) for a in range(3)]  # (2, n) weights per axis
    dw = np.array([-1.0, 1.0])[:, None]
    corners = (i0, i1)
    val = np.zeros(len(pts))
    gidx = np.zeros((len(pts), 3))
    for a in (0, 1):
        for b in (0, 1):
            for c in (0, 1):
                v = arr[corners[a][:, 0], corners[b][:, 1], corners[c][:, 2]]
                val += w[0][a] * w[1][b] * w[2][c] * v
                gidx[:, 0] += dw[a] * w[1][b] * w[2][c] * v
                gidx[:, 1] += w[0][a] * dw[b] * w[2][c] * v
                gidx[:, 2] += w[0][a] * w[1][b] * dw[c] * v
    gidx[clamped] = 0.0
    gidx[:, n < 2] = 0.0
    # idx = (x - origin) D / s  ->  d idx_k / d x_j = D[j, k] / s_k
    grad = (gidx / np.asarray(image.spacing)) @ np.asarray(image.direction).T
    return val, grad


def toe_node_mask(mesh, tissue: str = "toe") -> np.ndarray:
    """Boolean (n_points,): nodes used only by cells of ``tissue`` (the lumped toe tissue),
    which the study left out of the objective."""
    tissue_cells = np.asarray(mesh.tissue) == tissue
    in_tissue = np.zeros(len(mesh.points), dtype=bool)
    in_other = np.zeros(len(mesh.points), dtype=bool)
    in_tissue[np.unique(mesh.cells[tissue_cells])] = True
    if (~tissue_cells).any():
        in_other[np.unique(mesh.cells[~tissue_cells])] = True
    return in_tissue & ~in_other


@dataclass
class LevelResult:
    """One load level of :meth:`IntensityObjective.evaluate`.

    Attributes
    ----------
    residual : (n,) float
        ``I0(X_n) - I_f(x_n)`` for every node; 0 where the node is not used.
    used : (n,) bool
        Nodes that count at this level.
    drdu : (n, 3) float
        ``dr_n/du_n = -grad I_f(x_n)`` (intensity per mm); 0 where not used.
    outside : int
        Used-elsewhere nodes left out because ``x_n`` lies outside the loaded image.
    """

    residual: np.ndarray
    used: np.ndarray
    drdu: np.ndarray
    outside: int

    @property
    def energy(self) -> float:
        """Sum of squared residuals of the level."""
        return float(np.sum(self.residual[self.used] ** 2))

    def gradient_u(self) -> np.ndarray:
        """``dE_f/du`` (n, 3): ``2 r_n dr_n/du_n``."""
        return 2.0 * self.residual[:, None] * self.drdu

    def jacobian(self, dudp) -> np.ndarray:
        """Residual Jacobian ``dr/dp`` (n_used, n_par) from ``dudp`` (n, 3, n_par), the
        nodal displacement sensitivities (mm per parameter unit) of this level."""
        dudp = np.asarray(dudp, dtype=float)
        if dudp.ndim != 3 or dudp.shape[:2] != self.drdu.shape:
            raise ValueError(f"jacobian: dudp must have shape ({len(self.drdu)}, 3, n_par), got {dudp.shape}")
        return np.einsum("nk,nkp->np", self.drdu[self.used], dudp[self.used])


@dataclass
class ObjectiveResult:
    """:meth:`IntensityObjective.evaluate` over all levels."""

    levels: list[LevelResult]
    excluded: int
    outside_reference: int

    @property
    def energy(self) -> float:
        """E: the sum over levels of the squared residuals."""
        return float(sum(lv.energy for lv in self.levels))

    @property
    def energies(self) -> list[float]:
        """E per level."""
        return [lv.energy for lv in self.levels]

    @property
    def outside(self) -> list[int]:
        """Nodes left out per level because they left the loaded image."""
        return [lv.outside for lv in self.levels]

    def residuals(self) -> np.ndarray:
        """All used residuals, level after level (for least squares / identifiability)."""
        return np.concatenate([lv.residual[lv.used] for lv in self.levels])

    def jacobian(self, dudp_levels) -> np.ndarray:
        """``dr/dp`` (n_res, n_par) stacked like :meth:`residuals`, from one ``du/dp``
        array (n, 3, n_par) per level (mm per parameter unit)."""
        dudp_levels = list(dudp_levels)
        if len(dudp_levels) != len(self.levels):
            raise ValueError(f"jacobian: need {len(self.levels)} du/dp arrays (one per level), got {len(dudp_levels)}")
        return np.concatenate([lv.jacobian(d) for lv, d in zip(self.levels, dudp_levels)], axis=0)

    def report(self) -> str:
        """One line: E, E per level and the left-out node counts."""
        per = ", ".join(f"{e:.4g}" for e in self.energies)
        out = ", ".join(str(lv.outside) for lv in self.levels)
        return (f"E = {self.energy:.6g} (levels: {per}); nodes left out: {self.excluded} excluded, "
                f"{self.outside_reference} outside the unloaded image, outside the loaded image per level: {out}")


class IntensityObjective:
    """E of Eq. 3.3 for fixed images and nodes; evaluate it for nodal displacements.

    Parameters
    ----------
    reference : Image
        The unloaded image ``I0`` (recoloured by default in the study; any intensity image).
    points : (n, 3) float
        Reference node positions ``X_n`` (mm).
    loaded : sequence of Image
        ``I_f``, one per load level (grids may differ from the reference's).
    exclude : (n,) bool, optional
        Nodes never used (e.g. :func:`toe_node_mask`).
    order : {1, 3}
        How every image is read: 1 trilinear (the study's), 3 the cubic B-spline
        interpolant (:class:`~footfe.imaging.bspline.BSplineImage`, exact gradient): for
        images smooth on the voxel scale its interpolation error is ``O(h^4)`` instead of
        ``O(h^2)``, and the twin's floor falls (docs/inverse.md, "The floor's sources").
    """

    def __init__(self, reference: Image, points, loaded, exclude=None, order: int = 1):
        self.points = np.asarray(points, dtype=float)
        if self.points.ndim != 2 or self.points.shape[1] != 3:
            raise ValueError(f"IntensityObjective: points must be (n, 3) mm, got {self.points.shape}")
        self.loaded = list(loaded)
        if not self.loaded:
            raise ValueError("IntensityObjective: need at least one loaded image")
        n = len(self.points)
        self.exclude = np.zeros(n, dtype=bool) if exclude is None else np.asarray(exclude, dtype=bool)
        if self.exclude.shape != (n,):
            raise ValueError(f"IntensityObjective: exclude must be ({n},) bool, got {self.exclude.shape}")
        if order not in (1, 3):
            raise ValueError(f"IntensityObjective: order must be 1 (trilinear) or 3 (cubic B-spline), got {order!r}")
        self.order = int(order)
        self._splines = [BSplineImage(img) for img in self.loaded] if order == 3 else None
        self.in_reference = inside_image(reference, self.points)
        self.base = ~self.exclude & self.in_reference
        i0 = BSplineImage(reference).values(self.points) if order == 3 else sample(reference, self.points, order=1)
        self.i0 = np.where(self.in_reference, i0, 0.0)

    def evaluate(self, displacements) -> ObjectiveResult:
        """Residuals, E and ``dr/du`` for one (n, 3) displacement array (mm) per level."""
        us = list(displacements)
        if len(us) != len(self.loaded):
            raise ValueError(f"IntensityObjective.evaluate: need {len(self.loaded)} displacement arrays "
                             f"(one per level), got {len(us)}")
        levels = []
        for f, (img, u) in enumerate(zip(self.loaded, us)):
            u = np.asarray(u, dtype=float)
            if u.shape != self.points.shape:
                raise ValueError(f"IntensityObjective.evaluate: displacements[{f}] has shape {u.shape}, "
                                 f"expected {self.points.shape}")
            x = self.points + u
            inside = inside_image(img, x)
            used = self.base & inside
            if self._splines is None:
                val, grad = sample_with_gradient(img, x)
            else:
                val, grad = self._splines[f].values_and_gradients(x)
            r = np.where(used, self.i0 - val, 0.0)
            drdu = np.where(used[:, None], -grad, 0.0)
            levels.append(LevelResult(r, used, drdu, int(np.sum(self.base & ~inside))))
        return ObjectiveResult(levels, int(self.exclude.sum()), int(np.sum(~self.exclude & ~self.in_reference)))


def displacement_objective(points, u_fe, field: DisplacementField, exclude=None) -> tuple[float, np.ndarray]:
    """``E_u = sum_n |u_FE(X_n) - u_reg(X_n)|^2`` (mm^2) and the residual vectors (n, 3).

    Parameters
    ----------
    points : (n, 3) float
        Reference node positions ``X_n`` (mm).
    u_fe : (n, 3) float
        FE nodal displacements (mm). ``dE_u/du_FE = 2 * residual``.
    field : DisplacementField
        ``u_reg`` from image registration (e.g. :func:`footfe.inverse.deformable.register_deformable`).
    exclude : (n,) bool, optional
        Nodes left out (residual 0).

    >>> import numpy as np
    >>> from footfe.imaging import Image
    >>> from footfe.imaging.warp import DisplacementField
    >>> f = DisplacementField.from_function(lambda X: 0.1 * X, Image(np.zeros((5, 5, 5))))
    >>> X = np.array([[1.0, 2.0, 3.0]])
    >>> e, r = displacement_objective(X, 0.1 * X + [0.0, 0.0, 0.5], f)
    >>> round(e, 12), np.round(r, 12).tolist()
    (0.25, [[0.0, 0.0, 0.5]])
    """
    X = np.asarray(points, dtype=float)
    u = np.asarray(u_fe, dtype=float)
    if u.shape != X.shape or X.ndim != 2 or X.shape[1] != 3:
        raise ValueError(f"displacement_objective: points and u_fe must be (n, 3) mm, got {X.shape} and {u.shape}")
    r = u - field.at(X)
    if exclude is not None:
        r[np.asarray(exclude, dtype=bool)] = 0.0
    return float(np.sum(r * r)), r
