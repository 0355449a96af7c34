"""``footfe mesh``: label volume -> layered hexahedral mesh (or 2D sagittal section) file."""

from __future__ import annotations

from pathlib import Path

import typer

from . import app
from .checks import timed


@app.command("mesh")
@timed("mesh")
def mesh_command(
    labels: Path = typer.Argument(..., help="Label volume (NIfTI / NRRD / DICOM dir) with its JSON label table."),
    out: Path = typer.Argument(..., help="Mesh file to write: .inp (Abaqus), .vtu, .xdmf or .msh."),
    table: Path = typer.Option(None, help="Label table JSON (default: beside the labels)."),
    element_size: float = typer.Option(1.8, help="Target element side in mm."),
    n_cells: int = typer.Option(None, help="Choose the element size that gives about this many cells."),
    smooth: bool = typer.Option(True, "--smooth/--no-smooth", help="Fit tissue interfaces inside the foot."),
    section: bool = typer.Option(False, "--section", help="2D plane-strain sagittal section instead of 3D."),
    y: float = typer.Option(None, help="Section plane y in mm (default: through the 2nd metatarsal head)."),
    hybrid: bool = typer.Option(True, "--hybrid/--no-hybrid", help="Abaqus C3D8H/CPE4H instead of C3D8/CPE4."),
) -> None:
    """Mesh a label volume (units mm) and print the quality report (scaled Jacobian, tissue volumes)."""
    from rich.console import Console

    from ..imaging.io import read_labels
    from ..mesh import element_size_for, from_labels, sagittal_section, write_mesh
    from .checks import fail, output_file, positive, volume_warnings, warn

    suffixes = (".inp", ".vtu", ".xdmf", ".xmf", ".msh")
    try:  # every argument before the labels are read or meshed
        if out.suffix.lower() not in suffixes:
            raise ValueError(f"{out}: unsupported mesh file type {out.suffix!r}; use {', '.join(suffixes)}")
        output_file(out, "the mesh file")
        positive(element_size, "--element-size", "mm")
        positive(n_cells, "--n-cells", "", integer=True)
        if labels.is_dir() and not any(labels.iterdir()):
            raise ValueError(f"{labels}: empty folder, no label volume")
        if not labels.exists():
            raise ValueError(f"{labels}: no such label volume")
    except ValueError as exc:
        fail("mesh", exc)
    console = Console()
    try:
        img, tab = read_labels(labels, table)
        if section:
            m = sagittal_section(img, tab, y=y, element_size=element_size, n_cells=n_cells, smooth=smooth)
        else:
            if n_cells is not None:
                element_size = element_size_for(img, tab, n_cells, start=element_size)
            m = from_labels(img, tab, element_size=element_size, smooth=smooth)
        write_mesh(m, out, hybrid=hybrid)
    except (ValueError, FileNotFoundError) as exc:
        fail("mesh", exc)
    console.print(str(m.quality))
    for w in volume_warnings(m):
        warn(w)
    console.print(f"wrote {out}")
