"""``footfe plane-strain``: arguments checked before any work, one-line errors (exit 2),
and a small run that writes JSON, CSV and PNG."""

import json

import pytest
from typer.testing import CliRunner

from footfe.cli import _load_commands, app


@pytest.mark.parametrize("args,word", [
    (["--densities", "a,b"], "--densities"),
    (["--densities", "10"], "between 50 and 200000"),
    (["--densities", "600,600"], "twice"),
    (["--travel", "-1"], "--travel"),
    (["--travel", "nan"], "--travel"),
    (["--increments", "0"], "--increments"),
    (["--friction", "-0.1"], "--friction"),
    (["--ripples", "--ripple-densities", "x"], "--ripple-densities"),
    (["--layers", "0"], "--layers"),
    (["--outline-sigma", "-0.5"], "--outline-sigma"),
])
def test_bad_arguments_are_one_line_errors(args, word, tmp_path):
    _load_commands()
    res = CliRunner().invoke(app, ["plane-strain", *args, "--out", str(tmp_path / "o")])
    assert res.exit_code == 2, res.output
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("footfe plane-strain: ") and word in lines[0]
    assert not (tmp_path / "o").exists()  # nothing written


def test_out_must_be_a_folder(tmp_path):
    _load_commands()
    f = tmp_path / "file"
    f.write_text("x")
    res = CliRunner().invoke(app, ["plane-strain", "--out", str(f)])
    assert res.exit_code == 2 and "not a folder" in res.output


def test_small_run_writes_json_csv_png(tmp_path):
    _load_commands()
    out = tmp_path / "ps"
    res = CliRunner().invoke(app, ["plane-strain", "--densities", "300,600", "--travel", "2", "--out", str(out)])
    assert res.exit_code == 0, res.output
    doc = json.loads((out / "plane_strain.json").read_text())
    assert [r["n_cells"] for r in doc["results"]] == sorted(r["n_cells"] for r in doc["results"])
    assert doc["results"][0]["force_N"] > 0
    csv = (out / "plane_strain.csv").read_text().splitlines()
    assert csv[0].startswith("n_cells,") and any(",fat,pressure," in ln for ln in csv)
    assert (out / "convergence.png").read_bytes()[:4] == b"\x89PNG"
    assert "peak plantar pressure kPa" in res.output


def test_ripples_take_the_friction(tmp_path, monkeypatch):
    """``--ripples --friction 0.4``: the ripple solves get the friction as the density study's
    do (the comparison used to run frictionless whatever --friction said)."""
    import footfe.studies.plane_strain as ps
    import footfe.studies.plane_strain_ripples as psr

    seen = {}

    def record(name, result):
        def fn(*args, **kw):
            seen[name] = kw.get("model_options")
            return result
        return fn

    class Stub:
        def table(self):
            return "table"

    monkeypatch.setattr(ps, "density_study", record("density", Stub()))
    monkeypatch.setattr(psr, "ripple_study", record("ripples", Stub()))
    monkeypatch.setattr(ps, "section_labels", lambda: (None, None))
    _load_commands()
    res = CliRunner().invoke(app, ["plane-strain", "--densities", "300", "--ripples", "--ripple-densities", "300",
                                   "--friction", "0.4"])
    assert res.exit_code == 0, res.output
    assert seen == {"density": {"friction": 0.4}, "ripples": {"friction": 0.4}}
