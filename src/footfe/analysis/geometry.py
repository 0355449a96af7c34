"""Geometry the FE problem adds to the foot mesh (mm): the dorsal cast surface, the foam
mat's mesh and the extra points of the rigid items.

Extra points are mesh points without cells that carry the unknowns of rigid items, as
FElupe's ``MultiPointConstraint`` centre points do: the centre of each plate / floor /
cast, the midfoot reference point and one point per joint (component 0: the angle).

Example
-------
>>> import felupe as fem
>>> import numpy as np
>>> from footfe.mesh import FootMesh
>>> from footfe.model import FoamMat
>>> box = fem.Cube(a=(0, 0, 0), b=(10, 10, 5), n=3)
>>> foot = FootMesh(box.points, box.cells, np.full(box.ncells, "fat"),
...                 surface_sets={"plantar": box.cells[:, :4][np.all(box.points[box.cells[:, :4], 2] == 0, axis=1)]})
>>> pts, cells, top, bottom = mat_mesh(foot, FoamMat(thickness=2.0, layers=1, margin=1.0), 0.0, np.arange(9))
>>> float(pts[:, 2].min()), float(pts[:, 2].max()), len(top) == len(cells)
(-2.0, 0.0, True)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..mesh.core import FootMesh
from ..model.spec import Cast, FoamMat
from ..solve.items import TriangleSurface, outward_quads
from .mat_shapes import mat_mesh_with

__all__ = ["FootNodes", "cast_contact_geometry", "dorsal_cast_surface", "foot_nodes", "mat_mesh"]


def _vertex_normals(points, quads, n):
    x = points[quads]
    fn = np.cross(x[:, 2] - x[:, 0], x[:, 3] - x[:, 1])  # area-weighted (x2)
    vn = np.zeros((n, 3))
    np.add.at(vn, quads, np.repeat(fn[:, None], 4, axis=1))
    norm = np.linalg.norm(vn, axis=1)
    used = norm > 0
    vn[used] /= norm[used, None]
    return vn, used


def dorsal_cast_surface(mesh: FootMesh, offset: float = 1.0, smoothing: int = 5, surface: str = "dorsal"):
    """The dorsal cast as a :class:`TriangleSurface`: the outward-oriented quads of
    ``mesh.surface_sets[surface]``, each vertex moved ``offset`` mm along its
    (area-weighted) outward normal after ``smoothing`` Taubin (non-shrinking) smoothing
    passes of the surface; vertices that smoothing moved inwards are pushed back out first,
    so the cast never dips into the skin (it bridges the clefts between toes).
    Triangles face the foot."""
    if surface not in mesh.surface_sets or len(mesh.surface_sets[surface]) == 0:
        raise ValueError(f"mesh has no surface set {surface!r} for the cast")
    quads = np.asarray(mesh.surface_sets[surface])
    if quads.shape[1] != 4:
        raise ValueError("the dorsal cast needs a quad surface (3-D hexahedral mesh)")
    quads = outward_quads(mesh, quads)
    n = mesh.n_points
    vn, used = _vertex_normals(mesh.points, quads, n)
    idx = np.flatnonzero(used)
    # neighbours along quad edges
    edges = np.concatenate([quads[:, [0, 1]], quads[:, [1, 2]], quads[:, [2, 3]], quads[:, [3, 0]]])
    edges = np.unique(np.sort(edges, axis=1), axis=0)
    base = mesh.points.copy()
    cnt = np.zeros(n)
    for a in (0, 1):
        np.add.at(cnt, edges[:, a], 1.0)

    def laplace(x, w):
        acc = np.zeros((n, 3))
        for a, b in ((0, 1), (1, 0)):
            np.add.at(acc, edges[:, a], x[edges[:, b]])
        y = x.copy()
        y[idx] = x[idx] + w * (acc[idx] / cnt[idx, None] - x[idx])
        return y

    # Taubin lambda|mu smoothing: removes the staircase of the voxel-based skin without
    # the shrinkage of plain Laplacian smoothing (which would push the cast into the toes)
    for _ in range(int(smoothing)):
        base = laplace(laplace(base, 0.5), -0.53)
    vn, _ = _vertex_normals(base, quads, n)
    # a cast does not dip into the skin: where smoothing moved a vertex inwards (peaks of
    # the toes), push it back out to its original height along the normal
    inward = np.maximum(0.0, np.einsum("ij,ij->i", mesh.points - base, vn))
    verts = base + (offset + inward)[:, None] * vn
    remap = -np.ones(n, dtype=np.int64)
    remap[idx] = np.arange(len(idx))
    q = remap[quads]
    tris = np.concatenate([q[:, [0, 2, 1]], q[:, [0, 3, 2]]])  # reversed: normals face the foot
    return TriangleSurface(verts[idx], tris)


def mat_mesh(mesh: FootMesh, spec: FoamMat, top_z: float, nodes: np.ndarray):
    """Hexahedral mat (points, cells, top quads, bottom node ids local) under the
    footprint of ``nodes`` (mm), top at ``top_z``; the shaped mat with its cell tissues
    and quality is :func:`footfe.analysis.mat_shapes.mat_mesh_with`."""
    m = mat_mesh_with(mesh, spec, top_z, nodes)
    return m.points, m.cells, m.top, m.bottom


def cast_contact_geometry(mesh: FootMesh, spec: Cast, excluded_nodes, notes: list | None = None):
    """The dorsal cast of ``spec`` on ``mesh``: ``(surface, nodes, facets)`` -- the offset
    :class:`TriangleSurface`, the dorsal candidate nodes (upward-facing dorsal facets, less
    ``excluded_nodes`` such as bone and proximal-cut nodes, less nodes that start behind the
    offset surface in clefts or under overhangs) and those upward-facing quads. A line about
    the nodes left out is appended to ``notes``."""
    if "dorsal" not in mesh.surface_sets or len(mesh.surface_sets["dorsal"]) == 0:
        raise ValueError("Model.mesh has no surface set 'dorsal' for the cast")
    quads = outward_quads(mesh, mesh.surface_sets["dorsal"])
    xq = mesh.points[quads]
    nq = np.cross(xq[:, 2] - xq[:, 0], xq[:, 3] - xq[:, 1])
    up = quads[nq[:, 2] / np.linalg.norm(nq, axis=1) > spec.min_normal_z]
    cast_mesh = FootMesh(mesh.points, mesh.cells, mesh.tissue, surface_sets={"cast": up})
    surf = dorsal_cast_surface(cast_mesh, spec.offset, spec.smoothing, surface="cast")
    nodes = np.setdiff1d(np.unique(up), np.asarray(excluded_nodes, dtype=np.int64))
    g0 = surf.evaluate(mesh.points[nodes])[0]
    if np.any(g0 < 0):
        if notes is not None:
            notes.append(f"cast: {int(np.sum(g0 < 0))} of {len(nodes)} dorsal nodes start behind the "
                         f"offset surface (min gap {g0.min():.2f} mm) and are left out of the cast contact")
        nodes = nodes[g0 >= 0]
    return surf, nodes, up


@dataclass
class FootNodes:
    """Node sets of a foot mesh that the rigid items are made of (mesh indices):
    ``bone_nodes`` per bone, ``is_bone`` mask, ``proximal`` cut face and ``plantar`` contact
    candidates (plantar skin, not on a bone, not on the proximal cut: those are clamped or
    carried by the rigid midfoot, and a plate pressing on them gives a spurious peak at the
    cut edge). ``mat_contact``: the skin nodes a foam mat touches, the plantar set with its
    proximal cut (not on a bone): the cut rides on the rigid midfoot, and left out of a
    deforming mat's contact it sinks into the mat while the skin beside it is held up
    (inverted skin cells at the cut)."""

    bone_nodes: dict
    is_bone: np.ndarray
    proximal: np.ndarray
    plantar: np.ndarray
    mat_contact: np.ndarray


def chain_bones(bone_nodes: dict, n_points: int) -> dict:
    """Node sets of the bones as rigid bodies of a joint chain (mesh indices): a node
    shared by two bones (a coarse mesh closing a joint gap) goes with the metatarsal,
    which is taken first. A bone left with no node of its own (all shared: e.g. PH1 at
    7 mm) is not a body; it moves with its neighbour and has no joint of its own."""
    taken = np.zeros(n_points, dtype=bool)
    out = {}
    for b in sorted(bone_nodes, key=lambda name: (not name.startswith("MT"), name)):
        nodes = np.asarray(bone_nodes[b])
        nodes = nodes[~taken[nodes]]
        taken[nodes] = True
        if len(nodes):
            out[b] = nodes
    return out


def foot_nodes(mesh: FootMesh) -> FootNodes:
    """The :class:`FootNodes` of ``mesh`` (needs its ``plantar`` and ``proximal`` sets)."""
    bones = [b for b in np.unique(mesh.bone) if b]
    bone_nodes = {b: mesh.node_sets.get(f"bone:{b}", mesh.nodes_of_cells(np.flatnonzero(mesh.bone == b)))
                  for b in bones}
    is_bone = np.zeros(mesh.n_points, dtype=bool)
    for nodes in bone_nodes.values():
        is_bone[nodes] = True
    proximal = np.asarray(mesh.node_sets["proximal"])
    plantar = np.setdiff1d(mesh.node_sets["plantar"], np.union1d(np.flatnonzero(is_bone), proximal))
    mat_contact = np.setdiff1d(mesh.node_sets["plantar"], np.flatnonzero(is_bone))
    return FootNodes(bone_nodes, is_bone, proximal, plantar, mat_contact)
