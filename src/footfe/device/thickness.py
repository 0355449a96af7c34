"""Plantar tissue thickness under a bone and its thickness strain (the study's Eq. 2.1).

The thickness under MTH2 at one load level is the minimum distance, along the loading
axis, between the lowest point of the MT2 bone and the plantar surface (or the loading
plate) beneath it, taken over every image column that the bone covers. From segmented
label volumes (:class:`footfe.imaging.image.Image` + :class:`footfe.anatomy.LabelTable`):

- the loading axis (default the foot frame's ``+z``, plantar -> dorsal) must be parallel
  to one image index axis (MR slices are acquired that way; resample first otherwise);
- in each column the bone's lower face is the lower face of its lowest voxel, the plantar
  surface the lower face of the lowest non-background voxel; with ``plate`` (the plate's
  height in mm along the loading axis) the plate is used instead of the skin;
- thickness = min over columns of (bone face - surface), in mm.

From a model (:func:`surface_thickness`, plain arrays, e.g. a deformed mesh): at each
node of the bone, the distance along the loading axis down to the lowest crossing of the
foot's outer surface (triangles) in that node's column; thickness = min over the nodes.
Both measure the same thing -- the thinnest soft tissue between the bone's lower face and
the plantar surface -- the images to within a voxel along the axis, the mesh at its nodes.

Thickness strain (Eq. 2.1): ``eps = 100 * (t0 - ti) / t0`` in %, t0 unloaded, ti loaded;
positive in compression.

Units: mm, %.

Example
-------
>>> import numpy as np
>>> from footfe.imaging.image import Image
>>> from footfe.anatomy import LabelTable
>>> from footfe.device.thickness import tissue_thickness, thickness_strain
>>> lab = np.zeros((4, 4, 20), int); lab[:, :, 2:] = 2; lab[1:3, 1:3, 10:14] = 12   # fat, MT2
>>> t0 = tissue_thickness(Image(lab, spacing=(1, 1, 0.5)), LabelTable.default())
>>> t0, thickness_strain(t0, 3.0)
(4.0, 25.0)
>>> sq = np.array([[[0, 0, 0], [9, 0, 0], [9, 9, 0]], [[0, 0, 0], [9, 9, 0], [0, 9, 0]]], float)  # sole z = 0
>>> surface_thickness(sq, [[3.0, 3.0, 4.5], [5.0, 4.0, 4.0], [20.0, 4.0, 1.0]])  # the last is off the sole
4.0
"""

from __future__ import annotations

import numpy as np

from footfe.anatomy import LabelTable
from footfe.imaging.image import Image


def thickness_strain(t0: float, ti) -> float | np.ndarray:
    """Eq. 2.1: ``100 * (t0 - ti) / t0`` (%), t0 the unloaded thickness (mm)."""
    if not (np.isfinite(t0) and t0 > 0):
        raise ValueError(f"thickness strain: unloaded thickness t0 must be positive mm, got {t0!r}")
    out = 100.0 * (t0 - np.asarray(ti, dtype=float)) / t0
    return float(out) if np.ndim(out) == 0 else out


def surface_thickness(triangles, bone_points, axis=(0.0, 0.0, 1.0)) -> float:
    """Minimum soft-tissue thickness (mm) under a bone, from a surface (e.g. a model's).

    Parameters
    ----------
    triangles : (t, 3, 3) float
        The foot's outer surface as triangles (mm), e.g. the deformed boundary quads of
        a mesh split by :func:`footfe.analysis.pressure_map.surface_triangles`.
    bone_points : (k, 3) float
        The bone's nodes (mm), at the same configuration.
    axis : 3-vector
        Loading direction, plantar -> dorsal.

    For each bone point the lowest crossing (along ``axis``) of the surface in its column
    is the plantar surface there; points over no triangle are skipped. Raises
    ``ValueError`` when no bone point lies over the surface.
    """
    tri = np.asarray(triangles, dtype=float).reshape(-1, 3, 3)
    pts = np.asarray(bone_points, dtype=float).reshape(-1, 3)
    a = np.asarray(axis, dtype=float).reshape(-1)
    if a.shape != (3,) or np.linalg.norm(a) == 0:
        raise ValueError(f"loading axis must be a non-zero 3-vector, got {axis!r}")
    a = a / np.linalg.norm(a)
    e1 = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(a, e1)
    T = np.stack([tri @ e1, tri @ e2], axis=-1)  # (t, 3, 2) projected
    H = tri @ a  # (t, 3) heights
    Q, hq = np.stack([pts @ e1, pts @ e2], axis=-1), pts @ a
    v0, a1, a2 = T[:, 0], T[:, 1] - T[:, 0], T[:, 2] - T[:, 0]
    det = a1[:, 0] * a2[:, 1] - a1[:, 1] * a2[:, 0]
    ok = np.abs(det) > 1e-12  # triangles seen edge-on cover no column
    v0, a1, a2, det, H = v0[ok], a1[ok], a2[ok], det[ok], H[ok]
    lo, hi = T[ok].min(axis=1), T[ok].max(axis=1)
    best = np.inf
    for q, h in zip(Q, hq):
        near = np.flatnonzero(np.all((lo <= q + 1e-9) & (hi >= q - 1e-9), axis=1))
        r = q - v0[near]
        l1 = (r[:, 0] * a2[near, 1] - r[:, 1] * a2[near, 0]) / det[near]
        l2 = (a1[near, 0] * r[:, 1] - a1[near, 1] * r[:, 0]) / det[near]
        hit = (l1 >= -1e-9) & (l2 >= -1e-9) & (l1 + l2 <= 1 + 1e-9)
        if hit.any():
            Hn = H[near][hit]
            z = Hn[:, 0] + l1[hit] * (Hn[:, 1] - Hn[:, 0]) + l2[hit] * (Hn[:, 2] - Hn[:, 0])
            best = min(best, float(h - z.min()))
    if not np.isfinite(best):
        raise ValueError("surface thickness: no bone point lies over the surface")
    return best


def _axis_of(image: Image, axis) -> tuple[int, int]:
    a = np.asarray(axis, dtype=float).reshape(-1)
    if a.shape != (3,) or np.linalg.norm(a) == 0:
        raise ValueError(f"loading axis must be a non-zero 3-vector, got {axis!r}")
    a = a / np.linalg.norm(a)
    dots = image.direction.T @ a  # cosine between each index axis and the loading axis
    k = int(np.argmax(np.abs(dots)))
    if abs(abs(dots[k]) - 1.0) > 1e-3:
        raise ValueError("loading axis is not parallel to an image index axis; resample the label volume first")
    return k, int(np.sign(dots[k]))


def tissue_thickness(
    labels: Image,
    table: LabelTable,
    bone: str = "MT2",
    axis=(0.0, 0.0, 1.0),
    plate: float | None = None,
) -> float:
    """Minimum soft-tissue thickness (mm) under ``bone`` along the loading ``axis``.

    Parameters
    ----------
    labels : Image
        Integer label volume.
    table : LabelTable
        Maps labels to tissues and bone ids.
    bone : str
        Bone id (``"MT2"`` for the second metatarsal head).
    axis : 3-vector
        Loading direction, plantar -> dorsal (physical, mm frame).
    plate : float, optional
        Plate surface position (mm) along ``axis``; default: the plantar skin surface.
    """
    try:
        bone_label = table.label_of_bone(bone)
    except KeyError:
        raise ValueError(f"label table has no label for bone {bone!r}") from None
    arr = np.asarray(labels.array)
    k, sign = _axis_of(labels, axis)
    # put the loading axis last, running plantar -> dorsal
    vol = np.moveaxis(arr, k, -1)
    if sign < 0:
        vol = vol[..., ::-1]
    n = vol.shape[-1]
    h = labels.spacing[k]
    is_bone = vol == bone_label
    cols = is_bone.any(axis=-1)
    if not cols.any():
        raise ValueError(f"label volume has no voxel of bone {bone} (label {bone_label})")
    first_bone = np.argmax(is_bone, axis=-1)
    if plate is None:
        tissue = vol > 0
        first_tissue = np.argmax(tissue, axis=-1)
        gap = (first_bone - first_tissue)[cols] * h
        return float(gap.min())
    # physical height (along the axis) of the lower face of index 0 along the (flipped) axis
    a = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    origin_h = float(np.asarray(labels.origin) @ a)
    if sign > 0:
        face0 = origin_h - 0.5 * h
    else:
        face0 = origin_h - (n - 1) * h - 0.5 * h
    bone_face = face0 + first_bone[cols] * h
    return float((bone_face - plate).min())


def thickness_series(
    volumes: dict,
    table: LabelTable,
    bone: str = "MT2",
    axis=(0.0, 0.0, 1.0),
    plates: dict | None = None,
    unloaded=0,
) -> dict:
    """Thickness (mm) and Eq. 2.1 strain (%) for label volumes keyed by load level.

    ``volumes[unloaded]`` is the reference; ``plates`` optionally maps levels to plate
    heights (mm). Returns ``{level: {"thickness_mm": t, "strain_pct": eps}}``.
    """
    if unloaded not in volumes:
        raise ValueError(f"thickness series: no unloaded volume at level {unloaded!r}")
    plates = plates or {}
    t = {lv: tissue_thickness(img, table, bone, axis, plates.get(lv)) for lv, img in volumes.items()}
    t0 = t[unloaded]
    return {lv: {"thickness_mm": ti, "strain_pct": thickness_strain(t0, ti)} for lv, ti in t.items()}
