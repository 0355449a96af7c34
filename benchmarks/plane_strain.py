"""Benchmark: the 2D plane-strain study of ray 2 (footfe.studies.plane_strain), per density.

For each element count: the time to mesh the section, the solve's wall time and Newton
iterations, and a baseline measured in the same process on the same model before it is
solved: one assembly of the undeformed residual and tangent plus one factorization and
solve (:func:`footfe.studies.benchmark.baseline_tangent_seconds`, the unit cost of a
Newton iteration; the fastest of three). ``ratio = solve / baseline`` is the solve's cost in such units, which
varies far less with the other users' load than the wall time; ``solve_cpu_s`` is the
solve's CPU time (all threads). Prints one JSON document (also the total wall time of the
study against the issue's 120 s target, ``cpu_s`` and the load average).

``--old`` also runs the previous method in the same process, per density: the mesh fitted
to the raw voxel boundaries (``outline_sigma = 0``) at its 3.8 mm travel; ``old`` then
holds its rows and totals and ``speedup`` the old / new ratio of CPU time and Newton
iterations.

Usage::

    .venv/bin/python benchmarks/plane_strain.py                        # 1160,3633,15066,30132
    .venv/bin/python benchmarks/plane_strain.py --densities 1160,3633
    .venv/bin/python benchmarks/plane_strain.py --densities 1160,3633,15066 --old
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from types import SimpleNamespace


def run_method(labels, landmarks, counts, travel, increments, outline_sigma) -> dict:
    """Mesh and solve each density with one method; rows and totals (s, CPU s)."""
    from footfe.studies.benchmark import baseline_tangent_seconds
    from footfe.studies.plane_strain import PlaneStrainRay, layered_materials, section_mesh

    rows = []
    for n in counts:
        t0 = time.perf_counter()
        mesh = section_mesh(labels, landmarks, n, outline_sigma)
        t_mesh = time.perf_counter() - t0
        model = PlaneStrainRay(mesh, layered_materials())
        problem = SimpleNamespace(field=model.bodies.field, items=model.solver.items, boundaries=model.boundaries,
                                  symmetric=True)
        # the fastest of three: one sample on a shared machine is mostly the others' load
        base = min(baseline_tangent_seconds(problem) for _ in range(3))
        model = PlaneStrainRay(mesh, layered_materials())  # fresh: the baseline leaves nothing behind
        c0 = time.process_time()
        res = model.solve(travel, increments)
        cpu = time.process_time() - c0
        rows.append({"n_cells": mesh.n_cells, "ndof": model.bodies.ndof, "mesh_s": t_mesh, "solve_s": res.wall_s,
                     "solve_cpu_s": cpu, "newton_iterations": res.iterations, "baseline_s": base,
                     "ratio": res.wall_s / base, "force_N": res.force_N, "peak_pressure_MPa": res.peak_pressure_MPa,
                     "timings": {k: v for k, v in model.solver.timings.items() if isinstance(v, (int, float))}})
        # one line per solve on stderr: a run cut short still leaves its finished rows
        print(json.dumps({"outline_sigma_mm": outline_sigma, **rows[-1]}), file=sys.stderr, flush=True)
    f = [r["force_N"] for r in rows]
    return {"outline_sigma_mm": outline_sigma, "travel_mm": travel, "densities": rows,
            "solve_s": sum(r["solve_s"] for r in rows), "solve_cpu_s": sum(r["solve_cpu_s"] for r in rows),
            "newton_iterations": sum(r["newton_iterations"] for r in rows),
            "force_spread": (max(f) - min(f)) / (sum(f) / len(f))}


def main(argv=None) -> dict:
    from footfe.studies.benchmark import peak_rss_mb
    from footfe.studies.plane_strain import DENSITIES, OUTLINE_SIGMA_MM, TRAVEL_MM, section_labels

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--densities", default=",".join(map(str, DENSITIES)))
    ap.add_argument("--travel", type=float, default=TRAVEL_MM)
    ap.add_argument("--increments", type=int, default=4)
    ap.add_argument("--old", action="store_true", help="also run the raw-voxel outline at 3.8 mm (the old method)")
    args = ap.parse_args(argv)
    counts = [int(c) for c in args.densities.split(",")]
    t_all, c_all = time.perf_counter(), time.process_time()
    labels, landmarks = section_labels()
    t_labels = time.perf_counter() - t_all
    new = run_method(labels, landmarks, counts, args.travel, args.increments, OUTLINE_SIGMA_MM)
    total = time.perf_counter() - t_all
    doc = {"benchmark": "plane_strain", "travel_mm": args.travel, "increments": args.increments,
           "labels_s": t_labels, **new, "total_s": total, "target_s": 120.0,
           "cpu_s": time.process_time() - c_all}
    if args.old:
        old = run_method(labels, landmarks, counts, 3.8, args.increments, 0.0)
        doc["old"] = old
        doc["speedup"] = {"solve_cpu": old["solve_cpu_s"] / new["solve_cpu_s"],
                          "newton_iterations": old["newton_iterations"] / new["newton_iterations"]}
    doc.update(load_average=os.getloadavg(), peak_rss_mb=peak_rss_mb())
    print(json.dumps(doc, indent=1))
    return doc


if __name__ == "__main__":
    main()
