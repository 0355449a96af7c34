"""Contact items for the forefoot model (FElupe items; units mm, N, MPa).

Rigid contacts extend FElupe's ``ContactRigidBase`` (node-to-surface penalty contact with
Coulomb friction, stick/slip return mapping and a consistent tangent; a centre point
carries the rigid body's translation). A new rigid shape only supplies its gap, normal
and curvature, here:

* :class:`RigidPlaneContact` -- the floor (infinite plane), friction ``mu = 0.5`` by default.
* :class:`RigidDiskContact` -- a circular plate of given diameter (114.3 mm in the
  study); displacement-controlled (``Boundary`` on the centre point) or force-controlled
  (centre point's normal component free, a ``PointLoad`` on it). Under force control a
  lost contact raises :class:`NoContactError` instead of a singular matrix.
* :class:`RigidSurfaceContact` -- an arbitrary fixed rigid surface (the dorsal cast) from
  a triangle surface (closest-point projection) or a :class:`SignedDistanceGrid`.

Every rigid contact has an augmented-Lagrangian option: :meth:`augment` (call after a
converged load step, then re-solve) moves the multiplier into a per-node gap offset so
that the penetration goes to zero with a moderate penalty; :func:`solve_augmented`
loops this. The offsets need constant multipliers (``items=None``).

The deformable-deformable contact (plantar skin on a foam mat) is in
:mod:`footfe.solve.items.surface_contact`; outputs (pressure, shear, area, centre of
pressure, sensor grid) in :mod:`footfe.solve.items.contact_output`.

Example
-------
>>> import numpy as np, felupe as fem
>>> from footfe.solve.items import RigidDiskContact
>>> mesh = fem.Cube(n=3)
>>> mesh.update(points=np.vstack([mesh.points, [0.5, 0.5, -0.1]]))
>>> field = fem.FieldContainer([fem.Field(fem.RegionHexahedron(mesh), dim=3)])
>>> plate = RigidDiskContact(field, np.flatnonzero(mesh.points[:-1, 2] == 0), -1,
...                          diameter=114.3, friction=0.0, multiplier=10.0)
>>> plate.diameter
114.3
"""

from __future__ import annotations

import numpy as np
from felupe.mechanics._contact import ContactRigidBase
from scipy.spatial import cKDTree

__all__ = [
    "NoContactError",
    "RigidPlaneContact",
    "RigidDiskContact",
    "RigidSurfaceContact",
    "SignedDistanceGrid",
    "TriangleSurface",
    "solve_augmented",
]

#: Gap (mm) reported for points outside a bounded rigid surface: never in contact.
FAR = 1.0e6


class NoContactError(RuntimeError):
    """A force-controlled rigid body touches no node: its position is undetermined."""


class _RigidContact(ContactRigidBase):
    """Shared part of footfe's rigid contacts: augmented-Lagrangian gap offsets and the
    no-contact check of force-controlled bodies."""

    def _setup(self, name, force_controlled, augmented, smoothing=0.0):
        self.name = name
        self.force_controlled = bool(force_controlled)
        self.augmented = bool(augmented)
        self.offset = None  # per point, mm; set lazily (needs len(points))
        if not smoothing >= 0:
            raise ValueError(f"contact {name!r}: smoothing must be >= 0 mm, got {smoothing!r}")
        self.smoothing = float(smoothing)

    def _kinematics(self, dx):
        gap, normal, curvature = self._surface(dx)
        if self.offset is not None:
            gap = gap - self.offset
        # nodes up to `smoothing` above the surface take part (see _evaluate)
        return gap - self.smoothing, normal, curvature

    def _evaluate(self, field=None):
        """FElupe's trial state, with the normal penalty smoothed (C1) around zero gap:
        ``f = k (s + eps)^2 / (4 eps)`` for penetrations ``|s| < eps`` and ``k s``
        beyond; this stops nodes at the rim of the contact patch from toggling in and
        out between Newton iterations (the friction limit keeps FElupe's value)."""
        trial = super()._evaluate(field)
        eps = self.smoothing
        if eps == 0 or len(trial.contact) == 0:
            return trial
        k = self.multipliers.normal
        g_all, n_all, h_all = self._kinematics(trial.dx)  # all points: per-point planes index by point
        g_eff, n = g_all[trial.contact], np.asarray(n_all)[trial.contact]
        s = -(g_eff + eps)  # true penetration
        band = s < eps
        f_true = np.where(band, k * (s + eps) ** 2 / (4 * eps), k * s)
        df = np.where(band, k * (s + eps) / (2 * eps), k)
        # FElupe's vector is k g_eff n (= -(k s + k eps) n); replace its normal part
        force = trial.force + ((-f_true) - k * g_eff)[:, None] * n
        nn = np.einsum("ai,aj->aij", n, n)
        stiffness = trial.stiffness + (df - k)[:, None, None] * nn
        if h_all is not None and self.curvature == "trial":
            # on a curved surface the normal force turns with the normal: FElupe's
            # consistent term is k g_eff H, that of the smoothed force -f_true H
            stiffness = stiffness + ((-f_true) - k * g_eff)[:, None, None] * h_all[trial.contact]
        return trial._replace(force=force, stiffness=stiffness)

    def sparsity(self):
        """Pattern (csr of ones) of every coupling this contact can add: each candidate
        node with itself and with the centre point. The solver analyses it once, so
        nodes entering contact do not trigger a new symbolic factorization."""
        from felupe.mechanics._contact._base import _assemble_matrix

        dof = self.field[0].indices.dof
        dim = self.mesh.dim
        return _assemble_matrix(dof[self.points], dof[self.centerpoint], np.ones((len(self.points), dim, dim)),
                                self.mesh.npoints * dim, float)

    def _surface(self, dx):  # pragma: no cover - abstract
        raise NotImplementedError

    def _vector(self, field=None, parallel=False):
        force = super()._vector(field, parallel)
        if self.force_controlled and not np.any(self.results.active):
            raise NoContactError(
                f"contact {self.name!r}: the force-controlled rigid body touches none of its "
                f"{len(self.points)} candidate nodes, so its position is undetermined "
                "(start it in contact, reduce the load step, or check its position and size)"
            )
        return force

    def nodal_forces(self):
        """Contact forces (N) on the candidate nodes, ``(n, dim)``, for the current state
        (zero where the node is not in contact)."""
        trial = self._evaluate()
        f = np.zeros((len(self.points), self.mesh.dim))
        f[trial.contact] = -trial.force
        return f

    def normals(self):
        """Outward surface normals at the candidate nodes (current state), ``(n, dim)``."""
        return np.array(self._surface(self._gap_vectors())[1])

    def gaps(self):
        """True gaps (mm, without augmented offsets) of the candidate nodes."""
        return np.array(self._surface(self._gap_vectors())[0])

    def augment(self) -> float:
        """Augmented-Lagrangian update after a converged step: the current contact forces
        become gap offsets, ``o <- max(0, o - g)``. Returns the largest penetration (mm)
        of the state just converged (before the update)."""
        if not self.augmented:
            raise ValueError(f"contact {self.name!r} was created with augmented=False")
        if self.items is not None and self.multiplier_update != "once":
            raise ValueError("augmented contact needs constant multipliers (items=None)")
        g = self.gaps()
        off = np.zeros_like(g) if self.offset is None else self.offset
        self.offset = np.maximum(0.0, off - g)
        return float(max(0.0, -g.min())) if g.size else 0.0

    def checkpoint(self):
        """Checkpoint of the state variables and the augmented offsets."""
        cp = super().checkpoint()
        cp["offset"] = None if self.offset is None else self.offset.copy()
        return cp

    def restore(self, checkpoint):
        """Restore a :meth:`checkpoint`."""
        super().restore(checkpoint)
        off = checkpoint.get("offset")
        self.offset = None if off is None else off.copy()


def _unit(v, what):
    v = np.asarray(v, dtype=float)
    n = np.linalg.norm(v)
    if v.shape != (3,) or not n > 0:
        raise ValueError(f"{what} must be a non-zero 3-vector, got {v!r}")
    return v / n


class RigidPlaneContact(_RigidContact):
    """Rigid plane (floor) through the centre point with outward ``normal``.

    Parameters
    ----------
    field : FieldContainer
        Displacement field (mm) first.
    points : (n,) int
        Candidate nodes (e.g. the plantar skin nodes).
    centerpoint : int
        Mesh point carrying the plane's translation (an extra point).
    normal : (3,)
        Outward normal of the plane (towards the foot), ``+z`` for the floor.
    friction : float
        Coulomb coefficient (default 0.5); 0 is frictionless.
    augmented : bool
        Allow :meth:`augment` (augmented Lagrangian).
    force_controlled : bool
        Raise :class:`NoContactError` when no node is in contact.
    smoothing : float, mm
        Half-width of the C1 quadratic transition of the normal penalty around zero gap
        (0: FElupe's plain penalty). About 1 % of the element size stops rim nodes
        from toggling in and out of contact.
    **kwargs
        Passed to ``felupe.mechanics.ContactRigidBase`` (``multiplier``,
        ``multiplier_tangential``, ``items``, ``elastic_slip``, ...).
    """

    def __init__(self, field, points, centerpoint, normal=(0.0, 0.0, 1.0), friction=0.5,
                 augmented=False, force_controlled=False, smoothing=0.0, name="plane", **kwargs):
        self.normal = _unit(normal, "plane normal")
        self._setup(name, force_controlled, augmented, smoothing)
        super().__init__(field, points, centerpoint, friction=friction, **kwargs)

    def _surface(self, dx):
        return dx @ self.normal, np.broadcast_to(self.normal, dx.shape), None


class RigidDiskContact(RigidPlaneContact):
    """Rigid circular plate of ``diameter`` (mm), centred at the centre point.

    Nodes whose projection falls outside the disk are not in contact (the rim is a
    sharp edge; nodes sliding off the plate lose contact).

    Parameters
    ----------
    diameter : float, mm
        Plate diameter (114.3 mm in the study).
    edge_radius : float, mm
        Radius of a rounded rim (0: a sharp edge). With a sharp edge the gap of a node
        that lies below the plate's face jumps from a penetration to "far" as it crosses
        the rim, so its contact force jumps and Newton can cycle between the two states
        (the 40k phantom's first level, docs/solve.md). A rounded rim (a quarter torus
        of this radius, ending ``diameter / 2`` from the centre) keeps the gap and its
        normal continuous; inside ``diameter / 2 - edge_radius`` nothing changes.
    curvature : "converged", "trial" or None
        FElupe's choice of the gap in the rim's curvature term of the tangent (the normal
        force turning with the normal). Default "converged" (FElupe's): the term is lagged
        by an increment, bounded by the converged normal forces. "trial" is the consistent
        linearization (the smoothed penalty's share included); measured on the 26k MRI
        scenario it takes more Newton iterations, not fewer (docs/solve.md, "Session 10").
        A flat face has no such term.
    Others as :class:`RigidPlaneContact`.

    Raises
    ------
    NoContactError
        If ``force_controlled`` and no candidate node lies over the disk.
    """

    def __init__(self, field, points, centerpoint, diameter, normal=(0.0, 0.0, 1.0), friction=0.5,
                 name="plate", edge_radius=0.0, curvature="converged", **kwargs):
        if not np.isfinite(diameter) or not diameter > 0:
            raise ValueError(f"plate diameter must be a positive number of mm, got {diameter!r}")
        if not 0.0 <= edge_radius < 0.5 * diameter:
            raise ValueError(f"plate edge_radius must be in [0, diameter / 2) mm, got {edge_radius!r}")
        self.diameter = float(diameter)
        self.radius = 0.5 * self.diameter
        self.edge_radius = float(edge_radius)
        super().__init__(field, points, centerpoint, normal=normal, friction=friction, name=name,
                         curvature=curvature, **kwargs)
        if self.force_controlled:
            rho = self._radial(self._gap_vectors())
            if not np.any(rho <= self.radius):
                raise NoContactError(
                    f"contact {name!r}: none of the {len(self.points)} candidate nodes lies over the "
                    f"plate of diameter {self.diameter} mm centred at {self.mesh.points[self.centerpoint]}"
                )

    def _radial(self, dx):
        inplane = dx - np.outer(dx @ self.normal, self.normal)
        return np.linalg.norm(inplane, axis=1)

    def _surface(self, dx):
        gap = dx @ self.normal
        if self.edge_radius == 0.0:
            gap = np.where(self._radial(dx) <= self.radius, gap, FAR)
            return gap, np.broadcast_to(self.normal, dx.shape), None
        return self._rounded(dx, gap)

    def _rounded(self, dx, gn):
        """Gap, normal and curvature (the gap's Hessian) with the rounded rim: over the
        flat face the plane's; over the rim the distance to the torus' core circle (radius
        ``radius - edge_radius``, ``edge_radius`` below the face) less ``edge_radius``;
        beside the plate, below the core circle, far."""
        rf, rc = self.edge_radius, self.radius - self.edge_radius
        n0 = self.normal
        inplane = dx - np.outer(gn, n0)
        rho = np.linalg.norm(inplane, axis=1)
        dim = dx.shape[1]
        gap = gn.copy()
        normal = np.array(np.broadcast_to(n0, dx.shape))
        curvature = np.zeros((len(dx), dim, dim))
        rim = rho > rc
        gap[rim & (gn <= -rf)] = FAR  # beside the plate (a penetration that deep never occurs)
        on = rim & (gn > -rf)
        if np.any(on):
            e_rho = inplane[on] / rho[on, None]
            d_rho, d_n = rho[on] - rc, gn[on] + rf
            dist = np.hypot(d_rho, d_n)
            nrm = (d_rho / dist)[:, None] * e_rho + (d_n / dist)[:, None] * n0
            gap[on] = dist - rf
            normal[on] = nrm
            # Hessian of the distance to a circle: (I - n n - t t) / dist in the meridian
            # plane, plus the hoop term (n . e_rho) / rho along the tangent t
            t = np.cross(n0, e_rho)
            nn = np.einsum("ai,aj->aij", nrm, nrm)
            tt = np.einsum("ai,aj->aij", t, t)
            curvature[on] = ((np.eye(dim) - nn - tt) / dist[:, None, None]
                             + (d_rho / dist / rho[on])[:, None, None] * tt)
        return gap, normal, curvature


class SignedDistanceGrid:
    """Signed distance (mm) on a regular grid: trilinear values and normals.

    Parameters
    ----------
    origin : (3,) mm
        Coordinates of ``values[0, 0, 0]``.
    spacing : float or (3,) mm
        Grid spacing.
    values : (nx, ny, nz) float, mm
        Signed distance, negative inside the rigid body.

    Points outside the grid are far away (gap :data:`FAR`).

    >>> import numpy as np
    >>> ax = np.linspace(-2, 2, 41)
    >>> X, Y, Z = np.meshgrid(ax, ax, ax, indexing="ij")
    >>> sdf = SignedDistanceGrid((-2, -2, -2), 0.1, np.sqrt(X**2 + Y**2 + Z**2) - 1.0)
    >>> g, n = sdf.evaluate(np.array([[0.0, 0.0, 1.5]]))
    >>> round(float(g[0]), 3), np.round(n[0], 3).tolist()
    (0.5, [0.0, 0.0, 1.0])
    """

    def __init__(self, origin, spacing, values):
        self.values = np.asarray(values, dtype=float)
        if self.values.ndim != 3 or min(self.values.shape) < 2:
            raise ValueError(f"signed-distance values must be a 3-D array with >= 2 points per axis, got {self.values.shape}")
        if not np.all(np.isfinite(self.values)):
            raise ValueError("signed-distance values must be finite")
        self.origin = np.asarray(origin, dtype=float).reshape(3)
        self.spacing = np.broadcast_to(np.asarray(spacing, dtype=float), (3,)).copy()
        if not np.all(self.spacing > 0):
            raise ValueError(f"signed-distance spacing must be > 0, got {spacing!r}")
        # nodal gradients by central differences, interpolated like the values: second
        # order accurate and continuous normals (a trilinear derivative is neither)
        self._grad = np.stack(np.gradient(self.values, *self.spacing, edge_order=2), axis=-1)

    def evaluate(self, x):
        """Signed distances ``(n,)`` and unit normals ``(n, 3)`` (gradient direction)."""
        x = np.asarray(x, dtype=float)
        s = (x - self.origin) / self.spacing
        shape = np.array(self.values.shape)
        inside = np.all((s >= 0) & (s <= shape - 1), axis=1)
        i = np.clip(np.floor(s).astype(int), 0, shape - 2)
        f = np.clip(s - i, 0.0, 1.0)
        gap = np.full(len(x), FAR)
        grad = np.zeros((len(x), 3))
        grad[:, 2] = 1.0
        val = np.zeros(len(x))
        g = np.zeros((len(x), 3))
        for corner in np.ndindex(2, 2, 2):
            c = np.array(corner)
            w = np.where(c, f, 1 - f).prod(axis=1)
            at = (i[:, 0] + c[0], i[:, 1] + c[1], i[:, 2] + c[2])
            val += self.values[at] * w
            g += self._grad[at] * w[:, None]
        gap[inside] = val[inside]
        norm = np.linalg.norm(g, axis=1)
        ok = inside & (norm > 0)
        grad[ok] = g[ok] / norm[ok, None]
        return gap, grad

    @classmethod
    def from_function(cls, fun, lower, upper, spacing):
        """Sample ``fun((n, 3) points) -> (n,)`` signed distances on a box grid."""
        lower, upper = np.asarray(lower, float), np.asarray(upper, float)
        n = np.maximum(2, np.ceil((upper - lower) / spacing).astype(int) + 1)
        axes = [lower[a] + spacing * np.arange(n[a]) for a in range(3)]
        P = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        return cls(lower, spacing, np.asarray(fun(P), float).reshape(tuple(n)))


def closest_on_triangles(p, a, b, c):
    """Closest points on triangles (a, b, c) to points p, all (n, 3) (Ericson, RTCD 5.1.5)."""
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = np.einsum("ij,ij->i", ab, ap), np.einsum("ij,ij->i", ac, ap)
    bp = p - b
    d3, d4 = np.einsum("ij,ij->i", ab, bp), np.einsum("ij,ij->i", ac, bp)
    cp = p - c
    d5, d6 = np.einsum("ij,ij->i", ab, cp), np.einsum("ij,ij->i", ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    denom = va + vb + vc
    denom = np.where(denom == 0, 1.0, denom)
    v = vb / denom
    w = vc / denom
    out = a + ab * v[:, None] + ac * w[:, None]  # interior
    with np.errstate(divide="ignore", invalid="ignore"):
        # edges
        m = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
        t = np.where(m, d1 / (d1 - d3), 0)
        out = np.where(m[:, None], a + t[:, None] * ab, out)
        m2 = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
        t = np.where(m2, d2 / (d2 - d6), 0)
        out = np.where(m2[:, None], a + t[:, None] * ac, out)
        m3 = (va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0)
        t = np.where(m3, (d4 - d3) / ((d4 - d3) + (d5 - d6)), 0)
        out = np.where(m3[:, None], b + t[:, None] * (c - b), out)
    # vertices
    out = np.where(((d1 <= 0) & (d2 <= 0))[:, None], a, out)
    out = np.where(((d3 >= 0) & (d4 <= d3))[:, None], b, out)
    out = np.where(((d6 >= 0) & (d5 <= d6))[:, None], c, out)
    return out


class TriangleSurface:
    """A rigid triangle surface (mm): closest-point projection, with the normal
    interpolated from area-weighted vertex normals (continuous over edges) and the gap
    measured along it (equal to the signed distance on flat parts).

    Parameters
    ----------
    vertices : (nv, 3) mm
    faces : (nf, 3) int
        Triangles, oriented so that the right-hand normal points *out of* the rigid
        body, towards the deformable body.
    neighbours : int
        Triangles (nearest by centroid) searched per query point.
    """

    def __init__(self, vertices, faces, neighbours=12):
        self.vertices = np.asarray(vertices, dtype=float)
        self.faces = np.asarray(faces, dtype=np.int64)
        if self.vertices.ndim != 2 or self.vertices.shape[1] != 3:
            raise ValueError(f"surface vertices must have shape (n, 3), got {self.vertices.shape}")
        if self.faces.ndim != 2 or self.faces.shape[1] != 3 or len(self.faces) == 0:
            raise ValueError(f"surface faces must have shape (m, 3), m > 0, got {self.faces.shape}")
        if self.faces.min() < 0 or self.faces.max() >= len(self.vertices):
            raise ValueError("surface faces reference vertices that do not exist")
        tri = self.vertices[self.faces]
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        area2 = np.linalg.norm(n, axis=1)
        if np.any(area2 == 0):
            raise ValueError("surface has degenerate (zero-area) triangles")
        self.face_normals = n / area2[:, None]
        vn = np.zeros_like(self.vertices)
        np.add.at(vn, self.faces, np.repeat(n[:, None], 3, axis=1))  # area-weighted
        norm = np.linalg.norm(vn, axis=1)
        self.vertex_normals = np.divide(vn, norm[:, None], out=np.zeros_like(vn), where=norm[:, None] > 0)
        self._tree = cKDTree(tri.mean(axis=1))
        self.k = int(min(neighbours, len(self.faces)))

    def evaluate(self, x):
        """Signed distances ``(n,)`` (negative behind the surface) and unit normals."""
        x = np.asarray(x, dtype=float)
        _, idx = self._tree.query(x, k=self.k)
        idx = idx.reshape(len(x), -1)
        best_d = np.full(len(x), np.inf)
        best_c = np.zeros_like(x)
        best_f = np.zeros(len(x), dtype=np.int64)
        for col in range(idx.shape[1]):
            f = idx[:, col]
            tri = self.vertices[self.faces[f]]
            c = closest_on_triangles(x, tri[:, 0], tri[:, 1], tri[:, 2])
            d = np.linalg.norm(x - c, axis=1)
            better = d < best_d
            best_d[better], best_c[better], best_f[better] = d[better], c[better], f[better]
        # normal interpolated from the vertex normals at the closest point (continuous
        # across edges, so nodes do not flip between facets); gap along that normal
        f = self.faces[best_f]
        tri = self.vertices[f]
        ab, ac, ap = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0], best_c - tri[:, 0]
        d00, d01, d11 = (np.einsum("ij,ij->i", u, v) for u, v in ((ab, ab), (ab, ac), (ac, ac)))
        d20, d21 = np.einsum("ij,ij->i", ap, ab), np.einsum("ij,ij->i", ap, ac)
        den = d00 * d11 - d01 * d01
        v = (d11 * d20 - d01 * d21) / den
        w = (d00 * d21 - d01 * d20) / den
        normal = ((1 - v - w)[:, None] * self.vertex_normals[f[:, 0]] + v[:, None] * self.vertex_normals[f[:, 1]]
                  + w[:, None] * self.vertex_normals[f[:, 2]])
        normal /= np.linalg.norm(normal, axis=1, keepdims=True)
        return np.einsum("ij,ij->i", x - best_c, normal), normal


class RigidSurfaceContact(_RigidContact):
    """Frictionless (by default) contact with an arbitrary rigid surface.

    Parameters
    ----------
    surface : TriangleSurface or SignedDistanceGrid
        The rigid surface in reference coordinates (it moves with the centre point).
    small_sliding : bool
        Abaqus-style *small sliding*: each node meets the surface's tangent plane at its
        closest point in the reference configuration (fixed gap direction and anchor),
        instead of a closest-point projection in every iteration. Exact for nodes that
        slide little compared with the surface's radius of curvature (the error of the
        gap is about slip^2 / (2 R)); the contact is then smooth, so Newton converges
        quadratically where the projection switches triangles or misses the curvature
        term. Frictionless only.
    Others as :class:`RigidPlaneContact`.
    """

    def __init__(self, field, points, centerpoint, surface, friction=0.0, name="surface", small_sliding=False,
                 **kwargs):
        if not hasattr(surface, "evaluate"):
            raise ValueError("surface must be a TriangleSurface or a SignedDistanceGrid")
        if small_sliding and friction != 0:
            raise ValueError(f"contact {name!r}: small_sliding is frictionless only, got friction={friction!r}")
        self.surface = surface
        self.small_sliding = bool(small_sliding)
        if self.small_sliding:
            X = np.asarray(field.region.mesh.points[np.asarray(points)], dtype=float)
            g0, n0 = surface.evaluate(X)
            self._anchor, self._anchor_normal = X - g0[:, None] * n0, np.asarray(n0, dtype=float)
        self._setup(name, kwargs.pop("force_controlled", False), kwargs.pop("augmented", False),
                    kwargs.pop("smoothing", 0.0))
        # the centre's reference position, needed by _surface before super().__init__
        self._centre0 = np.asarray(field.region.mesh.points[centerpoint], dtype=float)
        super().__init__(field, points, centerpoint, friction=friction, **kwargs)

    def _surface(self, dx):
        x = self._centre0 + dx
        if self.small_sliding:
            if len(x) != len(self._anchor):
                raise RuntimeError("small-sliding contact evaluated on a subset of its points")
            return np.einsum("ij,ij->i", x - self._anchor, self._anchor_normal), self._anchor_normal, None
        gap, normal = self.surface.evaluate(x)
        return gap, normal, None


def solve_augmented(run, contacts, tol=1e-3, maxiter=10):
    """Augmented-Lagrangian loop: ``run()`` solves the current load step (e.g. a FElupe
    ``Job.evaluate``), then every contact is augmented until the largest penetration is
    below ``tol`` (mm). Returns the list of penetrations per pass."""
    history = []
    for _ in range(maxiter):
        run()
        pen = max(c.augment() for c in contacts)
        history.append(pen)
        if pen <= tol:
            return history
    raise RuntimeError(f"augmented Lagrangian: penetration {history[-1]:.3g} mm > tol {tol} after {maxiter} passes")
