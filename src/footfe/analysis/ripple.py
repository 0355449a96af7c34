"""Ripple of a plantar pressure profile: the part a smooth fit does not follow (mm, MPa).

Contact pressure on a coarse mesh often oscillates from node to node (element-scale
"ripple") on top of the physical profile. This module holds footfe's one ripple measure,
used by the 2D ray study (:mod:`footfe.studies.plane_strain_ripples`, nodal profiles on
graded meshes) and for 3D profiles sampled along a line (:func:`profile_along_line`):

* :func:`smooth_fit` -- a local quadratic regression with Gaussian weights
  ``exp(-d^2 / (2 scale^2))`` (cut at 4 ``scale``), evaluated at every sample; it follows
  any quadratic exactly and takes samples at any spacing (uniform or not, any order);
* :func:`ripple` -- the high-pass residual ``r = p - smooth_fit(p)`` over the samples at
  least ``scale`` from both ends of the profile (a one-sided fit is biased there) and that
  ``where`` selects (default all; e.g. ``p > 0`` keeps a contact edge's kink out), with
  ``rms = sqrt(mean r^2)``, ``max = max |r|``, the profile's ``mean`` there and
  ``relative = rms / mean``.

A sinusoid of amplitude A and wavelength well below ``scale`` (``scale / 3`` keeps 99.9 %
of it) gives ``rms = A / sqrt(2)`` and ``max = A``; one of wavelength ``4 scale`` is
mostly smooth. Choose ``scale`` a few elements long and shorter than the contact patch
(the 2D study: 3 mm).

Example
-------
>>> import numpy as np
>>> x = np.arange(0.0, 40.0, 0.25)
>>> r = ripple(x, 0.2 + 0.001 * x + 0.01 * np.sin(2 * np.pi * x / 1.0), scale=3.0)
>>> round(r.max / 0.01, 2), round(r.rms / 0.01 * 2 ** 0.5, 2)
(1.0, 1.0)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .pressure_map import plate_frame, surface_triangles

__all__ = ["Ripple", "ripple", "smooth_fit", "profile_along_line"]


@dataclass(frozen=True)
class Ripple:
    """Ripple of a profile (units of the profile's values; see the module notes).

    Attributes
    ----------
    rms, max : float
        RMS and largest magnitude of the residual over the measured samples.
    mean : float
        Mean of the profile over them (for a relative ripple ``rms / mean``).
    x, residual : arrays
        Abscissae of the measured samples and the residual ``profile - smooth`` there.
    scale : float
        Width of the Gaussian weights of the fit.
    """

    rms: float
    max: float
    mean: float
    x: np.ndarray
    residual: np.ndarray
    scale: float = 3.0

    @property
    def relative(self) -> float:
        """``rms / mean`` (NaN for a zero mean)."""
        return float(self.rms / self.mean) if self.mean else float("nan")

    def to_dict(self) -> dict:
        """JSON-ready summary (no arrays)."""
        return {"rms": self.rms, "max": self.max, "mean": self.mean, "relative": self.relative,
                "n_points": int(self.x.size)}


def smooth_fit(x, y, scale: float) -> np.ndarray:
    """Local quadratic regression of ``y(x)`` with Gaussian weights ``exp(-d^2 / (2 scale^2))``
    evaluated at every ``x`` (passes quadratics exactly)."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    d = x[None, :] - x[:, None]  # (eval point, sample)
    w = np.exp(-0.5 * (d / scale) ** 2)
    w[np.abs(d) > 4 * scale] = 0.0
    # weighted moments of the local basis (1, d, d^2)
    m = [np.einsum("ij,ij->i", w, d**k) for k in range(5)]
    b = [np.einsum("ij,ij,j->i", w, d**k, y) for k in range(3)]
    A = np.stack([np.stack([m[i + j] for j in range(3)], -1) for i in range(3)], -2)
    B = np.stack(b, -1)
    return np.linalg.solve(A, B[..., None])[..., 0, 0]


def ripple(x, y, scale: float = 3.0, where=None) -> Ripple:
    """Ripple of the profile ``y(x)``: residual against :func:`smooth_fit` of width ``scale``.

    Parameters
    ----------
    x : (n,) float
        Abscissae (e.g. mm along the section), any order and spacing.
    y : (n,) float
        Profile values (e.g. contact pressure, MPa).
    scale : float
        Width of the Gaussian weights (units of x).
    where : (n,) bool, optional
        Samples to measure (the fit uses all); default all.

    Only samples at least ``scale`` from both ends of ``x`` are measured; fewer than 3 of
    them raise ``ValueError``.
    """
    x = np.asarray(x, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    if x.shape != y.shape:
        raise ValueError(f"ripple: x and y differ in length ({x.size} vs {y.size})")
    if not scale > 0:
        raise ValueError(f"ripple: scale must be > 0, got {scale!r}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise ValueError("ripple: positions and values must be finite (drop the samples off the surface first)")
    sel = np.ones(x.size, bool) if where is None else np.asarray(where, dtype=bool).ravel()
    if sel.shape != x.shape:
        raise ValueError(f"ripple: 'where' needs {x.size} entries, got {sel.size}")
    o = np.argsort(x, kind="stable")
    x, y, sel = x[o], y[o], sel[o]
    inner = (x >= x[0] + scale) & (x <= x[-1] - scale) & sel
    if np.count_nonzero(inner) < 3:
        raise ValueError(f"ripple: the profile ({x[-1] - x[0]:.3g} long) has fewer than 3 selected points "
                         f"farther than scale={scale} from its ends")
    res = (y - smooth_fit(x, y, scale))[inner]
    return Ripple(float(np.sqrt(np.mean(res**2))), float(np.abs(res).max()), float(y[inner].mean()), x[inner], res,
                  float(scale))


def profile_along_line(points, facets, values, start, end, spacing: float, normal=(0.0, 0.0, 1.0)):
    """Sample a nodal field of a surface along the segment ``start -> end`` (plate coordinates, mm).

    Returns ``(s, values_at_s, inside)``: distances from ``start`` (spacing ``spacing``
    mm, both ends included when the length is a multiple of it), the linearly
    interpolated field (NaN off the surface) and whether each sample lies on it. Where
    facets overlap in projection the first one found is used.
    """
    tri, val = surface_triangles(points, facets, values)
    e1, e2 = plate_frame(normal)
    T = np.stack([tri @ e1, tri @ e2], axis=-1)
    a, b = np.asarray(start, dtype=float).reshape(2), np.asarray(end, dtype=float).reshape(2)
    L = float(np.linalg.norm(b - a))
    if not L > 0 or not spacing > 0:
        raise ValueError("profile: need a segment of positive length and a positive spacing")
    s = np.arange(0.0, L + 1e-9 * L, spacing)
    q = a + s[:, None] / L * (b - a)
    lo, hi = T.min(axis=1), T.max(axis=1)
    near = np.flatnonzero(np.all((lo <= np.maximum(a, b) + 1e-9) & (hi >= np.minimum(a, b) - 1e-9), axis=1))
    T, V = T[near], val[near]
    out = np.full(s.size, np.nan)
    v0, a1, a2 = T[:, 0], T[:, 1] - T[:, 0], T[:, 2] - T[:, 0]
    det = a1[:, 0] * a2[:, 1] - a1[:, 1] * a2[:, 0]
    ok = np.abs(det) > 0
    v0, a1, a2, det, V = v0[ok], a1[ok], a2[ok], det[ok], V[ok]
    for i, x in enumerate(q):
        r = x - v0
        l1 = (r[:, 0] * a2[:, 1] - r[:, 1] * a2[:, 0]) / det
        l2 = (a1[:, 0] * r[:, 1] - a1[:, 1] * r[:, 0]) / det
        hit = np.flatnonzero((l1 >= -1e-12) & (l2 >= -1e-12) & (l1 + l2 <= 1 + 1e-12))
        if hit.size:
            j = hit[0]
            out[i] = V[j, 0] + l1[j] * (V[j, 1] - V[j, 0]) + l2[j] * (V[j, 2] - V[j, 0])
    return s, out, np.isfinite(out)
