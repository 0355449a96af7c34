"""The factorization a Job chooses (mm, N): the symmetric matrix type exactly where the
assembled tangents are symmetric, single precision reaching the double-precision state,
and one symbolic analysis for every solve of one compiled pattern."""

import dataclasses

import numpy as np
import pytest

from footfe.analysis import Job, compile
from footfe.model.spec import Floor
from footfe.solve import LinearSolver, asymmetry, pardiso_available
from footfe.studies.scenarios import gait_instant_model

from small_foot import MATERIALS  # the conftest puts tests/studies on the path

pytestmark = pytest.mark.skipif(not pardiso_available(), reason="matrix types and precision are PARDISO's")


class Recording(LinearSolver):
    """Keeps every matrix it factorizes."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.matrices = []

    def factorize(self, A):
        self.matrices.append(A.copy())
        super().factorize(A)


def _gait(foot, friction, grf=(1.0, 2.0, 20.0)):
    return gait_instant_model(foot, grf, joint_angles={"TMT2": np.radians(-2.0)}, materials=MATERIALS,
                              floor=Floor(friction=friction), increments=2)


@pytest.mark.parametrize("friction", [0.0, 0.5])
def test_the_compiled_symmetric_flag_matches_the_assembled_tangents(foot, friction):
    """Frictionless floor (the bone-configuration search's stages: vertical GRF): every
    tangent Newton factorizes is symmetric to round-off, and the Job factorizes it as
    symmetric (PARDISO mtype -2). With friction the sticking nodes make it unsymmetric,
    and the Job uses the general type."""
    problem = compile(_gait(foot, friction, grf=(0.0, 0.0, 20.0) if friction == 0 else (1.0, 2.0, 20.0)))
    assert problem.symmetric == (friction == 0)
    rec = Recording("pardiso", symmetric=False)  # general type: sees the whole matrix
    Job(problem, options={"linear_solver": rec}).run()
    worst = max(asymmetry(A) for A in rec.matrices)
    if friction == 0:
        assert worst < 1e-12, worst
    else:
        assert worst > 1e-6, worst
    res = Job(problem).run()
    assert ("mtype=-2" in res.solver["linear_solver"]) == (friction == 0), res.solver["linear_solver"]


def test_single_precision_default_reaches_the_double_state(foot):
    """Eliminated bones on the frictional floor: the Job's default is single precision, and
    it takes the same Newton iterations to the double-precision state (convergence is
    judged on the double residual in both)."""
    problem = compile(_gait(foot, 0.5))
    job = Job(problem)
    assert job.options["precision"] == "single"
    single = job.run()
    double = Job(problem, options={"precision": "double"}).run()
    assert "single precision" in single.solver["linear_solver"]
    assert "single" not in double.solver["linear_solver"]
    for s, d in zip(single.steps, double.steps):
        assert s.summary["newton_iterations"] == d.summary["newton_iterations"]
        assert np.abs(s.u - d.u).max() < 1e-9 * np.abs(d.u).max()
    # the penalty chain keeps double precision (its bone penalty is ill-conditioned)
    penalty = compile(dataclasses.replace(_gait(foot, 0.5), rigid_bones="penalty"))
    assert Job(penalty).options["precision"] == "double"


def test_with_materials_copies_reuse_the_symbolic_analysis(foot):
    """Identification and studies solve one compiled pattern many times with other
    materials: the copies share the linear solver, so only the first solve analyses."""
    base = compile(_gait(foot, 0.5))
    first = Job(base).run()
    assert first.solver["timings"]["n_analysis"] >= 1
    soft = base.with_materials({"fat": dataclasses.replace(MATERIALS["fat"], mu=0.04)})
    second = Job(soft).run()
    assert second.solver["timings"]["n_analysis"] == 0
    assert second.solver["timings"]["n_factorize"] > 0
    assert np.abs(second.steps[-1].u - first.steps[-1].u).max() > 1e-3  # a different solve
