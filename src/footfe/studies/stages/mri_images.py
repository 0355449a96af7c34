"""The MRI experiment's image comparison: the model over the loaded images, and the
thickness strain under MTH2 from both (mm, N, %).

Loaded images: the subject's reference images (labels + MRI of the subject stage)
carried to each load level by :func:`footfe.phantom.images.loaded_images`, i.e. warped by
the solved nodal displacements of that level. On the phantom these are the images a
twin experiment would "scan" (as :mod:`footfe.studies.twin` builds them): they come from
this very solution, so the overlays and the thickness comparison check the image chain
(warp, voxel size, mesh outline) -- they cannot show a misfit of the model, and the section
says so. Measured loaded scans (``[mri_experiment] loaded_labels``, one label volume per
level, and optionally ``loaded_images``) replace them: then the figures show the fit.

* :func:`model_vs_image_figure` -- per level, the loaded MRI slice (sagittal and coronal
  through MTH2) with its labels and the deformed mesh's outline and tissue interfaces;
* :func:`thickness_rows` -- the soft-tissue thickness under MT2 and its Eq. 2.1 strain at
  each level, from the model's deformed surface (:func:`footfe.device.surface_thickness`
  at the bone's nodes) and from the loaded label images
  (:func:`footfe.device.tissue_thickness`, to within one voxel along z).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from . import figures

__all__ = ["model_thickness", "model_vs_image_figure", "thickness_rows"]


def model_thickness(mesh, u=None, bone: str = "MT2") -> float:
    """Soft tissue (mm) under ``bone`` from the mesh's outer surface at the node positions
    ``mesh.points + u`` (``u`` (n, 3) mm, None: the reference)."""
    from ...analysis.pressure_map import surface_triangles
    from ...device.thickness import surface_thickness
    from ...mesh.topology import boundary_facets

    x = np.asarray(mesh.points, dtype=float) + (0.0 if u is None else np.asarray(u, dtype=float))
    cells = np.flatnonzero(np.asarray(mesh.bone).astype(str) == bone)
    if cells.size == 0:
        raise ValueError(f"the mesh has no cells of bone {bone}")
    facets, _, _ = boundary_facets(mesh.cells, mesh.cell_type)
    tri, _ = surface_triangles(x, facets, np.zeros(len(x)))
    return surface_thickness(tri, x[mesh.nodes_of_cells(cells)])


def thickness_rows(mesh, displacements, levels, reference_labels, loaded_labels, table, bone: str = "MT2"):
    """Rows ``[level, model mm, model %, images mm, images %, images - model mm]``, the
    unloaded reference first (level "0 N"); thickness strain 100 (t0 - t) / t0 (Eq. 2.1)."""
    from ...device.thickness import thickness_strain, tissue_thickness

    t_model = [model_thickness(mesh, None, bone)] + [model_thickness(mesh, u, bone) for u in displacements]
    t_img = [tissue_thickness(reference_labels, table, bone)] + [tissue_thickness(lab, table, bone)
                                                                 for lab in loaded_labels]
    rows = []
    for name, tm, ti in zip(["0 N (unloaded)", *levels], t_model, t_img):
        rows.append([name, tm, thickness_strain(t_model[0], tm), ti, thickness_strain(t_img[0], ti), ti - tm])
    return rows


def model_vs_image_figure(path, mesh, displacements, levels, loaded, table, plate_heights=None):
    """PNG: one row per level, the loaded MRI (or labels) slice through MTH2, sagittal and
    coronal, with the deformed model over it (see :func:`figures.model_overlay`)."""
    c = np.asarray(mesh.landmarks.get("MTH2_centre", mesh.points.mean(axis=0)), dtype=float)
    panels = []
    for i, (name, u, imgs) in enumerate(zip(levels, displacements, loaded)):
        deformed = replace(mesh, points=np.asarray(mesh.points, float) + np.asarray(u, float))
        image = imgs.get("t1", imgs["labels"])
        plate = None if plate_heights is None else plate_heights[i]
        cu = c + np.asarray(u, float)[np.argmin(np.linalg.norm(mesh.points - c, axis=1))]
        for plane, axis, pos in (("sagittal", 1, cu[1]), ("coronal", 0, cu[0])):
            panels.append({"title": f"{name}, {plane} through MTH2", "image": image, "labels": imgs["labels"],
                           "mesh": deformed, "axis": axis, "position": float(pos), "plate": plate, "ncols": 2})
    return figures.model_overlay(path, panels, table, title="Model (deformed mesh) over the loaded images")


def _thickness_labels(ctx, labels):
    """Labels for the thickness and the displacement grid to warp them with: for the phantom
    a 0.5 x 0.5 x 0.25 mm box around MTH2 rasterised from its implicit geometry (the
    subject's voxels, 2 mm by default, would quantise a ~1 mm compression away) and a
    1 mm grid over the box; else the subject's labels and None (a grid at the images'
    spacing)."""
    if not ctx.inputs["subject"].get("phantom"):
        return labels, None, "the subject's label volume"
    from ...imaging.image import Image
    from ...phantom import Forefoot

    ff = Forefoot()
    c = ff.landmarks()["MTH2_centre"]
    # the head's lower half and the soft tissue below it: the fewer voxels, the cheaper the warp
    lo, hi = np.array([c[0] - 8.0, c[1] - 6.0, 0.0]), np.array([c[0] + 8.0, c[1] + 6.0, c[2] + 4.0])
    box = ff.rasterize(spacing=(0.5, 0.5, 0.25), bounds=[lo, hi])
    # the displacement sampled at 1 mm: the FE field is trilinear in cells of >= 2 mm, and a
    # finer grid only adds grid points to locate in the mesh
    margin = 4.0  # more than the tissue moves, so every loaded voxel's reference point is on the grid
    n = np.ceil((hi - lo + 2 * margin) / 1.0).astype(int) + 1
    grid = Image(np.zeros(tuple(n), dtype=np.uint8), (1.0, 1.0, 1.0), tuple(lo - margin))
    return box, grid, "the phantom rasterised at 0.5 x 0.5 x 0.25 mm around MTH2"


def _measured(ctx):
    """The measured loaded scans of the study file (``[mri_experiment] loaded_labels`` /
    ``loaded_images``) as one ``{"labels", "t1"}`` dict per level, or None."""
    from ...imaging import read_image, read_labels

    cfg = ctx.config["mri_experiment"]
    if not cfg.get("loaded_labels"):
        return None
    images = cfg.get("loaded_images") or [None] * len(cfg["loaded_labels"])
    out = []
    for lab, img in zip(cfg["loaded_labels"], images):
        d = {"labels": read_labels(lab)[0]}
        if img is not None:
            d["t1"] = read_image(img)
        out.append(d)
    return out


def image_section(ctx, mesh, res, plate_heights) -> dict:
    """The overlays and the thickness table / plot of the MRI stage's section (module
    docstring); returns the thickness rows' outputs for the stage's dict."""
    from ...imaging import read_image, read_labels
    from ...phantom.images import loaded_images

    sub = ctx.inputs["subject"]
    if not sub.get("labels_file"):
        ctx.text("No label volume for this subject (a mesh file alone): no model-vs-image overlays and no image "
                 "thickness strain.", "note")
        return {}
    labels, table = read_labels(ctx.out / sub["labels_file"])
    refs = {"labels": labels}
    if sub.get("image_file"):
        refs["t1"] = read_image(ctx.out / sub["image_file"])
    n = mesh.n_points
    us = [np.asarray(s.u[:n]) for s in res.steps]
    levels = [s.name for s in res.steps]
    step = float(max(2.0, min(labels.spacing)))  # displacement grid: no finer than the images need
    measured = _measured(ctx)
    if measured is not None:
        loaded = measured
    else:
        ctx.log("warping the subject's images to each load level")
        try:
            loaded = loaded_images(refs, mesh, us, spacing=step)
        except ValueError as exc:  # e.g. a subject's tetrahedral mesh file, or a mesh outside the images
            ctx.text(f"No model-vs-image overlays and no image thickness strain: {exc}.", "note")
            return {}
    ctx.log("drawing the model over the loaded images")
    p = model_vs_image_figure(ctx.path("model_vs_image.png"), mesh, us, levels, loaded, table, plate_heights)
    if measured is not None:
        origin = "The loaded images are the measured scans of the study file ([mri_experiment] loaded_labels)."
    else:
        origin = ("On the phantom the loaded images are its reference images warped by this solution's displacements "
                  "(a twin experiment's scans), so agreement here checks the image chain, not the model. " if
                  sub.get("phantom") else "The loaded images are the subject's unloaded images warped by this "
                  "solution's displacements, so they check the image chain, not the model's fit. ")
        origin += "Measured loaded scans go in [mri_experiment] loaded_labels / loaded_images."
    ctx.figure(p, "Model vs loaded image at each load level: the loaded MRI slice (grey) with its labels (colours) "
                  "and the deformed mesh cut by the same plane (red: outer surface, yellow: tissue interfaces; "
                  "dashed: the plate), sagittal and coronal through MTH2. " + origin)
    ctx.log("thickness under MTH2 from the model and from the loaded labels")
    if measured is not None:
        thick, where = labels, "the measured loaded labels against the subject's unloaded ones"
        loaded_thick = [lv["labels"] for lv in measured]
    else:
        thick, grid, where = _thickness_labels(ctx, labels)
        where += ", warped as above"
        loaded_thick = [lv["labels"] for lv in loaded_images({"labels": thick}, mesh, us, spacing=step, grid=grid)]
    try:
        rows = thickness_rows(mesh, us, levels, thick, loaded_thick, table)
    except ValueError as exc:
        ctx.text(f"No thickness strain under MTH2: {exc}.", "note")
        return {}
    forces = [0.0] + [float(s.summary["contacts"]["plate"]["total_force_N"][2]) for s in res.steps]
    ctx.table("thickness", ["level", "model thickness mm", "model strain %", "images thickness mm",
                            "images strain %", "images - model mm"], rows,
              "Soft-tissue thickness under MTH2 (the MT2 bone's lowest face to the plantar surface, minimum over "
              "its columns) and the thickness strain 100 (t0 - t) / t0 (Eq. 2.1): from the model's deformed "
              f"surface at the bone's nodes, and from the loaded labels ({where}; to one voxel along z). The "
              "unloaded difference is the mesh's own geometry against the labels.")
    fig, axes = figures.new_figure(1, 2, size=(4.6, 3.6))
    for ax, (k, what) in zip(axes[0], ((1, "thickness (mm)"), (2, "thickness strain (%)"))):
        ax.plot(forces, [r[k] for r in rows], "o-", label="model (deformed mesh surface)")
        ax.plot(forces, [r[k + 2] for r in rows], "s--", label="loaded label images")
        ax.set_xlabel("plate force (N)")
        ax.set_ylabel(what)
        ax.set_title(f"under MTH2: {what.split(' (')[0]}", fontsize=9)
        ax.legend(fontsize=8)
    ctx.figure(figures.save(fig, ctx.path("thickness_strain.png")),
               "Thickness and thickness strain under MTH2 against the plate force: model vs loaded images.")
    return {"thickness_strain_pct": {"model": [r[2] for r in rows], "images": [r[4] for r in rows]}}
