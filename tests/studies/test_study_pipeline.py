"""``footfe study run`` / ``footfe demo`` end to end in real subprocesses: the report's
sections, the cache after an edit and after SIGKILL, malformed study files, and the
report in headless Chromium."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from browser import chromium, inspect

from typer.testing import CliRunner

import footfe.cli.study  # noqa: F401  (registers the commands)
from footfe.cli import app
from footfe.studies.studyfile import SCHEMA, default_text, load_study

ROOT = Path(__file__).resolve().parents[2]

#: Every section heading of the report, in order (the provenance block last).
HEADINGS = ["The subject: images, labels, mesh", "Gait-lab input", "The MRI experiment (plate under load)",
            "Identification of the tissue parameters", "Bone configuration search",
            "Internal stress at the gait instant (barefoot)", "Barefoot vs interventions (foam mat, ...)",
            "Sensitivity to the tissue parameters", "2D mesh study (plane strain, 2nd ray)", "Provenance"]
NOT_AVAILABLE: list = []
#: Landed stages the default study file leaves off (opt-in: they would make the demo long).
OPT_IN = ["identification", "bone_configuration", "interventions", "sensitivity"]


def footfe(*args, **kw):
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run([sys.executable, "-m", "footfe", *map(str, args)], capture_output=True, text=True,
                          env=env, **kw)


def tiny_study(shared, tmp: Path, loads=(75.0, 150.0)) -> Path:
    """A study file on a very coarse phantom (3 mm voxels, 9 mm cells) with the shared gait files."""
    data = shared / "data"
    f = tmp / "tiny.toml"
    f.write_text(default_text({
        "study": {"name": "tiny phantom study"}, "subject": {"spacing": [3.0, 3.0, 3.0]},
        "mesh": {"element_size": 9.0}, "mri_experiment": {"loads": list(loads)},
        "mesh_study": {"densities": [300.0]},
        "gait": {"source": "files", "c3d": [str(data / "c3d" / "PiG_Motion3_FF.c3d")],
                 "footprint": str(data / "pressure" / "MUN104.h5.zip")}}))
    return f


def check_report(out: Path, opt_in_on: bool = False) -> str:
    """The report has every section in order; the opt-in stages are switched off (the
    default file) or, ``opt_in_on``, computed with a figure and a table each."""
    html = (out / "report.html").read_text()
    pos = [html.find(f". {h}</h2>".replace("&", "&amp;")) for h in HEADINGS]
    assert all(p > 0 for p in pos), [h for h, p in zip(HEADINGS, pos) if p < 0]
    assert pos == sorted(pos), "sections out of the study's order"
    for key in NOT_AVAILABLE:
        sec = json.loads((out / "stages" / key / "section.json").read_text())
        assert sec["status"] == "not available" and "not available in this version" in sec["blocks"][0]["text"]
    for key in OPT_IN:
        sec = json.loads((out / "stages" / key / "section.json").read_text())
        if opt_in_on:
            assert sec["status"] in ("done", "cached"), (key, sec["blocks"][-1])
        else:
            assert sec["status"] == "disabled" and "switched off in the study file" in sec["blocks"][0]["text"]
    if opt_in_on:
        assert "switched off" not in html and "incomplete" not in html and "FAILED" not in html
    # every figure embedded, and also on disk as PNG; every table also as CSV
    for key in ("subject", "gait", "mri_experiment", "gait_instant", "mesh_study") + (tuple(OPT_IN) * opt_in_on):
        sec = json.loads((out / "stages" / key / "section.json").read_text())
        kinds = [b["kind"] for b in sec["blocks"]]
        assert "figure" in kinds and "table" in kinds, key
        for b in sec["blocks"]:
            if b["kind"] in ("figure", "table"):
                assert (out / b["path"]).is_file()
    assert html.count("data:image/png;base64,") >= 8
    assert "src=\"http" not in html and "href=\"http" not in html  # opens offline
    return html


def _kill_and_resume(shared, tmp: Path) -> dict:
    f = tiny_study(shared, tmp)
    out = tmp / "out"
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen([sys.executable, "-m", "footfe", "study", "run", str(f), "--out", str(out), "--quiet"],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    marker = out / "stages" / "mri_experiment" / "done.json"
    while not marker.exists() and proc.poll() is None:
        time.sleep(0.05)
    killed = proc.poll() is None
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    report_after_kill = (out / "report.html").exists()
    before = {str(p): p.stat().st_mtime_ns for k in ("subject", "gait", "mri_experiment")
              for p in (out / "stages" / k).iterdir()}
    r = footfe("study", "run", f, "--out", out, "--quiet")
    assert r.returncode == 0, r.stderr
    return {"file": str(f), "out": str(out), "stdout": r.stdout, "killed": killed,
            "report_after_kill": report_after_kill, "before": before}


@pytest.fixture(scope="module")
def tiny_run(shared, tmp_path_factory, request):
    """The tiny study started, SIGKILLed once the first FE stage is done, and run again;
    computed once per session (the xdist workers share it through a locked folder)."""
    import fcntl

    worker = getattr(request.config, "workerinput", None)
    base = tmp_path_factory.getbasetemp()
    root = base if worker is None else base.parent
    with open(root / "tiny_study.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        done = root / "tiny_study.json"
        if not done.exists():
            tmp = root / "tiny_study"
            tmp.mkdir(exist_ok=True)
            done.write_text(json.dumps(_kill_and_resume(shared, tmp)))
        got = json.loads(done.read_text())
    return {**got, "file": Path(got["file"]), "out": Path(got["out"])}


def test_study_run_writes_every_section(tiny_run):
    out, stdout = tiny_run["out"], tiny_run["stdout"]
    html = check_report(out)
    assert "total" in stdout and stdout.strip().count("\n") == 0  # --quiet: one line with the total time
    # the provenance names the input files by hash and the FE solver settings
    prov = json.loads((out / "provenance.json").read_text())
    assert any("PiG_Motion3_FF.c3d" in k for k in prov["input files (SHA-256, first 16 hex)"])
    assert "mri_experiment" in prov["solver and settings"] and "rtol_force" in prov["solver and settings"]["mri_experiment"]
    assert "footfe version" in html
    # off-screen surface renders where PyVista renders here, else a note saying why not
    sec = json.loads((out / "stages" / "gait_instant" / "section.json").read_text())
    renders = [b for b in sec["blocks"] if b["kind"] == "figure" and "surface_" in b["path"]]
    try:
        import pyvista  # noqa: F401

        assert len(renders) == 2
    except ImportError:
        assert any("No surface render" in b.get("text", "") for b in sec["blocks"])
    # FE fields for ParaView: one VTU per load step
    assert len(list((out / "stages" / "mri_experiment").glob("*.vtu"))) == 2
    # the MRI table holds what the solver's own summary says (peak plantar pressure per level)
    summ = json.loads((out / "stages" / "mri_experiment" / "summary.json").read_text())
    rows = (out / "stages" / "mri_experiment" / "levels.csv").read_text().splitlines()[1:]
    for row, s in zip(rows, summ["steps"]):
        assert float(row.split(",")[3]) == pytest.approx(1000 * s["contacts"]["plate"]["peak_pressure_MPa"], rel=1e-5)


def test_mri_section_overlays_and_thickness_strain(tiny_run):
    """The model over the loaded images, and the thickness under MTH2 from the model's deformed
    surface and from the loaded labels: unloaded, the labels give the phantom's designed
    sub-MTH2 soft tissue (8 mm, footfe.phantom) to one 0.25 mm voxel; under load both
    measures thin monotonically and agree on the strain to 5 %-points (the same deformation
    measured on the 9 mm mesh's surface and on the warped fine labels)."""
    import csv

    from footfe.phantom import Forefoot

    out = tiny_run["out"]
    sec = json.loads((out / "stages" / "mri_experiment" / "section.json").read_text())
    paths = [b.get("path", "") for b in sec["blocks"]]
    assert "stages/mri_experiment/model_vs_image.png" in paths and "stages/mri_experiment/thickness_strain.png" in paths
    with open(out / "stages" / "mri_experiment" / "thickness.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["level"] for r in rows] == ["0 N (unloaded)", "75N", "150N"]
    design = Forefoot().rays[1].sub_head_soft_tissue
    assert float(rows[0]["images thickness mm"]) == pytest.approx(design, abs=0.25)
    for key in ("model strain %", "images strain %"):
        e = [float(r[key]) for r in rows]
        assert e[0] == 0.0 and 0 < e[1] < e[2], (key, e)
    for r in rows[1:]:
        assert abs(float(r["model strain %"]) - float(r["images strain %"])) < 5.0, r


def test_kill_after_first_fe_stage_resumes_without_recomputing(tiny_run):
    assert tiny_run["killed"], "the run ended before it could be killed"
    assert not tiny_run["report_after_kill"]  # a killed run leaves nothing that looks complete
    out = tiny_run["out"]
    log = (out / "study.log").read_text().split("output in")[-1]  # the second run's part
    for k in ("subject", "gait", "mri_experiment"):
        assert f"{k}: cached" in log, log
    assert "gait_instant: done" in log and "2 stage(s) computed, 3 cached" in tiny_run["stdout"]
    for p, t in tiny_run["before"].items():
        assert Path(p).stat().st_mtime_ns == t, p


def test_editing_one_section_recomputes_only_that_stage(tiny_run, tmp_path):
    f, out = tiny_run["file"], tiny_run["out"]
    copy = tmp_path / "out"
    shutil.copytree(out, copy)
    mtimes = {p: p.stat().st_mtime_ns for p in (copy / "stages").rglob("*") if p.is_file()}
    g = tmp_path / "edited.toml"
    g.write_text(f.read_text().replace("footprint =", "# footprint ="))
    r = footfe("study", "run", g, "--out", copy, "--quiet")
    assert r.returncode == 0, r.stderr
    assert "1 stage(s) computed, 4 cached" in r.stdout
    log = (copy / "study.log").read_text().split("output in")[-1]
    for key in ("subject", "mri_experiment", "gait_instant", "mesh_study"):
        assert f"{key}: cached" in log
    assert "gait: done" in log
    for p, t in mtimes.items():
        if "/stages/gait/" not in str(p) and p.exists():
            assert p.stat().st_mtime_ns == t, p
    assert not (copy / "stages" / "gait" / "table_2_3.csv").exists()  # the footprint's table went with it


@pytest.mark.parametrize("edit, names", [
    ("[mesh]\nelement_sise = 5.0\n", "[mesh] element_sise: unknown key"),
    ("[mesh]\nelement_size = \"0.5 cm\"\n", "[mesh] element_size: unit 'cm' where mm is expected"),
    ("[mri_experiment]\nloads = [\"75 kN\"]\n", "[mri_experiment] loads: unit 'kN' where N is expected"),
    ("[mesh]\nelement_size = true\n", "[mesh] element_size: expected a number in mm"),
    ("[gait]\nsource = \"files\"\nc3d = [\"nowhere.c3d\"]\n", "[gait] c3d: file nowhere.c3d does not exist"),
    ("[foam]\nthickness = 1\n", "unknown table [foam]"),
    ("[interventions]\nfoam_mat = true\n", "[interventions] foam_mat: unknown key"),
    ("[interventions]\ncases = \"flat_mat,shoe\"\n", "[interventions] cases: shoe is not a case"),
    ("[interventions]\nplug_under = \"MTH6\"\n", "[interventions] plug_under: 'MTH6' is not one of"),
    ("[mri_experiment]\nloaded_labels = [\"bad.toml\"]\n", "[mri_experiment] loaded_labels: 1 label volumes for 4 "
     "load levels; give one per level"),
    ("[study]\nexecutor = \"local\"\n", "[study] executor: 'local' is not one of 'serial', 'processes', 'dask'"),
    ("[study]\nexecutor = \"processes\"\nworkers = 0\n", "[study] workers: must be > 0"),
    ("[study]\nscheduler = \"tcp://host:8786\"\n", "[study] scheduler: a scheduler address needs the dask executor"),
    ("[sensitivity]\nenabled = true\nincrease = \"10 mm\"\n", "[sensitivity] increase: unit 'mm' where % is expected"),
    ("[bone_configuration]\njoints = \"TMT2,MTP9\"\n", "[bone_configuration] joints: MTP9 is not a joint"),
    ("[bone_configuration]\njoints = \"TMT2\"\n", "[bone_configuration] twin_angles: 2 angles for 1 joints"),
    ("[identification]\ntissues = \"fat,bone\"\n", "[identification] tissues: a comma-separated selection"),
    ("[identification]\nmethod = \"newton\"\n", "[identification] method: 'newton' is not one of"),
    ("[identification]\nloads = [100.0]\n", "[identification] loads: each must be one of the [mri_experiment] loads"),
    ("[identification]\nelement_size = \"8 cm\"\n", "[identification] element_size: unit 'cm' where mm"),
    ("[identification]\nenabled = true\n[mri_experiment]\nenabled = false\n",
     "[identification] enabled: needs the phantom subject and the MRI experiment"),
])
def test_malformed_study_file_fails_before_any_work(tmp_path, edit, names):
    f = tmp_path / "bad.toml"
    f.write_text(edit)
    out = tmp_path / "out"
    res = CliRunner().invoke(app, ["study", "run", str(f), "--out", str(out)])
    assert res.exit_code == 2, res.output
    err = res.stderr
    assert err.strip().count("\n") == 0 and "Traceback" not in err
    assert names in err and err.startswith("footfe study run: bad.toml")
    assert not out.exists()  # nothing was started


def test_measured_loaded_scans_replace_the_warped_images(tmp_path):
    """Loaded scans given in the study file are what the model is compared with: "scans"
    showing no compression at all (the unloaded phantom labels at every level) give 0 %
    image strain while the model's thickness strain grows -- the misfit the section must
    show (with the default warped images both grow together, see above)."""
    import csv

    from footfe.anatomy import LabelTable
    from footfe.imaging import write_labels
    from footfe.phantom import Forefoot
    from footfe.phantom.images import phantom_images

    labels = phantom_images(Forefoot(), spacing=(3.0, 3.0, 3.0), seed=0, subvoxel=1.5)["labels"]
    files = []
    for name in ("l75.nii.gz", "l150.nii.gz"):
        write_labels(labels, LabelTable.default(), tmp_path / name)
        files.append(name)
    f = tmp_path / "scans.toml"
    f.write_text(default_text({"subject": {"spacing": [3.0, 3.0, 3.0]}, "mesh": {"element_size": 9.0},
                               "mri_experiment": {"loads": [75.0, 150.0], "loaded_labels": files},
                               "gait_instant": {"enabled": False}, "mesh_study": {"enabled": False}}))
    out = tmp_path / "out"
    r = footfe("study", "run", f, "--out", out, "--quiet")
    assert r.returncode == 0, r.stderr
    with open(out / "stages" / "mri_experiment" / "thickness.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [float(r["images strain %"]) for r in rows] == [0.0, 0.0, 0.0]
    model = [float(r["model strain %"]) for r in rows]
    assert model[0] == 0.0 and 5.0 < model[1] < model[2], model
    sec = json.loads((out / "stages" / "mri_experiment" / "section.json").read_text())
    assert any("measured scans of the study file" in b.get("caption", "") for b in sec["blocks"])


def test_malformed_study_file_in_a_real_process(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("[mesh]\nelement_size = \"0.5 cm\"\n")
    r = footfe("study", "run", f, "--out", tmp_path / "out")
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr == "footfe study run: bad.toml: [mesh] element_size: unit 'cm' where mm is expected\n"


def test_missing_study_file_and_init(tmp_path):
    runner = CliRunner()
    r = runner.invoke(app, ["study", "run", str(tmp_path / "none.toml"), "--out", str(tmp_path / "o")])
    assert r.exit_code == 2 and "none.toml does not exist" in r.stderr
    f = tmp_path / "s.toml"
    r = runner.invoke(app, ["study", "init", str(f)])
    assert r.exit_code == 0 and "s.toml" in r.stdout
    s = load_study(f)  # the written default file is valid and says every key
    assert s["mesh"]["element_size"] == 5.0
    text = f.read_text()
    assert all(f"{k} =" in text for keys in SCHEMA.values() for k in keys)
    assert runner.invoke(app, ["study", "init", str(f)]).exit_code == 2  # no silent overwrite


def test_report_opens_in_headless_chromium(tiny_run, tmp_path):
    if chromium() is None:
        pytest.skip("chromium is not installed (Debian: apt-get install -y chromium)")
    pytest.importorskip("websocket", reason="websocket-client is not installed (pip install websocket-client)")
    out = tiny_run["out"]
    shot = tmp_path / "report.png"
    got = inspect(out / "report.html", shot)
    assert got["console"] == [] and got["exceptions"] == [] and got["failed"] == []
    assert got["wide"] == [] and got["page_width"] <= got["view_width"], got["wide"]  # nothing scrolls sideways
    assert [h.split(". ", 1)[1] for h in got["h2"]] == HEADINGS
    assert len(got["images"]) >= 8 and all(w > 100 and h > 100 and ok for _, w, h, ok in got["images"])
    assert shot.stat().st_size > 50_000


@pytest.mark.slow
def test_demo_at_the_coarse_size(tmp_path):
    """The demo: every section computed (none switched off, none failed), each demo-scale
    choice stated in its section and in the written study file, the search's angles used
    downstream, and a re-run entirely from the cache."""
    out = tmp_path / "demo"
    r = footfe("demo", "--out", out, "--quiet")
    assert r.returncode == 0, r.stderr
    html = check_report(out, opt_in_on=True)
    cfg = load_study(out / "study.toml")
    text = (out / "study.toml").read_text()
    assert text.count("# >> demo scale") >= 6 and "DEMO SCALE" in text
    for key in OPT_IN:
        sec = json.loads((out / "stages" / key / "section.json").read_text())
        assert any(b["kind"] == "note" and b["text"].startswith("Settings of this run") for b in sec["blocks"]), key
    angles = json.loads((out / "stages" / "bone_configuration" / "done.json").read_text())["outputs"]
    for key in ("gait_instant", "interventions", "sensitivity"):
        got = json.loads((out / "stages" / key / "done.json").read_text())["outputs"]["joint_angles_deg"]
        assert got == pytest.approx(dict(zip(angles["joints"], angles["angles_deg"])), abs=1e-9), key
    assert "optimised angles (Table 4.2): TMT2" in html
    # the twin search (3 trial steps from 0 deg) moves every angle towards the known one
    # and lowers the RMS error of the mask peaks
    for a, b in zip(angles["angles_deg"], cfg["bone_configuration"]["twin_angles"]):
        assert abs(a - b) < 0.8 * abs(b), angles
    assert angles["rms_kPa"]["optimised"] < 0.5 * angles["rms_kPa"]["initial"], angles
    again = footfe("demo", "--out", out, "--quiet")
    assert again.returncode == 0 and "0 stage(s) computed, 9 cached" in again.stdout, again.stdout + again.stderr


def test_a_failed_optional_stage_is_reported_and_the_command_fails(tmp_path):
    """A bone configuration over a joint the 9 mm phantom does not have (its PH1 lies on
    MT1, so there is no MTP1): the section says failed and why, the gait instant is still
    solved (at the mesh's pose, saying so), the report is written and says it is
    incomplete, and the command exits 1 with one line."""
    f = tmp_path / "s.toml"
    f.write_text(default_text({"subject": {"spacing": [3.0, 3.0, 3.0]}, "mesh": {"element_size": 9.0},
                               "mri_experiment": {"enabled": False}, "mesh_study": {"enabled": False},
                               "bone_configuration": {"enabled": True, "joints": "MTP1", "twin_angles": [-4.0]}}))
    out = tmp_path / "out"
    r = footfe("study", "run", f, "--out", out, "--quiet")
    assert r.returncode == 1 and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr, r.stderr
    assert "1 stage(s) failed (bone_configuration: the mesh has no bones for joint(s) MTP1" in r.stderr
    sec = json.loads((out / "stages" / "bone_configuration" / "section.json").read_text())
    assert sec["status"] == "failed" and "no bones for joint(s) MTP1" in sec["blocks"][-1]["text"]
    gi = json.loads((out / "stages" / "gait_instant" / "section.json").read_text())
    assert gi["status"] == "done"
    assert any("the mesh's pose" in b.get("text", "") and "search failed" in b.get("text", "") for b in gi["blocks"])
    html = (out / "report.html").read_text()
    assert "This report is incomplete: 1 section(s) failed" in html and "Bone configuration search" in html


def test_a_failing_stage_ends_in_one_line_and_leaves_no_report(tmp_path):
    (tmp_path / "labels.nii.gz").write_bytes(b"not an image")
    f = tmp_path / "s.toml"
    f.write_text('[subject]\nsource = "files"\nlabels = "labels.nii.gz"\n')
    out = tmp_path / "out"
    (out).mkdir()
    (out / "report.html").write_text("an old report")  # must not survive a failed run
    r = CliRunner().invoke(app, ["study", "run", str(f), "--out", str(out), "--quiet"])
    assert r.exit_code == 1
    assert r.stderr.startswith("footfe study run: the subject stage failed:") and r.stderr.count("\n") == 1
    assert "Traceback" not in r.stderr and "Traceback" in (out / "study.log").read_text()
    assert not (out / "report.html").exists() and not (out / "stages" / "subject" / "done.json").exists()
