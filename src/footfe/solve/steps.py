"""Load steps and their outcomes, as data (units mm, N): :class:`RampStep` (what a step
ramps, in how many increments), :class:`StepResult` / :class:`SolveResult` (the converged
states and the solver's statistics) and :class:`SolveFailed` (a step that did not converge,
with the full history). The driver that runs them is :class:`footfe.solve.stepping.Solver`;
the two are apart so a reader finds the step's data without the driver's control flow.

Example
-------
>>> from footfe.solve.steps import RampStep
>>> RampStep("compress", increments=3).increments
3
"""

from __future__ import annotations

from dataclasses import dataclass, field as dc_field

import numpy as np

__all__ = ["RampStep", "SolveFailed", "SolveResult", "StepResult"]


class SolveFailed(RuntimeError):
    """A solve that could not converge (after all cutbacks).

    Attributes
    ----------
    step : str
        Name of the step that failed.
    increment : int
        Index of the increment (within the step) that failed.
    fraction : float
        Step fraction (0..1) reached before the failure.
    history : list of dict
        One entry per attempted increment: ``t`` (step fraction), ``dt``, ``converged``,
        ``reason`` and ``residuals`` (force norm per Newton iteration).
    """

    def __init__(self, message: str, step: str, increment: int, fraction: float, history: list):
        super().__init__(message)
        self.step = step
        self.increment = increment
        self.fraction = fraction
        self.history = history

    def __reduce__(self):
        # the default pickles only ``args`` (the message) and cannot call this __init__:
        # a SolveFailed raised in a worker process then broke the whole process pool
        # (BrokenProcessPool) instead of failing its task with this message
        return (type(self), (str(self), self.step, self.increment, self.fraction, self.history))


@dataclass
class RampStep:
    """One load step: ramp boundary values and item values linearly to their targets.

    Parameters
    ----------
    name : str
        Step name (used in results and errors).
    ramp : dict
        ``{felupe.Boundary: final value}`` (the boundary's ``value`` is ramped from its
        current value, mm) and/or ``{item: final value}`` for items with
        ``update(value)`` (ramped from the value the solver last gave it, or
        ``start[item]``, default 0).
    increments : int
        Number of equal increments (before any cutback); with ``grow`` the size of the
        first increment is ``1 / increments``.
    grow : bool
        Adaptive increments: after an increment that converged within the solver's
        ``grow_iterations`` Newton iterations the next one is ``1 / cutback_factor``
        times larger (up to the end of the step), as Abaqus' automatic incrementation.
    boundaries : dict or None
        Dirichlet boundaries active in this step; None keeps the solver's.
    start : dict or None
        Start values of ramped items for the first step that ramps them.
    approach : TravelApproach or None
        Start the step with a travel-controlled probe of a force-controlled body, then
        ramp its load from what the probe carries (:mod:`footfe.solve.approach`).
    """

    name: str
    ramp: dict = dc_field(default_factory=dict)
    increments: int = 1
    boundaries: dict | None = None
    grow: bool = False
    start: dict | None = None
    approach: object = None

    def __post_init__(self):
        if int(self.increments) < 1:
            raise ValueError(f"step {self.name!r}: increments must be >= 1, got {self.increments}")
        self.increments = int(self.increments)


@dataclass
class StepResult:
    """Converged state at the end of a step (copies, units mm / N).

    Attributes
    ----------
    name : str
    u : (npoints, dim) array of nodal displacements (mm) of the global field.
    force : (ndof,) array, total residual / reaction vector (N) at convergence.
    reactions : dict name -> (dim,) reaction force (N) summed over that node set.
    increments : list of dict, one per converged increment (``t``, ``iterations``,
        ``residuals``).
    post : object or None, quadrature-point results filled by ``Solver(post=...)``.
    """

    name: str
    u: np.ndarray
    force: np.ndarray
    reactions: dict
    increments: list
    post: object = None

    @property
    def iterations(self) -> int:
        """Total Newton iterations in this step."""
        return int(sum(inc["iterations"] for inc in self.increments))


@dataclass
class SolveResult:
    """All converged steps plus solver statistics."""

    steps: list
    linear_solver: str
    method: str
    converged: bool = True
    timings: dict = dc_field(default_factory=dict)
    history: list = dc_field(default_factory=list)

    def to_dict(self) -> dict:
        """Machine-readable summary (no arrays)."""
        return {
            "linear_solver": self.linear_solver,
            "method": self.method,
            "converged": self.converged,
            "steps": [
                {
                    "name": s.name,
                    "iterations": s.iterations,
                    "increments": len(s.increments),
                    "reactions": {k: np.asarray(v).tolist() for k, v in s.reactions.items()},
                }
                for s in self.steps
            ],
            "timings": dict(self.timings),
        }
