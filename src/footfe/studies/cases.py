"""Barefoot against a foam mat and the interventions: the study's Table 4.5 (mm, N, MPa).

:func:`compare_cases` solves named models (e.g.
:func:`footfe.studies.interventions.intervention_cases`: barefoot on the rigid floor,
the flat 12.7 mm Poron mat, the metatarsal pad, the soft plug, the total-contact insole)
with the same GRF and joint angles, and returns a :class:`CaseComparison`: per case the
section-2 variables (:func:`footfe.analysis.case_outputs.case_outputs`: per tissue the peak
von Mises, I1/3 and -I1/3, max principal stress and max principal nominal strain with
their location in words), the peak plantar pressure with its site, and the von Mises
stress of the plantar skin under that peak, each with its % change against the ``base``
case's own numbers. With ``moment_controlled`` a case is also solved with its joints
moment-controlled at the base case's joint moments (the study held the angles; on a
compliant mat the foot may adapt its posture).

The contact that carries the foot differs per case (the floor, the mat):
:meth:`footfe.model.Model.support` picks it from each model. The cases are independent
solves and run through one :func:`~footfe.analysis.executor.make_executor` (serial, local
processes, dask); every task compiles its own model, so every executor runs the same
arithmetic and gives the same numbers.

Example
-------
>>> base = {"case": "barefoot", "peaks": [], "plantar_pressure": {"value": 0.588, "words": "sub-MTH2",
...         "skin_von_mises_MPa": 0.559, "contact": "floor"}}
>>> mat = {"case": "flat_mat", "peaks": [], "plantar_pressure": {"value": 0.196, "words": "sub-MTH2",
...        "skin_von_mises_MPa": 0.120, "contact": "mat"}}
>>> c = CaseComparison([base, mat], base="barefoot")
>>> round(c.change("flat_mat", "peak plantar pressure"), 1), round(c.change("flat_mat", SKIN_UNDER_PEAK), 1)
(-66.7, -78.5)
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field, replace

import numpy as np

from ..analysis import ContinueFrom, FieldCollector, Job, WarmStart, compile
from ..analysis.case_outputs import case_outputs
from ..analysis.executor import TaskFailed, check_executor, make_executor
from ..model.spec import Model, lateral_y
from .sensitivity_result import PRESSURE, SKIN_UNDER_PEAK, case_entry, change_bars, change_table, json_text, unit

__all__ = ["MOMENTS_SUFFIX", "RELEASE_STEP", "CaseIncrements", "ModelCase", "solve_model_case", "with_joint_moments", "compare_cases", "CaseComparison"]

#: Suffix of a case solved again with its joints moment-controlled at the base case's moments.
MOMENTS_SUFFIX = " (base moments)"


class CaseIncrements:
    """Job plugin: one line ``<name>, step S: load fraction T, N Newton iterations`` per
    converged increment, through ``say(line)`` (default: stderr, so that a case solved in a
    worker process still reports; picklable without ``say``)."""

    def __init__(self, name: str, say=None):
        self.name = name
        self.say = say

    def increment(self, job, index: int, entry: dict) -> None:
        line = (f"{self.name}, step {entry.get('step', index)}: load fraction {float(entry.get('t', 0.0)):.2f}, "
                f"{entry.get('iterations')} Newton iterations")
        if self.say is None:
            print(line, file=sys.stderr, flush=True)
        else:
            self.say(line)


@dataclass
class ModelCase:
    """One named case to solve anywhere (picklable): its ``model``, solver ``options``,
    whether its increments are reported on stderr (``progress``, :class:`CaseIncrements`),
    ``warm`` (nodal displacements, mm, to start each step from, None to skip one:
    :class:`~footfe.analysis.WarmStart`), ``start`` (a solver state, e.g. another case's
    ``"solver_state"``: every step but the last is taken as converged there and only the
    last is solved, :class:`~footfe.analysis.ContinueFrom`), whether the result keeps every
    step's displacements under ``"displacements_mm"`` (``keep_displacements``) and the final
    solver state under ``"solver_state"`` (``keep_state``), each for a later start."""

    name: str
    model: Model
    options: dict = field(default_factory=dict)
    progress: bool = False
    warm: list | None = None
    keep_displacements: bool = False
    start: dict | None = None
    keep_state: bool = False


def solve_model_case(task: ModelCase) -> dict:
    """Compile and solve one case; its :func:`~footfe.analysis.case_outputs.case_outputs` on
    the model's support, plus the applied GRF of the last step (N), the joints' angles and
    moments, and ``"newton_iterations"`` / ``"increments"`` of the solved steps."""
    problem = compile(task.model)
    plugins = [FieldCollector()] + ([CaseIncrements(task.name)] if task.progress else [])
    if task.warm is not None:
        plugins.append(WarmStart(task.warm))
    if task.start is not None:
        plugins.append(ContinueFrom(task.start, len(task.model.steps) - 1))
    job = Job(problem, plugins, options=task.options)
    res = job.run()
    out = case_outputs(problem, res, task.model.support().name)
    grf = task.model.steps[-1].grf_xyz(lateral_y(task.model.mesh))
    out["grf_N"] = [float(v) for v in grf]
    s = res.steps[-1].summary
    out["joints"] = {"angle_rad": {k: float(v) for k, v in s.get("joint_angle_rad", {}).items()},
                     "moment_Nmm": {k: float(v) for k, v in s.get("joint_moment_Nmm", {}).items()}}
    out["newton_iterations"] = int(sum(st.summary.get("newton_iterations", 0) for st in res.steps))
    out["increments"] = int(sum(st.summary.get("increments", 0) for st in res.steps))
    if task.keep_displacements:
        out["displacements_mm"] = [np.array(st.u) for st in res.steps]
    if task.keep_state:
        out["solver_state"] = job.solver.state()
    return out


#: Name of the step that turns the held moments into the base case's (``with_joint_moments(start=)``).
RELEASE_STEP = "release to the base moments"


def with_joint_moments(model: Model, moments: dict, start: dict | None = None) -> Model:
    """``model`` with every joint of ``moments`` (name -> N mm) moment-controlled at that
    moment instead of held at its angle (the foot may adapt its posture on a compliant
    support).

    Without ``start`` every step applies ``moments`` (ramped from zero with the load).
    With ``start`` (name -> N mm: the moments that held this model's own angles, its
    angle-controlled solve's reactions) the steps apply those, which leaves the foot where
    the angle-held solve put it (continue from that solve's state:
    ``ModelCase(start=its "solver_state")``, which carries the friction anchors too), and
    one more step, :data:`RELEASE_STEP`, at the last step's load turns them into
    ``moments`` (adaptive increments). Ramped from zero, the moments meet a joint whose rotational stiffness
    grows steeply with the load (the bones shear the tissue between them, docs/cases.md):
    at a small load the proportional moment overshoots the angle by far, and the phantom's
    solve crawls or fails.

    >>> from footfe.model import Model, LoadStep
    >>> m = Model(mesh=None, materials={}, bones="joints", steps=[LoadStep("s", grf=(0, 0, 10.0))])
    >>> r = with_joint_moments(m, {"TMT2": -5.0}, start={"TMT2": -3.0})
    >>> [(st.name, st.joint_moments["TMT2"]) for st in r.steps], r.moment_controlled
    ([('s', -3.0), ('release to the base moments', -5.0)], ('TMT2',))
    """
    if not moments:
        raise ValueError("the base case has no joint moments (a model without TMT / MTP joints)")
    m = {k: float(v) for k, v in moments.items()}
    if start is None:
        return replace(model, moment_controlled=tuple(m),
                       steps=[replace(st, joint_moments=dict(m)) for st in model.steps])
    missing = sorted(set(m) - set(start))
    if missing:
        raise ValueError(f"no held moment for joint(s) {missing} to start from")
    held = {k: float(start[k]) for k in m}
    steps = [replace(st, joint_moments=dict(held)) for st in model.steps]
    steps.append(replace(model.steps[-1], name=RELEASE_STEP, joint_moments=dict(m), grow=True))
    return replace(model, moment_controlled=tuple(m), steps=steps)


def compare_cases(models: dict, base: str = "barefoot", *, executor: str = "serial", workers: int | None = None,
                  scheduler: str | None = None, options=None, moment_controlled=(), log=None,
                  progress: bool = False) -> "CaseComparison":
    """Solve every model of ``models`` (``{name: Model}``) and compare them with ``base``.

    Parameters
    ----------
    models : dict name -> :class:`~footfe.model.Model`, each with one plate, floor or mat
        under the foot
    base : the case the others are compared with (it must be in ``models``)
    executor, workers, scheduler : where the cases run (:func:`footfe.analysis.executor.make_executor`)
    options : solver options of every solve
    moment_controlled : names of cases also solved with the joints moment-controlled at
        the base case's joint moments (N mm), named ``name + MOMENTS_SUFFIX`` (after the
        base is solved: a second round on the executor)
    log : ``log(message)`` when the cases start and when they are done
    progress : each case reports its converged increments on stderr (:class:`CaseIncrements`)

    A case that fails raises :class:`~footfe.analysis.executor.TaskFailed` whose ``index``
    is the case's place in the base-first order of the names, the moment-controlled cases
    after all the others (as :attr:`CaseComparison.names` would list them).
    """
    check_executor(executor, workers, scheduler)
    if base not in models:
        raise ValueError(f"the base case {base!r} is not among the cases {list(models)}")
    if len(models) < 2:
        raise ValueError("give at least one case besides the base case")
    for name, m in models.items():
        m.support()  # a model without exactly one support fails here, before any solve
    bad = [n for n in moment_controlled if n not in models or n == base]
    if bad:
        raise ValueError(f"moment-controlled cases must be cases other than the base, got {bad}")
    names = [base] + [n for n in models if n != base]
    tasks = [ModelCase(n, models[n], dict(options or {}), progress, keep_state=n in moment_controlled)
             for n in names]
    t0 = time.perf_counter()
    if log is not None:
        log(f"{len(tasks)} cases ({', '.join(names)}) on the {executor} executor")
    with make_executor(executor, workers, scheduler) as ex:
        outs = ex.map(solve_model_case, tasks)
        if moment_controlled:
            # each continues from its angle-held solve's state (friction anchors included),
            # held there by that solve's own moments, and turns them into the base's
            # (with_joint_moments): a path that starts in balance
            moments = outs[0]["joints"]["moment_Nmm"]
            held = {n: o for n, o in zip(names, outs) if n in moment_controlled}
            extra = [ModelCase(n + MOMENTS_SUFFIX, with_joint_moments(models[n], moments, held[n]["joints"]["moment_Nmm"]),
                               dict(options or {}), progress, start=held[n].pop("solver_state"))
                     for n in moment_controlled]
            if log is not None:
                log(f"{len(extra)} cases with the joints at the {base} moments")
            try:
                outs += ex.map(solve_model_case, extra)
            except TaskFailed as exc:  # its place among all the cases, not in this round
                raise TaskFailed(len(names) + exc.index, exc.error) from exc.error
            names += [t.name for t in extra]
    if log is not None:
        log(f"{len(outs)} cases solved in {time.perf_counter() - t0:.1f} s")
    return CaseComparison([{"case": n, **o} for n, o in zip(names, outs)], base=base, executor=executor,
                          workers=workers, wall_s=time.perf_counter() - t0)


@dataclass
class CaseComparison:
    """Solved cases (dicts of :func:`solve_model_case` with a ``"case"`` name) and the
    ``base`` they are compared with; ``wall_s`` the whole comparison (s)."""

    cases: list
    base: str = "barefoot"
    executor: str = "serial"
    workers: int | None = None
    wall_s: float = 0.0

    def __post_init__(self):
        if self.base not in self.names:
            raise ValueError(f"the base case {self.base!r} is not among the cases {self.names}")

    @property
    def names(self) -> list[str]:
        """Case names, the base first."""
        names = [c["case"] for c in self.cases]
        return [self.base] + [n for n in names if n != self.base] if self.base in names else names

    def case(self, name: str) -> dict:
        """The case of that name."""
        for c in self.cases:
            if c["case"] == name:
                return c
        raise KeyError(f"no case {name!r}; cases: {self.names}")

    def variables(self) -> list[str]:
        """Variable keys in table order: ``"<quantity> | <tissue group>"`` of the base
        case's peaks, the peak plantar pressure, the skin von Mises under it."""
        return [f"{p['quantity']} | {p['group']}" for p in self.case(self.base)["peaks"]] + [PRESSURE, SKIN_UNDER_PEAK]

    def entry(self, case: str, var: str) -> tuple[float, str]:
        """(value, location words) of ``var`` in ``case`` (MPa or -)."""
        return case_entry(self.case(case), var)

    def value(self, case: str, var: str) -> float:
        """The value of ``var`` in ``case``."""
        return self.entry(case, var)[0]

    def change(self, case: str, var: str) -> float:
        """% change of ``var`` in ``case`` against the base case (NaN where the base is 0)."""
        b = self.value(self.base, var)
        return 100.0 * (self.value(case, var) - b) / abs(b) if b != 0 else float("nan")

    def table(self) -> str:
        """Table 4.5 as markdown: per variable the base value and location, and per case
        the value, its % change and its location where it differs."""
        return change_table(f"Barefoot vs interventions (Table 4.5): change against {self.base}", self.names,
                            self.variables(), self.entry, self.change)

    def posture(self) -> dict:
        """Per case ``{joint: (angle deg, moment N mm)}`` of its last step (positive
        dorsiflexes): a held joint's angle is the prescribed one and its moment the reaction
        that holds it; a moment-controlled joint's angle is where the foot settled."""
        out = {}
        for c in self.cases:
            j = c.get("joints", {})
            ang, mom = j.get("angle_rad", {}), j.get("moment_Nmm", {})
            out[c["case"]] = {k: (float(np.degrees(ang[k])), float(mom.get(k, float("nan")))) for k in ang}
        return out

    def posture_rows(self) -> tuple[list, list]:
        """(header, rows) of the joint posture as plain values (for CSV): per joint the base
        case's angle (deg) and moment (N mm), and per other case its angle, the change
        against the base (deg) and its moment; no rows when the cases have no joints."""
        post = self.posture()
        head = ["joint", f"{self.base}: angle deg", f"{self.base}: moment N mm"]
        for n in self.names[1:]:
            head += [f"{n}: angle deg", f"{n}: angle change deg", f"{n}: moment N mm"]
        rows = []
        for k in post.get(self.base, {}):
            a0, m0 = post[self.base][k]
            row = [k, a0, m0]
            for n in self.names[1:]:
                a, m = post[n].get(k, (float("nan"), float("nan")))
                row += [a, a - a0, m]
            rows.append(row)
        return head, rows

    def posture_table(self) -> str:
        """Markdown of :meth:`posture_rows`: per joint and case the angle (deg), its change
        against the base case (deg) and the joint moment (N mm); empty without joints."""
        _, rows = self.posture_rows()
        if not rows:
            return ""
        head = ["joint", f"{self.base}: angle deg, moment N mm"] + [f"{n}: angle deg (change), moment N mm"
                                                                    for n in self.names[1:]]
        lines = [f"Joint angles and moments (positive dorsiflexes; change against {self.base})", "",
                 "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for row in rows:
            cells = [row[0], f"{row[1]:+.2f}, {row[2]:.0f}"]
            cells += [f"{a:+.2f} ({d:+.2f}), {m:.0f}" for a, d, m in zip(row[3::3], row[4::3], row[5::3])]
            lines.append("| " + " | ".join(cells) + " |")
        return "\n".join(lines)

    def rows(self) -> tuple[list, list]:
        """(header, rows) of the table as plain values (for CSV): variable, unit, base
        value and location, per case value, change % and location."""
        head = ["variable", "unit", self.base, "location"]
        for n in self.names[1:]:
            head += [n, f"{n}: change %", f"{n}: location"]
        rows = []
        for var in self.variables():
            v0, w0 = self.entry(self.base, var)
            row = [var, unit(var), v0, w0]
            for n in self.names[1:]:
                v, w = self.entry(n, var)
                row += [v, self.change(n, var), w]
            rows.append(row)
        return head, rows

    def load_balance(self) -> dict:
        """Per case the relative difference |contact force - GRF| / |GRF| of its support."""
        out = {}
        for c in self.cases:
            f = np.asarray(c["plantar_pressure"]["contact_force_N"])
            g = np.asarray(c["grf_N"])
            out[c["case"]] = float(np.linalg.norm(f - g) / np.linalg.norm(g))
        return out

    def to_dict(self) -> dict:
        """JSON-ready dict: the cases, the base, the changes, how it ran."""
        return {"base": self.base, "executor": self.executor, "workers": self.workers, "wall_s": self.wall_s,
                "cases": self.cases,
                "change_pct": {n: {v: self.change(n, v) for v in self.variables()} for n in self.names[1:]},
                "load_balance_rel": self.load_balance()}

    def to_json(self) -> str:
        """:meth:`to_dict` as JSON text (NaN written as null)."""
        return json_text(self.to_dict())

    @classmethod
    def from_dict(cls, d: dict) -> "CaseComparison":
        """Back from :meth:`to_dict`."""
        return cls(d["cases"], d["base"], d.get("executor", "serial"), d.get("workers"), d.get("wall_s", 0.0))

    def plot(self, path):
        """% change of every variable per case against the base as grouped bars (PNG); returns ``path``."""
        return change_bars(path, self.variables(), self.names[1:], self.change,
                           f"Barefoot vs interventions: change against {self.base}")
