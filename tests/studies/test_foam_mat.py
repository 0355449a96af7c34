"""The foot on the 12.7 mm-type foam mat (scenario B on a hyperfoam mat) converges for
several increment sizes and both Poron sets, and the mat carries exactly the applied
GRF (the contact force on the skin and the reaction at the mat's bonded bottom)."""

import dataclasses
import re

import numpy as np
import pytest
from small_foot import MATERIALS

from footfe.analysis import Job, compile
from footfe.model import FoamMat
from footfe.model.spec import lateral_y
from footfe.studies import gait_instant_model

SETS = ("poron", "poron_beta3_0.030")  # the printed set and the corrected beta3 = -0.030


def _solve(mesh, material, increments, grf, materials=None, perturb=None, solver=None, **mat):
    model = gait_instant_model(mesh, grf_N=grf, materials=materials, increments=increments,
                               mat=FoamMat(material=material, **mat))
    if solver is not None:
        model = dataclasses.replace(model, solver=solver)
    problem = compile(model)
    if perturb is not None:
        perturb_round_off(problem.linear_solver("auto"), seed=perturb)
    job = Job(problem)
    result = job.run()
    return problem, model, result, job.solver.r


def perturb_round_off(linear, seed, rel=1e-12):
    """Make every solution of ``linear`` (the Job's, cached by the Problem) off by a seeded
    relative ``rel``: the round-off of a threaded factorization (which varies from run to
    run with the load of the machine), made repeatable, so a path that only converges for
    one particular round-off fails here."""
    rng = np.random.default_rng(seed)
    exact = linear.solve

    def solve(b):
        z = exact(b)
        return z * (1.0 + rel * rng.standard_normal(np.shape(z)))

    linear.solve = solve


def _check_conservation(problem, model, result, r, rtol):
    grf = model.steps[0].grf_xyz(lateral_y(model.mesh))
    s = result.steps[0].summary
    assert s["grf_balance_rel"] <= rtol
    contact = problem.contacts["mat"].nodal_forces().sum(axis=0)
    assert np.allclose(contact, grf, atol=rtol * np.linalg.norm(grf))
    # the bonded mat bottom holds the foot up: the force of the floor on the mat there
    # (the residual at those prescribed dofs) is the GRF again
    bottom = problem.boundaries["mat:bottom"].points
    reaction = r[: problem.mesh.n_points * 3].reshape(-1, 3)[bottom].sum(axis=0)
    assert np.allclose(reaction, grf, atol=rtol * np.linalg.norm(grf))


@pytest.mark.parametrize("material", SETS)
def test_small_foot_on_the_mat_converges_for_every_increment_count_and_the_mat_carries_the_grf(foot, material):
    """The regression guard of the mat's defaults: at 30 N (a load where both foam sets
    stay within their Drucker stability limit) 1, 2, 3 and 5 increments converge on the
    defaults, conserve the GRF, leave no skin node sunk into the mat unresisted, and end
    in the same contact: friction and the softening foam make the end state depend on the
    path, so the states are compared on what the path hardly moves. Measured (session 9,
    penalty chain without the border rule): contact area 394.9-396.1 mm^2 (0.3 %),
    midfoot sinking 1.12-1.26 mm (corrected set) and 1.23-1.40 mm (printed set), while
    single nodes differ by up to 0.2 mm and the peak nodal pressure at the block's sharp
    edge by up to 50 %."""
    from footfe.analysis.mat_stability import mat_drucker_state

    runs = {}
    for increments in (1, 2, 3, 5):
        problem, model, result, r = _solve(foot, material, increments, grf=(0.7, 0.8, 30.0),
                                           materials=dict(MATERIALS), thickness=6.0, layers=3, margin=3.0)
        _check_conservation(problem, model, result, r, rtol=1e-5)
        assert mat_drucker_state(problem)["n_unstable"] == 0  # the premise: a stable load
        # the skin really presses into the mat (a soft support: the foot sinks)
        assert problem.contacts["mat"].results.active.sum() > 50
        # the contact's seeded pattern holds every tangent of the solve: one symbolic analysis
        assert result.solver["timings"]["n_analysis"] == 1
        s = result.steps[0].summary
        runs[increments] = (s["contacts"]["mat"]["contact_area_mm2"], result.steps[0].u[problem.points["midfoot"], 2])
        unresisted, fresh = _unresisted_after_reselection(problem)
        assert unresisted.size == 0
    area, sink = (np.array([v[k] for v in runs.values()]) for k in (0, 1))
    assert np.all(sink < -1.0)  # mm
    assert np.ptp(area) <= 0.01 * area.mean()
    assert np.ptp(sink) <= 0.25


#: Where each Poron set loses Drucker stability in uniaxial compression (session 9,
#: docs/solve.md: ``drucker_check`` of the printed and the corrected set).
UNIAXIAL_LIMIT_PERCENT = {"poron": 41, "poron_beta3_0.030": 51}


@pytest.mark.parametrize("material", SETS)
@pytest.mark.parametrize("increments", [3, pytest.param(5, marks=pytest.mark.slow)])
def test_small_foot_at_60_N_past_the_foam_limit_converges_or_says_why(foot, material, increments):
    """60 N on the 6 mm mat is past both Poron sets' Drucker stability limit (session 9:
    the printed set's 3-increment state has 64 of 495 mat cells past it, volume ratio
    down to 0.02; the corrected set's 5-increment state 27 points, 0.14). Such a load
    need not converge (a limit point of the force-controlled path, docs/solve.md), but
    the solve must end one of two ways: converged with the GRF carried by the mat, or a
    ``SolveFailed`` that names the foam and its stability limit. Every linear solution
    is off by a seeded relative 1e-12 (a path that converges only for one round-off
    fails the same way). On the defaults (a failure costs 7 increments of 50 Newton
    iterations: ~70 s CPU, so the fifths are in the slow set)."""
    from footfe.analysis.mat_stability import mat_drucker_state
    from footfe.solve import SolveFailed

    try:
        problem, model, result, r = _solve(foot, material, increments, grf=(1.4, 1.6, 60.0), materials=dict(MATERIALS),
                                           perturb=1, thickness=6.0, layers=3, margin=3.0)
    except SolveFailed as exc:
        limit = UNIAXIAL_LIMIT_PERCENT[material]
        assert re.search(rf"the mat's foam '{re.escape(material)}' is past its Drucker stability limit "
                         rf"\(it loses stability at {limit}% uniaxial compression\) at \d+ of \d+ integration points",
                         str(exc)), str(exc)
        return
    _check_conservation(problem, model, result, r, rtol=1e-5)
    assert mat_drucker_state(problem)["n_unstable"] > 0  # the premise: this load is past the limit


@pytest.mark.parametrize("material", SETS)
def test_mat_drucker_state_under_confined_compression(foot, material):
    """The mat's Drucker state at a uniform confined compression (stretches 1, 1, l in
    every mat cell): the volume ratio is l exactly, and every point is unstable exactly
    where a central finite difference of the Kirchhoff stress in the log strains (not the
    closed-form tangent the check uses) has a negative eigenvalue."""
    from footfe.analysis.mat_stability import instability_note, mat_drucker_state
    from footfe.materials import kirchhoff_stress

    problem = compile(gait_instant_model(foot, grf_N=(0.7, 0.8, 30.0), materials=dict(MATERIALS),
                                         mat=FoamMat(material=material, thickness=6.0, layers=3, margin=3.0)))
    mat = problem.materials["mat"]

    def fd_stable(l, h=1e-6):
        lam, D = np.array([1.0, 1.0, l]), np.empty((3, 3))
        for j in range(3):
            d = np.zeros(3)
            d[j] = h
            D[:, j] = (kirchhoff_stress(mat, lam * np.exp(d)) - kirchhoff_stress(mat, lam * np.exp(-d))) / (2 * h)
        return np.linalg.eigvalsh(0.5 * (D + D.T))[0] > 0

    field = problem.bodies.field[0]
    z = problem.mesh.points[:, 2]
    assert mat_drucker_state(problem)["n_unstable"] == 0 and instability_note(problem) == ""
    seen = set()
    for l in (0.9, 0.7, 0.55, 0.45, 0.35, 0.2):
        field.values[:] = 0.0
        field.values[:, 2] = (l - 1.0) * (z - z.min())
        state = mat_drucker_state(problem)
        assert state["min_J"] == pytest.approx(l, rel=1e-10)
        assert state["n_unstable"] == (0 if fd_stable(l) else state["n_points"])
        assert (instability_note(problem) != "") == (not fd_stable(l))
        seen.add(fd_stable(l))
    assert seen == {True, False}  # both sides of the limit were checked


@pytest.fixture(scope="module")
def phantom4():
    from footfe.studies.scenarios import default_mesh

    return default_mesh(element_size=4.0)


@pytest.mark.slow
@pytest.mark.parametrize("material", SETS)
@pytest.mark.parametrize("increments", [3, 5])
@pytest.mark.parametrize("seed", [None, 1])
def test_phantom_on_the_mat_converges_on_the_default_settings(phantom4, material, increments, seed):
    """The product case: the 4 mm phantom (~4k cells) at the study's GRF on the 12.7 mm
    mat, both Poron sets, first increment 1/3 and 1/5, with and without perturbed
    round-off, converges on the defaults (eliminated bones, the border rule) and the mat
    carries the GRF (contact force on the skin and the reaction
    at the mat's bonded bottom)."""
    problem, model, result, r = _solve(phantom4, material, increments, grf=(11.0, 13.0, 485.0), perturb=seed)
    _check_conservation(problem, model, result, r, rtol=1e-5)
    assert model.rigid_method() == "eliminate" and model.contacts[0].border_rule


def test_every_model_on_a_mat_gets_the_newton_step_cap(foot):
    """The cap is the Job's, not one scenario's: a model built by hand gets it too (the
    travel probe's mat its own set), a model on the rigid floor does not, and the model's
    own solver options win."""
    from footfe.analysis.job import FOAM_MAT_OPTIONS, FOAM_MAT_TRAVEL_OPTIONS

    on_mat = gait_instant_model(foot, grf_N=(0.7, 0.8, 30.0), materials=dict(MATERIALS), mat=FoamMat(thickness=6.0))
    by_hand = dataclasses.replace(on_mat, solver={})
    floor = gait_instant_model(foot, grf_N=(0.7, 0.8, 30.0), materials=dict(MATERIALS))
    own = dataclasses.replace(on_mat, solver={"max_step": 3.0})
    assert Job(compile(by_hand)).options["max_step"] == FOAM_MAT_OPTIONS["max_step"]
    # the cap at first touch only (session 10); the travel probe's mat keeps it everywhere
    assert Job(compile(by_hand)).options["cap_first_increment_only"] is True
    assert "max_step" not in Job(compile(floor)).options
    # the travel probe's mat gets its own set (no predictor, 0.5 mm); the floor neither
    travel = dataclasses.replace(by_hand, contacts=[FoamMat(thickness=6.0, approach="travel")])
    assert {k: Job(compile(travel)).options[k] for k in FOAM_MAT_TRAVEL_OPTIONS} == FOAM_MAT_TRAVEL_OPTIONS
    assert "extrapolate" not in Job(compile(by_hand)).options and "extrapolate" not in Job(compile(floor)).options
    assert "cap_first_increment_only" not in Job(compile(travel)).options
    assert Job(compile(own)).options["max_step"] == 3.0


@pytest.mark.parametrize("material", SETS)
def test_travel_approach_on_the_mat_reaches_the_force_path_state(foot, material):
    """``FoamMat.approach="travel"`` (opt-in: the midfoot pressed down by a prescribed
    travel, then the rest of the GRF as force) ends where the force ramp from zero ends:
    on the small foot at 30 N the paths differ too little for friction to tell them apart
    (measured: midfoot height 3e-6 / 8e-6 mm, peak nodal pressure 1e-5 / 8e-4 apart with
    the printed / corrected set), so the travel path's state is checked against the force
    path's, not only against the GRF. Both with the travel set's solver options, as
    measured. With the bones eliminated (the default since) the printed set's peaks are
    2.6e-3 apart (the corrected set's 7.8e-4; midfoot heights 4e-5 / 9e-6 mm): beyond its ~40 % Drucker limit the printed
    foam is sensitive to the path, so its bound is 5e-3. With the border rule (the default
    since session 10: nodes over a fold of the mat touch it) the corrected set's two paths
    end 2.7e-3 mm apart in midfoot height (0.24 % of its 1.12 mm sinking; 8.6e-6 mm
    without the rule) and 2.0e-3 apart in peak: more nodes touch, and friction tells the
    paths apart, so both bounds are 5e-3 (mm and relative)."""
    from footfe.analysis.job import FOAM_MAT_TRAVEL_OPTIONS

    kw = dict(grf=(0.7, 0.8, 30.0), materials=dict(MATERIALS), thickness=6.0, layers=3, margin=3.0,
              solver=dict(FOAM_MAT_TRAVEL_OPTIONS, cap_first_increment_only=False))  # the travel Job's cap
    runs = {a: _solve(foot, material, 3, approach=a, **kw) for a in ("force", "travel")}
    for problem, model, result, r in runs.values():
        _check_conservation(problem, model, result, r, rtol=1e-5)
    (pf, _, rf, _), (pt, _, rt, _) = runs["force"], runs["travel"]
    assert pt.steps[0].approach is not None and pf.steps[0].approach is None
    assert pt.steps[0].approach.max_travel == pytest.approx(0.25 * 6.0)
    mid = pf.points["midfoot"]
    assert rf.steps[0].u[mid, 2] < -0.5  # the foot sinks into the mat (mm)
    assert rt.steps[0].u[mid, 2] == pytest.approx(rf.steps[0].u[mid, 2], abs=5e-3)
    peak = [r.steps[0].summary["contacts"]["mat"]["peak_pressure_MPa"] for r in (rf, rt)]
    assert peak[1] == pytest.approx(peak[0], rel=5e-3)


def test_mat_approach_is_checked():
    with pytest.raises(ValueError, match="approach"):
        FoamMat(approach="drop")


def _unresisted_after_reselection(problem):
    """Skin nodes that a selection made afresh at the accepted state finds touching the mat
    but that carried no contact force in it (sunk in unresisted), and all fresh-active ones."""
    contact = problem.contacts["mat"]
    held = contact.nodal_forces()
    carried = np.linalg.norm(held, axis=1) > 0
    contact.restore(contact.checkpoint())  # new state variables: the next evaluation selects afresh
    contact.gaps()
    fresh = contact.results.active.copy()
    return np.flatnonzero(fresh & ~carried), fresh


def test_converged_increment_on_the_mat_leaves_no_node_sunk_in_unresisted():
    """Issue 11/12 (session 9): on the 8 mm phantom on the printed mat (default gait instant)
    two skin nodes were held ineligible for the whole last increment -- their closest
    point on the faceted mat lay on an inner edge (a fold), which was taken for the mat's
    border -- and sank into the mat unresisted: a selection made afresh at the accepted
    state found them active (352 N out of balance). With the border rule
    (``FoamMat(border_rule=True)``, the default since session 10) only the border of the
    master surface excludes a node: every node a fresh selection finds touching carries
    force (with ``border_rule=False`` this test fails, 2 nodes)."""
    from footfe.studies.scenarios import default_mesh

    problem, model, result, r = _solve(default_mesh(element_size=8.0), "poron", 5, grf=(11.0, 13.0, 485.0))
    _check_conservation(problem, model, result, r, rtol=1e-5)
    unresisted, fresh = _unresisted_after_reselection(problem)
    assert fresh.sum() > 20 and unresisted.size == 0


def test_reselecting_mat_contact_converges_and_leaves_no_node_unresisted(foot):
    """``FoamMat(reselect=True)`` (opt-in): Newton re-selects the contact before
    accepting (at least once here: a change that broke the balance), and the accepted
    state conserves the GRF with every node a fresh selection finds touching carrying
    force."""
    problem, model, result, r = _solve(foot, "poron_beta3_0.030", 1, grf=(0.7, 0.8, 30.0), materials=dict(MATERIALS),
                                       thickness=6.0, layers=3, margin=3.0, reselect=True)
    _check_conservation(problem, model, result, r, rtol=1e-5)
    assert result.solver["timings"].get("reselections", 0) >= 1
    unresisted, fresh = _unresisted_after_reselection(problem)
    assert fresh.sum() > 50 and unresisted.size == 0
