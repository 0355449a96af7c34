"""The study's optimiser, for any objective ``E(p)`` (units of E; mu in MPa, alpha dimensionless).

The study identified one-term Ogden parameters ``(mu, alpha)`` of skin, fat and muscle by
minimising the image objective with:

1. steepest descent with forward finite-difference gradients (steps 1e-4 MPa for mu,
   0.1 for alpha), a golden-section line search finished by a quadratic fit, the line
   search's first trial step shrinking to the last accepted step near the minimum;
2. then one parameter at a time (the same line search along each axis, sweeps repeated
   while they improve E);
3. optional bound penalties: mu in 0.001-0.050 MPa, alpha in 1-15, multipliers 1e11 (mu)
   and 1e8 (alpha) below the lower bound, 1e10 and 1e7 above the upper one. The study
   gives the multipliers; the quadratic form ``multiplier * violation^2`` is this
   module's choice.

An evaluation that raises (e.g. a failed FE solve) scores :data:`FAILED_SCORE` (1e10)
and is recorded; the optimisation goes on. Directions and step lengths are measured in
*scaled* coordinates ``p_i / step_i`` (one unit = one finite-difference step), so mu
(MPa) and alpha (1) weigh alike.

The independent finite-difference evaluations of a gradient are one batch: a list of
parameter vectors handed to ``map_fn(function, list_of_vectors) -> values``; the
function is a picklable module-level callable, so e.g. a dask client works:
``map_fn=lambda f, ps: client.gather(client.map(f, ps))``.

Example
-------
>>> import numpy as np
>>> from footfe.inverse.study_optimiser import ParameterSpace, optimise
>>> space = ParameterSpace(("x", "y"), steps=(1e-3, 1e-3))
>>> res = optimise(lambda p: (p[0] - 1.0) ** 2 + 4.0 * (p[1] + 0.5) ** 2, [0.0, 0.0], space)
>>> np.round(res.p, 3).tolist(), res.converged
([1.0, -0.5], True)
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from functools import partial

import numpy as np

#: Score of an evaluation that raised (a failed solve).
FAILED_SCORE: float = 1e10
#: Soft tissues identified by the study.
STUDY_TISSUES: tuple[str, ...] = ("skin", "fat", "muscle")
#: Start points of the study: (mu MPa, alpha) for all three tissues.
STARTS: dict[str, tuple[float, float]] = {
    "stiff": (0.01904, 10.92),
    "mean": (0.0143, 7.3),
    "soft": (0.0053, 7.48),
}
#: Forward finite-difference steps: mu (MPa), alpha.
FD_STEP_MU, FD_STEP_ALPHA = 1e-4, 0.1
#: Bounds: mu (MPa), alpha.
MU_BOUNDS, ALPHA_BOUNDS = (0.001, 0.050), (1.0, 15.0)
#: Penalty multipliers (below, above): mu, alpha.
MU_PENALTY, ALPHA_PENALTY = (1e11, 1e10), (1e8, 1e7)

GOLDEN = (np.sqrt(5.0) - 1.0) / 2.0


@dataclass(frozen=True)
class ParameterSpace:
    """Names, finite-difference steps and (optional) penalised bounds of a parameter vector.

    Parameters
    ----------
    names : tuple of str
    steps : tuple of float
        Forward-difference step per parameter (also the unit of the scaled coordinates).
    lower, upper : tuple of float, optional
        Bounds; violations add ``multiplier * violation^2`` to E.
    below, above : tuple of float, optional
        Penalty multipliers per parameter below ``lower`` / above ``upper``.
    """

    names: tuple
    steps: tuple
    lower: tuple | None = None
    upper: tuple | None = None
    below: tuple | None = None
    above: tuple | None = None

    def __post_init__(self) -> None:
        n = len(self.names)
        if len(self.steps) != n or not all(s > 0 for s in self.steps):
            raise ValueError(f"ParameterSpace: need one positive step per parameter ({n}), got {self.steps!r}")
        for name in ("lower", "upper", "below", "above"):
            v = getattr(self, name)
            if v is not None and len(v) != n:
                raise ValueError(f"ParameterSpace.{name}: need {n} values, got {len(v)}")

    @classmethod
    def ogden(cls, tissues=STUDY_TISSUES, penalties: bool = True, mu_bounds=MU_BOUNDS,
              alpha_bounds=ALPHA_BOUNDS) -> "ParameterSpace":
        """``[t.mu, t.alpha for t in tissues]`` with the study's steps, bounds and multipliers
        (other bounds, mu in MPa, with ``mu_bounds`` / ``alpha_bounds``).

        >>> ParameterSpace.ogden(("fat",)).names
        ('fat.mu', 'fat.alpha')
        """
        names, steps, lo, hi, below, above = [], [], [], [], [], []
        for t in tissues:
            names += [f"{t}.mu", f"{t}.alpha"]
            steps += [FD_STEP_MU, FD_STEP_ALPHA]
            lo += [mu_bounds[0], alpha_bounds[0]]
            hi += [mu_bounds[1], alpha_bounds[1]]
            below += [MU_PENALTY[0], ALPHA_PENALTY[0]]
            above += [MU_PENALTY[1], ALPHA_PENALTY[1]]
        if not penalties:
            return cls(tuple(names), tuple(steps))
        return cls(tuple(names), tuple(steps), tuple(lo), tuple(hi), tuple(below), tuple(above))

    @property
    def tissues(self) -> tuple[str, ...]:
        """Tissues of ``t.mu`` / ``t.alpha`` names, in order."""
        return tuple(dict.fromkeys(n.split(".")[0] for n in self.names if "." in n))

    def vector(self, params) -> np.ndarray:
        """Vector from ``{tissue: (mu, alpha)}`` (Ogden spaces) or any sequence."""
        if isinstance(params, dict):
            try:
                return np.array([params[n.split(".")[0]][0 if n.endswith(".mu") else 1] for n in self.names], float)
            except (KeyError, IndexError, TypeError):
                raise ValueError(f"parameters must give (mu, alpha) for {self.tissues}, got {params!r}") from None
        p = np.asarray(params, dtype=float).reshape(-1)
        if p.shape != (len(self.names),):
            raise ValueError(f"parameter vector must have {len(self.names)} entries {self.names}, got {p.shape}")
        return p

    def as_dict(self, p) -> dict[str, tuple[float, float]]:
        """``{tissue: (mu MPa, alpha)}`` of an Ogden vector."""
        p = self.vector(p)
        return {t: (float(p[self.names.index(f"{t}.mu")]), float(p[self.names.index(f"{t}.alpha")]))
                for t in self.tissues}

    def start(self, name: str) -> np.ndarray:
        """One of the study's :data:`STARTS` for every tissue of an Ogden space."""
        if name not in STARTS:
            raise ValueError(f"unknown start {name!r}; choose one of {sorted(STARTS)}")
        return self.vector({t: STARTS[name] for t in self.tissues})

    def penalty(self, p) -> float:
        """Bound penalty ``sum multiplier * violation^2`` (0 inside the bounds or without bounds).

        >>> s = ParameterSpace.ogden(("fat",))
        >>> s.penalty([0.0005, 16.0]) == 1e11 * 0.0005**2 + 1e7 * 1.0**2
        True
        """
        p = self.vector(p)
        out = 0.0
        if self.lower is not None:
            v = np.maximum(np.asarray(self.lower) - p, 0.0)
            out += float(np.sum(np.asarray(self.below if self.below is not None else np.ones(len(p))) * v * v))
        if self.upper is not None:
            v = np.maximum(p - np.asarray(self.upper), 0.0)
            out += float(np.sum(np.asarray(self.above if self.above is not None else np.ones(len(p))) * v * v))
        return out


    def penalty_gradient(self, p) -> np.ndarray:
        """Gradient of :meth:`penalty` (per parameter unit)."""
        p = self.vector(p)
        g = np.zeros(len(p))
        if self.lower is not None:
            m = np.asarray(self.below if self.below is not None else np.ones(len(p)))
            g -= 2.0 * m * np.maximum(np.asarray(self.lower) - p, 0.0)
        if self.upper is not None:
            m = np.asarray(self.above if self.above is not None else np.ones(len(p)))
            g += 2.0 * m * np.maximum(p - np.asarray(self.upper), 0.0)
        return g


@dataclass
class Evaluation:
    """One evaluation: parameters, E (with penalty), whether it failed, the error, wall time (s)."""

    p: np.ndarray
    value: float
    ok: bool
    error: str = ""
    seconds: float = 0.0
    phase: str = ""


def safe_call(function, p) -> tuple[float, str, float]:
    """``(E, "", seconds)`` or ``(FAILED_SCORE, error text, seconds)``: never raises.

    Module-level (picklable with ``functools.partial``) so a map function can ship it."""
    t0 = time.perf_counter()
    try:
        v = float(function(np.asarray(p, dtype=float)))
        if not np.isfinite(v):
            return FAILED_SCORE, "objective is not finite", time.perf_counter() - t0
        return v, "", time.perf_counter() - t0
    except Exception as exc:  # noqa: BLE001 - a failed solve must never stop the optimisation
        return FAILED_SCORE, f"{type(exc).__name__}: {exc}", time.perf_counter() - t0


def serial_map(function, items) -> list:
    """The default map function: evaluate one after the other."""
    return [function(x) for x in items]


@dataclass
class Evaluator:
    """E with penalty, failure scoring, an exact-match cache and a history of every evaluation.

    Parameters
    ----------
    function : callable ``p (ndarray) -> float``
    space : ParameterSpace
    map_fn : callable ``(function, list) -> list``, optional
        Evaluates a batch (default :func:`serial_map`).
    lookup : callable ``p -> float or None``, optional
        An outside cache (e.g. :meth:`footfe.inverse.store.EvaluationStore.lookup_value`)
        asked before evaluating.
    """

    function: object
    space: ParameterSpace
    map_fn: object = serial_map
    lookup: object = None
    history: list = field(default_factory=list)
    phase: str = ""

    def __post_init__(self) -> None:
        self._cache: dict[bytes, float] = {}

    @property
    def n_evaluations(self) -> int:
        return len(self.history)

    @property
    def n_failed(self) -> int:
        return sum(not e.ok for e in self.history)

    def batch(self, ps) -> np.ndarray:
        """Values of several vectors; the ones not cached go to ``map_fn`` as one batch."""
        ps = [self.space.vector(p) for p in ps]
        out = np.empty(len(ps))
        todo = []
        for i, p in enumerate(ps):
            key = p.tobytes()
            if key in self._cache:
                out[i] = self._cache[key]
                continue
            known = self.lookup(p) if self.lookup is not None else None
            if known is not None:
                self._cache[key] = out[i] = float(known) + self.space.penalty(p)
                continue
            todo.append(i)
        if todo:
            results = list(self.map_fn(partial(safe_call, self.function), [ps[i] for i in todo]))
            for i, (v, err, sec) in zip(todo, results):
                total = v + self.space.penalty(ps[i])
                self._cache[ps[i].tobytes()] = out[i] = total
                self.history.append(Evaluation(ps[i].copy(), total, not err, err, sec, self.phase))
        return out

    def __call__(self, p) -> float:
        return float(self.batch([p])[0])

    def gradient(self, p, fp: float | None = None) -> np.ndarray:
        """Forward-difference gradient (units of E per parameter unit), one batch of n."""
        p = self.space.vector(p)
        h = np.asarray(self.space.steps)
        fp = self(p) if fp is None else fp
        vals = self.batch([p + h[i] * np.eye(len(p))[i] for i in range(len(p))])
        return (vals - fp) / h


@dataclass
class OptimiseResult:
    """Outcome of :func:`optimise`.

    Attributes
    ----------
    p : ndarray
        Best parameters found.
    value : float
        E (with penalty) at ``p``.
    converged : bool
        Stopped on a tolerance (not on an iteration limit).
    iterations : int
        Steepest-descent iterations.
    sweeps : int
        One-parameter-at-a-time sweeps.
    n_evaluations, n_failed : int
        Evaluations actually run (cache hits not counted) and how many raised.
    history : list of Evaluation
    message : str
    """

    p: np.ndarray
    value: float
    converged: bool
    iterations: int
    sweeps: int
    n_evaluations: int
    n_failed: int
    history: list
    message: str


def line_search(f, p, direction, scale, f0: float, step: float, golden_iters: int = 12,
                min_step: float = 1e-3, max_expand: int = 60) -> tuple[float, float]:
    """Minimise ``f(p + t * scale * direction)`` over ``t >= 0`` (scaled units): bracket by
    golden-ratio expansion (or contraction), golden-section search, then a parabola through
    the best three points. Returns ``(t, f(t))``; ``(0, f0)`` when nothing improves."""
    d = np.asarray(direction, float) * np.asarray(scale, float)

    def g(t):
        return f(p + t * d)

    a, fa = 0.0, f0
    b, fb = step, g(step)
    while fb >= fa:  # contract until the first trial improves
        b *= GOLDEN**2
        if b < min_step:
            return 0.0, f0
        fb = g(b)
    c = b / GOLDEN**2
    fc = g(c)
    for _ in range(max_expand):  # expand until E rises again: a < b < c, fb below both ends
        if fc >= fb:
            break
        a, fa, b, fb = b, fb, c, fc
        c = b + (b - a) / GOLDEN
        fc = g(c)
    pts = {a: fa, b: fb, c: fc}
    lo, hi = a, c
    x1, x2 = hi - GOLDEN * (hi - lo), lo + GOLDEN * (hi - lo)
    f1, f2 = g(x1), g(x2)
    pts.update({x1: f1, x2: f2})
    for _ in range(golden_iters):
        if hi - lo < min_step:
            break
        if f1 < f2:
            hi, x2, f2 = x2, x1, f1
            x1 = hi - GOLDEN * (hi - lo)
            f1 = g(x1)
            pts[x1] = f1
        else:
            lo, x1, f1 = x1, x2, f2
            x2 = lo + GOLDEN * (hi - lo)
            f2 = g(x2)
            pts[x2] = f2
    best = sorted(pts.items(), key=lambda kv: kv[1])[:3]
    (t0, y0), (t1, y1), (t2, y2) = best
    den = (t1 - t0) * (y1 - y2) - (t1 - t2) * (y1 - y0)
    if abs(den) > 1e-300:
        tq = t1 - 0.5 * ((t1 - t0) ** 2 * (y1 - y2) - (t1 - t2) ** 2 * (y1 - y0)) / den
        if min(t0, t1, t2) < tq < max(t0, t1, t2) and tq not in pts:
            pts[tq] = g(tq)
    t, v = min(pts.items(), key=lambda kv: kv[1])
    return (t, v) if v < f0 else (0.0, f0)


def optimise(function, p0, space: ParameterSpace, *, map_fn=serial_map, lookup=None, max_iter: int = 50,
             ftol: float = 1e-10, xtol: float = 1e-2, initial_step: float = 10.0, max_sweeps: int = 5,
             coordinate_phase: bool = True, golden_iters: int = 8, gradient=None) -> OptimiseResult:
    """Minimise ``function(p)`` as the study did (module docstring).

    Parameters
    ----------
    function : callable ``p -> float``
        The objective (e.g. an FE run and image comparison); may raise.
    p0 : sequence or dict
        Start (a vector in ``space.names`` order, or ``{tissue: (mu, alpha)}``).
    space : ParameterSpace
        Names, steps (the scaled unit), bounds and penalties.
    map_fn : callable
        Batch evaluator of the gradient's forward differences.
    lookup : callable, optional
        Outside cache ``p -> E or None`` (E without penalty).
    max_iter : int
        Steepest-descent iterations at most.
    ftol : float
        Stop when an iteration lowers E by less than ``ftol * max(|E|, 1)``.
    xtol : float
        Stop when a step is shorter than this (scaled units).
    initial_step : float
        First trial step of the first line search (scaled units); later ones start at
        the previous accepted step (at least ``10 xtol``).
    max_sweeps : int
        One-parameter-at-a-time sweeps after the descent (0 or ``coordinate_phase=False``: none).
    golden_iters : int
        Golden-section reductions per line search (each one evaluation) before the parabola.
    gradient : callable ``p -> dE/dp``, optional
        Exact gradient of ``function`` (e.g. ``2 J^T r`` from FE sensitivities) instead of
        the forward differences; the penalty's gradient is added here. If it raises, the
        forward differences are used for that iteration.
    """
    ev = Evaluator(function, space, map_fn, lookup)
    p = space.vector(p0).copy()
    scale = np.asarray(space.steps, float)
    ev.phase = "descent"
    fp = ev(p)
    step = float(initial_step)
    converged, message, it = False, f"stopped after {max_iter} descent iterations", 0
    for it in range(1, max_iter + 1):
        g = None
        if gradient is not None:
            try:
                g = np.asarray(gradient(p), dtype=float).reshape(p.shape) + space.penalty_gradient(p)
            except Exception:  # noqa: BLE001 - e.g. a failed sensitivity solve: fall back
                g = None
        if g is None:
            g = ev.gradient(p, fp)
        g = g * scale  # per scaled unit
        norm = float(np.linalg.norm(g))
        if norm == 0.0 or not np.isfinite(norm):
            converged, message = True, "zero gradient"
            break
        direction = -g / norm
        t, ft = line_search(ev, p, direction, scale, fp, step, golden_iters, min_step=xtol)
        if t == 0.0:
            converged, message = True, "no descent along the gradient"
            break
        p = p + t * (direction * scale)  # as line_search formed it: the point it evaluated, bit for bit
        drop = fp - ft
        fp = ft
        step = max(t, 10 * xtol)
        if drop < ftol * max(abs(fp), 1.0) or t < xtol:
            converged, message = True, "descent converged"
            break
    sweeps = 0
    if coordinate_phase and max_sweeps > 0:
        ev.phase = "coordinate"
        for sweeps in range(1, max_sweeps + 1):
            start = fp
            for i in range(len(p)):
                e = np.eye(len(p))[i]
                for sign in (1.0, -1.0):
                    t, ft = line_search(ev, p, sign * e, scale, fp, max(step, 10 * xtol), golden_iters,
                                        min_step=xtol)
                    if t > 0:
                        p = p + t * ((sign * e) * scale)
                        fp = ft
                        break
            if start - fp < ftol * max(abs(fp), 1.0):
                break
        message += f"; {sweeps} coordinate sweep(s)"
    best = min((e for e in ev.history if e.ok), key=lambda e: e.value, default=None)
    if best is not None and best.value < fp:  # e.g. a finite-difference probe below every accepted step
        p, fp = best.p.copy(), best.value
        message += "; ended at its best evaluated point (not reached by a line search)"
    return OptimiseResult(p, fp, converged, it, sweeps, ev.n_evaluations, ev.n_failed, ev.history, message)
