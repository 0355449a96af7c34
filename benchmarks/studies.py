"""Benchmark: wall time and solves per study (issue 11's performance targets), one JSON document.

Studies (``--studies``, default all three):

* ``gait_instant`` -- one solve of scenario B (barefoot) on the phantom;
* ``sensitivity`` -- Table 4.3 (base + 4 cases, :mod:`footfe.studies.sensitivity`), run
  twice in this process: the cases serial, then on ``--workers`` local processes; the
  JSON gives both walls, ``speedup = serial / processes`` and the largest relative
  difference between the two runs' variables (the executors must agree to round-off);
* ``plane_strain`` -- the 2D study of ray 2 (:func:`footfe.studies.density_study`) at
  ``--densities`` (default 1160, 3633; ``--full``: the study's three and a finer one).

Each study also has ``ratio = wall / baseline``, the baseline measured in this process
at the start: one assembly + factorisation of the undeformed gait-instant tangent
(:func:`footfe.studies.benchmark.baseline_tangent_seconds`, fastest of three), which
varies far less with the other users' load than the wall time. The issue's targets at
~26k cells (on its machine): sensitivity <= 15 min in parallel, the 2D study <= 2 min.

Usage::

    python benchmarks/studies.py                      # ~4k cells (element size 4 mm)
    python benchmarks/studies.py --full               # ~26k cells, 2D at the study's densities
    python benchmarks/studies.py --studies sensitivity --workers 4
"""

from __future__ import annotations

import argparse
import json
import os
import time
import warnings

#: The issue's targets at ~26k cells, s.
TARGETS_S = {"sensitivity": 15 * 60.0, "plane_strain": 120.0}


def _gait_instant(mesh) -> dict:
    from footfe.analysis import run
    from footfe.studies import gait_instant_model

    t0 = time.perf_counter()
    res = run(gait_instant_model(mesh))
    s = res.steps[-1].summary
    return {"wall_s": time.perf_counter() - t0, "solves": 1, "newton_iterations": s["newton_iterations"],
            "peak_pressure_MPa": s["contacts"]["floor"]["peak_pressure_MPa"]}


def _max_rel_difference(a, b) -> float:
    worst = 0.0
    for c in a.cases:
        for v in a.variables():
            x, y = a.value(c["case"], v), b.value(c["case"], v)
            worst = max(worst, abs(x - y) / max(abs(x), 1e-30))
    return worst


def _sensitivity(mesh, workers: int) -> dict:
    from footfe.studies import gait_instant_model
    from footfe.studies.sensitivity import sensitivity

    model = gait_instant_model(mesh)
    runs = {}
    for kind in ("serial", "processes"):
        t0 = time.perf_counter()
        runs[kind] = sensitivity(model, executor=kind, workers=workers if kind != "serial" else None,
                                 scenario="gait instant")
        runs[kind].wall_s = time.perf_counter() - t0
    ser, par = runs["serial"], runs["processes"]
    return {"wall_s": par.wall_s, "solves": par.solves, "workers": workers, "serial_wall_s": ser.wall_s,
            "processes_wall_s": par.wall_s, "speedup": ser.wall_s / par.wall_s,
            "serial_vs_processes_max_rel_difference": _max_rel_difference(ser, par),
            "check": ser.check(), "base_newton_iterations": ser.cases[0]["newton_iterations"],
            "peak_pressure_change_pct": {c["case"]: ser.change(c["case"], "peak plantar pressure")
                                         for c in ser.cases[1:]},
            "table_4_3": ser.table().splitlines()}


def _plane_strain(densities) -> dict:
    from footfe.studies import density_study

    t0 = time.perf_counter()
    st = density_study(densities)
    return {"wall_s": time.perf_counter() - t0, "solves": len(st.results), "densities": [r.n_cells for r in st.results],
            "force_N_per_mm": [r.force_N for r in st.results], "force_spread": st.force_spread(),
            "newton_iterations": [r.iterations for r in st.results]}


def main(argv=None) -> dict:
    from footfe.analysis import compile
    from footfe.studies import gait_instant_model
    from footfe.studies.benchmark import baseline_tangent_seconds, mesh_for, peak_rss_mb
    from footfe.studies.plane_strain import DENSITIES

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--full", action="store_true", help="~26k cells (and the study's 2D densities)")
    ap.add_argument("--element-size", type=float, default=None, help="mm (default 4: ~4k cells; --full: ~26k)")
    ap.add_argument("--studies", default="gait_instant,sensitivity,plane_strain")
    ap.add_argument("--workers", type=int, default=2, help="local processes of the parallel sensitivity run")
    ap.add_argument("--densities", default=None, help="2D element counts (default 1160,3633; --full: the study's)")
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    studies = [s.strip() for s in args.studies.split(",") if s.strip()]
    unknown = set(studies) - {"gait_instant", "sensitivity", "plane_strain"}
    if unknown:
        ap.error(f"unknown studies: {', '.join(sorted(unknown))}")
    size = args.element_size if args.element_size is not None else (None if args.full else 4.0)
    densities = ([int(c) for c in args.densities.split(",")] if args.densities
                 else list(DENSITIES) if args.full else [1160, 3633])
    t_all, c_all = time.perf_counter(), time.process_time()
    mesh, t_mesh = mesh_for(argparse.Namespace(element_size=size, n_cells=26_000))
    base = min(baseline_tangent_seconds(compile(gait_instant_model(mesh))) for _ in range(3))
    doc = {"benchmark": "studies", "n_cells": int(mesh.n_cells), "element_size_mm": size, "mesh_s": t_mesh,
           "baseline_s": base, "studies": {}}
    for name in studies:
        try:
            r = {"gait_instant": lambda: _gait_instant(mesh), "sensitivity": lambda: _sensitivity(mesh, args.workers),
                 "plane_strain": lambda: _plane_strain(densities)}[name]()
            r["ratio"] = r["wall_s"] / base
        except Exception as exc:  # a failed study is reported, the others still run
            r = {"error": f"{type(exc).__name__}: {exc}"[:500]}
        if name in TARGETS_S:
            r["target_s_at_26k"] = TARGETS_S[name]
        doc["studies"][name] = r
    doc.update(total_s=time.perf_counter() - t_all, cpu_s=time.process_time() - c_all,
               load_average=os.getloadavg(), cpu_count=os.cpu_count(), peak_rss_mb=peak_rss_mb())
    print(json.dumps(doc, indent=1, default=float))
    return doc


if __name__ == "__main__":
    main()
