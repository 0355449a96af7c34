"""Peaks of internal stress and strain per tissue, where they are, and how peaked they are (mm, MPa).

Quantities (per cell, from the cell Cauchy stress ``sigma`` and deformation gradient
``F``; the formulas are those of :func:`footfe.solve.results.derived`, which
:func:`invariants` calls):

==================================  =========================================  =======
name                                formula                                    peak
==================================  =========================================  =======
``von_mises``                       ``sqrt(3/2 s:s)``, ``s = dev(sigma)``       max
``hydrostatic_i1_third``            ``tr(sigma)/3 = I1/3`` (the study's          min
                                    hydrostatic stress; < 0 in compression)
``hydrostatic_pressure``            ``-tr(sigma)/3`` (> 0 in compression)       max
``max_principal_stress``            largest eigenvalue of ``sigma``             max
``max_principal_nominal_strain``    ``lambda_max - 1``, ``lambda^2`` the         max
                                    eigenvalues of ``C = F^T F``
==================================  =========================================  =======

The peak of ``hydrostatic_i1_third`` is its minimum (the most compressive value, the
negative of the ``hydrostatic_pressure`` peak, in the same cell).

For each tissue group of :func:`footfe.analysis.locations.tissue_groups` (``plantar
skin``, ``fat pad``, ``muscle``, ...) and optionally inside each region's column of
tissue (cells whose plan-view centroid lies in a mask, see
:func:`footfe.analysis.map_masks.cells_in_masks`), :func:`tissue_peaks` returns a
:class:`Peak`: the value, the cell and its centroid (mm), the nearest MTH / toe and the
depth in the tissue in words, and the ``percentile`` (default 99th, the 1st for a
minimum) of the quantity over the group, volume weighted so that refining the mesh near
a bone corner does not change it. A peak far above its 99th percentile is a
single-cell singularity; a peak close to it is a region. With the location of the peak
plantar pressure (:func:`pressure_peak_point`) each peak also carries its distance from
it (3-D and in plan view).

Positions are those of the ``points`` passed (reference or current; give landmarks in
the same configuration).

Example
-------
>>> import numpy as np
>>> inv = invariants(np.diag([-0.3, 0.0, 0.0])[None])   # uniaxial compression, MPa
>>> {k: round(float(v[0]), 3) for k, v in inv.items()}
{'von_mises': 0.3, 'hydrostatic_i1_third': -0.1, 'hydrostatic_pressure': 0.1, 'max_principal_stress': 0.0}
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..mesh.quality import cell_volumes
from ..solve.results import derived
from .locations import anatomical_sites, cell_centroids, depth_in_tissue, describe, tissue_groups

__all__ = ["QUANTITIES", "Peak", "invariants", "weighted_percentile", "pressure_peak_point",
           "tissue_peaks", "run_peaks", "peak_table", "region_table"]

#: quantity -> (key of footfe.solve.results.derived, sense of the peak)
QUANTITIES = {
    "von_mises": ("von_mises", "max"),
    "hydrostatic_i1_third": ("i1_third", "min"),
    "hydrostatic_pressure": ("pressure", "max"),
    "max_principal_stress": ("principal", "max"),
    "max_principal_nominal_strain": ("max_nominal_strain", "max"),
}


def invariants(cauchy, F=None) -> dict[str, np.ndarray]:
    """The quantities of :data:`QUANTITIES` for Cauchy stresses (..., 3, 3) (MPa).

    ``max_principal_nominal_strain`` needs the deformation gradients ``F`` (..., 3, 3)
    and is left out without them. Entries with a non-finite stress or ``F`` (cells of
    rigid bodies in :func:`footfe.solve.results.evaluate`) give NaN.
    """
    sigma = np.asarray(cauchy, dtype=float)
    if sigma.shape[-2:] != (3, 3):
        raise ValueError(f"Cauchy stress must be (..., 3, 3), got shape {sigma.shape}")
    Fa = np.broadcast_to(np.eye(3), sigma.shape) if F is None else np.asarray(F, dtype=float)
    if Fa.shape != sigma.shape:
        raise ValueError(f"F shape {Fa.shape} does not match the stress shape {sigma.shape}")
    # cells without a body (rigid bone) carry NaN: evaluate them stress-free, report NaN
    ok = np.all(np.isfinite(sigma), axis=(-2, -1)) & np.all(np.isfinite(Fa), axis=(-2, -1))
    d = derived(np.where(ok[..., None, None], sigma, 0.0), np.where(ok[..., None, None], Fa, np.eye(3)))
    out = {}
    for name, (key, _) in QUANTITIES.items():
        if key == "max_nominal_strain" and F is None:
            continue
        out[name] = np.where(ok, d[key][..., 0] if key == "principal" else d[key], np.nan)
    return out


def weighted_percentile(values, weights, q: float) -> float:
    """The ``q``-th percentile (0-100) of ``values`` with ``weights``: the smallest value whose
    cumulative weight reaches ``q`` % of the total."""
    v = np.asarray(values, dtype=float)
    w = np.asarray(weights, dtype=float)
    order = np.argsort(v)
    cw = np.cumsum(w[order])
    k = int(np.searchsorted(cw, q / 100.0 * cw[-1], side="left"))
    return float(v[order][min(k, len(v) - 1)])


def pressure_peak_point(points, pressure) -> np.ndarray:
    """Position (mm) of the node with the highest contact pressure (n,)."""
    p = np.asarray(pressure, dtype=float)
    if not p.max() > 0:
        raise ValueError("no contact pressure: the peak plantar pressure has no location")
    return np.asarray(points, dtype=float)[int(np.argmax(p))]


@dataclass
class Peak:
    """The peak of one quantity in one tissue group (and region), with its location.

    ``position`` is the cell centroid (mm); ``percentile`` the volume-weighted
    ``percentile_q``-th percentile over the same cells (the (100 - q)-th for a minimum);
    ``depth`` is ``"plantar" | "mid" | "dorsal"`` or None (one cell thick), ``t`` the
    relative height in the local tissue run; ``site`` the nearest MTH / toe and
    ``site_distance`` its plan distance (mm); ``words`` e.g. "top of fat pad, sub-MTH3".
    ``pressure_peak_distance`` / ``..._plan`` are distances (mm) from the peak plantar
    pressure (None without it).
    """

    quantity: str
    group: str
    region: str | None
    value: float
    percentile: float
    percentile_q: float
    cell: int
    position: np.ndarray
    site: str
    site_distance: float
    depth: str | None
    t: float
    words: str
    pressure_peak_distance: float | None = None
    pressure_peak_plan_distance: float | None = None

    def as_dict(self) -> dict:
        """JSON-ready fields."""
        d = asdict(self)
        d["position"] = [float(v) for v in self.position]
        return d


def tissue_peaks(points, cells, tissue, values: dict, landmarks: dict, *, groups: dict | None = None,
                 regions: dict | None = None, pressure_peak=None, percentile: float = 99.0,
                 weights: str = "volume", near: float = 10.0) -> list[Peak]:
    """Peaks of each quantity in each tissue group (and in each region's column).

    Parameters
    ----------
    points : (n, 3) mm; cells : (m, 8) hexahedra; tissue : (m,) tissue names.
    values : dict quantity -> (m,) cell values (e.g. :func:`invariants`); quantities not
        in :data:`QUANTITIES` peak at their maximum.
    landmarks : dict of mesh landmarks (``MTHi_centre``, ``PHi_base_centre``, ``PHi_tip``).
    groups : dict name -> (m,) bool; default :func:`~footfe.analysis.locations.tissue_groups`
        without ``dorsal skin`` (plantar skin, fat pad, muscle, toe tissue).
    regions : dict name -> (m,) bool, optional; peaks are also reported inside each.
    pressure_peak : (3,) or (2,) mm, optional; location of the peak plantar pressure.
    percentile : float; weights : ``"volume"`` or ``"cells"`` (unweighted).
    near : plan distance (mm) within which a point is "sub-" a site.
    """
    points = np.asarray(points, dtype=float)
    cells = np.asarray(cells)
    if weights not in ("volume", "cells"):
        raise ValueError(f"weights must be 'volume' or 'cells', got {weights!r}")
    if groups is None:
        groups = {k: v for k, v in tissue_groups(points, cells, tissue).items() if k != "dorsal skin"}
    sites = anatomical_sites(landmarks)
    w = np.abs(cell_volumes(points, cells, "hexahedron")) if weights == "volume" else np.ones(len(cells))
    cen = cell_centroids(points, cells)
    pk = None if pressure_peak is None else np.asarray(pressure_peak, dtype=float).reshape(-1)
    scopes = [(None, None)] + list((regions or {}).items())
    out = []
    for qname, v in values.items():
        v = np.asarray(v, dtype=float).reshape(-1)
        if v.shape[0] != len(cells):
            raise ValueError(f"{qname}: {v.shape[0]} values for {len(cells)} cells")
        sense = QUANTITIES.get(qname, (None, "max"))[1]
        for gname, gmask in groups.items():
            gmask = np.asarray(gmask, dtype=bool)
            for rname, rmask in scopes:
                sel = gmask & np.isfinite(v) if rmask is None else gmask & np.asarray(rmask, dtype=bool) & np.isfinite(v)
                idx = np.flatnonzero(sel)
                if idx.size == 0:
                    continue
                c = int(idx[np.argmin(v[idx])] if sense == "min" else idx[np.argmax(v[idx])])
                qq = percentile if sense == "max" else 100.0 - percentile
                depth, t, _, _ = depth_in_tissue(points, cells, gmask, c)
                name, dist = sites.nearest(cen[c, :2])
                d3 = d2 = None
                if pk is not None:
                    d2 = float(np.linalg.norm(cen[c, :2] - pk[:2]))
                    d3 = float(np.linalg.norm(cen[c] - pk)) if pk.size == 3 else None
                out.append(Peak(qname, gname, rname, float(v[c]), weighted_percentile(v[idx], w[idx], qq), qq, c,
                                cen[c].copy(), name[0], float(dist[0]), depth, t,
                                describe(gname, depth, name[0], float(dist[0]), near), d3, d2))
    return out


def run_peaks(result, landmarks: dict, step: int = -1, contact: str | None = None, **kwargs) -> list[Peak]:
    """:func:`tissue_peaks` of one step of a :class:`~footfe.analysis.RunResult` whose
    fields were collected: the foot's cells only (not a mat's), distances from the
    pressure peak of ``contact`` (default the model's first contact: the plate, floor or
    mat under the foot); ``kwargs`` go to :func:`tissue_peaks`."""
    s = result.steps[step]
    if not s.cell or not s.contacts:
        raise ValueError(f"step {s.name!r} holds no element or contact fields (run with a FieldCollector)")
    pts, cells = np.asarray(result.mesh["points"]), np.asarray(result.mesh["cells"])
    tissue = np.asarray(result.mesh["tissue"]).astype(str)
    foot = np.all(cells < int(result.mesh["n_foot_points"]), axis=1)
    values = {name: np.asarray(s.cell[key])[:, 0] if key == "principal" else np.asarray(s.cell[key])
              for name, (key, _) in QUANTITIES.items()}
    cf = s.contacts[contact or next(iter(s.contacts))]
    kwargs.setdefault("pressure_peak", pressure_peak_point(pts[cf.nodes], cf.pressure))
    return tissue_peaks(pts, cells[foot], tissue[foot], {k: v[foot] for k, v in values.items()}, landmarks,
                        **kwargs)


def peak_table(peaks: list[Peak]) -> list[dict]:
    """The peaks as JSON-ready dicts (one row each)."""
    return [p.as_dict() for p in peaks]


def region_table(pressure_peaks: dict, peaks: list[Peak]) -> list[dict]:
    """One row per region: its peak plantar pressure next to the internal peaks in its column.

    ``pressure_peaks`` maps region -> peak sensor pressure (MPa), e.g.
    :meth:`~footfe.analysis.pressure_map.PressureMap.region_peaks`; ``peaks`` come from
    :func:`tissue_peaks` with ``regions``. Keys: ``region``, ``plantar_pressure_MPa`` and
    ``"<quantity> | <group>"`` -> peak value.
    """
    rows = []
    for region, pp in pressure_peaks.items():
        row = {"region": region, "plantar_pressure_MPa": float(pp)}
        for p in peaks:
            if p.region == region:
                row[f"{p.quantity} | {p.group}"] = p.value
        rows.append(row)
    return rows
