"""growth_exponent (benchmarks/scaling.py's fit) against exact power laws."""

import numpy as np
import pytest

from footfe.studies.benchmark import growth_exponent


@pytest.mark.parametrize("p", [0.7, 1.0, 1.3, 2.0])
def test_power_law_exponent_recovered(p):
    n = np.array([4e3, 2.6e4, 4e4, 1e5])
    assert growth_exponent(n, 3.7 * n**p) == pytest.approx(p, abs=1e-12)


def test_least_squares_between_two_laws():
    # log-log points (0, 0), (1, 1), (2, 4) decades: slope = sum dx dy / sum dx^2 = 4 / 2
    n = np.array([1.0, 10.0, 100.0])
    t = np.array([1.0, 10.0, 1e4])
    x, y = np.log(n), np.log(t)
    slope = np.sum((x - x.mean()) * (y - y.mean())) / np.sum((x - x.mean()) ** 2)
    assert growth_exponent(n, t) == pytest.approx(slope, rel=1e-12)
    assert slope == pytest.approx(2.0)


@pytest.mark.parametrize("n,t", [([1e3], [1.0]), ([1e3, 1e3], [1.0, 2.0]), ([1e3, 1e4], [0.0, 1.0]),
                                 ([1e3, 1e4], [1.0])])
def test_bad_input(n, t):
    with pytest.raises(ValueError):
        growth_exponent(n, t)
