"""The moment-controlled foot on a frictional foam mat (Table 4.5's variant; small block
foot, mm, N, N mm): it continues from its angle-held solve's whole solver state, so the
release starts in balance with the friction anchors in place, converges, and the joints
carry the barefoot moments (the chain's own joint moments, not the applied loads)."""

import numpy as np
import pytest
from small_foot import MATERIALS, small_foot

from footfe.analysis import ContinueFrom, Job, WarmStart, compile
from footfe.materials.models import Hyperfoam
from footfe.model import Floor, FoamMat
from footfe.studies.cases import MOMENTS_SUFFIX, ModelCase, compare_cases, solve_model_case, with_joint_moments
from footfe.studies.interventions import intervention_cases

MATS = dict(MATERIALS, mat=Hyperfoam(mu=0.5, alpha=4.0, beta=0.05))
GRF = (0.3, 0.4, 6.0)  # a horizontal GRF the mat's friction must carry
ANGLES = {"TMT2": np.radians(-1.0), "MTP2": np.radians(1.0)}


def _models():
    return intervention_cases(small_foot(), grf_N=GRF, joint_angles=ANGLES, materials=MATS, increments=2,
                              mat=FoamMat(thickness=4.0, layers=2, margin=2.0, friction=0.5),
                              floor=Floor(friction=0.5))


@pytest.fixture(scope="module")
def comparison():
    cases = _models()
    return compare_cases({"barefoot": cases["barefoot"], "flat_mat": cases["flat_mat"]},
                         moment_controlled=("flat_mat",))


def test_moment_case_on_the_frictional_mat_holds_the_barefoot_moments(comparison):
    bare = comparison.case("barefoot")["joints"]
    held = comparison.case("flat_mat")["joints"]
    free = comparison.case("flat_mat" + MOMENTS_SUFFIX)["joints"]
    big = max(abs(m) for m in bare["moment_Nmm"].values())
    for j, m in bare["moment_Nmm"].items():
        # the chain's joint moment (its bones' share of the tissue forces) equals the prescribed one
        assert free["moment_Nmm"][j] == pytest.approx(m, abs=1e-5 * big), j
    # the mat's held angles need other moments, so the released joints turn
    assert max(abs(held["moment_Nmm"][j] - bare["moment_Nmm"][j]) for j in bare["moment_Nmm"]) > 1e-3 * big
    assert max(abs(free["angle_rad"][j] - held["angle_rad"][j]) for j in bare["angle_rad"]) > np.radians(0.01)


def test_moment_case_on_the_frictional_mat_carries_the_grf(comparison):
    free = comparison.case("flat_mat" + MOMENTS_SUFFIX)
    # the applied GRF in the model's axes (medio-lateral and antero-posterior swap there)
    assert sorted(np.abs(free["grf_N"])) == pytest.approx(sorted(np.abs(GRF)))
    assert np.allclose(free["plantar_pressure"]["contact_force_N"], free["grf_N"], atol=1e-6 * GRF[2])
    assert "solver_state" not in free and "solver_state" not in comparison.case("flat_mat")


def test_the_held_state_starts_the_release_in_balance_displacements_alone_do_not():
    # released to the moments that held the angles: nothing should move. From the held
    # solve's state the release starts at 1e-3 N out of balance (6 N GRF; measured: the
    # contact re-picks its slaves' triangles at the converged state) and converges in 3 + 3
    # iterations; from its displacements alone the friction anchors are lost, the held
    # step starts ~100 N out of balance and needs 4 + 6 Newton iterations again
    mat = _models()["flat_mat"]
    held = solve_model_case(ModelCase("held", mat, keep_state=True, keep_displacements=True))
    own = held["joints"]["moment_Nmm"]
    model = with_joint_moments(mat, own, start=own)
    options = {"extrapolate": False}
    cont = Job(compile(model), [ContinueFrom(held["solver_state"], 1)], options=options).run()
    assert [s.name for s in cont.steps] == [model.steps[-1].name]
    warm = Job(compile(model), [WarmStart(held["displacements_mm"] + [None])], options=options).run()
    n_cont = cont.steps[-1].summary["newton_iterations"]
    n_warm = sum(s.summary["newton_iterations"] for s in warm.steps)
    assert n_cont < n_warm
    ang = cont.steps[-1].summary["joint_angle_rad"]
    for j, a in held["joints"]["angle_rad"].items():
        assert ang[j] == pytest.approx(a, abs=2e-4), j  # measured 4e-5 rad (0.002 deg)
        assert cont.steps[-1].summary["joint_moment_Nmm"][j] == pytest.approx(own[j], rel=1e-6)


def test_continue_from_checks_the_state_against_the_problem():
    mat = _models()["flat_mat"]
    held = solve_model_case(ModelCase("held", mat, keep_state=True))
    with pytest.raises(ValueError, match="leave none"):
        Job(compile(mat), [ContinueFrom(held["solver_state"], 1)]).run()
    bare = _models()["barefoot"]  # the floor's contact has a state, the mat's too: other unknowns
    with pytest.raises(ValueError, match="unknowns|internal state"):
        Job(compile(with_joint_moments(bare, {"TMT2": 0.0}, start={"TMT2": 0.0})),
            [ContinueFrom(held["solver_state"], 1)]).run()


def test_posture_rows_are_the_cases_joint_angles_and_moments(comparison):
    head, rows = comparison.posture_rows()
    post = comparison.posture()
    assert len(head) == 3 + 3 * (len(comparison.names) - 1)
    assert [r[0] for r in rows] == list(post["barefoot"])
    name = "flat_mat" + MOMENTS_SUFFIX
    i = comparison.names.index(name)
    for r in rows:
        a0, m0 = post["barefoot"][r[0]]
        a, m = post[name][r[0]]
        assert r[1:3] == [a0, m0]
        assert r[3 * i:3 * i + 3] == [a, pytest.approx(a - a0), m]
    assert all(f"{r[0]} |" in comparison.posture_table() for r in rows)


def test_a_failed_moment_case_is_named_by_its_place_among_all_cases(monkeypatch):
    # the moment cases run in a second round on the executor: a failure there names the
    # moment case, not the case at the same place in the first round (the base)
    import footfe.studies.cases as cases_module
    from footfe.analysis.executor import TaskFailed

    def fake(task):
        if task.name.endswith(MOMENTS_SUFFIX):
            raise RuntimeError("no convergence")
        return {"joints": {"moment_Nmm": {"TMT2": -1.0}, "angle_rad": {"TMT2": 0.0}}, "solver_state": {}}

    monkeypatch.setattr(cases_module, "solve_model_case", fake)
    cases = _models()
    with pytest.raises(TaskFailed) as info:
        compare_cases({"barefoot": cases["barefoot"], "flat_mat": cases["flat_mat"]}, moment_controlled=("flat_mat",))
    assert info.value.index == 2 and "no convergence" in str(info.value.error)
