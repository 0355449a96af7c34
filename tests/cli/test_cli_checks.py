"""Every command checks its arguments before heavy work: real subprocesses for the messages
(one stderr line, exit 2), in-process runs (typer's CliRunner) to show that the mesher or
solver is never entered, that a failed solve leaves a clearly failed ``summary.json``, and
that ``gait-instant --scheme`` takes the GRF of a ``footfe gait`` scheme."""

import json
from types import SimpleNamespace

import pytest
from footfe_run import footfe, one_line_error
from typer.testing import CliRunner

import footfe.studies as studies
from footfe.cli import _load_commands, app
from footfe.cli.checks import volume_warnings
from footfe.mesh.quality import MeshQuality

_load_commands()

BAD = [
    (["mri-experiment", "--element-size", "-4"], "--element-size must be a positive number of mm, got -4"),
    (["mri-experiment", "--n-cells", "-5"], "--n-cells must be a positive whole number, got -5"),
    (["mri-experiment", "--loads", "-75"], "--loads: -75 N is not a positive plate force"),
    (["mri-experiment", "--loads", "75,abc"], "--loads: 'abc' is not a number; expected plate forces in N"),
    (["mri-experiment", "--increments", "0"], "--increments must be a positive whole number, got 0"),
    (["mri-experiment", "--bones", "loose"], "--bones must be rest or free, got 'loose'"),
    (["mri-experiment", "--mesh", "foot.stl"], "--mesh foot.stl: unsupported mesh file type '.stl'"),
    (["mri-experiment", "--mesh", "absent.inp"], "--mesh absent.inp: no such file"),
    (["mri-experiment", "--out", "README.md"], "--out README.md: is an existing file, not a folder"),
    (["gait-instant", "--grf", "0,0,-485"], "--grf: the vertical force must be positive (up), got -485 N"),
    (["gait-instant", "--grf", "11,13"], "--grf: got 2 value(s) in '11,13'; expected three numbers ML,AP,V"),
    (["gait-instant", "--angle", "MTP9=0.3"], "--angle 'MTP9=0.3': expected NAME=RAD with NAME one of TMT1"),
    (["gait-instant", "--angle", "MTP1=20"], "20 rad is more than a right angle; angles are in radians"),
    (["gait-instant", "--increments", "0"], "--increments must be a positive whole number, got 0"),
    (["gait-instant", "--out", "README.md"], "--out README.md: is an existing file, not a folder"),
    (["gait-instant", "--scheme", "README.md"], "README.md: not a footfe loading scheme"),
    (["gait-instant", "--scheme", "absent.json"], "absent.json: no such loading scheme file"),
    (["phantom", "--out", "README.md"], "--out README.md: is an existing file, not a folder"),
    (["phantom", "--out", "ph", "--spacing", "1", "0", "1"], "--spacing must be three positive voxel sizes in mm"),
    (["phantom", "--out", "ph", "--element-size", "-4"], "--element-size must be a positive number of mm"),
    (["mesh", "labels.nii.gz", "foot.stl"], "foot.stl: unsupported mesh file type '.stl'"),
    (["mesh", "labels.nii.gz", "foot.vtu"], "labels.nii.gz: no such label volume"),
    (["mesh", "labels.nii.gz", "foot.vtu", "--element-size", "0"], "--element-size must be a positive number of mm"),
    (["device", "protocol", "s.json", "--levels", "25,abc"], "--levels: 'abc' is not a number; expected load levels in %"),
    (["device", "calibrate", "header_only.csv"], "header_only.csv: no calibration pairs below the header"),
    (["device", "calibrate", "."], "is a folder; give the calibration CSV"),
    (["mri-experiment", "--n-cells", "many"], "Invalid value for '--n-cells'"),
]


@pytest.mark.parametrize("args,msg", BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_arguments_one_line_exit_2(workdir, args, msg):
    line = one_line_error(footfe(*args, cwd=workdir))
    assert line.startswith("footfe") and msg in line
    for internal in ("n_target", "element_size", "build_protocol:", "grf_N"):
        assert internal not in line
    assert not (workdir / "ph").exists() and not (workdir / "mri_experiment").exists()


@pytest.mark.parametrize("args", [["mri-experiment", "--element-size", "-4"], ["mri-experiment", "--loads", "-75"],
                                  ["gait-instant", "--grf", "0,0,-485"], ["gait-instant", "--angle", "MTP9=0.3"],
                                  ["gait-instant", "--increments", "0"], ["mri-experiment", "--n-cells", "-5"],
                                  ["phantom", "--out", "README.md"], ["mri-experiment", "--mesh", "x.stl"]])
def test_checks_run_before_meshing(workdir, monkeypatch, no_heavy_work, args):
    monkeypatch.chdir(workdir)
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 2 and "heavy work entered" not in res.output, res.output


def _fake_scenario(kind):
    def run(mesh, **kw):
        out = kw["out_dir"]
        out.mkdir(parents=True, exist_ok=True)
        (out / "mri_1_75N.vtu").write_text("<VTKFile/>")  # the first level was written
        if kind == "solve":
            from footfe.solve import SolveFailed

            raise SolveFailed("increment 3 of step '150N' did not converge after 6 cutbacks", "150N", 3, 0.4, [])
        from footfe.solve.items import NoContactError

        raise NoContactError("the plate touches no node")

    return run


@pytest.mark.parametrize("kind", ["solve", "contact"])
def test_failed_solve_leaves_a_failed_summary(tmp_path, monkeypatch, kind):
    monkeypatch.setattr(studies, "default_mesh", lambda **k: SimpleNamespace())
    monkeypatch.setattr(studies, "mri_experiment", _fake_scenario(kind))
    out = tmp_path / "run"
    res = CliRunner().invoke(app, ["mri-experiment", "--out", str(out)])
    assert res.exit_code == 1
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("footfe mri-experiment: solve failed: ") and "status failed" in lines[0]
    doc = json.loads((out / "summary.json").read_text())
    assert doc["status"] == "failed" and doc["reason"] and doc["partial_files"] == [str(out / "mri_1_75N.vtu")]


def test_gait_instant_takes_the_grf_of_a_gait_scheme(shared, tmp_path, monkeypatch):
    scheme = tmp_path / "scheme.json"
    res = CliRunner().invoke(app, ["gait", str(shared / "data" / "c3d" / "PiG_Motion3_FF.c3d"), "--out", str(scheme)])
    assert res.exit_code == 0, res.output
    mean = json.loads(scheme.read_text())["mean"]
    seen = {}
    monkeypatch.setattr(studies, "default_mesh", lambda **k: SimpleNamespace())

    def fake(mesh, grf_N, **kw):
        seen["grf"] = grf_N
        return SimpleNamespace(steps=[], summaries=[], wall_s=0.0)

    monkeypatch.setattr(studies, "gait_instant", fake)
    res = CliRunner().invoke(app, ["gait-instant", "--scheme", str(scheme), "--out", str(tmp_path / "g")])
    assert res.exit_code == 0, res.output
    assert seen["grf"] == pytest.approx((mean["ml_N"], mean["ap_N"], mean["vertical_N"]))
    flat = " ".join(res.output.split())
    assert "push-off maximum of Fz" in flat and "GRF applied: ML" in flat
    res = CliRunner().invoke(app, ["gait-instant", "--scheme", str(scheme), "--grf", "1,2,3"])
    assert res.exit_code == 2 and "either --grf or --scheme" in res.output
    doc = json.loads(scheme.read_text())
    doc["mean"]["ap_N"] = float("nan")
    scheme.write_text(json.dumps(doc))  # json writes NaN, as a careless edit could
    res = CliRunner().invoke(app, ["gait-instant", "--scheme", str(scheme), "--out", str(tmp_path / "g2")])
    assert res.exit_code == 2 and "the AP force of the loading scheme is not a number" in " ".join(res.output.split())
    assert not (tmp_path / "g2").exists()


def test_volume_warning_names_the_tissues_and_the_size():
    q = MeshQuality(n_cells=10, n_points=20, min_scaled_jacobian=0.5, mean_scaled_jacobian=0.7, n_below=0,
                    threshold=0.2, label_volume={"PH4": 100.0, "fat": 1000.0, "toe": 50.0},
                    volume_after={"PH4": 40.0, "fat": 1010.0, "toe": 44.0}, element_size=4.0)
    (w,) = volume_warnings(SimpleNamespace(quality=q))
    assert "element size 4 mm" in w and "PH4 -60 %" in w and "toe -12 %" in w and "fat" not in w
    assert "--element-size 2" in w
    q.volume_after.update(PH4=99.0, toe=49.5)
    assert volume_warnings(SimpleNamespace(quality=q)) == []
    assert volume_warnings(SimpleNamespace()) == []  # a mesh read from a file: no label volumes


def test_header_only_calibration_has_no_library_warning(workdir):
    res = footfe("device", "protocol", "s.json", "--vertical-calibration", "header_only.csv", cwd=workdir)
    line = one_line_error(res)
    assert "no calibration pairs" in line and "UserWarning" not in res.stderr and "loadtxt" not in res.stderr


def test_a_quick_command_reports_its_whole_time(tmp_path):
    """A real ``footfe materials --json`` process: stdout is the JSON alone, stderr ends
    with the whole-command time, and a failing command prints only its error line."""
    import re

    res = footfe("materials", "skin", "--json", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)[0]["name"] == "skin"
    last = res.stderr.strip().splitlines()[-1]
    m = re.fullmatch(r"footfe materials: whole command (\d+\.\d) s", last)
    assert m, res.stderr
    assert one_line_error(footfe("materials", "cartilage", cwd=tmp_path)).startswith("footfe materials:")
