"""The same scenario :class:`~footfe.model.spec.Model` solved by footfe and by CalculiX,
reduced to the same per-level quantities (units mm, N, MPa, s).

Per load level (one dict each): ``plate_travel_mm`` (the plate reference point's
upward displacement), ``plate_force_N`` (normal contact force on the plate),
``cast_force_N`` (on the cast, if any), ``peak_pressure_MPa`` (largest nodal plantar
pressure on the plate: nodal force over tributary area in footfe, the node-to-face
contact stress ``CSTR`` times the node's share of the slave surface, over its share of
the whole plantar surface in CalculiX: ccx's spring area of a node on the edge of the
slave surface counts only the slave facets, footfe's the plantar facets; with surface-to-
surface contact the largest face pressure ccx prints) and ``u`` (the displacements of the model mesh's
nodes, mm). :func:`differences` compares two such lists.
"""

from __future__ import annotations

import time

import numpy as np

from ..mesh.topology import all_facets, facet_keys
from ..solve.items import tributary_areas
from ..model.spec import Cast, Plate
from .calculix import run_ccx
from .inp import export_model

__all__ = ["footfe_levels", "ccx_levels", "differences"]


def footfe_levels(model, workdir=None, **solver_kwargs) -> tuple[list[dict], float]:
    """Solve ``model`` (a Model, or the Problem compiled from one, which
    :func:`ccx_levels` can reuse) with footfe (:func:`footfe.analysis.compile` and
    :func:`footfe.analysis.run`); per-level results and the wall time (s, compile
    included unless a Problem is given)."""
    from ..analysis import Problem, compile, run

    t0 = time.perf_counter()
    problem = model if isinstance(model, Problem) else compile(model)
    model = problem.model
    res = run(problem, out_dir=workdir, **solver_kwargs)
    wall = time.perf_counter() - t0
    n0 = model.mesh.n_points
    plate = next((c for c in model.contacts if isinstance(c, Plate)), None)
    cast = next((c for c in model.contacts if isinstance(c, Cast)), None)
    levels = []
    for rec in res.steps:
        s, u = rec.summary, rec.u
        lv = {"name": s["name"], "u": u[:n0]}
        if plate is not None:
            lv["plate_travel_mm"] = float(u[problem.points[plate.name], 2])
            lv["plate_force_N"] = float(s["contacts"][plate.name]["normal_force_N"])
            lv["peak_pressure_MPa"] = float(s["contacts"][plate.name]["peak_pressure_MPa"])
        if cast is not None:
            lv["cast_force_N"] = float(s["contacts"][cast.name]["normal_force_N"])
        levels.append(lv)
    return levels, wall


def ccx_levels(model, workdir, threads: int = 1, **export_kwargs):
    """Export ``model`` in the CalculiX dialect, run ccx in ``workdir``; per-level
    results, the :class:`~footfe.export.calculix.CalculixResult` and the deck.
    ``export_kwargs`` go to :func:`~footfe.export.inp.export_model` (``problem=``: the
    model's compiled Problem, e.g. the one :func:`footfe_levels` solved, spares a compile)."""
    deck = export_model(model, "calculix", **export_kwargs)
    res = run_ccx(deck, workdir, threads=threads)
    plate = next((c for c in model.contacts if isinstance(c, Plate)), None)
    cast = next((c for c in model.contacts if isinstance(c, Cast)), None)
    levels = []
    for k, spec in enumerate(model.steps, start=1):
        lv = {"name": spec.name, "u": res.displacement_field(model.mesh.n_points, time=float(k))}
        if plate is not None:
            ref = f"N_{plate.name.upper()}_REF"
            # only what ccx computed: the controlled quantity (the CLOAD under force control,
            # the prescribed travel under displacement control) would compare with itself
            if plate.control == "force":
                lv["plate_travel_mm"] = float(res.table("displacements", ref, k)[0, 3])
            else:
                lv["plate_force_N"] = float(res.table("forces", ref, k)[0, 3])
            cstr = res.table("contact stress", "contact", k)
            if cstr.shape[1] == 5:  # surface to surface: rows (element, face, p, t1, t2)
                mine = np.isin(cstr[:, 0].astype(int), _owners(model.mesh, deck.slave_facets[plate.name]) + 1)
                p = cstr[mine, 2]
            else:  # node to surface: rows (node, p, t1, t2)
                mine = np.isin(cstr[:, 0].astype(int), deck.slaves[plate.name])
                ids = cstr[mine, 0].astype(int) - 1
                x = model.mesh.points + lv["u"]
                n = model.mesh.n_points
                a_slave = tributary_areas(x, deck.slave_facets[plate.name], n)[ids]
                a_all = tributary_areas(x, model.mesh.surface_sets["plantar"], n)[ids]
                p = cstr[mine, 1] * a_slave / a_all
            lv["peak_pressure_MPa"] = float(p.max()) if len(p) else 0.0
        if cast is not None:
            lv["cast_force_N"] = float(np.linalg.norm(res.table("total force", f"N_{cast.name.upper()}", k)[0]))
        levels.append(lv)
    return levels, res, deck


def _owners(mesh, facets) -> np.ndarray:
    """The cell (0-based) that owns each boundary facet."""
    allf, owner, _ = all_facets(mesh.cells, mesh.cell_type)
    lut = {tuple(key): c for key, c in zip(facet_keys(allf).tolist(), owner.tolist())}
    return np.array([lut[tuple(key)] for key in facet_keys(facets).tolist()], dtype=np.int64)


def differences(a: list[dict], b: list[dict]) -> list[dict]:
    """Per level: relative differences ``|b - a| / |a|`` of the scalar results and of the
    displacement field (``u_max_rel``: largest nodal difference over the largest nodal
    displacement of ``a``; ``u_rms_rel``: RMS difference over RMS displacement)."""
    out = []
    for la, lb in zip(a, b):
        d = {"name": la["name"]}
        for k in ("plate_travel_mm", "plate_force_N", "cast_force_N", "peak_pressure_MPa"):
            if k in la and k in lb:
                d[k] = {"footfe": la[k], "ccx": lb[k], "rel": abs(lb[k] - la[k]) / max(abs(la[k]), 1e-300)}
        du = np.linalg.norm(lb["u"] - la["u"], axis=1)
        ua = np.linalg.norm(la["u"], axis=1)
        d["u_max_rel"] = float(du.max() / max(ua.max(), 1e-300))
        d["u_rms_rel"] = float(np.sqrt((du**2).mean() / max((ua**2).mean(), 1e-300)))
        out.append(d)
    return out
