"""Load steps driven to convergence: the quasi-static large-strain solver (units mm, N, MPa).

The solver drives any list of objects that follow FElupe's *Item* protocol
(``felupe/mechanics/_protocol.py``): ``item.field`` (a FieldContainer linked to the
global unknowns), ``item.assemble.vector(field=...)`` / ``item.assemble.matrix()``
(sparse, possibly smaller than the global system), ``item.results``; optionally
``item.update(value)`` (ramped by a :class:`RampStep`), ``item.checkpoint()`` /
``item.restore(checkpoint)`` (used by the increment cutback) and
``item.assemble.multiplier``. Solid bodies from :mod:`footfe.solve.bodies`, FElupe's own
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
>>> from footfe.solve import Solver, RampStep, PrincipalStretchMaterial
>>> mesh = fem.Cube(n=2)
>>> field = fem.FieldContainer([fem.Field(fem.RegionHexahedron(mesh), dim=3)])
>>> body = fem.SolidBodyNearlyIncompressible(PrincipalStretchMaterial.ogden(1.0, 2.0), field, bulk=100.0)
>>> bcs = fem.dof.uniaxial(field, clamped=False, return_loadcase=False)
>>> res = Solver(field, [body], bcs).solve([RampStep("compress", {bcs["move"]: -0.3}, increments=3)])
>>> res.converged, len(res.steps)
(True, 1)
"""

from __future__ import annotations

import time

import numpy as np

from .assembly import Diverged
from .linear import LinearSolver
from .newton import NewtonSolver
from .steps import RampStep, SolveFailed, SolveResult, StepResult

__all__ = ["Solver"]


class Solver(NewtonSolver):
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
    stall_iterations : int or None
        Cut back earlier, once that many Newton iterations in a row have not lowered the
        increment's best residual norm (a cycle; see :meth:`_stalled`); None: never.
    max_cutbacks : int
        Consecutive cutbacks allowed before :class:`SolveFailed`.
    cutback_factor : float
        Increment size multiplier on a cutback (0 < f < 1); after two converged
        increments it is grown back by ``1/cutback_factor`` up to the nominal size.
    line_search : int
        Trial step lengths per Newton iteration when the full step does not lower the
        residual norm (or inverts an element), from the second iteration of an increment
        on; in the first iteration only a full step of a load-driven increment that
        inverts an element (or fails ``check``) is searched; 0 disables it.
        Needed for frictional contact (see :meth:`_line_search`).
    max_step : float or None
        Largest change of one unknown (mm) in a Newton iteration; a longer step is
        scaled down as a whole before the line search (None: no limit). For soft
        supports, where the first iterations of an increment would run single nodes far
        off (the foam mat).
    cap_first_increment_only : bool
        Apply ``max_step`` only until the step's first increment has converged (first
        touch on a soft support), not in the later increments, where a capped step whose
        direction is right crawls (docs/solve.md, "Session 10").
    extrapolate : bool or "descent"
        Start each increment from the linear extrapolation of the last converged one
        (scaled by the ratio of step fractions; across steps too), kept where it is
        admissible (see :meth:`_predict`); ``"descent"``: in a load-driven increment
        kept only where it also lowers the free residual of the unextrapolated start.
    grow_iterations : int
        Newton iterations at or below which a ``RampStep(grow=True)`` enlarges its next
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
    reduction : footfe.solve.reduction.RigidElimination or None
        Rigid bodies eliminated from the system (see :class:`~footfe.solve.assembly.Assembler`).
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
        stall_iterations: int | None = None,
        max_cutbacks: int = 6,
        cutback_factor: float = 0.5,
        max_updates: int = 15,
        line_search: int = 3,
        max_step: float | None = None,
        cap_first_increment_only: bool = False,
        extrapolate: bool = True,
        grow_iterations: int = 8,
        reuse_factorization: bool = True,
        reuse_max_iterations: int = 6,
        release_buffers: bool = True,
        reaction_sets: dict | None = None,
        post=None,
        check=None,
        verbose: bool = False,
        reduction=None,
    ):
        if method not in ("newton", "modified", "bfgs"):
            raise ValueError(f"method must be 'newton', 'modified' or 'bfgs', got {method!r}")
        if not 0.0 < cutback_factor < 1.0:
            raise ValueError(f"cutback_factor must be in (0, 1), got {cutback_factor}")
        if max_cutbacks < 0 or max_iter < 1:
            raise ValueError("max_cutbacks must be >= 0 and max_iter >= 1")
        super().__init__(field, items, release_buffers, reduction)
        self.boundaries = dict(boundaries or {})
        if precision not in ("auto", "double", "single"):
            raise ValueError(f"precision must be 'auto', 'double' or 'single', got {precision!r}")
        if precision == "auto":
            # single precision is faster but its accuracy falls with the condition
            # number (more iterations on stiff systems; docs/solve.md): opt-in only
            precision = "double"
        if isinstance(linear_solver, LinearSolver):
            self.linear = linear_solver
        else:
            self.linear = LinearSolver(linear_solver, symmetric, precision=precision)
        self.method = method
        self.rtol_force, self.atol_force, self.rtol_energy = rtol_force, atol_force, rtol_energy
        self.max_iter, self.max_cutbacks, self.cutback_factor = max_iter, max_cutbacks, cutback_factor
        if stall_iterations is not None and int(stall_iterations) < 1:
            raise ValueError(f"stall_iterations must be >= 1 or None, got {stall_iterations!r}")
        self.stall_iterations = None if stall_iterations is None else int(stall_iterations)
        self.max_updates = max_updates
        if int(line_search) < 0:
            raise ValueError(f"line_search must be >= 0 trial steps, got {line_search}")
        self.line_search = int(line_search)
        if max_step is not None and not max_step > 0:
            raise ValueError(f"max_step must be > 0 mm or None, got {max_step!r}")
        self.max_step = None if max_step is None else float(max_step)
        self.cap_first_increment_only = bool(cap_first_increment_only)
        if extrapolate not in (True, False, "descent"):
            raise ValueError(f"extrapolate must be True, False or 'descent', got {extrapolate!r}")
        self.extrapolate = extrapolate if extrapolate == "descent" else bool(extrapolate)
        self.grow_iterations = int(grow_iterations)
        self._last_dx = self._last_dt = None
        self._seed_key = None
        self.reaction_sets = {k: np.asarray(v, dtype=int) for k, v in (reaction_sets or {}).items()}
        self.post, self.check, self.verbose = post, check, verbose
        self.item_values: dict = {}
        self.dof0 = self.dof1 = None
        self._residuals: list = []
        self.reuse_factorization = reuse_factorization
        self.reuse_max_iterations = reuse_max_iterations
        self._factor_key = None
        self._last_iterations = None

    # -- ramping -------------------------------------------------------------------------
    def _apply(self, step: RampStep, starts: dict, t: float) -> None:
        for obj, target in step.ramp.items():
            v = starts[id(obj)] + t * (np.asarray(target, dtype=float) - starts[id(obj)])
            if hasattr(obj, "mask") and hasattr(obj, "dof"):  # felupe.Boundary
                obj.update(v if np.ndim(v) else float(v))
            else:
                if not hasattr(obj, "update"):
                    raise ValueError(f"step {step.name!r}: ramped object {obj!r} has no update(value)")
                obj.update(v if np.ndim(v) else float(v))
                self.item_values[id(obj)] = v

    # -- driver --------------------------------------------------------------------------
    def accept_increment(self) -> None:
        """Make the current (converged) trial state of every item its converged state."""
        for item in self.items:
            upd = getattr(item.results, "update_statevars", None)
            if upd is not None:
                upd()

    def state(self) -> dict:
        """The solver's state after a converged step, enough to continue a solve in a new
        process exactly as it would have gone on (see :meth:`set_state`): the unknowns,
        every item's internal state, the last increment (for the predictor) and its
        iteration count (for factorization reuse)."""
        x, items = self.checkpoint()
        return {"x": x, "items": items, "last_dx": self._last_dx, "last_dt": self._last_dt,
                "last_iterations": self._last_iterations}

    def set_state(self, state: dict) -> None:
        """Restore a :meth:`state` (e.g. loaded from a checkpoint file)."""
        self.restore((np.asarray(state["x"], dtype=float), state["items"]))
        self._last_dx, self._last_dt = state.get("last_dx"), state.get("last_dt")
        self._last_iterations = state.get("last_iterations")

    def _starts(self, step: RampStep) -> dict:
        starts = {}
        for obj in step.ramp:
            if hasattr(obj, "mask") and hasattr(obj, "dof"):
                starts[id(obj)] = np.asarray(obj.value, dtype=float)
            else:
                s0 = (step.start or {}).get(obj, self.item_values.get(id(obj), 0.0))
                starts[id(obj)] = np.asarray(s0, dtype=float)
        return starts

    def _approach(self, step, index, boundaries, starts, history, hook) -> tuple[list, float]:
        """Run ``step.approach`` from the step's start; where it probed, move the ramps'
        starts to where the probes left them. Returns the probes' entries (or []) and the
        first increment of the force-controlled rest: the whole rest where the probes
        carried their ``reach`` (or all of them ran), the step's own first increment where
        they stopped short (their linearization missed the load, e.g. a sole that touches
        everywhere from the start: the rest is then no small remainder)."""
        approach = step.approach
        probes, carried, t_probe = approach.run(self, step, boundaries, starts, history)
        if not probes:
            return [], 1.0 / step.increments
        # the rest of the load as one increment from the probe's equilibrium: every
        # ramp starts where the probes left it, the approach's load at what it carries
        for obj, target in step.ramp.items():
            s0 = np.asarray(starts[id(obj)], dtype=float)
            starts[id(obj)] = s0 + t_probe * (np.asarray(target, dtype=float) - s0)
        key = id(step.approach.load)
        start = np.array(np.broadcast_to(starts[key], np.shape(step.ramp[step.approach.load])), dtype=float)
        start.reshape(-1)[step.approach.axis] = carried
        starts[key] = start
        self._apply(step, starts, 0.0)
        if hook("increment"):
            # progress reports see the probes too, at the share of the load they carry
            for p in probes:
                hook("increment")(self, index, step, {"step": step.name, "t": p["share"], "dt": 0.0,
                                                      "converged": True, **{k: p[k] for k in (
                                                          "iterations", "residuals", "approach")}})
        complete = probes[-1]["share"] >= approach.reach or len(probes) >= approach.probes
        return probes, 1.0 if complete else 1.0 / step.increments

    def _restart(self, step: RampStep, saved: tuple, history: list, reason: str) -> dict:
        """Go back to ``saved`` = (checkpoint, starts) of the step's start, note ``reason``
        in the history; returns the starts."""
        self.restore(saved[0])
        starts = saved[1]
        self._apply(step, starts, 0.0)
        self._last_dx = self._last_dt = None
        history.append({"step": step.name, "t": 0.0, "dt": 0.0, "converged": False, "reason": reason})
        if self.verbose:
            print(f"[footfe.solve] {step.name}: {reason}")
        return starts

    def _warm_start(self, step: RampStep, guess: np.ndarray, starts: dict) -> dict:
        """Continue ``step`` from the unknowns ``guess`` (a converged state of a nearby
        problem, e.g. the same foot at other joint angles): the unknowns are set to it, the
        step's ramped boundaries start from the values ``guess`` has at their dofs, its
        ramped items (loads) from their targets (the guess is taken to carry the step's
        loads). The first increment is then the whole change of the prescribed values
        from ``guess``; a cutback shortens that change and continues from ``guess`` (or
        from the last converged part of the continuation), never from rest. Returns the
        new ``starts`` and whether any prescribed value changes along the step (if none,
        a cutback cannot help: the solve then starts cold after the first failure), or
        None if ``guess`` is inadmissible here (an inverted element).

        Why not ``guess`` with the prescribed dofs set to their targets: a turned bone
        then shears only the layer of cells on its surface, far out of balance in a stiff
        tissue, and Newton from there runs off and inverts a cell even for 0.1 deg (the
        phantom's probes, docs/bone_config.md); from ``guess`` itself the first Newton
        iteration carries the change into the tissue by the tangent."""
        if self._trial(guess)[0] is None:
            return None
        offsets = np.insert(self.field.offsets, 0, 0)
        starts, ramps = dict(starts), False
        for obj, target in step.ramp.items():
            if hasattr(obj, "mask") and hasattr(obj, "dof"):  # felupe.Boundary
                o = offsets[[obj.field is f for f in self.field.fields].index(True)]
                starts[id(obj)] = guess[obj.dof + o].copy()
                ramps = ramps or not np.allclose(starts[id(obj)], target, rtol=0.0, atol=1e-12)
            else:
                starts[id(obj)] = np.asarray(target, dtype=float)
        self._apply(step, starts, 0.0)
        return starts, ramps

    def solve(self, steps, *, first: int = 0, observer=None) -> SolveResult:
        """Run the steps in order; return a :class:`SolveResult` or raise
        :class:`SolveFailed`.

        Parameters
        ----------
        steps : list of RampStep
        first : int
            Index of the first step to solve. The steps before it are taken as converged:
            their ramps are set to their end values (boundaries and item values), the
            unknowns are left as they are (restore them first with :meth:`set_state`).
        observer : object or None
            Hooks, each optional: ``guess(solver, index, step)`` returns a full vector of
            unknowns to start the step from, or None (a warm start: the step then
            continues from that state, see :meth:`_warm_start`);
            ``increment(solver, index, step, entry)`` after each converged increment;
            ``step(solver, index, step, result)`` after each converged step (the
            :class:`StepResult`).
        """
        t_start = time.perf_counter()
        results, history = [], []
        hook = lambda name: getattr(observer, name, None) if observer is not None else None  # noqa: E731
        for index, step in enumerate(steps):
            if not isinstance(step, RampStep):
                raise ValueError(f"steps must be footfe.solve.RampStep objects, got {type(step).__name__}")
            boundaries = self.boundaries if step.boundaries is None else dict(step.boundaries)
            self.boundaries = boundaries
            self.dof0, self.dof1 = self.partition(boundaries)
            starts = self._starts(step)
            if index < first:
                self._apply(step, starts, 1.0)
                continue
            dt_nominal = 1.0 / step.increments
            t, dt, n_cut, n_ok, inc = 0.0, dt_nominal, 0, 0, 0
            guess = hook("guess")(self, index, step) if hook("guess") else None
            cold = None  # the step's own start, for a cold start if the warm continuation fails
            if guess is not None:
                guess = np.asarray(guess, dtype=float)
                if guess.shape != (self.ndof,):
                    raise ValueError(f"warm start of step {step.name!r}: expected {self.ndof} unknowns, got {guess.shape}")
                cold = (self.checkpoint(), dict(starts))
                warm = self._warm_start(step, guess, starts)
                if warm is None:  # the guess inverts an element here: start cold
                    self.timings["warm_start_failed"] = self.timings.get("warm_start_failed", 0) + 1
                    self.restore(cold[0])
                    guess = cold = None
                else:
                    starts, ramps = warm
                    dt = 1.0
            incs = []
            self.capping = True  # the approach's probes are first touch too
            fallback = None  # the step's start, for a force ramp from it if the probes' rest fails
            if step.approach is not None and guess is None:
                fallback = (self.checkpoint(), dict(starts))
                probes, dt = self._approach(step, index, boundaries, starts, history, hook)
                incs += probes
            while t < 1.0 - 1e-12:
                dt = min(dt, 1.0 - t)
                cp = self.checkpoint()
                self._apply(step, starts, t + dt)
                entry = {"step": step.name, "t": t + dt, "dt": dt}
                predictor = None
                if self.extrapolate and self._last_dx is not None:
                    predictor = (dt / self._last_dt) * self._last_dx
                self.capping = not (self.cap_first_increment_only and t > 0.0)
                try:
                    info = self._increment(boundaries, predictor)
                except (Diverged, FloatingPointError, np.linalg.LinAlgError, RuntimeError) as exc:
                    if isinstance(exc, SolveFailed):
                        raise
                    entry.update(converged=False, reason=str(exc), residuals=list(self._residuals))
                    history.append(entry)
                    self.restore(cp)
                    self._apply(step, starts, t)
                    self._last_iterations = None  # refactorize on the retry
                    n_cut += 1
                    if self.verbose:
                        print(f"[footfe.solve] {step.name} t={t + dt:.4f}: {exc}; cutback {n_cut}")
                    if cold is not None and (n_cut > self.max_cutbacks or not ramps):
                        # the continuation from the warm start failed (or, with no prescribed
                        # value to ramp from the guess, a cutback would repeat it): the step
                        # from its own start, as without a warm start (the approach's probes
                        # where it has one)
                        self.timings["warm_start_failed"] = self.timings.get("warm_start_failed", 0) + 1
                        starts = self._restart(step, cold, history, "warm start: the continuation failed; cold start")
                        t, inc, incs, cold, n_cut, n_ok, dt = 0.0, 0, [], None, 0, 0, dt_nominal
                        if step.approach is not None:
                            fallback = (self.checkpoint(), dict(starts))
                            probes, dt = self._approach(step, index, boundaries, starts, history, hook)
                            incs += probes
                        continue
                    if n_cut > self.max_cutbacks and fallback is not None and t == 0.0:
                        # the rest after the probes failed from their state: the force ramp
                        # from the step's start, in the step's own increments (the path a
                        # step without an approach takes)
                        starts = self._restart(step, fallback, history,
                                               "approach: the rest after the probes failed; force ramp from the start")
                        incs = [e for e in incs if not e.get("approach")]
                        fallback, n_cut, dt = None, 0, dt_nominal
                        continue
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
                self.accept_increment()
                self._last_dx, self._last_dt = self.values() - cp[0], dt
                t += dt
                inc += 1
                n_cut = 0
                n_ok += 1
                if hook("increment"):
                    hook("increment")(self, index, step, entry)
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
            if hook("step"):
                hook("step")(self, index, step, sr)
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
