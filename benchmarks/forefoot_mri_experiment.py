"""Benchmark: scenario A (MRI loading experiment) on the default phantom (~26k hexahedra),
four plate loads 75/150/225/300 N. Prints one JSON object: wall time, Newton iterations,
plate travel, contact force balance and peak plantar pressure per level, peak RSS, and
the ratio of the scenario's wall time to a baseline measured in the same process (one
assembly + factorisation of the undeformed tangent, i.e. the cost of one Newton
iteration).

``--approach both`` runs the previous method (the plate force ramped from zero,
``Plate(approach="force")``) and then the travel-controlled start (the default) in the
same process, one after the other, and adds ``compare``: the wall-time and iteration
ratios new / old and the differences of the converged levels (plate travel, peak
pressure).

``--methods newton,bfgs`` runs the scenario once per Newton method (the first is the
reference) in the same process, one after the other, and adds ``methods``: per method
the iterations, factorizations, CPU and wall seconds, their ratios to the reference and
the differences of the converged states (plate travel, peak pressure, max |du| over
every node and level).

Usage: python benchmarks/forefoot_mri_experiment.py [--n-cells 26000 | --element-size 4]
       [--approach travel|force|both] [--methods newton,bfgs,modified]
"""

from __future__ import annotations

import argparse
import json
import os
import time
import warnings

import numpy as np

from footfe.studies.benchmark import baseline_tangent_seconds, mesh_for, peak_rss_mb


def _run(mesh, loads, increments, approach, method=None) -> dict:
    from footfe.analysis import compile, run
    from footfe.model import Plate
    from footfe.studies import mri_experiment_model

    problem = compile(mri_experiment_model(mesh, loads_N=loads, increments=increments,
                                           plate=Plate(approach=approach)))
    plate = problem.points["plate"]
    out = {"approach": approach}
    options = {} if method is None else {"method": method}
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        res = run(problem, fields=method is None, **options)
        out["levels"] = [{"name": r.summary["name"], "newton_iterations": r.summary["newton_iterations"],
                          "increments": r.summary["increments"], "plate_travel_mm": float(r.u[plate, 2]),
                          "force_balance_rel": r.summary["plate_force_balance_rel"],
                          "peak_plantar_pressure_MPa": r.summary["contacts"]["plate"]["peak_pressure_MPa"]}
                         for r in res.steps]
        out["converged"] = True
        out["newton_iterations_total"] = int(sum(lv["newton_iterations"] for lv in out["levels"]))
        out["solver"] = res.solver
        out["method"] = res.solver["method"]
        tm = res.solver["timings"]
        out["counts"] = {k: tm.get(k) for k in ("n_factorize", "n_analysis", "n_solve", "n_vector", "n_matrix")}
        out["seconds"] = {k: tm.get(k) for k in ("factorize", "linear_solve", "assemble_vector", "assemble_matrix")}
        out["_u"] = [r.u for r in res.steps]
    except Exception as exc:  # a failed solve is a result too
        out["converged"] = False
        out["error"] = f"{type(exc).__name__}: {exc}"[:500]
    out["wall_s"] = time.perf_counter() - t0
    out["cpu_s"] = time.process_time() - c0
    return out


def _compare_methods(runs: list) -> list:
    """Each run against the first (the reference method): cost ratios and state differences."""
    ref = runs[0]
    rows = []
    for r in runs:
        row = {k: r.get(k) for k in ("method", "converged", "error", "wall_s", "cpu_s", "newton_iterations_total",
                                     "counts", "seconds")}
        if r["converged"] and ref["converged"]:
            row["levels"] = [{"newton_iterations": b["newton_iterations"], "increments": b["increments"],
                              "d_travel_mm": b["plate_travel_mm"] - a["plate_travel_mm"],
                              "d_peak_rel": (b["peak_plantar_pressure_MPa"] - a["peak_plantar_pressure_MPa"])
                              / a["peak_plantar_pressure_MPa"]} for a, b in zip(ref["levels"], r["levels"])]
            row["max_du_mm"] = max(float(np.abs(a - b).max()) for a, b in zip(ref["_u"], r["_u"]))
            row["cpu_ratio_to_first"] = r["cpu_s"] / ref["cpu_s"]
            row["wall_ratio_to_first"] = r["wall_s"] / ref["wall_s"]
        rows.append({k: v for k, v in row.items() if v is not None})
    return rows


def _compare(old: dict, new: dict) -> dict:
    if not (old["converged"] and new["converged"]):
        return {"comparable": False}
    return {
        "wall_ratio_new_to_old": new["wall_s"] / old["wall_s"],
        "iteration_ratio_new_to_old": new["newton_iterations_total"] / old["newton_iterations_total"],
        "levels": [{"name": a["name"], "d_travel_mm": b["plate_travel_mm"] - a["plate_travel_mm"],
                    "d_peak_rel": (b["peak_plantar_pressure_MPa"] - a["peak_plantar_pressure_MPa"])
                    / a["peak_plantar_pressure_MPa"]} for a, b in zip(old["levels"], new["levels"])],
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n-cells", type=int, default=26_000)
    p.add_argument("--element-size", type=float, default=None, help="mm; overrides --n-cells")
    p.add_argument("--loads", default="75,150,225,300")
    p.add_argument("--increments", type=int, default=8,
                   help="1 / first increment of the first level (the force ramp from zero)")
    p.add_argument("--approach", choices=("travel", "force", "both"), default="travel",
                   help="start of the first level; both: the previous method (force) first, then travel")
    p.add_argument("--methods", default=None,
                   help="comma-separated Newton methods (newton, modified, bfgs) to compare; the first is the reference")
    args = p.parse_args(argv)
    methods = None if args.methods is None else args.methods.split(",")
    if methods is not None and (not methods or any(m not in ("newton", "modified", "bfgs") for m in methods)):
        p.error(f"--methods: choose from newton, modified, bfgs, got {args.methods!r}")
    warnings.simplefilter("ignore")
    from footfe.analysis import compile
    from footfe.studies import mri_experiment_model

    mesh, t_mesh = mesh_for(args)
    loads = tuple(float(f) for f in args.loads.split(","))
    base = baseline_tangent_seconds(compile(mri_experiment_model(mesh, loads_N=loads, increments=args.increments)))
    out = {"benchmark": "forefoot_mri_experiment", "n_cells": int(mesh.n_cells), "n_points": int(mesh.n_points),
           "mesh_s": t_mesh, "baseline_s": base, "loads_N": loads}
    out["load_average"] = os.getloadavg()
    if methods is not None:
        runs = [_run(mesh, loads, args.increments, args.approach if args.approach != "both" else "travel", m)
                for m in methods]
        out["methods"] = _compare_methods(runs)
        out["peak_rss_MB"] = peak_rss_mb()
        print(json.dumps(out, indent=2))
        return 0
    approaches = ("force", "travel") if args.approach == "both" else (args.approach,)
    runs = [_run(mesh, loads, args.increments, a) for a in approaches]
    for r in runs:
        r.pop("_u", None)
    out.update(runs[-1])
    out["ratio_to_baseline"] = out["wall_s"] / base
    if len(runs) == 2:
        out["previous"] = {k: runs[0][k] for k in ("approach", "converged", "wall_s", "newton_iterations_total",
                                                   "levels", "error") if k in runs[0]}
        out["compare"] = _compare(runs[0], runs[1])
    out["peak_rss_MB"] = peak_rss_mb()
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
