"""Benchmark: the MRI scenario with the plate's rounded rim (the default, ``Plate.edge_radius``
1 mm) against the sharp rim (``edge_radius=0``, the model before session 9) in the same
process, optionally with a Newton step cap (docs/solve.md, "The 40k plate"). Prints one
JSON line per variant: Newton iterations per level, CPU s, wall s, the peak plantar pressure
per level (MPa) and ``ratio`` = wall / the sharp rim's wall.

Usage::

    python benchmarks/plate_rim.py --n-cells 26000 --mesh-cache /work/bench7/meshes \\
        --variants sharp,rim,rim-cap
"""

from __future__ import annotations

import argparse
import json
import os
import time
import warnings
from dataclasses import replace

VARIANTS = ("sharp", "rim", "rim-cap")


def solve(mesh, variant: str) -> dict:
    from footfe.analysis import Job, compile
    from footfe.model import Plate
    from footfe.studies import mri_experiment_model

    model = mri_experiment_model(mesh)
    if variant == "sharp":
        model = replace(model, contacts=[replace(c, edge_radius=0.0) if isinstance(c, Plate) else c
                                         for c in model.contacts])
    options = {"max_step": 0.5} if variant == "rim-cap" else {}
    c0, t0 = time.process_time(), time.perf_counter()
    out = {"variant": variant, "load_before": os.getloadavg()[0]}
    try:
        res = Job(compile(model), options=options).run()
        out.update(ok=True, iterations=[s.summary.get("newton_iterations") for s in res.steps],
                   peak_pressure_MPa=[s.summary["contacts"]["plate"]["peak_pressure_MPa"] for s in res.steps])
    except Exception as exc:  # a variant that fails is reported, the others still run
        out.update(ok=False, error=f"{type(exc).__name__}: {exc}"[:400])
    out.update(cpu_s=time.process_time() - c0, wall_s=time.perf_counter() - t0)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-cells", type=int, default=4000)
    ap.add_argument("--mesh-cache", default=None, help="folder of pickled phantom meshes (benchmarks/scaling.py)")
    ap.add_argument("--variants", default="sharp,rim")
    args = ap.parse_args(argv)
    variants = [v.strip() for v in args.variants.split(",") if v.strip()]
    bad = sorted(set(variants) - set(VARIANTS))
    if bad:
        ap.error(f"unknown variants {bad} (known: {', '.join(VARIANTS)})")
    if args.mesh_cache is not None and not os.path.isdir(args.mesh_cache):
        ap.error(f"--mesh-cache {args.mesh_cache}: no such folder")
    warnings.simplefilter("ignore")
    from scaling import cached_mesh  # the sibling benchmark's pickled meshes

    mesh = cached_mesh(args.n_cells, args.mesh_cache)
    base = None
    for v in ["sharp"] + [v for v in variants if v != "sharp"]:
        r = solve(mesh, v)
        if v == "sharp":
            base = r["wall_s"]
        r["ratio"] = r["wall_s"] / base
        r["n_cells"] = int(mesh.n_cells)
        print(json.dumps(r), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
