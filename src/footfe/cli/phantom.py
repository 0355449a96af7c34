"""``footfe phantom``: write the anatomical phantom forefoot's images, labels, landmarks and mesh.

Outputs in ``--out`` (units mm): ``labels.nii.gz`` + ``labels.json`` (label table),
``mri_t1.nii.gz`` (synthetic T1), ``mri_recoloured.nii.gz``, ``landmarks.json``,
``mesh.vtu`` (layered hexahedral mesh, ``footfe.mesh.from_labels``), ``montage.png``
(slices with the mesh outline) and ``phantom.json`` (parameters, tissue volumes, mesh size).
"""

from __future__ import annotations

from pathlib import Path

import typer

from . import app
from .checks import timed


@app.command()
@timed("phantom")
def phantom(
    out: Path = typer.Option(..., "--out", help="Output directory (created if missing)."),
    spacing: tuple[float, float, float] = typer.Option(
        (0.2734, 0.2734, 2.0), "--spacing", help="Voxel size in mm along x, y, z (study: 0.2734 0.2734 2.0)."),
    element_size: float = typer.Option(1.8, "--element-size", help="Target hexahedron size in mm."),
    seed: int = typer.Option(0, "--seed", help="Seed of the MRI bias field and noise."),
    subvoxel: float = typer.Option(0.5, "--subvoxel", help="Sub-voxel size (mm) for partial-volume rasterising."),
    mesh: bool = typer.Option(True, "--mesh/--no-mesh", help="Build and write the hexahedral mesh."),
) -> None:
    """Rasterise the default phantom forefoot; write labels, MRI, recoloured MRI, landmarks, mesh, montage."""
    import dataclasses
    import json
    import math
    import time

    import numpy as np
    from rich.console import Console

    from ..anatomy import LabelTable
    from ..imaging import write_image, write_labels
    from ..phantom import Forefoot
    from ..phantom.images import phantom_images
    from ..phantom.montage import montage

    from .checks import fail, output_folder, positive, volume_warnings, warn

    console = Console()
    try:
        if not all(math.isfinite(s) and s > 0 for s in spacing):
            raise ValueError(f"--spacing must be three positive voxel sizes in mm, got {' '.join(f'{s:g}' for s in spacing)}")
        positive(subvoxel, "--subvoxel", "mm")
        positive(element_size, "--element-size", "mm")
        output_folder(out, "--out")
    except ValueError as exc:
        fail("phantom", exc)
    out.mkdir(parents=True, exist_ok=True)
    table = LabelTable.default()
    ff = Forefoot()
    t0 = time.perf_counter()
    imgs = phantom_images(ff, spacing=spacing, seed=seed, subvoxel=subvoxel, table=table)
    labels = imgs["labels"]
    write_labels(labels, table, out / "labels.nii.gz")
    write_image(imgs["t1"], out / "mri_t1.nii.gz")
    write_image(imgs["recoloured"], out / "mri_recoloured.nii.gz")
    lm = ff.landmarks()
    (out / "landmarks.json").write_text(json.dumps({k: [round(float(c), 4) for c in v] for k, v in lm.items()}, indent=2))
    console.print(f"images {labels.shape} at {labels.spacing} mm in {time.perf_counter() - t0:.1f} s")

    voxel = float(np.prod(labels.spacing)) / 1000.0
    volumes = {}
    for lab, (tissue, bone) in table.labels.items():
        volumes[bone or tissue] = round(float((labels.array == lab).sum()) * voxel, 3)
    summary = {"units": "mm, cm^3", "spacing": list(labels.spacing), "shape": list(labels.shape),
               "volume_cm3": volumes, "total_volume_cm3": round(float((labels.array > 0).sum()) * voxel, 3),
               "parameters": dataclasses.asdict(ff), "seed": seed, "subvoxel": subvoxel}

    foot_mesh = None
    if mesh:
        from ..mesh import from_labels, write_mesh

        t1 = time.perf_counter()
        foot_mesh = from_labels(labels, table, element_size=element_size, landmarks=lm)
        for w in volume_warnings(foot_mesh):
            warn(w)
        write_mesh(foot_mesh, out / "mesh.vtu")
        summary["mesh"] = {"element_size": element_size, "n_cells": int(foot_mesh.n_cells),
                           "n_points": int(foot_mesh.n_points)}
        console.print(f"mesh: {foot_mesh.n_cells} hexahedra, {foot_mesh.n_points} nodes "
                      f"in {time.perf_counter() - t1:.1f} s")
    montage(out / "montage.png", imgs["t1"], foot_mesh, lm, recoloured=imgs["recoloured"],
            title=f"footfe phantom forefoot ({summary['total_volume_cm3']:.0f} cm^3)")
    (out / "phantom.json").write_text(json.dumps(summary, indent=2))
    console.print(f"wrote {out}: labels, mri_t1, mri_recoloured, landmarks, "
                  f"{'mesh.vtu, ' if mesh else ''}montage.png, phantom.json")
