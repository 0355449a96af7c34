"""The interventions stage: barefoot vs the foam mat and the interventions, Table 4.5
(:mod:`footfe.studies.cases`).

Off unless ``[interventions] enabled = true``. Barefoot on the rigid floor and each of
``[interventions] cases`` (flat_mat, metatarsal_pad, soft_plug under ``plug_under``,
total_contact, on the ``mat`` hyperfoam set; with ``moments`` each also with the joints
moment-controlled at the barefoot moments) are solved on the subject's mesh with the
``[gait_instant]`` GRF and increments, on the study file's executor. Writes
``interventions.json``, Table 4.5 (CSV), with ``moments`` the joint posture (CSV), and
the %-change figure. Units mm, N, MPa.
"""

from __future__ import annotations

import numpy as np

__all__ = ["interventions_stage"]


def interventions_stage(ctx) -> dict:
    """Solve barefoot and the chosen cases; Table 4.5 and the figure."""
    from ...analysis.executor import TaskFailed
    from ...model import FoamMat
    from ..cases import MOMENTS_SUFFIX, compare_cases
    from ..interventions import intervention_cases
    from .bone_config import searched_angles
    from .subject import load_mesh

    cfg = ctx.config["interventions"]
    gi = ctx.config["gait_instant"]
    mesh = load_mesh(ctx.out, ctx.inputs["subject"])
    names = list(cfg["cases"])
    angles, pose = searched_angles(ctx)
    ctx.text(f"Settings of this run: cases {', '.join(names)} (the study's Table 4.5: flat mat, metatarsal pad, "
             f"soft plug, total contact) on the subject's mesh ({mesh.n_cells} cells; the study's: 40k). {pose}",
             "note")
    every = intervention_cases(mesh, grf_N=tuple(gi["grf"]), joint_angles=angles, increments=gi["increments"],
                               mat=FoamMat(material=cfg["mat"]),
                               plug=cfg["plug_under"] if "soft_plug" in names else None)
    ex = ctx.executor_options()
    ctx.log(f"barefoot and {len(names)} cases: {', '.join(names)} (executor: {ex['kind']})")
    order = ["barefoot"] + names
    moment_names = [n + MOMENTS_SUFFIX for n in names] if cfg["moments"] else []
    try:
        comp = compare_cases({n: every[n] for n in order}, base="barefoot", executor=ex["kind"],
                             workers=ex["workers"], scheduler=ex["scheduler"],
                             moment_controlled=tuple(names) if cfg["moments"] else (), log=ctx.log)
    except TaskFailed as exc:  # name the case in the section, not the task number
        every_name = order + moment_names
        case = every_name[exc.index] if exc.index < len(every_name) else f"case {exc.index + 1}"
        raise ValueError(f"the {case} case did not solve: {exc.error}") from exc
    (ctx.folder / "interventions.json").write_text(comp.to_json())
    head, rows = comp.rows()
    ctx.table("interventions", head, rows,
              f"Table 4.5: each section-2 variable (per tissue peaks, the peak plantar pressure and the plantar skin's "
              f"von Mises stress under it) barefoot on the rigid floor and on the mat ({cfg['mat']}) with "
              f"{', '.join(names)}, at the gait instant's GRF: value, change against barefoot and location.")
    if cfg["moments"]:
        head, rows = comp.posture_rows()
        ctx.table("interventions_posture", head, rows,
                  "Joint angles (deg, positive dorsiflexes) and moments (N mm) per case: held at the barefoot angles, "
                  "or, in the cases with the joints at the barefoot moments, where the foot settled on the support "
                  "and its change against barefoot.")
    worst = max(comp.load_balance().values())
    ctx.text(f"Each case's support (the floor, the mat) carries the applied GRF to {100 * worst:.2g} %. "
             f"{len(comp.cases)} solves, {comp.wall_s:.0f} s, executor {comp.executor}.")
    ctx.figure(comp.plot(ctx.path("interventions.png")), "Change of each variable against barefoot, per case.")
    ctx.provenance = {"executor": comp.executor, "workers": comp.workers, "solves": len(comp.cases),
                      "wall_s": comp.wall_s, "mat": cfg["mat"]}
    return {"cases": comp.names, "joint_angles_deg": {j: float(np.degrees(a)) for j, a in angles.items()},
            "peak_pressure_change_pct": {n: comp.change(n, "peak plantar pressure") for n in comp.names[1:]}}
