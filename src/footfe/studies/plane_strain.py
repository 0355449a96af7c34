"""The study's 2D plane-strain model of the 2nd ray (Table 4.4; mm, N per mm thickness, MPa).

The sagittal section through MTH2 (:func:`footfe.mesh.sagittal_section`: bones, plantar
skin, fat pad, muscle with the dorsal skin lumped into it, toe tissue; every density is
fitted to the same label boundaries smoothed by :data:`OUTLINE_SIGMA_MM`) is pressed onto a
rigid frictionless floor: every bone node (metatarsal and phalanges, one rigid ray) and
every node of the proximal cut moves by a prescribed ``(0, -travel)`` (Dirichlet), in a
few adaptive increments; the floor (``felupe.ContactRigidPlane``, normal ``+z``, penalty
``penalty`` times the mean nodal tissue stiffness of the plantar nodes) is fixed. The
dorsum is free (no cast, no dorsal skin), as in the study. Plane strain: forces are per
mm of out-of-plane thickness (N/mm), pressures MPa.

Per solve (:class:`SectionResult`): the floor reaction, the plantar pressure profile
(nodal normal contact force over the tributary length), and per tissue the peak von
Mises stress, ``i1_third = tr(sigma)/3`` (its most negative value: the study's
"hydrostatic pressure" is its magnitude), ``pressure = -tr(sigma)/3``, the in-plane max
principal Cauchy stress and the in-plane max principal nominal strain, each with the
element centre (x, z mm, reference configuration). Values are element means.

:func:`density_study` solves the four densities (the study's three and a finer one) and
returns a :class:`DensityStudy` (``.table()``, ``.to_json()``, ``.to_csv()``,
``.plot()``, Richardson estimates). :func:`ripple_study` (in :mod:`.plane_strain_ripples`)
compares layered, uniform and graded materials. Measured numbers: docs/plane_strain.md.

Example
-------
>>> from footfe.studies.plane_strain import section_labels, section_mesh, PlaneStrainRay, layered_materials
>>> labels, landmarks = section_labels(spacing=0.5)
>>> mesh = section_mesh(labels, landmarks, 300)
>>> res = PlaneStrainRay(mesh, layered_materials()).solve(travel=1.0, increments=2)
>>> res.force_N > 0, res.peaks["fat"]["pressure"]["value"] > 0
(True, True)
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field, replace

import numpy as np

from .. import materials as mats
from ..mesh import cell_volumes, sagittal_section
from ..mesh.api import STUDY_2D_COUNTS, STUDY_2D_SIZES
from ..mesh.core import FootMesh
from ..solve import RampStep, Solver, TissueBodies
from ..solve.results import evaluate
from .convergence import richardson

__all__ = [
    "DENSITIES",
    "QUANTITIES",
    "OUTLINE_SIGMA_MM",
    "STUDY_TABLE_4_4",
    "DensityStudy",
    "PlaneStrainRay",
    "SectionResult",
    "TRAVEL_MM",
    "density_study",
    "layered_materials",
    "mean_cell_side",
    "section_labels",
    "section_mesh",
    "uniform_materials",
]

#: Element counts: the study's three sections and a finer fourth (twice the fine count).
DENSITIES = tuple(STUDY_2D_COUNTS) + (2 * STUDY_2D_COUNTS[-1],)
#: Default bone travel (mm): gives about the study's 9 N/mm floor force on the phantom.
TRAVEL_MM = 3.95
#: Smoothing (mm, Gaussian sigma) of the label boundaries every density is fitted to: two
#: voxels of the 0.25 mm labels, so that all densities mesh one outline (docs/plane_strain.md).
OUTLINE_SIGMA_MM = 0.5
#: Peak quantities per tissue and which extreme is the peak.
QUANTITIES = {"von_mises": "max", "i1_third": "min", "pressure": "max", "max_principal": "max",
              "max_nominal_strain": "max"}
#: The study's Table 4.4 (coarse, intermediate, fine); stresses MPa, pressure kPa, force N.
STUDY_TABLE_4_4 = {
    "elements": STUDY_2D_COUNTS,
    "element_side_mth2_mm": STUDY_2D_SIZES,
    "peak_plantar_pressure_kPa": (384.0, 413.0, 419.0),
    "von_mises_muscle_MPa": (0.7211, 0.969, 0.936),
    "hydrostatic_fat_MPa": (0.1962, 0.2015, 0.2097),
    "max_principal_muscle_MPa": (0.272, 0.401, 0.378),
    "nominal_strain_fat": (0.472, 0.457, 0.448),
    "force_N": (9.0, 9.04, 9.07),
}
#: Rows of :meth:`DensityStudy.table`: (key of STUDY_TABLE_4_4, label, getter).
_ROWS = (
    ("element_side_mth2_mm", "element side under MTH2 mm", lambda r: r.h_mth2_mm),
    ("peak_plantar_pressure_kPa", "peak plantar pressure kPa", lambda r: 1e3 * r.peak_pressure_MPa),
    ("peak_plantar_pressure_kPa", "plantar pressure within 5 mm of the PH2 base kPa",
     lambda r: 1e3 * r.pressure_near("PH2_base_centre")),
    ("von_mises_muscle_MPa", "peak von Mises muscle MPa", lambda r: r.peak("muscle", "von_mises")),
    ("hydrostatic_fat_MPa", "peak hydrostatic pressure fat MPa", lambda r: r.peak("fat", "pressure")),
    ("max_principal_muscle_MPa", "peak in-plane max principal stress muscle MPa",
     lambda r: r.peak("muscle", "max_principal")),
    ("nominal_strain_fat", "peak in-plane nominal strain fat", lambda r: r.peak("fat", "max_nominal_strain")),
    ("force_N", "floor force N/mm", lambda r: r.force_N),
)


def section_labels(phantom=None, spacing: float = 0.25, half_width: float = 1.0):
    """Labels of a thin slab (``y`` +- ``half_width`` mm) of the phantom around the MTH2
    plane at isotropic ``spacing`` (mm), and the phantom's landmarks (3D, mm).

    Rasterising only the slab keeps this a few seconds (the section needs one y slice)."""
    from ..phantom import Forefoot

    ff = phantom if phantom is not None else Forefoot()
    landmarks = ff.landmarks()
    y = float(landmarks["MTH2_centre"][1])
    box = np.array(ff.bounds(), dtype=float)
    box[0, 1], box[1, 1] = y - half_width, y + half_width
    return ff.rasterize(spacing=(spacing,) * 3, bounds=box), landmarks


def section_mesh(labels, landmarks: dict, n_cells: int, outline_sigma: float | None = OUTLINE_SIGMA_MM) -> FootMesh:
    """The sagittal quad mesh through MTH2 with about ``n_cells`` cells (+-2 %), fitted
    to the label boundaries smoothed by ``outline_sigma`` mm (None or 0: the raw voxel
    boundaries, whose terraces a fine mesh follows and a coarse one cannot)."""
    if int(n_cells) < 50:
        raise ValueError(f"the section needs at least 50 cells, got {n_cells}")
    if outline_sigma is not None and not outline_sigma >= 0:
        raise ValueError(f"outline_sigma must be >= 0 mm, got {outline_sigma!r}")
    y = float(np.asarray(landmarks["MTH2_centre"])[1])
    return sagittal_section(labels, y=y, n_cells=int(n_cells), landmarks=landmarks, outline_sigma=outline_sigma)


def layered_materials() -> dict:
    """The study's layered Ogden presets (Table 4.1): skin, fat pad, muscle, toe; rigid bone."""
    return {t: mats.get(t) for t in ("skin", "fat", "muscle", "toe", "bone")}


def uniform_materials(name: str = "toe") -> dict:
    """Every soft tissue one material (default the lumped soft tissue, i.e. the
    identification's common start, mu 14.3 kPa, alpha 7.3); rigid bone."""
    m = mats.get(name)
    return {"skin": m, "fat": m, "muscle": m, "toe": m, "bone": mats.get("bone")}


@dataclass
class SectionResult:
    """One converged plane-strain solve (mm, N per mm thickness, MPa).

    Attributes
    ----------
    n_cells : int
    h_mm : float, ``sqrt(mean cell area)`` (mm), the size used for extrapolation.
    h_mth2_mm : float, mean plantar element side within 5 mm of MTH2 (the study's row).
    travel_mm : float
    force_N : float, floor reaction (N/mm).
    peak_pressure_MPa, peak_pressure_x_mm : float, the largest nodal plantar pressure
        and where it is (x, reference configuration).
    x_mm, pressure_MPa : arrays, the plantar pressure profile (sorted by x).
    peaks : dict tissue -> quantity -> {"value", "x", "z"}.
    landmarks_x_mm : dict, x of MTH2 and of the PH2 base (for reading the locations).
    iterations, wall_s : Newton iterations and solve time (s).
    variant : str, the material set's name.
    """

    n_cells: int
    h_mm: float
    h_mth2_mm: float
    travel_mm: float
    force_N: float
    peak_pressure_MPa: float
    peak_pressure_x_mm: float
    x_mm: np.ndarray
    pressure_MPa: np.ndarray
    peaks: dict
    landmarks_x_mm: dict = field(default_factory=dict)
    iterations: int = 0
    wall_s: float = 0.0
    variant: str = "layered"

    def peak(self, tissue: str, quantity: str) -> float:
        """The peak ``quantity`` in ``tissue`` (NaN when the mesh has no such tissue)."""
        return float(self.peaks.get(tissue, {}).get(quantity, {}).get("value", float("nan")))

    def pressure_near(self, landmark: str, radius: float = 5.0) -> float:
        """Largest plantar pressure (MPa) within ``radius`` mm (in x) of a landmark of
        :attr:`landmarks_x_mm` (NaN when unknown or nothing is in contact there)."""
        x0 = self.landmarks_x_mm.get(landmark)
        near = np.abs(self.x_mm - x0) <= radius if x0 is not None else np.zeros(0, bool)
        return float(self.pressure_MPa[near].max()) if np.any(near) else float("nan")

    def to_dict(self) -> dict:
        """JSON-ready dict (profile as lists)."""
        d = {k: getattr(self, k) for k in ("n_cells", "h_mm", "h_mth2_mm", "travel_mm", "force_N",
                                           "peak_pressure_MPa", "peak_pressure_x_mm", "iterations", "wall_s",
                                           "variant")}
        d.update(peaks=self.peaks, landmarks_x_mm=self.landmarks_x_mm,
                 profile={"x_mm": self.x_mm.tolist(), "pressure_MPa": self.pressure_MPa.tolist()})
        return d


def in_plane_measures(cauchy: np.ndarray, F: np.ndarray) -> dict:
    """In-plane (x, z) max principal Cauchy stress and max principal nominal strain of
    element tensors ``(n, 3, 3)`` (the out-of-plane axis is the third)."""
    s2 = 0.5 * (cauchy[:, :2, :2] + np.swapaxes(cauchy[:, :2, :2], 1, 2))
    C2 = np.einsum("nki,nkj->nij", F[:, :2, :2], F[:, :2, :2])
    return {"max_principal": np.linalg.eigvalsh(s2)[:, -1],
            "max_nominal_strain": np.sqrt(np.clip(np.linalg.eigvalsh(C2)[:, -1], 0, None)) - 1.0}


class PlaneStrainRay:
    """The 2D model of one section and material set, ready to solve.

    Parameters
    ----------
    mesh : FootMesh
        Quad mesh from :func:`section_mesh` (tissues with a material each; ``bone`` rigid).
    materials : dict tissue -> Material
        E.g. :func:`layered_materials`; bones must be rigid.
    friction : float
        Floor Coulomb coefficient (0: frictionless, symmetric solve).
    penalty : float
        Floor penalty factor times the mean nodal tissue stiffness of the plantar nodes
        (100 keeps the penetration below 0.3 % of the travel on the phantom).
    carry_x : bool
        True (the study): the bones and the proximal cut are carried rigidly, ``u_x = 0``.
        False: they slide freely in x (a frictionless loading plate); then ``u_x = 0`` holds
        only on the node set ``symmetry`` (if the mesh has it) and on bone nodes that
        touch no soft cell (they carry no stiffness).
    variant : str
        Name recorded in the results.
    solver_options : dict
        Passed to :class:`footfe.solve.Solver` (e.g. ``rtol_force``).
    """

    def __init__(self, mesh: FootMesh, materials: dict, *, friction: float = 0.0, penalty: float = 100.0,
                 carry_x: bool = True, variant: str = "layered", solver_options: dict | None = None):
        import felupe as fem

        if mesh.cell_type != "quad":
            raise ValueError("PlaneStrainRay needs a 2D quad mesh (footfe.mesh.sagittal_section)")
        if not friction >= 0 or not penalty > 0:
            raise ValueError(f"friction must be >= 0 and penalty > 0, got {friction!r}, {penalty!r}")
        for t in ("plantar", "proximal"):
            if t not in mesh.node_sets:
                raise ValueError(f"the section mesh has no node set {t!r}")
        self.mesh0, self.variant = mesh, variant
        bone_cells = np.flatnonzero(mesh.bone != "")
        if bone_cells.size == 0:
            raise ValueError("the section has no bone cells to press with")
        bone = mesh.nodes_of_cells(bone_cells)
        self.moving = np.union1d(bone, mesh.node_sets["proximal"])
        self.candidates = np.setdiff1d(mesh.node_sets["plantar"], self.moving)
        xc = mesh.points[self.candidates]
        centre = [xc[:, 0].mean(), xc[:, 1].min()]
        self.mesh = replace(mesh, points=np.vstack([mesh.points, centre]))
        self.bodies = TissueBodies(self.mesh, materials)
        self.centre = self.mesh.n_points - 1
        sym = friction == 0
        self.floor = fem.ContactRigidPlane(self.bodies.field, self.candidates, self.centre, normal=np.array([0.0, 1.0]),
                                           friction=friction, multiplier=penalty, multiplier_tangential=penalty,
                                           items=self.bodies.items, multiplier_update="once", symmetric=sym)
        # the penalty from the undeformed stiffness at the plantar nodes, fixed once
        for body in self.bodies.items:
            body.assemble.matrix()
        self.floor.multipliers = self.floor.contact_multipliers()
        idx = np.arange(self.mesh.n_points)
        held_x = self.moving
        if not carry_x:
            soft = mesh.nodes_of_cells(np.flatnonzero([not materials[t].is_rigid for t in mesh.tissue]))
            held_x = np.union1d(np.setdiff1d(self.moving, soft), mesh.node_sets.get("symmetry", []))
        self.boundaries = {"floor": fem.Boundary(self.bodies.field[0], mask=idx == self.centre),
                           "bones_z": self.bodies.boundary(self.moving, 1)}
        if held_x.size:
            self.boundaries["bones_x"] = self.bodies.boundary(held_x, 0)
        opts = {"symmetric": sym, **(solver_options or {})}
        self.solver = Solver(self.bodies.field, self.bodies.items + [self.floor], self.boundaries,
                             reaction_sets={"floor": [self.centre]}, **opts)

    def solve(self, travel: float = TRAVEL_MM, increments: int = 4) -> SectionResult:
        """Press the bones ``travel`` mm towards the floor; return the :class:`SectionResult`.

        Raises :class:`footfe.solve.SolveFailed` when an increment does not converge after
        the solver's cutbacks."""
        if not (np.isfinite(travel) and travel > 0):
            raise ValueError(f"travel must be a positive number of mm, got {travel!r}")
        t0 = time.perf_counter()
        res = self.solver.solve([RampStep("press", {self.boundaries["bones_z"]: -float(travel)},
                                          increments=int(increments), grow=True)])
        wall = time.perf_counter() - t0
        step = res.steps[-1]
        x, p = self.pressure_profile()
        k = int(np.argmax(p))
        m0 = self.mesh0
        lm = {k_: float(v[0]) for k_, v in m0.landmarks.items() if k_ in ("MTH2_centre", "PH2_base_centre")}
        return SectionResult(
            n_cells=m0.n_cells, h_mm=mean_cell_side(m0), h_mth2_mm=self.side_under("MTH2_centre"),
            travel_mm=float(travel), force_N=float(step.reactions["floor"][1]), peak_pressure_MPa=float(p[k]),
            peak_pressure_x_mm=float(x[k]), x_mm=x, pressure_MPa=p, peaks=self.peaks(), landmarks_x_mm=lm,
            iterations=step.iterations, wall_s=wall, variant=self.variant)

    def nodal_floor_forces(self) -> np.ndarray:
        """Contact force (N/mm) the floor exerts on each candidate node, ``(n, 2)``."""
        v = np.asarray(self.floor.assemble.vector().toarray()).reshape(-1, 2)
        return -v[self.candidates]

    def pressure_profile(self) -> tuple[np.ndarray, np.ndarray]:
        """Plantar pressure (MPa) at the candidate nodes, sorted by reference x (mm):
        normal nodal force over half the current length of the adjacent plantar edges."""
        m = self.mesh0
        xcur = m.points + self.bodies.field[0].values[: m.n_points]
        lines = np.asarray(m.surface_sets["plantar"], dtype=np.int64)
        length = np.linalg.norm(xcur[lines[:, 1]] - xcur[lines[:, 0]], axis=1)
        trib = np.zeros(m.n_points)
        np.add.at(trib, lines, np.repeat(0.5 * length[:, None], 2, axis=1))
        fz = self.nodal_floor_forces()[:, 1]
        a = trib[self.candidates]
        p = np.divide(fz, a, out=np.zeros_like(fz), where=a > 0)
        o = np.argsort(m.points[self.candidates, 0])
        return m.points[self.candidates[o], 0].copy(), p[o]

    def side_under(self, landmark: str, radius: float = 5.0) -> float:
        """Mean plantar element side (mm) within ``radius`` mm (in x) of a landmark."""
        m = self.mesh0
        if landmark not in m.landmarks:
            return float("nan")
        lines = np.asarray(m.surface_sets["plantar"], dtype=np.int64)
        mid = m.points[lines].mean(axis=1)
        L = np.linalg.norm(m.points[lines[:, 1]] - m.points[lines[:, 0]], axis=1)
        near = np.abs(mid[:, 0] - float(np.asarray(m.landmarks[landmark])[0])) <= radius
        return float(L[near].mean()) if np.any(near) else float("nan")

    def peaks(self) -> dict:
        """Peak of each :data:`QUANTITIES` per tissue with its element centre (x, z mm)."""
        r = evaluate(self.bodies)
        cell = dict(r.cell)
        cell.update(in_plane_measures(np.nan_to_num(r.cell["cauchy"]),
                                      np.where(np.isnan(r.cell["F"]), np.eye(3), r.cell["F"])))
        m = self.mesh0
        centres = m.points[m.cells].mean(axis=1)
        out = {}
        for tissue, idx in self.bodies.cells.items():
            if tissue not in self.bodies.bodies:
                continue
            out[tissue] = {}
            for q, how in QUANTITIES.items():
                v = cell[q][idx]
                j = idx[int(np.nanargmax(v) if how == "max" else np.nanargmin(v))]
                out[tissue][q] = {"value": float(cell[q][j]), "x": float(centres[j, 0]), "z": float(centres[j, 1])}
        return out


def mean_cell_side(mesh: FootMesh) -> float:
    """``sqrt(mean cell area)`` of a quad mesh (mm): the size used for extrapolation."""
    return float(np.sqrt(np.abs(cell_volumes(mesh.points, mesh.cells, "quad")).mean()))


@dataclass
class DensityStudy:
    """Results of one material set on several densities, coarse to fine."""

    results: list
    travel_mm: float
    variant: str = "layered"

    def values(self, key: str) -> np.ndarray:
        """One :data:`STUDY_TABLE_4_4` row over the densities (``key`` a key of it, or a
        row label of :meth:`table`)."""
        get = next(g for k, label, g in _ROWS if key in (k, label))
        return np.array([get(r) for r in self.results], dtype=float)

    def richardson(self) -> dict:
        """Row label -> :class:`~footfe.studies.convergence.RichardsonEstimate` from the three
        finest densities (``h = sqrt(mean cell area)``); empty with fewer than three."""
        if len(self.results) < 3:
            return {}
        h = np.array([r.h_mm for r in self.results])
        return {label: richardson(h, self.values(label)) for _, label, _ in _ROWS[1:]}

    def force_spread(self) -> float:
        """``(max - min) / mean`` of the floor force over the densities."""
        f = self.values("force_N")
        return float((f.max() - f.min()) / f.mean())

    def table(self) -> str:
        """Table 4.4 as markdown: one column per density, the Richardson estimate, and the
        study's coarse / intermediate / fine values."""
        rich = self.richardson()
        head = ["", *[f"{r.n_cells:,}" for r in self.results], "extrapolated (order)", "study c / i / f"]
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for key, label, _ in _ROWS:
            vals = [f"{v:.4g}" for v in self.values(label)]
            e = rich.get(label)
            ext = "" if e is None else (f"{e.value:.4g} ({e.order:.2f})" if e.converging else e.reason)
            study = " / ".join(f"{v:g}" for v in STUDY_TABLE_4_4[key])
            lines.append("| " + " | ".join([label, *vals, ext, study]) + " |")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """JSON-ready dict of every result, the Richardson estimates and the study's table."""
        return {"variant": self.variant, "travel_mm": self.travel_mm, "force_spread": self.force_spread(),
                "results": [r.to_dict() for r in self.results],
                "richardson": {k: e.to_dict() for k, e in self.richardson().items()},
                "study_table_4_4": {k: list(v) for k, v in STUDY_TABLE_4_4.items()}}

    def to_json(self) -> str:
        """:meth:`to_dict` as JSON text."""
        return json.dumps(self.to_dict(), indent=1)

    def to_csv(self) -> str:
        """One row per density, tissue and quantity: value and location (mm, MPa)."""
        rows = ["n_cells,h_mm,tissue,quantity,value,x_mm,z_mm"]
        for r in self.results:
            rows.append(f"{r.n_cells},{r.h_mm:.6g},floor,force_N,{r.force_N:.8g},,")
            rows.append(f"{r.n_cells},{r.h_mm:.6g},skin,plantar_pressure_MPa,{r.peak_pressure_MPa:.8g},"
                        f"{r.peak_pressure_x_mm:.6g},")
            for t, qs in r.peaks.items():
                for q, v in qs.items():
                    rows.append(f"{r.n_cells},{r.h_mm:.6g},{t},{q},{v['value']:.8g},{v['x']:.6g},{v['z']:.6g}")
        return "\n".join(rows) + "\n"

    def plot(self, path):
        """Convergence plot (PNG): each Table 4.4 quantity against the element count, the
        Richardson estimate dashed; returns ``path``."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        n = np.array([r.n_cells for r in self.results])
        rich = self.richardson()
        fig, axes = plt.subplots(2, 4, figsize=(15, 7))
        for ax, (key, label, _) in zip(axes.ravel(), _ROWS[1:]):
            ax.plot(n, self.values(label), "o-", label="footfe (phantom)")
            ax.plot(STUDY_TABLE_4_4["elements"], STUDY_TABLE_4_4[key], "s--", color="grey", label="study")
            e = rich.get(label)
            if e is not None and e.converging:
                ax.axhline(e.value, ls=":", color="C1", label=f"Richardson (p={e.order:.2f})")
            ax.set_xscale("log")
            ax.set_xlabel("elements")
            ax.set_title(label, fontsize=9)
            ax.legend(fontsize=7)
        for ax in axes.ravel()[len(_ROWS) - 1:]:
            ax.set_visible(False)
        fig.suptitle(f"2D plane strain, ray 2: mesh convergence ({self.variant}, travel {self.travel_mm:g} mm)")
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)
        return path


def density_study(counts=DENSITIES, *, travel: float = TRAVEL_MM, increments: int = 4, materials=None,
                  variant: str = "layered", labels=None, landmarks=None, model_options: dict | None = None,
                  progress=None, outline_sigma: float | None = OUTLINE_SIGMA_MM) -> DensityStudy:
    """Solve the section at each element count (coarse to fine) and collect the results.

    ``materials`` defaults to :func:`layered_materials`; ``labels``/``landmarks`` to
    :func:`section_labels` (pass them to reuse a rasterised slab); ``outline_sigma`` goes
    to :func:`section_mesh`; ``progress(result)`` is called after each density."""
    counts = [int(c) for c in counts]
    if not counts or any(c < 50 for c in counts):
        raise ValueError(f"element counts must be integers >= 50, got {counts}")
    if labels is None:
        labels, landmarks = section_labels()
    materials = layered_materials() if materials is None else materials
    out = []
    for c in sorted(counts):
        mesh = section_mesh(labels, landmarks, c, outline_sigma)
        r = PlaneStrainRay(mesh, materials, variant=variant, **(model_options or {})).solve(travel, increments)
        out.append(r)
        if progress is not None:
            progress(r)
    return DensityStudy(out, float(travel), variant)
