"""The compile / run seam: with_materials against a fresh compile, fixed penalties, the
result folder round trip, the VTU fields, failed runs, warm starts, early validation."""

import json

import meshio
import numpy as np
import pytest
from seam_models import OGDEN, plate_model

from footfe.analysis import Job, RunResult, SummaryWriter, compile, run
from footfe.materials.models import Ogden
from footfe.model import LoadStep, Plate
from footfe.solve import SolveFailed
from footfe.solve.items import NoContactError

NEW = {"skin": Ogden(mu=0.3, alpha=5.0, D=2.0), "fat": Ogden(mu=0.04, alpha=9.0, D=8.0)}


def _rel(a, b):
    return float(np.abs(a - b).max() / np.abs(b).max())


def test_with_materials_equals_a_fresh_compile_and_keeps_the_penalties(foot):
    pa = compile(plate_model(foot))
    pb = pa.with_materials(NEW)
    assert pb.penalties == pa.penalties
    assert pb.mesh is pa.mesh and pb.contacts is pa.contacts and pb.field is pa.field
    fresh_model = plate_model(foot, materials={**OGDEN, **NEW})
    assert compile(fresh_model).penalties != pa.penalties  # penalties would follow the materials
    fresh = compile(fresh_model, penalties=pa.penalties)
    rb = run(pb, rtol_force=1e-10)
    rf = run(fresh, rtol_force=1e-10)
    for sb, sf in zip(rb.steps, rf.steps):
        assert _rel(sb.u, sf.u) <= 1e-10
        assert _rel(sb.cell["von_mises"][np.isfinite(sf.cell["von_mises"])],
                    sf.cell["von_mises"][np.isfinite(sf.cell["von_mises"])]) <= 1e-8
    # the problems share their items: a second run of the first problem starts afresh
    ra1 = run(pa, rtol_force=1e-10)
    run(pb, rtol_force=1e-10)
    ra2 = run(pa, rtol_force=1e-10)
    assert _rel(ra2.steps[-1].u, ra1.steps[-1].u) <= 1e-12
    assert _rel(ra1.steps[-1].u, rb.steps[-1].u) > 1e-3  # the materials did change the answer


def test_with_materials_refuses_what_it_cannot_swap(foot):
    p = compile(plate_model(foot))
    with pytest.raises(ValueError, match="no deformable tissue"):
        p.with_materials({"muscle": Ogden(mu=0.1, alpha=5.0, D=2.0)})
    with pytest.raises(ValueError, match="deformable"):
        p.with_materials({"skin": "bone"})


def test_saved_result_loads_with_the_same_fields(foot, tmp_path):
    live = run(plate_model(foot), out_dir=tmp_path, prefix="mri")
    back = RunResult.load(tmp_path)
    assert back.status == "completed" and [s.name for s in back.steps] == ["2N", "4N"]
    for a, b in zip(live.steps, back.steps):
        assert np.array_equal(a.u, b.u)
        assert set(a.cell) == set(b.cell) >= {"cauchy", "von_mises", "i1_third", "pressure", "principal",
                                               "nominal_strain", "max_nominal_strain"}
        for k in a.cell:
            assert np.array_equal(a.cell[k], b.cell[k], equal_nan=True)
        assert set(a.contacts) == {"plate", "cast"}
        for c in a.contacts:
            for f in ("nodes", "pressure", "shear", "force"):
                assert np.array_equal(getattr(a.contacts[c], f), getattr(b.contacts[c], f))
        assert a.summary == json.loads(json.dumps(b.summary))
    # the study's hydrostatic measure and its negative are named apart and differ in sign
    c = live.steps[-1].cell
    ok = np.isfinite(c["i1_third"])
    assert np.allclose(c["i1_third"][ok], np.trace(c["cauchy"][ok], axis1=1, axis2=2) / 3)
    assert np.array_equal(c["pressure"][ok], -c["i1_third"][ok])
    # the plate carries the applied force, as its contact fields say too
    assert live.steps[-1].contacts["plate"].force[:, 2].sum() == pytest.approx(4.0, rel=1e-5)


def test_vtu_has_contact_pressure_tissue_names_and_no_nan(foot, tmp_path):
    res = run(plate_model(foot), out_dir=tmp_path, prefix="mri")
    vtus = sorted(tmp_path.glob("mri_*.vtu"))
    assert len(vtus) == 2
    m = meshio.read(vtus[-1])
    p = m.point_data["contact_pressure"]
    nodes = res.steps[-1].contacts["plate"].nodes
    assert np.allclose(p[nodes], res.steps[-1].contacts["plate"].pressure + m.point_data["contact_pressure:cast"][nodes])
    assert p.max() > 0 and "contact_shear" in m.point_data
    for k, v in m.cell_data.items():
        assert np.all(np.isfinite(v[0])), k
    assert {"tissue:skin", "tissue:fat", "tissue:bone"} <= set(m.field_data)
    ids = m.cell_data["tissue_id"][0]
    assert np.all(m.cell_data["rigid"][0][ids == int(m.field_data["tissue:bone"][0])] == 1)


def test_failed_run_leaves_a_summary_marked_failed(foot, tmp_path):
    (tmp_path / "results.npz").write_bytes(b"stale")  # an earlier run's arrays must not look current
    with pytest.raises(SolveFailed):
        Job(compile(plate_model(foot)), [SummaryWriter(tmp_path)], options={"max_iter": 1, "max_cutbacks": 0}).run()
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["status"] == "failed" and "failed at fraction 0" in s["info"]["reason"]
    assert s["info"]["converged_steps"] == []
    assert not (tmp_path / "results.npz").exists()


def test_a_plate_beside_the_foot_is_refused_when_compiling(foot):
    model = plate_model(foot, loads=(1.0,))
    model.contacts[0] = Plate(diameter=5.0, centre_xy=(200.0, 0.0))
    with pytest.raises(NoContactError, match="none of the"):
        compile(model)


def test_warm_start_reaches_the_same_state_in_fewer_iterations(foot):
    pa = compile(plate_model(foot))
    ra = run(pa, rtol_force=1e-10)
    pb = pa.with_materials({"fat": Ogden(mu=0.052, alpha=8.0, D=8.0)})
    cold = run(pb, rtol_force=1e-10)
    warm = run(pb, rtol_force=1e-10, warm_start=ra)
    assert _rel(warm.steps[-1].u, cold.steps[-1].u) <= 1e-8
    it = lambda r: sum(s.summary["newton_iterations"] for s in r.steps)  # noqa: E731
    assert it(warm) < it(cold)


def test_bad_load_input_fails_before_any_meshing(monkeypatch):
    import footfe.studies.scenarios as sc

    def no_meshing(*a, **k):
        raise AssertionError("the phantom was meshed before the input was checked")

    monkeypatch.setattr(sc, "default_mesh", no_meshing)
    with pytest.raises(ValueError, match="loads_N"):
        sc.mri_experiment(None, loads_N=(-75.0,))
    with pytest.raises(ValueError, match="increments"):
        sc.mri_experiment(None, increments=0)
    with pytest.raises(ValueError, match="unknown joint 'MTP9'"):
        sc.gait_instant(None, joint_angles={"MTP9": 0.3})
    with pytest.raises(ValueError, match="90 degrees"):
        sc.gait_instant(None, joint_angles={"MTP2": 3.0})
    with pytest.raises(ValueError, match="grf_N"):
        sc.gait_instant(None, grf_N=(0.0, 0.0, -485.0))
    with pytest.raises(ValueError, match="positive number of N"):
        LoadStep("x", plate_force=float("nan"))


def test_a_bone_with_no_node_of_its_own_moves_with_its_neighbour():
    """chain_bones: shared nodes go with the metatarsal; a phalanx whose nodes are all
    shared (a coarse mesh: PH1 at 7 mm) is no body of the chain and has no joint."""
    from footfe.analysis.geometry import chain_bones

    got = chain_bones({"PH1": np.array([3, 4]), "MT1": np.array([1, 2, 3, 4]), "PH2": np.array([5, 6, 2])}, 8)
    assert sorted(got) == ["MT1", "PH2"]
    np.testing.assert_array_equal(got["MT1"], [1, 2, 3, 4])
    np.testing.assert_array_equal(got["PH2"], [5, 6])


@pytest.mark.slow
def test_coarse_phantom_without_a_phalanx_of_its_own_compiles_and_solves():
    from footfe.analysis import compile as compile_model
    from footfe.studies.scenarios import default_mesh, gait_instant_model

    mesh = default_mesh(element_size=7.0)  # PH1's nodes all lie on MT1 at this size
    problem = compile_model(gait_instant_model(mesh, (11, 13, 485), joint_angles={"TMT2": 0.02}))
    assert any(n.startswith("PH1: every node is shared") for n in problem.notes)
    with pytest.raises(ValueError, match="joint 'MTP1': its bone PH1 has no node of its own"):
        compile_model(gait_instant_model(mesh, (11, 13, 485), joint_angles={"MTP1": 0.02}))
    from footfe.analysis import FieldCollector

    res = Job(problem, [FieldCollector()]).run()
    assert res.status == "completed"
    f = res.steps[-1].contacts["floor"].force.sum(axis=0)
    np.testing.assert_allclose(f[2], 485.0, rtol=1e-4)  # to the Newton force tolerance


def test_threads_option_repeats_a_solve_to_the_bit_and_is_checked():
    """``threads=1``: the BLAS / PARDISO pools at one thread, so the same solve gives the same
    bits (what makes the bone-config search executor-independent); a bad count is refused."""
    import numpy as np
    import pytest

    from footfe.analysis import FieldCollector, Job, compile
    from footfe.model.examples import plate_block_model

    problem = compile(plate_block_model())
    runs = [Job(problem, [FieldCollector()], options={"threads": 1}).run() for _ in range(2)]
    assert np.array_equal(runs[0].steps[-1].u, runs[1].steps[-1].u)
    assert runs[0].solver["options"]["threads"] == 1
    with pytest.raises(ValueError, match="threads must be a positive whole number"):
        Job(problem, [FieldCollector()], options={"threads": 0}).run()
