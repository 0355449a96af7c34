"""Warm starts (``observer.guess``): the step continues from the guess, its cutbacks stay
on the continuation from the guess, a hopeless continuation falls back to a cold start,
and each reaches the cold solve's state (mm, N)."""

from types import SimpleNamespace

import felupe as fem
import numpy as np

from footfe.solve import PrincipalStretchMaterial, RampStep, Solver


def _cube():
    mesh = fem.Cube(n=3)
    field = fem.FieldContainer([fem.Field(fem.RegionHexahedron(mesh), dim=3)])
    body = fem.SolidBodyNearlyIncompressible(PrincipalStretchMaterial.ogden(1.0, 4.0), field, bulk=50.0)
    bcs = fem.dof.uniaxial(field, clamped=True, return_loadcase=False)
    return field, body, bcs


def _solve(move, guess=None, check=None, increments=4):
    field, body, bcs = _cube()
    solver = Solver(field, [body], bcs, rtol_force=1e-12, check=check, linear_solver="scipy")
    observer = SimpleNamespace(guess=lambda s, i, st: guess) if guess is not None else None
    res = solver.solve([RampStep("compress", {bcs["move"]: move}, increments=increments)], observer=observer)
    return res, solver


def test_a_warm_start_continues_from_the_guess_and_equals_the_cold_solve():
    base, _ = _solve(-0.30)
    cold, _ = _solve(-0.35)
    warm, solver = _solve(-0.35, guess=base.steps[0].u.ravel())
    assert np.abs(warm.steps[0].u - cold.steps[0].u).max() < 1e-10
    # one increment: the change of the move from the guess (-0.30 -> -0.35), not from rest
    assert len(warm.steps[0].increments) == 1 and warm.steps[0].iterations < cold.steps[0].iterations
    assert "warm_start_failed" not in solver.timings


def test_a_cutback_of_a_warm_start_stays_on_the_continuation():
    """The first try of the warm increment is rejected (a ``check`` that refuses the first
    state at the target move): the cutback halves the change of the move from the guess,
    so the first converged increment ends half-way between the guess's move and the target
    (t = 0.5 of -0.30 -> -0.40, i.e. -0.35), where the cold solve at -0.35 ends."""
    refused = []

    def refuse_first(solver):
        if not refused and solver.values().min() < -0.39:
            refused.append(True)
            return "refused"
        return None

    base, _ = _solve(-0.30)
    half, _ = _solve(-0.35)
    cold, _ = _solve(-0.40)
    field, body, bcs = _cube()
    # no line search: a refused first step is then a failed try (with it, the search
    # would shorten the step instead of cutting the increment back)
    solver = Solver(field, [body], bcs, rtol_force=1e-12, check=refuse_first, linear_solver="scipy", line_search=0)
    seen = []
    observer = SimpleNamespace(guess=lambda s, i, st: base.steps[0].u.ravel(),
                               increment=lambda s, i, st, e: seen.append(s.values().copy()))
    res = solver.solve([RampStep("compress", {bcs["move"]: -0.40}, increments=4)], observer=observer)
    failed = [h for h in res.history if not h["converged"]]
    assert failed and failed[0]["t"] == 1.0 and "warm_start_failed" not in solver.timings
    assert res.history[len(failed)]["t"] == 0.5
    assert np.abs(seen[0].reshape(-1, 3) - half.steps[0].u).max() < 1e-10
    assert np.abs(res.steps[0].u - cold.steps[0].u).max() < 1e-10


def test_a_hopeless_warm_start_falls_back_to_a_cold_start():
    """A continuation that fails at every cutback (a ``check`` refusing the first
    seven states beyond the guess's move: the first try and its six cutbacks) ends in a
    cold start from rest:
    the cold solve's state, and the fallback counted."""
    refused = []

    def refuse_two(solver):
        if len(refused) < 7 and solver.values().min() < -0.3001:
            refused.append(True)
            return "refused"
        return None

    base, _ = _solve(-0.30)
    cold, _ = _solve(-0.35)
    field, body, bcs = _cube()
    # no line search: a refused first step is then a failed try (with it, the search
    # would shorten the step instead of cutting the increment back)
    solver = Solver(field, [body], bcs, rtol_force=1e-12, check=refuse_two, linear_solver="scipy", line_search=0)
    observer = SimpleNamespace(guess=lambda s, i, st: base.steps[0].u.ravel())
    warm = solver.solve([RampStep("compress", {bcs["move"]: -0.35}, increments=4)], observer=observer)
    assert solver.timings["warm_start_failed"] == 1
    reasons = [h["reason"] for h in warm.history if not h["converged"]]
    assert reasons[:7] == ["refused"] * 7 and reasons[7].startswith("warm start")
    assert warm.steps[0].increments[0]["t"] <= 0.25  # from rest, in the step's own increments
    assert np.abs(warm.steps[0].u - cold.steps[0].u).max() < 1e-10


def test_an_inadmissible_guess_starts_cold():
    cold, _ = _solve(-0.35)
    bad = np.zeros_like(cold.steps[0].u)
    bad[:, 2] = -2.0 * _cube()[0][0].region.mesh.points[:, 2]  # z -> -z: every cell inverted
    warm, solver = _solve(-0.35, guess=bad.ravel())
    assert solver.timings["warm_start_failed"] == 1
    assert np.abs(warm.steps[0].u - cold.steps[0].u).max() < 1e-10
