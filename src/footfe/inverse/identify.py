"""Inverse FE identification: fit tissue parameters so the FE displacements explain the
loaded images (mu in MPa, alpha dimensionless, mm, E in intensity^2, s).

:func:`identify` couples a :class:`~footfe.inverse.forward.ForwardModel` (parameters ->
nodal displacements ``u_f`` and exact ``du_f/dp`` of every load level) with an
:class:`~footfe.inverse.objective.IntensityObjective` (``u_f`` -> residuals ``r`` and
``dr/du``) and minimises ``E = |r|^2`` with one of three methods:

``"gauss-newton"`` (default)
    :func:`scipy.optimize.least_squares` (trust-region reflective) on the residual vector
    in log-parameters ``x = log p`` within the space's bounds, with the exact Jacobian
    ``dr/dx = (dr/du . du/dp) p``. The residual vector has a fixed length (every node of
    every level; nodes not used at a level contribute 0 and a zero row).
``"lbfgs"``
    L-BFGS-B on ``E(x)`` with the exact gradient ``2 J^T r``, same bounds.
``"study"``
    The study's optimiser :func:`~footfe.inverse.study_optimiser.optimise` with forward
    differences and bound penalties (the baseline); no sensitivities are computed.

Failed solves (``ForwardSolution.ok`` false, or parameters the model refuses): the study
method scores them :data:`~footfe.inverse.study_optimiser.FAILED_SCORE` (1e10). For the
other two, a failed trial point returns a constant residual vector whose E is
``max(1e10, 10 x the best E so far)``: the trust region (or line search) rejects the step
and shrinks it, so the optimiser backtracks instead of stopping. A start point that does
not solve ends that start with :class:`IdentificationError`.

Every method evaluates through :class:`~footfe.inverse.fe_objective.FEObjective`: every
evaluation is recorded in an optional :class:`~footfe.inverse.store.EvaluationStore`
(parameters, E and E per level, nodes outside the loaded images per level, status, Newton
iterations, wall time, error, the Jacobian ``dr/dp`` and the residuals with NaN for unused
rows) and looked up before solving: a re-run (or ``--resume`` after a crash) replays
cached evaluations without solving. At the end, :func:`~footfe.inverse.identifiability.analyse`
on the used rows in log-parameters gives the identifiability verdict; with ``bias`` (a
:class:`~footfe.inverse.bias.MethodBias`) the method's own bias at the end point, from its
experiment simulated there, enters it too: a parameter is determined only if interval and
bias are within ``rel_tol``.

Several starts are independent tasks: :func:`identify` runs them one after the other;
:func:`identify_starts` maps them over a :mod:`footfe.analysis.executor` (serial, local
processes or dask), each task building its forward model and objective with a picklable
``setup()``. Every start begins with an empty warm-start history, so the results do not
depend on the executor. A start that fails (its FE model does not solve at the start,
its task raises) is recorded in ``result.failed`` and the other starts finish.

Example
-------
>>> from footfe.inverse import ParameterSpace
>>> [(label, p.tolist()) for label, p in resolve_starts("all", ParameterSpace.ogden(("fat",)))]
[('mean', [0.0143, 7.3]), ('soft', [0.0053, 7.48]), ('stiff', [0.01904, 10.92])]
"""

from __future__ import annotations

import copy
import time

import numpy as np

from .bias import method_bias
from .fe_objective import BudgetSpent, FEObjective, Point
from .identifiability import analyse, spatial_blocks
from .identify_result import FailedStart, IdentificationResult, StartResult, TracePoint
from .store import EvaluationStore
from .study_optimiser import FAILED_SCORE, STARTS, ParameterSpace, optimise, serial_map

__all__ = ["METHODS", "BLOCK_MM", "DETERMINED_REL", "GN_TOLERANCES", "best_evaluated", "bound_active", "end_bias",
           "IdentificationError", "identify", "identify_starts", "resolve_starts", "run_start", "start_task"]

#: The optimisation methods of :func:`identify`.
METHODS = ("gauss-newton", "lbfgs", "study")
#: Side (mm) of the blocks of nodes of the identifiability's jackknife
#: (:func:`~footfe.inverse.identifiability.spatial_blocks`): a model error is correlated
#: over a few elements, and the phantom's forefoot (~100 x 100 x 47 mm) holds ~40 of them.
BLOCK_MM = 20.0
#: A parameter is called determined when its 95 % interval's half-width is within this
#: fraction of its value (on the 8 mm twin, skin.mu +53 % off had +/- 25 %: a looser
#: threshold would sit on the edge of calling it determined; docs/inverse.md).
DETERMINED_REL = 0.10
#: ``least_squares`` stopping rules of "gauss-newton" (x = ln p): E's relative fall per
#: accepted step (ftol) and the step's length relative to |ln p| (xtol). Tighter ones buy
#: nothing: with friction a solve depends on its warm start (E moved 6e-4 on the noisy
#: 8 mm twin), and on the 8 mm twin (skin, 2 levels) 1e-10 / 1e-10 spent 14 (clean) and
#: 12 (SNR 20, all rejected trial points of a shrinking trust region) of 21 solves after
#: the point was within 2e-5 of its end (docs/inverse.md).
GN_TOLERANCES = {"ftol": 1e-8, "xtol": 1e-6, "gtol": 1e-12}


class IdentificationError(ValueError):
    """An identification that cannot run (e.g. its start does not solve); one line for the user."""


def resolve_starts(start, space: ParameterSpace) -> list[tuple[str, np.ndarray]]:
    """``[(label, p0)]`` from "mean" / "stiff" / "soft" / "all", a vector, a
    ``{label: vector}`` dict or a list of these; every start must lie within the bounds."""
    if isinstance(start, str):
        names = sorted(STARTS) if start == "all" else [start]
        items = [(n, space.start(n)) for n in names]
    elif isinstance(start, dict):
        items = [(str(k), space.vector(v)) for k, v in start.items()]
    else:
        arr = np.asarray(start, dtype=object)
        if arr.ndim == 1 and all(np.isscalar(v) and not isinstance(v, str) for v in arr):
            items = [("start 0", space.vector(np.asarray(start, dtype=float)))]
        else:
            items = []
            for i, s in enumerate(start):
                items += resolve_starts(s, space) if isinstance(s, str) else [(f"start {i}", space.vector(s))]
    for label, p0 in items:
        lo = -np.inf if space.lower is None else np.asarray(space.lower)
        hi = np.inf if space.upper is None else np.asarray(space.upper)
        bad = [f"{n} = {v:g}" for n, v, a, b in zip(space.names, p0, np.broadcast_to(lo, p0.shape),
                                                   np.broadcast_to(hi, p0.shape)) if not (a <= v <= b) or v <= 0]
        if bad:
            raise IdentificationError(f"start {label!r}: {', '.join(bad)} outside the bounds of the parameter space")
    return items


def _log_bounds(space: ParameterSpace, n: int) -> tuple[np.ndarray, np.ndarray]:
    lo = np.full(n, -np.inf) if space.lower is None else np.log(np.asarray(space.lower, float))
    hi = np.full(n, np.inf) if space.upper is None else np.log(np.asarray(space.upper, float))
    return lo, hi


def bound_active(p, space: ParameterSpace, rtol: float = 1e-4) -> dict[str, str]:
    """``{name: "lower" | "upper"}`` of the parameters of ``p`` that sit on a bound of
    ``space`` (within ``rtol`` relative): the data pushed them to the edge of the allowed
    range, so the linear analysis there (intervals, "determined") does not describe them.

    >>> space = ParameterSpace(("fat.mu", "fat.alpha"), (1e-4, 0.1), (0.001, 1.0), (0.05, 15.0))
    >>> bound_active([0.05, 7.3], space)
    {'fat.mu': 'upper'}
    """
    out = {}
    p = np.asarray(p, float)
    for i, name in enumerate(space.names):
        for side, b in (("lower", space.lower), ("upper", space.upper)):
            if b is not None and np.isfinite(b[i]) and abs(p[i] - b[i]) <= rtol * max(abs(b[i]), 1e-300):
                out[name] = side
    return out


def _least_squares(fe: FEObjective, p0, space, max_evaluations: int, options: dict):
    from scipy.optimize import least_squares

    x0 = np.log(p0)
    best = [np.inf]

    def fun(x):
        pt = fe(np.exp(x))
        if not pt.ok:
            m = len(fun.m)
            return np.full(m, np.sqrt(max(FAILED_SCORE, 10.0 * best[0]) / m))
        best[0] = min(best[0], pt.energy)
        fun.m = pt.r
        return pt.r

    def jac(x):
        pt = fe(np.exp(x))
        if not pt.ok:  # least_squares asks for J only where fun succeeded
            raise IdentificationError(f"no Jacobian at a failed solve ({pt.error})")
        return pt.jacobian * np.exp(x)[None, :]

    first = fe(p0)
    if not first.ok:
        raise IdentificationError(f"the FE model does not solve at the start ({first.error})")
    fun.m = first.r
    kw = {**GN_TOLERANCES, **options}
    try:
        out = least_squares(fun, x0, jac=jac, bounds=_log_bounds(space, len(x0)), method="trf",
                            max_nfev=max_evaluations, x_scale=1.0, **kw)
    except BudgetSpent as exc:
        return None, str(exc)
    return np.exp(out.x), out.message


def best_evaluated(points, space: ParameterSpace, end=None):
    """The evaluated point a start returns: the lowest ``E + space.penalty(p)`` among the
    ``points`` that solved (ties: the optimiser's ``end`` point, then the earliest). Every
    method ends here, whatever its own end point: an optimiser may stop at a point worse
    than one it evaluated (a line search that overshoots, a trust region cut off by the
    budget, a finite-difference probe below the accepted step).

    >>> from types import SimpleNamespace as P
    >>> s = ParameterSpace(("x",), (0.1,))
    >>> best_evaluated([P(p=np.array([1.0]), ok=True, energy=2.0), P(p=np.array([2.0]), ok=True, energy=1.0),
    ...                 P(p=np.array([3.0]), ok=False, energy=None)], s, end=np.array([1.0])).p
    array([2.])
    """
    ok = [q for q in points if q.ok]
    if not ok:
        return None
    end = None if end is None else np.asarray(end, float)

    def rank(item):
        i, q = item
        at_end = end is not None and np.array_equal(q.p, end)
        return q.energy + space.penalty(q.p), not at_end, i

    return min(enumerate(ok), key=rank)[1]


def _lbfgs(fe: FEObjective, p0, space, max_evaluations: int, options: dict):
    from scipy.optimize import minimize

    first = fe(p0)
    if not first.ok:
        raise IdentificationError(f"the FE model does not solve at the start ({first.error})")
    best = [first.energy]

    def fg(x):
        pt = fe(np.exp(x))
        if not pt.ok:
            return max(FAILED_SCORE, 10.0 * best[0]), np.zeros_like(x)
        best[0] = min(best[0], pt.energy)
        return pt.energy, 2.0 * (pt.jacobian.T @ pt.r) * np.exp(x)

    lo, hi = _log_bounds(space, len(p0))
    bounds = [(None if not np.isfinite(a) else a, None if not np.isfinite(b) else b) for a, b in zip(lo, hi)]
    try:
        out = minimize(fg, np.log(p0), jac=True, method="L-BFGS-B", bounds=bounds,
                       options={"maxfun": max_evaluations, "ftol": 1e-12, "gtol": 1e-10, **options})
    except BudgetSpent as exc:
        return None, str(exc)
    return np.exp(out.x), str(out.message)


def _study(fe: FEObjective, p0, space, max_evaluations: int, options: dict, map_fn):
    def E(p):
        if len(fe.points) >= max_evaluations:
            raise IdentificationError("evaluation budget spent")
        pt = fe(p, jacobian=False)
        return pt.energy if pt.ok else FAILED_SCORE

    kw = {"max_iter": 50, "max_sweeps": 2, **options}
    out = optimise(E, p0, space, map_fn=map_fn or serial_map, **kw)
    return out.p, out.message


def end_bias(fe: FEObjective, final: Point, bias, names) -> np.ndarray:
    """The method's bias at ``final`` (fraction of p per parameter, NaN where unbounded):
    :func:`~footfe.inverse.bias.method_bias` on the experiment ``bias``
    (:class:`~footfe.inverse.bias.MethodBias`) simulates at ``final``'s displacements (one
    more solve, without sensitivities, if the point did not keep them)."""
    us = final.displacements
    if not us:
        sol = fe.forward.solve(final.p, warm_from="nearest")
        if not sol.ok:
            raise IdentificationError(f"the FE model does not solve again at the result for its bias: {sol.reason}")
        n = len(fe.objective.points)
        us = [u[:n] for u in sol.u]
    shift = method_bias(final.jacobian, bias.residuals(fe.objective, us), final.p, names=names)
    return np.array([np.nan if isinstance(v, str) else v / 100.0 for v in shift.pct])


def _identify_one(forward, objective, space, label, p0, method, store, max_evaluations, options, map_fn,
                  progress=None, bias=None, rel_tol: float | None = None):
    rel_tol = DETERMINED_REL if rel_tol is None else float(rel_tol)
    fm = copy.copy(forward)  # own warm-start history: a start does not depend on the others
    fm.history = []
    fe = FEObjective(fm, objective, store, None if progress is None else (lambda pt: progress(label, pt)),
                     budget=max_evaluations if method != "study" else None)
    t0 = time.perf_counter()
    if method != "study":  # they work in log p: start where exp(log p0) lands, bit for bit
        p0 = np.exp(np.log(np.asarray(p0, dtype=float)))
    if method == "gauss-newton":
        p, message = _least_squares(fe, p0, space, max_evaluations, options)
    elif method == "lbfgs":
        p, message = _lbfgs(fe, p0, space, max_evaluations, options)
    else:
        p, message = _study(fe, p0, space, max_evaluations, options, map_fn)
    start_pt = next((q for q in fe.points if np.array_equal(q.p, p0)), None)
    if start_pt is None or not start_pt.ok:
        raise IdentificationError(f"start {label!r}: the FE model does not solve at the start")
    best = best_evaluated(fe.points, space, end=p)
    end = None if p is None else best_evaluated([q for q in fe.points if np.array_equal(q.p, p)], space)
    if p is not None and end is not best:
        at = "was not evaluated" if end is None else f"had E {end.energy:.6g}"
        message = f"{message}; returned its best evaluated point (E {best.energy:.6g}): its end point {at}"
    p = best.p.copy()
    fe.budget = None  # the result's own evaluation (with its Jacobian) is always made
    fe.keep_displacements = bias is not None
    final = fe.with_jacobian(best)
    wall = time.perf_counter() - t0
    trace = [TracePoint(q.p.copy(), q.energy, q.cached, q.seconds) for q in fe.points]
    if not final.ok:
        raise IdentificationError(f"start {label!r}: the FE model does not solve at the result")
    if not np.isclose(final.energy, best.energy, rtol=1e-9, atol=0.0):
        message += (f"; its re-solve for the Jacobian read E {final.energy:.6g} ({final.energy / best.energy - 1:+.3%}):"
                    " the solve depends on its start")
    used = final.used
    verdict, determined, interval, bias_frac = "", None, None, None
    if used.sum() > len(p):
        # the verdict words relative errors of p itself (analysed in p); the intervals come
        # from log p, so they stay positive and multiplicative. Rows are every node of
        # every level: the jackknife's blocks group a node's rows over the levels.
        pts = np.asarray(objective.points, float)
        groups = spatial_blocks(pts, BLOCK_MM, len(final.residual) // len(pts))[used]
        if len(np.unique(groups)) < 3:
            groups = None  # too small a foot for blocks: the noise model alone
        linear = analyse(final.jacobian[used], final.r[used], p=p, names=list(space.names), groups=groups)
        if bias is not None:
            bias_frac = end_bias(fe, final, bias, list(space.names))
            linear = linear.with_bias(bias_frac)
        verdict, determined = linear.verdict(rel_tol), linear.determined(rel_tol)
        interval = np.exp(analyse(final.jacobian[used] * p[None, :], final.r[used], p=np.log(p),
                                  names=list(space.names), groups=groups).interval)
    at_bound = bound_active(p, space) if method != "study" else {}  # study: penalties, not hard bounds
    if at_bound:
        words = ", ".join(f"{n} on its {side} bound" for n, side in at_bound.items())
        verdict = (f"Ended {words}: the data push beyond the allowed range there, so no interval applies "
                   f"and it is not determined. " + verdict).strip()
        if determined is not None:
            determined = determined & ~np.isin(np.asarray(space.names), list(at_bound))
    return StartResult(label, list(space.names), np.asarray(p0, float), np.asarray(p, float), float(start_pt.energy),
                       float(best.energy), len(fe.points), fe.solves, fe.failed, wall, str(message), verdict,
                       determined, interval, trace, at_bound, bias_frac)


def _check(method, max_evaluations):
    if method not in METHODS:
        raise IdentificationError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")
    if not (isinstance(max_evaluations, (int, np.integer)) and max_evaluations > 0):
        raise IdentificationError(f"max_evaluations must be a positive whole number, got {max_evaluations!r}")


def identify(forward, objective, space: ParameterSpace, *, method: str = "gauss-newton", start="mean",
             store: EvaluationStore | None = None, map_fn=None, max_evaluations: int = 200,
             options: dict | None = None, progress=None, bias=None,
             rel_tol: float = DETERMINED_REL) -> IdentificationResult:
    """Identify ``space.names`` of ``forward`` from ``objective``, start after start (module docstring).

    Parameters
    ----------
    forward : ForwardModel
        Its ``parameters`` must equal ``space.names``.
    objective : IntensityObjective
    space : ParameterSpace
        Names, bounds (hard bounds for "gauss-newton" / "lbfgs", penalties for "study") and
        the study method's finite-difference steps.
    method : "gauss-newton" | "lbfgs" | "study"
    start : "mean" | "stiff" | "soft" | "all", a vector, ``{label: vector}`` or a list
    store : EvaluationStore, optional
        Records every solve; evaluations found there are not solved again.
    map_fn : callable, optional
        Batch evaluator of the study method's forward differences.
    max_evaluations : int
        Parameter sets evaluated per start at most (store hits included), a hard cap: a
        start that spends it ends at its best point so far, saying so in its message
        (the study method stops at that many objective evaluations).
    options : dict, optional
        Passed to the optimiser (``least_squares`` tolerances, L-BFGS-B options, or
        :func:`optimise` keywords such as ``max_iter`` / ``max_sweeps``).
    progress : callable ``(start_label, Point)`` (:class:`~footfe.inverse.fe_objective.Point`), optional
        Called after every evaluation (e.g. to print a progress line).
    bias : :class:`~footfe.inverse.bias.MethodBias`, optional
        Estimate the method's own bias at each end point (its experiment simulated there;
        one image rendering per level) and call a parameter determined only if its bias,
        too, is within ``rel_tol`` (``StartResult.bias``).
    rel_tol : float
        A parameter is called determined when its 95 % interval's half-width (and its
        bias, with ``bias``) is within this fraction of its value.
    """
    _check(method, max_evaluations)
    if list(forward.parameters) != list(space.names):
        raise IdentificationError(f"the forward model's parameters {forward.parameters} differ from the "
                                  f"parameter space's {list(space.names)}")
    starts = resolve_starts(start, space)
    outcomes = []
    for label, p0 in starts:
        try:
            outcomes.append(_identify_one(forward, objective, space, label, p0, method, store, int(max_evaluations),
                                          dict(options or {}), map_fn, progress, bias, rel_tol))
        except IdentificationError as exc:  # this start ends; the others still run
            outcomes.append(FailedStart(label, str(exc)))
    return _gather(method, space, outcomes)


def _gather(method, space, outcomes) -> IdentificationResult:
    done = [o for o in outcomes if isinstance(o, StartResult)]
    failed = [o for o in outcomes if isinstance(o, FailedStart)]
    if not done:
        raise IdentificationError("; ".join(f.error for f in failed) if len(failed) == 1
                                  else "every start failed: " + "; ".join(f"{f.start}: {f.error}" for f in failed))
    return IdentificationResult(method, list(space.names), done, failed)


def run_start(setup, label: str, p0, method: str, store_path, store_key, max_evaluations: int,
              options: dict | None, progress=None, bias=None, rel_tol: float | None = None) -> StartResult:
    """One start as an executor task: ``setup() -> (forward, objective, space)`` builds the
    problem in the worker; the store is opened by its path (module-level, picklable)."""
    forward, objective, space = setup()
    store = EvaluationStore(store_path, store_key, list(space.names)) if store_path is not None else None
    try:
        return _identify_one(forward, objective, space, label, np.asarray(p0, float), method, store,
                             int(max_evaluations), dict(options or {}), None, progress, bias, rel_tol)
    finally:
        if store is not None:
            store.close()


def start_task(args: tuple) -> StartResult | FailedStart:
    """:func:`run_start` on a tuple of its arguments, for ``Executor.map``: a start whose
    setup or solve raises comes back as a :class:`FailedStart` naming the error, so the
    other starts finish."""
    try:
        return run_start(*args)
    except Exception as exc:  # noqa: BLE001 - any failure of this start is recorded, not raised
        msg = str(exc) if isinstance(exc, IdentificationError) else f"{type(exc).__name__}: {exc}"
        return FailedStart(str(args[1]), msg)


def identify_starts(setup, space: ParameterSpace, start="all", *, method: str = "gauss-newton", executor=None,
                    store_path=None, store_key: str | None = None, max_evaluations: int = 200,
                    options: dict | None = None, progress=None, bias=None,
                    rel_tol: float = DETERMINED_REL) -> IdentificationResult:
    """:func:`identify` with every start an independent task on ``executor``.

    Parameters
    ----------
    setup : picklable callable ``() -> (forward, objective, space)``
        E.g. a ``functools.partial`` of a module-level function; each task calls it.
    space : ParameterSpace
        The space ``setup`` builds (to resolve the starts here).
    executor : footfe.analysis.executor.Executor, optional
        Entered (``with make_executor(...) as ex``); default: serial, in this process.
        Results equal the serial run's (each start has its own warm-start history).
    store_path, store_key : the store's file and fingerprint (opened by each task).
    progress : picklable callable ``(start_label, Point)``, called in the task.
    bias, rel_tol : as :func:`identify` (``bias`` picklable).

    A start that fails is recorded in ``result.failed`` and the others finish; if every
    start fails, :class:`IdentificationError` names them.
    """
    from ..analysis.executor import make_executor

    _check(method, max_evaluations)
    starts = resolve_starts(start, space)
    args = [(setup, label, p0, method, store_path, store_key, max_evaluations, options, progress, bias, rel_tol)
            for label, p0 in starts]
    if executor is None:
        with make_executor("serial") as ex:
            outcomes = ex.map(start_task, args)
    else:
        outcomes = executor.map(start_task, args)
    return _gather(method, space, outcomes)
