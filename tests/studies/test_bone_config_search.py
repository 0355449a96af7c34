"""The bone-configuration search's Jacobians on a smooth model of the mask peaks (no FE
solve): finite differences at every step and Broyden updates reach the same optimum, the
updates with fewer solves; the rank-one update meets the secant condition."""

from types import SimpleNamespace

import numpy as np
import pytest

from footfe.studies.bone_config import MASKS, ProbeOutcome, broyden_update, fit_bone_config


class SmoothPeaks:
    """An executor whose ``map`` ignores the task function and answers with peaks (kPa) of a
    smooth nonlinear map of the angles (deg): ``c + A @ tanh(x / 4) + B @ (x / 4) ** 2``."""

    def __init__(self, n, seed=3):
        rng = np.random.default_rng(seed)
        self.c = rng.uniform(150.0, 400.0, len(MASKS))
        self.A = rng.normal(0.0, 60.0, (len(MASKS), n))
        self.B = rng.normal(0.0, 8.0, (len(MASKS), n))
        self.calls = 0

    def peaks(self, x_deg):
        s = np.asarray(x_deg) / 4.0
        return self.c + self.A @ np.tanh(s) + self.B @ s**2

    def map(self, fn, tasks):
        out = []
        for _setup, angles, _warm, _final in tasks:
            self.calls += 1
            out.append(ProbeOutcome(True, self.peaks(np.degrees(angles)), np.zeros((1, 3)), np.zeros((2, 2)), {}, 1))
        return out


def _setup(n):
    return SimpleNamespace(joints=tuple(f"TMT{i + 1}" if i < 5 else f"MTP{i - 4}" for i in range(n)),
                           layout=SimpleNamespace(origin=(0.0, 0.0), pitch=5.0))


@pytest.mark.parametrize("n", [2, 10])
def test_broyden_and_fd_reach_the_same_optimum(n):
    truth = np.linspace(-3.0, 3.0, n)
    res = {}
    for jac in ("fd", "broyden"):
        ex = SmoothPeaks(n)
        res[jac] = fit_bone_config(_setup(n), ex.peaks(truth), executor=ex, jacobian=jac, max_iterations=40,
                                   xtol=1e-8, final=False)
        assert res[jac].solves == ex.calls
        assert np.abs(res[jac].angles_deg - truth).max() < 1e-3, (jac, res[jac].angles_deg)
        # every probe is counted: bases + one probe per joint and sweep
        assert res[jac].solves >= res[jac].fd_sweeps * n + 1
    fd, br = res["fd"], res["broyden"]
    assert fd.broyden_updates == 0 and br.broyden_updates > 0
    print(n, "solves fd", fd.solves, "broyden", br.solves)
    if n == 10:
        assert br.solves < fd.solves, (br.solves, fd.solves)


def test_broyden_ends_on_a_finite_difference_jacobian():
    """A residual the truth cannot zero (the measured peaks are off the model's range): the
    Broyden search stops where the finite-difference one does."""
    n = 6
    ex = SmoothPeaks(n)
    meas = ex.peaks(np.full(n, 1.0)) + np.random.default_rng(1).normal(0.0, 20.0, len(MASKS))
    a = fit_bone_config(_setup(n), meas, executor=SmoothPeaks(n), jacobian="fd", max_iterations=40, xtol=1e-8,
                        final=False)
    b = fit_bone_config(_setup(n), meas, executor=SmoothPeaks(n), jacobian="broyden", max_iterations=40,
                        xtol=1e-8, final=False)
    assert np.abs(a.angles_deg - b.angles_deg).max() < 1e-3, (a.angles_deg, b.angles_deg)
    # as good an optimum (both stop on ftol = 1e-4 of the cost: a few ppm apart)
    assert b.rms["optimised"] <= a.rms["optimised"] * (1 + 1e-5), (b.rms, a.rms)
    print("solves fd", a.solves, "broyden", b.solves)


def test_broyden_update_secant_and_least_change():
    rng = np.random.default_rng(0)
    J = rng.normal(size=(10, 4))
    dx, df = rng.normal(size=4), rng.normal(size=10)
    Jn = broyden_update(J, dx, df)
    assert np.allclose(Jn @ dx, df)
    v = rng.normal(size=4)
    v -= (v @ dx) / (dx @ dx) * dx  # orthogonal to the step: unchanged
    assert np.allclose(Jn @ v, J @ v)


def test_unknown_jacobian_is_refused():
    with pytest.raises(ValueError, match="jacobian must be one of"):
        fit_bone_config(_setup(2), np.full(len(MASKS), 100.0), executor=SmoothPeaks(2), jacobian="bfgs")


class SwitchingPeak(SmoothPeaks):
    """Two joints: the first seen strongly by MTH1-5, the second weakly by toe2 and by the
    hallux, whose peak is the larger of two sensors (kPa, deg): one rising slowly with the
    angle, one falling steeply, taking over below -7.55 deg. Truth (1, -3): zero residual;
    a second minimum near (1, -8) has toe2 10 kPa off (RMS 3.2 kPa), where the hallux's
    steep sensor matches."""

    def __init__(self):
        super().__init__(2)

    def peaks(self, x_deg):
        x = np.asarray(x_deg, dtype=float)
        p = np.full(len(MASKS), 200.0)
        p[:5] += np.array([50.0, 40.0, 30.0, 20.0, 10.0]) * (x[0] - 1.0)
        p[5] += max(2.0 * (x[1] + 3.0), -20.0 * (x[1] + 8.0))
        p[6] += 2.0 * (x[1] + 3.0)
        return p


def test_a_search_stuck_beside_a_switching_peak_is_restarted():
    """Started in the second minimum's basin the search stops there; restarted from either side
    along the weakly seen direction it reaches the truth (and keeps the lower optimum)."""
    truth, x0 = np.array([1.0, -3.0]), [0.0, -9.0]
    meas = SwitchingPeak().peaks(truth)
    stuck = fit_bone_config(_setup(2), meas, x0, executor=SwitchingPeak(), restarts=0, final=False)
    assert abs(stuck.angles_deg[1] + 8.0) < 0.1 and stuck.rms["optimised"] > 3.0, (stuck.angles_deg, stuck.rms)
    ex = SwitchingPeak()
    res = fit_bone_config(_setup(2), meas, x0, executor=ex, final=False)
    assert np.abs(res.angles_deg - truth).max() < 1e-3, res.angles_deg
    assert res.restarts >= 1 and "restart" in res.message and res.solves == ex.calls > stuck.solves
    assert res.to_dict()["restarts"] == res.restarts
    # a search that reaches the noise floor is not restarted, nor one ended by its trial budget
    assert fit_bone_config(_setup(2), meas, executor=SwitchingPeak(), final=False).restarts == 0
    short = fit_bone_config(_setup(2), meas, x0, executor=SwitchingPeak(), max_iterations=1, final=False)
    assert short.restarts == 0 and short.rms["optimised"] > 3.0
    with pytest.raises(ValueError, match="restarts must be a whole number"):
        fit_bone_config(_setup(2), meas, executor=SwitchingPeak(), restarts=-1)
