"""Study presets, registry, property table, compression curves and the ``footfe materials`` CLI."""

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from footfe.materials import (
    PRESETS,
    Hyperfoam,
    Ogden,
    Rigid,
    compression_curves,
    get,
    plot_compression_curves,
    property_table,
    register,
    uniaxial,
)

STUDY = {
    "skin": (0.2325, 21.64),
    "fat": (0.00073, 17.97),
    "muscle": (0.1676, 25.65),
    "toe": (0.0143, 7.3),
    "heel_stiff": (0.01904, 10.92),
    "heel_mean": (0.0143, 7.3),
    "heel_soft": (0.0053, 7.48),
}


@pytest.mark.parametrize("name", STUDY)
def test_tissue_presets_match_study(name):
    m = get(name)
    assert isinstance(m, Ogden) and m.name == name
    assert (m.mu, m.alpha, m.D) == ((STUDY[name][0],), (STUDY[name][1],), (6.993,))


def test_poron_presets():
    p = get("poron_printed")
    assert isinstance(p, Hyperfoam)
    assert p.mu == (0.147, 0.233, 0.260) and p.alpha == (4.613, 4.916, 4.528)
    assert p.beta == (-0.029, -0.056, -0.30)
    assert p.nu_terms[2] == pytest.approx(-0.75)
    assert get("poron_beta3_0.030").beta == (-0.029, -0.056, -0.030)
    assert get("poron").beta == p.beta
    assert isinstance(get("bone"), Rigid)


def test_registry():
    with pytest.raises(ValueError, match="unknown material preset 'cartilage'.*skin"):
        get("cartilage")
    with pytest.raises(ValueError, match="already exists"):
        register("skin", get("fat"))
    with pytest.raises(TypeError):
        PRESETS["x"] = get("fat")  # read-only view


def test_property_table_values():
    rows = {r["name"]: r for r in property_table()}
    assert set(rows) == set(PRESETS)
    skin = rows["skin"]
    K = 2 / 6.993
    assert skin["K0"] == pytest.approx(K) and skin["mu0"] == 0.2325
    assert skin["nu0"] == pytest.approx((3 * K - 2 * 0.2325) / (6 * K + 2 * 0.2325))
    assert 0.17 < skin["nu0"] < 0.19  # far from incompressible
    assert skin["E0"] == pytest.approx(2 * 0.2325 * (1 + skin["nu0"]))  # E = 2 mu (1 + nu)
    assert rows["fat"]["nu0"] > 0.498
    assert rows["poron"]["K0"] == pytest.approx(sum(2 * m * (1 / 3 + b) for m, b in zip(
        (0.147, 0.233, 0.260), (-0.029, -0.056, -0.30))))
    assert math.isnan(rows["bone"]["mu0"]) and rows["bone"]["model"] == "rigid"
    assert {"name", "model", "mu0", "K0", "nu0", "E0", "stable", "stability", "first_unstable"} <= set(skin)


def test_soft_tissue_instability_starts_where_J_drops_below_half():
    # d2U/d(lnJ)^2 = 2J(2J-1)/D < 0 for J < 1/2: the reported uniaxial compression limit of each
    # Ogden preset is the first sampled state with J < 1/2
    for name in STUDY:
        eps = property_table([name])[0]["first_unstable"][("uniaxial", "compression")]
        J = uniaxial(get(name), [1 + eps, 1 + eps + 0.01]).J
        assert J[0] < 0.5 <= J[1]


def test_compression_curves_and_plot(tmp_path):
    eps = np.linspace(0, 0.6, 7)
    curves = compression_curves(["heel_soft", get("poron")], eps)
    assert [c.name for c in curves] == ["heel_soft", "poron"]
    np.testing.assert_allclose(curves[0].stress, -uniaxial(get("heel_soft"), 1 - eps).nominal[:, 0])
    assert np.all(np.diff(curves[1].stress) > 0) and curves[0].stress[0] == 0
    out = plot_compression_curves(curves, tmp_path / "c.png", log=True)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(ValueError, match="PNG"):
        plot_compression_curves(["skin"], tmp_path / "c.pdf")
    with pytest.raises(ValueError, match="does not exist"):
        plot_compression_curves(["skin"], tmp_path / "missing" / "c.png")
    with pytest.raises(ValueError, match=r"\[0, 1\)"):
        compression_curves(["skin"], [0.2, 1.2])
    with pytest.raises(ValueError, match="rigid"):
        compression_curves(["bone"])


def test_cli(tmp_path):
    from footfe.cli import _load_commands, app

    _load_commands()
    runner = CliRunner()
    png = tmp_path / "curves.png"
    res = runner.invoke(app, ["materials", "--curves", str(png)])
    assert res.exit_code == 0, res.output
    assert "skin" in res.output and "poron_beta3_0.030" in res.output and png.stat().st_size > 0
    res = runner.invoke(app, ["materials", "skin", "fat", "--json"])
    rows = json.loads(res.stdout)  # the whole-command time line goes to stderr
    assert [r["name"] for r in rows] == ["skin", "fat"] and rows[0]["nu0"] == pytest.approx(get("skin").nu0)
    res = runner.invoke(app, ["materials", "cartilage"])
    assert res.exit_code == 2 and "unknown material preset" in res.output


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: Ogden(mu=(0.1, -0.3), alpha=(2.0, -2.0)), "mu0"),
        (lambda: Ogden(mu=(0.1, 0.1, 0.1, 0.1), alpha=(2.0, 2.0, 2.0, 2.0)), "order N must be 1..3"),
        (lambda: Ogden(mu=0.1, alpha=0.0), "alpha_1 must be non-zero"),
        (lambda: Ogden(mu=(0.1, 0.2), alpha=(2.0, 3.0), D=(0.1, 0.1, 0.1)), "at most 2"),
        (lambda: Hyperfoam(mu=0.1, alpha=2.0, beta=-0.4), "beta_1 must be > -1/3"),
        (lambda: Hyperfoam(mu=(0.1, 0.2), alpha=(2.0, 3.0), beta=0.1), "beta must have 2"),
        (lambda: Hyperfoam(mu=0.1, alpha=float("inf"), beta=0.1), "alpha must be finite"),
    ],
)
def test_more_bad_parameters(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_property_table_accepts_materials_and_names():
    rows = property_table(["skin", Ogden(mu=0.5, alpha=2.0, name="custom")], stability=False)
    assert [r["name"] for r in rows] == ["skin", "custom"] and "stable" not in rows[0]
    assert rows[1]["nu0"] == 0.5 and rows[1]["K0"] == math.inf and rows[1]["E0"] == pytest.approx(1.5)
    with pytest.raises(ValueError, match="unknown material preset"):
        property_table(["nope"])
    with pytest.raises(ValueError, match="expected preset names or Material"):
        property_table([3.0])
