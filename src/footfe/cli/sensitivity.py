"""``footfe sensitivity``: the study's material sensitivity (Table 4.3) on the phantom.

Solves the gait instant (or the MRI experiment) with the study's tissue parameters and
with ``mu`` and ``alpha`` of skin, fat, muscle and all three raised by ``--increase`` %
(:func:`footfe.studies.sensitivity.sensitivity`; the gait instant at the joint angles of
``--angles bone_config.json``, a ``footfe bone-config`` result); the cases run on ``--executor serial |
processes | dask`` (``--workers N``, ``--scheduler ADDR`` for a running dask cluster).
Prints Table 4.3 and the elasticity table; with ``--out DIR`` also writes
``sensitivity.json``, ``table_4_3.md`` and ``sensitivity.png``, only once every case has
converged. Every option is checked before the phantom is meshed (one line, exit 2).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import typer

from . import app
from .checks import (fail, json_with_cells, numbers, phantom_at_angles, positive, progress, solve_errors,
                     study_options, write_files)
from .options import (angles_option_file, element_size_option, executor_kind_option, scheduler_option,
                      spacing_option, workers_option)

SCENARIOS = ("gait-instant", "mri-experiment")


@app.command("sensitivity")
def sensitivity_cmd(
    scenario: str = typer.Option("gait-instant", help="gait-instant or mri-experiment."),
    increase: float = typer.Option(10.0, help="Increase of mu and alpha in each case, %."),
    element_size: float = element_size_option(),
    spacing: float = spacing_option(),
    loads: str = typer.Option("75,150,225,300", help="MRI experiment plate forces (N), comma separated."),
    angles: Path = angles_option_file(),
    executor: str = executor_kind_option(),
    workers: int = workers_option(),
    scheduler: str = scheduler_option(),
    out: Path = typer.Option(None, "--out", "-o", help="Output folder: sensitivity.json, table_4_3.md, PNG."),
) -> None:
    """Material sensitivity: +10 % of mu and alpha per tissue, Table 4.3 and elasticities."""
    cmd = "sensitivity"
    try:
        if scenario not in SCENARIOS:
            raise ValueError(f"--scenario must be one of {', '.join(SCENARIOS)}, got {scenario!r}")
        if not (math.isfinite(increase) and 0 < increase <= 100):
            raise ValueError(f"--increase must be more than 0 and at most 100 %, got {increase:g}")
        positive(element_size, "--element-size", "mm")
        positive(spacing, "--spacing", "mm")
        forces = numbers(loads, "--loads", "plate forces in N separated by commas, e.g. 75,150,225,300")
        if any(not f > 0 for f in forces):
            raise ValueError(f"--loads: plate forces must be positive, got {loads!r}")
        joint_angles = study_options(executor, workers, scheduler, angles, out)
        if joint_angles is not None and scenario != "gait-instant":
            raise ValueError("--angles is for --scenario gait-instant (the MRI experiment holds the bones in the cast)")
    except ValueError as exc:
        fail(cmd, exc)

    from ..studies import gait_instant_model, mri_experiment_model
    from ..studies.cases import CaseIncrements
    from ..studies.sensitivity import sensitivity

    t0 = time.perf_counter()
    mesh = phantom_at_angles(cmd, element_size, spacing, joint_angles)
    model = (gait_instant_model(mesh, joint_angles=joint_angles) if scenario == "gait-instant"
             else mri_experiment_model(mesh, loads_N=forces))
    say = progress(cmd)
    say(f"{mesh.n_cells} cells; solving the base case and 4 cases ({executor})")
    try:
        study = sensitivity(model, factor=1.0 + increase / 100.0, executor=executor, workers=workers,
                            scheduler=scheduler, scenario=scenario.replace("-", " "), plugins=[CaseIncrements("base case", say)],
                            log=say)
    except solve_errors() as exc:
        fail(cmd, f"a solve failed: {exc}", code=1)
    typer.echo(study.table())
    typer.echo("")
    typer.echo(study.elasticity_table())
    for r in study.check():
        typer.echo(f"check {r['output']}, {r['case']}: exact {r['exact']:+.4f}, finite difference "
                   f"{r['finite_difference']:+.4f} (difference {r['difference']:+.4f})")
    if out is not None:
        write_files(out, {"table_4_3.md": lambda p: p.write_text(study.table() + "\n\n" + study.elasticity_table()
                                                                 + "\n"),
                          "sensitivity.png": study.plot, "sensitivity.json": json_with_cells(study, mesh)})
    typer.echo(f"footfe {cmd}: {study.solves} solves in {study.wall_s:.1f} s; total "
               f"{time.perf_counter() - t0:.1f} s" + (f"; files in {out}" if out is not None else ""))
