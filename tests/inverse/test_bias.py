"""The method-bias estimate (footfe.inverse.bias): a constructed floor r = -J d + e, a
render with a known error on a ramp image, the verdict that needs interval and bias, and
on the small twin the estimate against the identification's actual error."""

import doctest
import sys
from pathlib import Path

import numpy as np
import pytest

from footfe.imaging import Image
from footfe.inverse import IntensityObjective, MethodBias, SplineRender, analyse, bias, method_bias, simulated_residuals

sys.path.insert(0, str(Path(__file__).resolve().parent))


def test_docstring_examples():
    res = doctest.testmod(bias, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert res.attempted > 0 and res.failed == 0


def test_a_constructed_floor_gives_its_step_and_unused_rows_are_left_out():
    """r = -Jx d + e, e orthogonal to the log-scaled columns: the bias is d in ln p
    exactly, whatever p is; NaN rows (nodes not read) change nothing."""
    rng = np.random.default_rng(7)
    Q, _ = np.linalg.qr(rng.normal(size=(50, 4)))
    p = np.array([0.23, 21.6, 0.17])
    d = np.array([0.05, -0.007, -0.05])
    Jx = Q[:, :3] * [4.0, 2.0, 1.0]
    r = -Jx @ d + 0.3 * Q[:, 3]
    J = Jx / p[None, :]  # dr/dp
    r_nan, J_nan = np.concatenate([r, [np.nan, np.nan]]), np.vstack([J, np.zeros((2, 3))])
    b = method_bias(J_nan, r_nan, p, names=["skin.mu", "skin.alpha", "muscle.mu"])
    assert np.allclose(b.log_step, d, rtol=0, atol=1e-12)
    assert b.pct == pytest.approx(list(100 * np.expm1(d)), rel=1e-10)
    with pytest.raises(ValueError, match="J must be"):
        method_bias(J[:10], r, p)


def _ramp():
    """I = x (mm) on 0.5 mm voxels: trilinear interpolation and warping are exact on it."""
    ax = np.arange(0.0, 20.0, 0.5)
    img = Image(np.broadcast_to(ax[:, None, None], (40, 24, 24)).copy(), spacing=(0.5, 0.5, 0.5))
    X = np.random.default_rng(2).uniform([5, 3, 3], [15, 9, 9], (40, 3))
    return img, X


def test_a_render_with_a_known_error_is_measured():
    """The experiment rendered with displacements (1 + s) u instead of u: on the ramp its
    residual is s u_x, and for the one-parameter model u = p g the bias in ln p is s."""
    img, X = _ramp()
    g = np.column_stack([0.2 + 0.02 * X[:, 1], np.zeros(len(X)), np.zeros(len(X))])  # mm per unit p
    p, s = 1.5, 0.03
    us = [p * g]
    obj = IntensityObjective(img, X, [img])  # its loaded image is irrelevant to the simulation
    exact = simulated_residuals(obj, img, us, SplineRender(order=1))
    assert np.nanmax(np.abs(exact)) < 1e-5  # the spline through an affine field is that field

    def scaled(reference, displacements, points):
        return SplineRender(order=1)(reference, [(1 + s) * u for u in displacements], points)

    r = simulated_residuals(obj, img, us, scaled)
    assert np.allclose(r, s * p * g[:, 0], rtol=0, atol=1e-5)
    J = -g[:, :1]  # dr/dp = -grad I . du/dp, grad I = (1, 0, 0)
    b = method_bias(J, r, [p])
    assert b.log_step[0] == pytest.approx(s, abs=1e-5)
    with pytest.raises(ValueError, match="one per level"):
        simulated_residuals(obj, img, [], scaled)


def test_the_verdict_needs_interval_and_bias():
    rng = np.random.default_rng(1)
    J = rng.normal(size=(200, 2))
    r = 1e-3 * rng.normal(size=200)
    ident = analyse(J, r, p=[1.0, 2.0], names=["skin.mu", "muscle.mu"])
    assert ident.determined(0.02).all() and ident.bias is None
    biased = ident.with_bias([0.051, -0.004])
    assert biased.determined(0.02).tolist() == [False, True]
    assert biased.determined(0.10).tolist() == [True, True]
    words = biased.verdict(0.02)
    assert "Biased by the method itself beyond 2 %" in words and "skin.mu (bias +5.1 %" in words
    assert "The data determine: muscle.mu (+/- " in words and "bias -0.4 %" in words
    assert not ident.with_bias([np.nan, 0.0]).determined(0.5)[0]  # unbounded bias: not determined
    assert biased.without_bias().determined(0.02).all()


@pytest.fixture(scope="module")
def small_twin():
    from twin_small import twin

    return twin()


def test_on_the_small_twin_the_bias_predicts_the_error(small_twin):
    """The small twin ends +0.40 / +0.28 % off the truth noise-free (docs/inverse.md): the
    images' reading floor. Its experiment simulated at the end point, with the twin's own
    render, predicts that error (measured: bias +0.396 / +0.277 %, end point less its bias
    0.002 / 0.003 % off); the verdict at 2 % keeps both determined."""
    from twin_small import START, TRUTH, reference, render

    from footfe.inverse.identify import identify

    fm, obj, space = small_twin
    res = identify(fm, obj, space, start=START, bias=MethodBias(reference(), render), rel_tol=0.02)
    s = res.starts[0]
    err = s.p / TRUTH - 1.0
    assert s.bias is not None and np.all(np.isfinite(s.bias))
    assert np.all(np.abs(err) > 2e-3)  # a floor to predict
    assert np.all(np.abs(s.bias - err) < 0.05 * np.abs(err)), (s.bias, err)
    assert s.determined.all(), s.verdict
    assert set(res.to_json()["starts"][0]["bias_pct"]) == set(space.names)

