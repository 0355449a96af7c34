"""The section-2 variables of one solved case, read from a :class:`~footfe.analysis.RunResult`
(mm, N, MPa): the per-tissue peaks with their locations, the peak plantar pressure on the
support with its site, the plantar skin's von Mises stress under that peak, and outputs
that are functions of the displacements only. Every barefoot-vs-case or sensitivity table
(:mod:`footfe.studies.cases`, :mod:`footfe.studies.sensitivity`) reads its cases here.

Example
-------
>>> from footfe.model.examples import plate_block_model
>>> from footfe.analysis import FieldCollector, Job, compile
>>> problem = compile(plate_block_model())
>>> res = Job(problem, [FieldCollector()]).run()
>>> out = displacement_outputs(problem, res.steps[-1].u)   # case_outputs also needs foot landmarks
>>> sorted(out), out["max_displacement_mm"] >= abs(out["reference_travel_mm"]) > 0
(['max_displacement_mm', 'reference_travel_mm'], True)
"""

from __future__ import annotations

import numpy as np

from .locations import anatomical_sites, site_words, tissue_groups
from .peaks import run_peaks

__all__ = ["case_outputs", "displacement_outputs", "reference_point", "skin_stress_at_node"]


def reference_point(problem) -> int:
    """The point (index) whose vertical travel is the load's response: the force-controlled
    plate (MRI experiment) or the midfoot (gait instant)."""
    return problem.points["plate"] if "plate" in problem.points else problem.refpoint


def displacement_outputs(problem, u) -> dict:
    """Outputs that are functions of the displacements only (mm)."""
    n = problem.n_foot_points
    mag = np.linalg.norm(u[:n], axis=1)
    return {"reference_travel_mm": float(u[reference_point(problem), 2]), "max_displacement_mm": float(mag.max())}


def case_outputs(problem, result, contact: str | None = None) -> dict:
    """The variables of one solved case (its last step): the tissue peaks (JSON rows of
    :func:`footfe.analysis.peaks.run_peaks`), the peak plantar pressure on ``contact``
    (default the first contact; give :meth:`footfe.model.Model.support`'s name: the
    plate, floor or mat under the foot; nodal, MPa, with its reference position and site),
    the 4 sensors/cm^2 peak, the von Mises stress of the plantar skin under the pressure
    peak (the largest of the skin cells around its node, MPa), the contact's total force
    (N) and the displacement outputs."""
    s = result.steps[-1]
    landmarks = problem.mesh.landmarks
    name = contact or next(iter(s.contacts))
    peaks = [p.as_dict() for p in run_peaks(result, landmarks, contact=name) if p.region is None]
    cf = s.contacts[name]
    i = int(np.argmax(cf.pressure))
    pts = np.asarray(result.mesh["points"])
    xyz = pts[cf.nodes[i]]
    site, dist = anatomical_sites(landmarks).nearest(xyz[None, :2])
    summ = s.summary["contacts"][name]
    return {"peaks": peaks,
            "plantar_pressure": {"value": float(cf.pressure[i]), "position": [float(v) for v in xyz],
                                 "words": f"plantar skin, {site_words(site[0], float(dist[0]))}",
                                 "contact": name, "sensor_4_per_cm2_MPa": float(summ["sensor_grid_4_per_cm2_peak_MPa"]),
                                 "skin_von_mises_MPa": skin_stress_at_node(result, int(cf.nodes[i])),
                                 "contact_force_N": [float(v) for v in np.asarray(cf.force).sum(axis=0)]},
            "displacement": displacement_outputs(problem, s.u),
            "newton_iterations": int(s.summary.get("newton_iterations", 0)),
            "wall_s": float(result.wall_s)}


def skin_stress_at_node(result, node: int, step: int = -1) -> float:
    """The largest von Mises stress (MPa) of the plantar skin cells that hold ``node``
    (the skin under a contact node; NaN where none does)."""
    cells = np.asarray(result.mesh["cells"])
    foot = np.all(cells < int(result.mesh["n_foot_points"]), axis=1)
    tissue = np.asarray(result.mesh["tissue"]).astype(str)
    skin = np.zeros(len(cells), bool)
    skin[foot] = tissue_groups(np.asarray(result.mesh["points"]), cells[foot], tissue[foot]).get(
        "plantar skin", np.zeros(int(foot.sum()), bool))
    at = skin & np.any(cells == node, axis=1)
    vm = np.asarray(result.steps[step].cell["von_mises"], float)
    return float(np.nanmax(vm[at])) if at.any() else float("nan")
