"""The identification stage of the study pipeline on a very coarse phantom: its report
section (convergence plot, the study's results table with the truth, errors, Fig. 3.7
curves, verdict), and a re-run that takes it from the cache."""

import csv
import json

import pytest

import footfe.studies.stages  # noqa: F401  (registers the stages)
from footfe.studies.pipeline import run_pipeline
from footfe.studies.studyfile import default_text, load_study


@pytest.mark.slow
def test_identification_section_on_a_coarse_phantom(tmp_path):
    f = tmp_path / "ident.toml"
    f.write_text(default_text({
        "subject": {"spacing": [3.0, 3.0, 3.0]}, "mesh": {"element_size": 9.0},
        "mri_experiment": {"loads": [150.0]}, "gait_instant": {"enabled": False}, "mesh_study": {"enabled": False},
        "identification": {"enabled": True, "tissues": "fat", "max_evaluations": 4}}))
    cfg = load_study(f)
    out = tmp_path / "out"
    first = run_pipeline(cfg, out)
    folder = out / "stages" / "identification"
    sec = json.loads((folder / "section.json").read_text())
    assert sec["status"] == "done"
    kinds = [b["kind"] for b in sec["blocks"]]
    assert kinds.count("figure") == 2 and kinds.count("table") == 2
    for b in sec["blocks"]:
        if b["kind"] in ("figure", "table"):
            assert (out / b["path"]).stat().st_size > (1000 if b["kind"] == "figure" else 20)
    rows = list(csv.reader((folder / "identification.csv").open()))
    assert rows[0][:3] == ["start", "fat.mu kPa", "fat.alpha"]
    assert rows[1][0].startswith("truth") and float(rows[1][1]) == pytest.approx(0.73, rel=1e-6)
    mean = rows[2]
    assert mean[0] == "mean" and float(mean[4]) <= float(mean[3])  # E end <= E start
    assert any(b["kind"] == "text" and "Identifiability at the best start (mean)" in b["text"] for b in sec["blocks"])
    out_ = first.outputs["identification"]
    assert set(out_["parameters"]) == {"fat.mu", "fat.alpha"} and out_["best"] == "mean"
    again = run_pipeline(cfg, out)
    assert again.records["identification"]["cached"] and again.outputs["identification"] == out_
