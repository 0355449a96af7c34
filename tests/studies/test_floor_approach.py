"""The travel start of the barefoot gait instant (Floor.approach = "travel", the default)
against the force ramp from zero ("force") on the small foot: probes, then one force
increment, no cutback; without friction the same converged state to the Newton
tolerance, with the floor's friction within the spread of the force path between two
increment sizes (docs/solve.md "The first load level on the floor")."""

import numpy as np
import pytest
from small_foot import MATERIALS

from footfe.analysis import Job, compile
from footfe.model import Floor
from footfe.studies import gait_instant_model


class _Increments:
    """Job plugin: the force-controlled increments' entries (``dt`` < 1 after the
    probes, or more than one of them, means the rest was cut back)."""

    def __init__(self):
        self.entries = []

    def increment(self, job, index, entry):
        if not entry.get("approach"):  # the probes are reported too, at the share they carry
            self.entries.append(dict(entry))


def _solve(foot, approach, friction, grf, increments=5):
    model = gait_instant_model(foot, grf_N=grf, materials=MATERIALS, increments=increments,
                               floor=Floor(friction=friction, approach=approach))
    problem = compile(model)
    seen = _Increments()
    res = Job(problem, [seen], options={"rtol_force": 1e-10}).run()
    return res.steps[0], problem, seen.entries


def test_the_floor_start_probes_and_reaches_the_force_path_state_frictionless(foot):
    grf = (0.0, 0.0, 30.0)  # no horizontal GRF: nothing resists sliding on a frictionless floor
    old, old_problem, _ = _solve(foot, "force", 0.0, grf)
    new, problem, rest = _solve(foot, "travel", 0.0, grf)
    assert problem.steps[0].approach is not None and old_problem.steps[0].approach is None
    assert [e["dt"] for e in rest] == [1.0]  # the rest as one increment, not cut back
    assert new.summary["increments"] >= 2  # the probes and the rest
    assert new.summary["grf_balance_rel"] <= 1e-9 and old.summary["grf_balance_rel"] <= 1e-9
    assert np.abs(new.u - old.u).max() == pytest.approx(0.0, abs=1e-7)  # mm
    assert np.abs(old.u).max() > 0.1
    assert new.summary["newton_iterations"] < old.summary["newton_iterations"]


def test_with_friction_the_floor_start_stays_within_the_force_paths_own_spread(foot):
    grf = (0.7, 0.8, 30.0)
    five, _, _ = _solve(foot, "force", 0.5, grf, increments=5)
    ten, _, _ = _solve(foot, "force", 0.5, grf, increments=10)
    new, _, rest = _solve(foot, "travel", 0.5, grf)
    assert [e["dt"] for e in rest] == [1.0]
    spread = np.abs(five.u - ten.u).max()
    assert np.abs(new.u - five.u).max() <= max(2.0 * spread, 1e-6)
    assert new.summary["grf_balance_rel"] <= 1e-9


def test_floor_approach_is_checked():
    with pytest.raises(ValueError, match="approach"):
        Floor(approach="drop")


def test_a_rest_that_fails_after_the_probes_falls_back_to_the_force_ramp(capsys):
    """The small foot under the study's 485 N with the default (soft) tissues: every sole
    node touches from the start, the probes' linearization misses the load and they stop
    at 1.5 % of it, and the rest from their state inverts elements down to the last
    cutback. The step then runs the force ramp from its start, as without an approach,
    and converges to that path's state."""
    from small_foot import small_foot

    foot = small_foot()
    runs = {}
    for approach in ("travel", "force"):
        model = gait_instant_model(foot, floor=Floor(approach=approach))
        runs[approach] = Job(compile(model), verbose=approach == "travel").run().steps[0]
    assert "force ramp from the start" in capsys.readouterr().out
    travel, force = runs["travel"], runs["force"]
    assert travel.summary["grf_balance_rel"] <= 1e-6
    assert np.abs(travel.u - force.u).max() <= 1e-9 * np.abs(force.u).max()
    assert travel.summary["newton_iterations"] == force.summary["newton_iterations"]
