"""Forward sensitivities of every converged step to tissue parameters (mm per unit).

:class:`Sensitivity` is a Job plugin: after each converged step it assembles the
consistent tangent ``K`` at the converged state, factorizes its free block once and solves
``K du/dp = -dR/dp`` for each requested parameter, with the exact ``dR/dp`` of
:func:`footfe.solve.sensitivity.residual_derivative` (one factorization and one
back-substitution per parameter and step). Prescribed dofs (bone poses, the midfoot)
have zero sensitivity; a force-controlled plate's travel is a free dof, so its
sensitivity is included.

The derivative is that of the equilibrium at the step's load: exact where the converged
state does not depend on the load path (hyperelastic tissue, frictionless contact). With
friction, sticking nodes keep an anchor set earlier in the path, whose own dependence on
the parameters is not propagated: the result is then the sensitivity at fixed anchors.

Parameters are named ``"<tissue>.<param>"`` with an optional term index, e.g.
``"skin.mu"``, ``"fat.alpha"``, ``"mat.beta[1]"``.

Example
-------
>>> from footfe.model.examples import plate_block_model
>>> from footfe.analysis import compile, Job
>>> p = compile(plate_block_model())
>>> res = Job(p, [Sensitivity(["fat.mu"])]).run()
>>> du = res.steps[0].sensitivity["fat.mu"]
>>> bool(du[p.points["plate"], 2] < 0)     # stiffer fat: the plate travels less
True
"""

from __future__ import annotations

import re

import numpy as np

from ..solve.sensitivity import residual_derivative
from .job import Job, Plugin
from .results import StepRecord

__all__ = ["Sensitivity", "parse_parameter"]

_NAME = re.compile(r"^(?P<tissue>[A-Za-z0-9_]+)\.(?P<param>mu|alpha|beta)(\[(?P<index>\d+)\])?$")


def parse_parameter(name: str) -> tuple[str, str, int]:
    """``"skin.alpha[0]"`` -> ``("skin", "alpha", 0)``.

    >>> parse_parameter("fat.mu")
    ('fat', 'mu', 0)
    """
    m = _NAME.match(str(name))
    if m is None:
        raise ValueError(f"parameter {name!r} must read <tissue>.<mu|alpha|beta>[index], e.g. 'skin.mu'")
    return m["tissue"], m["param"], int(m["index"] or 0)


class Sensitivity(Plugin):
    """``record.sensitivity[name]`` = du/dp, (npoints, 3) mm per unit of ``p``, after
    every step (see module docstring)."""

    def __init__(self, parameters):
        self.parameters = [str(p) for p in parameters]
        self.parsed = [parse_parameter(p) for p in self.parameters]

    def start(self, job: Job) -> None:
        bodies = job.problem.bodies.bodies
        for name, (tissue, _, _) in zip(self.parameters, self.parsed):
            if tissue not in bodies:
                raise ValueError(f"parameter {name!r}: the model has no deformable tissue {tissue!r}; "
                                 f"tissues: {sorted(bodies)}")

    def step(self, job: Job, index: int, record: StepRecord) -> None:
        solver = job.solver
        K, dof1, _ = solver.tangent()
        solver.linear.factorize(K[dof1][:, dof1])
        shape = job.problem.field[0].values.shape
        for name, (tissue, param, term) in zip(self.parameters, self.parsed):
            dR = solver.reduce_vector(residual_derivative(solver, job.problem.bodies, tissue, param, term))
            du = np.zeros(solver.ndof)
            du[dof1] = -solver.linear.solve(dR[dof1])
            du = solver.expand(du)  # eliminated rigid bones follow their joints
            record.sensitivity[name] = du.reshape(shape)
