"""User-facing mesh builders: 3D layered mesh, 2D sagittal section, size for a count.

Element sizes (mm) for the study's meshes (uniform grid; the study's meshes were graded,
so footfe matches their element *counts* via :func:`element_size_for`):

* 3D: ~26k and ~40k hexahedra (:data:`STUDY_3D_COUNTS`); ``element_size_for(labels, table,
  26_000)`` / ``40_000`` give the sizes for given labels (docs/mesh.md lists them).
* 2D section through ray 2: :data:`STUDY_2D_COUNTS` quads (study element side under MTH2:
  :data:`STUDY_2D_SIZES` mm); ``n_cells=`` picks the size that gives the count.

Example
-------
>>> import numpy as np
>>> from footfe.imaging import Image
>>> from footfe.anatomy import LabelTable
>>> from footfe.mesh import from_labels
>>> z, y, x = np.meshgrid(np.arange(40), np.arange(40), np.arange(40), indexing="ij")
>>> ball = (x - 19.5) ** 2 + (y - 19.5) ** 2 + (z - 19.5) ** 2
>>> a = np.where(ball < 16 ** 2, 1, 0) + np.where(ball < 14.5 ** 2, 1, 0)   # skin 1 / fat 2
>>> mesh = from_labels(Image(a.astype(np.uint8), spacing=(0.5, 0.5, 0.5)), LabelTable.default(), 1.5)
>>> sorted(map(str, mesh.cell_sets)), mesh.quality.min_scaled_jacobian >= 0.2
(['fat', 'skin'], True)
"""

from __future__ import annotations

import numpy as np

from ..anatomy import LabelTable
from .core import FootMesh
from .fields import LabelField
from .layered import MIN_QUALITY, LayeredMesher, build_mesh

#: Study element counts of the 2D sagittal sections and 3D models.
STUDY_2D_COUNTS = (1160, 3633, 15066)
STUDY_2D_SIZES = (2.08, 0.86, 0.49)
STUDY_3D_COUNTS = (26000, 40000)


def from_labels(labels, table: LabelTable | None = None, element_size: float = 1.8, smooth: bool = True,
                landmarks: dict | None = None, min_quality: float = MIN_QUALITY, min_skin: float = 0.1) -> FootMesh:
    """Layered hexahedral mesh (mm) of a 3D label :class:`~footfe.imaging.Image`.

    Parameters
    ----------
    labels : Image
        Label volume (any spacing, e.g. 0.27 x 0.27 x 2 mm; axis-aligned or oblique).
    table : LabelTable
        Label meanings (default :meth:`LabelTable.default`).
    element_size : float
        Target element side (mm); :func:`element_size_for` gives the size for a cell count.
    smooth : bool
        Fit the inner tissue interfaces and relax the grid (see :mod:`.layered`).
    landmarks : dict, optional
        Known landmarks (e.g. ``Forefoot.landmarks()``); others are estimated.
    min_quality : float
        Scaled-Jacobian floor every node move must respect (0.2).
    min_skin : float
        Skin thinner than this (mm) gets no skin element.

    Returns
    -------
    FootMesh
        With ``tissue`` / ``bone`` per cell, the standard sets of :mod:`.sets`, and a
        :class:`~footfe.mesh.quality.MeshQuality` report as ``mesh.quality``.
    """
    table = table or LabelTable.default()
    field = LabelField.from_image(labels, table)
    mesh, quality = build_mesh(field, element_size, smooth, landmarks, min_quality, min_skin)
    mesh.quality = quality
    return mesh


def _section_field(labels, table: LabelTable, y: float | None, landmarks: dict | None) -> tuple[LabelField, float]:
    from scipy import ndimage

    field3 = LabelField.from_image(labels, table)
    if y is None:
        if landmarks and "MTH2_centre" in landmarks:
            y = float(np.asarray(landmarks["MTH2_centre"], float)[1])
        else:
            mt2 = field3.class_id("MT2")
            if not mt2:
                raise ValueError("sagittal_section: no MT2 bone in the labels; pass y= (mm)")
            idx = np.argwhere(field3.classes == mt2)
            head = idx[idx[:, 0] > idx[:, 0].max() - 0.35 * (idx[:, 0].max() - idx[:, 0].min())]
            y = float(field3.origin[1] + head[:, 1].mean() * field3.spacing[1])
    j = int(np.rint((y - field3.origin[1]) / field3.spacing[1]))
    if not 0 <= j < field3.classes.shape[1] or not field3.classes[:, j, :].any():
        raise ValueError(f"sagittal_section: plane y = {y} mm does not cut the labelled foot")
    sl = field3.classes[:, j, :].astype(np.int64)
    origin = field3.origin[[0, 2]].copy()
    if field3.x_cut is not None:  # drop the replicated padding before the cut
        i0 = int(np.rint((field3.x_cut - field3.origin[0]) / field3.spacing[0] + 0.5))
        sl = sl[i0:]
        origin[0] += i0 * field3.spacing[0]
    names = field3.names
    # no dorsal skin: skin whose outer surface faces up (+z) becomes muscle
    skin, muscle = field3.class_id("skin"), field3.class_id("muscle")
    if skin and muscle:
        body = sl > 0
        phi = ndimage.distance_transform_edt(~body, sampling=field3.spacing[[0, 2]]) - ndimage.distance_transform_edt(
            body, sampling=field3.spacing[[0, 2]])
        gz = np.gradient(ndimage.gaussian_filter(phi, 2.0), axis=1)
        sl[(sl == skin) & (gz > 0)] = muscle
    # back to image labels for LabelField.from_array
    inv = {}
    for k, n in enumerate(names, start=1):
        inv[k] = table.label_of_bone(n) if n not in ("skin", "fat", "muscle", "toe") else table.labels_of(n)[0]
    lut = np.zeros(len(names) + 1, dtype=np.int64)
    for k, v in inv.items():
        lut[k] = v
    field = LabelField.from_array(lut[sl], table, origin, field3.spacing[[0, 2]])
    if field3.x_cut is not None:
        field.x_cut = field3.x_cut
    return field, y


def sagittal_section(labels, table: LabelTable | None = None, y: float | None = None, element_size: float = 2.08,
                     n_cells: int | None = None, smooth: bool = True, landmarks: dict | None = None,
                     outline_sigma: float | None = None) -> FootMesh:
    """2D plane-strain quad mesh of the sagittal plane ``y`` (default through MTH2), mm.

    Points are ``(x, z)``. Tissues as in the study's 2D model: bones, plantar skin, fat
    pad, lumped muscle (dorsal skin is merged into it), toe tissue. Sets as in 3D, with
    line facets (``plantar``, ``dorsal``, ``proximal``, ``surface``). ``n_cells`` (e.g.
    1160, 3633, 15066) overrides ``element_size`` by the size that gives that count.
    ``outline_sigma`` (mm, optional) smooths the label boundaries the mesh is fitted to
    (Gaussian on their distance fields, :attr:`LabelField.sigma`): without it a fine mesh
    follows the voxel terraces of the labels and a coarse one cannot, so the meshed outline
    changes with the density. The mesh carries ``mesh.quality`` and ``mesh.section_y`` (mm).
    """
    table = table or LabelTable.default()
    field, y0 = _section_field(labels, table, y, landmarks)
    if outline_sigma:
        sigma = np.full(2, float(outline_sigma)) / np.asarray(field.spacing, float)
        field.sigma = sigma if field.sigma is None else np.maximum(field.sigma, sigma)
    if n_cells is not None:
        element_size = _size_for(field, n_cells, element_size)
    mesh, quality = build_mesh(field, element_size, smooth, landmarks)
    mesh.quality = quality
    mesh.section_y = y0
    return mesh


def _size_for(field: LabelField, n_target: int, h0: float, iters: int = 6) -> float:
    if n_target < 1:
        raise ValueError(f"n_target must be a positive number of cells, got {n_target}")
    h = float(h0)
    d = field.dim
    for _ in range(iters):
        n = LayeredMesher(field, h).count()
        if abs(n - n_target) <= 0.02 * n_target:
            break
        h *= (n / n_target) ** (1.0 / d)
    return h


def element_size_for(labels, table: LabelTable | None, n_target: int, section_y: float | None = None,
                     section: bool = False, start: float = 1.8) -> float:
    """Element size (mm) whose mesh of ``labels`` has about ``n_target`` cells (+-2 %).

    3D by default; ``section=True`` for the 2D sagittal section (at ``section_y``).
    """
    table = table or LabelTable.default()
    field = _section_field(labels, table, section_y, None)[0] if section else LabelField.from_image(labels, table)
    return _size_for(field, n_target, start)
