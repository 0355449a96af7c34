"""Benchmark: process memory over repeated solves of one scenario, each on a fresh
Problem that is then dropped (as sensitivity cases, bone-configuration probes and
identification evaluations do), with the dropped ``LinearSolver`` freeing its PARDISO
factors (the default since session 10) against keeping them (the old behaviour, its
``__del__`` switched off), one child process per variant. Prints one JSON line per
variant: RSS in MB after each solve (after ``gc.collect`` and ``malloc_trim``), the growth
per solve, and ``ratio`` = this variant's growth / the old behaviour's growth.

Usage::

    python benchmarks/solver_memory.py --n-cells 4000 --mesh-cache /work/bench7/meshes --solves 6
"""

from __future__ import annotations

import argparse
import ctypes
import gc
import json
import os
import subprocess
import sys
import warnings

VARIANTS = ("keep", "free")


def rss_mb() -> int:
    with open("/proc/self/status") as f:
        return int(f.read().split("VmRSS:")[1].split()[0]) // 1024


def child(n_cells: int, mesh_cache, solves: int, variant: str) -> dict:
    from footfe.analysis import Job, compile
    from footfe.solve.linear import LinearSolver
    from footfe.studies.scenarios import mri_experiment_model
    from scaling import cached_mesh  # the sibling benchmark's pickled meshes

    if variant == "keep":
        LinearSolver.__del__ = lambda self: None
    mesh = cached_mesh(n_cells, mesh_cache)
    after = []
    for _ in range(solves):
        problem = compile(mri_experiment_model(mesh, loads_N=(75.0,)))
        Job(problem).run()
        del problem
        gc.collect()
        ctypes.CDLL("libc.so.6").malloc_trim(0)
        after.append(rss_mb())
    growth = (after[-1] - after[0]) / max(len(after) - 1, 1)
    return {"variant": variant, "n_cells": int(mesh.n_cells), "rss_mb_after_each": after,
            "growth_mb_per_solve": growth}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-cells", type=int, default=4000)
    ap.add_argument("--mesh-cache", default=None, help="folder of pickled phantom meshes (benchmarks/scaling.py)")
    ap.add_argument("--solves", type=int, default=6)
    ap.add_argument("--child", choices=VARIANTS, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.solves < 2:
        ap.error(f"--solves must be at least 2, got {args.solves}")
    if args.mesh_cache is not None and not os.path.isdir(args.mesh_cache):
        ap.error(f"--mesh-cache {args.mesh_cache}: no such folder")
    warnings.simplefilter("ignore")
    if args.child:
        print(json.dumps(child(args.n_cells, args.mesh_cache, args.solves, args.child)), flush=True)
        return 0
    base = None
    for v in VARIANTS:
        cmd = [sys.executable, __file__, "--n-cells", str(args.n_cells), "--solves", str(args.solves), "--child", v]
        if args.mesh_cache:
            cmd += ["--mesh-cache", args.mesh_cache]
        r = json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout.strip().splitlines()[-1])
        base = r["growth_mb_per_solve"] if base is None else base
        r["ratio"] = r["growth_mb_per_solve"] / base if base else None
        print(json.dumps(r), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
