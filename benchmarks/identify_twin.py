"""Benchmark: the identification twin experiment on the phantom (footfe.studies.twin),
each method from each start, the study's optimiser as the baseline in the same run.
Prints one JSON object: E at the truth, and per method and start the FE solves, evaluations, wall time (s),
E start -> end, improvement %, parameter errors (% of the truth) and the verdict.

With ``--bones free``, ``pose_errors`` per level: the registered poses against the truth
run's own (largest node error mm, rotation error deg, the bones where they peak, the largest
truth motion ``moved_mm``); ``truth_fit_max_du_mm`` per level: the posed forward model at
the truth against the truth run, largest nodal difference (mm).

E at the truth comes with the linearised shift of the optimum it implies: one Gauss-Newton
step in ln p from the truth on its own residual floor, where an identification from any
start should end if the floor is the only error (``footfe.inverse.identifiability.floor_shift``):
``floor_shift_pct`` in % of the truth, "unbounded" where the step leaves a factor 2 or the
parameter lies in a flat direction; ``floor_shift_log`` the undamped step in ln p;
``floor_shift_limited_pct`` the step damped to length ln 2 (the direction the floor pulls).

Per run, the method's own bias at its end point (``footfe.inverse.bias``: the experiment
simulated at the estimate with the twin's rendering, one Gauss-Newton step on it):
``bias_pct`` (% of the end point), ``bias_corrected_error_pct`` (the end point less its
bias, against the truth), and ``determined`` needs interval and bias within ``--rel-tol``
(the verdict lists the parameters held back by their bias alone). Gauss-Newton and L-BFGS
runs only; ``--no-bias`` skips it (one image rendering per start).

Usage: python benchmarks/identify_twin.py [--quick] [--element-size 4] [--levels 75,150,225,300]
       [--tissues skin,fat,muscle] [--starts mean] [--methods gauss-newton,study]
       [--noise SNR] [--images recoloured|raw] [--spacing 1] [--interpolation 1|3] [--grid-warp]
       [--bent-bones] [--rel-tol 0.1] [--no-bias] [--n-cells 26000 --mesh-cache DIR]
       [--field-spacing 1] [--spline-inverse cubic|trilinear]
--quick: element size 8 mm, levels 75,150 N, fat only, study method without coordinate sweeps.
--spline-inverse trilinear --field-spacing 2: the session 7-9 images (docs/inverse.md, session 10).
--noise SNR: Rician noise (sigma = fat intensity / SNR) on every scan; --images raw: the
synthetic raw T1 instead of the recoloured segmentation.
"""

from __future__ import annotations

import argparse
import json
import os
import time
import warnings


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true")
    p.add_argument("--element-size", type=float, default=4.0)
    p.add_argument("--n-cells", type=int, default=None,
                   help="the phantom at this many hexahedra, from --mesh-cache (instead of --element-size)")
    p.add_argument("--mesh-cache", default=None, help="folder of pickled phantom meshes (benchmarks/scaling.py)")
    p.add_argument("--levels", default="75,150,225,300")
    p.add_argument("--tissues", default="skin,fat,muscle")
    p.add_argument("--starts", default="mean")
    p.add_argument("--methods", default="gauss-newton,study")
    p.add_argument("--max-evaluations", type=int, default=150)
    p.add_argument("--truth-only", action="store_true", help="only set up and report E at the truth")
    p.add_argument("--smooth-mm", type=float, default=None, help="Gaussian sigma of the objective image (mm)")
    p.add_argument("--fov-margin", type=float, default=None, help="air around the phantom in the images (mm)")
    p.add_argument("--noise", type=float, default=None, metavar="SNR", help="Rician noise at this SNR on every scan")
    p.add_argument("--images", choices=("recoloured", "raw"), default="recoloured", help="objective image")
    p.add_argument("--spacing", type=float, default=1.0, help="image voxel size (mm)")
    p.add_argument("--seed", type=int, default=0, help="seed of the noise")
    p.add_argument("--store", default=None, help="SQLite store of the evaluations (a rerun replays them)")
    p.add_argument("--options", default=None, help="optimiser options as JSON, e.g. '{\"ftol\": 1e-10}'")
    p.add_argument("--trace", action="store_true", help="one line per evaluation on stderr (E, Newton iterations, CPU)")
    p.add_argument("--interpolation", type=int, choices=(1, 3), default=3,
                   help="render and read the images trilinearly (1, the session-5 recipe) or by cubic B-spline (3)")
    p.add_argument("--grid-warp", action="store_true",
                   help="pre-images on the spline's grid copy only (the session-5 recipe), not through the spline")
    p.add_argument("--field-spacing", type=float, default=1.0, help="the loaded images' spline copy (mm)")
    p.add_argument("--spline-inverse", choices=("cubic", "trilinear"), default="cubic",
                   help="pre-images: the cubic copy, refined on the spline where a two-grid estimate flags it (cubic), "
                        "or iterated on the spline wherever the trilinear copy is off (trilinear; with --field-spacing 2: "
                        "the session 7-9 images)")
    p.add_argument("--bones", choices=("rest", "free"), default="rest",
                   help="the truth run's bones: at rest, or free on the joint chain (poses registered either way)")
    p.add_argument("--bent-bones", action="store_true",
                   help="the imaged bones moved by the spline only (the session-7 images), not exactly rigidly")
    p.add_argument("--rel-tol", type=float, default=None,
                   help="determined: interval (and bias) within this fraction of the value (default 0.1)")
    p.add_argument("--no-bias", action="store_true", help="do not estimate the method's bias at the end points")
    args = p.parse_args(argv)
    if args.rel_tol is not None and not 0 < args.rel_tol < 1:
        p.error("--rel-tol: a fraction between 0 and 1")
    try:
        extra = json.loads(args.options) if args.options else {}
    except json.JSONDecodeError as exc:
        p.error(f"--options: not JSON ({exc})")
    if not args.field_spacing > 0:
        p.error("--field-spacing: a grid spacing in mm, > 0")
    if args.noise is not None and not args.noise > 0:
        p.error("--noise: the SNR must be > 0")
    if (args.n_cells is None) != (args.mesh_cache is None):
        p.error("--n-cells and --mesh-cache go together")
    if args.mesh_cache is not None and not os.path.isdir(args.mesh_cache):
        p.error(f"--mesh-cache {args.mesh_cache}: no such folder")
    if args.quick:
        args.element_size, args.levels, args.tissues = 8.0, "75,150", "fat"
    warnings.simplefilter("ignore")

    import sys

    import numpy as np

    from footfe.inverse import EvaluationStore, FEObjective, fingerprint, identify
    from footfe.inverse.identify import DETERMINED_REL
    from footfe.inverse.identifiability import floor_shift
    from footfe.studies.benchmark import peak_rss_mb
    from footfe.studies.twin import FOV_MARGIN_MM, SMOOTH_MM, phantom_twin, pose_errors, twin_method_bias

    t0, c0 = time.perf_counter(), time.process_time()

    def log(text):  # the setup's progress, with wall and CPU time since the start
        if args.trace:
            print(f"setup {time.perf_counter() - t0:.1f} s wall / {time.process_time() - c0:.1f} s CPU: {text}",
                  file=sys.stderr, flush=True)

    smooth = SMOOTH_MM if args.smooth_mm is None else args.smooth_mm
    margin = FOV_MARGIN_MM if args.fov_margin is None else args.fov_margin
    kind = "t1" if args.images == "raw" else "recoloured"
    mesh = None
    if args.mesh_cache is not None:
        from scaling import cached_mesh  # the sibling benchmark's pickled meshes

        mesh = cached_mesh(args.n_cells, args.mesh_cache)
    tw = phantom_twin(args.element_size, [float(f) for f in args.levels.split(",")], args.tissues.split(","),
                      spacing=args.spacing, fov_margin=margin, smooth_mm=smooth, kind=kind, snr=args.noise,
                      seed=args.seed, bones="free" if args.bones == "free" else "poses",
                      interpolation=args.interpolation, exact_spline=not args.grid_warp,
                      rigid_regions=not args.bent_bones, log=log, mesh=mesh, field_spacing=args.field_spacing,
                      spline_inverse=args.spline_inverse)
    out = {"benchmark": "identify_twin", "quick": args.quick, "element_size_mm": None if mesh is not None else args.element_size,
           "n_cells_requested": args.n_cells,
           "n_points": int(len(tw.mesh.points)), "n_cells": int(len(tw.mesh.cells)), "levels_N": args.levels,
           "parameters": list(tw.space.names), "truth": tw.truth.tolist(), "smooth_mm": smooth, "fov_margin_mm": margin,
           "images": args.images, "snr": args.noise, "spacing_mm": args.spacing, "bones": args.bones,
           "setup_s": round(time.perf_counter() - t0, 1), "setup_cpu_s": round(time.process_time() - c0, 1),
           "interpolation": args.interpolation, "grid_warp": args.grid_warp, "bent_bones": args.bent_bones,
           "field_spacing_mm": args.field_spacing, "spline_inverse": args.spline_inverse,
           "truth_solve_s": round(tw.truth_wall_s, 1), "runs": []}
    rel_tol = DETERMINED_REL if args.rel_tol is None else args.rel_tol
    out["rel_tol"] = rel_tol
    bias = None if args.no_bias else twin_method_bias(
        tw.mesh, spacing=args.spacing, fov_margin=margin, smooth_mm=smooth, kind=kind,
        interpolation=args.interpolation, exact_spline=not args.grid_warp, rigid_regions=not args.bent_bones,
        field_spacing=args.field_spacing, spline_inverse=args.spline_inverse)
    # E of the identification model at the truth (registered poses): the floor an unbiased
    # objective would reach; an E below it means the objective's minimum lies elsewhere
    fe = FEObjective(tw.forward, tw.objective)
    at_truth = fe(tw.truth)
    out["E_truth"] = at_truth.energy if at_truth.ok else None
    if tw.truth_poses is not None:  # the registered free poses against the truth run's own
        out["pose_errors"] = [{k: round(v, 4) if isinstance(v, float) else v for k, v in row.items()}
                              for row in pose_errors(tw.mesh, tw.poses, tw.truth_poses)]
    if at_truth.ok and tw.truth_u is not None:  # the posed forward model at the truth vs the truth run, node by node
        n = len(tw.mesh.points)
        out["truth_fit_max_du_mm"] = [round(float(np.linalg.norm(u[:n] - t, axis=1).max()), 4)
                                      for u, t in zip(tw.forward.history[-1].u, tw.truth_u)]
    if at_truth.ok:
        used = at_truth.used
        shift = floor_shift(at_truth.jacobian[used], at_truth.r[used], tw.truth, names=list(tw.space.names)).to_json()
        out["floor_shift_pct"], out["floor_shift_log"] = shift["pct"], shift["log_step"]
        out["floor_shift_limited_pct"] = shift["limited_pct"]
    tw.forward.history.clear()
    for method in [] if args.truth_only else args.methods.split(","):
        options = {**({"max_sweeps": 0} if (method == "study" and args.quick) else {}), **extra}
        newton: dict = {}  # Newton iterations of every solve, per start (cached evaluations: none)
        c1 = time.process_time()

        def progress(label, pt, newton=newton, c1=c1, method=method):
            if not pt.cached:
                newton.setdefault(label, []).append(pt.iterations)
            if args.trace:
                print(f"{method} {label}: E {pt.energy} cached {pt.cached} newton {pt.iterations} "
                      f"cpu {time.process_time() - c1:.1f} p {pt.p.tolist()}", file=sys.stderr, flush=True)

        twin_args = ("element_size", "n_cells", "levels", "tissues", "smooth_mm", "fov_margin", "noise", "images", "spacing",
                     "seed", "bones", "bent_bones", "field_spacing", "spline_inverse")  # what makes the twin: a rerun with other options replays its solves
        key = fingerprint("identify_twin", {k: getattr(args, k) for k in twin_args})
        store = EvaluationStore(args.store, key, list(tw.space.names)) if args.store else None
        res = identify(tw.forward, tw.objective, tw.space, method=method, start=args.starts.split(","),
                       max_evaluations=args.max_evaluations, options=options, progress=progress, store=store,
                       bias=bias if method != "study" else None, rel_tol=rel_tol)
        if store is not None:
            store.close()
        cpu = time.process_time() - c1
        for s in res.starts:
            its = newton.get(s.start, [])
            out["runs"].append({
                "method": method, "start": s.start, "solves": s.solves, "evaluations": s.evaluations,
                "failed_solves": s.failed, "wall_s": round(s.wall_s, 1), "cpu_s_all_starts": round(cpu, 1),
                "newton_iterations": sum(its), "newton_per_solve": its, "E_start": s.energy0, "E_end": s.energy,
                "improvement_pct": round(s.improvement_pct, 3),
                "final": dict(zip(tw.space.names, s.p.tolist())),
                "error_pct": dict(zip(tw.space.names, [round(100 * (v / t - 1), 3) for v, t in zip(s.p, tw.truth)])),
                "determined": None if s.determined is None else dict(zip(tw.space.names, map(bool, s.determined))),
                "interval_95": None if s.interval is None else dict(zip(tw.space.names, s.interval.tolist())),
                "truth_in_interval": None if s.interval is None else dict(zip(tw.space.names, [
                    bool(a <= t <= b) for (a, b), t in zip(s.interval, tw.truth)])),
                "message": s.message, "verdict": s.verdict})
            if s.bias is not None:
                run = out["runs"][-1]
                run["bias_pct"] = {n: round(100 * float(b), 3) if np.isfinite(b) else "unbounded"
                                   for n, b in zip(tw.space.names, s.bias)}
                corrected = s.p / (1.0 + np.where(np.isfinite(s.bias), s.bias, np.nan))
                run["bias_corrected_error_pct"] = {n: round(100 * (c / t - 1), 3) if np.isfinite(c) else None
                                                   for n, c, t in zip(tw.space.names, corrected, tw.truth)}
    out["peak_rss_mb"] = peak_rss_mb()
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
