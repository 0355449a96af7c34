"""Every method of identify() ends at the best point it evaluated, with that point's E
(issue 10: the study's optimiser reported an end 0.064 % above its start on the noisy
twin), on a cheap analytic forward model: u = p (one node, one level) and a residual
whose E = |u - a|^1.5 has a cusp-like minimum that the golden section's parabola does not
land on, while the study's first forward-difference probe does."""

from types import SimpleNamespace

import numpy as np
import pytest

from footfe.inverse import ParameterSpace
from footfe.inverse.forward import ForwardSolution
from footfe.inverse.fe_objective import FEObjective
from footfe.inverse.identify import identify
from footfe.inverse.study_optimiser import optimise

SPACE = ParameterSpace(("x.mu",), (1e-3,), (1e-3,), (1.0,), (1.0,), (1.0,))
START = [0.2]
TARGET = START[0] + 1e-3  # one finite-difference step from the start: the study's forward probe lands on it


class AnalyticForward:
    """The forward model's interface with ``u = p + d`` at one node: ``d`` mimics a frictional
    contact's memory of where Newton started (``cold`` from rest, half the start state's
    ``d`` when warm), so a point solved again from another start reads another E."""

    def __init__(self, cold: float = 0.0):
        self.parameters = list(SPACE.names)
        self.sensitivities = True
        self.warm_start = True
        self.history: list = []
        self.cold = cold

    def solve(self, values, warm_from="nearest"):
        v = np.asarray(values, float)
        if isinstance(warm_from, str):
            ok = [i for i, e in enumerate(self.history) if e.ok]
            warm = min(ok, key=lambda i: abs(np.log(self.history[i].values[0] / v[0])), default=None)
        else:
            warm = warm_from
        d = self.cold if warm is None else 0.5 * (self.history[warm].u[0][0, 0] - self.history[warm].values[0])
        u = np.array([[v[0] + d, 0.0, 0.0]])
        du = [np.array([[[1.0, 0.0, 0.0]]])] if self.sensitivities else []
        sol = ForwardSolution(v, True, "", [u], du, [1], 0.0, warm)
        self.history.append(sol)
        return sol


class CuspObjective:
    """``r = sign(u - a) |u - a|^0.75`` at the one node (E = |u - a|^1.5), with ``dr/du``."""

    points = np.zeros((1, 3))

    def evaluate(self, us):
        x = float(us[0][0, 0]) - TARGET
        r = np.sign(x) * abs(x) ** 0.75
        drdu = 0.75 * max(abs(x), 1e-30) ** -0.25
        lv = SimpleNamespace(used=np.array([True]), residual=np.array([r]), drdu=np.array([[drdu, 0.0, 0.0]]))
        return SimpleNamespace(levels=[lv], energy=r * r, energies=[r * r], outside=[0])


def cusp(p):
    return abs(p[0] - TARGET) ** 1.5


def test_the_study_optimiser_returns_its_best_evaluation():
    res = optimise(cusp, START, SPACE, max_sweeps=0)
    lowest = min(e.value for e in res.history)
    assert res.value == lowest and cusp(res.p) == lowest
    # the lowest is the forward probe of the first gradient, below every line-search point
    assert res.p[0] == TARGET and res.value == 0.0


@pytest.mark.parametrize("method", ["study", "gauss-newton", "lbfgs"])
def test_every_method_returns_its_best_evaluation_and_its_E(method):
    res = identify(AnalyticForward(), CuspObjective(), SPACE, method=method, start=START, max_evaluations=12,
                   options={"max_sweeps": 0} if method == "study" else None)
    s = res.starts[0]
    energies = [t.energy for t in s.trace if t.energy is not None]
    assert s.energy == min(energies) and s.energy <= s.energy0
    assert s.energy == pytest.approx(cusp(s.p), rel=1e-12)  # E is the returned point's own


def test_the_result_is_solved_again_from_its_own_warm_start():
    """Budget 1: only the start is solved (from rest); the study's method keeps it and the
    Jacobian's re-solve must reproduce it. Re-solving warm from the point itself would read
    d = 0.5 cold instead of d = cold."""
    fe_forward = AnalyticForward(cold=-0.002)
    res = identify(fe_forward, CuspObjective(), SPACE, method="study", start=START, max_evaluations=1)
    s = res.starts[0]
    assert s.p.tolist() == START and s.energy == s.energy0
    assert s.trace[-1].energy == s.trace[0].energy  # the re-solve with sensitivities read the same E
    assert "re-solve" not in s.message


def test_with_jacobian_keeps_a_point_that_has_one():
    fe = FEObjective(AnalyticForward(), CuspObjective())
    pt = fe([0.3])
    again = fe.with_jacobian(pt)
    assert again.cached and fe.solves == 1 and np.array_equal(again.jacobian, pt.jacobian)
