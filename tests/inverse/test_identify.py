"""identify(): the twin experiment on the small foot block (noise-free synthetic images
made with the true parameters), the study's optimiser as the baseline, the store reused
after a SIGKILL, and bad input refused in one line."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from twin_small import NAMES, SPACE, START, TRUTH, twin  # noqa: E402

from footfe.inverse import EvaluationStore, ParameterSpace  # noqa: E402
from footfe.inverse.identify import IdentificationError, identify, identify_starts, resolve_starts  # noqa: E402


@pytest.fixture(scope="module")
def setup():
    return twin()


@pytest.fixture(scope="module")
def gn(setup):
    fm, obj, space = setup
    return identify(fm, obj, space, start=START)


def test_gauss_newton_recovers_the_truth(gn):
    s = gn.starts[0]
    assert s.determined is not None and s.determined.all()
    err = np.abs(s.p / TRUTH - 1.0)
    assert np.all(err[s.determined] < 0.02), err
    assert s.improvement_pct >= 99.0
    assert s.verdict.startswith("The data determine")
    # the 95 % intervals hold the truth (noise-free: the bias is the images' discretisation)
    assert s.solves < 15 and s.failed == 0
    row = gn.to_json()["starts"][0]
    assert row["solves"] == s.solves and set(row["final_params"]) == set(NAMES)
    assert len(gn.table().splitlines()) == 2


def test_study_method_needs_many_more_solves(setup, gn):
    fm, obj, space = setup
    st = identify(fm, obj, space, method="study", start=START, options={"max_sweeps": 0})
    s, g = st.starts[0], gn.starts[0]
    assert s.improvement_pct > 90.0  # it descends, but stalls along the skin/fat valley
    assert s.energy >= g.energy * 0.999  # never better than Gauss-Newton's optimum
    assert g.solves < s.solves


@pytest.mark.slow
def test_lbfgs_reaches_the_same_optimum(setup, gn):
    fm, obj, space = setup
    lb = identify(fm, obj, space, method="lbfgs", start=START, max_evaluations=60)
    assert lb.starts[0].p == pytest.approx(gn.starts[0].p, rel=0.01)


def test_plot_and_json(gn, tmp_path):
    path = gn.plot(tmp_path / "conv.png")
    assert path.stat().st_size > 1000
    json.dumps(gn.to_json())


def test_store_reuses_evaluations_and_executor_matches_serial(setup, gn, tmp_path):
    fm, obj, space = setup
    with EvaluationStore(tmp_path / "a.sqlite", "k", list(NAMES)) as st:
        first = identify(fm, obj, space, start=START, store=st)
        again = identify(fm, obj, space, start=START, store=st)
        assert len(st) == first.starts[0].solves
    assert again.starts[0].solves == 0 and np.array_equal(again.starts[0].p, first.starts[0].p)
    assert np.array_equal(first.starts[0].p, gn.starts[0].p)  # each start has its own warm-start history


@pytest.mark.slow
def test_starts_on_local_processes_and_dask_match_serial(setup):
    from functools import partial

    from footfe.analysis.executor import make_executor

    starts = {"a": START, "b": [0.3, 0.08]}
    with make_executor("processes", 2) as ex:
        par = identify_starts(partial(twin), setup[2], starts, executor=ex)
    ser = identify_starts(partial(twin), setup[2], starts)
    for a, b in zip(par.starts, ser.starts):
        assert a.start == b.start and np.array_equal(a.p, b.p) and a.solves == b.solves
    with make_executor("dask", 2) as ex:
        dsk = identify_starts(partial(twin), setup[2], starts, executor=ex)
    for a, b in zip(dsk.starts, ser.starts):
        # dask's workers run BLAS / OpenMP single-threaded: the same path, the last bits differ
        assert a.start == b.start and a.solves == b.solves
        assert a.p == pytest.approx(b.p, rel=1e-9) and a.energy == pytest.approx(b.energy, rel=1e-9)


def test_resume_after_sigkill(setup, tmp_path):
    path = tmp_path / "run.sqlite"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    proc = subprocess.Popen([sys.executable, str(Path(__file__).with_name("twin_small.py")), str(path)], env=env)
    try:
        n = 0
        while proc.poll() is None and n < 3:
            time.sleep(0.2)
            if path.exists():
                try:
                    with EvaluationStore(path, "twin-small") as st:
                        n = len(st)
                except Exception:  # noqa: BLE001 - the writer may be creating it
                    n = 0
        assert proc.poll() is None, "the writer finished before it could be killed"
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    finally:
        if proc.poll() is None:
            proc.kill()
    fm, obj, space = setup
    with EvaluationStore(path, "twin-small", list(NAMES)) as st:
        done = len(st)
        assert st.integrity() == "ok" and done >= 3
        res = identify(fm, obj, space, start=START, store=st)
        s = res.starts[0]
        assert s.solves == len(st) - done  # the stored evaluations were not solved again
        assert sum(t.cached for t in s.trace) >= done
    assert np.abs(s.p / TRUTH - 1).max() < 0.02


def test_bad_input_is_refused(setup, tmp_path):
    fm, obj, space = setup
    with pytest.raises(IdentificationError, match="outside the bounds"):
        identify(fm, obj, space, start=[5.0, 0.05])
    with pytest.raises(IdentificationError, match="unknown method"):
        identify(fm, obj, space, method="newton")
    with pytest.raises(IdentificationError, match="differ from the parameter space"):
        identify(fm, obj, ParameterSpace(("fat.mu", "skin.mu"), (1e-3, 1e-3)), start=[0.05, 0.2])
    with pytest.raises(ValueError, match="unknown start"):
        resolve_starts("firm", ParameterSpace.ogden())
    EvaluationStore(tmp_path / "s.sqlite", "other", list(NAMES)).close()
    with pytest.raises(ValueError, match="other model"):
        EvaluationStore(tmp_path / "s.sqlite", "twin-small", list(NAMES))


class FlakyForward:
    """u = X * (0.02 / mu, 0, -0.03 / mu) (mm, mu in MPa), failing its second solve: a
    stand-in with the ForwardModel interface, to see the optimiser step back."""

    parameters = ["fat.mu"]

    def __init__(self, X, fail_at=2):
        self.X, self.history, self.sensitivities, self.calls, self.fail_at = X, [], True, 0, fail_at

    def solve(self, values, warm_from="nearest"):
        from footfe.inverse import ForwardSolution

        self.calls += 1
        mu = float(values[0])
        if self.calls == self.fail_at:
            return ForwardSolution(np.asarray(values), False, "SolveFailed: test")
        s = np.array([0.02, 0.0, -0.03])
        du = (self.X * (-s / mu**2))[None]
        return ForwardSolution(np.asarray(values), True, u=[self.X * s / mu], du=[du] if self.sensitivities else [],
                               iterations=[1])


def test_failed_trial_point_makes_least_squares_step_back():
    from footfe.imaging import Image

    h = 0.25
    ax = [np.arange(-1, 12 + h, h)] * 3
    P = np.stack(np.meshgrid(*ax, indexing="ij"), axis=-1)

    def F(Q):
        return np.sin(Q[..., 0] / 2.0) + np.cos(Q[..., 2] / 3.0)

    mu_true = 0.3
    s = np.array([0.02, 0.0, -0.03]) / mu_true
    ref = Image(F(P), (h,) * 3, tuple(P[0, 0, 0]))
    loaded = Image(F(P / (1 + s)), (h,) * 3, tuple(P[0, 0, 0]))  # X + u(X) = x  <=>  X = x / (1 + s)
    g = np.arange(1.0, 10.0, 1.0)
    X = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    from footfe.inverse import IntensityObjective

    obj = IntensityObjective(ref, X, [loaded])
    space = ParameterSpace(("fat.mu",), (1e-3,), (0.01,), (2.0,))
    fm = FlakyForward(X)
    res = identify(fm, obj, space, start=[0.12])
    st = res.starts[0]
    assert st.failed == 1 and sum(t.energy is None for t in st.trace) == 1  # the failed trial is traced
    assert st.p[0] == pytest.approx(mu_true, rel=0.01)
    assert st.at_bound == {}
    capped = identify(FlakyForward(X), obj, ParameterSpace(("fat.mu",), (1e-3,), (0.01,), (0.2,)), start=[0.12])
    c = capped.starts[0]  # the truth (0.3) lies beyond the upper bound: the fit ends on it, flagged
    assert c.p[0] == pytest.approx(0.2, rel=1e-6) and c.at_bound == {"fat.mu": "upper"}
    assert "fat.mu on its upper bound" in c.verdict and capped.to_json()["starts"][0]["at_bound"] == {"fat.mu": "upper"}
    assert c.determined is None or not c.determined[0]
    for method in ("gauss-newton", "lbfgs"):  # max_evaluations is a hard cap on distinct parameter sets
        fm = FlakyForward(X, fail_at=None)
        short = identify(fm, obj, space, method=method, start=[0.12], max_evaluations=3).starts[0]
        assert len({t.p.tobytes() for t in short.trace}) <= 3 and fm.calls <= 3, method
        assert short.energy < short.energy0  # it ends at its best point so far
    study = identify(FlakyForward(X), obj, space, method="study", start=[0.12], options={"max_sweeps": 0})
    # the study's method: the failed solve is its first forward difference, scored 1e10, so
    # the gradient points away from the optimum and the line search finds no descent
    assert study.starts[0].failed == 1 and study.starts[0].p[0] == 0.12
    assert "no descent" in study.starts[0].message


def failing_twin(bad_start: float):
    """The small twin whose FE model fails to solve for any start with skin.mu == ``bad_start``
    (a picklable executor setup)."""
    fm, obj, space = twin()
    solve = fm.solve

    def fails_there(values, **kw):
        if np.isclose(np.asarray(values, float)[0], bad_start):
            raise IdentificationError("the FE model does not solve at this start (test)")
        return solve(values, **kw)

    fm.solve = fails_there
    return fm, obj, space


def test_a_failed_start_is_recorded_and_the_others_finish():
    from functools import partial

    from footfe.analysis.executor import make_executor
    from footfe.inverse.identify_result import FailedStart

    starts = {"good": START, "bad": [0.3, 0.08]}
    with make_executor("serial") as ex:
        res = identify_starts(partial(failing_twin, 0.3), SPACE, starts, executor=ex,
                              max_evaluations=3)
    assert [s.start for s in res.starts] == ["good"] and res.starts[0].energy < res.starts[0].energy0
    assert len(res.failed) == 1 and isinstance(res.failed[0], FailedStart) and res.failed[0].start == "bad"
    assert "does not solve at this start (test)" in res.failed[0].error
    assert res.to_json()["failed_starts"] == [{"start": "bad", "error": res.failed[0].error}]
    assert "bad | failed:" in res.table()
    with pytest.raises(IdentificationError, match="every start failed: good: .*; bad: "):
        identify_starts(partial(failing_twin, 0.3), SPACE,
                        {"good": [0.3, 0.1], "bad": [0.3, 0.08]})
