"""Benchmark: tangent and residual assembly of the solid bodies, FElupe's path vs footfe's.

For each phantom size, builds the problem of a scenario (no solve): the MRI scenario
(``mri``) or the gait instant on the 12.7 mm foam mat (``mat``, which adds the mat's
hyperfoam body), puts a smooth synthetic deformation on every point (up to ~15 %
compression with a sideways shear, mm), and assembles every solid body twice in the same
process on the same field and state: with FElupe's body (the old path,
``SolidBodyNearlyIncompressible`` / ``SolidBody``) and with footfe's cell-chunked one
(the new path, :class:`~footfe.solve.mean_dilatation.MeanDilatationBody` /
:class:`~footfe.solve.compressible.CompressibleBody`). Prints one JSON object: per size
and body the cells, CPU seconds per call (``time.process_time``, min of ``--repeat``) and
wall seconds of each path, summed over the bodies, their ratios, and the largest
difference of the matrices and residuals relative to their largest entry; and the same
for the solver's ``Assembler`` over all bodies (``assembler``: the new path scatters all
bodies' element matrices at once). The load
average is recorded (the machine may be shared).

``threads`` (per size): the same new-path Assembler serially (``using_threads(1)``) and
on ``--threads`` threads (default: the cores of this process), in the same process on
the same state: CPU and wall seconds per tangent and per residual (min of ``--repeat``),
the serial / threaded wall ratios and whether the two tangents and residuals are
bitwise equal. On a machine shared with other users the wall ratio is hidden by the
load: compare CPU and wall, and the load averages recorded.

``--solve-sizes`` also solves the MRI scenario at those sizes with both paths (FElupe's
bodies put in place of footfe's for the old one) and reports the Newton iterations per
level, the CPU seconds of each run and the largest differences of the nodal displacements
and of the peak plantar pressure.

Usage: python benchmarks/assembly.py [--scenario mri|mat|gait] [--sizes 4000,26000] [--repeat 3]
       [--solve-sizes 1300] [--mesh-cache DIR] [--threads N] [--threads-only]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import warnings

import numpy as np


def smooth_deformation(points) -> np.ndarray:
    """Displacement (mm) of a foot-sized point cloud: vertical compression up to ~15 %
    of the height, varying along the foot, and a sideways shear growing with height."""
    X = np.asarray(points, dtype=float)
    lo, span = X.min(0), np.ptp(X, 0)
    z = (X[:, 2] - lo[2]) / span[2]
    u = np.zeros_like(X)
    u[:, 2] = -0.15 * span[2] * z * (1 - z) * (1 + 0.3 * np.sin(2 * np.pi * (X[:, 0] - lo[0]) / span[0]))
    u[:, 0] = 0.05 * span[2] * z**2 * np.cos(np.pi * (X[:, 1] - lo[1]) / span[1])
    return u


def _timed(fn, repeat: int):
    cpu, wall, out = np.inf, np.inf, None
    for _ in range(repeat):
        c0, t0 = time.process_time(), time.perf_counter()
        out = fn()
        cpu, wall = min(cpu, time.process_time() - c0), min(wall, time.perf_counter() - t0)
    return cpu, wall, out


def measure(mesh, scenario: str = "mri", repeat: int = 3) -> dict:
    """Old vs new assembly of the solid bodies of the scenario's problem on ``mesh``."""
    import felupe as fem

    from footfe.analysis import compile
    from footfe.solve.compressible import CompressibleBody
    from footfe.solve.mean_dilatation import MeanDilatationBody

    problem = compile(scenario_model(mesh, scenario))
    tb = problem.bodies
    tb.field[0].values[:] = smooth_deformation(tb.fmesh.points)
    out = {"scenario": scenario, "n_cells": int(tb.mesh.n_cells), "n_points": int(tb.mesh.n_points), "bodies": {}}
    tot = {"old_matrix_cpu_s": 0.0, "new_matrix_cpu_s": 0.0, "old_matrix_wall_s": 0.0, "new_matrix_wall_s": 0.0,
           "old_vector_cpu_s": 0.0, "new_vector_cpu_s": 0.0}
    dK, dr = 0.0, 0.0
    olds, news = [], []
    for name, body in tb.bodies.items():
        field = body.field
        field.link(tb.field)
        if isinstance(body, MeanDilatationBody):
            old = fem.SolidBodyNearlyIncompressible(body.umat, field, bulk=body.bulk)
            new = MeanDilatationBody(body.umat, field, bulk=body.bulk)
        elif isinstance(body, CompressibleBody):
            old, new = fem.SolidBody(body.umat, field), CompressibleBody(body.umat, field)
        else:
            continue
        olds.append(old)
        news.append(new)
        row = {"kind": type(new).__name__, "cells": int(field.region.mesh.ncells)}
        for tag, b in (("old", old), ("new", new)):
            # the residual as the Assembler gets it: FElupe's mean-dilatation body needs a
            # first state update to make its linearized one exact, footfe's updates exactly
            def vector(b=b, tag=tag):
                if tag == "old" and isinstance(b, fem.SolidBodyNearlyIncompressible):
                    b._extract(field)
                return b.assemble.vector(field=field)

            cpu, wall, r = _timed(vector, repeat)
            row[f"{tag}_vector_cpu_s"] = cpu
            tot[f"{tag}_vector_cpu_s"] += cpu
            row[f"_{tag}_r"] = r
            b.assemble.matrix()  # the first call makes the new path's geometry and pattern
            cpu, wall, K = _timed(lambda: b.assemble.matrix(), repeat)
            row[f"{tag}_matrix_cpu_s"], row[f"{tag}_matrix_wall_s"] = cpu, wall
            tot[f"{tag}_matrix_cpu_s"] += cpu
            tot[f"{tag}_matrix_wall_s"] += wall
            row[f"_{tag}_K"] = sp_csr(K)
        K0, K1 = row.pop("_old_K"), row.pop("_new_K")
        r0, r1 = np.asarray(row.pop("_old_r").toarray()).ravel(), np.asarray(row.pop("_new_r").toarray()).ravel()
        row["matrix_rel_diff"] = float(abs(K1 - K0).max() / abs(K0).max())
        row["vector_rel_diff"] = float(np.abs(r1 - r0).max() / np.abs(r0).max())
        row["same_pattern"] = bool(K0.nnz == K1.nnz and np.array_equal(K0.indptr, K1.indptr)
                                   and np.array_equal(K0.indices, K1.indices))
        dK, dr = max(dK, row["matrix_rel_diff"]), max(dr, row["vector_rel_diff"])
        out["bodies"][name] = row
    out.update(tot)
    out["assembler"] = _assemblers(tb.field, olds, news, repeat)
    out["matrix_ratio_old_over_new_cpu"] = tot["old_matrix_cpu_s"] / tot["new_matrix_cpu_s"]
    out["matrix_ratio_old_over_new_wall"] = tot["old_matrix_wall_s"] / tot["new_matrix_wall_s"]
    out["vector_ratio_old_over_new_cpu"] = tot["old_vector_cpu_s"] / tot["new_vector_cpu_s"]
    out["matrix_rel_diff"], out["vector_rel_diff"] = dK, dr
    return out


def threads_column(mesh, scenario: str = "mri", repeat: int = 3, threads: int | None = None) -> dict:
    """The solver's Assembler over the scenario's (new-path) solid bodies, serial vs on
    ``threads`` threads, in this process on one state (see the module docstring)."""
    from footfe.analysis import compile
    from footfe.solve.assembly import Assembler
    from footfe.solve.cell_assembly import available_cores, using_threads

    problem = compile(scenario_model(mesh, scenario))
    tb = problem.bodies
    tb.field[0].values[:] = smooth_deformation(tb.fmesh.points)
    threads = threads or available_cores()
    out = {"threads": threads, "n_cells": int(tb.mesh.n_cells), "load_before": os.getloadavg()[0]}
    got = {}
    for tag, n in (("serial", 1), ("threaded", threads)):
        a = Assembler(tb.field, list(tb.items))
        with using_threads(n):
            out[f"{tag}_vector_cpu_s"], out[f"{tag}_vector_wall_s"], r = _timed(a.assemble_vector, repeat)
            a.assemble_matrix()  # the first call makes the geometry and the pattern
            out[f"{tag}_matrix_cpu_s"], out[f"{tag}_matrix_wall_s"], K = _timed(a.assemble_matrix, repeat)
        got[tag] = (r.copy(), K)
    (r0, K0), (r1, K1) = got["serial"], got["threaded"]
    out["matrix_bitwise_equal"] = bool(np.array_equal(K0.indptr, K1.indptr) and np.array_equal(K0.indices, K1.indices)
                                       and np.array_equal(K0.data, K1.data))
    out["vector_bitwise_equal"] = bool(np.array_equal(r0, r1))
    for kind in ("matrix", "vector"):
        out[f"{kind}_ratio_serial_over_threaded_wall"] = out[f"serial_{kind}_wall_s"] / out[f"threaded_{kind}_wall_s"]
        out[f"{kind}_ratio_serial_over_threaded_cpu"] = out[f"serial_{kind}_cpu_s"] / out[f"threaded_{kind}_cpu_s"]
    if problem.reduction is not None:
        # the eliminated bones' T^T K T + G of the full tangent and residual at that state
        # (the bones are not placed on their rigid motion: it would invert the cells next
        # to them under the synthetic deformation; the reduction's cost is the same)
        a = Assembler(problem.field, list(problem.items), reduction=None)
        r = a.assemble_vector()
        K = a.assemble_matrix()
        red = {}
        for tag, n in (("serial", 1), ("threaded", threads)):
            with using_threads(n):
                out[f"{tag}_reduction_cpu_s"], out[f"{tag}_reduction_wall_s"], red[tag] = _timed(
                    lambda: problem.reduction.reduce_matrix(K, r), repeat)
        R0, R1 = red["serial"], red["threaded"]
        out["reduction_bitwise_equal"] = bool(np.array_equal(R0.indptr, R1.indptr) and np.array_equal(
            R0.indices, R1.indices) and np.array_equal(R0.data, R1.data))
        out["reduction_ratio_serial_over_threaded_wall"] = (out["serial_reduction_wall_s"]
                                                            / out["threaded_reduction_wall_s"])
        out["full_nnz"] = int(K.nnz)
    out["load_after"] = os.getloadavg()[0]
    return out


def scenario_model(mesh, scenario: str):
    """The Model of ``scenario`` on ``mesh``: ``mri``, ``mat`` (gait instant on the foam
    mat) or ``gait`` (gait instant barefoot, rigid bones eliminated)."""
    from footfe.model import FoamMat
    from footfe.studies import gait_instant_model, mri_experiment_model

    if scenario == "mri":
        return mri_experiment_model(mesh)
    return gait_instant_model(mesh, mat=FoamMat()) if scenario == "mat" else gait_instant_model(mesh)


def _assemblers(field, olds, news, repeat: int) -> dict:
    """The solver's Assembler over all old bodies vs over all new ones (the new one
    scatters every body's element matrices at once): CPU s per residual and per tangent."""
    from footfe.solve.assembly import Assembler

    out = {}
    mats = {}
    for tag, items in (("old", olds), ("new", news)):
        a = Assembler(field, items)
        out[f"{tag}_vector_cpu_s"], _, r = _timed(a.assemble_vector, repeat)
        a.assemble_matrix()
        out[f"{tag}_matrix_cpu_s"], out[f"{tag}_matrix_wall_s"], mats[tag] = _timed(a.assemble_matrix, repeat)
        mats[tag + "_r"] = r
    out["matrix_ratio_old_over_new_cpu"] = out["old_matrix_cpu_s"] / out["new_matrix_cpu_s"]
    out["vector_ratio_old_over_new_cpu"] = out["old_vector_cpu_s"] / out["new_vector_cpu_s"]
    out["matrix_rel_diff"] = float(abs(mats["new"] - mats["old"]).max() / abs(mats["old"]).max())
    out["vector_rel_diff"] = float(np.abs(mats["new_r"] - mats["old_r"]).max() / np.abs(mats["old_r"]).max())
    return out


def solve_both(mesh) -> dict:
    """The MRI scenario on ``mesh`` solved with FElupe's bodies and with footfe's."""
    import felupe as fem

    import footfe.solve.compressible as compressible
    import footfe.solve.mean_dilatation as mean_dilatation
    from footfe.analysis import compile, run
    from footfe.studies import mri_experiment_model

    fast = (mean_dilatation.MeanDilatationBody, compressible.CompressibleBody)
    out, runs = {"n_cells": int(mesh.n_cells)}, {}
    for tag in ("old", "new"):
        if tag == "old":  # make_body builds FElupe's bodies
            mean_dilatation.MeanDilatationBody = fem.SolidBodyNearlyIncompressible
            compressible.CompressibleBody = fem.SolidBody
        try:
            problem = compile(mri_experiment_model(mesh))
            c0, t0 = time.process_time(), time.perf_counter()
            res = run(problem)
            cpu, wall = time.process_time() - c0, time.perf_counter() - t0
        finally:
            mean_dilatation.MeanDilatationBody, compressible.CompressibleBody = fast
        runs[tag] = res
        out[f"{tag}_newton_iterations"] = [int(r.summary["newton_iterations"]) for r in res.steps]
        out[f"{tag}_cpu_s"], out[f"{tag}_wall_s"] = cpu, wall
        out[f"{tag}_peak_pressure_MPa"] = [max(float(np.max(c.pressure)) for c in r.contacts.values())
                                          for r in res.steps]
    out["u_max_diff_over_max_u"] = max(float(np.abs(a.u - b.u).max() / np.abs(a.u).max())
                                       for a, b in zip(runs["old"].steps, runs["new"].steps))
    out["peak_pressure_max_rel_diff"] = max(abs(a - b) / abs(a) for a, b in
                                            zip(out["old_peak_pressure_MPa"], out["new_peak_pressure_MPa"]))
    out["same_newton_iterations"] = out["old_newton_iterations"] == out["new_newton_iterations"]
    return out


def sp_csr(K):
    import scipy.sparse as sp

    K = sp.csr_matrix(K)
    K.sum_duplicates()
    K.sort_indices()
    return K


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="mri", help="mri (the MRI scenario), mat (gait instant on the foam mat) or gait (barefoot, "
                    "bones eliminated: adds the reduction T^T K T to the threads column)")
    ap.add_argument("--sizes", default="4000,26000", help="phantom sizes in hexahedra, comma-separated")
    ap.add_argument("--repeat", type=int, default=3, help="calls per path and body (the minimum is kept)")
    ap.add_argument("--solve-sizes", default="", help="also solve the MRI scenario at these sizes, both paths")
    ap.add_argument("--mesh-cache", default=None, help="folder of pickled phantom meshes (made on first use)")
    ap.add_argument("--threads", type=int, default=None, help="threads of the threaded column (default: the cores)")
    ap.add_argument("--threads-only", action="store_true", help="only the serial vs threaded column")
    args = ap.parse_args(argv)
    try:
        sizes = [int(s) for s in args.sizes.split(",") if s.strip()]
        solve_sizes = [int(s) for s in args.solve_sizes.split(",") if s.strip()]
    except ValueError:
        print(f"--sizes and --solve-sizes must be whole numbers of hexahedra, got {args.sizes!r}, "
              f"{args.solve_sizes!r}", file=sys.stderr)
        return 2
    if args.scenario not in ("mri", "mat", "gait"):
        print(f"--scenario must be mri, mat or gait, got {args.scenario!r}", file=sys.stderr)
        return 2
    if not sizes or min(sizes + solve_sizes) < 100 or args.repeat < 1:
        print("--sizes and --solve-sizes must be at least 100 hexahedra and --repeat at least 1", file=sys.stderr)
        return 2
    if args.threads is not None and args.threads < 1:
        print(f"--threads must be at least 1, got {args.threads}", file=sys.stderr)
        return 2
    warnings.simplefilter("ignore")
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from scaling import cached_mesh  # the same cached phantom meshes as the scaling benchmark

    result = {"load_before": os.getloadavg()[0], "repeat": args.repeat, "points": []}
    for n in sizes:
        mesh = cached_mesh(n, args.mesh_cache)
        point = {} if args.threads_only else measure(mesh, args.scenario, repeat=args.repeat)
        point["threads"] = threads_column(mesh, args.scenario, repeat=args.repeat, threads=args.threads)
        result["points"].append(point)
    result["solves"] = [solve_both(cached_mesh(n, args.mesh_cache)) for n in solve_sizes]
    result["load_after"] = os.getloadavg()[0]
    print(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
