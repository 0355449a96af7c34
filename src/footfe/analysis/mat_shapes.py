"""The foam mat's mesh with its interventions (mm): flat slab, metatarsal pad, soft plug,
total-contact top (:mod:`footfe.model.interventions`).

The mat is a structured hexahedral block: a regular ``x``-``y`` grid of vertical node
columns, each from the flat bottom (bonded to the floor) up to its top height
``T(x, y)``, with ``layers`` equal elements in between. Shaping only moves the top, so
the Jacobian of every cell is its plan-view area times its column height over the
layers: no cell can invert while the top stays above the bottom. The scaled Jacobian
(:func:`footfe.mesh.quality.scaled_jacobian`) measures how much the slopes distort them.

The top is then moved as a whole until the lowest foot contact node touches it and none
is below it (taking, in each grid quad, the higher of its two triangulations, so
whichever one the contact uses): the unloaded foot starts on the mat, as on the flat
one. Top nodes between the foot's skin nodes may still reach into the skin by
:attr:`MatMesh.poke` (the node-to-surface contact only sees the foot's nodes): keep the
mat's elements no finer than the skin's.

Example
-------
>>> import felupe as fem
>>> import numpy as np
>>> from footfe.mesh import FootMesh
>>> from footfe.model import FoamMat, MetatarsalPad
>>> box = fem.Cube(a=(0, 0, 0), b=(20, 10, 5), n=(11, 6, 3))
>>> quads = box.cells[:, :4][np.all(box.points[box.cells[:, :4], 2] == 0, axis=1)]
>>> foot = FootMesh(box.points, box.cells, np.full(box.ncells, "fat"), surface_sets={"plantar": quads})
>>> pad = MetatarsalPad(height=1.0, length=8.0, width=6.0, centre_xy=(10.0, 5.0))
>>> m = mat_mesh_with(foot, FoamMat(thickness=2.0, layers=2, margin=1.0, element_size=1.0, pad=pad),
...                   0.0, np.unique(quads))
>>> round(m.top_shift, 6), round(m.poke, 6), m.min_scaled_jacobian > 0.5
(0.790123, 0.209877, True)

The apex sits between skin nodes 2 mm apart: the nodes 1 mm off the centre see the dome
at ``(1 - (1/3)^2)^2 = 0.790`` mm, so the apex reaches 0.210 mm into the skin.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..mesh.core import FootMesh
from ..mesh.quality import scaled_jacobian
from ..model.interventions import MTH_NAMES, MetatarsalPad, SoftPlug, TotalContact
from .problem import resolve_material

__all__ = ["MatMesh", "dome_height", "grid_top_height", "lower_envelope", "mat_mesh_with", "pad_centre",
           "plug_centre", "plug_material"]


@dataclass
class MatMesh:
    """The mat's mesh (local indices; mm).

    Attributes
    ----------
    points, cells : (n, 3) float, (m, 8) int
    tissue : (m,) str, ``"mat"`` or ``"mat_plug"`` (the soft plug) per cell
    top : (k, 4) int, the top quads (the contact's master surface)
    bottom : (b,) int, bottom nodes (bonded to the floor)
    top_height : (nx, ny) float, the top ``z`` of each node column, on ``grid_x`` x ``grid_y``
    grid_x, grid_y : the column coordinates
    top_shift : float, how far the top was moved down (up if negative) so the foot's
        contact nodes start on it, none inside
    poke : float, how far top nodes reach above the plantar skin between the foot's
        nodes (a mat finer than the skin or a dome tip between skin nodes; the
        node-to-surface contact does not see it)
    min_scaled_jacobian : float, over the mat's cells (1 = ideal, <= 0 inverted)
    """

    points: np.ndarray
    cells: np.ndarray
    tissue: np.ndarray
    top: np.ndarray
    bottom: np.ndarray
    top_height: np.ndarray
    grid_x: np.ndarray
    grid_y: np.ndarray
    top_shift: float
    poke: float
    min_scaled_jacobian: float


def lower_envelope(points: np.ndarray, quads: np.ndarray, xy: np.ndarray, chunk: int = 512) -> np.ndarray:
    """The lowest ``z`` of the quad surface ``points[quads]`` (each split into two
    triangles) above each of the points ``xy`` (k, 2) in plan view; NaN where no triangle
    covers the point. Triangles edge-on in plan view are skipped."""
    quads = np.asarray(quads, dtype=np.int64)
    tri = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
    p = points[tri]  # (t, 3, 3)
    a, b, c = p[:, 0, :2], p[:, 1, :2], p[:, 2, :2]
    det = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1])
    scale = np.maximum(np.abs(det).max(initial=0.0), 1e-300)
    ok = np.abs(det) > 1e-9 * scale
    a, b, c, det, z = a[ok], b[ok], c[ok], det[ok], p[ok, :, 2]
    xy = np.asarray(xy, dtype=float)
    out = np.full(len(xy), np.nan)
    eps = 1e-9
    for s in range(0, len(xy), chunk):
        q = xy[s : s + chunk, None, :]  # (k, 1, 2)
        l1 = ((q[..., 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (q[..., 1] - a[:, 1])) / det
        l2 = ((b[:, 0] - a[:, 0]) * (q[..., 1] - a[:, 1]) - (q[..., 0] - a[:, 0]) * (b[:, 1] - a[:, 1])) / det
        l0 = 1.0 - l1 - l2
        inside = (l0 >= -eps) & (l1 >= -eps) & (l2 >= -eps)
        zz = l0 * z[:, 0] + l1 * z[:, 1] + l2 * z[:, 2]
        zz = np.where(inside, zz, np.inf).min(axis=1)
        out[s : s + chunk] = np.where(np.isfinite(zz), zz, np.nan)
    return out


def grid_top_height(grid_x: np.ndarray, grid_y: np.ndarray, height: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """The top of a structured grid surface (node heights ``height[i, j]`` at
    ``(grid_x[i], grid_y[j])``) above points ``xy`` (k, 2): in each grid quad the higher of
    its two triangulations (an upper bound of the bilinear face and of either split).
    Points outside the grid are clamped onto its edge."""
    xy = np.asarray(xy, dtype=float)
    i = np.clip(np.searchsorted(grid_x, xy[:, 0]) - 1, 0, len(grid_x) - 2)
    j = np.clip(np.searchsorted(grid_y, xy[:, 1]) - 1, 0, len(grid_y) - 2)
    u = np.clip((xy[:, 0] - grid_x[i]) / (grid_x[i + 1] - grid_x[i]), 0.0, 1.0)
    v = np.clip((xy[:, 1] - grid_y[j]) / (grid_y[j + 1] - grid_y[j]), 0.0, 1.0)
    z00, z10, z01, z11 = height[i, j], height[i + 1, j], height[i, j + 1], height[i + 1, j + 1]
    split_a = np.where(u >= v, z00 + u * (z10 - z00) + v * (z11 - z10), z00 + v * (z01 - z00) + u * (z11 - z01))
    split_b = np.where(u + v <= 1.0, z00 + u * (z10 - z00) + v * (z01 - z00),
                       z11 + (1.0 - u) * (z01 - z11) + (1.0 - v) * (z10 - z11))
    return np.maximum(split_a, split_b)


def _mth_xy(landmarks: dict, names) -> np.ndarray:
    return np.array([np.asarray(landmarks[f"{n}_centre"], dtype=float)[:2] for n in names
                     if f"{n}_centre" in landmarks]).reshape(-1, 2)


def pad_centre(pad: MetatarsalPad, landmarks: dict) -> np.ndarray:
    """The dome's centre (x, y) mm: ``pad.centre_xy``, or from the MTH landmarks (see
    :class:`~footfe.model.MetatarsalPad`)."""
    if pad.centre_xy is not None:
        return np.asarray(pad.centre_xy, dtype=float)
    heads = _mth_xy(landmarks, ("MTH2", "MTH3", "MTH4"))
    if len(heads) == 0:
        heads = _mth_xy(landmarks, MTH_NAMES)
    if len(heads) == 0:
        raise ValueError("the metatarsal pad is placed from the metatarsal heads, but the mesh has no MTH landmarks; "
                         "give MetatarsalPad(centre_xy=(x, y))")
    x, y = heads.mean(axis=0)
    return np.array([x - pad.behind - pad.length / 2, y])


def plug_centre(plug: SoftPlug, landmarks: dict) -> np.ndarray:
    """The plug's centre (x, y) mm: ``plug.centre_xy`` or the ``MTHi_centre`` landmark."""
    if plug.centre_xy is not None:
        return np.asarray(plug.centre_xy, dtype=float)
    key = f"{plug.under}_centre"
    if key not in landmarks:
        raise ValueError(f"the soft plug under {plug.under} needs the mesh landmark {key!r}, which it does not have; "
                         f"give SoftPlug(centre_xy=(x, y))")
    return np.asarray(landmarks[key], dtype=float)[:2]


def dome_height(pad: MetatarsalPad, centre: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """The pad's rise above the flat top at ``xy`` (k, 2), mm: ``height (1 - r^2)^2``
    inside the footprint ellipse, 0 outside."""
    d = (np.asarray(xy, dtype=float) - centre) / [pad.length / 2, pad.width / 2]
    r2 = np.einsum("ij,ij->i", d, d)
    return np.where(r2 < 1.0, pad.height * (1.0 - r2) ** 2, 0.0)


def plug_material(mat_material, plug: SoftPlug):
    """The plug's Material: ``plug.material``, or the mat's with every ``mu`` (and the
    bulk modulus, through ``D``) times ``plug.stiffness_ratio``."""
    if plug.material is not None:
        return resolve_material(plug.material)
    base = resolve_material(mat_material)
    r = plug.stiffness_ratio
    changes = {"mu": tuple(np.atleast_1d(np.asarray(base.mu, dtype=float)) * r), "name": f"{base.name or 'mat'}_soft"}
    if hasattr(base, "D"):
        changes["D"] = tuple(np.atleast_1d(np.asarray(base.D, dtype=float)) / r)
    return replace(base, **changes)


def _contour_height(mesh: FootMesh, contour: TotalContact, xy: np.ndarray, top_z: float) -> np.ndarray:
    """Top heights following the plantar skin's lower envelope (nearest covered column
    beyond the footprint), capped at ``top_z + contour.max_rise``."""
    from scipy.spatial import cKDTree

    quads = np.asarray(mesh.surface_sets["plantar"])
    z = lower_envelope(mesh.points, quads, xy)
    covered = np.isfinite(z)
    if not np.any(covered):
        raise ValueError("the total-contact top found no plantar skin above the mat")
    if not np.all(covered):
        # the nearest covered column, not the nearest skin node: the plantar set climbs
        # the foot's sides, and their heights just outside the outline would raise a wall
        # there that the whole top must then be lowered under
        _, near = cKDTree(xy[covered]).query(xy[~covered])
        z[~covered] = z[covered][near]
    return np.minimum(z, top_z + contour.max_rise)


def _conform(gx, gy, height, x) -> np.ndarray:
    """Lower the columns around each foot node ``x`` that is below the grid's top (a
    node next to a toe cleft or a steep side within one grid cell) by its depth: the top
    over a grid quad is a convex combination of its corners, so lowering all four by that
    depth lifts the node out (and no other node in)."""
    i = np.clip(np.searchsorted(gx, x[:, 0]) - 1, 0, len(gx) - 2)
    j = np.clip(np.searchsorted(gy, x[:, 1]) - 1, 0, len(gy) - 2)
    depth = np.maximum(grid_top_height(gx, gy, height, x[:, :2]) - x[:, 2], 0.0)
    drop = np.zeros_like(height)
    for di in (0, 1):
        for dj in (0, 1):
            np.maximum.at(drop, (i + di, j + dj), depth)
    return height - drop


def mat_mesh_with(mesh: FootMesh, spec, top_z: float, nodes: np.ndarray) -> MatMesh:
    """The :class:`MatMesh` of the FoamMat ``spec`` (with its pad, plug and contour) under
    the footprint of the foot nodes ``nodes`` (the contact candidates), flat top at
    ``top_z`` (mm) before shaping. A flat spec gives the plain slab of
    :func:`footfe.analysis.geometry.mat_mesh`."""
    import felupe as fem

    xy = mesh.points[nodes, :2]
    lo = xy.min(axis=0) - spec.margin
    hi = xy.max(axis=0) + spec.margin
    if spec.element_size is None:
        q = mesh.points[mesh.surface_sets["plantar"]]
        h = float(np.linalg.norm(q[:, 1] - q[:, 0], axis=1).mean())
    else:
        h = float(spec.element_size)
    nx, ny = (np.maximum(2, np.ceil((hi - lo) / h).astype(int)) + 1).tolist()
    layers = int(spec.layers)
    box = fem.Cube(a=(lo[0], lo[1], 0.0), b=(hi[0], hi[1], 1.0), n=(nx, ny, layers + 1))
    gx, gy = np.linspace(lo[0], hi[0], nx), np.linspace(lo[1], hi[1], ny)
    cols = np.stack(np.meshgrid(gx, gy, indexing="ij"), axis=-1).reshape(-1, 2)

    height = np.full(len(cols), float(top_z))
    if spec.contour is not None:
        height = _conform(gx, gy, _contour_height(mesh, spec.contour, cols, float(top_z)).reshape(nx, ny),
                          mesh.points[nodes]).ravel()
    if spec.pad is not None:
        height = height + dome_height(spec.pad, pad_centre(spec.pad, mesh.landmarks), cols)
    height = height.reshape(nx, ny)
    shift = poke = 0.0
    if not spec.is_flat:
        # the foot's contact nodes touch the top (gap 0 at the lowest), none below it
        shift = float(np.max(grid_top_height(gx, gy, height, xy) - mesh.points[nodes, 2]))
        height = height - shift
        into_foot = height.ravel() - lower_envelope(mesh.points, mesh.surface_sets["plantar"], cols)
        poke = float(np.nanmax(into_foot, initial=0.0))
    bottom_z = float(height.min()) - spec.thickness

    pts = box.points.copy()
    i = np.rint((pts[:, 0] - lo[0]) / (hi[0] - lo[0]) * (nx - 1)).astype(int)
    j = np.rint((pts[:, 1] - lo[1]) / (hi[1] - lo[1]) * (ny - 1)).astype(int)
    zeta = np.rint(pts[:, 2] * layers) / layers
    pts[:, 0], pts[:, 1] = gx[i], gy[j]
    pts[:, 2] = bottom_z + (height[i, j] - bottom_z) * zeta
    cells = box.cells
    is_top = np.isclose(zeta, 1.0)
    top = cells[:, 4:8][np.all(is_top[cells[:, 4:8]], axis=1)]
    bottom = np.flatnonzero(np.isclose(zeta, 0.0))

    tissue = np.full(len(cells), "mat", dtype=object)
    if spec.plug is not None:
        tissue[_plug_cells(spec.plug, plug_centre(spec.plug, mesh.landmarks), pts, cells, height, gx, gy)] = \
            "mat_plug"
    sj = scaled_jacobian(pts, cells, "hexahedron")
    if not np.all(sj > 0):
        raise ValueError(f"the mat mesh has {int(np.sum(sj <= 0))} inverted cells (a top below its bottom)")
    return MatMesh(pts, cells, tissue.astype(str), top, bottom, height, gx, gy, shift, max(poke, 0.0), float(sj.min()))


def _plug_cells(plug: SoftPlug, centre, pts, cells, height, gx, gy) -> np.ndarray:
    """Cells of the plug: centroid within the radius in plan view and within ``depth``
    below the column's top."""
    c = pts[cells].mean(axis=1)
    inside = np.linalg.norm(c[:, :2] - centre, axis=1) <= plug.diameter / 2
    if plug.depth is not None:
        inside &= grid_top_height(gx, gy, height, c[:, :2]) - c[:, 2] <= plug.depth
    if not np.any(inside):
        raise ValueError(f"the soft plug at ({centre[0]:.1f}, {centre[1]:.1f}) mm, diameter {plug.diameter} mm, "
                         f"holds no mat cell: it is off the mat or smaller than its elements")
    return np.flatnonzero(inside)
