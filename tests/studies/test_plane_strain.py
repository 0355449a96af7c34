"""2D plane-strain ray model: closed form, convergence measures, density study, ripples."""

import numpy as np
import pytest

from footfe import materials as mats
from footfe.mesh import FootMesh
from footfe.studies.convergence import richardson
from footfe.studies.plane_strain import (
    DENSITIES,
    PlaneStrainRay,
    density_study,
    DensityStudy,
    layered_materials,
    section_labels,
    section_mesh,
    uniform_materials,
)
from footfe.studies.plane_strain_ripples import graded_transition, profile_ripple, ripple_study


# ----------------------------------------------------------------- closed form
def _block(W=10.0, H=5.0, nx=10, ny=5):
    """A soft W x H block (mm) under a one-cell rigid layer ("bone"), bottom on the floor."""
    import felupe as fem

    r = fem.Rectangle(b=(W, H + H / ny), n=(nx + 1, ny + 2))
    c = r.points[r.cells].mean(1)
    top = c[:, 1] > H
    p = r.points
    bottom = np.flatnonzero(p[:, 1] == 0)
    lines = np.array([[i, j] for i, j in zip(bottom[:-1], bottom[1:])])
    return FootMesh(p, r.cells, np.where(top, "bone", "soft"), np.where(top, "plate", ""), cell_type="quad",
                    node_sets={"plantar": bottom, "proximal": np.zeros(0, int),
                               "symmetry": np.flatnonzero(p[:, 0] == 0)},
                    surface_sets={"plantar": lines})


@pytest.mark.parametrize("name,travel", [("toe", 1.0), ("fat", 1.5), ("skin", 0.5)])
def test_block_on_frictionless_floor_matches_plane_strain_closed_form(name, travel):
    """A homogeneous block pressed onto the rigid frictionless floor by a frictionless
    plate (``carry_x=False``): the FE state is the planar (plane-strain) mode
    ``(l, 1, s)`` of footfe.materials (written independently). The floor force per mm
    thickness equals ``-P_1(l) W`` with ``l`` the block's FE height ratio (the floor
    penalty's penetration, ~1e-8 mm at penalty 1e7, enters through ``l``), to 1e-6."""
    W, H = 10.0, 5.0
    mesh = _block(W, H)
    mat = mats.get(name)
    model = PlaneStrainRay(mesh, {"soft": mat, "bone": mats.get("bone")}, penalty=1e7, carry_x=False)
    res = model.solve(travel=travel, increments=4)
    u = model.bodies.field[0].values
    uz_bottom = u[mesh.node_sets["plantar"], 1]
    lam = (H - travel - uz_bottom.mean()) / H
    exact = mats.planar(mat, [lam])
    assert np.ptp(uz_bottom) < 1e-6 * travel  # the bottom stays flat
    assert res.force_N == pytest.approx(-exact.nominal[0, 0] * W, rel=1e-6)
    # the free (x) stretch, from the far edge, and the pressure profile: uniform sigma_zz
    edge = np.isclose(mesh.points[:, 0], W) & (mesh.points[:, 1] <= H + 1e-9)
    s = 1 + u[: mesh.n_points][edge, 0].mean() / W
    assert s == pytest.approx(exact.stretches[0, 2], rel=1e-6)
    sigma = -exact.cauchy[0, 0]
    inner = (res.x_mm > 0) & (res.x_mm < W)
    assert res.pressure_MPa[inner] == pytest.approx(np.full(inner.sum(), sigma), rel=1e-5)
    assert res.peaks["soft"]["pressure"]["value"] == pytest.approx(-np.trace(np.diag(exact.cauchy[0])) / 3, rel=1e-5)


# ----------------------------------------------------------------- measures
def test_richardson_recovers_known_order_and_limit():
    h = np.array([2.0, 1.3, 0.7, 0.45])  # uneven refinement ratios
    est = richardson(h, 1.5 - 0.3 * h**1.7)
    assert est.converging
    assert est.order == pytest.approx(1.7, abs=1e-9) and est.value == pytest.approx(1.5, abs=1e-12)
    # only the three finest are used: a wrong coarse value changes nothing
    f = 1.5 - 0.3 * h**1.7
    f[0] = 99.0
    assert richardson(h, f).value == pytest.approx(1.5, abs=1e-12)


def test_richardson_refuses_oscillating_sequences():
    est = richardson([1.0, 0.5, 0.25], [1.0, 1.2, 1.1])
    assert not est.converging and np.isnan(est.value) and "oscillating" in est.reason
    with pytest.raises(ValueError):
        richardson([1.0, 0.5], [1.0, 1.1])


def test_richardson_reports_missing_values_instead_of_raising():
    """A NaN among the three finest values (a mesh without that tissue or contact) is a
    reported row, not an error; a NaN on a coarser mesh is not used at all."""
    est = richardson([1.0, 0.5, 0.25], [1.0, float("nan"), 1.1])
    assert not est.converging and np.isnan(est.value) and est.reason == "no value on 1 of the 3 finest meshes"
    h = np.array([2.0, 1.3, 0.7, 0.45])
    f = 1.5 - 0.3 * h**1.7
    f[0] = np.nan
    assert richardson(h, f).value == pytest.approx(1.5, abs=1e-12)


def test_density_study_reports_a_row_with_no_value():
    """``DensityStudy.richardson`` / ``table`` / ``to_dict`` with a quantity missing on one
    mesh (no PH2-base contact on the coarsest, say): that row says so, the others extrapolate."""
    from footfe.studies.plane_strain import SectionResult

    def res(n, h, f, x2):  # plantar nodes at x = 40 and x2 mm (PH2 base at 52)
        return SectionResult(n_cells=n, h_mm=h, h_mth2_mm=h, travel_mm=3.8, force_N=f, peak_pressure_MPa=0.4,
                             peak_pressure_x_mm=40.0, x_mm=np.array([40.0, x2]), pressure_MPa=np.array([0.4, 0.2]),
                             peaks={}, landmarks_x_mm={"PH2_base_centre": 52.0, "MTH2_centre": 40.0})

    hs = np.array([1.4, 0.8, 0.45])
    study = DensityStudy([res(1000, hs[0], 9 - hs[0] ** 0.7, 60.0), res(3000, hs[1], 9 - hs[1] ** 0.7, 52.0),
                          res(12000, hs[2], 9 - hs[2] ** 0.7, 51.0)], 3.8)
    rich = study.richardson()
    assert rich["floor force N/mm"].value == pytest.approx(9.0, abs=1e-9)
    near = [k for k, e in rich.items() if "within 5 mm" in k][0]
    assert rich[near].reason == "no value on 1 of the 3 finest meshes"
    assert "no value on 1 of the 3 finest meshes" in study.table()
    assert study.to_dict()["richardson"][near]["value"] is None


# ----------------------------------------------------------------- the section
@pytest.fixture(scope="module")
def labels():
    return section_labels()  # the study's resolution, 0.25 mm: a few seconds


def test_graded_transition_layers_and_parameters(labels):
    mesh = section_mesh(*labels, 1160)
    g, m = graded_transition(mesh, layered_materials(), layers=3)
    names = [f"skin-fat:{k}" for k in (1, 2, 3)]
    assert all(np.any(g.tissue == n) for n in names)
    assert np.count_nonzero(np.char.startswith(g.tissue, "skin-fat") | (g.tissue == "fat")) == np.count_nonzero(
        mesh.tissue == "fat")
    mu = [m[n].mu[0] for n in names]
    skin, fat = mats.get("skin"), mats.get("fat")
    assert skin.mu[0] > mu[0] > mu[1] > mu[2] > fat.mu[0]
    assert mu[1] == pytest.approx(np.sqrt(skin.mu[0] * fat.mu[0]))  # the middle layer: geometric mean
    # layer 1 touches the skin, layer 2 does not
    skin_nodes = np.unique(g.cells[g.tissue == "skin"])
    assert np.isin(g.cells[g.tissue == names[0]], skin_nodes).any(axis=1).all()
    assert not np.isin(g.cells[g.tissue == names[1]], skin_nodes).any()


def test_section_force_balance_and_outputs(labels):
    mesh = section_mesh(*labels, 1160)
    model = PlaneStrainRay(mesh, layered_materials())
    res = model.solve(travel=3.0, increments=3)
    f = model.nodal_floor_forces()
    # the floor reaction is the sum of the nodal contact forces; the bones carry the same
    assert f[:, 1].sum() == pytest.approx(res.force_N, rel=1e-10)
    r = model.solver.r.reshape(-1, 2)[model.moving].sum(0)
    assert -r[1] == pytest.approx(res.force_N, rel=1e-8)
    assert abs(f[:, 0].sum()) < 1e-9 * res.force_N  # frictionless: no shear
    assert res.peak_pressure_MPa > 0 and set(res.peaks) >= {"skin", "fat", "muscle", "toe"}
    for t, q in res.peaks.items():  # max(-tr/3) is -min(tr/3), at the same element
        assert q["von_mises"]["value"] >= 0
        assert q["pressure"]["value"] == -q["i1_third"]["value"] and q["pressure"]["x"] == q["i1_third"]["x"], t


def test_force_converges_over_the_coarse_densities(labels):
    """Floor force at the study's two coarse densities within 1 % (the study: 9.00 / 9.04 N,
    0.4 %; measured 0.2 % at 3.95 mm travel) when every density is fitted to the one
    smoothed outline (OUTLINE_SIGMA_MM). Fitted to the raw voxel boundaries instead (the
    old default) a finer mesh follows terraces a coarse one cuts, above all the dip under
    the PH2 tip, and the force changes by 2.6 % at 3.8 mm travel: at least twice as much."""
    study = density_study((1160, 3633), labels=labels[0], landmarks=labels[1])
    raw = density_study((1160, 3633), travel=3.8, labels=labels[0], landmarks=labels[1], outline_sigma=0.0)
    assert study.force_spread() < 0.01, study.values("force_N")
    assert raw.force_spread() > 2 * study.force_spread(), (raw.values("force_N"), study.values("force_N"))


@pytest.mark.slow
def test_force_within_2_percent_across_the_study_densities():
    """Table 4.4's acceptance: the floor force over the study's three densities within 2 %
    ((max - min) / mean; the study 0.8 %; measured 0.3 %, it was 4.4 % on the raw voxel
    outline)."""
    study = density_study(DENSITIES[:3])
    assert study.force_spread() <= 0.02, study.values("force_N")


def test_ripple_study_layered_ripples_uniform_does_not(labels):
    """The study's finding on a 600-cell section: the layered materials' plantar pressure
    ripples (measured RMS 6.4 kPa), the uniform material's hardly (1.2 kPa); each ripple is
    measured inside the contact interval, 3 mm (the fit's width) from its ends."""
    rs = ripple_study((600,), travel=2.5, increments=3, layers=2, labels=labels[0], landmarks=labels[1])
    rip = rs.ripples()
    assert set(rip) == {"layered", "uniform", "graded"} and "graded" in rs.table()
    assert rip["layered"][0]["rms"] > 3 * rip["uniform"][0]["rms"], rip
    for v, (r,) in rs.results.items():
        on = r.x_mm[r.pressure_MPa > 0]
        measured = profile_ripple(r).x
        assert measured.min() >= on.min() + 3.0 and measured.max() <= on.max() - 3.0, v


def test_ripple_study_takes_the_floor_friction(labels):
    """``model_options`` reach every solve: the uniform section with friction 0.5 gives the
    density study's force for the same model, and differs from the frictionless one."""
    opts = {"friction": 0.5}
    rub = ripple_study((300,), travel=2.5, increments=3, variants=("uniform",), labels=labels[0],
                       landmarks=labels[1], model_options=opts).results["uniform"][0]
    ref = density_study((300,), travel=2.5, increments=3, materials=uniform_materials(), variant="uniform",
                        labels=labels[0], landmarks=labels[1], model_options=opts).results[0]
    free = ripple_study((300,), travel=2.5, increments=3, variants=("uniform",), labels=labels[0],
                        landmarks=labels[1]).results["uniform"][0]
    assert rub.force_N == pytest.approx(ref.force_N, rel=1e-9)
    assert abs(rub.force_N - free.force_N) > 1e-3 * free.force_N


@pytest.mark.parametrize("name", ["convergence", "plane_strain", "plane_strain_ripples"])
def test_doctest(name):
    import doctest
    import importlib

    mod = importlib.import_module(f"footfe.studies.{name}")
    res = doctest.testmod(mod, optionflags=doctest.ELLIPSIS)
    assert res.attempted > 0 and res.failed == 0
