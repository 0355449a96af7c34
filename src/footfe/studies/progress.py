"""Progress of a study run: a plain log file, an optional live display, a Job plugin (s).

:class:`Progress` receives the pipeline's events (``stage``, ``stage_done``,
``message``) and the FE solver's (``increment``: step, step fraction, Newton
iterations, residual) and writes every one as a line of the log file (``study.log`` in
the output folder, time-stamped). With ``live=True`` it also shows a rich live panel:
the stage, the load step, the last Newton iteration count and residual, the solves of the
stage against its plan, the elapsed time and the time left (:class:`TimeLeft`: the
solves still planned times the time per solve measured so far; "unknown" until a solve
has been timed). With ``quiet=True`` nothing is printed but the command's one-line total.

:class:`ProgressPlugin` is the :class:`footfe.analysis.Job` plugin that forwards the
``increment`` and ``step`` hooks.

Example
-------
>>> import tempfile, pathlib
>>> log = pathlib.Path(tempfile.mkdtemp()) / "study.log"
>>> p = Progress(log, live=False, quiet=True)
>>> p.stage("subject", "The subject", 0, 2); p.stage_done("subject", "cached", 1.5); p.close()
>>> "subject: cached" in log.read_text()
True
>>> est = TimeLeft({"mri_experiment": 4, "gait_instant": 1})
>>> est.start("mri_experiment", 0.0); est.estimate(5.0) is None    # no solve timed yet
True
>>> est.solved(10.0); est.solved(20.0)   # 10 s per solve: 2 solves left here, 1 after
>>> est.estimate(20.0), est.estimate(25.0)
(30.0, 25.0)
"""

from __future__ import annotations

import time
from pathlib import Path

from ..analysis import Plugin

__all__ = ["Progress", "ProgressPlugin", "TimeLeft"]


class TimeLeft:
    """Time left of a study run (s) from the solves each stage plans and the time per
    solve measured so far.

    ``plan`` is ``{stage key: planned solves}`` in the run's order (0: a stage that solves
    nothing, e.g. a cached one; None: unknown). The current stage's part is its solves
    still planned times its own measured time per solve, less the time since its last
    solve; before it has timed a solve, its planned solves times the run's mean time per
    solve so far, less the time spent in it. A later stage's part is its planned solves
    times the run's mean; once the running solve has taken longer than that, the solves
    after it only (a lower bound, :attr:`overrun`). :meth:`estimate` says None (unknown)
    rather than a number while no solve has been timed and while a stage left has an
    unknown plan. The time between solves (meshing, figures) is not
    counted, so the estimate is a lower bound when the stages spend much time besides
    solving; planned solves of an iterative search are its cap, an upper bound.
    """

    def __init__(self, plan: dict | None = None):
        self.plan: dict = dict(plan or {})
        self.current: str | None = None
        self.done: set = set()
        self.solves: dict = {}      # stage -> solves timed
        self.spent: dict = {}       # stage -> seconds from its start to its last solve
        self._t_start = 0.0
        self._t_last = 0.0
        self.overrun = False

    def start(self, key: str, now: float) -> None:
        """Stage ``key`` starts at time ``now`` (s, any clock)."""
        self.current, self._t_start, self._t_last = key, float(now), float(now)
        self.solves[key], self.spent[key] = 0, 0.0

    def set_planned(self, key: str, solves: int | None) -> None:
        """Replace the plan of stage ``key`` (e.g. once it knows its real count)."""
        self.plan[key] = solves

    def solved(self, now: float, n: int = 1) -> None:
        """``n`` more solves of the current stage have ended at time ``now``."""
        if self.current is None:
            return
        self.solves[self.current] += int(n)
        self.spent[self.current] = float(now) - self._t_start
        self._t_last = float(now)

    def solved_total(self, now: float, total: int) -> None:
        """The current stage has made ``total`` solves by ``now`` (a count it reports itself)."""
        if self.current is not None and total > self.solves.get(self.current, 0):
            self.solved(now, total - self.solves[self.current])

    def finish(self, key: str) -> None:
        """Stage ``key`` has ended (done, cached, failed or switched off)."""
        self.done.add(key)
        if self.current == key:
            self.current = None

    def rate(self) -> float | None:
        """Mean seconds per solve over every solve timed so far (None: none yet)."""
        n = sum(self.solves.values())
        return sum(self.spent.values()) / n if n else None

    def estimate(self, now: float) -> float | None:
        """Seconds left, or None when unknown (see the class docstring); :attr:`overrun`
        says whether the current solve has run longer than those timed (the number is
        then a lower bound)."""
        self.overrun = False
        mean = self.rate()
        if mean is None:
            return None
        left = 0.0
        cur = self.current
        if cur is not None and cur in self.plan:
            n = self.plan[cur]
            if n is None:
                return None
            k = self.solves.get(cur, 0)
            per = self.spent[cur] / k if k else mean
            part = max(n - k, 0) * per - (float(now) - (self._t_last if k else self._t_start))
            if part < 0 and n > k:  # the running solve takes longer than those timed: count the rest only
                part, self.overrun = max(n - k - 1, 0) * per, True
            left += max(part, 0.0)
        for key, n in self.plan.items():
            if key == cur or key in self.done:
                continue
            if n is None:
                return None
            left += n * mean
        return left

    def describe(self, now: float) -> str:
        """The estimate in words for the display."""
        left = self.estimate(now)
        if left is None:
            if self.rate() is None:
                return "unknown (no solve timed yet)"
            return "unknown (a stage's solves are not known)"
        cur = self.current
        here = ""
        if cur is not None and self.plan.get(cur):
            here = f", {self.solves.get(cur, 0)} of <= {self.plan[cur]} solves of this stage"
        more = "more than " if self.overrun else ""
        return f"{more}~{left:.0f} s ({self.rate():.1f} s per solve so far{here})"


class Progress:
    """Log file + optional rich live display of a study run (see the module docstring).

    Parameters
    ----------
    log_path : file of the plain log (appended to)
    live : show the rich live display (on a terminal)
    quiet : print nothing (the log is still written)
    """

    def __init__(self, log_path, live: bool = True, quiet: bool = False):
        self.log_path = Path(log_path)
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = open(self.log_path, "a", buffering=1)
        self.quiet = bool(quiet)
        self.t0 = time.perf_counter()
        self.estimator = TimeLeft()
        self.state = {"stage": "", "title": "", "index": 0, "n": 0, "step": "", "t": None, "iterations": None,
                      "residual": None, "increments": 0}
        self.done_s: dict[str, float] = {}
        self._live = None
        self._console = None
        self._shown = time.perf_counter()
        if not self.quiet:
            from rich.console import Console

            self._console = Console(stderr=True)
            if live and self._console.is_terminal:
                from rich.live import Live

                self._live = Live(self._render(), console=self._console, refresh_per_second=4, transient=True)
                self._live.start()

    # ------------------------------------------------------------------ events
    def _write(self, line: str, show: bool = True) -> None:
        stamp = time.strftime("%Y-%m-%d %H:%M:%S")
        self._fh.write(f"{stamp} [{self.elapsed():7.1f} s] {line}\n")
        now = time.perf_counter()
        # without the live display, routine lines still show every few seconds, so a
        # long stage is never silent for long
        if self._console is not None and (show or (self._live is None and now - self._shown > 3.0)):
            self._console.print(line, highlight=False, markup=False)
            self._shown = now
        if self._live is not None:
            self._live.update(self._render())

    def log_only(self, text: str) -> None:
        """Text for the log file only (e.g. a traceback)."""
        self._write(text.rstrip(), show=False)

    def elapsed(self) -> float:
        """Seconds since the start."""
        return time.perf_counter() - self.t0

    def stage(self, key: str, title: str, index: int, n: int) -> None:
        """A stage starts (``index`` of ``n``)."""
        self.state.update(stage=key, title=title, index=index, n=n, step="", t=None, iterations=None,
                          residual=None, increments=0)
        self.estimator.start(key, self.elapsed())
        self._write(f"[{index + 1}/{n}] {key}: {title}")

    def plan(self, solves: dict) -> None:
        """The solves each stage of the run plans, ``{key: n or None}`` in order (see :class:`TimeLeft`)."""
        self.estimator.plan = dict(solves)

    def plan_stage(self, key: str, solves: int | None) -> None:
        """The solves stage ``key`` plans, once it starts computing."""
        self.estimator.set_planned(key, solves)

    def solved(self, n: int = 1, total: int | None = None) -> None:
        """``n`` more solves of the current stage ended (or ``total`` so far), for the estimate."""
        if total is not None:
            self.estimator.solved_total(self.elapsed(), total)
        else:
            self.estimator.solved(self.elapsed(), n)
        if self._live is not None:
            self._live.update(self._render())

    def stage_done(self, key: str, status: str, wall_s: float) -> None:
        """A stage ends: ``status`` "done", "cached", "not available" or "disabled"."""
        self.done_s[key] = wall_s if status == "done" else 0.0
        self.estimator.finish(key)
        extra = f" in {wall_s:.1f} s" if status == "done" else (f" (computed in {wall_s:.1f} s before)"
                                                                  if status == "cached" else "")
        self._write(f"{key}: {status}{extra}")

    def message(self, text: str) -> None:
        """A free line (log file and display)."""
        self._write(text)

    def increment(self, step: str, t: float, iterations, residual) -> None:
        """A converged FE increment of ``step`` at step fraction ``t``."""
        self.state.update(step=step, t=t, iterations=iterations, residual=residual,
                          increments=self.state["increments"] + 1)
        res = "" if residual is None else f", residual {residual:.2e}"
        self._write(f"{self.state['stage']}: {step} t={t:.3f}, {iterations} Newton iterations{res}", show=False)

    def time_left(self) -> float | None:
        """Estimate of the seconds left (None while unknown; :class:`TimeLeft`)."""
        return self.estimator.estimate(self.elapsed())

    def _render(self):
        from rich.table import Table

        s = self.state
        t = Table.grid(padding=(0, 2))
        t.add_column(style="bold")
        t.add_column()
        t.add_row("stage", f"[{s['index'] + 1}/{s['n']}] {s['title']}" if s["n"] else "-")
        if s["step"]:
            t.add_row("load step", f"{s['step']}  (fraction {s['t']:.3f}, increment {s['increments']})")
            res = "" if s["residual"] is None else f", residual {s['residual']:.2e}"
            t.add_row("Newton", f"{s['iterations']} iterations{res}")
        t.add_row("elapsed", f"{self.elapsed():.0f} s")
        t.add_row("time left", self.estimator.describe(self.elapsed()))
        return t

    def close(self) -> None:
        """Stop the display and close the log."""
        if self._live is not None:
            self._live.stop()
            self._live = None
        self._fh.close()


class ProgressPlugin(Plugin):
    """Job plugin: every converged increment and step goes to a :class:`Progress`."""

    def __init__(self, progress: Progress | None):
        self.progress = progress

    def increment(self, job, index: int, entry: dict) -> None:
        if self.progress is None:
            return
        res = entry.get("residuals") or [None]
        self.progress.increment(str(entry.get("step", index)), float(entry.get("t", 0.0)),
                                entry.get("iterations"), None if res[-1] is None else float(res[-1]))

    def step(self, job, index: int, record) -> None:
        if self.progress is not None:
            self.progress.solved(1)
            self.progress.message(f"{self.progress.state['stage']}: load step {record.name} converged "
                                  f"({record.summary.get('newton_iterations', '?')} Newton iterations)")
