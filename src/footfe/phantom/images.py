"""The phantom's image set: labels, synthetic T1 MRI and recoloured MRI on one grid (mm).

:func:`phantom_images` rasterises the phantom once on a fine grid (sub-voxels of at most
``subvoxel`` mm, e.g. 0.2734 x 0.2734 x 0.5 mm for the study's 2 mm slices) and derives
from it, on the target grid: the label volume (majority label of each voxel's
sub-voxels), the T1-weighted image (true partial-volume average of the sub-voxel
intensities, then blur, bias and noise; :func:`~footfe.phantom.mri.synthetic_t1`) and the
recoloured image.

Example
-------
>>> from footfe.phantom import Forefoot
>>> from footfe.phantom.images import phantom_images
>>> box = [[0, -30, 0], [60, 10, 30]]                     # around MTH1-2 (mm)
>>> imgs = phantom_images(Forefoot(), spacing=(2.0, 2.0, 2.0), subvoxel=1.0, bounds=box)
>>> sorted(imgs), imgs["t1"].same_grid(imgs["labels"])
(['labels', 'recoloured', 't1'], True)
"""

from __future__ import annotations

import numpy as np

from ..anatomy import LabelTable
from ..imaging.image import Image
from .forefoot import Forefoot
from .raster import STUDY_SPACING
from .mri import block_mode, recoloured, synthetic_t1


def phantom_images(phantom: Forefoot, spacing=STUDY_SPACING, seed: int = 0, subvoxel: float = 0.5,
                   table: LabelTable | None = None, bounds=None, **t1_options) -> dict[str, Image]:
    """Labels (uint8), synthetic T1 and recoloured image of ``phantom`` at ``spacing`` (mm).

    ``bounds`` (``[[xmin, ymin, zmin], [xmax, ymax, zmax]]`` mm) limits the images to a
    box (default the whole phantom, :meth:`Forefoot.grid`). ``t1_options`` go to
    :func:`~footfe.phantom.mri.synthetic_t1` (``psf_fwhm_mm``, ``bias``, ``noise``, ...).
    """
    table = table or LabelTable.default()
    if not subvoxel > 0:
        raise ValueError(f"phantom_images: subvoxel must be > 0 mm, got {subvoxel!r}")
    coarse = phantom.grid(spacing, bounds)
    sp = np.asarray(coarse.spacing)
    factor = np.maximum(1, np.ceil(sp / subvoxel - 1e-9)).astype(int)
    fsp = sp / factor
    fine_grid = Image(np.zeros(tuple(np.asarray(coarse.shape) * factor), dtype=np.uint8), tuple(fsp),
                      tuple(np.asarray(coarse.origin) - sp / 2 + fsp / 2))
    fine = phantom.rasterize(grid=fine_grid, supersample=(1, 1, 1), table=table)
    labels = block_mode(fine, factor)
    t1 = synthetic_t1(fine, table, seed=seed, downsample=factor, **t1_options)
    if not (t1.same_grid(labels) and labels.same_grid(coarse)):  # block averaging must give the target grid
        raise RuntimeError("phantom_images: internal grid mismatch between labels and T1")
    return {"labels": labels, "t1": t1, "recoloured": recoloured(labels, table)}


def loaded_images(images: dict[str, Image], mesh, displacements, spacing: float = 1.0, margin: float = 10.0,
                  label_keys=("labels",), grid: Image | None = None, smooth: bool = False) -> list[dict[str, Image]]:
    """The image set under load: ``images`` warped by each nodal displacement set (mm).

    Parameters
    ----------
    images : dict of Image
        Reference images, e.g. :func:`phantom_images` output; keys in ``label_keys`` are
        warped with nearest sampling, the others trilinearly.
    mesh : FootMesh or (n, 3) array
        The hexahedral mesh (finite-element interpolation of the displacements), or bare
        reference node coordinates (mm).
    displacements : sequence of (n, 3) arrays
        Nodal displacements (mm), one per load level.
    smooth : bool
        Deform by the thin-plate spline through the nodal displacements
        (:meth:`~footfe.imaging.warp.DisplacementField.smooth_series_from_nodes`, on a
        grid of ``spacing`` mm) instead of the finite-element interpolation: a field
        without kinks at the nodes, where the objective of the identification reads the
        images (docs/inverse.md).
    spacing, margin : float
        Grid (mm) on which the displacement field is interpolated (see
        :meth:`~footfe.imaging.warp.DisplacementField.series_from_mesh`); with a mesh,
        only outside it: inside, voxels are mapped back through the finite-element map
        itself (:class:`~footfe.imaging.warp.MeshDeformation`).
    grid : Image, optional
        That grid given directly (e.g. a small box around the region the images cover,
        far cheaper than the mesh's whole bounding box at a fine spacing); not with
        ``smooth``.
    """
    from ..imaging.warp import DisplacementField, MeshDeformation, warp_series

    points = np.asarray(getattr(mesh, "points", mesh), dtype=float)
    cells = getattr(mesh, "cells", None)
    if cells is not None and getattr(mesh, "cell_type", "hexahedron") != "hexahedron":
        raise ValueError("loaded_images: the mesh must be hexahedral (3D)")
    if smooth:
        if grid is not None:
            raise ValueError("loaded_images: give grid or smooth, not both")
        fields = DisplacementField.smooth_series_from_nodes(points, displacements, spacing=spacing, margin=margin)
        return warp_series(images, fields, label_keys=label_keys)
    fields = DisplacementField.series_from_mesh(points, displacements, cells=cells, grid=grid, spacing=spacing, margin=margin)
    if cells is not None:  # exact inverse of the FE map inside the mesh; the grid field outside
        fields = [MeshDeformation(points, u, cells, f) for u, f in zip(displacements, fields)]
    return warp_series(images, fields, label_keys=label_keys)
