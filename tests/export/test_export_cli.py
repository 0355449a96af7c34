"""``footfe export-inp``: validates its options first (one line, exit 2) and writes a
deck of the MRI scenario that CalculiX runs."""

import pytest
from ccx_support import needs_ccx, small_foot_module
from typer.testing import CliRunner

from footfe.cli import _load_commands, app
from footfe.mesh.io import write_mesh


def _invoke(args):
    _load_commands()
    return CliRunner().invoke(app, ["export-inp"] + args)


@pytest.mark.parametrize("args, word", [
    (["--dialect", "nastran"], "--dialect"),
    (["--loads", "a,b"], "--loads"),
    (["--loads", "0,-5"], "positive"),
    (["--mesh", "missing.inp"], "no such file"),
    (["--n-cells", "0"], "--n-cells must be a positive whole number"),
    (["--dialect", "calculix", "--soft-element", "C3D8H"], "hybrid"),
])
def test_bad_options_are_one_line_errors(tmp_path, args, word):
    res = _invoke([str(tmp_path / "deck.inp")] + args)
    assert res.exit_code == 2
    assert word in res.output and "Traceback" not in res.output
    assert len(res.output.strip().splitlines()) == 1
    assert not (tmp_path / "deck.inp").exists()


def test_not_an_inp_file(tmp_path):
    res = _invoke([str(tmp_path / "deck.txt")])
    assert res.exit_code == 2 and ".inp" in res.output


def _mesh_file(tmp_path):
    path = tmp_path / "foot.inp"
    write_mesh(small_foot_module().small_foot(), path)
    return path


def test_deck_of_a_mesh_file(tmp_path):
    out = tmp_path / "deck.inp"
    res = _invoke([str(out), "--mesh", str(_mesh_file(tmp_path)), "--loads", "2,4", "--dialect", "calculix"])
    assert res.exit_code == 0, res.output
    text = out.read_text()
    assert text.count("*STEP, NLGEOM") == 2 and "*CONTACT PAIR, INTERACTION=I_CAST" in text
    assert not (tmp_path / "deck.inp.part").exists()


@needs_ccx
@pytest.mark.slow
def test_exported_deck_runs_in_ccx(tmp_path):
    """The CLI's deck (the study's Ogden tissues on the small foot) solves in ccx (35 s)."""
    from footfe.export.calculix import run_ccx

    out = tmp_path / "deck.inp"
    res = _invoke([str(out), "--mesh", str(_mesh_file(tmp_path)), "--loads", "2", "--dialect", "calculix",
                   "--increments", "4"])
    assert res.exit_code == 0, res.output
    r = run_ccx(out, tmp_path / "run")
    # the clamped midfoot, the posed bones and the cast carry the 2 N of the plate
    total = sum(r.table("total force", s, 1.0)[0] for s in ("N_MIDFOOT", "N_BONES_REF", "N_CAST"))
    assert total[2] == pytest.approx(-2.0, rel=1e-3)
