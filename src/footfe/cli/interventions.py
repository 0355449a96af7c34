"""``footfe interventions``: barefoot vs the foam mat and the interventions (Table 4.5) on the phantom.

Solves the gait instant barefoot on the rigid floor and on the 12.7 mm mat with each of
``--cases`` (flat_mat, metatarsal_pad, soft_plug, total_contact;
at the joint angles of ``--angles bone_config.json``, a ``footfe bone-config`` result;
:func:`footfe.studies.cases.compare_cases`; ``--moments``: each also with the joints
moment-controlled at the barefoot moments), on ``--executor serial | processes | dask``.
Prints Table 4.5; with ``--out DIR`` also writes ``table_4_5.md``, ``interventions.png``
and, last, ``interventions.json``, only once every case has converged. Every option is
checked before the phantom is meshed (one line, exit 2). Units mm, N, MPa.
"""

from __future__ import annotations

import time
from pathlib import Path

import typer

from . import app
from .checks import (fail, json_with_cells, numbers, phantom_at_angles, positive, progress, solve_errors,
                     study_options, timed, write_files)
from .options import (angles_option_file, element_size_option, executor_kind_option, scheduler_option,
                      spacing_option, workers_option)


@app.command("interventions")
@timed("interventions")
def interventions_cmd(
    cases: str = typer.Option("flat_mat", help="Cases compared with barefoot, comma separated: flat_mat, "
                              "metatarsal_pad, soft_plug, total_contact."),
    element_size: float = element_size_option(),
    spacing: float = spacing_option(),
    grf: str = typer.Option("11,13,485", help="GRF on the midfoot (N): medio-lateral, antero-posterior, vertical."),
    mat: str = typer.Option("poron", help="The mat's hyperfoam set: poron (printed) or poron_beta3_0.030."),
    plug_under: str = typer.Option("MTH2", help="The metatarsal head over the soft plug (MTH1..MTH5)."),
    moments: bool = typer.Option(False, "--moments/--no-moments", help="Also solve each case with the joints "
                                 "moment-controlled at the barefoot moments (the foot adapts its posture)."),
    angles: Path = angles_option_file(),
    executor: str = executor_kind_option(),
    workers: int = workers_option(),
    scheduler: str = scheduler_option(),
    out: Path = typer.Option(None, "--out", "-o", help="Output folder: table_4_5.md, interventions.png, JSON."),
) -> None:
    """Barefoot vs the foam mat and the interventions: Table 4.5 with % changes."""
    from ..model.interventions import MTH_NAMES
    from ..studies.interventions import MAT_SETS, parse_case_names

    cmd = "interventions"
    try:
        try:
            names = parse_case_names(cases)
        except ValueError as exc:
            raise ValueError(f"--cases: {exc}") from None
        positive(element_size, "--element-size", "mm")
        positive(spacing, "--spacing", "mm")
        force = numbers(grf, "--grf", "three forces in N separated by commas, e.g. 11,13,485", count=3)
        if not force[2] > 0:
            raise ValueError(f"--grf: the vertical force (third value) must be > 0 N, got {grf!r}")
        if mat not in MAT_SETS:
            raise ValueError(f"--mat must be one of {', '.join(MAT_SETS)}, got {mat!r}")
        if plug_under not in MTH_NAMES:
            raise ValueError(f"--plug-under must be one of {', '.join(MTH_NAMES)}, got {plug_under!r}")
        joint_angles = study_options(executor, workers, scheduler, angles, out)
    except ValueError as exc:
        fail(cmd, exc)

    from ..model import FoamMat
    from ..studies.cases import compare_cases
    from ..studies.interventions import intervention_cases

    t0 = time.perf_counter()
    mesh = phantom_at_angles(cmd, element_size, spacing, joint_angles)
    every = intervention_cases(mesh, grf_N=tuple(force), joint_angles=joint_angles, mat=FoamMat(material=mat),
                               plug=plug_under if "soft_plug" in names else None)

    say = progress(cmd)
    say(f"{mesh.n_cells} cells")
    try:
        comp = compare_cases({n: every[n] for n in ["barefoot"] + names}, executor=executor, workers=workers,
                             scheduler=scheduler, moment_controlled=tuple(names) if moments else (), log=say, progress=True)
    except solve_errors() as exc:
        fail(cmd, f"a solve failed: {exc}", code=1)
    typer.echo(comp.table())
    typer.echo("")
    typer.echo(comp.posture_table())
    for name, rel in comp.load_balance().items():
        say(f"{name}: the support carries the GRF to {100 * rel:.2g} %")
    if out is not None:
        write_files(out, {"table_4_5.md": lambda p: p.write_text(comp.table() + "\n\n" + comp.posture_table() + "\n"),
                          "interventions.png": comp.plot, "interventions.json": json_with_cells(comp, mesh)})
    say(f"{len(comp.cases)} solves in {comp.wall_s:.1f} s; total {time.perf_counter() - t0:.1f} s"
        + (f"; files in {out}" if out is not None else ""))
