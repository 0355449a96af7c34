"""The forward model of the identification: nodal displacements of every load level, and
their sensitivities, for a vector of tissue parameters (mm, MPa).

:class:`ForwardModel` holds one compiled :class:`~footfe.analysis.Problem` (the MRI
scenario) and re-solves it with :meth:`~footfe.analysis.Problem.with_materials` for each
parameter vector: no re-meshing, no re-compiling, penalties fixed. Each solve starts
warm from the nearest state evaluated so far (in log-parameter space) and, when asked,
returns du/dp of every level from the :class:`~footfe.analysis.Sensitivity` plugin (one
factorization and one back-substitution per parameter and level). A solve that fails
is returned as a failed :class:`ForwardSolution` with its reason; it never raises.

Parameters are named ``"<tissue>.mu"`` / ``"<tissue>.alpha"`` (first Ogden term; mu in
MPa), e.g. ``["skin.mu", "skin.alpha", "fat.mu", "fat.alpha", "muscle.mu", "muscle.alpha"]``.

Example
-------
>>> from footfe.model.examples import plate_block_model
>>> from footfe.analysis import compile
>>> fm = ForwardModel(compile(plate_block_model()), ["fat.mu"])
>>> e = fm.solve([0.06])
>>> e.ok, len(e.u), e.du[0].shape == (1, len(e.u[0]), 3)
(True, 1, True)
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np

from ..analysis import Job, Sensitivity
from ..analysis.problem import Problem
from ..analysis.sensitivity import parse_parameter
from ..materials.models import NeoHooke, Ogden
from ..solve import SolveFailed
from ..solve.items import NoContactError

__all__ = ["ForwardSolution", "ForwardModel"]


@dataclass
class ForwardSolution:
    """One forward solve.

    Attributes
    ----------
    values : (n,) parameter vector (mu in MPa)
    ok : bool; ``reason`` says why not
    u : list of (npoints, 3) nodal displacements (mm), one per load level
    du : list of (n, npoints, 3) du/dp per level (empty without sensitivities)
    iterations : Newton iterations per level
    wall_s : float
    warm_from : index of the evaluation it started from, or None
    summaries : per-level summary dicts (contact forces, balances)
    """

    values: np.ndarray
    ok: bool
    reason: str = ""
    u: list = field(default_factory=list)
    du: list = field(default_factory=list)
    iterations: list = field(default_factory=list)
    wall_s: float = 0.0
    warm_from: int | None = None
    summaries: list = field(default_factory=list)


class ForwardModel:
    """Re-solve ``problem`` for parameter vectors (see module docstring).

    Parameters
    ----------
    problem : Problem
        The compiled scenario; its materials are the reference (penalties).
    parameters : list of str
        Parameter names, ``"<tissue>.mu"`` or ``"<tissue>.alpha"``.
    sensitivities : bool
        Also compute du/dp of every level.
    warm_start : bool
        Start each solve from the nearest evaluated state.
    options : dict
        Solver options for the Job (e.g. ``{"rtol_force": 1e-8}``).
    """

    def __init__(self, problem: Problem, parameters, *, sensitivities: bool = True, warm_start: bool = True,
                 options: dict | None = None):
        if not isinstance(problem, Problem):
            raise ValueError(f"ForwardModel needs a compiled footfe.analysis.Problem, got {type(problem).__name__}")
        self.problem = problem
        self.parameters = [str(p) for p in parameters]
        if len(set(self.parameters)) != len(self.parameters):
            raise ValueError(f"parameters must be distinct, got {self.parameters}")
        self.parsed = [parse_parameter(p) for p in self.parameters]
        for name, (tissue, param, term) in zip(self.parameters, self.parsed):
            mat = problem.materials.get(tissue)
            if not isinstance(mat, (Ogden, NeoHooke)) or param not in ("mu", "alpha") or term != 0:
                raise ValueError(f"parameter {name!r}: only mu and alpha of the first Ogden term of a model tissue")
            if isinstance(mat, NeoHooke) and param == "alpha":
                raise ValueError(f"parameter {name!r}: tissue {tissue!r} is neo-Hookean (alpha = 2 fixed)")
        self.sensitivities = bool(sensitivities)
        self.warm_start = bool(warm_start)
        self.options = dict(options or {})
        self.history: list[ForwardSolution] = []

    def reference(self) -> np.ndarray:
        """The parameter vector of the problem's own materials."""
        return np.array([float(np.atleast_1d(getattr(self.problem.materials[tissue], param))[0])
                         for tissue, param, _ in self.parsed])

    def materials_for(self, values) -> dict:
        """``{tissue: Material}`` with the parameters set to ``values``."""
        values = self._check(values)
        mats: dict = {}
        for v, (tissue, param, _) in zip(values, self.parsed):
            mat = mats.get(tissue, self.problem.materials[tissue])
            if isinstance(mat, NeoHooke):
                mat = Ogden(mu=mat.mu, alpha=2.0, D=mat.D)
            cur = list(np.atleast_1d(getattr(mat, param)))
            cur[0] = float(v)
            mats[tissue] = dataclasses.replace(mat, **{param: tuple(cur)})
        return mats

    def _check(self, values) -> np.ndarray:
        v = np.asarray(values, dtype=float).ravel()
        if v.shape != (len(self.parameters),):
            raise ValueError(f"expected {len(self.parameters)} parameter values {self.parameters}, got {v.shape[0]}")
        if not np.all(np.isfinite(v)) or np.any(v <= 0):
            raise ValueError(f"parameters must be finite and positive, got {v.tolist()}")
        return v

    def _nearest(self, v: np.ndarray) -> int | None:
        ok = [i for i, e in enumerate(self.history) if e.ok]
        if not ok:
            return None
        d = [float(np.linalg.norm(np.log(self.history[i].values) - np.log(v))) for i in ok]
        return ok[int(np.argmin(d))]

    def solve(self, values, warm_from="nearest") -> ForwardSolution:
        """Solve every level for ``values``; a failed solve gives ``ok=False``.

        ``warm_from``: ``"nearest"`` (the nearest evaluated state when ``warm_start``),
        ``None`` (from rest) or the index in ``history`` of the solve to start from. A
        frictional contact makes the converged state depend on where Newton starts, so
        re-solving a point from the same start is what reproduces it."""
        v = self._check(values)
        t0 = time.perf_counter()
        if isinstance(warm_from, str) and warm_from == "nearest":
            warm = self._nearest(v) if self.warm_start else None
        elif warm_from is None:
            warm = None
        else:
            warm = int(warm_from)
            if not (0 <= warm < len(self.history) and self.history[warm].ok):
                raise ValueError(f"warm_from={warm_from!r}: no converged solve with that index in the history "
                                 f"({len(self.history)} solves)")
        plugins = []
        if self.sensitivities:
            plugins.append(Sensitivity(self.parameters))
        if warm is not None:
            from ..analysis import WarmStart

            plugins.append(WarmStart(self.history[warm].u))
        try:
            problem = self.problem.with_materials(self.materials_for(v))
            res = Job(problem, plugins, options=self.options).run()
        except (SolveFailed, NoContactError, ValueError, FloatingPointError, np.linalg.LinAlgError) as exc:
            e = ForwardSolution(v, False, f"{type(exc).__name__}: {exc}", wall_s=time.perf_counter() - t0, warm_from=warm)
            self.history.append(e)
            return e
        du = [np.stack([s.sensitivity[p] for p in self.parameters]) for s in res.steps] if self.sensitivities else []
        e = ForwardSolution(v, True, "", [s.u for s in res.steps], du, [s.summary["newton_iterations"] for s in res.steps],
                       time.perf_counter() - t0, warm, [s.summary for s in res.steps])
        self.history.append(e)
        return e
