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


@pytest.mark.parametrize("command", ["interventions", "sensitivity"])
def test_angles_file_is_checked_before_any_work(command, tmp_path):
    _load_commands()
    (tmp_path / "text.json").write_text("not json")
    (tmp_path / "other.json").write_text(json.dumps({"joints": ["TMT2"], "angles": [1.0]}))
    (tmp_path / "bad.json").write_text(json.dumps({"joints": ["TMT9"], "angles_deg": [1.0]}))
    for name, msg in [("missing.json", "no such file"), ("text.json", "is not a JSON file"),
                      ("other.json", "has no joints and angles_deg"), ("bad.json", "unknown joint(s) TMT9")]:
        res = CliRunner().invoke(app, [command, "--angles", str(tmp_path / name), "--out", str(tmp_path / "o")])
        assert res.exit_code == 2, res.output
        assert res.stderr.strip().count("\n") == 0 and "Traceback" not in res.stderr
        assert res.stderr.startswith(f"footfe {command}: --angles: ") and msg in res.stderr, res.stderr
        assert not (tmp_path / "o").exists()


def test_angles_of_bones_the_mesh_lacks_end_the_command(tmp_path):
    """Angles of a joint whose bones a coarse mesh lost: one line after meshing, no files."""
    from footfe.model.joints import study_joints
    from footfe.studies.scenarios import default_mesh

    present = {j.name for j in study_joints(default_mesh(element_size=9.0, spacing=3.0))}
    lost = sorted({f"{k}{i}" for k in ("TMT", "MTP") for i in range(1, 6)} - present)
    assert lost, "the 9 mm phantom keeps every bone; pick a coarser one"
    f = tmp_path / "bone_config.json"
    f.write_text(json.dumps({"joints": [lost[0]], "angles_deg": [2.0]}))
    _load_commands()
    res = CliRunner().invoke(app, ["interventions", "--angles", str(f), "--element-size", "9", "--spacing", "3",
                                   "--out", str(tmp_path / "o")])
    assert res.exit_code == 2, res.output
    assert f"--angles: the mesh has no bones for joint(s) {lost[0]}" in res.stderr
    assert "Traceback" not in res.stderr and not (tmp_path / "o").exists()
