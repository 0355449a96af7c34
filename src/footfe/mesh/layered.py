"""Labels -> layered, conforming hexahedral (3D) or quadrilateral (2D) mesh (mm).

Method (grid based, vectorised numpy; the same code runs in 2D and 3D; docs/mesh.md has
the measured accuracy)

1. **Core grid.** A regular grid of cubes of side ``h`` (``element_size``), with a grid
   plane on the proximal cut, is laid over the labels. Cells whose centre lies deeper than
   ``h`` inside the *core* (every tissue but skin; signed distance from
   :class:`~footfe.mesh.fields.LabelField`) are kept; non-manifold vertices / edges of that
   cell set are repaired by filling, islands dropped, cavities filled. Each cell gets the
   majority class of ``s^d`` (s = 3..5, odd) nearest-voxel samples (supersampling).
2. **Bone pillow.** Bone cells where the union of bones is non-manifold become soft tissue;
   then a layer of bone cells is inserted inside every bone / soft-tissue interface, so
   fitting that interface cannot flatten bone cells at staircase corners. Where a bone
   corner reaches the outer boundary of the core grid the pillowed boundary would be
   non-manifold (a pillow edge with four boundary facets, so four rim cells on one facet:
   no node placement makes them valid); the bone cells around such a grid node become
   soft tissue and the pillow is redone (the rim samples the bone back).
3. **Staircase relaxation** of the core grid's outer facets (surface Laplacian, kept
   0.3 h inside the core surface; single-tissue inner nodes follow).
4. **Rim layer (pillow).** On every outer facet of the core grid (not on the cut plane) a
   new cell is extruded; its outer nodes are fitted (Newton on the signed distance,
   tangential Laplacian, step limit per round) to the core surface. Pillowing means no
   cell has two facets on a curved surface, the classic failure of smoothed voxel meshes.
   Rim cells take the majority class sampled inside their actual (trilinear) shape.
5. **Skin layer.** The skin is thinner than an element, so it is one dedicated layer of
   cells on the rim wherever the local skin thickness (core surface to outer surface)
   exceeds ``min_skin`` (0.1 mm): its outer nodes ride on their inner node and are fitted
   to the outer surface. Skin is therefore exactly one element thick and follows the true
   thickness.
6. **Smoothing** (``smooth=True``). Tissue-interface nodes (two classes meet) are
   projected onto the interface ``(phi_A - phi_B) / 2 = 0`` (core-surface nodes slide
   along the surface) and single-class interior nodes are Laplacian-smoothed; moving a
   single-class node cannot change any tissue volume.
7. **Repair** (:mod:`.untangle`). Around every cell below ``min_quality`` at a corner
   or with a non-positive Jacobian at a Gauss point, the nodes within 2 rings are moved
   to minimise the shortfall ``sum max(0, 0.3 - s)^2`` of the scaled Jacobians ``s`` at
   all corners and Gauss points of the patch (L-BFGS), with surface / interface nodes
   penalised for leaving their tangent plane and three-tissue nodes for moving at all;
   each independent patch is kept only if it got better; then wider and looser patches
   (3 rings, 4 rings) for what is left. Done after the surface fit and after smoothing.
   Skin cells that still fold (web spaces where the skin layers of two toes meet in a
   gap thinner than a cell) are dropped, with any skin cell left hanging by an edge.

Every relaxation move (steps 3-6) is checked: the scaled Jacobian of each cell at its corners must stay
>= ``min_quality`` (0.2) or not drop below its value before the move; offending nodes are
backed off by halving their step (at most 8 times, then not moved).

With ``smooth=False`` steps 1-5 and 7 are done (the surfaces must be fitted to define the
skin) but tissue interfaces inside the core keep the grid staircase.

Hand-written rather than via a library: no maintained Python package produces conforming,
layered hexahedral meshes from label volumes (pygalmesh / CGAL and Gmsh make tetrahedra).
"""

from __future__ import annotations

import time
from itertools import product

import numpy as np
from scipy import ndimage

from ..anatomy import BONES
from .core import FootMesh
from .fields import LabelField
from .quality import MeshQuality, cell_volumes, scaled_jacobian
from .topology import boundary_facets, cell_type_of_dim, facet_areas, facet_normals, node_adjacency

MIN_QUALITY = 0.2


# ---------------------------------------------------------------------- grid helpers
def _manifold_table(dim: int) -> np.ndarray:
    """For every occupancy pattern of the 2^dim cells around a vertex: is it manifold?"""
    offs = list(product((0, 1), repeat=dim))
    nbrs = {i: [j for j, b in enumerate(offs) if sum(x != y for x, y in zip(offs[i], b)) == 1] for i in range(len(offs))}

    def connected(members):
        if not members:
            return True
        seen, todo = {members[0]}, [members[0]]
        while todo:
            i = todo.pop()
            for j in nbrs[i]:
                if j in members and j not in seen:
                    seen.add(j)
                    todo.append(j)
        return len(seen) == len(members)

    n = 2 ** len(offs)
    table = np.zeros(n, dtype=bool)
    for code in range(n):
        full = [i for i in range(len(offs)) if code >> i & 1]
        empty = [i for i in range(len(offs)) if not code >> i & 1]
        table[code] = connected(full) and connected(empty)
    return table


def _repair(mask: np.ndarray, max_iter: int = 50) -> np.ndarray:
    """Largest component, no cavities, and no non-manifold vertex / edge (by filling)."""
    dim = mask.ndim
    table = _manifold_table(dim)
    offs = list(product((0, 1), repeat=dim))
    structure = ndimage.generate_binary_structure(dim, 1)
    for _ in range(max_iter):
        lab, n = ndimage.label(mask, structure=structure)
        if n > 1:
            sizes = ndimage.sum(mask, lab, index=np.arange(1, n + 1))
            mask = lab == (1 + int(np.argmax(sizes)))
        mask = ndimage.binary_fill_holes(mask, structure=structure)
        p = np.pad(mask, 1)
        code = np.zeros(tuple(s + 1 for s in mask.shape), dtype=np.int64)
        for bit, o in enumerate(offs):
            code |= p[tuple(slice(oi, oi + s + 1) for oi, s in zip(o, mask.shape))].astype(np.int64) << bit
        bad = ~table[code]
        if not bad.any():
            return mask
        grow = np.zeros_like(p)
        for o in offs:
            grow[tuple(slice(oi, oi + s + 1) for oi, s in zip(o, mask.shape))] |= bad
        mask = mask | grow[(slice(1, -1),) * dim]
    raise RuntimeError("could not repair the core grid into a manifold cell set")


def _shape_functions(dim: int, xi: np.ndarray) -> np.ndarray:
    """Multilinear shape functions (VTK order) at parametric points in [0, 1]^dim."""
    corners = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]])
    corners = corners[: 2**dim, :dim] if dim == 3 else np.array([[0, 0], [1, 0], [1, 1], [0, 1]])
    return np.prod(np.where(corners[None] == 1, xi[:, None, :], 1 - xi[:, None, :]), axis=2)


def _majority(field: LabelField, points, cells, dim, sub, allowed, fallback) -> np.ndarray:
    """Majority class of ``sub^dim`` samples inside each cell among ``allowed`` classes."""
    g = (np.arange(sub) + 0.5) / sub
    xi = np.array(list(product(g, repeat=dim)))
    n = _shape_functions(dim, xi)  # (q, nodes)
    k = len(field.names) + 1
    allow = np.zeros(k, dtype=bool)
    allow[list(allowed)] = True
    out = np.empty(len(cells), dtype=np.int64)
    chunk = max(1, 2_000_000 // len(xi))
    for a in range(0, len(cells), chunk):
        c = cells[a: a + chunk]
        pts = np.einsum("qn,mnd->mqd", n, points[c]).reshape(-1, dim)
        cls = field.sample(pts).reshape(len(c), -1)
        counts = np.zeros((len(c), k), dtype=np.int64)
        np.add.at(counts, (np.repeat(np.arange(len(c)), cls.shape[1]), cls.ravel()), 1)
        counts[:, ~allow] = 0
        best = counts.argmax(axis=1)
        out[a: a + chunk] = np.where(counts.max(axis=1) > 0, best, fallback[a: a + chunk])
    return out


# ---------------------------------------------------------------------- node motion
def _backoff(points0, target, cells, cell_type, moved, min_quality, iters=8, cache=None):
    """Blend each moved node from ``points0`` to ``target`` as far as quality allows.

    A cell may not end below ``min(min_quality, its quality at points0)``; the nodes of
    offending cells have their step halved (``iters`` times, then they stay put). Only
    the cells around changed nodes are re-evaluated. ``cache`` (a dict kept by a caller
    that calls again with the same ``moved`` and the returned points) carries the
    quality of the touched cells over, so each round evaluates the mesh once, not twice.
    """
    import scipy.sparse as sps

    moved_ids = np.flatnonzero(moved)
    mark = np.zeros(len(points0), bool)
    mark[moved_ids] = True
    touch = np.flatnonzero(mark[cells].any(axis=1))
    sub = cells[touch]
    if cache is not None and cache.get("points") is points0 and len(cache["q"]) == len(sub):
        q0 = cache["q"]
    else:
        q0 = scaled_jacobian(points0, sub, cell_type)
    need = np.minimum(q0, min_quality) - 1e-9
    alpha = np.where(moved, 1.0, 0.0)
    pts = points0 + alpha[:, None] * (target - points0)
    sj = scaled_jacobian(pts, sub, cell_type)
    bad = sj < need
    if cache is not None:
        cache.update(points=pts, q=sj)
    if not bad.any():
        return pts
    inc = sps.csr_matrix(
        (np.ones(sub.size, dtype=np.int8), (sub.ravel(), np.repeat(np.arange(len(sub)), sub.shape[1]))),
        shape=(len(points0), len(sub)),
    )
    for it in range(len(points0) + iters):
        nodes = np.unique(sub[bad])
        nodes = nodes[mark[nodes]]
        if not len(nodes):
            break
        alpha[nodes] = 0.0 if it >= iters - 1 else alpha[nodes] * 0.5
        pts[nodes] = points0[nodes] + alpha[nodes, None] * (target[nodes] - points0[nodes])
        aff = np.unique(inc[nodes].indices)
        sj[aff] = scaled_jacobian(pts, sub[aff], cell_type)
        bad = sj < need
        if not bad.any():
            break
    return pts


def _project(field, names, points, planar, h, iters=6, direction=None):
    """Newton steps of points onto the zero level of ``phi(names)`` (or a callable).

    Steps follow the gradient (closest point) or, if ``direction`` (unit vectors per
    point) is given, the line through each point along its direction.
    """
    x = points.copy()
    for _ in range(iters):
        val, grad = names(x) if callable(names) else field.phi_grad(names, x)
        grad[planar, 0] = 0.0
        if direction is not None:
            gd = np.sum(grad * direction, axis=1)
            ok = np.abs(gd) > 0.3 * np.linalg.norm(grad, axis=1)
            step = np.where(ok[:, None], -(val / np.where(ok, gd, 1.0))[:, None] * direction, 0.0)
        else:
            g2 = np.sum(grad * grad, axis=1)
            step = np.where(g2[:, None] > 1e-10, -(val / np.maximum(g2, 1e-10))[:, None] * grad, 0.0)
        norm = np.linalg.norm(step, axis=1, keepdims=True)
        x += step * np.minimum(1.0, 0.5 * h / np.maximum(norm, 1e-300))
    d = x - points
    norm = np.linalg.norm(d, axis=1, keepdims=True)
    return points + d * np.minimum(1.0, 1.5 * h / np.maximum(norm, 1e-300))


def _node_normals(points, facets, n_points, planar):
    nrm = np.zeros((n_points, points.shape[1]))
    fn = facet_normals(points, facets)
    for c in range(facets.shape[1]):
        np.add.at(nrm, facets[:, c], fn)
    nrm[planar, 0] = 0.0
    length = np.linalg.norm(nrm, axis=1, keepdims=True)
    return nrm / np.where(length > 0, length, 1.0)


def _visible_normals(points, facets, n_points, planar, iters=10, floor=0.5):
    """Offset directions that see every adjacent facet corner: start from the mean
    corner normal and pull towards the corner normals it makes > 60 deg with (a thin
    layer extruded along it keeps the corner angles of its base facets)."""
    p = points[facets]
    if facets.shape[1] == 4:
        corner = np.cross(np.roll(p, -1, axis=1) - p, np.roll(p, 1, axis=1) - p)
    else:
        corner = np.repeat(facet_normals(points, facets)[:, None, :], 2, axis=1)
    corner /= np.maximum(np.linalg.norm(corner, axis=2, keepdims=True), 1e-300)
    ids = facets.ravel()
    cn = corner.reshape(-1, points.shape[1])
    nrm = np.zeros((n_points, points.shape[1]))
    np.add.at(nrm, ids, cn)
    nrm[planar, 0] = 0.0
    for _ in range(iters):
        unit = nrm / np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-300)
        low = np.sum(unit[ids] * cn, axis=1) < floor
        if not low.any():
            break
        nrm = unit.copy()
        np.add.at(nrm, ids[low], 0.5 * cn[low])
        nrm[planar, 0] = 0.0
    return nrm / np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-300)


def _layer_cells(facets, new_of, cell_type):
    top = new_of[facets]
    if cell_type == "hexahedron":
        return np.concatenate([facets, top], axis=1)
    return np.stack([facets[:, 1], facets[:, 0], top[:, 0], top[:, 1]], axis=1)


# ---------------------------------------------------------------------- main builder
class _Builder:
    def __init__(self, field: LabelField, h: float, min_quality=MIN_QUALITY, min_skin=0.1, sub=None):
        if not np.isfinite(h) or h <= 0:
            raise ValueError(f"element_size must be a positive length in mm, got {h!r}")
        self.f, self.h, self.dim = field, float(h), field.dim
        self.ct = cell_type_of_dim(self.dim)
        self.min_quality, self.min_skin = min_quality, min_skin
        self.max_step = 0.25  # surface-node step per relaxation round (in element sizes)
        self.relax_rounds = 25  # staircase relaxation rounds before the rim layer
        self.core_depth = 1.0  # core grid cells lie deeper than this (in h) inside the core
        self.pillow_bones = True
        self.restore_volumes = True
        self.smooth_rounds = None  # interface smoothing rounds (None: as the surface fit)
        # odd number of samples per axis (>= 3) so majority ties are rare
        self.sub = sub or int(np.clip(2 * np.ceil(0.5 * h / field.spacing.min()) + 1, 3, 5))
        self.skin = field.class_id("skin")
        self.core_names = [n for n in field.names if n != "skin"]
        if not self.core_names:
            raise ValueError("labels contain only skin; the core tissues (fat, muscle, bone) are missing")
        self.body_names = list(field.names)
        self.core_ids = [field.class_id(n) for n in self.core_names]

    def core_grid(self):
        f, h, dim = self.f, self.h, self.dim
        lo, hi = f.bbox
        start = lo - h
        if f.x_cut is not None:
            start[0] = f.x_cut
        n = np.ceil((hi + h - start) / h).astype(int)
        if np.prod(n) > 3e7:
            raise ValueError(f"element_size {h} mm gives a {tuple(n)} grid; too fine for these labels")
        centres = start + (np.stack(np.meshgrid(*[np.arange(k) for k in n], indexing="ij"), -1) + 0.5) * h
        phi = f.phi(self.core_names, centres.reshape(-1, dim)).reshape(tuple(n))
        mask = phi < -self.core_depth * h
        if not mask.any():
            raise ValueError(f"element_size {h} mm is too coarse: no element fits inside the labelled tissue")
        mask = _repair(mask)
        idx = np.argwhere(mask)
        offs = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]])
        offs = offs if dim == 3 else np.array([[0, 0], [1, 0], [1, 1], [0, 1]])
        corner = idx[:, None, :] + offs[None]
        flat = np.ravel_multi_index(corner.reshape(-1, dim).T, tuple(n + 1)).reshape(len(idx), -1)
        used, cells = np.unique(flat, return_inverse=True)
        cells = cells.reshape(len(idx), -1)
        points = start + np.stack(np.unravel_index(used, tuple(n + 1)), -1) * h
        self.grid_index, self.grid_shape = idx, tuple(n)
        return points, cells

    def _manifold_bones(self, cls, whole_blocks=False):
        """Turn bone cells into soft tissue where the union of bone cells touches itself
        only along an edge or at a vertex (pillowing needs a manifold interface): one
        cell per offending vertex and round, or (``whole_blocks``) every bone cell of
        the vertex's 2^dim block."""
        bone_ids = [self.f.class_id(b) for b in BONES if self.f.class_id(b)]
        if not bone_ids:
            return cls
        dim, idx, shape = self.dim, self.grid_index, self.grid_shape
        table = _manifold_table(dim)
        offs = list(product((0, 1), repeat=dim))
        grid_cell = np.full(shape, -1)
        grid_cell[tuple(idx.T)] = np.arange(len(idx))
        soft = [c for c in self.core_ids if c not in bone_ids]
        size = np.bincount(cls, minlength=len(self.f.names) + 1)
        for _ in range(200):
            mask = np.zeros(shape, bool)
            mask[tuple(idx.T)] = np.isin(cls, bone_ids)
            p = np.pad(mask, 1)
            code = np.zeros(tuple(s + 1 for s in shape), dtype=np.int64)
            for bit, o in enumerate(offs):
                code |= p[tuple(slice(oi, oi + s + 1) for oi, s in zip(o, shape))].astype(np.int64) << bit
            bad = np.argwhere(~table[code])
            if not len(bad):
                break
            for v in bad:
                block = [tuple(v + np.array(o) - 1) for o in offs]
                ids = [grid_cell[b] for b in block if all(0 <= b[a] < shape[a] for a in range(dim)) and grid_cell[b] >= 0]
                around = [cls[i] for i in ids if cls[i] in soft]
                new = max(set(around), key=around.count) if around else (soft[0] if soft else cls[ids[0]])
                # convert one bone cell of the block per round (of the bone with most
                # cells: the smallest relative loss), until the vertex is manifold
                bone_cells = [i for i in ids if cls[i] in bone_ids]
                if bone_cells and not whole_blocks:
                    bone_cells = [max(bone_cells, key=lambda c: size[cls[c]])]
                for i in bone_cells:
                    cls[i] = new
        else:
            if not whole_blocks:  # single conversions did not converge: clear whole blocks
                return self._manifold_bones(cls, whole_blocks=True)
        return cls

    def count(self, rounds=3):
        """Number of cells :meth:`build` would make, from a quick build (few fitting
        rounds, no repair or smoothing): the skin layer's extent depends on where the rim
        ends, which a few rounds place well enough."""
        with _blas_single_thread():
            return len(self.build(smooth=False, rounds=rounds, quick=True)[1])

    def build(self, smooth=True, rounds=20, quick=False):
        f, h, dim, ct = self.f, self.h, self.dim, self.ct
        self.timings, self._t = {}, time.perf_counter()
        points, cells = self.core_grid()
        self._lap("core_grid")
        fallback = np.full(len(cells), self.core_ids[0])
        if f.class_id("muscle"):
            fallback[:] = f.class_id("muscle")
        cls = _majority(f, points, cells, dim, self.sub, self.core_ids, fallback)
        self._lap("classes")
        if self.pillow_bones:
            cls = self._manifold_bones(cls)

        x_cut = f.x_cut
        on_cut_node = np.zeros(len(points), bool)
        if x_cut is not None:
            on_cut_node = np.abs(points[:, 0] - x_cut) < 1e-9 * max(1.0, abs(x_cut))
        if self.pillow_bones:
            points, cells, cls, on_cut_node = self._pillow_manifold(points, cells, cls, on_cut_node)
        self._lap("bone_pillow")
        facets, owner, _ = boundary_facets(cells, ct)
        if x_cut is not None:
            cut_facet = on_cut_node[facets].all(axis=1)
            facets, owner = facets[~cut_facet], owner[~cut_facet]

        # --- relax the staircase of the core grid's outer facets (surface Laplacian),
        # kept >= 0.3 h inside the core surface; the interior follows
        s0 = np.unique(facets)
        points = self._relax_staircase(points, cells, facets, s0, on_cut_node,
                                       rounds if quick else self.relax_rounds, cls)
        self._lap("staircase")

        # --- rim layer on the core grid's outer facets, fitted to the core surface
        nrm = _node_normals(points, facets, len(points), on_cut_node)
        new_of = np.full(len(points), -1)
        new_of[s0] = len(points) + np.arange(len(s0))
        points = np.concatenate([points, points[s0] + 0.2 * h * nrm[s0]])
        planar = np.concatenate([on_cut_node, on_cut_node[s0]])
        rim = _layer_cells(facets, new_of, ct)
        rim_top = new_of[facets]
        s1 = new_of[s0]
        all_cells = np.concatenate([cells, rim])
        cls = np.concatenate([cls, cls[owner]])
        self.planar = planar
        surf1 = (s1, self.core_names, rim_top, None)
        points = self._relax(points, all_cells, cls, [surf1], rounds)
        self._lap("rim_fit")
        cls[len(cells):] = _majority(f, points, rim, dim, self.sub, self.core_ids, cls[owner])

        # --- skin layer where the skin is thicker than min_skin
        outer_facets = rim_top
        surfaces = [surf1]
        if self.skin:
            t_node = np.zeros(len(points))
            # local skin thickness = distance between the core and the outer surface,
            # measured where the rim ended (also right if the rim stopped short)
            t_node[s1] = np.maximum(f.phi(self.core_names, points[s1]) - f.phi(self.body_names, points[s1]), 0.0)
            has_skin = t_node[rim_top].mean(axis=1) > self.min_skin
            sk_facets = rim_top[has_skin]
            if len(sk_facets):
                s1s = np.unique(sk_facets)
                nrm1 = _visible_normals(points, rim_top, len(points), planar)
                new2 = np.full(len(points), -1)
                new2[s1s] = len(points) + np.arange(len(s1s))
                start2 = points[s1s] + t_node[s1s, None] * nrm1[s1s]
                points = np.concatenate([points, points[s1s] + 0.05 * h * nrm1[s1s]])
                planar = np.concatenate([planar, planar[s1s]])
                self.planar = planar
                s2 = new2[s1s]
                skin_cells = _layer_cells(sk_facets, new2, ct)
                all_cells = np.concatenate([all_cells, skin_cells])
                cls = np.concatenate([cls, np.full(len(skin_cells), self.skin)])
                outer_facets = np.concatenate([rim_top[~has_skin], new2[sk_facets]])
                moved = np.zeros(len(points), bool)
                moved[s2] = True
                target = points.copy()
                target[s2] = _project(f, self.body_names, start2, planar[s2], h, direction=nrm1[s1s])
                points = _backoff(points, target, all_cells, ct, moved, self.min_quality)
                surfaces.append((s2, self.body_names, new2[sk_facets], s1s))
                if not quick:
                    points = self._relax(points, all_cells, cls, surfaces, rounds)
        self._lap("skin_fit")
        if quick:
            return points, all_cells, cls, outer_facets, planar
        points = self._optimise(points, all_cells, cls, surfaces)
        self._lap("repair")
        self.before = (points.copy(), all_cells, cls.copy())
        if smooth:
            points = self._relax(points, all_cells, cls, surfaces, self.smooth_rounds or rounds, interfaces=True)
            self._lap("smoothing")
            points = self._optimise(points, all_cells, cls, surfaces)
            self._lap("repair_after_smoothing")
            if self.restore_volumes:
                points = self._restore_volumes(points, all_cells, cls)
                self._lap("volume_restore")
        keep = self._skin_to_drop(points, all_cells, cls)
        self.dropped = int(np.sum(~keep))
        if not keep.all():
            all_cells, cls = all_cells[keep], cls[keep]
            used = np.unique(all_cells)
            new_id = np.full(len(points), -1)
            new_id[used] = np.arange(len(used))
            points, planar, all_cells = points[used], planar[used], new_id[all_cells]
            outer_facets = boundary_facets(all_cells, ct)[0]
        self._lap("drop_folded_skin")
        return points, all_cells, cls, outer_facets, planar

    def _lap(self, stage):
        """Record the wall time (s) since the previous stage under ``stage``."""
        now = time.perf_counter()
        self.timings[stage] = round(self.timings.get(stage, 0.0) + now - self._t, 4)
        self._t = now

    def _skin_to_drop(self, points, cells, cls):
        """Mask of the cells to keep: skin cells still below ``min_quality`` (or folded at a
        Gauss point) after optimisation are dropped -- they sit in web spaces where the
        skin layers of two toes compete for a gap thinner than a cell -- together with
        skin cells that would then hang on to the rest by an edge only (so the outer
        surface stays manifold). Their outer facet is then the rim (toe) tissue."""
        from .untangle import point_jacobians

        keep = np.ones(len(cells), bool)
        if not self.skin:
            return keep
        q = scaled_jacobian(points, cells, self.ct)
        det = np.linalg.det(point_jacobians(points, cells)).min(axis=1)
        is_skin = cls == self.skin
        drop = is_skin & ((q < self.min_quality) | (det <= 0))
        if not drop.any():
            return keep
        keep &= ~drop
        k = 4 if self.ct == "hexahedron" else 2
        for _ in range(20):
            facets, _, _ = boundary_facets(cells[keep], self.ct)
            edges = np.sort(np.concatenate([facets[:, [i, (i + 1) % k]] for i in range(k)]), axis=1) if k == 4 \
                else facets.reshape(-1, 1)
            ue, count = np.unique(edges, axis=0, return_counts=True)
            bad_nodes = np.unique(ue[count > 2])
            if not len(bad_nodes):
                break
            hang = keep & is_skin & np.isin(cells, bad_nodes).any(axis=1)
            if not hang.any():
                break
            keep &= ~hang
        return keep

    def _pillow_manifold(self, points, cells, cls, planar, tries=8):
        """:meth:`_pillow_bones`, first turning into soft tissue the bone cells around any
        grid node where the pillowed core boundary would be non-manifold (a bone corner
        on the outer surface: the pillow edge there has four boundary facets, and the rim
        layer on it could not be valid, whatever the node positions)."""
        bone_ids = [self.f.class_id(b) for b in BONES if self.f.class_id(b)]
        soft = [c for c in self.core_ids if c not in bone_ids]
        n0 = len(points)
        if not bone_ids or not soft:
            return self._pillow_bones(points, cells, cls, planar)
        for _ in range(tries):
            out = self._pillow_bones(points, cells, cls, planar)
            p1, c1, _, pl1 = out
            if len(p1) == n0:  # nothing pillowed
                return out
            facets, _, _ = boundary_facets(c1, self.ct)
            facets = facets[~pl1[facets].all(axis=1)]
            k = facets.shape[1]
            edges = np.sort(np.concatenate([facets[:, [i, (i + 1) % k]] for i in range(k)]), axis=1)
            ue, count = np.unique(edges, axis=0, return_counts=True)
            nodes = np.unique(ue[count > 2])
            nodes = np.unique(np.where(nodes >= n0, self._pillow_src[np.maximum(nodes - n0, 0)], nodes))
            if not len(nodes):
                return out
            around = np.flatnonzero(np.isin(cls, bone_ids) & np.isin(cells, nodes).any(axis=1))
            if not len(around):
                return out
            cls = cls.copy()
            cls[around] = _majority(self.f, points, cells[around], self.dim, self.sub, soft,
                                    np.full(len(around), soft[0]))
            cls = self._manifold_bones(cls)
        return self._pillow_bones(points, cells, cls, planar)

    def _pillow_bones(self, points, cells, cls, planar):
        """Insert a layer of bone cells inside every bone / soft-tissue interface.

        The interface nodes stay with the soft tissue, the bone cells get copies moved
        0.3 h into the bone, and new cells (of the adjacent bone) fill the gap; the
        interface can then be fitted without flattening bone cells at staircase corners.
        """
        bone_ids = [self.f.class_id(b) for b in BONES if self.f.class_id(b)]
        if not bone_ids:
            return points, cells, cls, planar
        is_bone = np.isin(cls, bone_ids)
        facets, owner, _ = boundary_facets(cells[is_bone], self.ct)
        owner = np.flatnonzero(is_bone)[owner]
        # keep facets shared with a soft cell (not outer boundary facets)
        soft_f, _, _ = boundary_facets(cells[~is_bone], self.ct)
        from .topology import facet_keys

        key_all = {tuple(r) for r in facet_keys(soft_f).tolist()}
        keep = np.array([tuple(r) in key_all for r in facet_keys(facets).tolist()], dtype=bool)
        facets, owner = facets[keep], owner[keep]
        if not len(facets):
            return points, cells, cls, planar
        nodes = np.unique(facets)
        self._pillow_src = nodes
        nrm = _node_normals(points, facets, len(points), planar)
        new_of = np.arange(len(points))
        new_of[nodes] = len(points) + np.arange(len(nodes))
        points = np.concatenate([points, points[nodes] - 0.3 * self.h * nrm[nodes]])
        planar = np.concatenate([planar, planar[nodes]])
        bone_cells = cells[is_bone]
        cells = cells.copy()
        cells[is_bone] = new_of[bone_cells]
        if self.ct == "hexahedron":
            layer = np.concatenate([new_of[facets], facets], axis=1)
        else:
            layer = np.stack([facets[:, 1], facets[:, 0], new_of[facets][:, 0], new_of[facets][:, 1]], axis=1)
            layer = layer[:, [2, 3, 0, 1]][:, [1, 0, 3, 2]]
        cells = np.concatenate([cells, layer])
        cls = np.concatenate([cls, cls[owner]])
        return points, cells, cls, planar

    def _relax_staircase(self, points, cells, facets, s0, planar, rounds, cls=None):
        import scipy.sparse as sps

        if rounds <= 0:
            return points
        n = len(points)
        e = facets[:, np.r_[np.arange(facets.shape[1]), 0]]
        pairs = np.concatenate([e[:, [c, c + 1]] for c in range(facets.shape[1])])
        a = sps.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n)).tocsr()
        a = a + a.T
        a.data[:] = 1.0
        da = np.asarray(a.sum(axis=1)).ravel()
        adj = node_adjacency(cells, self.ct, n)
        deg = np.asarray(adj.sum(axis=1)).ravel()
        moved = np.zeros(n, bool)
        moved[s0] = True
        if cls is not None:
            k = len(self.f.names) + 1
            inc = np.zeros((n, k), dtype=bool)
            inc[cells.ravel(), np.repeat(cls, cells.shape[1])] = True
            moved |= inc.sum(axis=1) == 1
        cache = {}
        for _ in range(rounds):
            target = points + 0.6 * (adj @ points / np.maximum(deg, 1)[:, None] - points)
            target[s0] = points[s0] + 0.5 * (a @ points / np.maximum(da, 1)[:, None] - points)[s0]
            target[planar, 0] = points[planar, 0]
            target[~moved] = points[~moved]
            # keep the relaxed staircase inside the core (rim thickness >= 0.3 h)
            x = target[s0]
            val, grad = self.f.phi_grad(self.core_names, x)
            out = val > -0.3 * self.h
            g2 = np.maximum(np.sum(grad * grad, axis=1), 1e-10)
            x[out] -= ((val[out] + 0.3 * self.h) / g2[out])[:, None] * grad[out]
            x[planar[s0], 0] = points[s0][planar[s0], 0]
            target[s0] = x
            points = _backoff(points, target, cells, self.ct, moved, self.min_quality, cache=cache)
        return points

    def _restore_volumes(self, points, cells, cls, sweeps=4):
        """Offset boundaries along their normals by the uniform distance that gives back
        the label volume they enclose: the whole foot, the core (all but skin), then each
        core tissue and bone (Gauss-Seidel over ``sweeps``). Flat facets through points on a convex surface cut inside it (chord
        error ~ h^2 / 8R, a few per cent of a toe's volume at h = 2 mm); this restores the
        volumes without moving any node by more than a fraction of a millimetre. Moves
        are quality-checked (:func:`_backoff`); cut-plane nodes keep their x and no node
        goes below the lowest voxel face (z; the plate plane of a loaded foot)."""
        f, ct, planar = self.f, self.ct, self.planar
        lv = f.label_volume
        z_low = float(f.bbox[0][-1])
        groups = [(np.ones(len(cells), bool), sum(lv[n] for n in f.names))]
        core = np.isin(cls, self.core_ids)
        groups.append((core, sum(lv[n] for n in self.core_names)))
        for name in self.core_names:  # soft tissues first, bones last (as listed)
            groups.append((cls == f.class_id(name), lv[name]))
        bounds = []
        for sel, target in groups:
            facets = boundary_facets(cells[sel], ct)[0] if sel.any() else np.zeros((0, 2 * (self.dim - 1)), int)
            facets = facets[~planar[facets].all(axis=1)]
            if len(facets):
                bounds.append((cells[sel], facets, target))
        total = np.zeros(len(bounds))  # offset so far per boundary (mm), at most 0.25 h
        for _ in range(sweeps):
            for g, (sub, facets, target) in enumerate(bounds):
                vol = cell_volumes(points, sub, ct).sum()
                area = facet_areas(points, facets).sum()
                delta = (target - vol) / area
                delta = float(np.clip(delta, -0.15 * self.h, 0.15 * self.h))
                delta = float(np.clip(total[g] + delta, -0.25 * self.h, 0.25 * self.h) - total[g])
                total[g] += delta
                nodes = np.unique(facets)
                nrm = _node_normals(points, facets, len(points), planar)
                goal = points.copy()
                goal[nodes] += delta * nrm[nodes]
                # nothing below the lowest voxel face (the plate plane z = 0 of the phantom)
                goal[:, -1] = np.maximum(goal[:, -1], np.minimum(points[:, -1], z_low))
                moved = np.zeros(len(points), bool)
                moved[nodes] = True
                points = _backoff(points, goal, cells, ct, moved, self.min_quality)
        return points

    def _optimise(self, points, cells, cls, surfaces, tries=((1, 10.0), (2, 10.0), (3, 1.0), (4, 0.1))):
        """Untangle / optimise patches around the cells below ``min_quality`` (or with a
        non-positive Jacobian at a Gauss point) with :func:`.untangle.untangle_patch`;
        ``tries`` of (rings of free nodes around them, penalty weight), each on the cells
        the previous one left, while any are left (wider and looser each time)."""
        from .untangle import point_jacobians

        q = scaled_jacobian(points, cells, self.ct)
        det = np.linalg.det(point_jacobians(points, cells)).min(axis=1)
        if not np.any((q < self.min_quality) | (det <= 0)):
            return points
        adj = node_adjacency(cells, self.ct, len(points))
        for rings, w in tries:
            if not np.any((q < self.min_quality) | (det <= 0)):  # nothing left to repair
                break
            points = self._optimise_once(points, cells, cls, surfaces, rings, w, w, w, q, det, adj)
        return points

    def _optimise_once(self, points, cells, cls, surfaces, rings, w_surface, w_iface, w_fixed, q, det, adj):
        """One try of :meth:`_optimise`; ``q`` / ``det`` (corner scaled Jacobian, worst
        Gauss-point determinant per cell) are updated in place for the kept patches."""
        from .untangle import point_jacobians, untangle_patch

        f, ct, planar = self.f, self.ct, self.planar
        n, dim = points.shape
        bad = (q < self.min_quality) | (det <= 0)
        free = np.zeros(n, bool)
        free[cells[bad].ravel()] = True
        for _ in range(rings):
            free |= (adj @ free.astype(float)) > 0
        k = len(f.names) + 1
        inc = np.zeros((n, k), dtype=bool)
        inc[cells.ravel(), np.repeat(cls, cells.shape[1])] = True
        if self.skin:
            inc[:, self.skin] = False
        ncls = inc.sum(axis=1)
        normals = np.zeros((n, dim))
        weights = np.zeros(n)
        on_surf = np.zeros(n, bool)
        for nodes, names, _, _ in surfaces:
            sel = nodes[free[nodes]]
            on_surf[nodes] = True
            if len(sel):
                normals[sel] = f.phi_grad(names, points[sel])[1]
                weights[sel] = w_surface
        names = [None] + f.names
        two = np.flatnonzero(free & ~on_surf & (ncls == 2))
        if len(two):
            pair = np.argwhere(inc[two])[:, 1].reshape(-1, 2)
            for a, b in np.unique(pair, axis=0):
                sel = two[(pair[:, 0] == a) & (pair[:, 1] == b)]
                normals[sel] = f.phi_grad([names[a]], points[sel])[1] - f.phi_grad([names[b]], points[sel])[1]
            weights[two] = w_iface
        nrm = np.linalg.norm(normals, axis=1, keepdims=True)
        normals = np.where(nrm > 1e-12, normals / np.maximum(nrm, 1e-300), 0.0)
        many = free & ~on_surf & (ncls >= 3)
        normals[many] = np.nan
        weights[many] = w_fixed
        # independent patches (free nodes sharing a cell), each optimised and kept only
        # if it got better (fewer folded cells, or none and a worse cell not worse)
        import scipy.sparse as sps
        from scipy.sparse.csgraph import connected_components

        patch = np.flatnonzero(free[cells].any(axis=1))
        fid = np.full(n, -1)
        fids = np.flatnonzero(free)
        fid[fids] = np.arange(len(fids))
        pc = fid[cells[patch]]
        rows = np.repeat(np.arange(len(patch)), cells.shape[1])
        ok = pc.ravel() >= 0
        inc_pc = sps.csr_matrix((np.ones(ok.sum()), (pc.ravel()[ok], rows[ok])), shape=(len(fids), len(patch)))
        n_comp, comp = connected_components(inc_pc @ inc_pc.T, directed=False)
        first_free = pc[np.arange(len(pc)), np.argmax(pc >= 0, axis=1)]  # every patch cell has one
        cell_comp = comp[first_free]
        out = points.copy()
        for c in range(n_comp):
            sub = patch[cell_comp == c]
            fr = np.zeros(n, bool)
            fr[fids[comp == c]] = True
            new = untangle_patch(out, cells[sub], fr, normals, weights, planar, h=self.h, stop=self.min_quality)
            q_new = scaled_jacobian(new, cells[sub], ct)
            det_new = np.linalg.det(point_jacobians(new, cells[sub])).min(axis=1)
            fold_new, fold_old = int(np.sum(det_new <= 0)), int(np.sum(det[sub] <= 0))
            if fold_new < fold_old or (fold_new == 0 and min(q_new.min(), self.min_quality)
                                       >= min(q[sub].min(), self.min_quality)):
                out = new
                q[sub], det[sub] = q_new, det_new
        return out

    def _relax(self, points, cells, cls, surfaces, rounds, interfaces=False):
        """Fit surfaces (tangential Laplacian + projection), relax single-tissue nodes
        (Laplacian) and, with ``interfaces``, project two-tissue nodes onto their
        interface; every round is quality-checked by :func:`_backoff`."""
        import scipy.sparse as sps

        f, h, ct, planar = self.f, self.h, self.ct, self.planar
        n = len(points)
        on_surf = np.zeros(n, bool)
        for nodes, _, _, _ in surfaces:
            on_surf[nodes] = True
        k = len(f.names) + 1
        inc = np.zeros((n, k), dtype=bool)
        inc[cells.ravel(), np.repeat(cls, cells.shape[1])] = True
        if self.skin:
            inc[:, self.skin] = False
        ncls = inc.sum(axis=1)
        free = (ncls == 1) & ~on_surf
        adj = node_adjacency(cells, ct, n)
        deg = np.asarray(adj.sum(axis=1)).ravel()
        surf_ops = []
        for nodes, names, facets, parent in surfaces:
            e = facets[:, np.r_[np.arange(facets.shape[1]), 0]]
            pairs = np.concatenate([e[:, [c, c + 1]] for c in range(facets.shape[1])])
            a = sps.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n)).tocsr()
            a = a + a.T
            a.data[:] = 1.0
            surf_ops.append((nodes, names, a, np.asarray(a.sum(axis=1)).ravel(), parent))
        groups = {}
        slide = np.zeros(n, bool)
        if interfaces:
            core_surf = np.zeros(n, bool)
            core_surf[surfaces[0][0]] = True
            iface = (ncls == 2) & (~on_surf | core_surf)
            slide = iface & core_surf
            which = np.flatnonzero(iface)
            if len(which):
                two = np.sort(np.argwhere(inc[which])[:, 1].reshape(-1, 2), axis=1)
                for pair in np.unique(two, axis=0):
                    groups[tuple(pair)] = which[np.all(two == pair, axis=1)]
        moved = free | on_surf | slide
        for sel in groups.values():
            moved[sel] = True
        names = [None] + f.names
        cache = {}
        for _ in range(rounds):
            target = points.copy()
            lap = adj @ points / np.maximum(deg, 1)[:, None]
            target[free] = points[free] + 0.6 * (lap[free] - points[free])
            target[planar & free, 0] = points[planar & free, 0]
            # the skin's outer nodes ride on the move of their inner node, then fit
            shift = np.zeros_like(points)
            for nodes, snames, a, d, parent in surf_ops:
                if parent is not None:
                    shift[nodes] = target[parent] - points[parent]
                    keep = np.ones(len(nodes), bool)
                else:
                    keep = ~slide[nodes]
                nodes = nodes[keep]
                ls = a @ points / np.maximum(d, 1)[:, None]
                x = points[nodes] + shift[nodes] + 0.5 * (ls[nodes] - points[nodes])
                x[planar[nodes], 0] = points[nodes][planar[nodes], 0]
                d = _project(f, snames, x, planar[nodes], h, iters=4) - points[nodes]
                norm = np.linalg.norm(d, axis=1, keepdims=True)
                target[nodes] = points[nodes] + d * np.minimum(1.0, self.max_step * h / np.maximum(norm, 1e-300))
                if parent is not None:
                    target[nodes] = np.where(norm > self.max_step * h, target[nodes], x + (
                        _project(f, snames, x, planar[nodes], h, iters=4) - x))
            for (ia, ib), sel in groups.items():
                na, nb = [names[ia]], [names[ib]]

                def psi(x, na=na, nb=nb):
                    va, ga = f.phi_grad(na, x)
                    vb, gb = f.phi_grad(nb, x)
                    return 0.5 * (va - vb), 0.5 * (ga - gb)

                x = _project(f, psi, points[sel], planar[sel], h, iters=3)
                on = slide[sel]
                if on.any():
                    xo, po = x[on], planar[sel][on]
                    for _ in range(3):
                        xo = _project(f, self.core_names, xo, po, h, iters=2)
                        xo = _project(f, psi, xo, po, h, iters=2)
                    x[on] = _project(f, self.core_names, xo, po, h, iters=2)
                target[sel] = x
            points = _backoff(points, target, cells, ct, moved, self.min_quality, cache=cache)
        return points


def _blas_single_thread():
    """Limit BLAS to one thread while meshing (if ``threadpoolctl`` is installed): the
    mesher does many tiny matrix products (L-BFGS updates, 3x3 batches) for which a
    threaded OpenBLAS spins; measured 3x faster optimisation on 2 shared cores."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # optional: only a speed-up
        import contextlib

        return contextlib.nullcontext()
    return threadpool_limits(1, user_api="blas")


def _to_footmesh(field: LabelField, points, cells, cls, dim) -> FootMesh:
    names = np.array([""] + field.names, dtype=object)
    cname = names[cls]
    is_bone = np.isin(cname, BONES)
    tissue = np.where(is_bone, "bone", cname)
    bone = np.where(is_bone, cname, "")
    return FootMesh(points, cells, tissue=tissue, bone=bone, cell_type=cell_type_of_dim(dim))


def build_mesh(field: LabelField, element_size: float, smooth: bool = True, landmarks=None,
               min_quality: float = MIN_QUALITY, min_skin: float = 0.1):
    """Mesh a :class:`LabelField` (2D or 3D); returns ``(FootMesh, MeshQuality)``.

    The mesh carries the standard sets and landmarks (see :mod:`footfe.mesh.sets`).
    """
    from .sets import add_standard_sets
    from .quality import tissue_volumes

    b = _Builder(field, element_size, min_quality=min_quality, min_skin=min_skin)
    with _blas_single_thread():
        points, cells, cls, outer, planar = b.build(smooth=smooth)
    # drop nodes no cell uses (none expected) and flip nothing: cells are positively oriented
    mesh = _to_footmesh(field, points, cells, cls, field.dim)
    p0, c0, k0 = b.before
    before = tissue_volumes(_to_footmesh(field, p0, c0, k0, field.dim))
    b._t = time.perf_counter()
    add_standard_sets(mesh, x_cut=field.x_cut, landmarks=landmarks)
    b._lap("sets")
    quality = MeshQuality.of(
        mesh, threshold=min_quality, label_volume=dict(field.label_volume), volume_before=before,
        element_size=float(element_size), timings=dict(b.timings), n_dropped=b.dropped,
    )
    return mesh, quality
