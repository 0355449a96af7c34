"""Bad input the review sweep of every command found handled late or in the program's words
(each ran its heavy work first, or named an internal parameter): now one line in the user's
words, exit 2, before any meshing or solving, and nothing written."""

import pytest
from typer.testing import CliRunner

from footfe.cli import _load_commands, app

_load_commands()

LATE = [
    (["export-inp", "README.md/deck.inp"], "the deck README.md/deck.inp:", "is a file, not a folder"),
    (["export-inp", "deck.inp", "--n-cells", "0"], "--n-cells must be a positive whole number, got 0", ""),
    (["export-inp", "deck.inp", "--mesh", "README.md"], "--mesh README.md: unsupported mesh file type '.md'", ""),
    (["export-inp", "deck.inp", "--mesh", "absent.inp"], "--mesh absent.inp: no such file", ""),
    (["export-inp", "deck.inp", "--increments", "0"], "--increments must be a positive whole number, got 0", ""),
    (["export-inp", "deck.inp", "--loads", "75,x"], "--loads: 'x' is not a number", ""),
    (["identify", "--images", "README.md", "--levels", "75"], "--images README.md: is a file", ""),
    (["study", "run", "README.md", "--out", "o"], "study file README.md: not a .toml file", ""),
    (["materials", "--stress", "piola"], "--stress must be kirchhoff or cauchy, got 'piola'", ""),
    (["verify", "--linear-solver", "umfpack"], "--linear-solver must be auto, pardiso or scipy, got 'umfpack'", ""),
]


@pytest.mark.parametrize("args, words, more", LATE, ids=[" ".join(a) for a, _, _ in LATE])
def test_checked_before_any_work_in_the_users_words(workdir, monkeypatch, no_heavy_work, args, words, more):
    monkeypatch.chdir(workdir)
    before = sorted(p.name for p in workdir.rglob("*"))
    res = CliRunner().invoke(app, args)
    lines = res.output.strip().splitlines()
    assert res.exit_code == 2, res.output
    assert len(lines) == 1 and lines[0].startswith(f"footfe {args[0]}") and words in lines[0] and more in lines[0]
    assert "n_target" not in lines[0] and "[" not in lines[0]
    assert sorted(p.name for p in workdir.rglob("*")) == before


def test_a_broken_mesh_file_is_one_line_not_meshios_exit(workdir, monkeypatch, capfd):
    """meshio prints why it cannot read a file and calls sys.exit(1); the command says it in
    one line and exits 2 (gait-instant --mesh exited 1 with meshio's 'Error:' line)."""
    from footfe.mesh.io import MeshFormatError, read_mesh

    (workdir / "foot.vtu").write_text("<VTKFile>broken")
    with pytest.raises(MeshFormatError, match="foot.vtu: not a readable vtu mesh"):
        read_mesh(workdir / "foot.vtu")
    assert capfd.readouterr() == ("", "")
    monkeypatch.chdir(workdir)
    res = CliRunner().invoke(app, ["gait-instant", "--mesh", "foot.vtu", "--out", "run"])
    lines = res.output.strip().splitlines()
    assert res.exit_code == 2 and len(lines) == 1, res.output
    assert lines[0].startswith("footfe gait-instant: foot.vtu: not a readable vtu mesh")
    assert not (workdir / "run").exists()
