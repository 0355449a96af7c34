"""Benchmark: cost growth of one scenario with the mesh size (issue 12: <= n^1.3).

Runs the MRI scenario (four plate levels, 75-300 N) or the barefoot gait instant on the
default phantom at several sizes (hexahedra, e.g. 4k, 26k, 40k, 100k), each point in its
own Python process so that its peak RSS is its own, and prints one JSON object: per
point the cells, dofs (all and free), Newton iterations, factorizations, symbolic
analyses, CPU seconds (``time.process_time``, all threads) and wall seconds of the solve
(mesh and compile timed apart), seconds per Newton iteration, peak RSS (MiB), and the
fitted exponents ``p`` of ``cost = c n^p`` (least squares in log-log over the points that
converged) for CPU and wall time over cells, CPU per iteration over free dofs, and RSS,
and the CPU exponent between each pair of neighbouring sizes.

A size is skipped (``"skipped"``, with the reason) when the memory the points so far
extrapolate to exceeds ``--max-rss-gb`` or the machine's available memory. Wall times on
a shared machine are noisy: the load average is recorded before and after each point.

Usage: python benchmarks/scaling.py [--scenario mri|barefoot] [--sizes 4000,26000,40000]
       [--max-rss-gb 16] [--mesh-cache DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
import warnings

SCENARIOS = ("mri", "barefoot")


def cached_mesh(n_cells: int, cache: str | None):
    """The default phantom at ``n_cells`` hexahedra, from ``cache`` (a folder of pickled
    meshes, made on first use) when given: meshing is not what is measured, and at 26k it
    costs minutes on a loaded machine."""
    from footfe.studies.scenarios import default_mesh

    if cache is None:
        return default_mesh(n_cells=n_cells)
    import pickle

    path = os.path.join(cache, f"phantom_{n_cells}.pkl")
    if os.path.exists(path):
        with open(path, "rb") as f:
            return pickle.load(f)
    mesh = default_mesh(n_cells=n_cells)
    os.makedirs(cache, exist_ok=True)
    with open(path + ".part", "wb") as f:
        pickle.dump(mesh, f)
    os.replace(path + ".part", path)
    return mesh


def _point(scenario: str, n_cells: int, cache: str | None = None) -> dict:
    """One size, in this process: mesh, compile, solve; what it cost."""
    warnings.simplefilter("ignore")
    from footfe.analysis import compile, run
    from footfe.studies import gait_instant_model, mri_experiment_model
    from footfe.studies.benchmark import peak_rss_mb
    out = {"scenario": scenario, "n_cells_requested": n_cells, "load_before": os.getloadavg()[0]}
    t0 = time.perf_counter()
    mesh = cached_mesh(n_cells, cache)
    out["mesh_s"] = time.perf_counter() - t0
    model = mri_experiment_model(mesh) if scenario == "mri" else gait_instant_model(mesh)
    t0 = time.perf_counter()
    problem = compile(model)
    out["compile_s"] = time.perf_counter() - t0
    import felupe as fem

    dof0, dof1 = fem.dof.partition(problem.field, problem.boundaries)
    out.update(n_cells=int(mesh.n_cells), n_points=int(mesh.n_points), n_dofs=int(dof0.size + dof1.size),
               n_free_dofs=int(dof1.size))
    c0, t0 = time.process_time(), time.perf_counter()
    try:
        res = run(problem, fields=False)
        out["converged"] = True
        out["newton_iterations"] = [int(r.summary["newton_iterations"]) for r in res.steps]
        out["increments"] = [int(r.summary["increments"]) for r in res.steps]
        tm = res.solver["timings"]
        out.update({k: tm.get(k) for k in ("n_factorize", "n_analysis", "n_solve", "n_vector", "n_matrix")})
        out["seconds"] = {k: tm.get(k) for k in ("factorize", "linear_solve", "assemble_vector", "assemble_matrix")}
        out["solver"] = res.solver["linear_solver"]
        if scenario == "mri":  # the converged state, to compare runs of the same size
            plate = problem.points["plate"]
            out["plate_travel_mm"] = [float(r.u[plate, 2]) for r in res.steps]
            out["peak_plantar_pressure_MPa"] = [r.summary["contacts"]["plate"]["peak_pressure_MPa"] for r in res.steps]
    except Exception as exc:  # a failed solve is a result too
        out["converged"] = False
        out["error"] = f"{type(exc).__name__}: {exc}"[:500]
    out["cpu_s"] = time.process_time() - c0
    out["wall_s"] = time.perf_counter() - t0
    if out["converged"]:
        n = sum(out["newton_iterations"])
        out["cpu_s_per_iteration"] = out["cpu_s"] / n
        out["wall_s_per_iteration"] = out["wall_s"] / n
    out["peak_rss_MB"] = peak_rss_mb()
    out["load_after"] = os.getloadavg()[0]
    return out


def _available_mb() -> float:
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float("inf")


def _fits(points: list) -> dict:
    from footfe.studies.benchmark import growth_exponent

    ok = [p for p in points if p.get("converged")]
    if len(ok) < 2:
        return {}
    cells = [p["n_cells"] for p in ok]
    return {
        "cpu_over_cells": growth_exponent(cells, [p["cpu_s"] for p in ok]),
        "wall_over_cells": growth_exponent(cells, [p["wall_s"] for p in ok]),
        "cpu_per_iteration_over_free_dofs": growth_exponent([p["n_free_dofs"] for p in ok],
                                                            [p["cpu_s_per_iteration"] for p in ok]),
        "iterations_over_cells": growth_exponent(cells, [sum(p["newton_iterations"]) for p in ok]),
        "peak_rss_over_cells": growth_exponent(cells, [p["peak_rss_MB"] for p in ok]),
        # the fit over three or more points hides a bend: the exponent of each neighbouring pair
        "cpu_over_cells_between_points": [
            {"cells": [a["n_cells"], b["n_cells"]], "exponent": growth_exponent([a["n_cells"], b["n_cells"]],
                                                                               [a["cpu_s"], b["cpu_s"]])}
            for a, b in zip(ok, ok[1:])],
    }


def _rss_guess(points: list, n_cells: int) -> float | None:
    """Peak RSS (MiB) at ``n_cells`` extrapolated from the points so far (None: too few)."""
    from footfe.studies.benchmark import growth_exponent

    ok = [p for p in points if "peak_rss_MB" in p]
    if not ok:
        return None
    last = max(ok, key=lambda p: p["n_cells"])
    if len(ok) < 2:
        return last["peak_rss_MB"] * (n_cells / last["n_cells"])
    e = growth_exponent([p["n_cells"] for p in ok], [p["peak_rss_MB"] for p in ok])
    return last["peak_rss_MB"] * (n_cells / last["n_cells"]) ** max(e, 1.0)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", choices=SCENARIOS, default="mri")
    p.add_argument("--sizes", default="4000,26000", help="hexahedra per point, comma separated")
    p.add_argument("--max-rss-gb", type=float, default=16.0, help="skip sizes expected to need more")
    p.add_argument("--mesh-cache", default=None, help="folder of pickled phantom meshes (made on first use)")
    p.add_argument("--point", action="store_true", help=argparse.SUPPRESS)  # one size, in this process
    args = p.parse_args(argv)
    try:
        sizes = [int(float(s)) for s in args.sizes.split(",")]
    except ValueError:
        p.error(f"--sizes must be comma-separated numbers of hexahedra, got {args.sizes!r}")
    if not sizes or any(s < 100 for s in sizes):
        p.error("--sizes: every size must be at least 100 hexahedra")
    if args.point:
        print(json.dumps(_point(args.scenario, sizes[0], args.mesh_cache)))
        return 0
    points = []
    for n in sorted(sizes):
        guess = _rss_guess(points, n)
        limit = min(args.max_rss_gb * 1024.0, _available_mb())
        if guess is not None and guess > limit:
            points.append({"n_cells_requested": n, "skipped": f"expected peak RSS {guess:.0f} MiB > {limit:.0f} MiB"})
            continue
        cmd = [sys.executable, __file__, "--point", "--scenario", args.scenario, "--sizes", str(n)]
        proc = subprocess.run(cmd + (["--mesh-cache", args.mesh_cache] if args.mesh_cache else []),
                              capture_output=True, text=True)
        lines = proc.stdout.strip().splitlines()
        if proc.returncode != 0 or not lines:
            points.append({"n_cells_requested": n, "converged": False,
                           "error": (proc.stderr.strip().splitlines() or ["no output"])[-1][:500]})
        else:
            points.append(json.loads(lines[-1]))
        print(json.dumps(points[-1]), file=sys.stderr, flush=True)  # progress
    out = {"benchmark": "scaling", "scenario": args.scenario, "points": points, "exponents": _fits(points)}
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
