"""``footfe verify`` exit codes; stress/strain post-processing and VTU export."""

import numpy as np
import pytest
from typer.testing import CliRunner

import felupe as fem
from footfe import materials as mats
from footfe.cli import _load_commands, app
from footfe.mesh import FootMesh
from footfe.solve import TissueBodies, Solver, RampStep
from footfe.solve.results import evaluate, tissue_ids, write_vtu

_load_commands()


def test_verify_quick_passes_and_reports_solver():
    out = CliRunner().invoke(app, ["verify", "--quick", "--json"])
    assert out.exit_code == 0, out.output
    import json

    doc = json.loads(out.stdout)  # the whole-command time line goes to stderr
    assert doc["failed"] == 0 and len(doc["cases"]) == 15
    assert doc["linear_solver"].startswith(("pardiso", "scipy"))


def test_verify_fails_when_tolerance_is_exceeded(monkeypatch):
    import footfe.cli.verify as v

    monkeypatch.setattr(v, "TOL_HOMOGENEOUS", 0.0)
    out = CliRunner().invoke(app, ["verify", "--quick"])
    assert out.exit_code == 1


def test_verify_bad_option():
    out = CliRunner().invoke(app, ["verify", "--quick", "--linear-solver", "mumps"])
    assert out.exit_code == 2 and "mumps" in out.output


def _uniaxial_model(tmp_path=None):
    box = fem.Cube(n=3)
    tissue = np.array(["fat", "skin"] * 4)
    mat = mats.get("toe")
    model = TissueBodies(FootMesh(box.points, box.cells, tissue), {"fat": mat, "skin": mat})
    p = model.mesh.points
    b = {f"{a}0": model.boundary(np.flatnonzero(p[:, i] == 0), i) for i, a in enumerate("xyz")}
    b["x1"] = model.boundary(np.flatnonzero(p[:, 0] == 1), 0)
    Solver(model.field, model.items, b).solve([RampStep("c", {b["x1"]: -0.3}, increments=3)])
    return model, mat


def test_derived_quantities_match_closed_form():
    model, mat = _uniaxial_model()
    res = evaluate(model)
    ex = mats.uniaxial(mat, [0.7])
    s1 = ex.cauchy[0, 0]  # lateral stresses are zero
    c = res.cell
    assert np.allclose(c["cauchy"][:, 0, 0], s1, rtol=1e-7)
    assert np.allclose(c["von_mises"], abs(s1), rtol=1e-7)
    assert np.allclose(c["pressure"], -s1 / 3, rtol=1e-7) and np.allclose(c["i1_third"], s1 / 3, rtol=1e-7)
    assert np.allclose(c["principal"][:, 2], s1, rtol=1e-7) and np.allclose(c["principal"][:, :2], 0, atol=1e-9)
    lat = ex.stretches[0, 1]
    assert np.allclose(c["max_nominal_strain"], lat - 1, rtol=1e-7)
    assert np.allclose(c["log_strain"][:, 2], np.log(0.7), rtol=1e-7)
    assert np.allclose(res.node["von_mises"], abs(s1), rtol=1e-7)


def test_vtu_roundtrip(tmp_path):
    import meshio

    model, _ = _uniaxial_model()
    path = tmp_path / "block.vtu"
    write_vtu(path, model)
    m = meshio.read(path)
    assert m.points.shape == (27, 3) and m.cells[0].type == "hexahedron"
    assert np.allclose(m.point_data["displacement"], model.field[0].values)
    ids = m.cell_data["tissue_id"][0]
    assert set(ids.tolist()) == {0, 1}  # skin 0, fat 1 (footfe.anatomy.TISSUES order)
    assert m.cell_data["cauchy"][0].shape == (8, 9)
    assert tissue_ids(np.array(["bone", "zzz"])).tolist() == [4, 5]
    with pytest.raises(ValueError, match="cannot write"):
        write_vtu(tmp_path / "missing" / "x.vtu", model)
