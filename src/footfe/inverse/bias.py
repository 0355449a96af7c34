"""The identification method's own discretisation bias at an estimate (mm, N, MPa).

The noise-model and block intervals (:mod:`.identifiability`) see only what the residual
shows; an error the rendering and reading of the images leave in *every* part of the
foot alike (a twin's floor: E(truth) > 0 with noise-free data) moves the optimum without
showing in the spread of the residual. It can be measured where the truth is known, so
make the truth known: **simulate the experiment at the estimate** ``p*``.

1. Take the FE displacements ``u(p*)`` of every load level and *render* loaded images
   from the unloaded one with them (``render(reference, displacements)``, e.g. a
   :class:`SplineRender`: warp by the smooth deformation through the nodes).
2. Read those images at the nodes exactly as the objective reads the real ones (same
   nodes, exclusions and interpolation order): the residual ``r_sim`` of a perfect model
   at ``p*``, i.e. the method's floor there (:func:`simulated_residuals`).
3. One Gauss-Newton step from ``p*`` on ``r_sim`` with the Jacobian at ``p*``
   (:func:`~footfe.inverse.identifiability.floor_shift`) is where the identification of
   that simulated experiment would end: the method's bias at ``p*``. If the floor varies
   slowly with ``p``, the bias at ``p*`` is the bias the real identification had, so
   ``p* - bias`` estimates where an unbiased method would have ended.

Needs only the unloaded image and the FE solution, so it applies to real scans too. What it
cannot see: errors that are not the method's (a wrong bone pose, a wrong constitutive
law, scanner artefacts); the rendering used must be the one the images' own formation is
believed to follow (for the twin, its own recipe).

Example
-------
A linear ramp image, translated by 0.5 mm: trilinear warping and reading are exact on a
ramp, so the simulated residual (the floor) is zero.

>>> import numpy as np
>>> from footfe.imaging import Image
>>> from footfe.inverse import IntensityObjective
>>> ramp = Image(np.broadcast_to(np.arange(12.0)[:, None, None], (12, 6, 6)).copy())
>>> X = np.array([[3.0, 2.0, 2.0], [5.0, 3.0, 2.0], [7.0, 2.0, 3.0], [6.0, 3.0, 3.0], [4.0, 3.5, 2.5]])
>>> obj = IntensityObjective(ramp, X, [ramp])
>>> r = simulated_residuals(obj, ramp, [np.tile([0.5, 0.0, 0.0], (5, 1))], SplineRender(order=1))
>>> float(np.abs(r).max()) < 1e-6
True
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .identifiability import FloorShift, floor_shift
from .objective import IntensityObjective

__all__ = ["SplineRender", "MethodBias", "simulated_residuals", "method_bias"]


@dataclass
class SplineRender:
    """Render loaded images from the unloaded one by the smooth deformation through the
    nodal displacements: the thin-plate spline through ``controls(displacements)`` (default:
    the nodes themselves), its pre-images through the spline itself
    (:class:`~footfe.imaging.spline_deformation.SplineDeformation`), warped with interpolation ``order``
    (:func:`~footfe.imaging.warp.warp_image`). The twin renders with its own recipe instead
    (:class:`footfe.studies.twin.TwinRender`: bone control points, the imaged bones moved
    exactly rigidly), which :class:`MethodBias` accepts the same way.

    Attributes
    ----------
    points : (n, 3) float or None
        The nodes' reference positions (mm); None: the objective's points.
    controls : callable ``(displacements) -> (points, [displacements])`` or None
        Control points of the spline and their displacements per level (mm).
    order : {1, 3}
        Interpolation of the warp (match the objective's reading).
    field_spacing, margin : float
        The spline's grid copy (mm) and its reach beyond the points (mm).
    exact : bool
        Pre-images through the spline itself where the grid copy is off.
    """

    points: np.ndarray | None = None
    controls: object = None
    order: int = 3
    field_spacing: float = 2.0
    margin: float = 6.0
    exact: bool = True

    def __call__(self, reference, displacements, points=None) -> list:
        """One loaded image per level (mm displacements ``(n, 3)`` of the nodes)."""
        from ..imaging.spline_deformation import SplineDeformation
        from ..imaging.warp import warp_image

        us = [np.asarray(u, dtype=float) for u in displacements]
        if self.controls is not None:
            ctrl, ctrl_u = self.controls(us)
        else:
            ctrl = np.asarray(self.points if self.points is not None else points, dtype=float)
            ctrl_u = us
        # one spline for all levels, as the twin renders its truth
        fields = SplineDeformation.series(ctrl, ctrl_u, spacing=self.field_spacing, margin=self.margin,
                                          exact=self.exact)
        return [warp_image(reference, f, order=self.order) for f in fields]


def simulated_residuals(objective: IntensityObjective, reference, displacements, render) -> np.ndarray:
    """The residuals (all levels, rows as :class:`~footfe.inverse.fe_objective.Point`:
    NaN where a node is not used) of the experiment simulated at ``displacements`` (one
    ``(n, 3)`` mm array per level, the FE solution at the estimate): loaded images
    rendered from ``reference`` (the unloaded image the objective was built on) by
    ``render(reference, displacements, points)``, read as ``objective`` reads its own."""
    us = [np.asarray(u, dtype=float) for u in displacements]
    if len(us) != len(objective.loaded):
        raise ValueError(f"simulated_residuals: need {len(objective.loaded)} displacement arrays "
                         f"(one per level), got {len(us)}")
    loaded = render(reference, us, objective.points)
    sim = IntensityObjective(reference, objective.points, loaded, exclude=objective.exclude, order=objective.order)
    res = sim.evaluate(us)
    return np.concatenate([np.where(lv.used, lv.residual, np.nan) for lv in res.levels])


def method_bias(J, simulated, p, names=None) -> FloorShift:
    """The method's bias at ``p`` (:class:`~footfe.inverse.identifiability.FloorShift`: the
    step in ``ln p`` and in percent): one Gauss-Newton step from ``p`` on the simulated
    residuals (:func:`simulated_residuals`; NaN rows, unused, are left out) with
    ``J = dr/dp`` at ``p`` (not log scaled). Rows unused in either are dropped.

    A constructed floor: residuals ``r = -J d + e`` with ``e`` orthogonal to ``J``'s
    columns give the step ``d`` exactly.

    >>> import numpy as np
    >>> J = np.array([[1.0, 0.0], [0.0, 2.0], [1.0, 1.0], [0.0, 1.0]])
    >>> e = np.array([1.0, 1.0, -1.0, -1.0])            # J^T e = 0
    >>> b = method_bias(J, -J @ [0.05, -0.02] + e, p=[1.0, 1.0])
    >>> np.round(b.log_step, 6).tolist()
    [0.05, -0.02]
    """
    r = np.asarray(simulated, dtype=float).reshape(-1)
    J = np.asarray(J, dtype=float)
    if J.ndim != 2 or J.shape[0] != len(r):
        raise ValueError(f"method_bias: J must be ({len(r)}, n_par), got {J.shape}")
    used = np.isfinite(r) & np.all(np.isfinite(J), axis=1)
    return floor_shift(J[used], r[used], p, names=names)


@dataclass
class MethodBias:
    """What :func:`~footfe.inverse.identify.identify` needs to estimate the method's bias
    at each start's end point (module docstring): the unloaded ``reference`` image the
    objective was built on and the ``render`` of loaded images from it
    (default :class:`SplineRender` with cubic warping)."""

    reference: object
    render: object = None

    def residuals(self, objective: IntensityObjective, displacements) -> np.ndarray:
        """:func:`simulated_residuals` with this reference and render."""
        render = self.render if self.render is not None else SplineRender(order=objective.order)
        return simulated_residuals(objective, self.reference, displacements, render)
