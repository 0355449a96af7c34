"""Benchmark: the PARDISO settings on the scenarios' own Newton tangents, and whole solves
in single against double precision, in one process. Prints one JSON object.

Cases: ``gait`` (barefoot gait instant, the study's frictional floor, eliminated bones),
``gait0`` (the same on a frictionless floor under the vertical GRF only, as the
bone-configuration search's stages: a symmetric tangent), ``mri`` (the MRI
scenario, frictional plate, posed bones).

For each case:

1. ``solves``: the scenario solved with each of ``--precisions`` (the first is the
   reference; ``-nomatching``: PARDISO's matching and scaling off) on the linear solver the Job would make otherwise (the compiled symmetric
   flag): Newton iterations, increments, factorizations, symbolic analyses, CPU and wall
   seconds, the ratio of each to the reference, the largest nodal displacement difference
   (mm) and the peak contact pressures' relative difference. The reference run keeps its
   first and last factorized tangents (the last one is at the converged load, with the
   sticking nodes' frictional coupling).
2. ``tangents``: each kept tangent factorized with each setting (``double`` and
   ``single`` = float32 + 2 refinements, MKL's matching / scaling default or off, the
   general ``mtype 11`` or the symmetric ``mtype -2``, the latter only for a tangent
   whose asymmetry is below 1e-12): CPU seconds of analysis + factorization (first call),
   factorization alone (second call, same pattern) and one solve, minimum of
   ``--repeat``, PARDISO's perturbed pivots, and the relative residual
   ``|A x - b| / |b|`` and error ``|x - x*| / |x*|`` for ``b = A x*`` (x* random), all
   against the double matrix; ``ratio`` is the factorization CPU over the reference
   setting's (the one the scenario uses by default: double, the compiled mtype).

CPU seconds are ``time.process_time()`` (every thread of the process), comparable on a
loaded machine; wall seconds are not.

Usage: python benchmarks/linear_solver.py [--element-size 4 | --n-cells 26000
       --mesh-cache /work/bench7/meshes] [--cases gait,gait0,mri] [--precisions double,single]
       [--no-solves] [--repeat 2]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import warnings

import numpy as np


def _recording_solver(symmetric: bool, variant: str):
    """A LinearSolver that keeps its first and last factorized matrices (no copy: the
    Newton loop slices a new matrix every iteration)."""
    from footfe.solve import LinearSolver

    class Recording(LinearSolver):
        first = last = None

        def factorize(self, A):
            if self.first is None:
                self.first = A
            self.last = A
            super().factorize(A)

    precision, _, off = variant.partition("-")
    return Recording("auto", symmetric, precision=precision, matching=False if off else None)


def _model(case: str, mesh):
    from footfe.model import Floor
    from footfe.studies.scenarios import STUDY_GRF_N, gait_instant_model, mri_experiment_model

    if case == "gait":
        return gait_instant_model(mesh)
    if case == "gait0":  # the bone-configuration search's stages: frictionless, vertical GRF
        return gait_instant_model(mesh, grf_N=(0.0, 0.0, STUDY_GRF_N[2]), floor=Floor(friction=0.0))
    if case == "mri":
        return mri_experiment_model(mesh)
    raise SystemExit(f"unknown case {case!r}: choose from gait, gait0, mri")


def _solve(problem, precision: str) -> tuple[dict, object, np.ndarray, dict]:
    from footfe.analysis import Job

    linear = _recording_solver(problem.symmetric, precision)
    t0, c0 = time.perf_counter(), time.process_time()
    res = Job(problem, [], options={"linear_solver": linear}).run()
    out = {"precision": precision, "linear_solver": linear.name, "wall_s": time.perf_counter() - t0,
           "cpu_s": time.process_time() - c0, "load": os.getloadavg()}
    tm = res.solver["timings"]
    out.update({k: tm.get(k) for k in ("n_factorize", "n_analysis", "n_solve", "factorize", "linear_solve")})
    out["newton_iterations"] = [s.summary["newton_iterations"] for s in res.steps]
    out["increments"] = [s.summary["increments"] for s in res.steps]
    peaks = {f"{i}:{k}": v["peak_pressure_MPa"] for i, s in enumerate(res.steps) for k, v in s.summary["contacts"].items()}
    u = np.concatenate([s.u[: problem.n_foot_points].ravel() for s in res.steps])
    return out, linear, u, peaks


def _settings(symmetric_ok: bool, symmetric_default: bool) -> list[tuple[str, dict]]:
    general = [("double", dict(precision="double")), ("single", dict(precision="single")),
               ("double, no matching", dict(precision="double", matching=False)),
               ("single, no matching", dict(precision="single", matching=False))]
    rows = []
    if not symmetric_default:
        rows += [(f"mtype 11, {n}", dict(symmetric=False, **o)) for n, o in general]
    if symmetric_ok:
        rows += [("mtype -2, double", dict(symmetric=True, precision="double")),
                 ("mtype -2, single", dict(symmetric=True, precision="single"))]
    if symmetric_default:
        rows += [(f"mtype 11, {n}", dict(symmetric=False, **o)) for n, o in general[:2]]
    return rows


def _time_setting(A, opts: dict, repeat: int, rng) -> dict:
    from footfe.solve import LinearSolver

    x_true = rng.standard_normal(A.shape[0])
    b = A @ x_true
    best = {"analysis_factorize_cpu_s": np.inf, "factorize_cpu_s": np.inf, "solve_cpu_s": np.inf}
    for _ in range(repeat):
        ls = LinearSolver("pardiso", shapes=1, **opts)
        c0 = time.process_time()
        ls.factorize(A)
        c1 = time.process_time()
        ls.factorize(A)
        c2 = time.process_time()
        x = ls.solve(b)
        c3 = time.process_time()
        for k, v in zip(best, (c1 - c0, c2 - c1, c3 - c2)):
            best[k] = min(best[k], v)
        pivots, name = ls.perturbed_pivots, ls.name
        ls.release()
    return {"linear_solver": name, **best, "perturbed_pivots": pivots,
            "residual_rel": float(np.linalg.norm(A @ x - b) / np.linalg.norm(b)),
            "error_rel": float(np.linalg.norm(x - x_true) / np.linalg.norm(x_true))}


def _tangents(A_by_name: dict, symmetric_default: bool, repeat: int) -> dict:
    from footfe.solve import asymmetry

    out = {}
    for which, A in A_by_name.items():
        A = A.tocsr()
        asym = asymmetry(A)
        rows = {}
        for name, opts in _settings(asym < 1e-12, symmetric_default):
            rows[name] = _time_setting(A, opts, repeat, np.random.default_rng(0))
        ref = rows["mtype -2, double" if symmetric_default else "mtype 11, double"]["factorize_cpu_s"]
        for r in rows.values():
            r["ratio"] = r["factorize_cpu_s"] / ref
        out[which] = {"size": int(A.shape[0]), "nnz": int(A.nnz), "asymmetry": asym, "settings": rows}
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--element-size", type=float, default=None, help="mm (overrides --n-cells)")
    p.add_argument("--n-cells", type=int, default=26_000)
    p.add_argument("--mesh-cache", default=None, help="folder of pickled phantom meshes (benchmarks/scaling.py)")
    p.add_argument("--cases", default="gait,gait0,mri")
    p.add_argument("--precisions", default="double,single",
                   help="first = reference; double, single, double-nomatching, single-nomatching")
    p.add_argument("--no-solves", action="store_true", help="only the reference solve and the tangents")
    p.add_argument("--repeat", type=int, default=2)
    args = p.parse_args(argv)
    precisions = args.precisions.split(",")
    variants = ("double", "single", "double-nomatching", "single-nomatching")
    if any(q not in variants for q in precisions):
        raise SystemExit(f"--precisions: a comma-separated list of {', '.join(variants)}")
    warnings.simplefilter("ignore")
    from footfe.analysis import compile
    from footfe.solve import pardiso_available

    if not pardiso_available():
        raise SystemExit("this benchmark measures PARDISO settings, and pypardiso / MKL does not load here")
    if args.element_size is not None:
        from footfe.studies.scenarios import default_mesh

        mesh = default_mesh(element_size=args.element_size)
    else:
        sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
        from scaling import cached_mesh  # the same cached phantom meshes as the scaling benchmark

        mesh = cached_mesh(args.n_cells, args.mesh_cache)
    result = {"benchmark": "linear_solver", "n_cells": int(mesh.n_cells), "cases": {}}
    for case in args.cases.split(","):
        problem = compile(_model(case, mesh))
        solves, ref = [], None
        for q in precisions[:1] if args.no_solves else precisions:
            print(f"{case}: solving in {q} precision", file=sys.stderr, flush=True)
            try:
                out, linear, u, peaks = _solve(problem, q)
            except Exception as exc:  # SolveFailed, LinAlgError: reported, not measured
                solves.append({"precision": q, "converged": False, "error": f"{type(exc).__name__}: {exc}"[:300]})
                if ref is None:
                    break
                continue
            if ref is None:
                ref = (out, u, peaks)
                kept = {"first": linear.first, "last": linear.last}
            else:
                r_out, r_u, r_peaks = ref
                out["vs_reference"] = {
                    "cpu_ratio": out["cpu_s"] / r_out["cpu_s"], "wall_ratio": out["wall_s"] / r_out["wall_s"],
                    "factorize_per_ratio": (out["factorize"] / out["n_factorize"])
                    / (r_out["factorize"] / r_out["n_factorize"]),
                    "max_abs_du_mm": float(np.abs(u - r_u).max()), "max_abs_u_mm": float(np.abs(r_u).max()),
                    "peak_pressure_rel_max": max(abs(v / r_peaks[k] - 1) for k, v in peaks.items() if r_peaks[k]),
                }
            solves.append(out)
            linear.release()
        result["cases"][case] = {"symmetric_compiled": bool(problem.symmetric), "solves": solves,
                                 "tangents": _tangents(kept, problem.symmetric, args.repeat) if ref else {}}
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
