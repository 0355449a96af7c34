"""Benchmark: wall time and solves per study (issue 11's performance targets), one JSON document.

Studies (``--studies``, default all three):

* ``gait_instant`` -- one solve of scenario B (barefoot) on the phantom;
* ``sensitivity`` -- Table 4.3 (base + 4 cases, :mod:`footfe.studies.sensitivity`), run
  twice in this process: the cases serial, then on ``--workers`` local processes; the
  JSON gives both walls, ``speedup = serial / processes`` and the largest relative
  difference between the two runs' variables (the executors must agree to round-off);
* ``plane_strain`` -- the 2D study of ray 2 (:func:`footfe.studies.density_study`) at
  ``--densities`` (default 1160, 3633; ``--full``: the study's three and a finer one);
* ``bone_config`` -- the Table 4.2 search (:func:`footfe.studies.bone_config.fit_bone_config`)
  on a twin: mask peaks of the phantom at known angles (:data:`TWIN_DEG`, every joint the
  mesh has, or ``--joints``), searched from the mesh's pose with the probes on
  ``--workers`` processes; solves, Newton iterations, factorizations, CPU of all solves
  (whichever process ran them), wall, finite-difference sweeps and rank-one updates, and
  the largest angle error;
* ``foam_case`` -- Table 4.5's cases (:func:`footfe.studies.cases.compare_cases`): barefoot
  and the flat Poron mat on ``--workers`` processes (``--foam-moments``: then the mat with
  the joints moment-controlled at the barefoot moments); wall, Newton iterations per case and the
  peak pressure's change;
* ``bone_config_solves`` -- the unit costs of that search, for meshes where the search
  itself takes too long: one cold base solve at the mesh's pose under the search's
  conditions (frictionless, vertical GRF, :data:`~footfe.studies.bone_config.SEARCH_OPTIONS`),
  one warm probe (the first joint + ``--step`` deg, from that base) and two warm trial
  steps (every joint +1 deg; the twin's angles, 1-3 deg per joint); each says whether its
  warm start fell back to a cold solve (``cold_fallback``); ``extrapolated_search``
  multiplies them by the solve counts of a search (``--search-counts BASES,PROBES``, or
  those of ``bone_config`` in the same run): trial steps at the cold base's cost (the
  search solves a trial step farther than ``WARM_TRIAL_DEG`` cold), probes at the probe's,
  the probes divided over
  ``--workers``. It is an extrapolation, and says so.

Each study also has ``ratio = wall / baseline``, the baseline measured in this process
at the start: one assembly + factorisation of the undeformed gait-instant tangent
(:func:`footfe.studies.benchmark.baseline_tangent_seconds`, fastest of three), which
varies far less with the other users' load than the wall time. The issue's targets at
~26k cells (on its machine): sensitivity <= 15 min in parallel, the 2D study <= 2 min.

Usage::

    python benchmarks/studies.py                      # ~4k cells (element size 4 mm)
    python benchmarks/studies.py --full               # ~26k cells, 2D at the study's densities
    python benchmarks/studies.py --studies sensitivity --workers 4
    python benchmarks/studies.py --studies bone_config,bone_config_solves --element-size 6
    python benchmarks/studies.py --studies bone_config_solves --n-cells 26000 \
        --mesh-cache /work/bench7/meshes --search-counts 12,40   # the 26k unit costs
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import warnings

#: The issue's targets at ~26k cells, s.
TARGETS_S = {"sensitivity": 15 * 60.0, "plane_strain": 120.0, "bone_config": 30 * 60.0,
             "bone_config_solves": 30 * 60.0, "foam_case": 10 * 60.0}

#: Twin angles (deg) of the bone-configuration benchmark: every ray stays loaded (a lifted
#: ray leaves its angles undetermined, docs/bone_config.md).
TWIN_DEG = {"TMT1": -1.5, "MTP1": -3.0, "TMT2": 2.0, "TMT3": -2.0, "TMT4": 1.5, "TMT5": 1.0,
            "MTP2": -1.0, "MTP3": 1.0, "MTP4": -1.0, "MTP5": 1.0}

STUDIES = ("gait_instant", "sensitivity", "plane_strain", "bone_config", "bone_config_solves", "foam_case")


def _gait_instant(mesh) -> dict:
    from footfe.analysis import run
    from footfe.studies import gait_instant_model

    t0 = time.perf_counter()
    res = run(gait_instant_model(mesh))
    s = res.steps[-1].summary
    return {"wall_s": time.perf_counter() - t0, "solves": 1, "newton_iterations": s["newton_iterations"],
            "peak_pressure_MPa": s["contacts"]["floor"]["peak_pressure_MPa"]}


def _foam_case(mesh, workers: int, moments: bool, reselect: bool = False) -> dict:
    """Table 4.5's comparison: barefoot and the flat 12.7 mm Poron mat (printed set) under
    the same GRF and joint angles (:func:`footfe.studies.cases.compare_cases`) on
    ``workers`` processes; with ``moments`` also the mat with the joints moment-controlled
    at the barefoot moments; ``reselect``: ``FoamMat(reselect=True)``."""
    from footfe.model import FoamMat
    from footfe.studies import gait_instant_model
    from footfe.studies.cases import MOMENTS_SUFFIX, compare_cases
    from footfe.studies.sensitivity_result import PRESSURE

    barefoot = gait_instant_model(mesh)
    models = {"barefoot": barefoot, "mat": gait_instant_model(mesh, mat=FoamMat(reselect=reselect), build_mesh=False)}
    t0, c0 = time.perf_counter(), time.process_time()
    cmp = compare_cases(models, executor="processes" if workers > 1 else "serial",
                        workers=workers if workers > 1 else None, moment_controlled=("mat",) if moments else ())
    cases = {c["case"]: c for c in cmp.cases}
    return {"wall_s": time.perf_counter() - t0, "cpu_s_this_process": time.process_time() - c0,
            "solves": len(cases), "workers": workers,
            "newton_iterations": {n: c.get("newton_iterations") for n, c in cases.items()},
            "increments": {n: c.get("increments") for n, c in cases.items()},
            "peak_pressure_MPa": {n: cmp.value(n, PRESSURE) for n in cases},
            "peak_pressure_change_pct": {n: cmp.change(n, PRESSURE) for n in cases if n != "barefoot"},
            "moments_case": "mat" + MOMENTS_SUFFIX if moments else None, "mat_reselect": reselect}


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


def _bone_setup(mesh, joints):
    from footfe.studies.bone_config import make_setup

    return make_setup(mesh, joints=None if joints is None else tuple(joints))


def _bone_config(mesh, joints, workers: int, step: float, jacobian: str, max_iterations: int,
                 warm_trial_deg: float) -> dict:
    import numpy as np

    from footfe.analysis.executor import make_executor
    from footfe.studies.bone_config import fit_bone_config, solve_angles

    setup = _bone_setup(mesh, joints)
    truth = np.array([TWIN_DEG[j] for j in setup.joints])
    twin = solve_angles((setup, np.radians(truth), None, False))
    if not twin.ok:
        raise RuntimeError(f"the twin does not solve: {twin.reason}")
    t0 = time.perf_counter()
    with make_executor("processes" if workers > 1 else "serial", workers=workers if workers > 1 else None) as ex:
        res = fit_bone_config(setup, twin.peaks_kpa, executor=ex, step_deg=step, jacobian=jacobian,
                              max_iterations=max_iterations, final=False, warm_trial_deg=warm_trial_deg,
                              log=lambda text: print(f"[{time.strftime('%H:%M:%S')}] {text}", file=sys.stderr,
                                                     flush=True))
    probes = res.fd_sweeps * len(setup.joints)
    return {"wall_s": time.perf_counter() - t0, "solves": res.solves, "bases": res.solves - probes, "probes": probes,
            "newton_iterations": res.newton_iterations, "factorizations": res.factorizations,
            "cpu_s_solves": res.cpu_s, "fd_sweeps": res.fd_sweeps, "broyden_updates": res.broyden_updates,
            "restarts": res.restarts, "joints": list(setup.joints), "truth_deg": truth.tolist(), "angles_deg": res.angles_deg.tolist(),
            "max_angle_error_deg": float(np.abs(res.angles_deg - truth).max()), "rms_kPa": res.rms,
            "identifiability": {k: res.identifiability.to_dict()[k] for k in ("noise_kPa", "half_width_deg",
                                                                               "determined")},
            "workers": workers, "step_deg": step, "jacobian": jacobian, "warm_trial_deg": warm_trial_deg,
            "message": res.message}


def _bone_config_solves(mesh, joints, step: float, workers: int, counts) -> dict:
    import numpy as np

    from footfe.studies.bone_config import solve_angles

    setup = _bone_setup(mesh, joints)
    n = len(setup.joints)

    def one(angles, warm):
        c0, t0 = time.process_time(), time.perf_counter()
        o = solve_angles((setup, np.radians(angles), warm, False))
        if not o.ok:
            raise RuntimeError(f"solve at {list(angles)} deg failed: {o.reason}")
        return o, {"wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0, "newton_iterations": o.newton,
                   "factorizations": o.factorizations, "cold_fallback": o.cold_fallback}

    base, cold = one(np.zeros(n), None)
    _, probe = one(step * np.eye(n)[0], base.u)
    _, trial = one(np.ones(n), base.u)
    # a trial step of 1-3 deg per joint, as the search's first (the twin's angles)
    _, twin = one(np.array([TWIN_DEG[j] for j in setup.joints]), base.u)
    out = {"joints": list(setup.joints), "cold_base": cold, "warm_probe": probe, "warm_trial": trial,
           "warm_trial_twin": twin, "wall_s": cold["wall_s"] + probe["wall_s"] + trial["wall_s"] + twin["wall_s"],
           "solves": 4, "step_deg": step}
    if counts is not None:
        bases, probes = counts
        # the search solves a trial step farther than WARM_TRIAL_DEG cold (nearer ones are
        # cheaper continuations): every trial at the cold base's cost
        trial = cold
        est = bases * trial["wall_s"] + probes * probe["wall_s"] / max(workers, 1)
        out["extrapolated_search"] = {
            "what": "an extrapolation, not a measured search: bases x the cold base's wall (a trial step farther "
                    "than WARM_TRIAL_DEG is solved cold, a nearer one costs less) + probes x the warm probe's wall / "
                    "workers",
            "bases": bases, "probes": probes, "workers": workers, "wall_s": est,
            "cpu_s": bases * trial["cpu_s"] + probes * probe["cpu_s"]}
    return out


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
    ap.add_argument("--n-cells", type=int, default=None, help="phantom hexahedra (instead of --element-size)")
    ap.add_argument("--mesh-cache", default=None, help="folder of pickled phantom meshes (benchmarks/scaling.py)")
    ap.add_argument("--joints", default=None, help="bone_config: joints searched (default every joint of the mesh)")
    ap.add_argument("--step", type=float, default=None, help="bone_config: finite-difference step, deg")
    ap.add_argument("--jacobian", default="fd", help="bone_config: fd or broyden")
    ap.add_argument("--max-iterations", type=int, default=15, help="bone_config: trial steps at most")
    ap.add_argument("--warm-trial-deg", type=float, default=None,
                    help="bone_config: a trial step moving no angle farther continues from the last base, deg "
                         "(default WARM_TRIAL_DEG; inf: always)")
    ap.add_argument("--foam-moments", action="store_true",
                    help="foam_case: also the mat with the joints at the barefoot moments")
    ap.add_argument("--mat-reselect", action="store_true",
                    help="foam_case: the mat contact re-selects before accepting an increment")
    ap.add_argument("--search-counts", default=None, help="bone_config_solves: BASES,PROBES of a search to extrapolate")
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    studies = [s.strip() for s in args.studies.split(",") if s.strip()]
    unknown = set(studies) - set(STUDIES)
    if unknown:
        ap.error(f"unknown studies: {', '.join(sorted(unknown))} (known: {', '.join(STUDIES)})")
    if args.mesh_cache is not None and not os.path.isdir(args.mesh_cache):
        ap.error(f"--mesh-cache {args.mesh_cache}: no such folder")
    if args.mesh_cache is not None and args.n_cells is None and not args.full:
        ap.error("--mesh-cache needs --n-cells (or --full: 26000)")
    try:
        counts = None if args.search_counts is None else tuple(int(v) for v in args.search_counts.split(","))
    except ValueError:
        counts = ()
    if counts is not None and (len(counts) != 2 or min(counts) < 0):
        ap.error("--search-counts must be BASES,PROBES (two whole numbers >= 0)")
    from footfe.studies.bone_config import JACOBIANS

    if args.jacobian not in JACOBIANS:
        ap.error(f"--jacobian must be one of {', '.join(JACOBIANS)}")
    from footfe.studies.bone_config import WARM_TRIAL_DEG

    if args.warm_trial_deg is None:
        args.warm_trial_deg = WARM_TRIAL_DEG
    elif not args.warm_trial_deg >= 0:
        ap.error("--warm-trial-deg must be >= 0 deg (inf: every trial step continues)")
    joints = None if args.joints is None else [j.strip() for j in args.joints.split(",") if j.strip()]
    size = args.element_size if args.element_size is not None else (None if args.full else 4.0)
    densities = ([int(c) for c in args.densities.split(",")] if args.densities
                 else list(DENSITIES) if args.full else [1160, 3633])
    t_all, c_all = time.perf_counter(), time.process_time()
    n_cells = args.n_cells if args.n_cells is not None else 26_000
    if args.mesh_cache is not None:
        from scaling import cached_mesh  # the sibling benchmark's pickled meshes

        t0, size = time.perf_counter(), None
        mesh = cached_mesh(n_cells, args.mesh_cache)
        t_mesh = time.perf_counter() - t0
    else:
        mesh, t_mesh = mesh_for(argparse.Namespace(element_size=None if args.n_cells else size, n_cells=n_cells))
    from footfe.studies.bone_config import fit_bone_config

    step = args.step if args.step is not None else fit_bone_config.__kwdefaults__["step_deg"]
    base = min(baseline_tangent_seconds(compile(gait_instant_model(mesh))) for _ in range(3))
    doc = {"benchmark": "studies", "n_cells": int(mesh.n_cells), "element_size_mm": size, "mesh_s": t_mesh,
           "baseline_s": base, "studies": {}}
    for name in studies:
        try:
            r = {"gait_instant": lambda: _gait_instant(mesh), "sensitivity": lambda: _sensitivity(mesh, args.workers),
                 "plane_strain": lambda: _plane_strain(densities),
                 "foam_case": lambda: _foam_case(mesh, args.workers, args.foam_moments, args.mat_reselect),
                 "bone_config": lambda: _bone_config(mesh, joints, args.workers, step, args.jacobian,
                                                     args.max_iterations, args.warm_trial_deg),
                 "bone_config_solves": lambda: _bone_config_solves(
                     mesh, joints, step, args.workers,
                     counts if counts is not None else ((doc["studies"]["bone_config"]["bases"],
                                                         doc["studies"]["bone_config"]["probes"])
                                                        if "bases" in doc["studies"].get("bone_config", {}) else None)),
                 }[name]()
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
