"""Quasi-static large-strain Newton solver for FElupe items (units mm, N, MPa).

The solver drives any list of objects that follow FElupe's *Item* protocol
(``felupe/mechanics/_protocol.py``): ``item.field`` (a FieldContainer linked to the
global unknowns), ``item.assemble.vector(field=...)`` / ``item.assemble.matrix()``
(sparse, possibly smaller than the global system), ``item.results``; optionally
``item.update(value)`` (ramped by a :class:`Step`), ``item.checkpoint()`` /
``item.restore(checkpoint)`` (used by the increment cutback) and
``item.assemble.multiplier``. Solid bodies from :mod:`footfe.solve.model`, FElupe's own
items and the contact / rigid-bone items of :mod:`footfe.model` mix freely.

Why a hand-written driver instead of ``felupe.Job``: footfe needs increment cutback with
a bounded number of retries and a :class:`SolveFailed` carrying the full history, energy
and force criteria, detection of NaN / inverted elements, factorization reuse (modified
Newton, BFGS), a symmetric PARDISO solve and access to the converged tangent with its
dof partition (adjoint work). FElupe's ``newtonraphson`` offers none of these as options.

Residual sign convention: ``r = sum(item vectors)`` = internal minus external nodal
forces (N). At prescribed dofs ``r`` is the reaction force the support exerts **on** the
body (a top face pushed down in compression has a negative z reaction).

Convergence per increment (both must hold)::

    ||r_free|| <= rtol_force * max(||r_prescribed||, ||rhs_0||, atol_force)
    |du . r| <= rtol_energy * |du_0 . rhs_0|

Example
-------
>>> import felupe as fem
>>> from footfe.solve import Solver, Step, PrincipalStretchMaterial
>>> mesh = fem.Cube(n=2)
>>> field = fem.FieldContainer([fem.Field(fem.RegionHexahedron(mesh), dim=3)])
>>> body = fem.SolidBodyNearlyIncompressible(PrincipalStretchMaterial.ogden(1.0, 2.0), field, bulk=100.0)
>>> bcs = fem.dof.uniaxial(field, clamped=False, return_loadcase=False)
>>> res = Solver(field, [body], bcs).solve([Step("compress", {bcs["move"]: -0.3}, increments=3)])
>>> res.converged, len(res.steps)
(True, 1)
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field as dc_field

import numpy as np
import scipy.sparse as sp

from .linear import LinearSolver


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


@dataclass
class Step:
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
    """

    name: str
    ramp: dict = dc_field(default_factory=dict)
    increments: int = 1
    boundaries: dict | None = None
    grow: bool = False
    start: dict | None = None

    def __post_init__(self):
        if int(self.increments) < 1:
            raise ValueError(f"Step {self.name!r}: increments must be >= 1, got {self.increments}")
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


class _Diverged(Exception):
    pass


def _dot(a, b) -> float:
    """Dot product of 1-D arrays without BLAS: a threaded BLAS ``ddot`` costs
    milliseconds of thread wake-up per call on a loaded machine."""
    return float(np.einsum("i,i->", np.ravel(a), np.ravel(b)))


def _norm(v) -> float:
    """Euclidean norm of a 1-D array (see :func:`_dot`)."""
    return math.sqrt(_dot(v, v))


def _as_vector(r, n: int) -> np.ndarray:
    """Dense 1-D vector of length n from an item's (sparse) vector."""
    if sp.issparse(r):
        r = r.toarray()
    r = np.asarray(r, dtype=float).ravel()
    if r.size > n:
        raise ValueError(f"an item assembled a vector of size {r.size} > system size {n}")
    if r.size < n:
        r = np.concatenate([r, np.zeros(n - r.size)])
    return r


def _as_matrix(K, n: int):
    K = sp.csr_matrix(K)
    if K.shape != (n, n):
        if K.shape[0] > n or K.shape[1] > n:
            raise ValueError(f"an item assembled a matrix of shape {K.shape} > system size {n}")
        K = K.copy()
        K.resize((n, n))
    return K


class Solver:
    """Incremental Newton solver with cutback, for a global field and a list of items.

    Parameters
    ----------
    field : felupe.FieldContainer
        The global unknowns (displacement field, mm).
    items : list
        FElupe items (solid bodies, contact, constraints, loads).
    boundaries : dict of felupe.Boundary
        Dirichlet boundaries (default for all steps).
    linear_solver : {"auto", "pardiso", "scipy"} or LinearSolver
    symmetric : bool
        Symmetric factorization (valid for hyperelastic bodies; set False for items with
        an unsymmetric tangent, e.g. follower loads or frictional contact).
    method : {"newton", "modified", "bfgs"}
        ``newton`` refactorizes every iteration; ``modified`` factorizes once per
        increment (refactorizes when the residual reduction stalls); ``bfgs`` adds
        rank-two inverse updates (Matthies & Strang, as FEBio) on top of that
        factorization, at most ``max_updates`` before a refactorization.
    precision : {"auto", "double", "single"}
        Precision of the PARDISO factorization (see :class:`LinearSolver`); ``auto`` is
        double. ``single`` (+2 refinement steps) suits ``modified`` / ``bfgs`` on
        moderately conditioned systems; convergence is still judged on the double
        residual. Ignored for SciPy (always double).
    rtol_force, atol_force, rtol_energy : float
        Convergence tolerances (see module docstring); ``rtol_energy=None`` disables the
        energy check.
    max_iter : int
        Newton iterations per increment before a cutback.
    max_cutbacks : int
        Consecutive cutbacks allowed before :class:`SolveFailed`.
    cutback_factor : float
        Increment size multiplier on a cutback (0 < f < 1); after two converged
        increments it is grown back by ``1/cutback_factor`` up to the nominal size.
    line_search : int
        Trial step lengths per Newton iteration when the full step does not lower the
        residual norm (or inverts an element), from the second iteration of an increment
        on; 0 disables it. Needed for frictional contact (see :meth:`_line_search`).
    extrapolate : bool
        Start each increment from the linear extrapolation of the last converged one
        (scaled by the ratio of step fractions; across steps too), kept where it is
        admissible (see :meth:`_predict`).
    grow_iterations : int
        Newton iterations at or below which a ``Step(grow=True)`` enlarges its next
        increment.
    reuse_factorization : bool
        For ``modified`` / ``bfgs``: keep the factorization of an earlier increment
        (same dof partition) while the previous increment converged within
        ``reuse_max_iterations`` iterations; stalls still trigger a refactorization.
    release_buffers : bool
        Drop FElupe solid bodies' tangent buffers after each matrix assembly (lower
        peak memory; they are re-allocated at the next assembly).
    reaction_sets : dict name -> (k,) int node indices
        Node sets whose summed reactions are stored per step.
    post : callable or None
        ``post(solver) -> object`` evaluated after each converged step (e.g.
        :func:`footfe.solve.results.evaluate_bodies`), stored in ``StepResult.post``.
    check : callable or None
        ``check(solver) -> str or None`` called after each Newton update; a string
        (reason) triggers a cutback (e.g. an inverted-element test).
    verbose : bool
        Print one line per increment.
    """

    def __init__(
        self,
        field,
        items,
        boundaries=None,
        *,
        linear_solver="auto",
        symmetric: bool = True,
        method: str = "newton",
        precision: str = "auto",
        rtol_force: float = 1e-8,
        atol_force: float = 1e-12,
        rtol_energy: float | None = 1e-14,
        max_iter: int = 25,
        max_cutbacks: int = 6,
        cutback_factor: float = 0.5,
        max_updates: int = 15,
        line_search: int = 3,
        extrapolate: bool = True,
        grow_iterations: int = 8,
        reuse_factorization: bool = True,
        reuse_max_iterations: int = 6,
        release_buffers: bool = True,
        reaction_sets: dict | None = None,
        post=None,
        check=None,
        verbose: bool = False,
    ):
        if method not in ("newton", "modified", "bfgs"):
            raise ValueError(f"method must be 'newton', 'modified' or 'bfgs', got {method!r}")
        if not 0.0 < cutback_factor < 1.0:
            raise ValueError(f"cutback_factor must be in (0, 1), got {cutback_factor}")
        if max_cutbacks < 0 or max_iter < 1:
            raise ValueError("max_cutbacks must be >= 0 and max_iter >= 1")
        for i, item in enumerate(items):
            for attr in ("field", "assemble", "results"):
                if not hasattr(item, attr):
                    raise ValueError(f"item {i} ({type(item).__name__}) is not a FElupe item: no {attr!r}")
        self.field = field
        self.items = list(items)
        self.boundaries = dict(boundaries or {})
        if precision not in ("auto", "double", "single"):
            raise ValueError(f"precision must be 'auto', 'double' or 'single', got {precision!r}")
        if precision == "auto":
            # single precision pays off at 26k Hex8 (3x faster factorizations) but its
            # accuracy falls with the condition number (2e-3 relative after 2 refinement
            # steps there, more BFGS iterations): opt-in only
            precision = "double"
        if isinstance(linear_solver, LinearSolver):
            self.linear = linear_solver
        else:
            self.linear = LinearSolver(linear_solver, symmetric, precision=precision)
        self.method = method
        self.rtol_force, self.atol_force, self.rtol_energy = rtol_force, atol_force, rtol_energy
        self.max_iter, self.max_cutbacks, self.cutback_factor = max_iter, max_cutbacks, cutback_factor
        self.max_updates = max_updates
        if int(line_search) < 0:
            raise ValueError(f"line_search must be >= 0 trial steps, got {line_search}")
        self.line_search = int(line_search)
        self.extrapolate = bool(extrapolate)
        self.grow_iterations = int(grow_iterations)
        self._last_dx = self._last_dt = None
        self._seed_key = None
        self.reaction_sets = {k: np.asarray(v, dtype=int) for k, v in (reaction_sets or {}).items()}
        self.post, self.check, self.verbose = post, check, verbose
        self.item_values: dict = {}
        self.ndof = int(np.sum(field.fieldsizes))
        self.dof0 = self.dof1 = None
        self._residuals: list = []
        self.K = None  # last assembled full tangent (csr)
        self.r = None  # last assembled full residual
        self.release_buffers = release_buffers
        self.reuse_factorization = reuse_factorization
        self.reuse_max_iterations = reuse_max_iterations
        self._factor_key = None
        self._last_iterations = None
        self.timings = {"assemble_vector": 0.0, "assemble_matrix": 0.0, "n_vector": 0, "n_matrix": 0}

    # -- assembly ------------------------------------------------------------------------
    def _values(self) -> np.ndarray:
        return np.concatenate([f.values.ravel() for f in self.field.fields])

    def _set_values(self, x: np.ndarray) -> None:
        offsets = np.insert(self.field.offsets, 0, 0)
        for f, o in zip(self.field.fields, offsets):
            f.values[...] = x[o : o + f.values.size].reshape(f.values.shape)

    def assemble_vector(self) -> np.ndarray:
        """Full residual vector r(x) at the current field values (N)."""
        t0 = time.perf_counter()
        r = np.zeros(self.ndof)
        for item in self.items:
            item.field.link(self.field)
            if self._mean_dilatation(item):
                # FElupe updates the condensed volume ratio by its linearization,
                # Jbar = (v_old + h . du) / V; a first kinematics update at the new u
                # makes the update below exact (du = 0: Jbar = v / V), so r(u) is a
                # function of u alone (consistent tangent, clean BFGS secants)
                item._extract(item.field)
            ri = _as_vector(item.assemble.vector(field=item.field), self.ndof)
            m = getattr(item.assemble, "multiplier", None)
            r += ri if m is None else m * ri
        self.timings["assemble_vector"] += time.perf_counter() - t0
        self.timings["n_vector"] += 1
        if not np.all(np.isfinite(r)):
            raise _Diverged("non-finite residual")
        self.r = r
        return r

    @staticmethod
    def _felupe_solid(item) -> bool:
        import felupe as fem

        return isinstance(item, (fem.SolidBody, fem.SolidBodyNearlyIncompressible))

    @staticmethod
    def _mean_dilatation(item) -> bool:
        import felupe as fem

        return isinstance(item, fem.SolidBodyNearlyIncompressible) and hasattr(item, "_extract")

    def assemble_matrix(self):
        """Full tangent matrix (csr) at the state of the last :meth:`assemble_vector`."""
        t0 = time.perf_counter()
        K = None
        for item in self.items:
            Ki = _as_matrix(item.assemble.matrix(), self.ndof)
            m = getattr(item.assemble, "multiplier", None)
            if m is not None:
                Ki = Ki * m
            K = Ki if K is None else K + Ki
            if self.release_buffers and self._felupe_solid(item):
                # FElupe keeps the 4th-order elasticity (81 values per point) and the
                # element matrices as reusable buffers; dropping them before the
                # factorization lowers the peak memory by ~0.4 GB at 26k elements
                res = item.results
                res.hessian = res.elasticity = res.stiffness_values = res.stiffness = None
        self.timings["assemble_matrix"] += time.perf_counter() - t0
        self.timings["n_matrix"] += 1
        if not np.all(np.isfinite(K.data)):
            raise _Diverged("non-finite tangent")
        self.K = K
        return K

    def tangent(self, reassemble: bool = True):
        """``(K, dof1, dof0)``: the tangent (csr, N/mm) with the free / prescribed dof
        partition, for adjoint sensitivities (``K[dof1][:, dof1]``).

        ``reassemble=True`` (default) assembles it at the current (converged) state;
        ``False`` returns the last assembled one, which for ``modified`` / ``bfgs`` may
        belong to an earlier increment."""
        if reassemble:
            self.assemble_vector()
            self.assemble_matrix()
        return self.K, self.dof1, self.dof0

    # -- checkpoints ---------------------------------------------------------------------
    def _checkpoint(self):
        items = [item.checkpoint() if hasattr(item, "checkpoint") else None for item in self.items]
        return self._values().copy(), items

    def _restore(self, cp) -> None:
        x, items = cp
        self._set_values(x)
        for item, c in zip(self.items, items):
            if c is not None:
                item.field.link(self.field)
                item.restore(c)

    # -- ramping -------------------------------------------------------------------------
    def _apply(self, step: Step, starts: dict, t: float) -> None:
        for obj, target in step.ramp.items():
            v = starts[id(obj)] + t * (np.asarray(target, dtype=float) - starts[id(obj)])
            if hasattr(obj, "mask") and hasattr(obj, "dof"):  # felupe.Boundary
                obj.update(v if np.ndim(v) else float(v))
            else:
                if not hasattr(obj, "update"):
                    raise ValueError(f"step {step.name!r}: ramped object {obj!r} has no update(value)")
                obj.update(v if np.ndim(v) else float(v))
                self.item_values[id(obj)] = v

    # -- one increment -------------------------------------------------------------------
    def _increment(self, boundaries, predictor=None) -> dict:
        import felupe as fem

        x = self._values()
        x_target = fem.dof.apply(self.field, boundaries)
        dof0, dof1 = self.dof0, self.dof1
        residuals = self._residuals = []  # kept for the history of a failed increment
        predicted = False
        if predictor is not None:
            x, r, predicted = self._predict(x, x_target, predictor)
        if not predicted:
            self._set_values(x)
            r = self.assemble_vector()
        du0 = x_target[dof0] - x[dof0]
        reuse = (
            self.reuse_factorization
            and self.method != "newton"
            and self._factor_key is not None
            and np.array_equal(self._factor_key, self.dof1)
            and self._last_iterations is not None
            and self._last_iterations <= self.reuse_max_iterations
            and self.K is not None
        )
        if reuse:
            # keep the factorization (and the tangent for the predictor) of an earlier
            # increment: the previous increment converged fast enough with it
            K = self.K
        else:
            K = self.assemble_matrix()
            self._factorize(K[dof1][:, dof1])
        # linearized out-of-balance of the free dofs including the prescribed increment
        g = r[dof1] + (K[dof1][:, dof0] @ du0 if du0.size else 0.0)
        fref0 = max(float(_norm(g)), self.atol_force)
        energy0 = None
        pairs: list = []
        stalled = False
        skip_pair = False
        prev_norm = np.inf
        for it in range(1, self.max_iter + 1):
            du1 = self._apply_inverse(pairs, -g)
            if not np.all(np.isfinite(du1)):
                raise _Diverged("non-finite solution of the linear system")
            energy = abs(_dot(du1, g))
            if energy0 is None:
                energy0 = max(energy, 1e-300)
            x_old = x
            x = x_old.copy()
            x[dof1] += du1
            if it == 1:
                x[dof0] = x_target[dof0]
            r, reason = self._trial(x)
            rnorm = float(_norm(r[dof1])) if r is not None else np.inf
            # (in the first iteration, which may also move prescribed dofs, only an
            # inadmissible full step of a purely load-driven increment is searched)
            if self.line_search and (not rnorm < prev_norm if it > 1 else (r is None and not np.any(du0))):
                # the full step raised the residual (or inverted an element): backtrack
                alpha, r, rnorm, reason = self._line_search(x_old, du1, g, r, rnorm, reason, prev_norm)
                du1 = alpha * du1
                x = x_old.copy()
                x[dof1] += du1
            if r is None:
                raise _Diverged(reason)
            g_new = r[dof1]
            rnorm = float(_norm(g_new))
            fref = max(float(_norm(r[dof0])) if dof0.size else 0.0, fref0)
            residuals.append(rnorm)
            ok_force = rnorm <= max(self.rtol_force * fref, self.atol_force)
            ok_energy = (
                self.rtol_energy is None
                or abs(_dot(du1, g_new)) <= self.rtol_energy * energy0
                or rnorm <= 1e-3 * self.rtol_force * fref
            )
            if ok_force and ok_energy:
                # Items with internal fields updated from a linearization (FElupe's
                # mean-dilatation body: Jbar = (v + h.du) / V) are consistent only once
                # re-evaluated at an unchanged u. Re-assemble and re-check before
                # accepting, so a step that happened to balance the free dofs with a
                # stale internal pressure is never accepted.
                r = self.assemble_vector()
                g_new = r[dof1]
                rnorm = float(_norm(g_new))
                fref = max(float(_norm(r[dof0])) if dof0.size else 0.0, fref0)
                residuals[-1] = rnorm
                if rnorm <= max(self.rtol_force * fref, self.atol_force):
                    self._last_iterations = it
                    return {"iterations": it, "residuals": residuals, "reused_factorization": reuse,
                            "extrapolated": predicted}
            if rnorm > 1e8 * fref:
                raise _Diverged(f"residual exploded ({rnorm:.3e} N)")
            if self.method == "newton":
                refactor = True
            elif self.method == "modified":
                refactor = rnorm > 0.9 * prev_norm
            else:  # bfgs: on a first stall restart the updates, on a second refactorize
                refactor = len(pairs) >= self.max_updates or (rnorm > prev_norm and stalled)
                if rnorm > prev_norm and not refactor:
                    stalled = True
                    pairs = []
                    skip_pair = True  # the stalled step's secant is not used
            if refactor:
                K = self.assemble_matrix()
                self._factorize(K[dof1][:, dof1])
                pairs = []
                stalled = skip_pair = False
            elif self.method == "bfgs" and it > 1 and skip_pair:
                skip_pair = False
            elif self.method == "bfgs" and it > 1:
                # the first step also moved the prescribed dofs: its secant pair would
                # mix that (linearized) change into y, so pairs start at iteration 2
                y = g_new - g
                sy = _dot(du1, y)
                if sy > 1e-12 * float(_norm(du1) * _norm(y)):
                    pairs.append((du1, y, 1.0 / sy))
            g = g_new
            prev_norm = rnorm
        raise _Diverged(f"no convergence in {self.max_iter} iterations (last |r| = {residuals[-1]:.3e} N)")

    def _predict(self, x, x_target, dx):
        """Linear extrapolation of the last converged increment (``dx`` on the free
        dofs, as Abaqus' default ``EXTRAPOLATION=LINEAR``): the predicted state, with the
        prescribed dofs at their targets, is kept if it is admissible (no inverted
        element, no ``check`` failure). Its residual is not compared with the
        unextrapolated start: with stiff penalties a better guess often has the larger
        residual norm. Measured on the 4 mm phantom's MRI scenario: 48 Newton
        iterations with the predictor, 54 without. Returns ``(x, r, accepted)``."""
        xp = x.copy()
        xp[self.dof0] = x_target[self.dof0]
        xp[self.dof1] += dx[self.dof1]
        rp, _ = self._trial(xp)
        if rp is not None:
            self.timings["extrapolated"] = self.timings.get("extrapolated", 0) + 1
            return xp, rp, True
        return x, None, False

    def _trial(self, x):
        """Residual at the trial state ``x``: ``(r, None)``, or ``(None, reason)`` when the
        state is inadmissible (user ``check``, inverted element)."""
        self._set_values(x)
        if self.check is not None:
            reason = self.check(self)
            if reason:
                return None, reason
        try:
            return self.assemble_vector(), None
        except FloatingPointError as exc:
            return None, str(exc)

    def _line_search(self, x_old, du, g0, r1, n1, reason1, prev_norm):
        """Backtracking along ``du`` from ``x_old`` when the full Newton step did not lower
        the residual norm ``prev_norm``: step lengths from the root of the directional
        residual ``s(a) = du . r(x_old + a du)`` (linear interpolation between the last two
        points, as Abaqus' and FEBio's line searches), kept within [0.1, 0.9] of the last
        one; at most ``line_search`` trials. Returns ``(alpha, r, |r|, reason)`` of the
        best admissible point (alpha = 1: the full step). Frictional contact needs it:
        a sliding node's tangent has no stiffness along its slip direction, so Newton's
        full step overshoots and the slip direction flips every iteration (a 2-cycle)."""
        dof1 = self.dof1
        s0 = _dot(du, g0)
        best = (1.0, r1, n1, reason1)
        last = 1.0
        a_prev, s_prev = 1.0, (_dot(du, r1[dof1]) if r1 is not None else np.inf)
        for _ in range(int(self.line_search)):
            if s0 < 0 < s_prev < np.inf:
                a = a_prev * s0 / (s0 - s_prev)
            else:
                a = 0.5 * a_prev
            a = min(max(a, 0.1 * a_prev), 0.9 * a_prev)
            x = x_old.copy()
            x[dof1] += a * du
            r, reason = self._trial(x)
            n = float(_norm(r[dof1])) if r is not None else np.inf
            last = a
            if n < best[2]:
                best = (a, r, n, reason)
            if n < prev_norm:
                break
            a_prev, s_prev = a, (_dot(du, r[dof1]) if r is not None else np.inf)
        self.timings["line_searches"] = self.timings.get("line_searches", 0) + 1
        if best[0] != last:
            # items keep the trial state of their last evaluation: re-evaluate the best
            x = x_old.copy()
            x[dof1] += best[0] * du
            r, reason = self._trial(x)
            best = (best[0], r, float(_norm(r[dof1])) if r is not None else np.inf, reason)
        return best

    def _seed_pattern(self):
        """Union of the items' ``sparsity()`` patterns (csr, full system) or None: the
        couplings an item may add later (contact candidates), analysed up front."""
        P = None
        for item in self.items:
            f = getattr(item, "sparsity", None)
            if f is None:
                continue
            item.field.link(self.field)
            Pi = _as_matrix(f(), self.ndof)
            P = Pi if P is None else P + Pi
        return P

    def _factorize(self, K11) -> None:
        if self._seed_key is None or not np.array_equal(self._seed_key, self.dof1):
            P = self._seed_pattern()
            if P is not None:
                self.linear.seed = abs(P)[self.dof1][:, self.dof1] + abs(K11)
            self._seed_key = self.dof1.copy()
        self._factor_key = self.dof1.copy()
        d = K11.diagonal()
        if np.any(d == 0):
            raise ValueError(
                f"{int(np.sum(d == 0))} free degrees of freedom have no stiffness (nodes not in any "
                "body and not constrained, e.g. rigid-bone nodes without their constraint)"
            )
        self.linear.factorize(K11)

    def _apply_inverse(self, pairs, v) -> np.ndarray:
        """BFGS inverse (Matthies & Strang 1979; L-BFGS two-loop form) around the
        factorized K0: ``H v`` with pairs (s = du, y = change of residual, 1 / s.y)."""
        q = np.array(v, dtype=float)
        alphas = []
        for s, y, rho in reversed(pairs):
            a = rho * _dot(s, q)
            alphas.append(a)
            q -= a * y
        z = self.linear.solve(q)
        for (s, y, rho), a in zip(pairs, reversed(alphas)):
            z += (a - rho * _dot(y, z)) * s
        return z

    # -- driver --------------------------------------------------------------------------
    def solve(self, steps) -> SolveResult:
        """Run the steps in order; return a :class:`SolveResult` or raise
        :class:`SolveFailed`."""
        import felupe as fem

        t_start = time.perf_counter()
        results, history = [], []
        for step in steps:
            if not isinstance(step, Step):
                raise ValueError(f"steps must be footfe.solve.Step objects, got {type(step).__name__}")
            boundaries = self.boundaries if step.boundaries is None else dict(step.boundaries)
            self.boundaries = boundaries
            self.dof0, self.dof1 = fem.dof.partition(self.field, boundaries)
            starts = {}
            for obj in step.ramp:
                if hasattr(obj, "mask") and hasattr(obj, "dof"):
                    starts[id(obj)] = np.asarray(obj.value, dtype=float)
                else:
                    s0 = (step.start or {}).get(obj, self.item_values.get(id(obj), 0.0))
                    starts[id(obj)] = np.asarray(s0, dtype=float)
            dt_nominal = 1.0 / step.increments
            t, dt, n_cut, n_ok, inc = 0.0, dt_nominal, 0, 0, 0
            incs = []
            while t < 1.0 - 1e-12:
                dt = min(dt, 1.0 - t)
                cp = self._checkpoint()
                self._apply(step, starts, t + dt)
                entry = {"step": step.name, "t": t + dt, "dt": dt}
                predictor = None
                if self.extrapolate and self._last_dx is not None:
                    predictor = (dt / self._last_dt) * self._last_dx
                try:
                    info = self._increment(boundaries, predictor)
                except (_Diverged, FloatingPointError, np.linalg.LinAlgError, RuntimeError) as exc:
                    if isinstance(exc, SolveFailed):
                        raise
                    entry.update(converged=False, reason=str(exc), residuals=list(self._residuals))
                    history.append(entry)
                    self._restore(cp)
                    self._apply(step, starts, t)
                    self._last_iterations = None  # refactorize on the retry
                    n_cut += 1
                    if self.verbose:
                        print(f"[footfe.solve] {step.name} t={t + dt:.4f}: {exc}; cutback {n_cut}")
                    if n_cut > self.max_cutbacks:
                        raise SolveFailed(
                            f"step {step.name!r} failed at fraction {t:.6g} after {n_cut - 1} cutbacks: {exc}",
                            step.name, inc, t, history,
                        ) from None
                    dt *= self.cutback_factor
                    n_ok = 0
                    continue
                entry.update(converged=True, reason="", **info)
                history.append(entry)
                incs.append({"t": t + dt, "iterations": info["iterations"], "residuals": info["residuals"]})
                if self.verbose:
                    print(f"[footfe.solve] {step.name} t={t + dt:.4f}: {info['iterations']} it, |r|={info['residuals'][-1]:.2e}")
                for item in self.items:
                    upd = getattr(item.results, "update_statevars", None)
                    if upd is not None:
                        upd()
                self._last_dx, self._last_dt = self._values() - cp[0], dt
                t += dt
                inc += 1
                n_cut = 0
                n_ok += 1
                if n_ok >= 2 and dt < dt_nominal:
                    dt = min(dt / self.cutback_factor, dt_nominal)
                elif step.grow and info["iterations"] <= self.grow_iterations:
                    # adaptive: an easy increment doubles the next (up to the step's end)
                    dt = dt / self.cutback_factor
            r = self.r.copy()
            reactions = {}
            dim = self.field.fields[0].dim
            for name, nodes in self.reaction_sets.items():
                reactions[name] = r[: self.field.fields[0].values.size].reshape(-1, dim)[nodes].sum(0)
            sr = StepResult(step.name, self.field.fields[0].values.copy(), r, reactions, incs)
            if self.post is not None:
                sr.post = self.post(self)
            results.append(sr)
        self.timings.update(
            total=time.perf_counter() - t_start,
            factorize=self.linear.time_factorize,
            linear_solve=self.linear.time_solve,
            n_factorize=self.linear.n_factorize,
            n_solve=self.linear.n_solve,
            n_analysis=self.linear.n_analysis,
            perturbed_pivots_last=self.linear.perturbed_pivots,
        )
        return SolveResult(results, self.linear.name, self.method, True, dict(self.timings), history)
