"""One evaluation of the inverse FE objective: a parameter vector -> FE solve -> image
residuals, E and ``dr/dp`` (mu in MPa, alpha dimensionless, mm, E in intensity^2, s).

:class:`FEObjective` is what every identification method of :mod:`footfe.inverse.identify`
calls. It couples a :class:`~footfe.inverse.forward.ForwardModel` (parameters -> nodal
displacements and exact ``du/dp`` per load level) with an
:class:`~footfe.inverse.objective.IntensityObjective` (displacements -> residuals and
``dr/du``), keeps an in-run cache of the parameter vectors it has seen, replays those an
optional :class:`~footfe.inverse.store.EvaluationStore` holds (a re-run or ``--resume``
solves nothing it has already solved) and records every new solve there. Each call
returns a :class:`Point`; a hard ``budget`` of distinct parameter vectors raises
:class:`BudgetSpent`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .store import EvaluationStore

__all__ = ["BudgetSpent", "FEObjective", "Point"]


@dataclass
class Point:
    """One evaluation of :class:`FEObjective`.

    Attributes
    ----------
    p : (n,) parameters
    ok : bool; ``error`` says why not
    energy : E (None if failed); ``energies`` per level; ``outside`` nodes left out per level
    residual : (m,) full-length residuals, NaN where a node is not used (None if failed)
    jacobian : (m, n) ``dr/dp`` (zero rows where not used), or None if not computed
    cached : taken from the store or the in-run cache (no solve)
    seconds, iterations : of the solve
    warm_from : index in the forward model's history of the solve this one started from
        (None: from rest; ``"unknown"``: replayed from the store)
    displacements : the foot nodes' displacements (mm) per level, when kept
    """

    p: np.ndarray
    ok: bool
    energy: float | None = None
    energies: tuple = ()
    outside: tuple = ()
    residual: np.ndarray | None = None
    jacobian: np.ndarray | None = None
    cached: bool = False
    seconds: float = 0.0
    iterations: int = 0
    error: str = ""
    warm_from: int | str | None = "unknown"
    displacements: tuple = ()  # the foot's nodal u (mm) per level, kept only when FEObjective.keep_displacements

    @property
    def used(self) -> np.ndarray:
        """Rows that count (not NaN)."""
        return np.isfinite(self.residual)

    @property
    def r(self) -> np.ndarray:
        """Residuals with 0 for unused rows."""
        return np.nan_to_num(self.residual, nan=0.0)


class BudgetSpent(Exception):
    """The optimiser asked for a new parameter set after ``max_evaluations`` of them: the
    start ends at its best point so far (a hard cap; scipy's own counters let
    ``least_squares`` / L-BFGS-B overshoot by their Jacobian and line-search calls)."""


class FEObjective:
    """E, residuals and ``dr/dp`` of parameter vectors: FE solve + image objective, with an
    in-run cache and an optional store (see module docstring).

    Parameters
    ----------
    forward : ForwardModel
    objective : IntensityObjective
    store : EvaluationStore, optional
    """

    def __init__(self, forward, objective, store: EvaluationStore | None = None, progress=None,
                 budget: int | None = None):
        self.forward = forward
        self.budget = budget  # distinct parameter vectors at most; None: no limit
        self.progress = progress
        self.objective = objective
        self.store = store
        self.points: list[Point] = []
        self._cache: dict[bytes, Point] = {}
        self.solves = 0
        self.failed = 0
        self.keep_displacements = False  # Points keep their nodal u (the method-bias estimate needs the end's)

    def __call__(self, p, jacobian: bool = True) -> Point:
        p = np.asarray(p, dtype=np.float64).reshape(-1)
        key = p.tobytes()
        pt = self._cache.get(key)
        if pt is not None and (pt.jacobian is not None or not jacobian or not pt.ok):
            pt = Point(**{**pt.__dict__, "cached": True})
        else:
            if self.budget is not None and key not in self._cache and len(self._cache) >= self.budget:
                raise BudgetSpent(f"evaluation budget spent ({self.budget} parameter sets)")
            pt = self._stored(p, jacobian)
            if pt is None:
                pt = self._solve(p, jacobian)
            self._cache[key] = pt
        self.points.append(pt)
        if self.progress is not None:
            self.progress(pt)
        return pt

    def _stored(self, p, jacobian: bool) -> Point | None:
        rec = self.store.lookup(p) if self.store is not None else None
        if rec is None:
            return None
        if rec.status != "ok" or rec.energy is None:
            return Point(p, False, cached=True, seconds=rec.seconds, error=rec.error)
        if rec.residuals is None or (jacobian and rec.jacobian is None):
            return None  # recorded without what this method needs: solve again
        return Point(p, True, rec.energy, tuple(rec.energies), tuple(rec.excluded), rec.residuals, rec.jacobian,
                     True, rec.seconds, rec.iterations)

    def with_jacobian(self, pt: Point) -> Point:
        """``pt`` (an evaluated point) with its Jacobian, counted as one more evaluation.
        Without one it is solved again with sensitivities, from the warm start ``pt`` was
        solved from: with friction at the contacts the converged state depends on where
        Newton starts (on the noisy 8 mm twin a re-solve warm from the point itself read E
        0.064 % above the first solve), and only the same start reproduces ``pt``."""
        if not pt.ok or pt.jacobian is not None:
            return self(pt.p, jacobian=True)
        source = "nearest" if isinstance(pt.warm_from, str) else pt.warm_from
        new = self._solve(pt.p, True, warm_from=source)
        self._cache[pt.p.tobytes()] = new
        self.points.append(new)
        if self.progress is not None:
            self.progress(new)
        return new

    def _solve(self, p, jacobian: bool, warm_from="nearest") -> Point:
        t0 = time.perf_counter()
        self.forward.sensitivities = bool(jacobian)
        try:
            sol = self.forward.solve(p, warm_from=warm_from)
        except ValueError as exc:  # parameters the model refuses (e.g. <= 0)
            sol, error = None, f"ValueError: {exc}"
        else:
            error = sol.reason
        self.solves += 1
        if sol is None or not sol.ok:
            self.failed += 1
            pt = Point(p, False, seconds=time.perf_counter() - t0, error=error)
            if self.store is not None:
                self.store.record(p, None, status="failed", seconds=pt.seconds, error=error)
            return pt
        # the foot's own nodes come first; the plate, mat and reference points follow
        n = len(self.objective.points)
        res = self.objective.evaluate([u[:n] for u in sol.u])
        r = np.concatenate([np.where(lv.used, lv.residual, np.nan) for lv in res.levels])
        J = None
        if jacobian:
            # every node of every level (drdu is 0 where unused): a fixed-length Jacobian
            J = np.concatenate([np.einsum("nk,pnk->np", lv.drdu, d[:, :n]) for lv, d in zip(res.levels, sol.du)])
        pt = Point(p, True, res.energy, tuple(res.energies), tuple(res.outside), r, J, False,
                   time.perf_counter() - t0, int(sum(sol.iterations)), warm_from=sol.warm_from,
                   displacements=tuple(np.array(u[:n]) for u in sol.u) if self.keep_displacements else ())
        if self.store is not None:
            self.store.record(p, pt.energy, pt.energies, pt.outside, "ok", pt.iterations, pt.seconds,
                              jacobian=J, residuals=r)
        return pt
