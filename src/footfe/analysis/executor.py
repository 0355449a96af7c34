"""Where independent solves run: in this process, on local processes, or on a dask cluster.

Sensitivity cases, angle probes of the bone-configuration search and the starts of an
identification are independent FE solves. They go through one small interface,
:class:`Executor` (``map(fn, items) -> list`` in the order of ``items``), so a study's
result never depends on where it ran: a task gets its inputs as arguments and returns
plain data, and each task builds its own :class:`~footfe.analysis.Problem` (a Problem's
``with_materials`` copies share item state and must stay in one process).

``concurrent.futures`` and ``dask.distributed`` nearly do this; the wrapper exists so
the three kinds share one ``map`` with ordered results, a check of the kind before any
work, one error naming the failed task (dask's and the pool's errors differ), and one
share of the cores per worker.

Threads: each local worker (processes, or a dask ``LocalCluster``) runs on
:func:`worker_threads` threads, ``cores // workers`` (at least 1), for both the cell-chunk
assembly (:data:`footfe.solve.cell_assembly.THREADS_VARIABLE`) and the BLAS / MKL
(PARDISO) pools; left alone, every worker would use all cores and the workers would
oversubscribe the machine. A pool worker is forked with numpy already loaded, so the
environment variables alone come too late for numpy's BLAS there: its initializer also
limits the loaded pools with ``threadpoolctl``. A dask worker is spawned, so the variables
are set before it loads anything. The workers of a remote ``scheduler`` are left as they are.

Example
-------
>>> from footfe.analysis.executor import make_executor
>>> with make_executor("serial") as ex:
...     ex.map(abs, [-1, 2, -3])
[1, 2, 3]
"""

from __future__ import annotations

import contextlib
import os
from dataclasses import dataclass
from typing import Any, Callable, Iterable

from ..solve.cell_assembly import THREADS_VARIABLE, available_cores

__all__ = ["EXECUTOR_KINDS", "THREAD_VARIABLES", "Executor", "TaskFailed", "check_executor", "limit_threads",
           "make_executor", "worker_threads"]

#: The kinds :func:`make_executor` takes.
EXECUTOR_KINDS = ("serial", "processes", "dask")

#: Environment variables a local worker gets its thread count in: the assembly's own, then
#: those the BLAS / OpenMP / MKL runtimes read when they load.
THREAD_VARIABLES = (THREADS_VARIABLE, "OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")


def worker_threads(workers: int, cores: int | None = None) -> int:
    """Threads each of ``workers`` local workers gets: ``cores // workers``, at least 1
    (``cores``: default :func:`footfe.solve.cell_assembly.available_cores`).

    >>> worker_threads(2, cores=16), worker_threads(3, cores=2)
    (8, 1)
    """
    cores = available_cores() if cores is None else cores
    return max(1, cores // max(1, workers))


def limit_threads(threads: int) -> None:
    """Make this process run on ``threads`` threads from now on: the assembly's default,
    the BLAS / MKL pools already loaded (``threadpoolctl``) and, through the environment
    variables :data:`THREAD_VARIABLES`, those loaded later. A process-pool worker's
    initializer; call it only in a process of your own."""
    for name in THREAD_VARIABLES:
        os.environ[name] = str(threads)
    from threadpoolctl import threadpool_limits

    threadpool_limits(threads)


class TaskFailed(RuntimeError):
    """A task raised: ``index`` is its place in ``items``, the message names its error."""

    def __init__(self, index: int, error: BaseException):
        super().__init__(f"task {index + 1} failed: {type(error).__name__}: {error}")
        self.index = index
        self.error = error


def check_executor(kind: str = "serial", workers: int | None = None, scheduler: str | None = None) -> None:
    """Raise ``ValueError`` (in the user's words) for an executor that cannot be made.

    Cheap; call it while checking arguments, before any heavy work.

    >>> check_executor("processes", workers=2)
    >>> check_executor("threads")
    Traceback (most recent call last):
    ...
    ValueError: executor must be one of serial, processes, dask; got 'threads'
    """
    if kind not in EXECUTOR_KINDS:
        raise ValueError(f"executor must be one of {', '.join(EXECUTOR_KINDS)}; got {kind!r}")
    if workers is not None and (not isinstance(workers, int) or isinstance(workers, bool) or workers < 1):
        raise ValueError(f"workers must be a positive whole number, got {workers!r}")
    if scheduler is not None and kind != "dask":
        raise ValueError("a scheduler address needs the dask executor")
    if kind == "dask":
        try:
            import distributed  # noqa: F401
        except ImportError:  # pragma: no cover - dask is a dependency
            raise ValueError("the dask executor needs dask.distributed: pip install 'dask[distributed]'") from None


@dataclass
class Executor:
    """Runs independent tasks; use as a context manager (:func:`make_executor`).

    ``kind`` is ``"serial"`` (in this process, one after the other), ``"processes"``
    (a local process pool of ``workers``) or ``"dask"`` (a ``LocalCluster`` of
    ``workers`` processes, or the cluster at ``scheduler``, e.g. ``tcp://host:8786``).
    ``workers`` defaults to :func:`~footfe.solve.cell_assembly.available_cores` for
    processes and 2 for dask; each local worker runs on :func:`worker_threads` threads.
    Functions and arguments must be picklable for the last two (module-level functions,
    ``functools.partial`` of them).
    """

    kind: str = "serial"
    workers: int | None = None
    scheduler: str | None = None

    def __post_init__(self):
        check_executor(self.kind, self.workers, self.scheduler)
        self._pool: Any = None
        self._cluster: Any = None

    def __enter__(self) -> "Executor":
        if self.kind == "processes":
            from concurrent.futures import ProcessPoolExecutor

            workers = self.workers or available_cores()
            self._pool = ProcessPoolExecutor(workers, initializer=limit_threads,
                                             initargs=(worker_threads(workers),))
        elif self.kind == "dask":
            import dask
            from distributed import Client, LocalCluster

            if self.scheduler is None:
                workers = self.workers or 2
                threads = {name: str(worker_threads(workers)) for name in THREAD_VARIABLES}
                # A nanny sets its "pre-spawn" variables before spawning its worker, taking
                # each from this process's environment where set, else from the config;
                # it also leaves them in this process's environment, hence the restore.
                environ = {**dask.config.get("distributed.nanny.pre-spawn-environ", {}), **threads}
                with dask.config.set({"distributed.nanny.pre-spawn-environ": environ}), _environment(threads):
                    # processes, not threads: the FE core holds the GIL in its assembly
                    self._cluster = LocalCluster(n_workers=workers, threads_per_worker=1,
                                                 processes=True, dashboard_address=None)
                self._pool = Client(self._cluster)
            else:
                self._pool = Client(self.scheduler, timeout="10s")
        return self

    def __exit__(self, *exc) -> None:
        if self.kind == "processes" and self._pool is not None:
            self._pool.shutdown()
        elif self.kind == "dask" and self._pool is not None:
            self._pool.close()
            if self._cluster is not None:
                self._cluster.close()
        self._pool = self._cluster = None

    def submit(self, fn: Callable, *args) -> Any:
        """A future-like object with ``result()`` (serial runs it now)."""
        if self.kind == "serial":
            return _Done(fn, args)
        if self._pool is None:
            raise RuntimeError("use the executor in a with-block")
        return self._pool.submit(fn, *args, pure=False) if self.kind == "dask" else self._pool.submit(fn, *args)

    def map(self, fn: Callable, items: Iterable) -> list:
        """``[fn(item) for item in items]``, run where the kind says, in the order of ``items``.

        Raises :class:`TaskFailed` naming the first task (in order) that raised.
        """
        futures = [self.submit(fn, item) for item in items]
        out = []
        for i, fut in enumerate(futures):
            try:
                out.append(fut.result())
            except Exception as exc:  # noqa: BLE001 - re-raised with the task's place
                raise TaskFailed(i, exc) from exc
        return out


@contextlib.contextmanager
def _environment(values: dict):
    """This process's environment with ``values`` set, as it was afterwards."""
    before = {name: os.environ.get(name) for name in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for name, value in before.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


class _Done:
    """A serial task's "future": it ran when submitted; ``result()`` returns or re-raises."""

    def __init__(self, fn, args):
        try:
            self._value, self._error = fn(*args), None
        except Exception as exc:  # noqa: BLE001 - kept, raised by result()
            self._value, self._error = None, exc

    def result(self):
        if self._error is not None:
            raise self._error
        return self._value


def make_executor(kind: str = "serial", workers: int | None = None, scheduler: str | None = None) -> Executor:
    """An :class:`Executor` to use in a ``with`` block (checked now, started on entry)."""
    return Executor(kind, workers, scheduler)
