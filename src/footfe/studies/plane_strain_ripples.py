"""Ripples of the plantar pressure in the 2D ray model: layered vs uniform vs graded materials.

The study saw ripples in the plantar pressure contours with layered materials (stronger
on finer meshes, with or without friction, penalty or Lagrange contact) and smooth
contours with uniform materials. This module measures them on the plane-strain section of
:mod:`footfe.studies.plane_strain`:

* the ripple of a solve is :func:`footfe.analysis.ripple.ripple` of its plantar
  pressure profile over the contact interval (first to last node in contact): RMS and
  largest residual (MPa) against a local quadratic fit of width ``scale`` (3 mm);
* ``layered``: the study's skin / fat pad / muscle / toe presets; ``uniform``: every soft
  tissue the lumped soft tissue; ``graded``: layered, with the fat cells next to the skin
  replaced by ``layers`` element layers whose Ogden parameters step from the skin's to
  the fat's (:func:`graded_transition`: ``mu`` geometrically, ``alpha`` and ``D``
  linearly; one tissue name and material per layer).

Measured numbers and the verdict are in docs/plane_strain.md.

Example
-------
>>> from footfe.studies.plane_strain import section_labels, section_mesh, layered_materials
>>> labels, landmarks = section_labels(spacing=0.5)
>>> mesh, m = graded_transition(section_mesh(labels, landmarks, 300), layered_materials(), layers=2)
>>> sorted(t for t in m if t.startswith("skin-fat")), round(m["skin-fat:1"].alpha[0], 2)
(['skin-fat:1', 'skin-fat:2'], 20.42)
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace

import numpy as np

from ..analysis.ripple import ripple
from ..materials.models import Ogden
from ..solve import SolveFailed
from .plane_strain import OUTLINE_SIGMA_MM, TRAVEL_MM, PlaneStrainRay, mean_cell_side, layered_materials, section_labels, section_mesh, uniform_materials

__all__ = ["VARIANTS", "RippleStudy", "graded_transition", "profile_ripple", "ripple_study"]

#: Material sets compared by :func:`ripple_study`.
VARIANTS = ("layered", "uniform", "graded")


def graded_transition(mesh, materials: dict, layers: int = 3, outer: str = "skin", inner: str = "fat"):
    """Replace the ``layers`` element layers of ``inner`` cells next to ``outer`` by graded
    tissues ``"{outer}-{inner}:k"`` (k = 1 next to the outer tissue).

    Layer k takes the weight ``w = k / (layers + 1)`` of the inner material: ``mu =
    mu_o^(1-w) mu_i^w`` (the two differ by a factor ~300), ``alpha`` and ``D`` linear.
    Both materials must be first-order Ogden. Returns ``(mesh, materials)`` copies.
    """
    mo, mi = materials[outer], materials[inner]
    if not (isinstance(mo, Ogden) and isinstance(mi, Ogden) and len(mo.mu) == 1 and len(mi.mu) == 1):
        raise ValueError(f"graded_transition needs first-order Ogden {outer!r} and {inner!r} materials")
    if int(layers) < 1:
        raise ValueError(f"layers must be >= 1, got {layers}")
    tissue = np.asarray(mesh.tissue).astype(object).copy()
    on_front = np.zeros(mesh.n_points, dtype=bool)
    on_front[mesh.cells[tissue == outer].ravel()] = True
    new = dict(materials)
    for k in range(1, int(layers) + 1):
        sel = (tissue == inner) & on_front[mesh.cells].any(axis=1)
        if not np.any(sel):
            break
        w = k / (layers + 1)
        name = f"{outer}-{inner}:{k}"
        new[name] = Ogden(name=name, mu=(float(mo.mu[0] ** (1 - w) * mi.mu[0] ** w),),
                          alpha=((1 - w) * mo.alpha[0] + w * mi.alpha[0],), D=((1 - w) * mo.D[0] + w * mi.D[0],))
        tissue[sel] = name
        on_front[:] = False
        on_front[mesh.cells[sel].ravel()] = True
    return replace(mesh, tissue=tissue.astype(str)), new


def profile_ripple(result, scale: float = 3.0):
    """:func:`~footfe.analysis.ripple.ripple` of a :class:`SectionResult`'s plantar
    pressure over its contact interval (MPa)."""
    x, p = result.x_mm, result.pressure_MPa
    on = np.flatnonzero(p > 0)
    if on.size == 0:
        raise ValueError("no plantar node is in contact")
    sl = slice(on[0], on[-1] + 1)
    return ripple(x[sl], p[sl], scale)


@dataclass
class RippleStudy:
    """Solves per material set and density, with the ripple of each plantar profile.

    ``results[variant]`` lists one :class:`SectionResult` per requested element count,
    or None where that solve did not converge (``failures[variant]`` says why)."""

    results: dict
    scale: float = 3.0
    layers: int = 3
    counts: tuple = ()
    failures: dict = field(default_factory=dict)

    def ripples(self) -> dict:
        """Variant -> list (one per density) of ripple dicts (``rms``, ``max``, ``mean``,
        ``relative``; MPa), None for a failed solve."""
        return {v: [None if r is None else profile_ripple(r, self.scale).to_dict() for r in rs]
                for v, rs in self.results.items()}

    def table(self) -> str:
        """Markdown: RMS / max ripple (kPa) and relative RMS per variant and density."""
        rip = self.ripples()
        head = ["variant", *[f"{c:,} requested" for c in self.counts]]
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for v, rows in rip.items():
            cells = ["no convergence" if d is None else
                     f"{1e3 * d['rms']:.1f} / {1e3 * d['max']:.1f} ({100 * d['relative']:.1f} %)" for d in rows]
            lines.append("| " + " | ".join([v, *cells]) + " |")
        return "RMS / max ripple of the plantar pressure, kPa (RMS / mean)\n\n" + "\n".join(lines)

    def to_dict(self) -> dict:
        """JSON-ready: ripples, and per solve force, peak pressure and profile."""
        return {"scale_mm": self.scale, "graded_layers": self.layers, "counts": list(self.counts),
                "ripples": self.ripples(), "failures": self.failures,
                "results": {v: [None if r is None else r.to_dict() for r in rs] for v, rs in self.results.items()}}

    def to_json(self) -> str:
        """:meth:`to_dict` as JSON text."""
        return json.dumps(self.to_dict(), indent=1)

    def plot(self, path):
        """Plantar pressure profiles of the finest density, one line per variant (PNG)."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(9, 4))
        for v, rs in self.results.items():
            done = [r for r in rs if r is not None]
            if not done:
                continue
            r = done[-1]
            ax.plot(r.x_mm, 1e3 * r.pressure_MPa, ".-", ms=3, lw=0.8, label=f"{v} ({r.n_cells:,} cells)")
        ax.set_xlabel("x along the section, mm")
        ax.set_ylabel("plantar pressure, kPa")
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)
        return path


def ripple_study(counts=(1160, 3633), *, travel: float = TRAVEL_MM, increments: int = 4, variants=VARIANTS,
                 layers: int = 3, scale: float = 3.0, labels=None, landmarks=None, progress=None,
                 solver_options: dict | None = None, model_options: dict | None = None,
                 outline_sigma: float | None = OUTLINE_SIGMA_MM, graded_mm: float | None = None) -> RippleStudy:
    """Solve each material set of ``variants`` at each element count (see module docs); a
    solve that fails is recorded (None, with the reason in ``failures``), not raised.
    ``model_options`` go to every :class:`PlaneStrainRay` (e.g. ``{"friction": 0.5}``), as
    in :func:`~footfe.studies.plane_strain.density_study`; ``outline_sigma`` goes to
    :func:`~footfe.studies.plane_strain.section_mesh`. ``graded_mm`` (mm, optional) gives the
    graded zone one physical thickness on every density: ``layers = max(1, round(graded_mm /
    h))`` with ``h`` the mean cell side (``layers`` alone is a zone ``layers`` cells thick,
    about 4 mm at 1,160 cells and 1 mm at 15,066)."""
    if graded_mm is not None and not graded_mm > 0:
        raise ValueError(f"graded_mm must be a positive thickness in mm, got {graded_mm!r}")
    unknown = sorted(set(variants) - set(VARIANTS))
    if unknown:
        raise ValueError(f"unknown material variant(s) {unknown}; choose from {list(VARIANTS)}")
    if labels is None:
        labels, landmarks = section_labels()
    counts = tuple(sorted(int(c) for c in counts))
    out = {v: [] for v in variants}
    failures: dict = {}
    for c in counts:
        mesh = section_mesh(labels, landmarks, c, outline_sigma)
        for v in variants:
            m, mat = mesh, uniform_materials() if v == "uniform" else layered_materials()
            if v == "graded":
                k = layers if graded_mm is None else max(1, round(graded_mm / mean_cell_side(mesh)))
                m, mat = graded_transition(mesh, mat, k)
            try:
                r = PlaneStrainRay(m, mat, variant=v, solver_options=solver_options,
                                   **(model_options or {})).solve(travel, increments)
            except SolveFailed as exc:  # recorded: one variant that does not converge is a finding
                out[v].append(None)
                failures.setdefault(v, {})[c] = str(exc)
                continue
            out[v].append(r)
            if progress is not None:
                progress(r)
    return RippleStudy(out, scale, layers, counts, failures)
