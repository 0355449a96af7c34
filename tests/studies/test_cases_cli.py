"""``footfe interventions`` and the interventions stage: options checked before any work,
and the stage on a very coarse phantom (barefoot vs the flat mat) writes Table 4.5 whose
supports carry the GRF."""

import json

import pytest
from typer.testing import CliRunner

from footfe.cli import _load_commands, app


@pytest.mark.parametrize("args, msg", [
    (["--cases", "flat_mat,shoe"], "--cases: shoe is not a case; cases are flat_mat, metatarsal_pad"),
    (["--cases", "flat_mat,flat_mat"], "--cases: each case at most once"),
    (["--cases", " , "], "--cases: name at least one case"),
    (["--grf", "1,2"], "--grf: got 2 value(s)"),
    (["--grf", "1,2,-3"], "--grf: the vertical force (third value) must be > 0 N"),
    (["--mat", "cork"], "--mat must be one of poron, poron_beta3_0.030"),
    (["--plug-under", "MTH6"], "--plug-under must be one of MTH1"),
    (["--executor", "local"], "--executor local: executor must be one of serial, processes, dask"),
    (["--executor", "processes", "--workers", "0"], "workers must be a positive whole number"),
    (["--element-size", "-1"], "--element-size must be a positive number"),
])
def test_command_checks_options_before_any_work(args, msg, tmp_path):
    _load_commands()
    res = CliRunner().invoke(app, ["interventions", *args, "--out", str(tmp_path / "o")])
    assert res.exit_code == 2, res.output
    assert res.stderr.strip().count("\n") == 0 and "Traceback" not in res.stderr
    assert msg in res.stderr and res.stderr.startswith("footfe interventions:")
    assert not (tmp_path / "o").exists()


def test_the_study_stage_compares_barefoot_and_the_mat(tmp_path):
    """The registered stage on a very coarse phantom (3 mm voxels, 9 mm cells): barefoot
    on the floor and the flat mat, each support carrying the GRF."""
    from footfe.studies.pipeline import STAGES, Registry, run_pipeline
    from footfe.studies.stages import REPORT_TITLES  # noqa: F401  (registers the stages)
    from footfe.studies.studyfile import default_text, study_from_text

    reg = Registry()
    for key in ("subject", "interventions"):
        st = STAGES[key]
        reg.register(key, st.title, tables=st.tables, needs=st.needs, version=st.version)(st.fn)
    over = {"subject": {"spacing": [3.0, 3.0, 3.0]}, "mesh": {"element_size": 9.0},
            "interventions": {"enabled": True, "cases": "flat_mat"}}
    cfg = study_from_text(default_text(over), tmp_path)
    r = run_pipeline(cfg, tmp_path, registry=reg)
    assert r.records["interventions"]["status"] == "done"
    folder = tmp_path / "stages" / "interventions"
    rows = (folder / "interventions.csv").read_text().splitlines()
    assert rows[0].startswith("variable,unit,barefoot,location,flat_mat,flat_mat: change %")
    assert any(x.startswith("peak plantar pressure,") for x in rows)
    assert any(x.startswith("skin von Mises under the pressure peak,") for x in rows)
    doc = json.loads((folder / "interventions.json").read_text())
    assert [c["case"] for c in doc["cases"]] == ["barefoot", "flat_mat"]
    assert [c["plantar_pressure"]["contact"] for c in doc["cases"]] == ["floor", "mat"]
    assert max(doc["load_balance_rel"].values()) < 1e-4
    out = r.outputs["interventions"]["peak_pressure_change_pct"]["flat_mat"]
    assert out == pytest.approx(doc["change_pct"]["flat_mat"]["peak plantar pressure"])
