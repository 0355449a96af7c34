"""Identifiability against linear least squares with known covariance and a rank-deficient case."""

import doctest
import json

import numpy as np
import pytest
from scipy import optimize, stats

from footfe.inverse import identifiability
from footfe.inverse.identifiability import analyse, log_scaled, profile, spatial_blocks


def _problem(seed, n=40, sigma=0.3):
    rng = np.random.default_rng(seed)
    x = np.linspace(0, 2, n)
    A = np.column_stack([np.ones(n), x, x**2])
    p_true = np.array([1.0, -2.0, 0.5])
    y = A @ p_true + rng.normal(0, sigma, n)
    return A, y, p_true


def test_covariance_matches_scipy_curve_fit():
    A, y, _ = _problem(0)
    popt, pcov = optimize.curve_fit(lambda x, a, b, c: a + b * x + c * x**2, A[:, 1], y, p0=[0, 0, 0])
    r = y - A @ popt
    ident = analyse(-A, r, p=popt, names=["a", "b", "c"])  # J = dr/dp = -A
    assert np.allclose(ident.covariance, pcov, rtol=1e-6)
    assert ident.dof == 37 and ident.sigma2 == pytest.approx(r @ r / 37)
    d = np.sqrt(np.diag(pcov))
    assert np.allclose(ident.correlation, pcov / np.outer(d, d), atol=1e-9)
    q = stats.t.ppf(0.975, 37)
    assert np.allclose(ident.interval, np.column_stack([popt - q * d, popt + q * d]), rtol=1e-6)
    w = np.linalg.eigvalsh(A.T @ A)
    assert np.allclose(ident.eigenvalues, w)


def test_intervals_cover_the_truth_95_percent_of_the_time():
    hits, trials = np.zeros(3), 400
    for s in range(trials):
        A, y, p_true = _problem(100 + s, n=12)
        p = np.linalg.lstsq(A, y, rcond=None)[0]
        iv = analyse(A, y - A @ p, p=p).interval
        hits += (iv[:, 0] <= p_true) & (p_true <= iv[:, 1])
    lo, hi = stats.binom.interval(0.999, trials, 0.95)
    assert np.all((hits >= lo) & (hits <= hi)), hits / trials


def test_known_noise_intervals_cover_the_truth_95_percent_with_as_many_data_as_parameters():
    """A square system (dof 0) has no residual to estimate the noise from; with the noise
    given the normal-quantile intervals still cover the truth 95 % of the time."""
    hits, trials, sigma = np.zeros(3), 400, 0.3
    for s in range(trials):
        A, y, p_true = _problem(900 + s, n=3, sigma=sigma)
        p = np.linalg.solve(A, y)
        ident = analyse(A, y - A @ p, p=p, noise=sigma)
        hits += (ident.interval[:, 0] <= p_true) & (p_true <= ident.interval[:, 1])
    assert ident.dof == 0 and np.allclose(ident.covariance, sigma**2 * np.linalg.inv(A.T @ A))
    lo, hi = stats.binom.interval(0.999, trials, 0.95)
    assert np.all((hits >= lo) & (hits <= hi)), hits / trials
    with pytest.raises(ValueError, match="need more residuals"):
        analyse(A, y - A @ p, p=p)
    with pytest.raises(ValueError, match="noise"):
        analyse(A, y - A @ p, p=p, noise=0.0)


def test_absolute_tolerance_calls_a_parameter_at_zero_determined():
    """Angles may be 0: a relative tolerance can never call them determined, an absolute one can."""
    J = np.diag([10.0, 0.01])
    ident = analyse(J, np.zeros(2), p=[0.0, 1.0], names=["a", "b"], noise=1.0)
    assert ident.determined().tolist() == [False, False]
    assert ident.determined(abs_tol=0.5).tolist() == [True, False]  # half-widths 0.196 and 196
    text = ident.verdict(abs_tol=0.5, unit="deg")
    assert "The data determine: a (+/- 0.2 deg)" in text and "Poorly determined: b (+/- 196 deg)" in text


def test_rank_deficient_and_trading_parameters():
    rng = np.random.default_rng(1)
    n = 30
    a, c = rng.normal(size=n), rng.normal(size=n)
    # exact duplicate: only skin mu + fat mu is seen; muscle mu is determined
    J = np.column_stack([a, a, c])
    ident = analyse(J, 0.01 * rng.normal(size=n), p=[0.01, 0.01, 0.02], names=["skin mu", "fat mu", "muscle mu"])
    assert ident.undetermined.tolist() == [True, True, False]
    assert np.isinf(ident.std_error[:2]).all() and np.isfinite(ident.std_error[2])
    assert abs(abs(ident.weakest @ [1, -1, 0]) / np.sqrt(2) - 1) < 1e-9
    v = ident.verdict()
    assert "Not determined at all (flat directions of the objective): skin mu, fat mu." in v
    assert "The data determine: muscle mu" in v
    # nearly duplicate: determined separately only poorly, strongly anti-correlated
    J2 = np.column_stack([a, a + 0.05 * rng.normal(size=n), c])
    ident2 = analyse(J2, 0.01 * rng.normal(size=n), p=[0.01, 0.01, 0.02], names=["skin mu", "fat mu", "muscle mu"])
    assert not ident2.undetermined.any()
    assert ident2.correlation[0, 1] < -0.95
    assert f"skin mu and fat mu trade off: correlation {ident2.correlation[0, 1]:.2f}" in ident2.verdict()
    assert "muscle mu" not in ident2.verdict().split("trade off")[0].split("Weakest")[1]


def test_profile_along_the_weakest_direction_is_the_quadratic():
    A, y, _ = _problem(2)
    p = np.linalg.lstsq(A, y, rcond=None)[0]
    E = lambda q: float(np.sum((y - A @ q) ** 2))  # noqa: E731
    ident = analyse(A, y - A @ p, p=p)
    ts = np.linspace(-1, 1, 5)
    prof = profile(E, p, ident.weakest, ts, map_fn=lambda f, ps: [f(q) for q in ps])
    assert np.allclose(prof, E(p) + ident.eigenvalues[0] * ts**2, rtol=1e-9)


def test_log_scaling_gives_relative_errors():
    A, y, _ = _problem(3)
    p = np.linalg.lstsq(A, y, rcond=None)[0] * [1, -1, 1]  # positive, for the log
    J = -A
    lin = analyse(J, y - A @ p, p=p)
    log = analyse(log_scaled(J, p), y - A @ p, p=np.log(p))
    assert np.allclose(log.std_error, lin.std_error / np.abs(p), rtol=1e-9)
    with pytest.raises(ValueError, match="> 0"):
        log_scaled(J, [1.0, -1.0, 1.0])


def test_input_checks():
    with pytest.raises(ValueError, match="more residuals than parameters"):
        analyse(np.ones((2, 2)), np.ones(2))


def test_docstring_examples():
    res = doctest.testmod(identifiability, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert res.attempted > 0 and res.failed == 0


def _foot_grid(h=4.0):
    ax = [np.arange(0, 100, h), np.arange(0, 100, h), np.arange(0, 40, h)]
    return np.array(np.meshgrid(*ax, indexing="ij")).reshape(3, -1).T


def _model_error_problem():
    """A linear twin whose data carry a systematic error near the sole (z < 8 mm, x < 50)
    rather than noise: the least-squares optimum is pulled far off the truth."""
    X = _foot_grid()
    x, y, z = X.T / 100.0
    J = -np.column_stack([1.0 + z, 1.0 + 0.9 * z + 0.1 * x * y])  # r = data - model: dr/dp = -dmodel/dp
    p_true = np.array([1.0, 2.0])
    bias = np.where((X[:, 2] < 8) & (X[:, 0] < 50), 0.5 * np.sin(X[:, 1] / 7.0) + 0.4, 0.0)
    data = -J @ p_true + bias
    p = np.linalg.lstsq(-J, data, rcond=None)[0]
    return X, J, data + J @ p, p, p_true


def test_block_jackknife_sees_a_model_error_that_the_noise_model_calls_determined():
    X, J, r, p, p_true = _model_error_problem()
    err = np.abs(p / p_true - 1)
    assert err[0] > 0.3 and err[1] > 0.15  # the systematic error moved the optimum by 36 % / 20 %
    plain = analyse(J, r, p=p, names=["a", "b"])
    # the noise model reads the residual as noise: b, 20 % off, "determined" within +/- 7 %
    assert plain.determined(0.25).tolist() == [False, True] and not plain.not_noise
    assert np.all((p_true < plain.interval[:, 0]) | (p_true > plain.interval[:, 1]))
    ident = analyse(J, r, p=p, names=["a", "b"], groups=spatial_blocks(X, 20.0))
    assert ident.not_noise and ident.n_groups == 5 * 5 * 2
    assert np.all(ident.std_error_blocks > 2 * ident.std_error_noise)
    # the model-error bound covers the actual shift, and nothing 25 % off is called determined
    assert np.all(np.abs(p - p_true) <= ident.model_error)
    assert np.all((ident.interval[:, 0] <= p_true) & (p_true <= ident.interval[:, 1])), (ident.interval, p_true)
    assert not ident.determined(0.25)[err > 0.25].any()
    assert ident.verdict().startswith("The residual is not noise")
    # the same error elsewhere (the front of the foot, a spot inside): still covered
    for where in ((X[:, 0] > 60), np.linalg.norm(X - [30, 50, 10], axis=1) < 15):
        data = -J @ p_true + np.where(where, 0.5 * np.sin(X[:, 1] / 7.0) + 0.4, 0.0)
        q = np.linalg.lstsq(-J, data, rcond=None)[0]
        iv = analyse(J, data + J @ q, p=q, groups=spatial_blocks(X, 20.0)).interval
        assert np.all((iv[:, 0] <= p_true) & (p_true <= iv[:, 1])), (iv, p_true)


def test_block_jackknife_agrees_with_the_noise_model_on_noise():
    X = _foot_grid()
    x, y, z = X.T / 100.0
    J = -np.column_stack([np.ones(len(X)), x, z])
    rng = np.random.default_rng(3)
    data = -J @ [1.0, 2.0, -1.0] + rng.normal(0, 0.1, len(X))
    p = np.linalg.lstsq(-J, data, rcond=None)[0]
    ident = analyse(J, data + J @ p, p=p, groups=spatial_blocks(X, 20.0))
    ratio = ident.std_error_blocks / ident.std_error_noise
    assert np.all((ratio > 0.6) & (ratio < 1.6)), ratio
    assert not ident.not_noise and "not noise" not in ident.verdict()
    assert np.array_equal(ident.interval, analyse(J, data + J @ p, p=p).interval)  # noise: the t intervals


def test_groups_are_checked():
    J, r = np.ones((6, 1)), np.arange(6.0)
    with pytest.raises(ValueError, match="6 residuals"):
        analyse(J, r, groups=[0, 1])
    with pytest.raises(ValueError, match="at least 3 groups"):
        analyse(J, r, groups=[0, 0, 0, 1, 1, 1])


def test_floor_shift_is_the_gauss_newton_step_and_flags_what_the_data_do_not_bound():
    """r = -Jx d + e with e orthogonal to the columns: the step in ln p is d exactly; a
    column 1e-3 times the others (a weak fat.alpha) or a zero one is "unbounded", not
    exp(huge) (the benchmark printed 4.6e22 %), and the limited step has the limit's length
    and lowers |r|."""
    from footfe.inverse.identifiability import SHIFT_LIMIT_LOG, floor_shift

    rng = np.random.default_rng(3)
    Q, _ = np.linalg.qr(rng.normal(size=(40, 4)))  # orthonormal columns
    p = np.array([0.2, 20.0, 0.001, 5.0])
    d = np.array([0.4, -0.05, 0.3, 0.1])
    e = 0.01 * Q[:, 3]
    scales = np.array([3.0, 2.0, 1.0])
    J = (Q[:, :3] * scales) / p[None, :3]  # dr/dp; in ln p the columns are Q * scales
    r = -(Q[:, :3] * scales) @ d[:3] + e
    fs = floor_shift(J, r, p[:3], names=["a", "b", "c"])
    assert np.allclose(fs.log_step, d[:3], rtol=0, atol=1e-12)
    assert fs.pct == pytest.approx(list(100 * np.expm1(d[:3])), rel=1e-10)
    assert np.allclose(fs.limited_pct, fs.pct)  # |d| = 0.5 < ln 2: nothing to limit

    weak = J.copy()
    weak[:, 2] *= 1e-3
    fs = floor_shift(weak, r, p[:3], names=["a", "b", "c"])
    assert fs.pct[:2] == pytest.approx(list(100 * np.expm1(d[:2])), rel=1e-6) and fs.pct[2] == "unbounded"
    assert fs.log_step[2] == pytest.approx(d[2] / 1e-3, rel=1e-8)  # 300: the old shift printed exp(300) - 1
    lim = np.log1p(fs.limited_pct / 100)
    assert np.linalg.norm(lim) == pytest.approx(SHIFT_LIMIT_LOG, rel=1e-8)
    Jx = weak * p[None, :3]
    assert np.linalg.norm(Jx @ lim + r) < np.linalg.norm(r)
    json.dumps(fs.to_json())

    flat = J.copy()
    flat[:, 1] = 0.0
    fs = floor_shift(flat, r, p[:3])
    assert fs.pct[1] == "unbounded" and np.isnan(fs.log_step[1]) and fs.to_json()["log_step"]["p1"] is None
    assert fs.pct[0] == pytest.approx(100 * np.expm1(d[0]), rel=1e-10)
    assert np.all(np.isfinite(fs.limited_pct))
