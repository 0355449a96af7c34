"""The executor: the three kinds give the same ordered results and name a failed task."""

import operator
from functools import partial

import numpy as np
import pytest

from footfe.analysis.executor import TaskFailed, check_executor, make_executor


def _solve(seed):
    """A small deterministic linear solve (a stand-in for an FE task; picklable)."""
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(30, 30)) + 30 * np.eye(30)
    return np.linalg.solve(a, rng.normal(size=30))


def _boom(x):
    if x == 2:
        raise ValueError("no convergence")
    return x


@pytest.mark.parametrize("kind", ["serial", "processes", "dask"])
def test_kinds_give_identical_ordered_results(kind):
    with make_executor("serial") as ex:
        ref = ex.map(_solve, range(5))
    with make_executor(kind, workers=2) as ex:
        got = ex.map(_solve, range(5))
    assert len(got) == 5
    for a, b in zip(ref, got):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("kind", ["serial", "processes"])
def test_failed_task_is_named(kind):
    with make_executor(kind, workers=2) as ex:
        with pytest.raises(TaskFailed, match="task 3 failed: ValueError: no convergence") as info:
            ex.map(_boom, [0, 1, 2, 3])
    assert info.value.index == 2


def test_partial_tasks():
    with make_executor("processes", workers=2) as ex:
        assert ex.map(partial(operator.mul, 3), [1, 2]) == [3, 6]


@pytest.mark.parametrize("kw, msg", [
    (dict(kind="threads"), "executor must be one of"),
    (dict(kind="processes", workers=0), "workers must be a positive"),
    (dict(kind="serial", scheduler="tcp://x:1"), "needs the dask executor"),
])
def test_bad_executor(kw, msg):
    with pytest.raises(ValueError, match=msg):
        check_executor(**kw)
