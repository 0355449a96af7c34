"""The identification stage: Ogden parameters of the soft tissues from the MRI under load.

On the phantom it runs the twin experiment (:func:`footfe.studies.twin.phantom_twin`) on
the subject's mesh (or on its own phantom mesh of ``[identification] element_size``) and
the MRI experiment's load levels (or the ``[identification] loads`` among them): truth = the study's final set,
loaded images made with it, bone poses registered from them, then
:func:`footfe.inverse.identify` from the chosen start(s). Every FE solve goes to
``identify.sqlite`` in the stage folder, so a killed run (the pipeline reruns an
interrupted attempt in the same folder) replays the solves it had made. Units mm, N, MPa
(the tables in kPa where the study gives kPa), E in intensity^2, s.

The section: the convergence plot, the study's results table (start, final parameters,
E start -> end, improvement %, solves, time), the errors against the truth, the Fig.
3.7-style compression curves and the identifiability verdict.
"""

from __future__ import annotations

from .subject import load_mesh

__all__ = ["identification_stage", "planned_solves", "settings_text"]

#: The study's identification (section 3): all three soft tissues, every start, 40k cells.
STUDY_SETTINGS = "skin, fat and muscle (6 parameters), the mean, stiff and soft starts, the 40k-element mesh"


def _n_starts(cfg: dict) -> int:
    return 3 if cfg["start"] == "all" else 1


def planned_solves(config: dict) -> int:
    """Load-step solves the stage makes at most: the truth, then every evaluation of every
    start, each over the fitted levels."""
    cfg = config["identification"]
    levels = len(cfg["loads"] or config["mri_experiment"]["loads"])
    return levels * (1 + _n_starts(cfg) * int(cfg["max_evaluations"]))


def settings_text(config: dict, n_cells: int) -> str:
    """The section's statement of its scale against the study's."""
    cfg = config["identification"]
    loads = cfg["loads"] or config["mri_experiment"]["loads"]
    mesh = (f"its own phantom mesh at {cfg['element_size']:g} mm ({n_cells} cells)" if cfg["element_size"] is not None
            else f"the subject's mesh ({n_cells} cells)")
    return (f"Settings of this run: tissues {', '.join(cfg['tissues'])}; start {cfg['start']}; method "
            f"{cfg['method']}; at most {cfg['max_evaluations']} evaluations per start; load levels "
            f"{', '.join(f'{f:g}' for f in loads)} N; {mesh}. The study identified {STUDY_SETTINGS}: where these "
            f"settings are smaller, the numbers below show the method working on a reduced problem, not the "
            f"study's result.")


def identification_stage(ctx) -> dict:
    """The stage function (see the module docstring)."""
    from ...inverse import EvaluationStore, fingerprint
    from ...inverse.identify import identify
    from ..twin import compression_curves, phantom_twin

    from ..scenarios import default_mesh

    cfg = ctx.config["identification"]
    loads = list(cfg["loads"] or ctx.config["mri_experiment"]["loads"])
    tissues = tuple(cfg["tissues"])
    h = cfg["element_size"]
    if h is None:
        mesh = load_mesh(ctx.out, ctx.inputs["subject"])
    else:
        ctx.log(f"meshing the phantom at {h:g} mm for the twin")
        mesh = default_mesh(element_size=h, spacing=min(1.0, h / 4))  # the 0.5 mm default raster costs a minute
    ctx.text(settings_text(ctx.config, len(mesh.cells)), "note")
    ctx.log(f"building the twin experiment ({len(mesh.points)} nodes, {len(loads)} load levels)")
    tw = phantom_twin(loads_N=loads, tissues=tissues, mesh=mesh, log=ctx.log)
    if ctx.progress is not None:
        ctx.progress.solved(len(loads))  # the truth's solve
    key = fingerprint({"stage": "identification", "nodes": len(mesh.points), "cells": len(mesh.cells),
                       "loads": list(loads), "tissues": list(tissues), "method": cfg["method"]})
    count = [0]

    def progress(label, pt):
        count[0] += 1
        e = f"E = {pt.energy:.4g}" if pt.ok else "failed solve"
        ctx.log(f"start {label}, evaluation {count[0]}: {e} ({'cached' if pt.cached else f'{pt.seconds:.1f} s'})")
        if ctx.progress is not None and not pt.cached:  # a store hit costs no solve
            ctx.progress.solved(len(loads))

    with EvaluationStore(ctx.path("identify.sqlite"), key, list(tw.space.names)) as store:
        result = identify(tw.forward, tw.objective, tw.space, method=cfg["method"], start=cfg["start"], store=store,
                          max_evaluations=cfg["max_evaluations"], progress=progress)
    ctx.figure(result.plot(ctx.path("convergence.png")),
               "Convergence: E (log axis) and every parameter against the objective evaluation, one line per start.")
    names = list(tw.space.names)
    scale = [1000.0 if n.endswith(".mu") else 1.0 for n in names]
    head = ["start", *(n.replace(".mu", ".mu kPa") for n in names), "E start", "E end", "improvement %", "solves",
            "evaluations", "wall s"]
    rows = [[s.start, *(v * k for v, k in zip(s.p, scale)), s.energy0, s.energy, s.improvement_pct, s.solves,
             s.evaluations, s.wall_s] for s in result.starts]
    rows.insert(0, ["truth (the study's final set)", *(v * k for v, k in zip(tw.truth, scale)), None, None, None, None,
                    None, None])
    ctx.table("identification", head, rows,
              f"The study's results table ({result.method}): final parameters per start, E (Eq. 3.3, intensity^2) "
              f"from the start to the end, solves and time; the truth the twin's images were made with first.")
    ctx.table("errors", ["start", *names], [[s.start, *(100.0 * (s.p / tw.truth - 1.0))] for s in result.starts],
              "Error of the identified parameters against the truth, %.")
    for f in result.failed:
        ctx.text(f"Start {f.start} ended without a result: {f.error}", "note")
    ctx.figure(compression_curves(ctx.path("compression_curves.png"), result, tw.space, tw.truth),
               "Fig. 3.7-style uniaxial compression curves: identified materials, the truth and the start sets.")
    best = result.best
    ctx.text(f"Identifiability at the best start ({best.start}): {best.verdict}")
    check = truth_check(names, best.interval, tw.truth)
    if check:
        ctx.text(check, "note")
    ctx.provenance = {"method": result.method, "solves": sum(s.solves for s in result.starts),
                      "wall_s": sum(s.wall_s for s in result.starts), "truth_solve_s": tw.truth_wall_s}
    return {"method": result.method, "best": best.start, "parameters": dict(zip(names, map(float, best.p))),
            "improvement_pct": best.improvement_pct,
            "errors_pct": dict(zip(names, map(float, 100.0 * (best.p / tw.truth - 1.0))))}


def truth_check(names, interval, truth) -> str:
    """The twin's check of the verdict against the truth: the parameters whose 95 %
    interval misses the truth, named in words (empty when every interval holds it, or
    there are none). The intervals are linear and read the residual as noise unless the
    model-error test flags it, so at a coarse mesh they can miss a biased optimum.

    >>> truth_check(["skin.mu"], [[0.35, 0.40]], [0.2325])[:75]
    "Against the twin's truth: skin.mu (0.35-0.4, truth 0.2325) lies outside its"
    >>> truth_check(["skin.mu"], [[0.2, 0.3]], [0.2325])
    ''
    """
    if interval is None:
        return ""
    missed = [f"{n} ({lo:.4g}-{hi:.4g}, truth {t:.4g})" for n, (lo, hi), t in zip(names, interval, truth)
              if not lo <= t <= hi]
    if not missed:
        return ""
    verb = "lies" if len(missed) == 1 else "lie"
    return (f"Against the twin's truth: {', '.join(missed)} {verb} outside {'its' if len(missed) == 1 else 'their'} "
            "95 % interval: the intervals are linear estimates that do not hold the objective's bias from the "
            "model error at this mesh size (docs/inverse.md); read the verdict as the method's, not as recovered "
            "values.")
