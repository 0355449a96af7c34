"""The thin-plate spline deformation of control points, inverted exactly where its grid
copy is off: the twin's "MRI under load" renderer (units mm).

Example
-------
>>> import numpy as np
>>> from footfe.imaging.spline_deformation import SplineDeformation
>>> X = np.random.default_rng(0).uniform(0.0, 8.0, (20, 3))
>>> d = SplineDeformation(X, 0.01 * X, spacing=1.0)
>>> X1, res = d.inverse_map(X + 0.01 * X)
>>> bool(np.allclose(X1, X, atol=1e-5)), res < 1e-4
(True, True)
"""

from __future__ import annotations

import numpy as np

from .bspline import BSplineImage
from .image import Image
from .thin_plate import evaluate, fit
from .warp import DisplacementField

__all__ = ["SplineDeformation"]


class SplineDeformation:
    """The deformation ``x = X + u(X)`` with ``u`` the thin-plate spline through the
    displacements (mm) of control points (:meth:`DisplacementField.smooth_series_from_nodes`),
    for :func:`warp_image`.

    The spline is sampled once on a grid (``spacing`` mm, its *copy*) and a voxel centre's
    pre-image is found on that copy; evaluating the spline itself at a point costs a kernel
    sum over every control point, so it is done only where the copy is off.

    ``inverse="cubic"`` (the default): Newton's method on the copy's cubic B-spline
    interpolant (exact Jacobian of the copy, from the trilinear copy's fixed point) at every
    point; then, with ``exact``, ``exact_steps`` Newton steps on the spline itself (the
    copy's Jacobian) at the points where the copy is off by more than ``indicator_mm`` by a
    two-grid estimate: the copy read on its every-other-point subgrid (``2 * spacing``)
    against the copy itself. At 1 mm the cubic copy is as close to the spline's own
    pre-images as the trilinear recipe's refinement was (docs/inverse.md, session 10).

    ``inverse="trilinear"`` (the session 7-9 recipe, with a 2 mm copy): the fixed point on
    the trilinear copy; with ``exact`` the points where the copy's trilinear and cubic
    readings differ by more than ``indicator_mm`` are iterated on the spline itself
    (Newton, the cubic copy's Jacobian) until the step is below ``refine_tol_mm``. Where
    the spline bends on the scale of the grid (thin tissue squeezed between a bone and the
    plate) the trilinear copy is off the spline: at 2 mm, up to 0.3 mm at the phantom's
    nodes. ``exact=False``: the copy's map alone, everywhere.

    Parameters
    ----------
    points, displacements : (n, 3) float
        Control points (reference positions) and their displacements, mm.
    spacing, margin : float
        Grid copy of the spline (mm) and how far it reaches beyond the points (mm).
    exact : bool
        Evaluate the spline itself where the grid copy is off.
    indicator_mm : float
        Threshold (mm) of the copy's estimated error above which a point is moved on the spline.
    refine_tol_mm, max_refine : float, int
        ``inverse="trilinear"``: those iterations stop at a step below ``refine_tol_mm``
        (mm) or after ``max_refine``. Where control points of different motion lie closer
        than the grid (a bone's points next to lifted sole nodes) the copy's Jacobian is
        poor and each step only gains a factor ~0.3 (docs/inverse.md).
    inverse : {"cubic", "trilinear"}
        The pre-image recipe (above).
    exact_steps : int
        ``inverse="cubic"``: Newton steps on the spline itself at the flagged points.

    >>> import numpy as np
    >>> from footfe.imaging import Image
    >>> X = np.random.default_rng(1).uniform(0.0, 8.0, (30, 3))
    >>> u = 0.05 * np.sin(3.0 * X[:, [1, 2, 0]])                  # a field curved on the grid's scale
    >>> probe = Image(np.zeros((1, 1, 1)), origin=tuple(X[1] + u[1]))  # a voxel at a point's deformed position
    >>> def miss(**kw):
    ...     return float(np.abs(SplineDeformation(X, u, **kw).preimages(probe)[0][0] - X[1]).max())
    >>> miss(inverse="trilinear", exact=False) > 1e-3, miss(inverse="trilinear") < 1e-6
    (True, True)
    >>> miss(exact=False) > 1e-4, miss(exact_steps=3) < 1e-6
    (True, True)
    """

    def __init__(self, points, displacements, spacing: float = 2.0, margin: float = 6.0, exact: bool = True,
                 indicator_mm: float = 1e-3, refine_tol_mm: float = 1e-4, max_refine: int = 25,
                 inverse: str = "cubic", exact_steps: int = 1):
        P = np.asarray(points, dtype=float)
        spline = fit(P, [displacements], "SplineDeformation")
        self._setup(P, spline, slice(0, 3), DisplacementField.from_spline(spline, P, spacing, margin)[0], exact, indicator_mm,
                    refine_tol_mm, max_refine, inverse, exact_steps)

    def _setup(self, points, spline, columns, field, exact=True, indicator_mm=1e-3, refine_tol_mm=1e-4,
               max_refine=25, inverse="cubic", exact_steps=1) -> None:
        """The deformation given by ``columns`` of ``spline`` and its grid copy ``field``."""
        _check(indicator_mm, inverse, exact_steps)
        self.points, self.spline, self.columns, self.field = points, spline, columns, field
        self.exact, self.inverse, self.exact_steps = bool(exact), inverse, int(exact_steps)
        self.indicator_mm = float(indicator_mm)
        self.refine_tol_mm, self.max_refine = float(refine_tol_mm), int(max_refine)
        self.refined = 0  # points moved on the spline itself by the last inverse_map()
        self._cached = None
        self._copy = None  # the grid copy's cubic B-spline (three components), made on first use
        self._sub = None  # the copy on its every-other-point subgrid (inverse="cubic", :meth:`_coarse`)

    @classmethod
    def series(cls, points, displacements, spacing: float = 2.0, margin: float = 6.0, **options) -> list[
            "SplineDeformation"]:
        """One deformation per displacement set (e.g. per load level) of the same control
        points (mm), each equal to ``SplineDeformation(points, u, spacing, margin,
        **options)`` up to round-off (the kernel solve and products with all sets' columns):
        one spline for all sets, fitted and sampled on the grid once (:func:`footfe.imaging.thin_plate.fit`).

        >>> import numpy as np
        >>> X = np.random.default_rng(2).uniform(0.0, 8.0, (20, 3))
        >>> us = [0.01 * X, 0.02 * X**2 / 8.0]
        >>> a = SplineDeformation.series(X, us)[1]
        >>> bool(np.allclose(a.field.vectors, SplineDeformation(X, us[1]).field.vectors, rtol=0, atol=1e-12))
        True
        """
        P = np.asarray(points, dtype=float)
        spline = fit(P, list(displacements), "SplineDeformation.series")
        out = []
        for i, f in enumerate(DisplacementField.from_spline(spline, P, spacing, margin)):
            d = cls.__new__(cls)
            d._setup(P, spline, slice(3 * i, 3 * i + 3), f, **options)
            out.append(d)
        return out

    def preimages(self, grid: Image, max_iter: int = 100, tol: float = 1e-6) -> tuple[np.ndarray, float]:
        """Reference points (n_voxels, 3) of the voxel centres of ``grid`` (flat, C order)
        and the largest residual (mm) of the map used (:meth:`inverse_map`)."""
        key = (grid.shape, tuple(grid.spacing), tuple(grid.origin), max_iter, tol)
        if self._cached is None or self._cached[0] != key:  # warp_series: several images, one grid
            x = grid.index_to_physical(np.indices(grid.shape).reshape(3, -1).T)
            self._cached = (key, self.inverse_map(x, max_iter, tol))
        return self._cached[1]

    def inverse_map(self, x, max_iter: int = 100, tol: float = 1e-6) -> tuple[np.ndarray, float]:
        """Reference points ``X`` (n, 3) with ``X + u(X) = x`` for deformed points ``x``
        (n, 3), mm, and the largest residual ``|X + u(X) - x|`` (mm) of the map used: the
        spline's own at the refined points, the grid copy's elsewhere."""
        x = np.asarray(x, dtype=float)
        X, res = self.field.inverse_map(x, max_iter=max_iter, tol=tol)
        self.refined = 0
        if len(x) == 0 or (not self.exact and self.inverse == "trilinear"):
            return X, res
        f = self.field
        if self._copy is None:
            self._copy = BSplineImage(f.grid(), components=[f.vectors[..., c] for c in range(3)])
        copy = self._copy
        if self.inverse == "cubic":
            return self._cubic_inverse(x, X, max_iter, tol)
        ids = np.flatnonzero(np.abs(copy.values(X) - f.at(X)).max(axis=1) > self.indicator_mm)
        self.refined = len(ids)
        # Newton on X + u(X) = x with the exact spline's residual and the cubic copy's
        # Jacobian: converges at the rate of the copy's gradient error, in a few steps
        active = ids
        for _ in range(self.max_refine):
            if active.size == 0:
                break
            r = X[active] + evaluate(self.spline, X[active], columns=self.columns) - x[active]
            G = copy.values_and_gradients(X[active])[1]  # (k, 3 comp, 3 axis)
            step = np.linalg.solve(np.eye(3) + G, r[..., None])[..., 0]
            X[active] -= step
            active = active[np.abs(step).max(axis=1) >= self.refine_tol_mm]
        if ids.size:
            res = max(res, float(np.max(np.linalg.norm(
                X[ids] + evaluate(self.spline, X[ids], columns=self.columns) - x[ids], axis=1))))
        return X, res

    def _cubic_inverse(self, x, X, max_iter, tol):
        """``inverse="cubic"`` (class docstring) from the trilinear copy's pre-images ``X``."""
        copy = self._copy
        # Newton (quadratic, 2-4 steps) only where the trilinear fixed point misses the cubic
        # copy: most points of a smooth field need no gradient read at all
        tol = max(tol, 1e-2 * self.indicator_mm)
        r = np.abs(X + copy.values(X) - x).max(axis=1)
        active = np.flatnonzero(r >= tol)
        for _ in range(max_iter):
            if active.size == 0:
                break
            v, G = copy.values_and_gradients(X[active])
            d = X[active] + v - x[active]
            r[active] = np.abs(d).max(axis=1)  # before the step: a bound on the residual after it
            step = np.linalg.solve(np.eye(3) + G, d[..., None])[..., 0]
            X[active] -= step
            active = active[np.abs(step).max(axis=1) >= tol]
        res = float(r.max())
        if not self.exact:
            return X, res
        ids = np.flatnonzero(np.abs(self._coarse().values(X) - copy.values(X)).max(axis=1) > self.indicator_mm)
        self.refined = len(ids)
        for _ in range(self.exact_steps if ids.size else 0):
            d = X[ids] + evaluate(self.spline, X[ids], columns=self.columns) - x[ids]
            G = copy.values_and_gradients(X[ids])[1]
            X[ids] -= np.linalg.solve(np.eye(3) + G, d[..., None])[..., 0]
        # the spline's own residual after the last step is not evaluated (one more kernel
        # sum per point): ``res`` is the copy's
        return X, res

    def _coarse(self) -> BSplineImage:
        """The copy's cubic B-spline on its every-other-point subgrid (the two-grid estimate)."""
        if self._sub is None:
            f = self.field
            sub = f.vectors[::2, ::2, ::2]
            g = Image(np.zeros(sub.shape[:3], dtype=np.uint8), tuple(2.0 * np.asarray(f.spacing)), f.origin, f.direction)
            self._sub = BSplineImage(g, components=[sub[..., c] for c in range(3)])
        return self._sub


def _check(indicator_mm, inverse, exact_steps) -> None:
    if not indicator_mm > 0:
        raise ValueError(f"SplineDeformation: indicator_mm must be > 0 mm, got {indicator_mm!r}")
    if inverse not in ("cubic", "trilinear"):
        raise ValueError(f"SplineDeformation: inverse must be 'cubic' or 'trilinear', got {inverse!r}")
    if int(exact_steps) < 0:
        raise ValueError(f"SplineDeformation: exact_steps must be >= 0, got {exact_steps!r}")
