"""The material sensitivity study on the small foot: executors agree to round-off, the exact
elasticities agree with finite differences of complete solves to first order, the tables
read what the cases hold, and the command checks its options before any work."""

import dataclasses
import json
import math

import numpy as np
import pytest
from small_foot import small_foot
from typer.testing import CliRunner

from footfe.analysis import Job, compile
from footfe.cli import _load_commands, app
from footfe.materials.models import Ogden, Rigid
from footfe.model import Cast, LoadStep, Model, Plate
from footfe.studies.sensitivity import scaled_material, sensitivity, study_cases
from footfe.studies.sensitivity_result import PRESSURE, SensitivityStudy

TOL = dict(rtol_force=1e-12, atol_force=1e-13)
TISSUES = ("skin", "fat")
OGDEN = {"skin": Ogden(mu=0.2, alpha=6.0, D=2.0), "fat": Ogden(mu=0.05, alpha=8.0, D=8.0), "bone": Rigid()}


_load_commands()


@pytest.fixture(scope="module")
def model():
    """The small foot pressed by 3 N between a frictionless plate and the dorsal cast."""
    return Model(mesh=small_foot(), materials=dict(OGDEN), contacts=[Plate(diameter=60.0), Cast()],
                 midfoot="fixed", bones="poses", steps=[LoadStep("3N", plate_force=3.0, increments=2, grow=True)])


@pytest.fixture(scope="module")
def serial(model):
    return sensitivity(model, tissues=TISSUES, options=TOL, scenario="small foot")


def test_cases_and_scaling():
    assert [c.name for c in study_cases(("skin",), 1.2)] == ["base", "skin +20 %"]
    m = scaled_material(OGDEN["fat"], 1.1)
    assert m.mu == pytest.approx((0.055,)) and m.alpha == pytest.approx((8.8,)) and m.D == OGDEN["fat"].D
    with pytest.raises(ValueError, match="not 1"):
        study_cases(factor=1.0)


def test_processes_give_the_serial_results_to_round_off(model, serial):
    par = sensitivity(model, tissues=TISSUES, options=TOL, executor="processes", workers=2)
    assert [c["case"] for c in par.cases] == [c["case"] for c in serial.cases]
    for c in serial.cases:
        for var in serial.variables():
            a, b = serial.value(c["case"], var), par.value(c["case"], var)
            assert b == pytest.approx(a, rel=1e-9, abs=1e-14), (c["case"], var)
            assert serial.entry(c["case"], var)[1] == par.entry(c["case"], var)[1]


def test_a_case_is_the_solve_of_its_materials(model, serial):
    """A case's numbers are those of compiling and solving the model with its materials
    from scratch (no warm start, no shared Problem), to the solver tolerance."""
    mats = dict(model.materials)
    mats["fat"] = scaled_material(mats["fat"], 1.1)
    base = compile(model)
    res = Job(base.with_materials({"fat": mats["fat"]}), options=TOL).run()
    travel = float(res.steps[-1].u[base.points["plate"], 2])
    assert serial.value("fat +10 %", "reference_travel_mm") == pytest.approx(travel, rel=1e-8)
    # stiffer tissue under the same plate force: the plate travels less
    assert abs(travel) < abs(serial.value("base", "reference_travel_mm"))


def test_with_friction_a_case_follows_the_base_path_from_zero(model):
    """With friction the converged state depends on the load path (stick anchors): by
    default a case is then solved from zero like the base case, not warm-started, and
    equals a fresh solve of its materials."""
    fric = dataclasses.replace(model, contacts=[Plate(diameter=60.0, friction=0.5), Cast()])
    st = sensitivity(fric, tissues=("fat",), exact=False, options=TOL)
    base = compile(fric)
    res = Job(base.with_materials({"fat": scaled_material(OGDEN["fat"], 1.1)}), options=TOL).run()
    assert st.value("fat +10 %", "reference_travel_mm") == pytest.approx(
        float(res.steps[-1].u[base.points["plate"], 2]), rel=1e-8)


def test_exact_elasticities_agree_with_finite_differences_to_first_order(model, serial):
    """The one-sided log difference of a case differs from the exact elasticity by
    O(ln factor): at x1.1 within 3 % of the elasticity, and ten times closer at x1.01."""
    fine = sensitivity(model, tissues=TISSUES, factor=1.01, options=TOL)
    coarse_err = {(r["output"], r["case"]): r for r in serial.check()}
    assert len(coarse_err) == 6
    for r in fine.check():
        c = coarse_err[(r["output"], r["case"].replace("+1 %", "+10 %"))]
        assert abs(c["difference"]) <= 0.03 * abs(c["exact"]), c
        assert abs(r["difference"]) <= 0.003 * abs(r["exact"]), r
        assert abs(r["exact"] - c["exact"]) < 1e-12  # the same base case
        ratio = abs(c["difference"]) / max(abs(r["difference"]), 1e-12)
        assert 5 < ratio < 20, (r, c)  # first order: error ~ ln(factor)


def test_tables_json_and_plot(serial, tmp_path):
    names = [c["case"] for c in serial.cases]
    assert names == ["base", "skin +10 %", "fat +10 %", "all +10 %"]
    var = serial.variables()
    assert "von_mises | plantar skin" in var and "max_principal_nominal_strain | fat pad" in var and PRESSURE in var
    b, v = serial.value("base", PRESSURE), serial.value("skin +10 %", PRESSURE)
    assert serial.change("skin +10 %", PRESSURE) == pytest.approx(100 * (v - b) / b)
    # -I1/3 is the negative of I1/3 in the same cell, in every case
    for n in names:
        assert serial.value(n, "hydrostatic_pressure | fat pad") == pytest.approx(
            -serial.value(n, "hydrostatic_i1_third | fat pad"))
    table = serial.table()
    assert table.count("\n| ") == len(var) + 1  # header + one row per variable
    assert "| peak plantar pressure | MPa |" in table
    el = serial.elasticity_table()
    assert "skin.mu" in el and "fat +10 %" in el
    fd = {(r["output"], r["parameter"]): r["value"] for r in serial.fd_elasticities()}
    assert fd[(PRESSURE, "skin +10 %")] == pytest.approx(math.log(v / b) / math.log(1.1))
    doc = json.loads(serial.to_json())
    again = SensitivityStudy.from_dict(doc)
    assert again.table() == table and doc["solves"] == 4
    png = serial.plot(tmp_path / "s.png")
    assert png.stat().st_size > 5000


def test_a_tissue_without_mu_alpha_or_missing_is_refused(model):
    with pytest.raises(ValueError, match="no tissue 'muscle'"):
        sensitivity(model, tissues=("skin", "muscle"))
    with pytest.raises(ValueError, match="executor must be one of"):
        sensitivity(model, tissues=TISSUES, executor="threads")


@pytest.mark.parametrize("args, msg", [
    (["--executor", "local"], "--executor local: executor must be one of serial, processes, dask"),
    (["--executor", "processes", "--workers", "0"], "workers must be a positive whole number"),
    (["--scheduler", "tcp://h:8786"], "a scheduler address needs the dask executor"),
    (["--increase", "0"], "--increase must be more than 0"),
    (["--scenario", "walk"], "--scenario must be one of gait-instant, mri-experiment"),
    (["--element-size", "-1"], "--element-size must be a positive number"),
])
def test_command_checks_options_before_any_work(args, msg, tmp_path):
    res = CliRunner().invoke(app, ["sensitivity", *args, "--out", str(tmp_path / "o")])
    assert res.exit_code == 2, res.output
    assert res.stderr.strip().count("\n") == 0 and "Traceback" not in res.stderr
    assert msg in res.stderr and res.stderr.startswith("footfe sensitivity:")
    assert not (tmp_path / "o").exists()


def test_command_refuses_a_file_as_out(tmp_path):
    f = tmp_path / "f.txt"
    f.write_text("x")
    res = CliRunner().invoke(app, ["sensitivity", "--out", str(f)])
    assert res.exit_code == 2 and "is an existing file" in res.stderr


@pytest.mark.slow
def test_command_on_a_coarse_phantom_writes_its_files(tmp_path):
    """The whole command on a very coarse phantom (3 mm voxels, 9 mm cells), the cases on
    two local processes."""
    out = tmp_path / "sens"
    res = CliRunner().invoke(app, ["sensitivity", "--element-size", "9", "--spacing", "3", "--executor", "processes",
                                   "--workers", "2", "--out", str(out)])
    assert res.exit_code == 0, res.output
    doc = json.loads((out / "sensitivity.json").read_text())
    assert doc["solves"] == 5 and doc["executor"] == "processes"
    assert [c["case"] for c in doc["cases"]] == ["base", "skin +10 %", "fat +10 %", "muscle +10 %", "all +10 %"]
    assert {r["case"] for r in doc["check"]} == {"skin +10 %", "fat +10 %", "muscle +10 %", "all +10 %"}
    assert (out / "sensitivity.png").is_file() and "| peak plantar pressure |" in (out / "table_4_3.md").read_text()
    assert "Material sensitivity, gait instant" in res.stdout and "total" in res.stdout


def test_the_study_stage_runs_on_the_study_files_executor_and_is_cached(tmp_path):
    """The registered stage on a very coarse phantom, its cases on two local processes (the
    study file's executor), then read back from the cache; the executor is not part of the
    cache key (every executor gives the same results)."""
    from footfe.studies.pipeline import STAGES, Registry, run_pipeline
    from footfe.studies.stages import REPORT_TITLES  # noqa: F401  (registers the stages)
    from footfe.studies.studyfile import default_text, study_from_text

    reg = Registry()
    for key in ("subject", "sensitivity"):
        st = STAGES[key]
        reg.register(key, st.title, tables=st.tables, needs=st.needs, version=st.version)(st.fn)
    over = {"subject": {"spacing": [3.0, 3.0, 3.0]}, "mesh": {"element_size": 9.0},
            "sensitivity": {"enabled": True}, "study": {"executor": "processes", "workers": 2}}
    cfg = study_from_text(default_text(over), tmp_path)
    r = run_pipeline(cfg, tmp_path, registry=reg)
    assert r.records["sensitivity"]["status"] == "done"
    assert r.records["sensitivity"]["provenance"]["executor"] == "processes"
    folder = tmp_path / "stages" / "sensitivity"
    sec = json.loads((folder / "section.json").read_text())
    kinds = [b["kind"] for b in sec["blocks"]]
    assert kinds.count("table") == 2 and "figure" in kinds
    rows = (folder / "sensitivity.csv").read_text().splitlines()
    assert rows[0].startswith("variable,unit,base,location,skin +10 %") and any("peak plantar pressure" in x for x in rows)
    doc = json.loads((folder / "sensitivity.json").read_text())
    assert doc["solves"] == 5 and len(doc["check"]) == 8
    cfg2 = study_from_text(default_text({**over, "study": {"executor": "serial"}}), tmp_path)
    assert run_pipeline(cfg2, tmp_path, registry=reg).records["sensitivity"]["cached"]
