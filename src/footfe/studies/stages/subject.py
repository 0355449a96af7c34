"""Stage "subject": labels + MRI (the phantom or files), the mesh, volumes, quality (mm, cm^3).

Writes ``labels.nii.gz``, ``image.nii.gz``, ``mesh.vtu`` (ParaView) and ``mesh.pkl`` (the
:class:`~footfe.mesh.FootMesh` with its sets, read by the FE stages), the figures
(slices with the label overlay and the mesh outline, the mesh's surface, the scaled
Jacobian histogram) and the tables (tissue volumes: labels vs mesh; mesh quality).
"""

from __future__ import annotations

import pickle
import time
from pathlib import Path

import numpy as np

from . import figures

__all__ = ["load_mesh", "subject_stage"]


def load_mesh(out_dir, inputs: dict):
    """The subject's :class:`~footfe.mesh.FootMesh` from the subject stage's outputs
    ``inputs`` (its ``mesh.pkl``, relative to the study's output folder ``out_dir``)."""
    with open(Path(out_dir) / inputs["mesh_pickle"], "rb") as fh:
        return pickle.load(fh)


def _read_inputs(ctx):
    sub = ctx.config["subject"]
    from ...anatomy import LabelTable

    if sub["source"] == "phantom":
        from ...phantom import Forefoot
        from ...phantom.images import phantom_images

        ff = Forefoot()
        sp = tuple(sub["spacing"])
        ctx.log(f"rasterising the phantom at {sp} mm and its synthetic T1 MRI")
        imgs = phantom_images(ff, spacing=sp, seed=sub["seed"], subvoxel=min(sp) / 2)
        return imgs["labels"], imgs["t1"], LabelTable.default(), ff.landmarks(), "built-in phantom forefoot"
    from ...imaging import read_image, read_labels

    labels = table = image = None
    if sub["labels"] is not None:
        labels, table = read_labels(sub["labels"])
        image = read_image(sub["image"]) if sub["image"] is not None else None
    return labels, image, table or LabelTable.default(), None, "subject files"


def subject_stage(ctx) -> dict:
    """The stage function (see the module docstring)."""
    from ...imaging import write_image, write_labels
    from ...mesh import MeshQuality, from_labels, read_mesh, tissue_volumes, write_mesh, scaled_jacobian

    sub, h = ctx.config["subject"], ctx.config["mesh"]["element_size"]
    t0 = time.perf_counter()
    labels, image, table, landmarks, source = _read_inputs(ctx)
    t_img = time.perf_counter() - t0
    if labels is not None:
        write_labels(labels, table, ctx.path("labels.nii.gz"))
        if image is not None:
            write_image(image, ctx.path("image.nii.gz"))
    t1 = time.perf_counter()
    if sub["mesh"] is not None:
        mesh = read_mesh(sub["mesh"], standard_sets=True)
        quality = MeshQuality.of(mesh)
    else:
        ctx.log(f"meshing the labels at {h:g} mm")
        mesh = from_labels(labels, table, element_size=h, landmarks=landmarks)
        quality = mesh.quality
    t_mesh = time.perf_counter() - t1
    write_mesh(mesh, ctx.path("mesh.vtu"))
    with open(ctx.path("mesh.pkl"), "wb") as fh:
        pickle.dump(mesh, fh, protocol=pickle.HIGHEST_PROTOCOL)
    ctx.text(f"Source: {source}. Labels {'x'.join(map(str, labels.shape)) if labels is not None else '-'} voxels "
             f"at {', '.join(f'{s:g}' for s in labels.spacing) if labels is not None else '-'} mm; mesh "
             f"{mesh.n_cells} hexahedra, {mesh.n_points} nodes (target element size {h:g} mm). "
             f"Images {t_img:.1f} s, mesh {t_mesh:.1f} s. Fields for ParaView: stages/subject/mesh.vtu.")

    if labels is not None and image is not None:
        lm = landmarks or {}
        c = np.asarray(lm.get("MTH2_centre", np.asarray(labels.origin) + np.asarray(labels.spacing)
                              * (np.asarray(labels.shape) - 1) / 2))
        zs = np.asarray(labels.origin)[2] + np.asarray(labels.spacing)[2] * (labels.shape[2] - 1) * np.array([0.25, 0.5])
        planes = [("axial", 2, float(zs[0])), ("axial", 2, float(zs[1])), ("sagittal (MTH2)", 1, float(c[1])),
                  ("coronal (MTH2)", 0, float(c[0]))]
        p = figures.label_overlay(ctx.path("slices.png"), image, labels, table, planes, mesh,
                                  title="MRI slices with the label overlay and the mesh outline")
        ctx.figure(p, "Synthetic T1 MRI (grey) with the segmentation labels (colours, legend) and the mesh cut "
                      "by the same planes (red: outer surface, yellow: tissue interfaces).")
    p = figures.mesh_view(ctx.path("mesh.png"), mesh.points, mesh.cells, mesh.tissue,
                          title=f"Mesh: {mesh.n_cells} hexahedra")
    ctx.figure(p, "The layered hexahedral mesh, outer faces coloured by tissue (matplotlib 3D view).")

    vols_mesh = tissue_volumes(mesh)
    label_vol = dict(getattr(quality, "label_volume", {}) or {})
    if not label_vol and labels is not None:
        voxel = float(np.prod(labels.spacing))
        for lab, (tissue, bone) in table.labels.items():
            n = float((labels.array == lab).sum())
            if n:
                label_vol[bone or tissue] = label_vol.get(bone or tissue, 0.0) + n * voxel
    names = [k for k in vols_mesh if k in label_vol] + [k for k in vols_mesh if k not in label_vol]
    rows = []
    for k in names:
        lv = label_vol.get(k)
        mv = vols_mesh[k]
        rows.append([k, None if lv is None else lv / 1000.0, mv / 1000.0,
                     None if not lv else 100.0 * (mv - lv) / lv])
    ctx.table("volumes", ["tissue / bone", "labels cm^3", "mesh cm^3", "mesh - labels %"], rows,
              "Tissue and bone volumes: segmentation labels vs mesh.")

    sj = scaled_jacobian(mesh.points, mesh.cells, mesh.cell_type)
    q = quality
    ctx.table("quality", ["quantity", "value"], [
        ["cells", int(q.n_cells)], ["nodes", int(q.n_points)], ["min scaled Jacobian", float(q.min_scaled_jacobian)],
        ["mean scaled Jacobian", float(q.mean_scaled_jacobian)],
        [f"cells below {q.threshold:g}", int(q.n_below)], ["cells folded at a Gauss point", int(q.n_folded)],
        ["target element size mm", float(h)]], "Mesh quality (scaled Jacobian: 1 for a perfect cube).")
    fig, ax = figures.new_figure()
    ax.hist(sj, bins=40, color="#4c72b0", label=f"{len(sj)} cells")
    ax.axvline(q.threshold, color="r", ls="--", label=f"validity threshold {q.threshold:g}")
    ax.set_xlabel("scaled Jacobian (corner minimum per cell)")
    ax.set_ylabel("cells")
    ax.legend()
    ctx.figure(figures.save(fig, ctx.path("quality.png")), "Distribution of the cells' scaled Jacobian.")
    ctx.provenance = {"mesh_s": t_mesh, "images_s": t_img}
    have_labels, have_image = labels is not None, labels is not None and image is not None
    return {"mesh_pickle": ctx.rel(ctx.path("mesh.pkl")), "n_cells": int(mesh.n_cells),
            "labels_file": ctx.rel(ctx.path("labels.nii.gz")) if have_labels else None,
            "image_file": ctx.rel(ctx.path("image.nii.gz")) if have_image else None,
            "phantom": sub["source"] == "phantom",
            "landmarks": {k: [float(v) for v in np.ravel(x)] for k, x in (landmarks or {}).items()}}
