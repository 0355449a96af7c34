"""Benchmark: the gait instant on the 12.7 mm foam mat, the default against the opt-in
descent options in the same process (issue 12, units mm, N, MPa, s).

For each element size and Poron set the scenario (study GRF 11/13/485 N, joint chain,
first increment ``1 / --increments``) is solved once per variant, one after the other:

* ``session7``: the default of session 7 (and of session 8) -- the penalty joint chain (double
  precision), a fixed 1 mm Newton step cap, the extrapolated predictor wherever it is
  admissible, the residual-norm line search (:data:`SESSION7_OPTIONS`);
* ``session9``: the default of session 9 -- the penalty joint chain (double precision),
  the mat contact without the border rule (``FoamMat(border_rule=False)``), the 1 mm
  Newton step cap in every increment;
* ``default``: ``FoamMat()`` on today's defaults (since session 10: eliminated bones,
  single precision, the border rule, the step cap in the first increment only:
  :data:`footfe.analysis.job.FOAM_MAT_OPTIONS`);
* ``noborder``: the default with ``FoamMat(border_rule=False)``;
* ``reselect``: the default with ``FoamMat(reselect=True)`` (the contact also re-selects
  before an increment is accepted; counts the re-selections that broke the balance);
* ``allcap``: the default with the 1 mm step cap in every increment (session 9's);
* ``nocap``: the default without any step cap;
* ``travel``: ``FoamMat(approach="travel")`` with its options;

Prints a JSON object per size and set: per run Newton iterations (per increment, and of
the travel probe), factorizations, PARDISO analyses, step-capped iterations, line
searches, the mat's Drucker state at the end (integration points past the foam's
stability limit, smallest volume ratio), CPU (``time.process_time``) and wall seconds, the load average, GRF balance,
peak nodal mat pressure and midfoot height; and ``ratio`` (each variant / the first) of
iterations, CPU and wall, with the relative change of the peak pressure and the largest
nodal displacement difference (mm; friction makes the result depend on the load path).

Usage: python benchmarks/foam_mat.py [--element-sizes 6,4 | --n-cells 26000 --mesh-cache DIR]
       [--materials poron,poron_beta3_0.030] [--increments 5] [--variants session9,default]

``--n-cells`` with ``--mesh-cache`` takes the phantom from the folder of pickled meshes of
``benchmarks/scaling.py`` (made there on first use) instead of meshing at
``--element-sizes``; each object then also holds the process's peak RSS (MB).
"""

from __future__ import annotations

import argparse
import json
import os
import time
import warnings



#: The mat's solver options of session 7 (with ``rigid_bones="penalty"``), stated in full.
SESSION7_OPTIONS = {"max_step": 1.0, "max_iter": 50, "extrapolate": True, "stall_iterations": None,
                    "cap_first_increment_only": False}
VARIANTS = ("session7", "session9", "default", "noborder", "reselect", "allcap", "nocap", "descent", "travel")


def solve(mesh, material: str, increments: int, variant: str) -> dict:
    """One solve of the gait instant on a FoamMat of ``material`` as ``variant`` (one of
    :data:`VARIANTS`) has it; its counters (and ``u``, popped by the caller)."""
    import dataclasses

    import numpy as np

    from footfe.analysis import Job, Plugin, compile
    from footfe.analysis.mat_stability import mat_drucker_state
    from footfe.model import FoamMat
    from footfe.studies import gait_instant_model

    class Increments(Plugin):
        def __init__(self):
            self.entries = []

        def increment(self, job, index, entry):
            self.entries.append((round(float(entry["t"]), 4), int(entry["iterations"])))

    approach = "travel" if variant == "travel" else "force"
    mat = FoamMat(material=material, approach=approach, reselect=variant == "reselect",
                  border_rule=variant not in ("session7", "session9", "noborder"))
    model = gait_instant_model(mesh, mat=mat, increments=increments)
    if variant == "session7":
        model = dataclasses.replace(model, rigid_bones="penalty", solver=dict(SESSION7_OPTIONS))
    elif variant == "session9":
        model = dataclasses.replace(model, rigid_bones="penalty", solver={"cap_first_increment_only": False})
    elif variant == "allcap":
        model = dataclasses.replace(model, solver={"cap_first_increment_only": False})
    elif variant == "nocap":
        model = dataclasses.replace(model, solver={"max_step": None})
    elif variant == "descent":
        from footfe.analysis.job import FOAM_MAT_DESCENT_OPTIONS

        model = dataclasses.replace(model, rigid_bones="eliminate", solver=dict(FOAM_MAT_DESCENT_OPTIONS))
    problem = compile(model)
    log = Increments()
    job = Job(problem, [log])
    out = {"variant": variant, "rigid_bones": model.rigid_method(),
           "options": {k: v for k, v in job.options.items() if isinstance(v, (int, float, str, bool, type(None)))},
           "load_before": os.getloadavg()[0]}
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        res = job.run()
    except Exception as exc:  # a failed solve is a measurement too
        out.update(converged=False, error=f"{type(exc).__name__}: {exc}"[:400])
    else:
        s, tm = res.steps[0].summary, res.solver["timings"]
        out.update(converged=True, newton_iterations=s["newton_iterations"], increments=log.entries,
                   approach_iterations=s["newton_iterations"] - sum(n for _, n in log.entries),
                   n_factorize=tm.get("n_factorize"), n_analysis=tm.get("n_analysis"),
                   step_limited=tm.get("step_limited", 0), line_searches=tm.get("line_searches", 0),
                   extrapolated=tm.get("extrapolated", 0), reselections=tm.get("reselections", 0),
                   grf_balance_rel=s["grf_balance_rel"],
                   peak_pressure_MPa=s["contacts"]["mat"]["peak_pressure_MPa"],
                   midfoot_z_mm=float(res.steps[0].u[problem.points["midfoot"], 2]), u=np.asarray(res.steps[0].u),
                   mat_drucker=mat_drucker_state(problem))
    out.update(cpu_s=time.process_time() - c0, wall_s=time.perf_counter() - t0, load_after=os.getloadavg()[0])
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--element-sizes", default="6,4", help="mm, comma-separated")
    p.add_argument("--materials", default="poron,poron_beta3_0.030")
    p.add_argument("--increments", type=int, default=5)
    p.add_argument("--variants", default="session9,default", help=f"comma-separated, of {','.join(VARIANTS)}")
    p.add_argument("--n-cells", type=int, default=None,
                   help="the phantom at this many hexahedra, from --mesh-cache (instead of --element-sizes)")
    p.add_argument("--mesh-cache", default=None, help="folder of pickled phantom meshes (benchmarks/scaling.py)")
    args = p.parse_args(argv)
    try:
        sizes = [float(s) for s in args.element_sizes.split(",")]
    except ValueError:
        p.error(f"--element-sizes must be numbers in mm separated by commas, got {args.element_sizes!r}")
    if (args.n_cells is None) != (args.mesh_cache is None):
        p.error("--n-cells and --mesh-cache go together")
    if args.n_cells is not None:
        if args.n_cells < 100:
            p.error(f"--n-cells must be at least 100, got {args.n_cells}")
        if not os.path.isdir(args.mesh_cache):
            p.error(f"--mesh-cache {args.mesh_cache}: no such folder")
        sizes = [None]
    variants = args.variants.split(",")
    if not variants or any(v not in VARIANTS for v in variants):
        p.error(f"--variants must be some of {', '.join(VARIANTS)} separated by commas, got {args.variants!r}")
    if args.increments < 1:
        p.error(f"--increments must be at least 1, got {args.increments}")
    warnings.simplefilter("ignore")
    import numpy as np

    from footfe.studies.benchmark import peak_rss_mb
    from footfe.studies.scenarios import default_mesh

    results = []
    for size in sizes:
        if size is None:
            from scaling import cached_mesh  # the sibling benchmark's pickled meshes

            mesh = cached_mesh(args.n_cells, args.mesh_cache)
        else:
            mesh = default_mesh(element_size=size)
        for material in args.materials.split(","):
            runs = [solve(mesh, material, args.increments, v) for v in variants]
            us = [r.pop("u", None) for r in runs]
            out = {"benchmark": "foam_mat", "element_size_mm": size, "n_cells": int(mesh.n_cells),
                   "material": material, "first_increment": 1 / args.increments, "runs": runs, "ratio": {}}
            first = runs[0]
            for run, u in zip(runs[1:], us[1:]):
                if first.get("converged") and run.get("converged"):
                    out["ratio"][run["variant"]] = {
                        "newton_iterations": run["newton_iterations"] / first["newton_iterations"],
                        "cpu": run["cpu_s"] / first["cpu_s"], "wall": run["wall_s"] / first["wall_s"],
                        "peak_pressure_rel_change": run["peak_pressure_MPa"] / first["peak_pressure_MPa"] - 1,
                        "max_displacement_difference_mm": float(np.abs(u - us[0]).max())}
            out["peak_rss_mb"] = peak_rss_mb()
            results.append(out)
            print(json.dumps(out), flush=True)
    print(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
