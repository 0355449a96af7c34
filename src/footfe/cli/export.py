"""``footfe export-inp``: the MRI scenario model as an Abaqus / CalculiX input deck."""

from __future__ import annotations

from pathlib import Path

import typer

from . import app
from .checks import fail, mesh_file, numbers, output_file, positive, scenario_mesh, timed


@app.command("export-inp")
@timed("export-inp")
def export_inp_cmd(
    out: Path = typer.Argument(..., help="Deck to write (.inp)."),
    dialect: str = typer.Option("abaqus", help="abaqus (C3D8H, runs in Abaqus/Standard) or calculix (C3D8, runs in ccx)."),
    loads: str = typer.Option("75,150,225,300", help="Plate forces in N, comma separated (one *STEP each)."),
    mesh: Path = typer.Option(None, help="Mesh file (Abaqus .inp / meshio); default: the phantom."),
    n_cells: int = typer.Option(26000, help="Approximate phantom element count."),
    element_size: float = typer.Option(None, help="Phantom element size in mm (overrides --n-cells)."),
    increments: int = typer.Option(8, help="1 / size of the first increment of the first level."),
    contact_type: str = typer.Option("node to surface", help="'node to surface' (as footfe) or 'surface to surface'."),
    soft_element: str = typer.Option(None, help="Soft-tissue element (default C3D8H for abaqus, C3D8 for calculix)."),
) -> None:
    """Export scenario A (foot between the fixed dorsal cast and the force-controlled plate;
    units mm, N, MPa, s) as an input deck: tissues, rigid bones, plate, cast, contact
    pairs, one step per load level."""
    from ..export.inp import DIALECTS

    cmd = "export-inp"
    try:
        if dialect not in DIALECTS:
            raise ValueError(f"--dialect must be one of {', '.join(DIALECTS)}, got {dialect!r}")
        if contact_type not in ("node to surface", "surface to surface"):
            raise ValueError(f"--contact-type must be 'node to surface' or 'surface to surface', got {contact_type!r}")
        if soft_element is not None and soft_element.upper() not in ("C3D8H", "C3D8", "C3D8I", "C3D8R"):
            raise ValueError(f"--soft-element must be C3D8H, C3D8, C3D8I or C3D8R, got {soft_element!r}")
        if dialect == "calculix" and soft_element is not None and soft_element.upper() == "C3D8H":
            raise ValueError("--soft-element C3D8H: CalculiX has no hybrid elements; use C3D8I or C3D8")
        if out.suffix.lower() != ".inp":
            raise ValueError(f"the deck must be a .inp file, got {out}")
        output_file(out, "the deck")
        forces = numbers(loads, "--loads", "plate forces in N separated by commas, e.g. 75,150,225,300")
        if any(not f > 0 for f in forces):
            raise ValueError(f"--loads must be positive forces in N, got {loads!r}")
        mesh_file(mesh)
        positive(n_cells, "--n-cells", "", integer=True)
        positive(element_size, "--element-size", "mm")
        positive(increments, "--increments", "", integer=True)
    except ValueError as exc:
        fail(cmd, exc)

    from ..export.inp import export_model
    from ..studies import mri_experiment_model

    m = scenario_mesh(cmd, mesh, n_cells, element_size)
    try:
        model = mri_experiment_model(m, loads_N=forces, increments=increments)
        deck = export_model(model, dialect, contact_type=contact_type,
                            soft_element=soft_element.upper() if soft_element else None)
    except (ValueError, FileNotFoundError) as exc:
        fail(cmd, exc)
    # written whole or not at all: a half-written deck would look complete
    tmp = out.with_name(out.name + ".part")
    deck.write(tmp)
    tmp.replace(out)
    typer.echo(f"wrote {out} ({dialect}; {model.mesh.n_cells} tissue elements, {len(deck.steps)} steps)")
    for note in deck.notes:
        typer.echo(f"note: {note}")
