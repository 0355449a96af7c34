"""Benchmark: scenario B (gait instant, GRF 11/13/485 N on the midfoot, joint chain) on
the default phantom, barefoot on the rigid floor and on the 12.7 mm poron mat. Prints one
JSON object per case and rigid-bone method inside a list: wall and CPU time, the load,
Newton iterations, factorizations and their time, the size of the factorized system, GRF
and moment balance, joint moments, bone rigidity, peak pressure, peak RSS, and the ratio
to a same-process baseline (one assembly + factorisation of the undeformed tangent).
``--bones both`` runs the penalty chain and the eliminated bones one after the other in
the same process and adds, to the eliminated run, the ratios to the penalty run and the
largest differences of the two solutions.

Usage: python benchmarks/forefoot_gait_instant.py [--n-cells 26000 | --element-size 4]
       [--cases barefoot,mat] [--bones eliminate|penalty|both]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time
import warnings

import numpy as np

from footfe.studies.benchmark import baseline_tangent_seconds, mesh_for, peak_rss_mb


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n-cells", type=int, default=26_000)
    p.add_argument("--element-size", type=float, default=None, help="mm; overrides --n-cells")
    p.add_argument("--increments", type=int, default=5)
    p.add_argument("--cases", default="barefoot,mat")
    p.add_argument("--bones", choices=("eliminate", "penalty", "both"), default="eliminate",
                   help="rigid bones by elimination, by the penalty, or both in this process")
    args = p.parse_args(argv)
    warnings.simplefilter("ignore")
    from footfe.analysis import FieldCollector, Job, compile
    from footfe.model import FoamMat
    from footfe.studies import gait_instant_model

    mesh, t_mesh = mesh_for(args)
    methods = ("penalty", "eliminate") if args.bones == "both" else (args.bones,)
    results = []
    for case in args.cases.split(","):
        mat = FoamMat() if case == "mat" else None
        runs = {}
        for method in methods:
            def model():
                return dataclasses.replace(gait_instant_model(mesh, mat=mat, increments=args.increments),
                                           rigid_bones=method)

            base = baseline_tangent_seconds(compile(model()))
            problem = compile(model())
            out = {"benchmark": "forefoot_gait_instant", "case": case, "rigid_bones": method,
                   "n_cells": int(mesh.n_cells), "mesh_s": t_mesh, "baseline_s": base, "load_before": os.getloadavg()}
            t0, c0 = time.perf_counter(), time.process_time()
            job = Job(problem, [FieldCollector()])
            try:
                res = job.run()
                s = res.steps[0].summary
                tm = res.solver["timings"]
                out["solver"] = res.solver
                out.update(converged=True, newton_iterations=s["newton_iterations"], increments=s["increments"],
                           n_factorize=tm.get("n_factorize"), n_analysis=tm.get("n_analysis"),
                           factorize_s_per=tm.get("factorize", 0.0) / max(tm.get("n_factorize", 0), 1),
                           assemble_matrix_s_per=tm.get("assemble_matrix", 0.0) / max(tm.get("n_matrix", 0), 1),
                           reduce_matrix_s_per=tm.get("reduce_matrix", 0.0) / max(tm.get("n_matrix", 0), 1),
                           system_size=int(len(job.solver.dof1)), ndof=int(job.solver.ndof),
                           grf_balance_rel=s["grf_balance_rel"], moment_balance_rel=s["moment_balance_rel"],
                           joint_moment_Nmm=s["joint_moment_Nmm"], rigid_violation_mm=s["rigid_violation_mm"],
                           bone_rigidity_rel_max=max(s["bone_rigidity_rel"].values()),
                           peak_pressure_MPa={k: v["peak_pressure_MPa"] for k, v in s["contacts"].items()})
                runs[method] = (res.steps[0].u[: problem.n_foot_points], s)
            except Exception as exc:
                out.update(converged=False, error=f"{type(exc).__name__}: {exc}"[:500])
            out["wall_s"] = time.perf_counter() - t0
            out["cpu_s"] = time.process_time() - c0
            out["load_after"] = os.getloadavg()
            out["ratio_to_baseline"] = out["wall_s"] / base
            out["peak_rss_MB"] = peak_rss_mb()
            results.append(out)
        if len(runs) == 2:
            pen, eli = results[-2], results[-1]
            (up, sp), (ue, se) = runs["penalty"], runs["eliminate"]
            eli["vs_penalty"] = {
                "wall_ratio": eli["wall_s"] / pen["wall_s"], "cpu_ratio": eli["cpu_s"] / pen["cpu_s"],
                "factorize_per_ratio": eli["factorize_s_per"] / pen["factorize_s_per"],
                "max_abs_du_mm": float(np.abs(ue - up).max()), "max_abs_u_mm": float(np.abs(ue).max()),
                "peak_pressure_rel": {k: abs(v["peak_pressure_MPa"] / sp["contacts"][k]["peak_pressure_MPa"] - 1)
                                      for k, v in se["contacts"].items()},
                # relative to the largest joint moment (a joint may carry none)
                "joint_moment_rel_max": max(abs(m - sp["joint_moment_Nmm"][j])
                                            for j, m in se["joint_moment_Nmm"].items())
                / max(max(abs(m) for m in sp["joint_moment_Nmm"].values()), 1e-300),
            }
    print(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
