"""Benchmark: the gait instant on the 12.7 mm foam mat, the travel probe against the force
ramp in the same process (issue 12, units mm, N, MPa, s).

For each element size and Poron set the scenario (study GRF 11/13/485 N, joint chain,
first increment ``1 / --increments``) is solved twice, one after the other: ``before``
with the default ``FoamMat()`` (the GRF ramped from zero; the Job's
:data:`footfe.analysis.job.FOAM_MAT_OPTIONS`: 1 mm cap, extrapolated predictor, as in
session 5) and ``after`` with ``FoamMat(approach="travel")`` (the travel probe; the Job's
:data:`~footfe.analysis.job.FOAM_MAT_TRAVEL_OPTIONS`: 0.5 mm cap, no predictor).
Prints a JSON list, one object per size and set: per run Newton iterations (per force
increment, and of the travel probe), factorizations, PARDISO analyses, step-capped
iterations, line searches, CPU (``time.process_time``) and wall seconds, the load
average, GRF balance and peak nodal mat pressure; and ``ratio`` (after / before)
of iterations, CPU and wall, with the relative change of the peak pressure (friction
makes the result depend on the load path).

Usage: python benchmarks/foam_mat.py [--element-sizes 6,4] [--materials poron,poron_beta3_0.030]
       [--increments 5]
"""

from __future__ import annotations

import argparse
import json
import os
import time
import warnings



def solve(mesh, material: str, increments: int, approach: str) -> dict:
    """One solve of the gait instant on a FoamMat of ``material`` started by ``approach``
    with the Job's options; its counters."""
    from footfe.analysis import Job, Plugin, compile
    from footfe.model import FoamMat
    from footfe.studies import gait_instant_model

    class Increments(Plugin):
        def __init__(self):
            self.entries = []

        def increment(self, job, index, entry):
            self.entries.append((round(float(entry["t"]), 4), int(entry["iterations"])))

    problem = compile(gait_instant_model(mesh, mat=FoamMat(material=material, approach=approach), increments=increments))
    log = Increments()
    job = Job(problem, [log])
    out = {"options": {k: v for k, v in job.options.items() if isinstance(v, (int, float, str, bool, type(None)))},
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
                   grf_balance_rel=s["grf_balance_rel"], peak_pressure_MPa=s["contacts"]["mat"]["peak_pressure_MPa"])
    out.update(cpu_s=time.process_time() - c0, wall_s=time.perf_counter() - t0, load_after=os.getloadavg()[0])
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--element-sizes", default="6,4", help="mm, comma-separated")
    p.add_argument("--materials", default="poron,poron_beta3_0.030")
    p.add_argument("--increments", type=int, default=5)
    args = p.parse_args(argv)
    try:
        sizes = [float(s) for s in args.element_sizes.split(",")]
    except ValueError:
        p.error(f"--element-sizes must be numbers in mm separated by commas, got {args.element_sizes!r}")
    warnings.simplefilter("ignore")
    from footfe.studies.scenarios import default_mesh

    results = []
    for size in sizes:
        mesh = default_mesh(element_size=size)
        for material in args.materials.split(","):
            before = solve(mesh, material, args.increments, "force")
            after = solve(mesh, material, args.increments, "travel")
            out = {"benchmark": "foam_mat", "element_size_mm": size, "n_cells": int(mesh.n_cells),
                   "material": material, "first_increment": 1 / args.increments, "before": before, "after": after}
            if before.get("converged") and after.get("converged"):
                out["ratio"] = {"newton_iterations": after["newton_iterations"] / before["newton_iterations"],
                                "cpu": after["cpu_s"] / before["cpu_s"], "wall": after["wall_s"] / before["wall_s"],
                                "peak_pressure_rel_change": after["peak_pressure_MPa"] / before["peak_pressure_MPa"] - 1}
            results.append(out)
            print(json.dumps(out), flush=True)
    print(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
