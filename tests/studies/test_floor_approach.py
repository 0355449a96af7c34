"""The travel start of the barefoot gait instant (Floor.approach = "travel", the default)
against the force ramp from zero ("force") on the small foot: probes, then one force
increment, no cutback; without friction the same converged state to the Newton
tolerance, with the floor's friction (on the curved small foot, where the path matters)
within twice the spread of the force path between two increment sizes (docs/solve.md "The first load level on the floor")."""

import importlib

import numpy as np
import pytest
from small_foot import MATERIALS, curved_small_foot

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


#: Bound on the travel start's distance from the force paths, in units of their own spread
#: (5 against 10 increments). Measured (max |du|, mm): 4 mm phantom 0.048 / 0.055 = 0.87;
#: the curved small foot below 0.060 / 0.038 = 1.56, and 2.36 with the other ramps held at
#: their start during the probes (follow=None), the path the floor's follow corrects.
PATH_SPREAD_FACTOR = 2.0


def test_with_friction_the_floor_start_stays_within_the_force_paths_own_spread(monkeypatch):
    """On the curved small foot the sole touches progressively, so under friction where a
    node sticks depends on the load path: the force paths of 5 and 10 increments differ by
    ~0.04 mm (of ~1.8 mm). The travel start's state lies within PATH_SPREAD_FACTOR of that
    spread from both; holding the horizontal GRF at its start during the probes does not."""
    compile_module = importlib.import_module("footfe.analysis.compile")
    foot = curved_small_foot()
    grf = (0.7, 0.8, 30.0)  # the study's horizontal share (11, 13 of 485 N)
    five, _, _ = _solve(foot, "force", 0.5, grf, increments=5)
    ten, _, _ = _solve(foot, "force", 0.5, grf, increments=10)
    new, _, rest = _solve(foot, "travel", 0.5, grf)
    assert [e["dt"] for e in rest] == [1.0]
    assert new.summary["grf_balance_rel"] <= 1e-9
    spread = np.abs(five.u - ten.u).max()
    assert spread > 1e-2 * np.abs(five.u).max()  # the path matters here, unlike on the flat foot

    def distance(state):
        return max(np.abs(state.u - five.u).max(), np.abs(state.u - ten.u).max())

    assert distance(new) <= PATH_SPREAD_FACTOR * spread
    monkeypatch.setitem(compile_module.FLOOR_APPROACH, "follow", None)
    held, _, _ = _solve(foot, "travel", 0.5, grf)
    assert distance(held) > PATH_SPREAD_FACTOR * spread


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
