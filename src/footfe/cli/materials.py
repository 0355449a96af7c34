"""``footfe materials``: property and Drucker-stability table of the study's material presets.

Units: moduli in MPa, strains dimensionless (nominal strain of the loaded direction).
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from . import app
from .checks import timed


@app.command()
@timed("materials")
def materials(
    names: Optional[list[str]] = typer.Argument(None, help="Preset names (default: all presets)."),
    curves: Optional[Path] = typer.Option(None, "--curves", help="Write the compression curves (0-60 %) to this PNG."),
    log: bool = typer.Option(False, "--log", help="Log stress axis for --curves."),
    stress: str = typer.Option("kirchhoff", "--stress", help="Drucker check stress measure: kirchhoff | cauchy."),
    json_out: bool = typer.Option(False, "--json", help="Print the table as JSON instead of a rich table."),
) -> None:
    """Print mu0, K0, nu0, E0 and the Abaqus-style Drucker stability of material presets (MPa)."""
    import json
    import math

    from rich.console import Console
    from rich.table import Table

    from footfe.materials import PRESETS, drucker_check, get, plot_compression_curves, property_table

    from .checks import output_file

    try:
        if stress not in ("kirchhoff", "cauchy"):
            raise ValueError(f"--stress must be kirchhoff or cauchy, got {stress!r}")
        output_file(curves, "--curves")
        selected = list(names) if names else list(PRESETS)
        mats = [get(n) for n in selected]
        rows = property_table(mats, stability=False)
        for row, m in zip(rows, mats):
            if m.is_rigid:
                row.update(stable=True, stability="rigid")
            else:
                rep = drucker_check(m, stress=stress)
                row.update(stable=rep.stable, stability=rep.summary)
        if curves is not None:
            soft = [m for m in mats if not m.is_rigid]
            plot_compression_curves(soft, curves, log=log, title="uniaxial compression of the presets")
    except ValueError as err:
        typer.echo(f"footfe materials: {err}", err=True)
        raise typer.Exit(2) from None

    if json_out:
        clean = [{k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in r.items()} for r in rows]
        typer.echo(json.dumps(clean, indent=1, default=float))
    else:
        table = Table(
            title=f"footfe material presets (MPa; Drucker check with {stress} stress, nominal strain -0.9..10)",
            caption="first unstable nominal strain per mode: T tension, C compression",
        )
        for col in ("name", "model", "mu0", "K0", "nu0", "E0"):
            table.add_column(col, no_wrap=True)
        table.add_column("Drucker stability", overflow="fold")

        def fmt(v):
            return "-" if math.isnan(v) else ("inf" if math.isinf(v) else f"{v:.4g}")

        for r in rows:
            style = None if r["stable"] else "yellow"
            table.add_row(r["name"], r["model"], fmt(r["mu0"]), fmt(r["K0"]), fmt(r["nu0"]), fmt(r["E0"]),
                          r["stability"], style=style)
        console = Console()
        if not console.is_terminal:  # pipes / logs: do not fold the table to 80 columns
            console = Console(width=160)
        console.print(table)
    if curves is not None:
        typer.echo(f"compression curves written to {curves}")
