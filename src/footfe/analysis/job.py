"""Run a :class:`~footfe.analysis.Problem`: the :class:`Job` and its plugin hooks (mm, N, s).

As in FElupe, the pieces are kept apart: the :class:`~footfe.solve.RampStep` s say what is
ramped, the :class:`~footfe.solve.Solver` does the Newton iterations and the cutbacks,
and the Job turns each converged step into a :class:`~footfe.analysis.StepRecord` and
calls its plugins. A plugin is any object with some of these methods (all optional; the
:class:`Plugin` base has them as no-ops), called in the order the plugins are given:

* ``start(job)`` -- before the first step;
* ``resume(job)`` -- may return ``(first, state, records)`` to continue a run from step
  ``first`` with the solver state ``state`` and the already converged ``records``
  (:class:`~footfe.analysis.plugins.Checkpoint`);
* ``guess(job, index)`` -- may return a full vector of unknowns to start step ``index``
  from (:class:`~footfe.analysis.plugins.WarmStart`);
* ``increment(job, index, entry)`` -- after each converged increment (``entry``: step
  fraction, Newton iterations, residuals);
* ``step(job, index, record)`` -- after each converged step;
* ``finish(job, result)`` -- after the last step, with the :class:`RunResult`;
* ``fail(job, exc)`` -- when the run stops on an error (the error is then re-raised).

Example
-------
>>> from footfe.model.examples import plate_block_model
>>> from footfe.analysis import compile, Job, FieldCollector
>>> res = Job(compile(plate_block_model()), [FieldCollector()]).run()
>>> s = res.steps[0]
>>> round(s.summary["contacts"]["plate"]["total_force_N"][2], 6), sorted(s.cell)[:2]
(1.0, ['cauchy', 'i1_third'])
"""

from __future__ import annotations

import contextlib
import time

from ..model.spec import FoamMat
from ..solve.cell_assembly import using_threads
from ..solve.stepping import Solver
from ..solve.steps import SolveFailed
from .mat_stability import instability_note
from .problem import Problem
from .results import RunResult, StepRecord
from .summary import step_summary

__all__ = ["DEFAULT_OPTIONS", "FOAM_MAT_DESCENT_OPTIONS", "FOAM_MAT_OPTIONS", "FOAM_MAT_TRAVEL_OPTIONS", "Job", "Plugin", "default_precision"]

#: Solver options of every Job unless the model's ``solver`` dict or the Job override
#: them: a force tolerance of 1e-6 of the reaction norm balances forces to ~1e-6 (the
#: scenarios need 1e-3); 1e-8 costs one more Newton iteration per increment.
DEFAULT_OPTIONS = {"rtol_force": 1e-6}
#: Added for a model with a foam mat: at first touch on the soft mat the first Newton
#: iterations would move single skin and mat nodes at the rim of the footprint by tens of
#: mm and invert elements (cutbacks); a 1 mm cap on a Newton step keeps them admissible
#: (docs/model.md). Only in the step's first increment: in the later ones a capped step
#: whose direction is right crawls (on the 4 mm phantom 20-51 capped iterations of 52-75;
#: with the cap on the first increment only 46 iterations, CPU 0.46x; but 1.3-1.45x on
#: the 5 mm demo mesh, docs/solve.md, "Session 10"). Here, not in one scenario, so every model on a mat gets it. 50
#: iterations before a cutback. The extrapolated predictor stays on: with it rejected
#: where it does not lower the residual (:data:`FOAM_MAT_DESCENT_OPTIONS`) the small foot
#: at 60 N in fifths failed (docs/solve.md, "The foot on the foam mat: the step cap as a
#: trust region").
FOAM_MAT_OPTIONS = {"max_step": 1.0, "max_iter": 50, "cap_first_increment_only": True}
#: Opt-in (a model's ``solver`` dict, with ``rigid_bones="eliminate"``): the predictor only
#: where it lowers the start's residual and a cutback after 10 iterations without a lower
#: residual; on the 4 mm phantom 73 -> 52 Newton iterations, CPU 0.44x, the same state to
#: 2e-7 mm, but the small foot at 60 N in fifths fails with it (docs/solve.md).
FOAM_MAT_DESCENT_OPTIONS = {"max_step": 1.0, "extrapolate": "descent", "max_iter": 50, "stall_iterations": 10,
                            "cap_first_increment_only": False}
#: Instead, for a mat started by the travel probe (``FoamMat(approach="travel")``): no
#: extrapolated predictor (the extrapolated sinking into the softening foam starts an
#: increment far from balance) and a 0.5 mm cap (fewer iterations than 1 or 2 mm on the
#: phantom); measured in docs/model.md, "Fewer Newton iterations on the mat".
FOAM_MAT_TRAVEL_OPTIONS = {"max_step": 0.5, "max_iter": 50, "extrapolate": False}


def default_precision(model) -> str:
    """The PARDISO factorization precision of a Job on ``model`` unless its ``solver`` dict
    or the Job's options say otherwise: ``"single"`` (float32 factors, 2 refinement steps
    against the double matrix; Newton's convergence is judged on the double residual), but
    ``"double"`` for a joint chain held by the bone penalty (``rigid_bones="penalty"``,
    opt-in), whose stiff penalty springs make the system too ill-conditioned for float32
    factors. On the scenarios with eliminated or posed bones single precision takes the
    same Newton iterations to the same state (1e-14 mm) with cheaper factorizations
    (docs/solve.md, "Precision and matrix type").

    >>> from footfe.model import FoamMat, Model
    >>> default_precision(Model(mesh=None, materials={}, bones="joints", contacts=[FoamMat()]))
    'single'
    >>> default_precision(Model(mesh=None, materials={}, bones="joints", rigid_bones="penalty"))
    'double'
    """
    return "double" if model.bones == "joints" and model.rigid_method() == "penalty" else "single"


class Plugin:
    """Base class of Job plugins: every hook is a no-op (see the module docstring)."""

    def start(self, job: "Job") -> None:
        """Before the first step."""

    def resume(self, job: "Job"):
        """``(first, state, records)`` to continue a run, or None."""
        return None

    def guess(self, job: "Job", index: int):
        """Unknowns to start step ``index`` from, or None."""
        return None

    def increment(self, job: "Job", index: int, entry: dict) -> None:
        """After each converged increment."""

    def step(self, job: "Job", index: int, record: StepRecord) -> None:
        """After each converged step."""

    def finish(self, job: "Job", result: RunResult) -> None:
        """After the last step."""

    def fail(self, job: "Job", exc: BaseException) -> None:
        """When the run stops on an error."""


class Job:
    """Solve the steps of a :class:`Problem`, calling ``plugins`` (see module docstring).

    Parameters
    ----------
    problem : Problem
    plugins : sequence of plugin objects
    options : dict
        Solver options (:class:`footfe.solve.Solver` keywords, plus ``linear_solver``,
        ``precision`` (default :func:`default_precision`) and ``threads``: the threads of
        the solve, the BLAS / MKL pools (PARDISO's included) and the solid bodies' assembly
        (its result does not depend on it); None leaves both as they are (the assembly's
        default: the cores of the process); PARDISO's threaded factorisation adds in a
        run-dependent order, so only ``threads=1`` repeats a solve to the last bit) over :data:`DEFAULT_OPTIONS` (and :data:`FOAM_MAT_OPTIONS` or :data:`FOAM_MAT_TRAVEL_OPTIONS` on a mat) and the model's ``solver`` dict.
    verbose : bool
        One line per increment on stdout.

    Attributes (while running and after)
    ------------------------------------
    solver : the :class:`~footfe.solve.Solver`; ``records``: the converged steps so far;
    ``files``: files the plugins wrote; ``options``: the solver options in force.
    """

    def __init__(self, problem: Problem, plugins=(), *, options: dict | None = None, verbose: bool = False):
        if not isinstance(problem, Problem):
            raise ValueError(f"Job needs a footfe.analysis.Problem (see footfe.analysis.compile), got {type(problem).__name__}")
        self.problem = problem
        self.plugins = list(plugins)
        mats = [c for c in problem.model.contacts if isinstance(c, FoamMat)]
        mat = {} if not mats else FOAM_MAT_TRAVEL_OPTIONS if mats[0].approach == "travel" else FOAM_MAT_OPTIONS
        self.options = {**DEFAULT_OPTIONS, "precision": default_precision(problem.model), **mat,
                        **dict(problem.model.solver), **dict(options or {})}
        self.verbose = bool(verbose)
        self.solver = None
        self.records: list[StepRecord] = []
        self.files: list[str] = []

    def call_plugins(self, hook: str, *args) -> list:
        """Call ``hook`` on every plugin that has it; their return values."""
        out = []
        for p in self.plugins:
            f = getattr(p, hook, None)
            if f is not None:
                out.append(f(self, *args))
        return out

    def _make_solver(self) -> Solver:
        opts = dict(self.options)
        linear = opts.pop("linear_solver", "auto")
        symmetric = opts.pop("symmetric", self.problem.symmetric)
        precision = opts.pop("precision")
        opts.pop("threads", None)
        if isinstance(linear, str):
            linear = self.problem.linear_solver(linear, symmetric, precision)
        p = self.problem
        return Solver(p.field, p.items, p.boundaries, linear_solver=linear, symmetric=symmetric,
                      verbose=self.verbose, reduction=p.reduction, **opts)

    def converged_step(self, index: int, sr) -> StepRecord:
        """Record the converged step ``index`` (a :class:`~footfe.solve.StepResult`) and
        call the plugins' ``step`` hooks."""
        summary = step_summary(self.problem, self.problem.model.steps[index], residual=sr.force)
        summary["newton_iterations"] = sr.iterations
        summary["increments"] = len(sr.increments)
        record = StepRecord(sr.name, summary, sr.u.copy())
        self.records.append(record)
        self.call_plugins("step", index, record)
        return record

    def run(self) -> RunResult:
        """Solve every step (or the remaining ones after a resume); return the
        :class:`RunResult`. Whatever stops the run (:class:`~footfe.solve.SolveFailed`,
        :class:`~footfe.solve.items.NoContactError`, ValueError, an interrupt) is re-raised
        after the plugins' ``fail`` hooks have run."""
        t0 = time.perf_counter()
        p = self.problem
        p.reset()
        self.records, self.files = [], []
        self.solver = solver = self._make_solver()
        lin = solver.linear
        counters0 = (lin.time_factorize, lin.time_solve, lin.n_factorize, lin.n_solve, lin.n_analysis)
        first = 0
        try:
            self.call_plugins("start")
            for r in self.call_plugins("resume"):
                if r is not None:
                    first, state, records = r
                    solver.set_state(state)
                    self.records = list(records)
                    break
            with _thread_limit(self.options.get("threads")):
                res = solver.solve(p.steps, first=first, observer=_SolverHooks(self))
        except BaseException as exc:  # any stop (a failed solve, an interrupt): plugins mark it
            if isinstance(exc, SolveFailed) and any(isinstance(c, FoamMat) for c in p.model.contacts):
                note = instability_note(p)  # the solver is back at its last converged state
                if note:
                    exc.args = (f"{exc.args[0]}; {note}",) + exc.args[1:]
            self.call_plugins("fail", exc)
            raise
        timings = {k: float(v) for k, v in res.timings.items()}
        for k, v0 in zip(("factorize", "linear_solve", "n_factorize", "n_solve", "n_analysis"), counters0):
            timings[k] = timings.get(k, 0.0) - v0  # this run's share of the shared linear solver
        stats = {"linear_solver": res.linear_solver, "method": res.method, "timings": timings,
                 "solved_steps": [s.name for s in res.steps], "options": {k: v for k, v in self.options.items()
                                                                         if isinstance(v, (int, float, str, bool))}}
        mesh = {"points": p.mesh.points, "cells": p.mesh.cells, "tissue": p.mesh.tissue.astype(str),
                "n_foot_points": p.n_foot_points}
        info = {"penalties": p.penalties.to_dict(), "notes": list(p.notes)}
        result = RunResult(list(self.records), stats, self.files, time.perf_counter() - t0, "completed", first,
                           mesh, info)
        self.call_plugins("finish", result)
        result.wall_s = time.perf_counter() - t0
        return result


def _thread_limit(threads):
    """Context running the solve on ``threads`` threads: the BLAS / MKL thread pools and
    the solid bodies' cell-chunk assembly (:func:`footfe.solve.cell_assembly.using_threads`;
    bitwise the serial result at any count). None: both as they are (the assembly's
    default: the cores of the process)."""
    if threads is None:
        return contextlib.nullcontext()
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise ValueError(f"solver option threads must be a positive whole number or None, got {threads!r}")
    from threadpoolctl import threadpool_limits

    stack = contextlib.ExitStack()
    stack.enter_context(threadpool_limits(threads, user_api="blas"))
    stack.enter_context(using_threads(threads))
    return stack


class _SolverHooks:
    """The :meth:`footfe.solve.Solver.solve` observer of a Job: forwards to its plugins."""

    def __init__(self, job: Job):
        self.job = job

    def guess(self, solver, index, step):
        for g in self.job.call_plugins("guess", index):
            if g is not None:
                return g
        return None

    def increment(self, solver, index, step, entry):
        self.job.call_plugins("increment", index, entry)

    def step(self, solver, index, step, sr):
        self.job.converged_step(index, sr)
