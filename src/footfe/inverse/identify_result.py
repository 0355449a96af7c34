"""Results of :func:`footfe.inverse.identify.identify`: one :class:`StartResult` per start,
gathered in an :class:`IdentificationResult` with the study's results table (JSON and
text) and a convergence plot (E and every parameter against the evaluation number).

Units: mu in MPa, alpha dimensionless, E in intensity^2, wall times in s.

Example
-------
>>> import numpy as np
>>> s = StartResult("mean", ["fat.mu"], np.array([0.0143]), np.array([0.0073]), 10.0, 0.5, evaluations=6,
...                 solves=5, failed=0, wall_s=2.0, message="converged")
>>> r = IdentificationResult("gauss-newton", ["fat.mu"], [s])
>>> r.to_json()["starts"][0]["improvement_pct"]
95.0
>>> print(r.table().splitlines()[0])
start | fat.mu | E start | E end | improvement % | solves | evaluations | wall s
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class TracePoint:
    """One evaluation of a start: parameters, E (None if the solve failed), whether it came
    from the store / in-run cache (no solve), wall time of its solve (s)."""

    p: np.ndarray
    energy: float | None
    cached: bool
    seconds: float


@dataclass
class StartResult:
    """The identification from one start.

    Attributes
    ----------
    start : str
        Start label ("mean", "stiff", "soft" or "start <i>").
    names : list of str
    p0, p : (n,) float
        Start and final parameters (mu MPa, alpha).
    energy0, energy : float
        E at the start and at the end.
    evaluations, solves, failed : int
        Objective evaluations asked for, FE solves run (cached evaluations not counted),
        solves that failed.
    wall_s : float
    message : str
        Why the optimiser stopped.
    verdict : str
        :meth:`~footfe.inverse.identifiability.Identifiability.verdict` at ``p``.
    determined : (n,) bool
        Parameters the identifiability analysis calls determined (interval, and bias when
        estimated, within the identification's ``rel_tol``; not on a bound).
    interval : (n, 2) float
        Approximate 95 % intervals of the parameters (from the log-parameter analysis).
    trace : list of TracePoint
    at_bound : dict
        ``{name: "lower" | "upper"}`` of the parameters that ended on a hard bound (not
        determined, whatever the linear analysis says; see
        :func:`~footfe.inverse.identify.bound_active`).
    bias : (n,) float or None
        The method's own bias at ``p`` (fraction of p, NaN where unbounded;
        :mod:`footfe.inverse.bias`), when estimated.
    """

    start: str
    names: list
    p0: np.ndarray
    p: np.ndarray
    energy0: float
    energy: float
    evaluations: int = 0
    solves: int = 0
    failed: int = 0
    wall_s: float = 0.0
    message: str = ""
    verdict: str = ""
    determined: np.ndarray | None = None
    interval: np.ndarray | None = None
    trace: list = field(default_factory=list)
    at_bound: dict = field(default_factory=dict)
    bias: np.ndarray | None = None

    @property
    def improvement_pct(self) -> float:
        """``100 (E_start - E_end) / E_start``."""
        return 100.0 * (self.energy0 - self.energy) / self.energy0 if self.energy0 else 0.0

    def to_json(self) -> dict:
        """The row of the results table (plain JSON types)."""
        out = {"start": self.start, "start_params": dict(zip(self.names, map(float, self.p0))),
               "final_params": dict(zip(self.names, map(float, self.p))), "E_start": float(self.energy0),
               "E_end": float(self.energy), "improvement_pct": round(self.improvement_pct, 6),
               "evaluations": int(self.evaluations), "solves": int(self.solves), "failed_solves": int(self.failed),
               "wall_s": round(float(self.wall_s), 3), "message": self.message, "verdict": self.verdict}
        if self.determined is not None:
            out["determined"] = dict(zip(self.names, map(bool, self.determined)))
        if self.interval is not None:
            out["interval_95"] = {n: [float(a), float(b)] for n, (a, b) in zip(self.names, self.interval)}
        out["at_bound"] = dict(self.at_bound)
        if self.bias is not None:
            out["bias_pct"] = {n: (round(100.0 * float(b), 4) if np.isfinite(b) else "unbounded")
                               for n, b in zip(self.names, self.bias)}
        out["trace"] = [{"p": [float(v) for v in t.p], "E": t.energy, "cached": bool(t.cached),
                         "seconds": round(float(t.seconds), 3)} for t in self.trace]
        return out


@dataclass
class FailedStart:
    """A start that ended without a result (its FE model did not solve, its task raised):
    ``start`` label and ``error`` in words."""

    start: str
    error: str


@dataclass
class IdentificationResult:
    """All starts of one identification (``method``: "gauss-newton", "lbfgs" or "study");
    ``failed`` lists the starts that ended without a result (:class:`FailedStart`)."""

    method: str
    names: list
    starts: list
    failed: list = field(default_factory=list)

    @property
    def best(self) -> StartResult:
        """The start that reached the lowest E."""
        return min(self.starts, key=lambda s: s.energy)

    def to_json(self) -> dict:
        """``{"method", "parameters", "starts": [row per start], "best": label, "failed_starts"}``."""
        return {"method": self.method, "parameters": list(self.names), "units": "mu MPa, alpha 1, E intensity^2, s",
                "starts": [s.to_json() for s in self.starts], "best": self.best.start,
                "failed_starts": [{"start": f.start, "error": f.error} for f in self.failed]}

    def table(self) -> str:
        """The study's results table as text: start, final parameters, E start -> end,
        improvement %, solves, evaluations, wall time."""
        head = ["start", *self.names, "E start", "E end", "improvement %", "solves", "evaluations", "wall s"]
        rows = [" | ".join(head)]
        for s in self.starts:
            rows.append(" | ".join([s.start, *(f"{v:.5g}" for v in s.p), f"{s.energy0:.5g}", f"{s.energy:.5g}",
                                    f"{s.improvement_pct:.2f}", str(s.solves), str(s.evaluations),
                                    f"{s.wall_s:.1f}"]))
        rows += [f"{f.start} | failed: {f.error}" for f in self.failed]
        return "\n".join(rows)

    def plot(self, path) -> Path:
        """PNG: E (log axis) and every parameter against the evaluation number, one line
        per start (failed solves left out). Returns the path."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        path = Path(path)
        n = len(self.names)
        fig = Figure(figsize=(7.0, 2.0 * (n + 1)), dpi=110)
        FigureCanvasAgg(fig)
        axes = fig.subplots(n + 1, 1, sharex=True, squeeze=False)[:, 0]
        for s in self.starts:
            pts = [(i, t) for i, t in enumerate(s.trace) if t.energy is not None]
            it = [i for i, _ in pts]
            axes[0].semilogy(it, [max(t.energy, 1e-300) for _, t in pts], ".-", label=s.start)
            for k in range(n):
                axes[k + 1].plot(it, [t.p[k] for _, t in pts], ".-", label=s.start)
        axes[0].set_ylabel("E")
        axes[0].legend(fontsize=8)
        for k, name in enumerate(self.names):
            axes[k + 1].set_ylabel(name + (" (MPa)" if name.endswith(".mu") else ""))
        axes[-1].set_xlabel("evaluation")
        for ax in axes:
            ax.grid(True, alpha=0.3)
        fig.suptitle(f"identification ({self.method})")
        fig.tight_layout()
        fig.savefig(path)
        return path
