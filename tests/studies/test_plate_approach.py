"""The travel-controlled start of the force-controlled plate (Plate.approach = "travel")
against the force ramp from zero ("force"): the same converged states per load level
(plate travel, contact force = applied load, peak plantar pressure) to the Newton
tolerance, reached in fewer Newton iterations; argument checks."""

import numpy as np
import pytest
from small_foot import MATERIALS

from footfe.analysis import compile, run
from footfe.model.spec import Plate
from footfe.solve.approach import TravelApproach
from footfe.studies import mri_experiment_model


def _levels(foot, approach, friction, loads):
    model = mri_experiment_model(foot, loads_N=loads, materials=MATERIALS,
                                 plate=Plate(diameter=60.0, friction=friction, approach=approach))
    problem = compile(model)
    res = run(problem, fields=False, rtol_force=1e-10)
    plate = problem.points["plate"]
    return [{"travel": float(r.u[plate, 2]), "iterations": r.summary["newton_iterations"],
             "balance": r.summary["plate_force_balance_rel"],
             "peak": r.summary["contacts"]["plate"]["peak_pressure_MPa"],
             "probe": r.summary["increments"]} for r in res.steps]


@pytest.mark.parametrize("friction, loads", [(0.0, (2.0,)), (0.5, (2.0, 4.0))])
def test_travel_approach_reaches_the_force_path_state_in_fewer_iterations(foot, friction, loads):
    old = _levels(foot, "force", friction, loads)
    new = _levels(foot, "travel", friction, loads)
    for a, b in zip(old, new):
        assert a["balance"] <= 1e-9 and b["balance"] <= 1e-9  # contact force = applied load
        assert b["travel"] == pytest.approx(a["travel"], abs=1e-9)  # mm; travel ~0.1 mm
        assert b["peak"] == pytest.approx(a["peak"], rel=1e-8)
    # the first level: the probe and one force increment instead of the 1/8 ramp
    assert new[0]["iterations"] < 0.6 * old[0]["iterations"]
    assert new[0]["probe"] == 2
    # later levels are force-controlled in both
    for a, b in zip(old[1:], new[1:]):
        assert abs(a["iterations"] - b["iterations"]) <= 1


def test_approach_arguments_are_checked():
    with pytest.raises(ValueError, match="approach"):
        Plate(approach="jump")
    with pytest.raises(ValueError, match="share"):
        TravelApproach(None, None, 0, share=0.0)
    with pytest.raises(ValueError, match="max_travel"):
        TravelApproach(None, None, 0, max_travel=-1.0)


def test_compile_attaches_the_approach_to_the_first_step_only(foot):
    model = mri_experiment_model(foot, loads_N=(2.0, 4.0), materials=MATERIALS, plate=Plate(diameter=60.0))
    problem = compile(model)
    first, second = problem.steps
    assert isinstance(first.approach, TravelApproach) and second.approach is None
    assert first.approach.load is problem.loads["plate"]
    assert first.approach.dof == 3 * problem.points["plate"] + 2
    assert np.isfinite(first.approach.max_travel) and first.approach.max_travel > 0
    old = compile(mri_experiment_model(foot, loads_N=(2.0,), materials=MATERIALS,
                                       plate=Plate(diameter=60.0, approach="force")))
    assert old.steps[0].approach is None


def test_repeated_solves_of_one_problem_reuse_both_analyses(foot):
    """The probe and the force-controlled steps have different dof partitions; a second
    solve of the same problem (identification, studies) analyses neither again and
    reproduces the first."""
    from footfe.solve import pardiso_available

    if not pardiso_available():
        pytest.skip("symbolic analyses are PARDISO's")
    problem = compile(mri_experiment_model(foot, loads_N=(2.0,), materials=MATERIALS, plate=Plate(diameter=60.0)))
    first, second = (run(problem, fields=False) for _ in range(2))
    assert first.solver["timings"]["n_analysis"] == 2
    assert second.solver["timings"]["n_analysis"] == 0
    assert np.array_equal(first.steps[0].u, second.steps[0].u)


def test_no_probe_where_the_start_already_carries_the_load(foot):
    """The 0.01 mm overlap of the flat test block carries ~0.2 N in equilibrium: a
    smaller load is ramped by force from the start, as with approach="force"."""
    from footfe.analysis.job import Job

    loads = (0.05,)
    runs = []
    for approach in ("travel", "force"):
        problem = compile(mri_experiment_model(foot, loads_N=loads, materials=MATERIALS, increments=2,
                                               plate=Plate(diameter=60.0, approach=approach)))
        job = Job(problem)
        job.run()
        runs.append(job.records[0])
    travel, force = runs
    assert travel.summary["newton_iterations"] == force.summary["newton_iterations"]
    assert np.array_equal(travel.u, force.u)
