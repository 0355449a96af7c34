"""Deformable-deformable contact: slave nodes on master quad facets (units mm, N).

The plantar skin nodes (slaves) touch the top facets of the foam mat (masters). Each
master quad is split into two triangles; at the start of each increment a slave picks
the closest triangle (closest point, current configuration) and keeps it until the
increment converged (small sliding per increment: the residual stays smooth while the
mat deforms); before an increment is accepted :meth:`NodeToSurfaceContact.reselect` checks
that a fresh choice at the converged state changes nothing that carries force. The slave meets the plane of that triangle: the gap is
``g = (x_s - x_m) . n`` with the triangle's outward normal ``n`` and the projected point
``x_m = sum N_a x_a`` (barycentric weights ``N_a``, extended past the triangle's edges).
Penalty normal force ``-k g n`` (``g < 0``; smoothed quadratically within ``|g| < eps``
so the active set does not chatter) on the slave and its opposite, distributed by
``N_a``, on the master nodes (the friction force too).

Coulomb friction: a sticking slave is tied to a material point of the master surface
(the *anchor*: a triangle and barycentric weights ``M_a``) by a tangential penalty
``k_t``; the trial tangential force ``-k_t P_t (x_s - x_anchor)`` is returned to the
cone ``mu f_n`` when it exceeds it and the anchor moves along (return mapping, like
FElupe's rigid contacts). A slave that comes into contact is anchored at its projection.

Tangent: exact (checked against finite differences of the residual on every node):
the penalty forces, the redistribution of the force by the moving projection weights,
the rotation of the master normal and of the tangent plane the slip is measured in, the
slip direction, the friction limit and the force-proportional tangential penalty of an
``elastic_slip``.

Why hand-written: FElupe 11.3 has rigid-surface contacts only.

Example
-------
>>> import numpy as np, felupe as fem
>>> from footfe.solve.items import NodeToSurfaceContact
>>> a, b = fem.Cube(a=(0, 0, 0), b=(2, 2, 1), n=3), fem.Cube(a=(0.5, 0.5, 1.0), b=(1.5, 1.5, 2), n=2)
>>> mesh = fem.Mesh(np.vstack([a.points, b.points]), np.vstack([a.cells, b.cells + a.npoints]), "hexahedron")
>>> field = fem.FieldContainer([fem.Field(fem.RegionHexahedron(mesh), dim=3)])
>>> top = a.cells[:, 4:][np.all(np.isclose(a.points[a.cells[:, 4:], 2], 1.0), axis=1)]
>>> slaves = a.npoints + np.flatnonzero(np.isclose(b.points[:, 2], 1.0))
>>> c = NodeToSurfaceContact(field, slaves, top, multiplier=1.0)
>>> len(c.points), len(c.triangles)
(4, 8)
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from felupe.mechanics import Assemble, Results
from scipy.sparse import coo_matrix
from scipy.spatial import cKDTree

from .rigid_contact import closest_on_triangles
from .surface_tangent import local_tangents

__all__ = ["NodeToSurfaceContact", "outward_quads"]


def outward_quads(mesh, quads) -> np.ndarray:
    """The boundary ``quads`` (or triangles) re-oriented so that their right-hand normals
    point away from the cell that owns each of them (the sets of a mesh are not
    trusted). ``mesh`` has ``points`` and ``cells`` (a FootMesh or a felupe Mesh)."""
    import scipy.sparse as sp

    quads = np.asarray(quads, dtype=np.int64)
    m, n, nc = len(quads), len(mesh.points), len(mesh.cells)
    k = quads.shape[1]
    inc = sp.csr_matrix((np.ones(mesh.cells.size), (np.repeat(np.arange(nc), mesh.cells.shape[1]),
                                                    mesh.cells.ravel())), shape=(nc, n))
    sel = sp.csr_matrix((np.ones(k * m), (quads.ravel(), np.repeat(np.arange(m), k))), shape=(n, m))
    hits = (inc @ sel).tocoo()
    owner = np.full(m, -1)
    full = hits.data >= k
    owner[hits.col[full]] = hits.row[full]
    if np.any(owner < 0):
        raise ValueError(f"{int(np.sum(owner < 0))} surface quads belong to no hexahedron of the mesh")
    x = mesh.points[quads]
    if k == 4:
        normal = np.cross(x[:, 2] - x[:, 0], x[:, 3] - x[:, 1])
    else:
        normal = np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0])
    inward = np.einsum("ij,ij->i", normal, x.mean(axis=1) - mesh.points[mesh.cells[owner]].mean(axis=1)) < 0
    out = quads.copy()
    out[inward] = out[inward][:, ::-1]
    return out


def _stick_slip(z, delta):
    """Friction force over the Coulomb limit, ``phi(z)``, and ``phi'(z)`` for the trial
    force ratio ``z >= 0``: ``z`` (stick) up to ``1 - delta``, 1 (slide) from ``1 + delta``
    on, a C1 quadratic between (``phi <= 1``: the cone holds); ``delta = 0``: the sharp
    Coulomb switch at ``z = 1``."""
    if delta == 0:
        return np.minimum(z, 1.0), np.where(z > 1.0, 0.0, 1.0)
    zc = np.minimum(z, 1.0 + delta)
    phi = np.where(zc <= 1.0 - delta, zc, zc - (zc - 1.0 + delta) ** 2 / (4.0 * delta))
    dphi = np.where(zc <= 1.0 - delta, 1.0, (1.0 + delta - zc) / (2.0 * delta))
    return np.where(np.isfinite(z), phi, 1.0), np.where(np.isfinite(z), dphi, 0.0)


def _barycentric(p, a, b, c):
    v0, v1, v2 = b - a, c - a, p - a
    d00 = np.einsum("ij,ij->i", v0, v0)
    d01 = np.einsum("ij,ij->i", v0, v1)
    d11 = np.einsum("ij,ij->i", v1, v1)
    d20 = np.einsum("ij,ij->i", v2, v0)
    d21 = np.einsum("ij,ij->i", v2, v1)
    den = d00 * d11 - d01 * d01
    v = (d11 * d20 - d01 * d21) / den
    w = (d00 * d21 - d01 * d20) / den
    return np.stack([1 - v - w, v, w], axis=1)


class NodeToSurfaceContact:
    """Penalty node-to-surface contact between two deformable bodies (FElupe item).

    Parameters
    ----------
    field : FieldContainer
        Displacement field (mm) first.
    points : (n,) int
        Slave nodes (e.g. the plantar skin).
    facets : (m, 4) or (m, 3) int
        Master facets (e.g. the mat's top quads), outward oriented (towards the slaves);
        the orientation is checked against the slaves' side.
    friction : float
        Coulomb coefficient (0 frictionless).
    multiplier, multiplier_tangential : float
        Normal and tangential penalties (N/mm per node); tangential defaults to normal.
    search : float or None
        Slaves farther than this (mm) from the master surface are skipped (default: 2x
        the mean master edge).
    smoothing : float or None
        Half-width (mm) of the C1 quadratic transition of the penalty around zero gap,
        which stops nodes at the edge of the contact patch from toggling in and out
        (default 1 % of the mean master edge). The force is ``k eps / 4`` at zero gap.
    elastic_slip : float or None
        Allowable elastic slip (mm) of sticking slaves: the tangential penalty is then
        ``mu f_n / elastic_slip`` per slave (proportional to its normal force, as
        FElupe's rigid contacts and commercial codes), so a node slides once it has
        slipped that far from its anchor; ``multiplier_tangential`` is not used. None:
        the constant ``multiplier_tangential``.
    slip_smoothing : float
        Half-width, relative to the Coulomb limit ``mu f_n``, of the C1 transition from
        stick to slip: a slave whose trial friction force is within ``1 -+ slip_smoothing``
        of the limit partly slides (force ``mu f_n phi``, at least ``1 - slip_smoothing / 4``
        of the limit at the cone). 0 (default): the sharp Coulomb switch. Measured on the
        foot on the mat (docs/model.md): 0.1 stops a slave at the cone from flipping
        between stick and slip every Newton iteration, but did not make the increments
        converge faster, and it moved the peak nodal mat pressure by ~10 %.
    reselect_before_accepting : bool
        Opt-in: :meth:`reselect` updates the increment's selection before Newton accepts
        an increment (default False: the selection is kept until the increment converged;
        measured in docs/solve.md, "session 9: mat contact selection"); implies
        ``border_only``.
    border_only : bool
        Only the master surface's border (not an inner edge of a fold) excludes a slave
        (default False: any closest point clamped to an edge does).
    name : str
    """

    def __init__(self, field, points, facets, friction=0.0, multiplier=1.0, multiplier_tangential=None,
                 search=None, smoothing=None, elastic_slip=None, slip_smoothing=0.0, name="surface",
                 reselect_before_accepting=False, border_only=False):
        self.field = field
        self.mesh = field.region.mesh
        self.points = np.asarray(points, dtype=np.int64)
        facets = np.asarray(facets, dtype=np.int64)
        if facets.ndim != 2 or facets.shape[1] not in (3, 4) or len(facets) == 0:
            raise ValueError(f"contact {name!r}: master facets must have shape (m, 3) or (m, 4), got {facets.shape}")
        if len(self.points) == 0:
            raise ValueError(f"contact {name!r}: no slave nodes")
        if np.intersect1d(self.points, facets).size:
            raise ValueError(f"contact {name!r}: slave nodes must not be master facet nodes")
        if facets.shape[1] == 4:
            tris = np.concatenate([facets[:, [0, 1, 2]], facets[:, [0, 2, 3]]])
        else:
            tris = facets
        if not friction >= 0:
            raise ValueError(f"contact {name!r}: friction must be >= 0, got {friction!r}")
        if not multiplier > 0:
            raise ValueError(f"contact {name!r}: multiplier must be > 0, got {multiplier!r}")
        if elastic_slip is not None and not elastic_slip > 0:
            raise ValueError(f"contact {name!r}: elastic_slip must be > 0 mm or None, got {elastic_slip!r}")
        self.elastic_slip = None if elastic_slip is None else float(elastic_slip)
        if not 0 <= slip_smoothing < 1:
            raise ValueError(f"contact {name!r}: slip_smoothing must be in [0, 1), got {slip_smoothing!r}")
        self.slip_smoothing = float(slip_smoothing)
        self.triangles = tris
        self.friction = float(friction)
        self.multiplier = float(multiplier)
        self.multiplier_tangential = float(multiplier if multiplier_tangential is None else multiplier_tangential)
        self.name = name
        self.reselect_before_accepting = bool(reselect_before_accepting)
        self.border_only = bool(border_only) or self.reselect_before_accepting
        X = self.mesh.points
        edge = np.linalg.norm(X[tris[:, 1]] - X[tris[:, 0]], axis=1).mean()
        self.search = 2.0 * edge if search is None else float(search)
        self.smoothing = 0.01 * edge if smoothing is None else float(smoothing)
        self._selection = None  # see _evaluate
        if not self.smoothing > 0:
            raise ValueError(f"contact {name!r}: smoothing must be > 0 mm, got {smoothing!r}")
        # orientation: normals point out of the master body (checked on its cells)
        facets = outward_quads(self.mesh, facets)
        if facets.shape[1] == 4:
            tris = np.concatenate([facets[:, [0, 1, 2]], facets[:, [0, 2, 3]]])
        self.triangles = tris
        # the master surface's border: edges of one triangle only (edge k is opposite
        # node k) and their nodes
        edges = np.sort(np.stack([tris[:, [1, 2]], tris[:, [2, 0]], tris[:, [0, 1]]], axis=1), axis=2)
        _, inv, counts = np.unique(edges.reshape(-1, 2), axis=0, return_inverse=True, return_counts=True)
        self._border_edge = (counts[inv.ravel()] == 1).reshape(-1, 3)
        self._border_node = np.zeros(self.mesh.npoints, bool)
        self._border_node[edges[self._border_edge].ravel()] = True
        pwc = getattr(self.mesh, "points_without_cells", None)
        if pwc is not None and len(pwc):
            self.mesh.points_without_cells = np.setdiff1d(pwc, np.concatenate([self.points, tris.ravel()]))
        self.results = Results(stress=False, elasticity=False)
        self.assemble = Assemble(vector=self._vector, matrix=self._matrix)
        m = len(self.points)
        self.results.statevars = {"active": np.zeros(m, bool), "tri": np.zeros(m, np.int64), "w": np.zeros((m, 3))}
        self.results._statevars = None
        self.results.slip = np.zeros(m, bool)
        self.results.active = np.zeros(m, bool)
        # nodes in contact in the initial configuration are anchored there
        self._evaluate()
        self.results.update_statevars()

    def _tangential_penalty(self, fn):
        """Tangential penalty (N/mm) per slave for normal forces ``fn`` (N)."""
        if self.elastic_slip is None:
            return np.full(len(fn), self.multiplier_tangential)
        return self.friction * fn / self.elastic_slip

    @staticmethod
    def _normals(x):
        n = np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0])
        return n / np.linalg.norm(n, axis=1, keepdims=True)

    # --------------------------------------------------------------- evaluation
    def _select(self, xs, xt):
        """Closest master triangle of each slave and whether the slave may touch it in
        this increment (its closest point is inside the master surface, not clamped to
        its border, and within the search distance). With ``border_only``
        a closest point clamped to an inner edge or node of the faceted surface (a slave
        over a fold of the mat, or sunk under one) is not on the border: such a slave may
        touch; without, any clamped closest point excludes the slave."""
        k = min(8, len(self.triangles))
        _, cand = cKDTree(xt.mean(axis=1)).query(xs, k=k)
        cand = cand.reshape(len(xs), -1)
        best = np.full(len(xs), np.inf)
        tri = np.zeros(len(xs), np.int64)
        cp = np.zeros_like(xs)
        for col in range(cand.shape[1]):
            t = cand[:, col]
            c = closest_on_triangles(xs, xt[t, 0], xt[t, 1], xt[t, 2])
            d = np.linalg.norm(xs - c, axis=1)
            better = d < best - 1e-12
            best[better], tri[better], cp[better] = d[better], t[better], c[better]
        nrm = self._normals(xt[tri])
        gap = np.einsum("ij,ij->i", xs - cp, nrm)
        off = np.linalg.norm((xs - cp) - gap[:, None] * nrm, axis=1) > 1e-6 * (1 + self.search)
        if self.border_only and np.any(off):
            i = np.flatnonzero(off)
            t = self.triangles[tri[i]]
            w = _barycentric(cp[i], *(xt[tri[i], k] for k in range(3)))
            zero = w < 1e-8
            on_node = zero.sum(axis=1) >= 2
            node = t[np.arange(len(i)), np.argmax(w, axis=1)]
            edge = self._border_edge[tri[i], np.argmin(w, axis=1)]
            off[i] = np.where(on_node, self._border_node[node], np.where(zero.any(axis=1), edge, True))
        return tri, ~off & (best < self.search)

    def _evaluate(self, field=None):
        if field is not None:
            self.field = field
        u = self.field[0].values
        x = self.mesh.points + u
        xt = x[self.triangles]
        xs = x[self.points]
        # small sliding within an increment: each slave keeps the triangle it was
        # closest to at the increment's first evaluation and meets the plane of that
        # triangle (extended past its edges). Re-projecting in every Newton iteration
        # makes gap and normal jump where a slave crosses an edge of the faceted,
        # deforming mat, and Newton cycles there; the triangles are chosen afresh once
        # the increment converged (new state variables).
        if self._selection is None or self._selection[0] is not self.results.statevars:
            # (the state variables it was made for, triangles, eligible, the
            # slave * n_triangles + triangle pairs it left in this increment: see reselect)
            self._selection = (self.results.statevars, *self._select(xs, xt), np.zeros(0, np.int64))
        _, tri, eligible = self._selection[:3]
        nrm = self._normals(xt[tri])
        gap = np.einsum("ij,ij->i", xs - xt[tri, 0], nrm)
        cp = xs - gap[:, None] * nrm
        eps = self.smoothing
        s = -gap  # penetration
        active = (s > -eps) & eligible
        w = _barycentric(cp, xt[tri, 0], xt[tri, 1], xt[tri, 2])
        sv = self.results.statevars
        m = len(self.points)
        kn, mu = self.multiplier, self.friction
        # C1-smoothed penalty: k (s + eps)^2 / (4 eps) for |s| < eps, k s beyond
        band = active & (s < eps)
        fn = np.where(active, kn * s, 0.0)  # normal force magnitude
        dfn = np.where(active, kn, 0.0)  # d fn / d s
        fn[band] = kn * (s[band] + eps) ** 2 / (4 * eps)
        dfn[band] = kn * (s[band] + eps) / (2 * eps)
        force = fn[:, None] * nrm  # on the slave
        slip = np.zeros(m, bool)
        a_tri, a_w = tri.copy(), w.copy()
        t_hat = np.zeros((m, 3))
        e_norm = np.zeros(m)
        stick = np.zeros(m, bool)
        e_tri, e_w = tri.copy(), w.copy()
        phi_, dphi_, phi_z_ = np.ones(m), np.zeros(m), np.zeros(m)
        if mu > 0:
            old = active & sv["active"]
            a_tri = np.where(old, sv["tri"], tri)
            a_w = np.where(old[:, None], sv["w"], w)
            e_tri, e_w = a_tri.copy(), a_w.copy()  # the anchor the elastic slip refers to
            xa = np.einsum("ai,aij->aj", a_w, xt[a_tri])
            d = xs - xa
            e = d - np.einsum("ij,ij->i", d, nrm)[:, None] * nrm
            kt = self._tangential_penalty(fn)
            ft = -kt[:, None] * e
            ftn = np.linalg.norm(ft, axis=1)
            limit = mu * fn
            # z: trial force over the Coulomb limit; the friction force is limit phi(z)
            z = np.where(limit > 0, ftn / np.where(limit > 0, limit, 1.0), np.where(ftn > 0, np.inf, 0.0))
            phi, dphi = _stick_slip(z, self.slip_smoothing)
            slide = active & ((z > 1.0 - self.slip_smoothing) if self.slip_smoothing else (z > 1.0 + 1e-12))
            stick = active & ~slide
            e_norm = np.linalg.norm(e, axis=1)
            t_hat[slide] = ft[slide] / ftn[slide, None]
            ft[slide] = (limit * phi)[slide, None] * t_hat[slide]
            phi_z = np.where(slide & np.isfinite(z), np.where(np.isfinite(z), z, 0.0) * dphi, 0.0)  # z phi'(z)
            ft[~active] = 0.0
            force += ft
            slip = slide
            phi_, dphi_, phi_z_ = np.where(slide, phi, 1.0), np.where(slide, dphi, 0.0), phi_z
            # return mapping: move the anchor to x_s + ft / kt, projected on its triangle
            # (a sliding node has kt > 0: its trial force exceeds mu fn >= 0)
            new_anchor = xs + ft / np.where(kt > 0, kt, 1.0)[:, None]
            moved = slide
            if np.any(moved):
                ta = tri[moved]
                a_tri = a_tri.copy()
                a_w = a_w.copy()
                a_tri[moved] = ta
                a_w[moved] = _barycentric(new_anchor[moved], xt[ta, 0], xt[ta, 1], xt[ta, 2])
        self.results._statevars = {"active": active, "tri": a_tri, "w": a_w}
        self.results.active = active
        self.results.slip = slip
        self._trial = dict(active=active, tri=tri, w=w, nrm=nrm, fn=fn, dfn=dfn, force=force, stick=stick, slip=slip,
                           a_tri=np.where(active, e_tri, 0), a_w=e_w, t_hat=t_hat, e_norm=e_norm, phi=phi_,
                           dphi=dphi_, phi_z=phi_z_,
                           old=active & sv["active"], xs=xs)
        return self._trial

    def reselect(self) -> bool:
        """Whether the increment's selection (each slave's triangle and eligibility, kept
        from the increment's first evaluation) is stale at the current state in anything
        that carries force; if so it is updated towards the selection made afresh here.

        The Newton acceptance asks this before accepting a converged increment: a slave
        held ineligible can sink into the mat unresisted within the increment and would
        otherwise be found penetrating only in the next increment (docs/solve.md,
        "session 9: mat contact selection"). A change counts where the slave is in
        contact with either selection (its force differs). So that the updates end, within
        one increment eligibility only grows (a slave pushed back out past the mat's
        border would become ineligible, sink, and be eligible again) and a slave does not
        return to a triangle it left (on a kink of the faceted mat the equilibrium of a
        slave on either triangle lies on the other one's side): such a slave keeps the
        plane of its last triangle, extended past the edge."""
        if not self.reselect_before_accepting:
            return False
        tr = self._evaluate()  # the held selection at the current state
        held = self._selection
        x = self.mesh.points + self.field[0].values
        tri, eligible = self._select(tr["xs"], x[self.triangles])
        eligible = eligible | held[2]
        nt = len(self.triangles)
        left = np.isin(np.arange(len(tri)) * nt + tri, held[3])
        tri = np.where(left, held[1], tri)
        xt = x[self.triangles[tri]]
        gap = np.einsum("ij,ij->i", tr["xs"] - xt[:, 0], self._normals(xt))
        touches = eligible & (-gap > -self.smoothing)
        changed = (tr["active"] | touches) & ((tri != held[1]) | (eligible != held[2]))
        if not np.any(changed):
            return False
        moved = np.flatnonzero(changed & (tri != held[1]))
        visited = np.union1d(held[3], moved * nt + held[1][moved])
        self._selection = (held[0], np.where(changed, tri, held[1]), np.where(changed, eligible, held[2]), visited)
        self._trial = None
        return True

    def _dofs(self, tri_idx, on):
        nodes = np.column_stack([self.points[on], self.triangles[tri_idx[on]]])  # (m, 4)
        return nodes

    def _vector(self, field=None, parallel=False):
        tr = self._evaluate(field)
        on = np.flatnonzero(tr["active"])
        dof = self.field[0].indices.dof
        size = self.mesh.npoints * self.mesh.dim
        rows, vals = [], []
        if on.size:
            f = tr["force"][on]
            # residual = -(force on node): the slave gets -f, the masters of its
            # projection +N_a f (normal and friction force act at the contact point)
            rows.append(dof[self.points[on]].ravel())
            vals.append((-f).ravel())
            for a in range(3):
                rows.append(dof[self.triangles[tr["tri"][on], a]].ravel())
                vals.append((tr["w"][on, a, None] * f).ravel())
            rows, vals = np.concatenate(rows), np.concatenate(vals)
        else:
            rows, vals = np.zeros(0, np.int64), np.zeros(0)
        self.results.force = coo_matrix((vals, (rows, np.zeros_like(rows))), shape=(size, 1)).tocsr()
        return self.results.force

    def _matrix(self, field=None, parallel=False):
        tr = self._evaluate(field)
        on = np.flatnonzero(tr["active"])
        dof = self.field[0].indices.dof
        size = self.mesh.npoints * self.mesh.dim
        if on.size == 0:
            self.results.stiffness = coo_matrix((size, size)).tocsr()
            return self.results.stiffness
        x = self.mesh.points + self.field[0].values
        K = local_tangents(x, self.triangles, tr, on, self.friction, self.elastic_slip,
                           self._tangential_penalty(tr["fn"][on]))
        m = len(on)
        nodes = np.column_stack([self.points[on], self.triangles[tr["tri"][on]], self.triangles[tr["a_tri"][on]]])
        d = dof[nodes].reshape(m, 21)
        rows = np.broadcast_to(d[:, :, None], K.shape).ravel()
        cols = np.broadcast_to(d[:, None, :], K.shape).ravel()
        self.results.stiffness = coo_matrix((K.ravel(), (rows, cols)), shape=(size, size)).tocsr()
        return self.results.stiffness

    def sparsity(self, reach=None):
        """Pattern (csr of ones) of the couplings this contact can add, analysed once by
        the solver so that slaves entering contact or moving to the next triangle do not
        trigger a new symbolic factorization.

        A slave's tangent couples the slave, the nodes of its projection triangle ``T``
        and those of its friction anchor's triangle ``A`` (``A`` is ``T`` or the triangle
        of the last increment, a neighbour). So the pattern holds (1) each slave with the
        nodes of every master triangle whose centroid lies within ``reach`` (mm; default
        one mean master edge plus the largest distance of a triangle's centroid from its
        nodes) of it in the current configuration, and (2) the nodes of each such
        triangle with those of the triangles sharing a node with it. The earlier pattern
        (all candidates' nodes coupled among themselves, within the search distance plus
        an edge) made the factor of the foot on the mat 1.3x larger and its
        factorization 1.7x slower (docs/solve.md). A coupling outside the pattern (a slave
        sliding or sinking farther within one solve) is still handled, by one more
        symbolic analysis.
        """
        x = self.mesh.points + self.field[0].values
        tris = self.triangles
        xt = x[tris]
        centroids = xt.mean(axis=1)
        if reach is None:
            edge = float(np.linalg.norm(xt[:, 1] - xt[:, 0], axis=1).mean())
            reach = edge + float(np.linalg.norm(xt - centroids[:, None], axis=2).max())
        near = cKDTree(centroids).query_ball_point(x[self.points], r=float(reach))
        counts = np.fromiter((len(t) for t in near), dtype=np.int64, count=len(near))
        cand = np.fromiter((i for t in near for i in t), dtype=np.int64, count=int(counts.sum()))
        n = self.mesh.npoints
        # (1) slave - candidate triangle nodes
        slave = np.repeat(np.repeat(self.points, counts), 3)
        S = coo_matrix((np.ones(slave.size), (slave, tris[cand].ravel())), shape=(n, n)).tocsr()
        # (2) candidate triangles' nodes - nodes of the triangles sharing a node with them
        used = np.unique(cand)
        nt = len(tris)
        incid = coo_matrix((np.ones(3 * nt), (np.repeat(np.arange(nt), 3), tris.ravel())), shape=(nt, n)).tocsr()
        ring = (incid[used] @ incid.T).tocsr()  # candidate triangle x triangles sharing a node
        ring.data[:] = 1.0
        M = (incid[used].T @ (ring @ incid)).tocsr()
        N = S + S.T + M + M.T + sp.identity(n, format="csr")
        N.data[:] = 1.0
        dim = self.mesh.dim
        P = sp.kron(N, np.ones((dim, dim)), format="csr")
        # the field's dofs are numbered node-major (dof = dim * node + component)
        dof = self.field[0].indices.dof
        if not np.array_equal(dof.ravel(), np.arange(n * dim)):
            perm = dof.ravel()
            P = P.tocoo()
            P = coo_matrix((P.data, (perm[P.row], perm[P.col])), shape=P.shape).tocsr()
        P.data[:] = 1.0
        return P

    # --------------------------------------------------------------- outputs
    def _last(self):
        # the last evaluation is the converged one after a solve; re-evaluating would
        # measure the slip against the anchors already moved by the return mapping
        tr = getattr(self, "_trial", None)
        return self._evaluate() if tr is None else tr

    def nodal_forces(self):
        """Contact forces (N) on the slave nodes, ``(n, 3)``, of the last evaluation."""
        return self._last()["force"].copy()

    def normals(self):
        """Master normals (towards the slaves) at the slaves' projections."""
        return self._last()["nrm"].copy()

    def gaps(self):
        """Normal gaps (mm) of the slaves to their closest master triangle."""
        tr = self._evaluate()
        x = self.mesh.points + self.field[0].values
        xm = np.einsum("ai,aij->aj", tr["w"], x[self.triangles[tr["tri"]]])
        return np.einsum("ij,ij->i", tr["xs"] - xm, tr["nrm"])

    def checkpoint(self):
        """Copy of the converged state (anchors, contact flags)."""
        return {"statevars": {k: v.copy() for k, v in self.results.statevars.items()}}

    def restore(self, checkpoint):
        """Restore a :meth:`checkpoint`."""
        self.results.statevars = {k: v.copy() for k, v in checkpoint["statevars"].items()}
        self.results._statevars = None
        self.results.force = None
        self.results.stiffness = None
