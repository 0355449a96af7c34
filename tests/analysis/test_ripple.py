"""footfe's one ripple measure on constructed profiles with a known ripple amplitude, on
uniform and on graded (mesh-like) sampling, and the surface profile sampler."""

import numpy as np
import pytest

from footfe.analysis.ripple import profile_along_line, ripple, smooth_fit


def test_quadratics_are_followed_exactly():
    rng = np.random.default_rng(0)
    x = np.sort(rng.uniform(0.0, 50.0, 300))  # irregular spacing
    p = 0.2 + 0.01 * x - 3e-4 * x**2
    np.testing.assert_allclose(smooth_fit(x, p, 3.0), p, atol=1e-12)
    assert ripple(x, p, 3.0).max < 1e-12


@pytest.mark.parametrize("graded", [False, True])
@pytest.mark.parametrize("wavelength", [0.5, 1.0])
def test_known_sinusoidal_ripple_on_a_smooth_profile(wavelength, graded):
    """A + A sin(2 pi x / L) over a smooth Gaussian bump: RMS A / sqrt(2) within 3 %, max A
    within 5 % (one sample: the uneven grid's leakage shows), the bump alone < 1 % of A."""
    t = np.linspace(0, 1, 600)
    x = 60 * (t + 0.08 * np.sin(2 * np.pi * t)) if graded else 60 * t  # graded: spacing varies 3x, as a mesh
    smooth = 0.25 + 0.15 * np.exp(-(((x - 30) / 20) ** 2))
    A = 0.02
    r = ripple(x, smooth + A * np.sin(2 * np.pi * x / wavelength), scale=3.0)
    assert r.rms == pytest.approx(A / np.sqrt(2), rel=0.03)
    assert r.max == pytest.approx(A, rel=0.05)
    assert ripple(x, smooth, scale=3.0).max < 0.01 * A
    assert r.x.min() >= x.min() + 3.0 and r.x.max() <= x.max() - 3.0
    assert r.relative == pytest.approx(r.rms / smooth[(x >= 3) & (x <= 57)].mean(), rel=0.01)


def test_node_to_node_ripple_on_a_hertz_profile():
    """A +-A alternation from node to node over a half-ellipse: ripple A (RMS and max),
    ``where`` keeps samples out of the statistics, not out of the fit."""
    a, p0, A = 10.0, 0.5, 0.02
    s = np.arange(-9.0, 9.0 + 1e-9, 0.25)
    base = p0 * np.sqrt(1 - (s / a) ** 2)
    alt = A * np.cos(np.pi * np.arange(s.size))
    r = ripple(s, base + alt, scale=1.5)
    assert r.rms == pytest.approx(A, rel=0.03)
    # the ellipse's steep flanks (|s| > 6) are what a quadratic follows least: +10 % there
    core = ripple(s, base + alt, scale=1.5, where=np.abs(s) <= 6)
    assert core.x.min() >= -6 and core.max == pytest.approx(A, rel=0.02) and core.rms == pytest.approx(A, rel=0.02)
    assert ripple(s, base, scale=1.5).rms < 0.05 * A


def test_profile_along_line_is_exact_for_a_linear_field():
    xs = np.linspace(0, 20, 11)
    X, Y = np.meshgrid(xs, xs, indexing="ij")
    pts = np.column_stack([X.ravel(), Y.ravel(), np.zeros(X.size)])
    idx = np.arange(X.size).reshape(X.shape)
    quads = np.column_stack([idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()])
    p = 0.1 + 0.01 * pts[:, 0] - 0.004 * pts[:, 1]
    s, v, ok = profile_along_line(pts, quads, p, (1.0, 3.0), (25.0, 13.0), 0.5)
    q = np.array([1.0, 3.0]) + s[:, None] / 26.0 * np.array([24.0, 10.0])
    inside = q[:, 0] <= 20.0
    np.testing.assert_array_equal(ok, inside)
    np.testing.assert_allclose(v[ok], 0.1 + 0.01 * q[ok, 0] - 0.004 * q[ok, 1], atol=1e-12)
    assert s[-1] == pytest.approx(26.0)


def test_ripple_errors():
    s = np.arange(10.0)
    with pytest.raises(ValueError, match="fewer than 3"):
        ripple(s, np.zeros(10), 5.0)
    with pytest.raises(ValueError, match="finite"):
        ripple(s, np.r_[np.zeros(9), np.nan], 1.0)
    with pytest.raises(ValueError, match="differ in length"):
        ripple(s, np.zeros(9), 1.0)
    with pytest.raises(ValueError, match="'where'"):
        ripple(s, np.zeros(10), 1.0, where=[True])
