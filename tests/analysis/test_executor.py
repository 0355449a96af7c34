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


def _fails_to_converge(x):
    from footfe.solve.steps import SolveFailed

    if x == 1:
        raise SolveFailed("step 'load' failed at fraction 0.5 after 6 cutbacks", "load", 3, 0.5, [{"t": 0.5}])
    return x


@pytest.mark.parametrize("kind", ["serial", "processes"])
def test_a_solve_that_fails_in_a_worker_fails_its_task_not_the_pool(kind):
    """A SolveFailed (custom ``__init__``) crosses the process boundary whole: before it
    pickled only its message, the parent could not rebuild it and the pool broke
    (BrokenProcessPool, the solve's reason lost)."""
    with make_executor(kind, workers=2) as ex:
        with pytest.raises(TaskFailed, match="task 2 failed: SolveFailed: step 'load' failed at fraction 0.5") as info:
            ex.map(_fails_to_converge, [0, 1, 2])
    err = info.value.error
    assert (err.step, err.increment, err.fraction, err.history) == ("load", 3, 0.5, [{"t": 0.5}])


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


def _threads_seen(load_pardiso):
    """What a worker runs on: the assembly's threads, and every BLAS / MKL pool's (after
    loading PARDISO's MKL inside the task, as a first solve does)."""
    from threadpoolctl import threadpool_info

    from footfe.solve.cell_assembly import assembly_threads
    from footfe.solve.linear import pardiso_available

    if load_pardiso:
        pardiso_available()
    return assembly_threads(), sorted({(p["internal_api"], p["num_threads"]) for p in threadpool_info()})


@pytest.mark.parametrize("kind", ["processes", "dask"])
@pytest.mark.parametrize("workers", [1, 2])
def test_a_worker_runs_on_its_share_of_the_cores(kind, workers):
    """Each local worker assembles and runs BLAS / PARDISO on cores // workers threads (at
    least 1), not on all the cores; this process keeps its own default."""
    from footfe.solve.cell_assembly import assembly_threads, available_cores

    share = max(1, available_cores() // workers)
    before = assembly_threads()
    with make_executor(kind, workers=workers) as ex:
        seen = ex.map(_threads_seen, [True] * workers + [False])
    for threads, pools in seen:
        assert threads == share
        assert pools and all(n == share for _, n in pools), pools
    from footfe.solve.linear import pardiso_available

    if pardiso_available():  # PARDISO's MKL was among the limited pools
        assert ("mkl", share) in seen[0][1]
    assert assembly_threads() == before
