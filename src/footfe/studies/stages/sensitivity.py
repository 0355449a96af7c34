"""The sensitivity stage: Table 4.3 (:mod:`footfe.studies.sensitivity`).

The base case and the cases with ``mu`` and ``alpha`` of skin, fat, muscle and all three
raised by ``[sensitivity] increase`` % (default 10) are solved on the subject's mesh with
the loading of ``[sensitivity] scenario`` (the ``[gait_instant]`` GRF by default, or the
``[mri_experiment]`` plate loads), the cases on the study file's executor (``[study]
executor``, ``workers``, ``scheduler``). Writes ``sensitivity.json``, Table 4.3 and the
elasticities as CSV, and the %-change figure. Units mm, N, MPa (each row names its unit).
"""

from __future__ import annotations

import math

__all__ = ["sensitivity_inputs", "sensitivity_stage"]

#: The keys of each scenario's table that the stage's model reads.
_SCENARIO_KEYS = {"gait_instant": ("grf", "increments"), "mri_experiment": ("loads", "increments")}


def sensitivity_inputs(config: dict) -> dict:
    """The study-file values the stage reads (its cache key): ``[sensitivity] increase`` and
    ``scenario``, and of the chosen scenario's table only the loading. Editing the other
    scenario, or ``enabled`` / files of the scenario tables, does not recompute the cases."""
    cfg = config.get("sensitivity", {})
    scenario = cfg.get("scenario", "gait_instant")
    table = config.get(scenario, {})
    return {"sensitivity": {k: cfg.get(k) for k in ("increase", "scenario")},
            scenario: {k: table.get(k) for k in _SCENARIO_KEYS.get(scenario, ())}}


def sensitivity_stage(ctx) -> dict:
    """Solve the sensitivity cases; Table 4.3, the elasticity table, the figure."""
    from ..progress import ProgressPlugin
    from ..scenarios import gait_instant_model, mri_experiment_model
    from ..sensitivity import sensitivity
    from .bone_config import searched_angles
    from .subject import load_mesh

    cfg = ctx.config["sensitivity"]
    mesh = load_mesh(ctx.out, ctx.inputs["subject"])
    sc = ctx.config[cfg["scenario"]]
    angles = {}
    if cfg["scenario"] == "gait_instant":
        angles, pose = searched_angles(ctx)
        model = gait_instant_model(mesh, grf_N=tuple(sc["grf"]), joint_angles=angles, increments=sc["increments"])
    else:
        pose = ("The MRI experiment's bones are posed by its scenario (the bone configuration search is for the "
                "gait instant).")
        model = mri_experiment_model(mesh, loads_N=sc["loads"], increments=sc["increments"])
    ctx.text(f"Settings of this run: +{cfg['increase']:g} % of mu and alpha of skin, fat, muscle and all three (the "
             f"study's four cases) on the subject's mesh ({mesh.n_cells} cells; the study's: 40k). {pose}", "note")
    scenario = cfg["scenario"].replace("_", " ")
    ex = ctx.executor_options()
    ctx.log(f"base case and 4 cases (executor: {ex['kind']})")
    study = sensitivity(model, factor=1.0 + cfg["increase"] / 100.0, executor=ex["kind"], workers=ex["workers"],
                        scheduler=ex["scheduler"], plugins=[ProgressPlugin(ctx.progress)], scenario=scenario)
    (ctx.folder / "sensitivity.json").write_text(study.to_json())
    names = [c["case"] for c in study.cases]
    rows = []
    for var in study.variables():
        v0, w0 = study.entry(names[0], var)
        row = [var, study.unit(var), v0, w0]
        for n in names[1:]:
            v, w = study.entry(n, var)
            row += [v, study.change(n, var), w]
        rows.append(row)
    head = ["variable", "unit", f"{names[0]}", "location"]
    for n in names[1:]:
        head += [n, f"{n}: change %", f"{n}: location"]
    ctx.table("sensitivity", head, rows,
              f"Table 4.3, {scenario}: each section-2 variable (per tissue peaks, the peak plantar pressure, the "
              f"travel of the load's reference point and the largest displacement) with mu and alpha of one tissue, "
              f"and of all three, times {study.factor:g}: value, change against the base case and location.")
    el = study.exact + study.fd_elasticities()
    ctx.table("elasticities", ["output", "parameter or case", "d ln(output) / d ln(p)", "method"],
              [[r["output"], r["parameter"], r["value"], r["method"]] for r in el],
              "Elasticities: 'exact' from the forward sensitivities du/dp of the base case (outputs that are "
              "functions of the displacements only, one parameter at a time); 'finite difference' from the cases "
              "(ln of the ratio over ln of the factor; a tissue's case raises mu and alpha together).")
    check = study.check()
    if check:
        worst = max(abs(r["difference"]) for r in check)
        ctx.text(f"The exact elasticities, summed over the raised parameters, and the finite differences of the "
                 f"same cases differ by at most {worst:.3f} (first order in ln {study.factor:g} = "
                 f"{math.log(study.factor):.3f}). {study.solves} solves, {study.wall_s:.0f} s, "
                 f"executor {study.executor}.")
    ctx.figure(study.plot(ctx.path("sensitivity.png")),
               "Change of each variable against the base case, per case (mu and alpha raised together).")
    ctx.provenance = {"executor": study.executor, "workers": study.workers, "solves": study.solves,
                      "wall_s": study.wall_s}
    return {"cases": names, "solves": study.solves,
            "joint_angles_deg": {j: math.degrees(a) for j, a in angles.items()},
            "peak_pressure_change_pct": {n: study.change(n, "peak plantar pressure") for n in names[1:]}}
