"""Richardson extrapolation for mesh studies (the ripple measure of a profile is
:func:`footfe.analysis.ripple.ripple`).

:func:`richardson` gives the converged value and observed order of a quantity from its
values on three meshes of decreasing element size ``h`` (any ratios, not only a constant
refinement ratio), assuming ``f(h) = f0 + C h^p``. A mesh whose value is missing (NaN,
e.g. a tissue or a contact region the mesh does not have) gives no estimate, with the
reason, instead of an error.

Units are those of the inputs (mm and MPa in footfe).

Example
-------
>>> import numpy as np
>>> h = np.array([2.0, 1.0, 0.5])
>>> est = richardson(h, 3.0 + 0.4 * h ** 2)
>>> round(est.value, 10), round(est.order, 10), est.converging
(3.0, 2.0, True)
>>> richardson(h, [3.1, float("nan"), 3.0]).reason
'no value on 1 of the 3 finest meshes'
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["RichardsonEstimate", "richardson"]


@dataclass(frozen=True)
class RichardsonEstimate:
    """Richardson extrapolation of three mesh values.

    Attributes
    ----------
    value : float
        Extrapolated ``f0`` (NaN when the sequence does not converge monotonically).
    order : float
        Observed order ``p`` (NaN likewise).
    converging : bool
        True when the differences have one sign and shrink (monotone convergence).
    reason : str
        Why no estimate was made ("" when there is one).
    """

    value: float
    order: float
    converging: bool
    reason: str = ""

    def to_dict(self) -> dict:
        """JSON-ready dict (NaN -> None)."""
        f = lambda v: None if not np.isfinite(v) else float(v)  # noqa: E731
        return {"value": f(self.value), "order": f(self.order), "converging": self.converging, "reason": self.reason}


def richardson(h, f, order_bounds=(0.05, 12.0)) -> RichardsonEstimate:
    """Extrapolate ``f(h) = f0 + C h^p`` from the three values of the three smallest ``h``.

    Parameters
    ----------
    h : (n >= 3,) float
        Element sizes (any order; the three smallest are used).
    f : (n,) float
        The quantity on each mesh.
    order_bounds : (2,) float
        Interval searched for the observed order ``p``.

    The order solves ``(f1 - f2) / (f2 - f3) = (h1^p - h2^p) / (h2^p - h3^p)`` (exact for
    the model, any refinement ratios); then ``f0 = f3 + (f3 - f2) / ((h2/h3)^p - 1)``.
    An oscillating or diverging sequence, or a NaN among the three values, gets NaN with
    the reason.
    """
    from scipy.optimize import brentq

    h = np.asarray(h, dtype=float).ravel()
    f = np.asarray(f, dtype=float).ravel()
    if h.shape != f.shape or h.size < 3:
        raise ValueError(f"richardson needs at least three (h, f) pairs of equal length, got {h.size} and {f.size}")
    if np.any(~np.isfinite(h)) or np.any(h <= 0):
        raise ValueError("richardson: element sizes must be positive")
    o = np.argsort(h)[::-1][-3:]
    (h1, h2, h3), (f1, f2, f3) = h[o], f[o]
    if not h1 > h2 > h3:
        raise ValueError(f"richardson: the three smallest element sizes must differ, got {h1, h2, h3}")
    nan = float("nan")
    missing = int(np.count_nonzero(~np.isfinite([f1, f2, f3])))
    if missing:
        return RichardsonEstimate(nan, nan, False, f"no value on {missing} of the 3 finest meshes")
    d12, d23 = f1 - f2, f2 - f3
    if d23 == 0.0:
        return RichardsonEstimate(float(f3), nan, bool(d12 == 0.0), "" if d12 == 0.0 else "last two values equal")
    R = d12 / d23
    if not R > 0:
        return RichardsonEstimate(nan, nan, False, "oscillating: the differences change sign")
    g = lambda p: (h1**p - h2**p) / (h2**p - h3**p) - R  # noqa: E731
    lo, hi = order_bounds
    if g(lo) * g(hi) > 0:
        if g(lo) > 0:  # R below the smallest ratio the model gives
            why = "diverging (differences grow)" if R < 1.0 else f"order below {lo}"
        else:
            why = f"order above {hi}"
        return RichardsonEstimate(nan, nan, False, why)
    p = brentq(g, lo, hi, xtol=1e-13, rtol=1e-13)
    f0 = f3 + (f3 - f2) / ((h2 / h3) ** p - 1.0)
    return RichardsonEstimate(float(f0), float(p), True)
