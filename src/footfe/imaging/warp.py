"""Warping images by a displacement field: the "MRI under load" of a deformed model.

A deformation maps reference points ``X`` to ``x = X + u(X)`` (mm). To render the loaded
image on a voxel grid, each output voxel centre ``x`` is mapped *backwards*: the reference
point ``X`` with ``X + u(X) = x`` is found by the fixed-point iteration
``X_{k+1} = x - u(X_k)`` (``X_0 = x - u(x)``), which converges when ``|grad u| < 1``
(displacement gradients of the forefoot under gait loads are well below that), and the
reference image is sampled at ``X`` (trilinear for intensities, nearest for labels).

The displacement is a :class:`DisplacementField` on a voxel grid, sampled trilinearly.
It can be built from a function, given directly on a grid, or from nodal displacements of
a mesh (:meth:`DisplacementField.from_mesh`: the finite-element interpolation in the
hexahedra, or piecewise-linear on a Delaunay tetrahedralisation of bare nodes; outside
the mesh the nearest inside value; exact for affine fields). The grid's trilinear
interpolation of a finite-element field is not exact where the field's gradient jumps
(element faces, stiff next to soft tissue); :class:`MeshDeformation` inverts the
finite-element map itself inside the deformed mesh (the grid field only outside it). Hand-written because SimpleITK's ``DisplacementFieldTransform`` maps
output to input points directly (it needs the inverse field, which is what this module
computes) and works in LPS with its own grids; here everything is in the footfe frame.

Example
-------
>>> import numpy as np
>>> from footfe.imaging import Image
>>> from footfe.imaging.warp import DisplacementField, warp_image
>>> img = Image(np.zeros((20, 10, 10)))
>>> img.array[5:8] = 1.0
>>> shift = DisplacementField.from_function(lambda X: np.tile([3.0, 0, 0], (len(X), 1)), img)
>>> moved = warp_image(img, shift)
>>> np.flatnonzero(moved.array[:, 5, 5] > 0.5).tolist()
[8, 9, 10]
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from ..shapes import shape_gradients, shape_values
from .image import Image
from .thin_plate import fit, grid_values


@dataclass
class DisplacementField:
    """Displacement ``u(X)`` (mm) of reference points ``X`` on a voxel grid.

    Parameters
    ----------
    vectors : (ni, nj, nk, 3) float array
        Displacement in mm at each grid point (physical components in the image frame).
    spacing, origin, direction
        Grid geometry as in :class:`~footfe.imaging.image.Image`.
    """

    vectors: np.ndarray
    spacing: tuple[float, float, float] = (1.0, 1.0, 1.0)
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    direction: np.ndarray = field(default_factory=lambda: np.eye(3))

    def __post_init__(self) -> None:
        v = np.asarray(self.vectors, dtype=float)
        if v.ndim != 4 or v.shape[3] != 3:
            raise ValueError(f"DisplacementField.vectors must have shape (ni, nj, nk, 3), got {v.shape}")
        if not np.all(np.isfinite(v)):
            raise ValueError("DisplacementField.vectors contain NaN or inf")
        self.vectors = v
        g = Image(np.zeros(v.shape[:3], dtype=np.uint8), self.spacing, self.origin, self.direction)
        self.spacing, self.origin, self.direction = g.spacing, g.origin, g.direction

    def grid(self) -> Image:
        """An empty image on the field's grid."""
        return Image(np.zeros(self.vectors.shape[:3], dtype=np.uint8), self.spacing, self.origin, self.direction)

    @classmethod
    def from_images(cls, ux: Image, uy: Image, uz: Image) -> "DisplacementField":
        """A field from three component images (mm) on one grid (e.g. read from NIfTI)."""
        for name, c in (("uy", uy), ("uz", uz)):
            if not c.same_grid(ux):
                raise ValueError(f"DisplacementField.from_images: {name} is not on the grid of ux")
        v = np.stack([np.asarray(c.array, dtype=float) for c in (ux, uy, uz)], axis=-1)
        return cls(v, ux.spacing, ux.origin, ux.direction.copy())

    def component_images(self) -> tuple[Image, Image, Image]:
        """The field as three component images (mm), e.g. to write them to NIfTI."""
        return tuple(Image(self.vectors[..., c].copy(), self.spacing, self.origin, self.direction.copy())
                     for c in range(3))

    @classmethod
    def from_function(cls, fn, grid: Image) -> "DisplacementField":
        """Sample ``fn(X) -> u`` ((n, 3) -> (n, 3), mm) at the voxel centres of ``grid``."""
        ijk = np.indices(grid.shape).reshape(3, -1).T
        X = grid.index_to_physical(ijk)
        u = np.asarray(fn(X), dtype=float)
        if u.shape != X.shape:
            raise ValueError(f"DisplacementField.from_function: fn returned shape {u.shape}, expected {X.shape}")
        return cls(u.reshape(*grid.shape, 3), grid.spacing, grid.origin, grid.direction.copy())

    @classmethod
    def from_mesh(cls, points, displacements, cells=None, grid: Image | None = None, spacing: float = 1.0,
                  margin: float = 5.0) -> "DisplacementField":
        """Interpolate nodal displacements of a mesh onto a voxel grid (mm).

        Parameters
        ----------
        points : (n, 3) float
            Reference node coordinates ``X`` in mm.
        displacements : (n, 3) float
            Nodal displacements ``u`` in mm.
        cells : (m, 8) int, optional
            Hexahedra (VTK / FElupe node order). With cells the field inside the mesh is
            the finite-element (trilinear isoparametric) interpolation; without, the
            piecewise-linear interpolation on a Delaunay tetrahedralisation of the nodes.
            Both are exact for affine fields. Grid points outside the mesh take the value
            of the nearest grid point inside it.
        grid : Image, optional
            Axis-aligned grid to interpolate onto; default a grid of ``spacing`` mm around
            the nodes with ``margin`` mm on every side.
        """
        return cls.series_from_mesh(points, [displacements], cells, grid, spacing, margin)[0]

    @classmethod
    def series_from_mesh(cls, points, displacements, cells=None, grid: Image | None = None, spacing: float = 1.0,
                         margin: float = 5.0) -> list["DisplacementField"]:
        """:meth:`from_mesh` for several displacement sets of one mesh (e.g. one per load
        level); the grid points are located in the mesh once."""
        X = np.asarray(points, dtype=float)
        if X.ndim != 2 or X.shape[1] != 3:
            raise ValueError(f"DisplacementField.from_mesh: points must be (n, 3) mm, got {X.shape}")
        if len(X) < 4:
            raise ValueError("DisplacementField.from_mesh: need at least 4 nodes")
        us = [np.asarray(u, dtype=float) for u in displacements]
        for i, u in enumerate(us):
            if u.shape != X.shape:
                raise ValueError(f"DisplacementField.from_mesh: displacements[{i}] {u.shape} do not match "
                                 f"points {X.shape}")
        if grid is None:
            if not spacing > 0:
                raise ValueError(f"DisplacementField.from_mesh: spacing must be > 0 mm, got {spacing!r}")
            lo = X.min(axis=0) - margin
            hi = X.max(axis=0) + margin
            n = np.maximum(2, np.ceil((hi - lo) / spacing).astype(int) + 1)
            grid = Image(np.zeros(tuple(n), dtype=np.uint8), (spacing,) * 3, tuple(lo))
        if cells is not None:
            cells = np.asarray(cells, dtype=np.int64)
            if cells.ndim != 2 or cells.shape[1] != 8 or cells.min() < 0 or cells.max() >= len(X):
                raise ValueError(f"DisplacementField.from_mesh: cells must be (m, 8) hexahedra indexing the "
                                 f"points, got shape {cells.shape}")
            where, nodes, weights = _locate_hex(X, cells, grid)
        else:
            where, nodes, weights = _locate_tet(X, grid)
        from scipy import ndimage

        found = np.zeros(grid.shape, dtype=bool)
        found.ravel()[where] = True
        if not found.any():
            raise ValueError("DisplacementField.from_mesh: no grid point lies inside the mesh")
        # nearest inside grid point for every grid point (identity inside)
        near = ndimage.distance_transform_edt(~found, sampling=grid.spacing, return_distances=False,
                                              return_indices=True)
        near_flat = np.ravel_multi_index(tuple(near.reshape(3, -1)), grid.shape)
        out = []
        for u in us:
            ug = np.zeros((found.size, 3))
            ug[where] = np.einsum("ij,ijk->ik", weights, u[nodes])
            ug = ug[near_flat]
            out.append(cls(ug.reshape(*grid.shape, 3), grid.spacing, grid.origin, grid.direction.copy()))
        return out

    @classmethod
    def smooth_series_from_nodes(cls, points, displacements, spacing: float = 2.0, margin: float = 6.0,
                                 chunk: int | None = None) -> list["DisplacementField"]:
        """Smooth fields through nodal displacements (mm), one per displacement set: the
        thin-plate-spline interpolant of the nodes (:class:`scipy.interpolate.RBFInterpolator`,
        exact at the nodes, smooth between and beyond them), sampled on a grid of
        ``spacing`` mm with ``margin`` mm around the nodes.

        Unlike :meth:`series_from_mesh` (the finite-element interpolation, whose gradient
        jumps across element faces, i.e. at every node), the field has no kinks, as a
        tissue's deformation has none; use it to make images of a deformation that is
        read only at the nodes.

        >>> import numpy as np
        >>> X = np.random.default_rng(0).uniform(0.0, 10.0, (40, 3))
        >>> F = np.array([[0.02, 0.0, 0.01], [0.0, -0.03, 0.0], [0.0, 0.01, -0.1]])
        >>> f = DisplacementField.smooth_series_from_nodes(X, [X @ F.T], spacing=1.0)[0]
        >>> bool(np.allclose(f.at(X), X @ F.T, atol=1e-9))   # affine: reproduced everywhere
        True
        """
        X = np.asarray(points, dtype=float)
        displacements = list(displacements)
        if not displacements:
            return []
        spline = fit(X, displacements, "DisplacementField.smooth_series_from_nodes")
        return cls.from_spline(spline, X, spacing, margin, chunk)

    @classmethod
    def from_spline(cls, spline, X, spacing: float, margin: float, chunk: int | None = None) -> list["DisplacementField"]:
        """``spline``'s displacement sets (:func:`footfe.imaging.thin_plate.fit` through the
        points ``X``, mm) sampled on one grid of ``spacing`` mm reaching ``margin`` mm beyond
        ``X``: one field per set."""
        grid, v = grid_values(spline, X, spacing, margin, chunk)
        return [cls(v[:, c:c + 3].reshape(*grid.shape, 3), grid.spacing, grid.origin, grid.direction.copy())
                for c in range(0, v.shape[1], 3)]

    def at(self, points) -> np.ndarray:
        """Trilinear displacement (n, 3) in mm at physical ``points`` (n, 3); outside the grid
        the nearest grid value is used (constant extrapolation)."""
        pts = np.asarray(points, dtype=float)
        idx = self.grid().physical_to_index(pts).T
        return np.column_stack([
            ndimage.map_coordinates(self.vectors[..., c], idx, order=1, mode="nearest", prefilter=False)
            for c in range(3)
        ])

    def inverse_map(self, x, max_iter: int = 100, tol: float = 1e-6) -> tuple[np.ndarray, float]:
        """Reference points ``X`` with ``X + u(X) = x`` for deformed points ``x`` (n, 3), mm.

        Returns ``(X, residual)`` where residual is the largest ``|X + u(X) - x|`` in mm.
        """
        x = np.asarray(x, dtype=float)
        X = x - self.at(x)
        for _ in range(max_iter):
            X_new = x - self.at(X)
            step = float(np.max(np.abs(X_new - X))) if len(X) else 0.0
            X = X_new
            if step < tol:
                break
        res = float(np.max(np.linalg.norm(X + self.at(X) - x, axis=1))) if len(X) else 0.0
        return X, res


def _locate_hex(X, cells, grid: Image, batch: int = 4000, iters: int = 12):
    """Grid points inside hexahedra: (flat grid index, cell nodes (k, 8), shape-function
    weights (k, 8)), by Newton inversion of the trilinear map in each cell's bounding box."""
    if not np.allclose(grid.direction, np.eye(3)):
        raise ValueError("DisplacementField.from_mesh: the grid must be axis-aligned")
    shape = np.asarray(grid.shape)
    seen = np.zeros(int(np.prod(shape)), dtype=bool)
    where, nodes, weights = [], [], []
    for start in range(0, len(cells), batch):
        c = cells[start:start + batch]
        P = X[c]  # (b, 8, 3)
        ilo = np.ceil(grid.physical_to_index(P.min(axis=1)) - 1e-9).astype(int)
        ihi = np.floor(grid.physical_to_index(P.max(axis=1)) + 1e-9).astype(int)
        ilo = np.clip(ilo, 0, shape - 1)
        ihi = np.minimum(ihi, shape - 1)
        dims = np.maximum(ihi - ilo + 1, 0)
        count = dims.prod(axis=1)
        if count.sum() == 0:
            continue
        owner = np.repeat(np.arange(len(c)), count)
        local = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
        d = dims[owner]
        ijk = ilo[owner] + np.column_stack([local // (d[:, 1] * d[:, 2]), (local // d[:, 2]) % d[:, 1], local % d[:, 2]])
        G = grid.index_to_physical(ijk)
        Pc = P[owner]
        xi = np.zeros((len(G), 3))
        active = np.arange(len(G))
        for it in range(iters):  # Newton on x(xi) = G, only on the points not yet converged
            Pa = Pc[active]
            xa = xi[active]
            N, dN = shape_values(xa), shape_gradients(xa)  # (k, 8), (k, 8, 3)
            r = np.matmul(N[:, None, :], Pa)[:, 0, :] - G[active]
            J = np.matmul(Pa.transpose(0, 2, 1), dN)
            try:
                step = np.linalg.solve(J, r[..., None])[..., 0]
            except np.linalg.LinAlgError:  # a degenerate cell in the batch: solve the regular ones
                ok = np.abs(np.linalg.det(J)) > 1e-12
                step = np.zeros_like(xa)
                step[ok] = np.linalg.solve(J[ok], r[ok][..., None])[..., 0]
            xa = np.clip(xa - step, -2.0, 2.0)
            xi[active] = xa
            moving = np.abs(step).max(axis=1) > 1e-13
            hopeless = (it >= 2) & (np.abs(xa).max(axis=1) > 1.5)
            active = active[moving & ~hopeless]
            if active.size == 0:
                break
        N = shape_values(xi)
        r = np.linalg.norm(np.matmul(N[:, None, :], Pc)[:, 0, :] - G, axis=1)
        inside = np.all(np.abs(xi) <= 1.0 + 1e-7, axis=1) & (r < 1e-6 * max(grid.spacing))
        flat = np.ravel_multi_index(tuple(ijk.T), grid.shape)
        sel = np.flatnonzero(inside)
        sel = sel[~seen[flat[sel]]]
        flat_sel, first = np.unique(flat[sel], return_index=True)
        sel = sel[first]
        seen[flat_sel] = True
        where.append(flat_sel)
        nodes.append(c[owner[sel]])
        weights.append(N[sel])
    if not where:
        return np.zeros(0, dtype=np.int64), np.zeros((0, 8), dtype=np.int64), np.zeros((0, 8))
    return np.concatenate(where), np.concatenate(nodes), np.concatenate(weights)


def _locate_tet(X, grid: Image):
    """Grid points inside the Delaunay tetrahedralisation of the nodes: (flat grid index,
    tet nodes (k, 4), barycentric weights (k, 4)).

    The nodes are jittered by 1 % of their median spacing for the triangulation only:
    meshes built on a regular grid have many co-spherical nodes, for which qhull's point
    location is pathologically slow. Weights are computed from the true node positions
    (exact for affine fields) except in tetrahedra that are flat in the true positions,
    which keep the jittered weights (an error of order 1 % of the node spacing times the
    displacement gradient). Pass ``cells`` for an exact finite-element interpolation.
    """
    from scipy.spatial import Delaunay, cKDTree

    tree = cKDTree(X)
    d_nn = float(np.median(tree.query(X, k=2)[0][:, 1])) or 1.0
    rng = np.random.default_rng(12345)
    tri = Delaunay(X + rng.uniform(-0.01 * d_nn, 0.01 * d_nn, X.shape))
    G = grid.index_to_physical(np.indices(grid.shape).reshape(3, -1).T)
    simplex = np.full(len(G), -1, dtype=np.int64)
    lo, hi = tri.points.min(axis=0), tri.points.max(axis=0)
    inbox = np.flatnonzero(np.all((G >= lo) & (G <= hi), axis=1))
    if inbox.size:
        simplex[inbox] = tri.find_simplex(G[inbox])
    inside = np.flatnonzero(simplex >= 0)
    verts = tri.simplices[simplex[inside]]
    V = X[verts]
    M = np.transpose(V[:, 1:] - V[:, :1], (0, 2, 1))
    good = np.abs(np.linalg.det(M)) > 1e-6 * d_nn**3
    b3 = np.empty((len(inside), 3))
    if good.any():
        b3[good] = np.linalg.solve(M[good], (G[inside[good]] - V[good, 0])[..., None])[..., 0]
    if (~good).any():
        T = tri.transform[simplex[inside[~good]]]
        c = np.einsum("ijk,ik->ij", T[:, :3, :], G[inside[~good]] - T[:, 3, :])
        b3[~good] = np.column_stack([c[:, 1], c[:, 2], 1.0 - c.sum(axis=1)])
    bary = np.column_stack([1.0 - b3.sum(axis=1), b3])
    return inside, verts, bary


class MeshDeformation:
    """The deformation of a hexahedral mesh, ``x = X + u(X)`` with ``u`` the finite-element
    interpolation of nodal displacements (mm), for :func:`warp_image`.

    Inside the deformed mesh a voxel centre's pre-image is exact: the deformed hexahedron
    holding it and its local coordinates are found by Newton's method, and the pre-image
    is the reference point at those coordinates. Outside (air around the foot), the
    grid field of :meth:`DisplacementField.from_mesh` (nearest inside value) is inverted
    by fixed-point iteration.

    Parameters
    ----------
    points : (n, 3) float
        Reference node coordinates (mm).
    displacements : (n, 3) float
        Nodal displacements (mm).
    cells : (m, 8) int
        Hexahedra (VTK / FElupe node order).
    field : DisplacementField, optional
        Outside the mesh; default :meth:`DisplacementField.from_mesh` at 1 mm with 10 mm margin.

    >>> import numpy as np
    >>> from footfe.imaging import Image
    >>> X = np.array([[i, j, k] for k in (0, 4) for j in (0, 4) for i in (0, 4)], float)
    >>> cells = np.array([[0, 1, 3, 2, 4, 5, 7, 6]])
    >>> F = np.diag([1.0, 1.0, 0.8])                          # 20 % compression in z
    >>> m = MeshDeformation(X, X @ F.T - X, cells)
    >>> grid = Image(np.zeros((3, 3, 3)), (1.0, 1.0, 1.0), (1.0, 1.0, 0.8))
    >>> np.round(m.preimages(grid)[0][[0, -1]], 9).tolist()    # z / 0.8
    [[1.0, 1.0, 1.0], [3.0, 3.0, 3.5]]
    """

    def __init__(self, points, displacements, cells, field: DisplacementField | None = None):
        self.points = np.asarray(points, dtype=float)
        self.u = np.asarray(displacements, dtype=float)
        self.cells = np.asarray(cells, dtype=np.int64)
        if self.u.shape != self.points.shape or self.cells.ndim != 2 or self.cells.shape[1] != 8:
            raise ValueError("MeshDeformation: points and displacements must be (n, 3) mm, cells (m, 8) hexahedra")
        self.field = field if field is not None else DisplacementField.from_mesh(
            self.points, self.u, self.cells, spacing=1.0, margin=10.0)
        self._cached = None

    def preimages(self, grid: Image, max_iter: int = 100, tol: float = 1e-6) -> tuple[np.ndarray, float]:
        """Reference points (n_voxels, 3) of the voxel centres of ``grid`` (flat, C order)
        and the largest fixed-point residual (mm) of those outside the deformed mesh."""
        key = (grid.shape, tuple(grid.spacing), tuple(grid.origin), max_iter, tol)
        if self._cached is not None and self._cached[0] == key:  # warp_series: several images, one grid
            return self._cached[1]
        where, nodes, weights = _locate_hex(self.points + self.u, self.cells, grid)
        X = np.empty((int(np.prod(grid.shape)), 3))
        X[where] = np.einsum("ij,ijk->ik", weights, self.points[nodes])
        rest = np.ones(len(X), dtype=bool)
        rest[where] = False
        ids = np.flatnonzero(rest)
        X[ids], res = self.field.inverse_map(grid.index_to_physical(np.column_stack(np.unravel_index(ids, grid.shape))),
                                             max_iter=max_iter, tol=tol)
        self._cached = (key, (X, res))
        return X, res


def warp_image(image: Image, displacement: DisplacementField | MeshDeformation, order: int = 1,
               fill_value: float = 0.0,
               output_grid: Image | None = None, max_iter: int = 100, tol: float = 1e-6,
               chunk: int = 2_000_000) -> Image:
    """The image of the deformed configuration: ``out(x) = image(X)`` with ``X + u(X) = x``.

    Parameters
    ----------
    image : Image
        Reference (unloaded) image or label volume.
    displacement : DisplacementField, MeshDeformation or SplineDeformation
        ``u(X)`` in mm, defined on reference positions (a :class:`MeshDeformation`
        maps the voxels inside the deformed mesh back exactly, a :class:`~footfe.imaging.spline_deformation.SplineDeformation`
        through the spline itself).
    order : {0, 1, 3}
        0 = nearest (label volumes, keeps the dtype), 1 = trilinear (intensities), 3 = cubic
        B-spline (:class:`~footfe.imaging.bspline.BSplineImage`; band-limited intensities).
    fill_value : float
        Value where ``X`` falls outside the reference image.
    output_grid : Image, optional
        Grid of the result (default: the reference image's grid).
    max_iter, tol : int, float
        Fixed-point iteration limit and step tolerance (mm). A ``RuntimeWarning`` is
        issued if the residual ``|X + u(X) - x|`` stays above ``100 * tol`` (the iteration
        diverges when ``|grad u| >= 1``).
    """
    grid = output_grid if output_grid is not None else image
    if order not in (0, 1, 3):
        raise ValueError(f"warp_image: order must be 0 (nearest), 1 (trilinear) or 3 (cubic B-spline), got {order!r}")
    X, worst = preimages(displacement, grid, max_iter, tol, chunk)
    _warn_residual(worst, max_iter, tol)
    return _read(image, X, grid, order, fill_value)


def preimages(displacement, grid: Image, max_iter: int = 100, tol: float = 1e-6,
              chunk: int = 2_000_000) -> tuple[np.ndarray, float]:
    """Reference points (n_voxels, 3) of ``grid``'s voxel centres (flat, C order) under
    ``displacement`` (any deformation :func:`warp_image` accepts) and the largest residual
    (mm) of the inverse map."""
    if hasattr(displacement, "preimages"):  # MeshDeformation, SplineDeformation
        return displacement.preimages(grid, max_iter, tol)
    n = int(np.prod(grid.shape))
    X = np.empty((n, 3))
    worst = 0.0
    for start in range(0, n, chunk):
        ids = np.arange(start, min(n, start + chunk))
        x = grid.index_to_physical(np.column_stack(np.unravel_index(ids, grid.shape)))
        X[ids], res = displacement.inverse_map(x, max_iter=max_iter, tol=tol)
        worst = max(worst, res)
    return X, worst


def _warn_residual(worst: float, max_iter: int, tol: float) -> None:
    if worst > 100 * tol:
        warnings.warn(f"warp_image: inverse mapping residual {worst:.3g} mm after {max_iter} iterations "
                      f"(|grad u| close to or above 1?)", RuntimeWarning, stacklevel=3)


def _read(image: Image, X: np.ndarray, grid: Image, order: int, fill_value: float) -> Image:
    """``image`` read at the pre-images ``X`` of ``grid``'s voxels (nearest, trilinear or cubic)."""
    from .sample import sample

    if order == 3:
        from .bspline import BSplineImage

        out = BSplineImage(image).values(X, fill_value=fill_value)
    else:
        out = sample(image, X, order=order, fill_value=fill_value)
    out = out.astype(image.array.dtype if order == 0 else float, copy=False)
    return Image(out.reshape(grid.shape), grid.spacing, grid.origin, grid.direction.copy())


def warp_series(images: dict[str, Image], fields, label_keys=("labels",), max_iter: int = 100, tol: float = 1e-6,
                fill_value: float = 0.0, chunk: int = 2_000_000) -> list[dict[str, Image]]:
    """Warp a set of reference images (e.g. ``{"mri": ..., "labels": ...}``) by each field of
    ``fields`` (one per load level); keys in ``label_keys`` are warped with nearest sampling,
    the others trilinearly (as :func:`warp_image`). The pre-images of a field are computed
    once for all images on one grid."""
    out = []
    for f in fields:
        level, seen = {}, {}
        for k, img in images.items():
            key = (img.shape, img.spacing, img.origin, img.direction.tobytes())
            if key not in seen:
                seen[key] = preimages(f, img, max_iter, tol, chunk)
                _warn_residual(seen[key][1], max_iter, tol)
            level[k] = _read(img, seen[key][0], img, 0 if k in label_keys else 1, fill_value)
        out.append(level)
    return out
