"""Benchmark: tangent and residual assembly of the tissue bodies, FElupe's path vs footfe's.

For each phantom size, builds the MRI scenario's problem (no solve), puts a smooth
synthetic deformation on the foot (up to ~15 % compression with a sideways shear, mm), and
assembles every nearly incompressible tissue body twice in the same process: with FElupe's
``SolidBodyNearlyIncompressible`` (the old path) and with footfe's
:class:`~footfe.solve.mean_dilatation.MeanDilatationBody` (the new one), on the same field
and state. Prints one JSON object: per size the cells, the CPU seconds per call
(``time.process_time``, min of ``--repeat``) and wall seconds of each path summed over the
bodies, their ratio, and the largest difference of the matrices and residuals relative to
their largest entry. The load average is recorded (the machine may be shared).

Usage: python benchmarks/assembly.py [--sizes 4000,26000] [--repeat 3] [--mesh-cache DIR]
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


def measure(mesh, repeat: int = 3) -> dict:
    """Old vs new assembly of the tissue bodies of the MRI problem on ``mesh``."""
    import felupe as fem

    from footfe.analysis import compile
    from footfe.solve.mean_dilatation import MeanDilatationBody
    from footfe.studies import mri_experiment_model

    problem = compile(mri_experiment_model(mesh))
    tb = problem.bodies
    tb.field[0].values[:] = smooth_deformation(tb.fmesh.points)
    out = {"n_cells": int(mesh.n_cells), "n_points": int(mesh.n_points), "bodies": {}}
    tot = {"old_matrix_cpu_s": 0.0, "new_matrix_cpu_s": 0.0, "old_matrix_wall_s": 0.0, "new_matrix_wall_s": 0.0,
           "old_vector_cpu_s": 0.0, "new_vector_cpu_s": 0.0}
    dK, dr = 0.0, 0.0
    for name, body in tb.bodies.items():
        if not isinstance(body, fem.SolidBodyNearlyIncompressible):
            continue
        field = body.field
        field.link(tb.field)
        old = fem.SolidBodyNearlyIncompressible(body.umat, field, bulk=body.bulk)
        new = MeanDilatationBody(body.umat, field, bulk=body.bulk)
        row = {"cells": int(field.region.mesh.ncells)}
        for tag, b in (("old", old), ("new", new)):
            # the residual as the Assembler gets it: FElupe's body needs a first state
            # update to make its linearized one exact, footfe's updates exactly
            def vector(b=b, tag=tag):
                if tag == "old":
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
    out["matrix_ratio_old_over_new_cpu"] = tot["old_matrix_cpu_s"] / tot["new_matrix_cpu_s"]
    out["matrix_ratio_old_over_new_wall"] = tot["old_matrix_wall_s"] / tot["new_matrix_wall_s"]
    out["matrix_rel_diff"], out["vector_rel_diff"] = dK, dr
    return out


def sp_csr(K):
    import scipy.sparse as sp

    K = sp.csr_matrix(K)
    K.sum_duplicates()
    K.sort_indices()
    return K


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="4000,26000", help="phantom sizes in hexahedra, comma-separated")
    ap.add_argument("--repeat", type=int, default=3, help="calls per path and body (the minimum is kept)")
    ap.add_argument("--mesh-cache", default=None, help="folder of pickled phantom meshes (made on first use)")
    args = ap.parse_args(argv)
    try:
        sizes = [int(s) for s in args.sizes.split(",") if s.strip()]
    except ValueError:
        print(f"--sizes must be whole numbers of hexahedra, got {args.sizes!r}", file=sys.stderr)
        return 2
    if not sizes or min(sizes) < 100 or args.repeat < 1:
        print("--sizes must be at least 100 hexahedra and --repeat at least 1", file=sys.stderr)
        return 2
    warnings.simplefilter("ignore")
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from scaling import _mesh  # the same cached phantom meshes as the scaling benchmark

    result = {"load_before": os.getloadavg()[0], "repeat": args.repeat, "points": []}
    for n in sizes:
        result["points"].append(measure(_mesh(n, args.mesh_cache), repeat=args.repeat))
    result["load_after"] = os.getloadavg()[0]
    print(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
