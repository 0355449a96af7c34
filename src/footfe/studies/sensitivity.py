"""Material sensitivity of the internal variables (the study's Table 4.3; mm, N, MPa).

:func:`sensitivity` solves a scenario (the gait instant, or the MRI experiment) with the
study's tissue parameters (the *base* case) and again with ``mu`` and ``alpha`` of one
tissue raised by 10 % (skin, fat, muscle) and of all three together
(:func:`study_cases`). Every case reports the section-2 variables
(:mod:`footfe.analysis.peaks`: per tissue the peaks of von Mises, I1/3 and -I1/3, max
principal stress and max principal nominal strain, with their location in words) and the
peak plantar pressure, and the change against the base case
(:class:`~footfe.studies.sensitivity_result.SensitivityStudy`).

The cases are independent solves and go through one
:func:`~footfe.analysis.executor.make_executor` (serial, local processes, dask): each
task (:class:`CaseTask`, :func:`solve_case`) gets the base model, its materials and the
base case's displacements, compiles the base model once per process (kept for the next
task there), swaps the materials with :meth:`~footfe.analysis.Problem.with_materials`
(same penalties as the base) and, with frictionless contacts, starts from the base
solution (:class:`WarmStart`); with friction the converged state depends on the load path,
so a case follows the base case's increments from zero. In the serial case the base
case's own Problem is reused. The same arithmetic runs wherever a
case runs, so every executor gives the same numbers up to round-off.

The base case also carries the exact sensitivities du/dp of every ``mu`` / ``alpha``
(:class:`~footfe.analysis.Sensitivity`): the one-at-a-time elasticities d ln(out) / d ln(p)
of the outputs that are functions of the displacements only (the travel of the load's
reference point, the largest foot displacement), see :func:`exact_elasticities`. Stress
peaks depend on the material directly, so their elasticities are finite differences of the
+10 % cases (per tissue: the sum of the ``mu`` and ``alpha`` elasticities).

Example
-------
>>> [c.name for c in study_cases()]
['base', 'skin +10 %', 'fat +10 %', 'muscle +10 %', 'all +10 %']
>>> from footfe.materials.models import Ogden
>>> scaled_material(Ogden(mu=0.2, alpha=6.0, D=2.0), 1.1).mu
(0.22000000000000003,)
"""

from __future__ import annotations

import dataclasses
import threading
import time
from dataclasses import dataclass

import numpy as np

from ..analysis import FieldCollector, Job, Sensitivity, WarmStart, compile, spec_hash
from ..analysis.case_outputs import case_outputs, displacement_outputs, reference_point
from ..analysis.executor import check_executor, make_executor
from ..analysis.sensitivity import parse_parameter
from ..model.spec import Model
from .sensitivity_result import SensitivityStudy

__all__ = ["STUDY_TISSUES", "PARAMETERS", "Case", "CaseTask", "study_cases", "scaled_material", "exact_elasticities",
           "solve_case", "sensitivity"]

#: The tissues whose parameters the study raised.
STUDY_TISSUES = ("skin", "fat", "muscle")
#: The Ogden parameters raised in each case.
PARAMETERS = ("mu", "alpha")


@dataclass(frozen=True)
class Case:
    """One case: the tissues whose ``mu`` and ``alpha`` are multiplied by ``factor``
    (none for the base case)."""

    name: str
    tissues: tuple = ()
    factor: float = 1.0


def study_cases(tissues=STUDY_TISSUES, factor: float = 1.1) -> list[Case]:
    """The base case, one case per tissue and one with all of them (``factor`` 1.1: +10 %)."""
    if not (np.isfinite(factor) and factor > 0 and factor != 1):
        raise ValueError(f"the parameter factor must be positive and not 1, got {factor!r}")
    pct = f"{100 * (factor - 1):+g} %"
    tissues = tuple(tissues)
    return ([Case("base")] + [Case(f"{t} {pct}", (t,), factor) for t in tissues]
            + ([Case(f"all {pct}", tissues, factor)] if len(tissues) > 1 else []))


def scaled_material(material, factor: float, params=PARAMETERS):
    """``material`` with every term of each of ``params`` multiplied by ``factor``."""
    changes = {}
    for p in params:
        v = getattr(material, p, None)
        if v is None:
            raise ValueError(f"material {type(material).__name__} has no parameter {p!r}")
        changes[p] = tuple(float(x) * factor for x in np.atleast_1d(v))
    return dataclasses.replace(material, **changes)


def exact_elasticities(problem, record, materials: dict) -> list[dict]:
    """d ln(out) / d ln(p) of the displacement outputs of ``record`` (a StepRecord with
    ``sensitivity``) for every parameter it holds, from the exact du/dp; the terms of a
    multi-term Ogden parameter (``"skin.mu[1]"``) are scaled together, as
    :func:`scaled_material` does, so their elasticities add up under ``"skin.mu"``.

    Travel ``w = u[ref, z]``: ``dw = du[ref, z]``; largest displacement ``|u_i|`` at its
    node ``i``: ``d|u_i| = u_i . du_i / |u_i|`` (exact while the largest stays at node ``i``).
    """
    u = record.u
    n = problem.n_foot_points
    ref = reference_point(problem)
    i = int(np.argmax(np.linalg.norm(u[:n], axis=1)))
    out = displacement_outputs(problem, u)
    total: dict = {}
    for name, du in record.sensitivity.items():
        tissue, param, term = parse_parameter(name)
        p = float(np.atleast_1d(getattr(materials[tissue], param))[term])
        d = {"reference_travel_mm": float(du[ref, 2]),
             "max_displacement_mm": float(u[i] @ du[i] / np.linalg.norm(u[i]))}
        for key, dv in d.items():  # every term of a parameter scaled alike: sum p_i d out / d p_i
            k = (key, f"{tissue}.{param}")
            total[k] = total.get(k, 0.0) + p * dv / out[key]
    return [{"output": o, "parameter": name, "value": v, "method": "exact"} for (o, name), v in total.items()]


@dataclass
class CaseTask:
    """One case to solve anywhere (picklable): the base ``model``, ``key`` (its spec
    hash, the per-process cache key), the case's ``materials`` (tissue -> Material),
    ``warm`` (the base case's displacements per step, or None: solve from zero) and solver
    ``options``."""

    key: str
    model: Model
    materials: dict
    warm: list
    options: dict
    name: str = ""


_COMPILED: dict = {}
_LOCK = threading.Lock()  # a Problem's with_materials copies share state: one case at a time per process


def _compiled(key: str, model: Model):
    """The compiled base model of ``key`` in this process (compiled on first use; only
    the latest key is kept, so a finished study frees its mesh)."""
    if key not in _COMPILED:
        _COMPILED.clear()
        _COMPILED[key] = compile(model)
    return _COMPILED[key]


def solve_case(task: CaseTask) -> dict:
    """Solve one case (see the module docstring); its
    :func:`~footfe.analysis.case_outputs.case_outputs`."""
    with _LOCK:
        base = _compiled(task.key, task.model)
        problem = base.with_materials(task.materials)
        plugins = [FieldCollector()] + ([WarmStart(task.warm)] if task.warm is not None else [])
        res = Job(problem, plugins, options=task.options).run()
        return case_outputs(problem, res, task.model.support().name)


def _check_tissues(model: Model, tissues) -> dict:
    from ..analysis.problem import resolve_material

    mats = {}
    for t in tissues:
        if t not in model.materials:
            raise ValueError(f"the model has no tissue {t!r}; tissues: {', '.join(sorted(model.materials))}")
        m = resolve_material(model.materials[t])
        if not all(hasattr(m, p) for p in PARAMETERS):
            raise ValueError(f"tissue {t!r} is {type(m).__name__}, which has no mu and alpha to raise")
        mats[t] = m
    return mats


def sensitivity(model: Model, *, tissues=STUDY_TISSUES, factor: float = 1.1, executor: str = "serial",
                workers: int | None = None, scheduler: str | None = None, exact: bool = True, options=None,
                plugins=(), scenario: str = "", warm_start: bool | None = None, log=None) -> SensitivityStudy:
    """Solve the base case and the +10 % cases of ``model`` (see the module docstring).

    Parameters
    ----------
    model : the base :class:`~footfe.model.Model` (e.g.
        :func:`~footfe.studies.scenarios.gait_instant_model`), its materials the base set
    tissues : tissues raised one at a time (and all together)
    factor : multiplier of ``mu`` and ``alpha`` (1.1: +10 %)
    executor, workers, scheduler : where the cases run (:func:`footfe.analysis.executor.make_executor`)
    exact : also compute the exact du/dp of the base case and the elasticities from them
    options : solver options of every solve; plugins : extra plugins of the base solve
        (e.g. a progress display)
    scenario : a name for the tables ("gait instant", "MRI experiment")
    warm_start : start each case from the base solution; default: only when every contact
        is frictionless. With friction the converged state depends on the load path (the
        stick anchors), so a case started from the base solution in one increment is not
        the case solved from zero, and its difference from the base is biased; the cases
        then follow the base case's path from zero.
    log : ``log(message)`` is called when the base case and when the cases are done
    """
    check_executor(executor, workers, scheduler)
    cases = study_cases(tissues, factor)
    mats = _check_tissues(model, tissues)
    options = dict(options or {})
    t0 = time.perf_counter()
    problem = compile(model)
    params = [f"{t}.{p}[{i}]" for t in tissues for p in PARAMETERS
              for i in range(len(np.atleast_1d(getattr(mats[t], p))))] if exact else []
    base_plugins = [FieldCollector()] + ([Sensitivity(params)] if params else []) + list(plugins)
    base_res = Job(problem, base_plugins, options=options).run()
    base = case_outputs(problem, base_res, model.support().name)
    elasticities = exact_elasticities(problem, base_res.steps[-1], mats) if params else []
    if log is not None:
        log(f"base case solved in {base_res.wall_s:.1f} s ({base['newton_iterations']} Newton iterations); "
            f"{len(cases) - 1} cases on the {executor} executor")
    key = spec_hash(problem, options)
    if warm_start is None:
        warm_start = not any(getattr(c, "friction", 0.0) for c in model.contacts)
    warm = [s.u for s in base_res.steps] if warm_start else None
    tasks = [CaseTask(key, model, {t: scaled_material(mats[t], c.factor) for t in c.tissues}, warm, options, c.name)
             for c in cases[1:]]
    if executor == "serial":
        with _LOCK:
            _COMPILED.clear()
            _COMPILED[key] = problem
    try:
        with make_executor(executor, workers, scheduler) as ex:
            outs = ex.map(solve_case, tasks)
    finally:
        with _LOCK:
            _COMPILED.clear()
    if log is not None:
        log(f"{len(outs)} cases solved ({time.perf_counter() - t0:.1f} s in all)")
    results = [{"case": c.name, "tissues": list(c.tissues), "factor": c.factor, **o}
               for c, o in zip(cases, [base] + outs)]
    return SensitivityStudy(scenario=scenario, factor=factor, tissues=list(tissues), cases=results,
                            exact=elasticities, executor=executor, workers=workers, solves=len(cases),
                            wall_s=time.perf_counter() - t0,
                            base_parameters={t: {p: float(np.atleast_1d(getattr(m, p))[0]) for p in PARAMETERS}
                                             for t, m in mats.items()})
