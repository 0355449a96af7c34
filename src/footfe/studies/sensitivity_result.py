"""The result of a material sensitivity study: Table 4.3, elasticities, JSON, a figure (mm, MPa).

:class:`SensitivityStudy` holds, per case (the base first), the section-2 variables as
written by :func:`footfe.analysis.case_outputs.case_outputs`, and the exact one-at-a-time
elasticities of the base case. Variables are keyed ``"<quantity> | <tissue group>"``
(e.g. ``"von_mises | fat pad"``) plus ``"peak plantar pressure"`` and the displacement
outputs ``"reference_travel_mm"`` / ``"max_displacement_mm"``.

* :meth:`SensitivityStudy.table` -- Table 4.3 as markdown: per variable the base value and
  location, and per case the value, its % change and its location.
* :meth:`SensitivityStudy.elasticity_table` -- d ln(out) / d ln(p): exact (from du/dp)
  per parameter for the displacement outputs, finite differences of the +10 % cases
  (``ln(out_case / out_base) / ln(factor)``, per tissue the sum over ``mu`` and
  ``alpha``) for every variable, labelled by method.
* :meth:`SensitivityStudy.check` -- the exact elasticities summed per case against the
  finite differences of the same case (they agree to first order in ``ln(factor)``).

Example
-------
>>> base = {"case": "base", "tissues": [], "factor": 1.0, "peaks": [], "displacement": {"reference_travel_mm": -2.0},
...         "plantar_pressure": {"value": 0.5, "words": "plantar skin, sub-MTH2"}}
>>> case = {**base, "case": "fat +10 %", "tissues": ["fat"], "factor": 1.1,
...         "displacement": {"reference_travel_mm": -1.9}, "plantar_pressure": {"value": 0.55, "words": "x"}}
>>> s = SensitivityStudy("demo", 1.1, ["fat"], [base, case], exact=[])
>>> round(s.change("fat +10 %", "peak plantar pressure"), 2)
10.0
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["SensitivityStudy", "PRESSURE", "SKIN_UNDER_PEAK", "DISPLACEMENTS", "case_entry", "json_text",
           "change_bars", "change_table", "unit", "label"]

#: Key of the peak plantar pressure variable.
PRESSURE = "peak plantar pressure"
#: Key of the von Mises stress of the plantar skin under the peak plantar pressure.
SKIN_UNDER_PEAK = "skin von Mises under the pressure peak"
#: Keys of the displacement outputs (exact elasticities).
DISPLACEMENTS = ("reference_travel_mm", "max_displacement_mm")

_UNITS = {"max_principal_nominal_strain": "-", "reference_travel_mm": "mm", "max_displacement_mm": "mm"}


def unit(key: str) -> str:
    """The unit of a variable key: MPa (stresses, pressure), mm or - (strain)."""
    return _UNITS.get(key.split(" | ")[0], "MPa")


def label(key: str) -> str:
    """A variable key as a table cell (markdown tables split at ``|``)."""
    return key.replace(" | ", ", ")


@dataclass
class SensitivityStudy:
    """Cases (dicts, the base first), ``exact`` elasticity rows, and how it ran.

    ``factor`` multiplies ``mu`` and ``alpha``; ``solves`` counts the FE solves
    (base included); ``wall_s`` the whole study (s); ``base_parameters`` tissue ->
    ``{"mu": MPa, "alpha": -}``.
    """

    scenario: str
    factor: float
    tissues: list
    cases: list
    exact: list = field(default_factory=list)
    executor: str = "serial"
    workers: int | None = None
    solves: int = 0
    wall_s: float = 0.0
    base_parameters: dict = field(default_factory=dict)

    # -- reading the cases ---------------------------------------------------------------
    def case(self, name: str) -> dict:
        """The case of that name."""
        for c in self.cases:
            if c["case"] == name:
                return c
        raise KeyError(f"no case {name!r}; cases: {[c['case'] for c in self.cases]}")

    def variables(self) -> list[str]:
        """Variable keys in table order: the tissue peaks, the plantar pressure, the
        displacement outputs."""
        base = self.cases[0]
        return ([f"{p['quantity']} | {p['group']}" for p in base["peaks"]] + [PRESSURE]
                + [k for k in DISPLACEMENTS if k in base.get("displacement", {})])

    def entry(self, case: str, var: str) -> tuple[float, str]:
        """(value, location words) of variable ``var`` in ``case`` (words empty for the
        displacement outputs)."""
        return case_entry(self.case(case), var)

    @staticmethod
    def unit(var: str) -> str:
        """The unit of variable ``var``: MPa (stresses, pressure), mm or - (strain)."""
        return unit(var)

    def value(self, case: str, var: str) -> float:
        """The value of ``var`` in ``case`` (MPa, mm or -)."""
        return self.entry(case, var)[0]

    def change(self, case: str, var: str) -> float:
        """% change of ``var`` in ``case`` against the base case."""
        b = self.value(self.cases[0]["case"], var)
        return 100.0 * (self.value(case, var) - b) / abs(b) if b != 0 else math.nan

    # -- elasticities --------------------------------------------------------------------
    def fd_elasticities(self) -> list[dict]:
        """``ln(out_case / out_base) / ln(factor)`` per case and variable (NaN where the
        sign changes or the base value is 0)."""
        rows = []
        base = self.cases[0]["case"]
        for c in self.cases[1:]:
            for var in self.variables():
                b, v = self.value(base, var), self.value(c["case"], var)
                e = math.log(v / b) / math.log(c["factor"]) if b != 0 and v / b > 0 else math.nan
                rows.append({"output": var, "parameter": c["case"], "value": e,
                             "method": f"finite difference ({c['case']})"})
        return rows

    def check(self) -> list[dict]:
        """Per case and displacement output: the exact elasticities of the raised
        parameters, summed (``mu`` and ``alpha`` of each raised tissue), against the
        finite difference of that case; ``difference`` = FD - exact."""
        if not self.exact:
            return []
        fd = {(r["output"], r["parameter"]): r["value"] for r in self.fd_elasticities()}
        rows = []
        for c in self.cases[1:]:
            for out in DISPLACEMENTS:
                ex = [r["value"] for r in self.exact if r["output"] == out
                      and r["parameter"].split(".")[0] in c["tissues"]]
                if not ex:
                    continue
                e, f = float(np.sum(ex)), fd.get((out, c["case"]), math.nan)
                rows.append({"output": out, "case": c["case"], "exact": e, "finite_difference": f,
                             "difference": f - e})
        return rows

    # -- output --------------------------------------------------------------------------
    def table(self) -> str:
        """Table 4.3 as markdown (see the module docstring)."""
        return change_table(f"Material sensitivity, {self.scenario}: mu and alpha x {self.factor:g}",
                            [c["case"] for c in self.cases], self.variables(), self.entry, self.change)

    def elasticity_table(self) -> str:
        """The elasticities as markdown: one row per output, one column per parameter
        (exact) or case (finite difference)."""
        rows = self.exact + self.fd_elasticities()
        cols = list(dict.fromkeys(r["parameter"] for r in rows))
        outs = list(dict.fromkeys([r["output"] for r in self.exact] + self.variables()))
        val = {(r["output"], r["parameter"]): r["value"] for r in rows}
        lines = [f"d ln(output) / d ln(p), {self.scenario}. Columns '<tissue>.<p>': exact, from du/dp of the base "
                 f"case (displacement outputs only); columns of a case: finite difference of that case "
                 f"(x {self.factor:g}, mu and alpha together).", "",
                 "| output | " + " | ".join(cols) + " |", "|" + "---|" * (len(cols) + 1)]
        for o in outs:
            cells = [f"{val[(o, c)]:+.3f}" if (o, c) in val and np.isfinite(val[(o, c)]) else "" for c in cols]
            lines.append(f"| {label(o)} | " + " | ".join(cells) + " |")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """JSON-ready dict: the cases, the elasticities (exact and FD), the check."""
        return {"scenario": self.scenario, "factor": self.factor, "tissues": list(self.tissues),
                "base_parameters": self.base_parameters, "executor": self.executor, "workers": self.workers,
                "solves": self.solves, "wall_s": self.wall_s, "cases": self.cases,
                "elasticities": {"exact": self.exact, "finite_difference": self.fd_elasticities()},
                "check": self.check()}

    def to_json(self) -> str:
        """:meth:`to_dict` as JSON text (NaN written as null)."""
        return json_text(self.to_dict())

    @classmethod
    def from_dict(cls, d: dict) -> "SensitivityStudy":
        """Back from :meth:`to_dict`."""
        return cls(d["scenario"], d["factor"], d["tissues"], d["cases"], d["elasticities"]["exact"], d["executor"],
                   d.get("workers"), d.get("solves", 0), d.get("wall_s", 0.0), d.get("base_parameters", {}))

    def plot(self, path):
        """% change of every variable per case as grouped horizontal bars (PNG); returns ``path``."""
        names = [c["case"] for c in self.cases[1:]]
        return change_bars(path, self.variables(), names, self.change,
                           f"Material sensitivity, {self.scenario}: mu and alpha x {self.factor:g}")


def _number(v) -> float:
    """A value as read back from :func:`json_text`, which writes NaN as null."""
    return math.nan if v is None else float(v)


def case_entry(case: dict, var: str) -> tuple[float, str]:
    """(value, location words) of variable ``var`` in one case dict as written by
    :func:`footfe.analysis.case_outputs.case_outputs` (words empty for the displacement outputs)."""
    if var == PRESSURE:
        return _number(case["plantar_pressure"]["value"]), case["plantar_pressure"].get("words", "")
    if var == SKIN_UNDER_PEAK:
        return _number(case["plantar_pressure"]["skin_von_mises_MPa"]), case["plantar_pressure"].get("words", "")
    if var in DISPLACEMENTS:
        return _number(case["displacement"][var]), ""
    q, g = var.split(" | ")
    for p in case["peaks"]:
        if p["quantity"] == q and p["group"] == g:
            return _number(p["value"]), p["words"]
    raise KeyError(f"case {case.get('case')!r} has no variable {var!r}")


def json_text(d: dict) -> str:
    """``d`` as indented JSON text, NaN and infinities written as null."""
    def clean(o):
        if isinstance(o, float) and not math.isfinite(o):
            return None
        if isinstance(o, dict):
            return {k: clean(v) for k, v in o.items()}
        if isinstance(o, (list, tuple)):
            return [clean(v) for v in o]
        return o

    return json.dumps(clean(d), indent=1)


def change_bars(path, variables: list, cases: list, change, title: str):
    """Grouped horizontal bars of ``change(case, var)`` (%) for every variable and case (PNG
    at ``path``); returns ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    y = np.arange(len(variables))
    h = 0.8 / max(len(cases), 1)
    fig, ax = plt.subplots(figsize=(8.0, 0.32 * len(variables) + 1.6))
    for k, n in enumerate(cases):
        ax.barh(y + (k - (len(cases) - 1) / 2) * h, [change(n, v) for v in variables], height=h, label=n)
    ax.axvline(0.0, color="k", lw=0.6)
    ax.set_yticks(y, [label(v) for v in variables], fontsize=7)
    ax.invert_yaxis()
    ax.set_xlabel("change against the base case (%)")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, title="case", title_fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def change_table(title: str, names: list, variables: list, entry, change) -> str:
    """A markdown table: per variable its unit, the value and location in the first case
    ``names[0]`` and, per other case, the value, ``change(case, var)`` (%) and the location
    where it differs; ``entry(case, var) -> (value, words)``."""
    head = ["variable", "unit", f"{names[0]} (location)"] + [f"{n}: value (change), location" for n in names[1:]]
    lines = [title, "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for var in variables:
        v0, w0 = entry(names[0], var)
        cells = [label(var), unit(var), f"{v0:.4g}" + (f" ({w0})" if w0 else "")]
        for n in names[1:]:
            v, w = entry(n, var)
            same = "" if not w or w == w0 else f", {w}"
            cells.append(f"{v:.4g} ({change(n, var):+.1f} %){same}")
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    lines.append(f"Locations of the cases are given where they differ from the {names[0]} case's.")
    return "\n".join(lines)
