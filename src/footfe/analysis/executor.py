"""Where independent solves run: in this process, on local processes, or on a dask cluster.

Sensitivity cases, angle probes of the bone-configuration search and the starts of an
identification are independent FE solves. They go through one small interface,
:class:`Executor` (``map(fn, items) -> list`` in the order of ``items``), so a study's
result never depends on where it ran: a task gets its inputs as arguments and returns
plain data, and each task builds its own :class:`~footfe.analysis.Problem` (a Problem's
``with_materials`` copies share item state and must stay in one process).

``concurrent.futures`` and ``dask.distributed`` nearly do this; the wrapper exists so
the three kinds share one ``map`` with ordered results, a check of the kind before any
work, and one error naming the failed task (dask's and the pool's errors differ).

Example
-------
>>> from footfe.analysis.executor import make_executor
>>> with make_executor("serial") as ex:
...     ex.map(abs, [-1, 2, -3])
[1, 2, 3]
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Iterable

__all__ = ["EXECUTOR_KINDS", "Executor", "TaskFailed", "check_executor", "make_executor"]

#: The kinds :func:`make_executor` takes.
EXECUTOR_KINDS = ("serial", "processes", "dask")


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

            self._pool = ProcessPoolExecutor(self.workers)
        elif self.kind == "dask":
            from distributed import Client, LocalCluster

            if self.scheduler is None:
                # processes, not threads: the FE core holds the GIL in its assembly
                self._cluster = LocalCluster(n_workers=self.workers or 2, threads_per_worker=1,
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
