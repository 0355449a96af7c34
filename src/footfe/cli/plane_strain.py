"""``footfe plane-strain``: the study's 2D plane-strain model of the 2nd ray (Table 4.4).

Solves the phantom's sagittal section through MTH2 at each ``--densities`` element count
(default the study's 1,160 / 3,633 / 15,066 and a finer 30,132), the bones pressed
``--travel`` mm onto the rigid floor, and prints the Table 4.4-style table with the
Richardson estimates. ``--ripples`` also compares layered, uniform and graded materials
on ``--ripple-densities``. With ``--out DIR``: ``plane_strain.json``,
``plane_strain.csv``, ``convergence.png`` (and ``ripples.json`` / ``ripples.png``),
written only when every solve has converged.
"""

from __future__ import annotations

from pathlib import Path

import typer

from . import app
from .checks import timed


def _fail(msg: str) -> None:
    typer.echo(f"footfe plane-strain: {msg}", err=True)
    raise typer.Exit(2)


def _counts(text: str, what: str) -> list[int]:
    try:
        counts = [int(c) for c in text.split(",") if c.strip()]
    except ValueError:
        _fail(f"{what} must be whole element counts separated by commas, got {text!r}")
    if not counts or any(not 50 <= c <= 200_000 for c in counts):
        _fail(f"{what} must be between 50 and 200000 elements each, got {text!r}")
    if len(set(counts)) != len(counts):
        _fail(f"{what} lists an element count twice: {text!r}")
    return counts


@app.command("plane-strain")
@timed("plane-strain")
def plane_strain_cmd(
    densities: str = typer.Option("1160,3633,15066,30132", help="Element counts, comma separated."),
    travel: float = typer.Option(3.95, help="Bone travel towards the floor, mm (3.95 ~ the study's 9 N/mm)."),
    increments: int = typer.Option(4, help="Size of the first increment is 1/increments (they adapt)."),
    friction: float = typer.Option(0.0, help="Floor Coulomb friction coefficient (0: frictionless)."),
    ripples: bool = typer.Option(False, "--ripples/--no-ripples", help="Also compare layered, uniform and graded materials."),
    ripple_densities: str = typer.Option("1160,3633,15066", help="Element counts of the ripple comparison."),
    layers: int = typer.Option(3, help="Element layers of the graded skin-fat transition."),
    outline_sigma: float = typer.Option(0.5, help="Smoothing of the label boundaries every density is meshed to, mm "
                                                  "(0: the raw voxel terraces)."),
    out: Path = typer.Option(None, "--out", help="Output folder for JSON, CSV and PNG."),
) -> None:
    """2D plane-strain section of ray 2 pressed onto a rigid floor: Table 4.4, convergence, ripples."""
    import math

    counts = _counts(densities, "--densities")
    rcounts = _counts(ripple_densities, "--ripple-densities") if ripples else []
    if not (math.isfinite(travel) and 0 < travel <= 10):
        _fail(f"--travel must be more than 0 and at most 10 mm, got {travel}")
    if not 1 <= increments <= 200:
        _fail(f"--increments must be between 1 and 200, got {increments}")
    if not (math.isfinite(friction) and friction >= 0):
        _fail(f"--friction must be 0 or more, got {friction}")
    if not 1 <= layers <= 10:
        _fail(f"--layers must be between 1 and 10, got {layers}")
    if not (math.isfinite(outline_sigma) and 0 <= outline_sigma <= 5):
        _fail(f"--outline-sigma must be between 0 and 5 mm, got {outline_sigma}")
    if out is not None and out.exists() and not out.is_dir():
        _fail(f"--out {out} exists and is not a folder")

    import json
    import tempfile
    import time

    from rich.console import Console

    from ..solve import SolveFailed
    from ..studies.plane_strain import density_study, section_labels
    from ..studies.plane_strain_ripples import ripple_study

    con = Console()
    t0 = time.perf_counter()
    labels, landmarks = section_labels()
    show = lambda r: con.print(f"{r.variant} {r.n_cells:,} cells: {r.force_N:.3f} N/mm, peak plantar pressure "  # noqa: E731
                               f"{1e3 * r.peak_pressure_MPa:.0f} kPa at x = {r.peak_pressure_x_mm:.1f} mm, "
                               f"{r.iterations} Newton iterations, {r.wall_s:.1f} s")
    opts = {"friction": friction}
    try:
        study = density_study(counts, travel=travel, increments=increments, labels=labels, landmarks=landmarks,
                              model_options=opts, progress=show, outline_sigma=outline_sigma)
        rip = ripple_study(rcounts, travel=travel, increments=increments, layers=layers, labels=labels,
                           landmarks=landmarks, progress=show, model_options=opts,
                           outline_sigma=outline_sigma) if ripples else None
    except (ValueError, SolveFailed) as exc:
        typer.echo(f"footfe plane-strain: the solve failed: {exc}", err=True)
        raise typer.Exit(1) from None
    con.print(study.table())
    if rip is not None:
        con.print(rip.table())
    wall = time.perf_counter() - t0
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        # write into a scratch folder first, then move: a failure leaves no partial set
        with tempfile.TemporaryDirectory(dir=out) as tmp:
            tmp = Path(tmp)
            doc = study.to_dict()
            doc["wall_s"] = wall
            (tmp / "plane_strain.json").write_text(json.dumps(doc, indent=1))
            (tmp / "plane_strain.csv").write_text(study.to_csv())
            study.plot(tmp / "convergence.png")
            if rip is not None:
                (tmp / "ripples.json").write_text(rip.to_json())
                rip.plot(tmp / "ripples.png")
            for f in sorted(tmp.iterdir()):
                f.replace(out / f.name)
    if out is not None:
        con.print(f"files in {out}")
