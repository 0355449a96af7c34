"""``footfe verify``: the FE core against closed-form material responses (mm, N, MPa).

Prints the material property table (:func:`footfe.materials.property_table`) first, then
one row per verification case: single Hex8 and 10x10x10 Hex8 blocks with slip faces in
uniaxial compression / tension, planar and equibiaxial tension, for one preset of each
material family (Ogden ``skin``, a neo-Hooke solid, hyperfoam ``poron``), plus patch
tests on a distorted mesh. The reference values come from :mod:`footfe.materials`
(closed forms written independently of the FE core). Exit code 1 if any case exceeds
its tolerance, 2 on bad options.
"""

from __future__ import annotations

import typer

from . import app
from .checks import timed

#: relative tolerance of the homogeneous cases and of the patch tests
TOL_HOMOGENEOUS = 1e-6
TOL_PATCH = 1e-10


@app.command()
@timed("verify")
def verify(
    quick: bool = typer.Option(False, "--quick", help="Single-element cases and patch tests only (no 10^3 blocks)."),
    json_out: bool = typer.Option(False, "--json", help="Print the results as JSON instead of rich tables."),
    linear_solver: str = typer.Option("auto", "--linear-solver", help="auto | pardiso | scipy"),
) -> None:
    """Run the FE verification cases and compare with the closed forms (exit 1 on failure)."""
    import json
    import math
    import time

    import numpy as np
    from rich.console import Console
    from rich.table import Table

    from footfe import materials as mats
    from footfe.solve.linear import LinearSolver
    from footfe.solve.verification import homogeneous_case, patch_test

    if linear_solver not in ("auto", "pardiso", "scipy"):
        typer.echo(f"footfe verify: --linear-solver must be auto, pardiso or scipy, got {linear_solver!r}", err=True)
        raise typer.Exit(2)
    try:
        ls_name = LinearSolver(linear_solver).name
    except ValueError as err:
        typer.echo(f"footfe verify: {err}", err=True)
        raise typer.Exit(2) from None

    console = Console()
    if not console.is_terminal:
        console = Console(width=118)
    t0 = time.perf_counter()
    families = {
        "Ogden skin": mats.get("skin"),
        "neo-Hooke": mats.NeoHooke(mu=0.1, D=6.993, name="neo-Hooke"),
        "foam poron": mats.get("poron"),
    }
    rows = mats.property_table(list(families.values()) + [mats.get(n) for n in ("fat", "muscle", "toe")],
                               stability=False)
    if not json_out:
        pt = Table(title="materials (MPa): footfe.materials.property_table()")
        for col in ("name", "model", "mu0", "K0", "nu0", "E0"):
            pt.add_column(col)
        for r in rows:
            pt.add_row(str(r["name"]), str(r["model"]), *(f"{r[k]:.4g}" for k in ("mu0", "K0", "nu0", "E0")))
        console.print(pt)

    cases = [("uniaxial", 0.5), ("uniaxial", 1.5), ("planar", 1.5), ("biaxial", 1.3)]
    sizes = (1,) if quick else (1, 10)
    records = []
    for fam, m in families.items():
        for n in sizes:
            for mode, lam in cases:
                rec = homogeneous_case(m, mode, lam, n=n, linear_solver=linear_solver)
                rec.update(family=fam, case=f"{mode[:3]} {lam - 1:+.0%}", mesh=f"{n}^3",
                           tol=TOL_HOMOGENEOUS)
                records.append(rec)
    F = np.array([[1.2, 0.1, 0.05], [0.02, 0.9, 0.1], [0.0, -0.1, 0.95]])
    for fam, m in families.items():
        rec = patch_test(m, F, n=3, distortion=0.3, linear_solver=linear_solver)
        rec.update(family=fam, case="patch", mesh="3^3 dist", tol=TOL_PATCH, iterations=0,
                   P1=math.nan, P1_exact=math.nan, free=math.nan, free_exact=math.nan)
        records.append(rec)
    for r in records:
        r["ok"] = bool(r["rel_error"] <= r["tol"])
    n_bad = sum(not r["ok"] for r in records)
    elapsed = time.perf_counter() - t0

    if json_out:
        keep = ("family", "case", "mesh", "P1", "P1_exact", "free", "free_exact", "rel_error", "tol", "ok", "iterations")
        clean = [{k: (None if isinstance(r[k], float) and math.isnan(r[k]) else r[k]) for k in keep} for r in records]
        typer.echo(json.dumps({"linear_solver": ls_name, "failed": n_bad, "seconds": elapsed, "cases": clean},
                              indent=1, default=float))
    else:
        t = Table(title=f"footfe FE vs closed form (linear solver: {ls_name})",
                  caption=f"P1: nominal stress of the loaded direction (MPa); free: free stretch; tolerance "
                          f"{TOL_HOMOGENEOUS:.0e} (patch rows: interior displacement and Cauchy stress, "
                          f"{TOL_PATCH:.0e}); uni/pla/bia = uniaxial/planar/equibiaxial")
        for col in ("material", "case", "mesh", "P1 footfe", "P1 exact", "free footfe", "free exact", "rel.err", ""):
            t.add_column(col, no_wrap=True)
        fmt = lambda v: "" if isinstance(v, float) and math.isnan(v) else f"{v:.7g}"  # noqa: E731
        for r in records:
            t.add_row(r["family"], r["case"], r["mesh"], fmt(r["P1"]), fmt(r["P1_exact"]), fmt(r["free"]),
                      fmt(r["free_exact"]), f"{r['rel_error']:.1e}",
                      "[green]ok[/green]" if r["ok"] else "[red]FAIL[/red]")
        console.print(t)
        console.print(f"{len(records) - n_bad}/{len(records)} cases within tolerance, {elapsed:.1f} s, "
                      f"linear solver {ls_name}")
    if n_bad:
        raise typer.Exit(1)
