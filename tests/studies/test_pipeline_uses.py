"""Optional stages and stages that use an earlier stage's output when it ran (the Table 4.2
angles of the bone configuration for the gait-instant stages), on toy stages: the cache
key follows the used stage, a failed optional stage leaves its reason and the rest runs;
and the time-left estimator on known timings."""

import json
import math

import pytest

from footfe.studies.pipeline import Registry, planned_solves, run_pipeline
from footfe.studies.progress import TimeLeft


def make_registry(calls, fail_search=False):
    reg = Registry()

    @reg.register("search", "The search", tables=("search",), optional=True, plan=lambda c: 3)
    def search(ctx):
        calls.append("search")
        if fail_search:
            raise ValueError("the model does not solve at the start angles")
        return {"joints": ["TMT2"], "angles_deg": [ctx.config["search"]["angle"]]}

    @reg.register("instant", "The instant", tables=("instant",), uses=("search",), plan=lambda c: 1)
    def instant(ctx):
        calls.append("instant")
        got = ctx.inputs.get("search")
        return {"angle": None if got is None else got["angles_deg"][0] + ctx.config["instant"]["grf"]}

    @reg.register("needs_search", "Needs the search", tables=("instant",), needs=("search",), optional=True,
                  enabled=lambda c: c["search"]["enabled"])
    def needs_search(ctx):
        calls.append("needs_search")
        return {}

    return reg


def config(angle=3.0, on=True):
    return {"search": {"enabled": on, "angle": angle}, "instant": {"grf": 100.0}}


def test_a_stage_that_uses_the_search_is_recomputed_when_the_search_changes(tmp_path):
    calls = []
    r = run_pipeline(config(), tmp_path, registry=make_registry(calls))
    assert r.outputs["instant"] == {"angle": 103.0} and calls == ["search", "instant", "needs_search"]
    calls.clear()
    r = run_pipeline(config(), tmp_path, registry=make_registry(calls))
    assert calls == [] and r.records["instant"]["cached"]
    calls.clear()
    r = run_pipeline(config(angle=5.0), tmp_path, registry=make_registry(calls))  # edit the search's table
    assert calls == ["search", "instant", "needs_search"] and r.outputs["instant"] == {"angle": 105.0}
    calls.clear()
    r = run_pipeline(config(angle=5.0, on=False), tmp_path, registry=make_registry(calls))  # search off
    assert "instant" in calls and r.outputs["instant"] == {"angle": None}
    calls.clear()
    r = run_pipeline(config(angle=5.0), tmp_path, registry=make_registry(calls))  # back on: its cache, not ours
    assert calls == ["instant"] and r.outputs["instant"] == {"angle": 105.0}
    assert r.records["search"]["cached"]


def test_a_failed_optional_stage_says_why_and_the_rest_runs(tmp_path):
    calls = []
    r = run_pipeline(config(), tmp_path, registry=make_registry(calls, fail_search=True))
    assert r.failed == {"search": "the model does not solve at the start angles",
                        "needs_search": "it needs the search stage, which failed"}
    assert r.outputs["instant"] == {"angle": None}  # ran without the search's angles
    sec = json.loads((tmp_path / "stages" / "search" / "section.json").read_text())
    assert sec["status"] == "failed" and "does not solve at the start angles" in sec["blocks"][-1]["text"]
    assert not (tmp_path / "stages" / "search" / "done.json").exists()
    calls.clear()
    r = run_pipeline(config(), tmp_path, registry=make_registry(calls))  # fixed: the search and its users rerun
    assert r.failed == {} and calls == ["search", "instant", "needs_search"]
    assert r.outputs["instant"] == {"angle": 103.0}


def test_planned_solves_leave_out_cached_and_switched_off_stages(tmp_path):
    reg = make_registry([])
    assert planned_solves(list(reg), config(), tmp_path) == {"search": 3, "instant": 1, "needs_search": None}
    run_pipeline(config(), tmp_path, registry=reg)
    assert planned_solves(list(reg), config(), tmp_path) == {"search": 0, "instant": 0, "needs_search": 0}
    assert planned_solves(list(reg), config(angle=4.0), tmp_path) == {"search": 3, "instant": 1, "needs_search": None}
    assert planned_solves(list(reg), config(on=False), tmp_path) == {"search": 0, "instant": 1, "needs_search": 0}


def test_time_left_from_planned_solves_and_measured_time_per_solve():
    est = TimeLeft({"subject": 0, "mri": 4, "search": 6, "mesh": 2})
    est.start("subject", 0.0)
    assert est.estimate(20.0) is None  # nothing timed: unknown, not a guess
    est.finish("subject")
    est.start("mri", 25.0)
    assert est.estimate(30.0) is None
    est.solved(35.0)  # 10 s for the first solve
    # mri: 3 left at 10 s; search and mesh: 8 solves at the run's 10 s per solve
    assert est.estimate(35.0) == pytest.approx(30.0 + 80.0)
    assert est.estimate(41.0) == pytest.approx(24.0 + 80.0)  # the clock runs down between solves
    est.solved(41.0)
    est.solved(49.0)
    est.solved(55.0)  # 4 solves in 30 s: 7.5 s per solve
    assert est.estimate(55.0) == pytest.approx(8 * 7.5)
    est.finish("mri")
    est.start("search", 60.0)
    # no solve of this stage yet: its plan at the run's rate, less the time spent in it
    assert est.estimate(60.0) == pytest.approx(8 * 7.5)
    assert est.estimate(70.0) == pytest.approx(8 * 7.5 - 10.0)
    assert est.estimate(100.0) == pytest.approx(8 * 7.5 - 40.0) and not est.overrun
    # past its estimate with solves to go: the solves after the running one, a lower bound
    assert est.estimate(110.0) == pytest.approx(5 * 7.5 + 2 * 7.5) and est.overrun
    assert est.describe(110.0).startswith("more than ~52 s")
    est.solved(110.0, 2)  # 2 solves in 50 s: 25 s each here
    assert est.estimate(110.0) == pytest.approx(4 * 25.0 + 2 * (80.0 / 6))
    assert "s per solve so far" in est.describe(110.0) and "2 of <= 6" in est.describe(110.0)
    est.set_planned("mesh", None)
    assert est.estimate(110.0) is None and est.describe(110.0).startswith("unknown")
    est.solved_total(115.0, 6)  # the search ends early (a cap is an upper bound)
    assert est.estimate(115.0) is None  # mesh still unknown
    est.set_planned("mesh", 2)
    assert est.estimate(115.0) == pytest.approx(2 * (85.0 / 10))
    assert math.isclose(est.rate(), (30.0 + 55.0) / 10)
