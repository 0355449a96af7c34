"""The stage registry and cache on toy stages: what is recomputed after an edit, a failure
or an interrupted attempt, and where a later analysis's section goes."""

import json

import pytest

from footfe.studies.pipeline import Registry, run_pipeline


def make_registry(calls, fail=None):
    reg = Registry()

    @reg.register("a", "Stage A", tables=("a",))
    def a(ctx):
        calls.append("a")
        (ctx.folder / "a.txt").write_text(str(ctx.config["a"]["x"]))
        ctx.table("t", ["x"], [[ctx.config["a"]["x"]]], "x")
        return {"x": ctx.config["a"]["x"]}

    reg.register("later", "A later analysis", available=False)(None)

    @reg.register("b", "Stage B", tables=("b",), needs=("a",))
    def b(ctx):
        calls.append("b")
        if fail == "b":
            raise ValueError("b broke")
        (ctx.folder / "partial.txt").write_text("b was here")
        return {"y": ctx.inputs["a"]["x"] + ctx.config["b"]["y"]}

    return reg


def test_edit_recomputes_the_stage_and_what_needs_it(tmp_path):
    calls = []
    cfg = {"a": {"x": 1.0}, "b": {"y": 10.0}}
    r = run_pipeline(cfg, tmp_path, registry=make_registry(calls))
    assert r.outputs["b"] == {"y": 11.0} and calls == ["a", "b"]
    calls.clear()
    cfg["b"]["y"] = 20.0  # only b's table changed
    r = run_pipeline(cfg, tmp_path, registry=make_registry(calls))
    assert calls == ["b"] and r.outputs["b"] == {"y": 21.0} and r.records["a"]["cached"]
    calls.clear()
    cfg["a"]["x"] = 2.0  # a changed: b needs a, so both run
    r = run_pipeline(cfg, tmp_path, registry=make_registry(calls))
    assert calls == ["a", "b"] and r.outputs["b"] == {"y": 22.0}
    assert (tmp_path / "stages" / "a" / "t.csv").read_text().splitlines() == ["x", "2"]
    sec = json.loads((tmp_path / "stages" / "later" / "section.json").read_text())
    assert sec["status"] == "not available" and "not available in this version" in sec["blocks"][0]["text"]


def test_failed_stage_has_no_done_marker_and_reruns(tmp_path):
    calls = []
    cfg = {"a": {"x": 1.0}, "b": {"y": 10.0}}
    with pytest.raises(ValueError, match="b broke"):
        run_pipeline(cfg, tmp_path, registry=make_registry(calls, fail="b"))
    assert not (tmp_path / "stages" / "b" / "done.json").exists()
    assert json.loads((tmp_path / "stages" / "b" / "section.json").read_text())["status"] == "failed"
    calls.clear()
    run_pipeline(cfg, tmp_path, registry=make_registry(calls))
    assert calls == ["b"]


def test_interrupted_attempt_keeps_its_files_only_for_the_same_inputs(tmp_path):
    calls = []
    cfg = {"a": {"x": 1.0}, "b": {"y": 10.0}}
    run_pipeline(cfg, tmp_path, registry=make_registry(calls))
    b = tmp_path / "stages" / "b"
    (b / "done.json").unlink()  # as if killed after its work, before the marker
    (b / "left.txt").write_text("from the interrupted attempt")
    run_pipeline(cfg, tmp_path, registry=make_registry(calls))
    assert (b / "left.txt").exists()  # same inputs: the attempt's files are kept (FE checkpoints, VTU)
    (b / "done.json").unlink()
    cfg["b"]["y"] = 5.0
    run_pipeline(cfg, tmp_path, registry=make_registry(calls))
    assert not (b / "left.txt").exists()  # other inputs: a fresh folder


def test_a_landing_analysis_replaces_its_placeholder_in_place(tmp_path):
    reg = make_registry([])
    reg.register("later", "A later analysis", tables=("a",))(lambda ctx: {"z": 1})
    reg.register("extra", "Inserted", before="b")(lambda ctx: {})
    assert [s.key for s in reg] == ["a", "later", "extra", "b"]
    r = run_pipeline({"a": {"x": 1.0}, "b": {"y": 1.0}}, tmp_path, registry=reg)
    assert r.outputs["later"] == {"z": 1} and r.records["later"]["status"] == "done"


def test_subject_from_label_and_image_files(tmp_path):
    """The subject stage on files (labels + MRI written by the phantom): the mesh's tissue
    volumes are compared with the labels' own voxel count."""
    import numpy as np

    from footfe.anatomy import LabelTable
    from footfe.imaging import write_image, write_labels
    from footfe.phantom import Forefoot
    from footfe.phantom.images import phantom_images
    from footfe.studies.stages.subject import load_mesh, subject_stage
    from footfe.studies.studyfile import study_from_text

    imgs = phantom_images(Forefoot(), spacing=(3.0, 3.0, 3.0), subvoxel=1.5)
    table = LabelTable.default()
    write_labels(imgs["labels"], table, tmp_path / "labels.nii.gz")
    write_image(imgs["t1"], tmp_path / "t1.nii.gz")
    cfg = study_from_text('[subject]\nsource = "files"\nlabels = "labels.nii.gz"\nimage = "t1.nii.gz"\n'
                          "[mesh]\nelement_size = 9.0\n", tmp_path)
    reg = Registry()
    reg.register("subject", "The subject", tables=("subject", "mesh"))(subject_stage)
    out = tmp_path / "out"
    r = run_pipeline(cfg, out, registry=reg)
    mesh = load_mesh(out, r.outputs["subject"])
    assert mesh.n_cells == r.outputs["subject"]["n_cells"] > 100
    rows = {ln.split(",")[0]: ln.split(",") for ln in (out / "stages" / "subject" / "volumes.csv").read_text().splitlines()}
    muscle = (imgs["labels"].array == table.labels_of("muscle")[0]).sum() * 27.0 / 1000.0
    assert float(rows["muscle"][1]) == pytest.approx(muscle, rel=1e-9)
    assert np.isfinite(float(rows["muscle"][2]))
    assert (out / "stages" / "subject" / "slices.png").is_file()


def test_other_inputs_drop_the_old_attempts_checkpoints(tmp_path):
    """A stage whose inputs changed starts clean: its old solver checkpoints would resume
    steps whose files went with the old folder; an interrupted attempt of the same inputs
    keeps them (that is what resuming after a kill uses)."""
    reg = Registry()
    seen, kill = [], []

    @reg.register("fe", "FE stage", tables=("fe",))
    def fe(ctx):
        d = ctx.checkpoint_dir
        seen.append(sorted(p.name for p in d.glob("*")) if d.exists() else [])
        d.mkdir(parents=True, exist_ok=True)
        (d / f"x{ctx.config['fe']['x']}.pkl").write_bytes(b"state")
        if kill:
            raise KeyboardInterrupt
        return {}

    run_pipeline({"fe": {"x": 1}}, tmp_path, registry=reg)
    kill.append(True)
    with pytest.raises(KeyboardInterrupt):  # other inputs, killed mid-stage
        run_pipeline({"fe": {"x": 2}}, tmp_path, registry=reg)
    kill.clear()
    run_pipeline({"fe": {"x": 2}}, tmp_path, registry=reg)  # the same inputs again: resumes
    assert seen == [[], [], ["x2.pkl"]]


def test_sensitivity_stage_recomputes_only_on_what_it_reads(tmp_path):
    """The registered sensitivity stage's cache key: its own keys and the chosen scenario's
    loading; edits of the other scenario, of ``enabled`` keys or of the MRI files keep it cached."""
    from footfe.studies.pipeline import STAGES
    from footfe.studies.stages import REPORT_TITLES  # noqa: F401  (registers the stages)
    from footfe.studies.studyfile import default_text, study_from_text

    st = STAGES["sensitivity"]
    calls = []
    reg = Registry()
    reg.register("sensitivity", st.title, tables=st.tables, inputs=st.inputs,
                 enabled=lambda cfg: True)(lambda ctx: calls.append(1) or {})
    cfg = study_from_text(default_text({}), tmp_path)

    def runs(**edit):
        for table, kv in edit.items():
            cfg[table].update(kv)
        n = len(calls)
        run_pipeline(cfg, tmp_path, registry=reg)
        return len(calls) - n

    assert runs() == 1 and runs() == 0
    assert runs(mri_experiment={"loads": [50.0, 100.0]}) == 0  # the other scenario
    assert runs(gait_instant={"enabled": False}, sensitivity={"enabled": True}) == 0
    assert runs(gait_instant={"grf": [0.0, 0.0, 400.0]}) == 1
    assert runs(gait_instant={"increments": 3}) == 1
    assert runs(sensitivity={"increase": 5.0}) == 1
    assert runs(sensitivity={"scenario": "mri_experiment"}) == 1
    assert runs(gait_instant={"grf": [0.0, 0.0, 300.0]}) == 0  # now the other scenario
    assert runs(mri_experiment={"loads": [60.0]}) == 1
