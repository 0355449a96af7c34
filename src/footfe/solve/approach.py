"""Travel-controlled approach of a force-controlled rigid body (units mm, N).

A force-controlled body that starts barely touching (the loading plate at first touch)
is a badly posed start for Newton: the load acts on a contact patch that still has to
form, an initial overlap preloads the patch (the start is no equilibrium), the first
increments are small and need many iterations each, and overshoots invert elements
(cutbacks). :class:`TravelApproach` starts such a step differently:

1. the body's controlled coordinate is prescribed (its dof joins the Dirichlet set) for
   one *probe* increment; from the tangent at the start, the load the body would carry
   in equilibrium at travel ``d`` is linearized as ``c + k0 d`` with the condensed
   stiffness ``k0 = K_pp - K_pf K_ff^-1 K_fp``, and the probe travels
   ``d = share (F - c) / k0`` (at most ``max_travel``; cut back on a failure; no probe
   where ``c >= F``, the start already carries the load);
   with ``probes > 1`` each next probe is sized the same way from the tangent where the
   last ended, until the carried load reaches ``reach`` of the step's load change; the
   step's other ramps stand at the share the probes carry (with ``follow``);
2. the probe, converged to a loose ``tolerance`` (it is only a start), is an
   equilibrium under the load the body then carries (its reaction) to that tolerance;
   the step's force ramp continues from that load, as one increment unless it needs
   cutbacks, and converges to the solver's tolerance.

The converged state at the end of the step solves the same equations as a purely
force-controlled path. Without friction it is the same state to the Newton tolerance
(the probe's looser tolerance only changes where the rest starts from);
with friction the state depends on the increments (the stick reference points are
interpolated within an increment), as it does between two force-controlled runs with
different increments (measured in docs/solve.md).

Example
-------
>>> import numpy as np, felupe as fem
>>> from footfe.solve import RampStep, Solver, PrincipalStretchMaterial
>>> from footfe.solve.approach import TravelApproach
>>> mesh = fem.Cube(n=3)
>>> field = fem.FieldContainer([fem.Field(fem.RegionHexahedron(mesh), dim=3)])
>>> body = fem.SolidBodyNearlyIncompressible(PrincipalStretchMaterial.ogden(1.0, 2.0), field, bulk=100.0)
>>> top = np.flatnonzero(mesh.points[:, 2] == 1)
>>> load = fem.PointLoad(field, top[:1])
>>> others = np.isin(np.arange(mesh.npoints), top[1:])
>>> fixed = {"bottom": fem.Boundary(field[0], fz=0), "top": fem.Boundary(field[0], mask=others)}
>>> probe = fem.Boundary(field[0], mask=np.arange(mesh.npoints) == top[0], skip=(1, 1, 0))
>>> approach = TravelApproach(probe, load, 3 * top[0] + 2, axis=2)
>>> step = RampStep("pull", {load: [0.0, 0.0, 0.01]}, approach=approach)
>>> res = Solver(field, [body, load], fixed).solve([step])
>>> [inc.get("approach", False) for inc in res.steps[0].increments]
[True, False]
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .assembly import Diverged, dot

__all__ = ["TravelApproach"]


@dataclass
class TravelApproach:
    """The travel-controlled start of a force-controlled step (see module docstring).

    Parameters
    ----------
    boundary : felupe.Boundary
        Prescribes the controlled coordinate (one point, one axis) during the probe; its
        value is set by the approach (mm of displacement).
    load : item
        The load item the step ramps on that coordinate (e.g. ``felupe.PointLoad``),
        whose value is a 3-vector (N).
    dof : int
        Global index of the controlled degree of freedom.
    axis : int
        Component of the load vector acting on ``dof``.
    share : float
        Share (0..1] of the step's load change the probe aims at with the start
        stiffness ``k0`` (the rest is one force-controlled increment). The linearization
        at a preloaded start overestimates what the probe carries (4 mm phantom, 75 N:
        35 N at share 1), and a long probe costs iterations; 0.5 measured best there.
    max_travel : float, mm
        Largest probe travel (protects a sole that touches at one node, where the
        condensed stiffness is tiny).
    tolerance : float or None
        The probe is a point on the way, not a result: its Newton iterations stop once
        the free residual norm is at most ``tolerance`` times the step's load change
        (N; or at the solver's own criteria, whichever comes first). The force-controlled
        rest, which ends the step, converges to the solver's tolerance. None: the probe
        too. Measured (docs/solve.md "The first load level"): 0.01 saves the probe's
        slow tail of iterations (4 mm phantom, 75 N: 6 -> 2) and the rest needs no more.
    probes : int
        Most probes in a row. Each is sized from the tangent at the end of the one before
        (``share`` of the load still missing, linearized there), so a contact that forms
        and stiffens is followed by travel, where force control overshoots.
    reach : float
        Probing stops once the carried load is this share (0..1] of the step's load
        change (or after ``probes``); the rest is one force-controlled increment.
    grow : float
        Factor (>= 1) on the travel cap after a probe that converged within the solver's
        ``grow_iterations`` (the cap starts at ``max_travel``).
    follow : float or None
        None (default): the step's other ramps stay at their start during the probes
        (right for one short probe; the foam mat's and the plate's tests measure that
        path). A number: a probe is sized for a predicted share of the load, and the
        step's other ramps stand at it; where the share it carries differs by more than ``follow`` the
        probe is converged again at the same travel with the ramps at the carried share
        (under friction the end state depends on the path: measured in docs/solve.md,
        "The first load level on the floor").
    search_first : bool
        Whether a probe's first full Newton step that inverts an element (or fails the
        solver's ``check``) is searched along its free part (the prescribed travel kept),
        instead of cutting the probe back. A probe converged to the loose ``tolerance``
        leaves an out-of-balance that the next probe's first step corrects in full; on
        the soft fat that alone can invert a cell at any travel (the 40k plate,
        docs/solve.md). False keeps the solver's rule (cut back).
    """

    boundary: object
    load: object
    dof: int
    axis: int = 2
    share: float = 0.5
    max_travel: float = np.inf
    tolerance: float | None = 0.01
    probes: int = 1
    reach: float = 1.0
    grow: float = 1.0
    follow: float | None = None
    search_first: bool = False

    def __post_init__(self):
        if not 0.0 < self.share <= 1.0:
            raise ValueError(f"approach share must be in (0, 1], got {self.share!r}")
        if not self.max_travel > 0:
            raise ValueError(f"approach max_travel must be > 0 mm, got {self.max_travel!r}")
        if int(self.probes) < 1:
            raise ValueError(f"approach probes must be >= 1, got {self.probes!r}")
        if not 0.0 < self.reach <= 1.0:
            raise ValueError(f"approach reach must be in (0, 1], got {self.reach!r}")
        if not self.grow >= 1.0:
            raise ValueError(f"approach grow must be >= 1, got {self.grow!r}")
        self.dof, self.axis, self.probes = int(self.dof), int(self.axis), int(self.probes)

    def run(self, solver, step, boundaries: dict, starts: dict, history: list) -> tuple[list, float, float]:
        """Probe ``step`` with ``solver`` (a :class:`footfe.solve.Solver` whose field is
        at the step's start): returns the converged probe increments (entries as the
        solver's; none if every probe failed, the state is then the start), the load
        (N, component ``axis``) the body carries at the end and the step fraction ``t``
        at which the step's other ramps (the load's other components included) stand
        then (0 without ``follow``). With ``follow`` each probe moves them along, to the
        share of the load it carries, so the path stays near the proportional one of
        force control (it matters under friction). Failed probes are appended to ``history``. The solver's dof
        partition is back to ``boundaries`` afterwards."""
        key = id(self.load)
        if key not in starts:
            raise ValueError(f"step {step.name!r}: the approach's load is not ramped by the step")
        target = np.ravel(step.ramp[self.load])
        lam0 = float(np.broadcast_to(starts[key], target.shape)[self.axis])
        target = float(target[self.axis])
        accept = None if self.tolerance is None else self.tolerance * abs(target - lam0)
        probe = {**boundaries, "approach": self.boundary}
        dof0, dof1 = solver.dof0, solver.dof1
        solver.dof0, solver.dof1 = solver.partition(probe)
        entries, carried, cap, t = [], lam0, self.max_travel, 0.0
        try:
            self._apply(solver, step, starts, lam0, 0.0)  # every ramped object at its start value
            for _ in range(self.probes):
                x0 = float(solver.values()[self.dof])
                c, k0 = self._linearized_load(solver, lam0)
                want = self.share * (target - c)
                if not (want * (target - lam0) > 0 and k0 > 0):
                    break  # the state already carries the load: force control
                # a load along -axis (the foot pressed down onto a mat) travels the other way
                travel = float(np.sign(want)) * min(abs(want) / k0, cap)
                t_next = 0.0 if self.follow is None else float(np.clip((c + k0 * travel - lam0) / (target - lam0), t, 1.0))
                info, travel, t_next = self._probe(solver, probe, step, starts, lam0, x0, travel, t, t_next,
                                                   history, accept)
                if info is None:
                    break
                carried = float(solver.r[self.dof]) + lam0  # the load item is at lam0 on the axis
                t = 0.0 if self.follow is None else float(np.clip((carried - lam0) / (target - lam0), 0.0, 1.0))
                if self.follow is not None and abs(t - t_next) > self.follow:
                    # the linearization missed the carried share: bring the other ramps to it
                    # at the same travel (a short increment), so they stay proportional
                    cp = solver.checkpoint()
                    self._apply(solver, step, starts, lam0, t)
                    try:
                        more = solver._increment(probe, None, accept, self.search_first)
                        info = {"iterations": info["iterations"] + more["iterations"],
                                "residuals": info["residuals"] + more["residuals"]}
                    except (Diverged, FloatingPointError, np.linalg.LinAlgError, RuntimeError) as exc:
                        solver.fresh_tangent = False
                        solver.restore(cp)  # keep the probe as it converged, ramps where it had them
                        self._apply(solver, step, starts, lam0, t_next)
                        history.append({"step": step.name, "t": t, "dt": 0.0, "converged": False,
                                        "reason": f"approach: ramps to the carried share: {exc}",
                                        "residuals": list(solver._residuals)})
                        t = t_next
                        solver.assemble_vector()
                    carried = float(solver.r[self.dof]) + lam0
                solver.accept_increment()
                entries.append({"t": 0.0, "iterations": info["iterations"], "residuals": info["residuals"],
                                "approach": True, "travel_mm": travel, "load_N": carried, "ramp_t": t,
                                "share": float((carried - lam0) / (target - lam0))})
                if solver.verbose:
                    print(f"[footfe.solve] {step.name} probe travel {travel:.4g} mm: {info['iterations']} it, "
                          f"carries {carried:.4g} of {target:.4g} N (other ramps at {t:.3f})")
                if (carried - lam0) / (target - lam0) >= self.reach:
                    break
                if info["iterations"] <= solver.grow_iterations:
                    cap *= self.grow  # an easy probe: the next may travel farther
            if entries:
                # no extrapolation of the probe into the force-controlled rest: measured, it
                # costs iterations (docs/solve.md)
                solver._last_dx = solver._last_dt = None
            return entries, carried, t
        finally:
            solver.fresh_tangent = False
            solver.dof0, solver.dof1 = dof0, dof1

    def _apply(self, solver, step, starts: dict, lam0: float, t: float) -> None:
        """The step's ramps at fraction ``t``, except the load on the controlled
        coordinate, held at ``lam0`` (the prescribed travel carries that load)."""
        solver._apply(step, starts, t)
        value = np.array(np.broadcast_to(starts[id(self.load)], np.shape(step.ramp[self.load])), dtype=float)
        value += t * (np.asarray(step.ramp[self.load], dtype=float) - value)
        value.reshape(-1)[self.axis] = lam0
        self.load.update(value)
        solver.item_values[id(self.load)] = value

    def _linearized_load(self, solver, lam0: float) -> tuple[float, float]:
        """Assemble and factorize the probe partition's tangent at the current state (the
        next probe's first Newton iteration reuses it) and return ``(c, k0)``: the load
        the body would carry in equilibrium at an added travel ``d`` is ``c + k0 d``
        (the state need not be an equilibrium: an initial overlap preloads the contact)."""
        self.boundary.update(float(solver.values()[self.dof]))
        r = solver.assemble_vector()
        K = solver.assemble_matrix()
        f = solver.dof1
        solver._factorize(K[f][:, f])
        solver.fresh_tangent = True
        Kpf = K[[self.dof]][:, f].toarray().ravel()
        k0 = float(K[self.dof, self.dof]) - dot(Kpf, solver.linear.solve(K[f][:, [self.dof]].toarray().ravel()))
        c = float(r[self.dof]) - dot(Kpf, solver.linear.solve(r[f])) + lam0
        return c, k0

    def _probe(self, solver, probe: dict, step, starts, lam0: float, x0: float, travel: float, t0: float,
               t1: float, history: list, accept: float | None):
        """The travel-controlled increment to ``x0 + travel`` (mm) with the other ramps
        moved from ``t0`` to ``t1``, cut back on failure; ``(info, travel, t1)``, or
        ``(None, 0, t0)`` if every try failed (the state is then the one before)."""
        for _ in range(solver.max_cutbacks + 1):
            cp = solver.checkpoint()
            self.boundary.update(x0 + travel)
            self._apply(solver, step, starts, lam0, t1)
            try:
                return solver._increment(probe, None, accept, self.search_first), travel, t1
            except (Diverged, FloatingPointError, np.linalg.LinAlgError, RuntimeError) as exc:
                solver.fresh_tangent = False
                solver.restore(cp)
                self._apply(solver, step, starts, lam0, t0)
                solver._last_iterations = None
                history.append({"step": step.name, "t": t0, "dt": 0.0, "converged": False,
                                "reason": f"approach travel {travel:.4g} mm: {exc}",
                                "residuals": list(solver._residuals)})
                if solver.verbose:
                    print(f"[footfe.solve] {step.name} probe travel {travel:.4g} mm: {exc}; cut back")
                travel *= solver.cutback_factor
                t1 = t0 + solver.cutback_factor * (t1 - t0)
        return None, 0.0, t0
