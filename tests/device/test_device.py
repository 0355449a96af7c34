"""Piston calibration, loading protocol and thickness strain of the MRI loading device."""

import doctest
import importlib
import warnings

import numpy as np
import pytest

from footfe.anatomy import LabelTable
from footfe.device.piston import (
    PSI_TO_MPA,
    SEAL_LIMIT_MPA,
    STUDY_HORIZONTAL_AREA,
    STUDY_VERTICAL_AREA,
    PistonCalibration,
)
from footfe.device.protocol import PHASES, SealPressureWarning, build_protocol
from footfe.device.thickness import surface_thickness, thickness_series, thickness_strain, tissue_thickness
from footfe.gait.scheme import LoadingScheme
from footfe.imaging.image import Image

TABLE = LabelTable.default()


# ----------------------------------------------------------------------------- piston
def test_calibration_recovers_area_intercept_and_r2():
    rng = np.random.default_rng(7)
    p = np.linspace(0.2, 3.0, 15)
    f = STUDY_VERTICAL_AREA * p + 12.0 + rng.normal(0, 4.0, p.size)
    cal = PistonCalibration.fit(p, f, name="vertical")
    assert cal.area == pytest.approx(STUDY_VERTICAL_AREA, rel=5e-3)
    assert cal.intercept == pytest.approx(12.0, abs=6.0)
    # R^2 from its definition
    pred = cal.area * p + cal.intercept
    r2 = 1 - ((f - pred) ** 2).sum() / ((f - f.mean()) ** 2).sum()
    assert cal.r2 == pytest.approx(r2, rel=1e-9) and cal.r2 > 0.999
    assert cal.force(cal.pressure_for(700.0)) == pytest.approx(700.0)
    origin = PistonCalibration.fit(p, STUDY_HORIZONTAL_AREA * p, through_origin=True)
    assert origin.area == pytest.approx(STUDY_HORIZONTAL_AREA) and origin.intercept == 0 and origin.r2 == pytest.approx(1.0)
    with pytest.raises(ValueError, match="two distinct"):
        PistonCalibration.fit([1.0, 1.0], [5.0, 6.0])
    with pytest.raises(ValueError, match="3 pressures but 2 forces"):
        PistonCalibration.fit([1, 2, 3], [1, 2])


def test_seal_limit_is_500_psi():
    assert SEAL_LIMIT_MPA == pytest.approx(3.447, abs=1e-3)
    assert 500 * PSI_TO_MPA == SEAL_LIMIT_MPA


# ----------------------------------------------------------------------------- protocol
def test_protocol_staged_order_and_pressures():
    prot = build_protocol(vertical=800.0, horizontal=120.0, angle=15.0)
    assert len(prot.steps) == 16 and prot.insert_angle == 15.0
    for level in (25.0, 50.0, 75.0, 100.0):
        st = [s for s in prot.steps if s.level == level]
        assert [s.phase for s in st] == list(PHASES)
        v, h = 800 * level / 100, 120 * level / 100
        assert [(s.vertical_n, s.horizontal_n) for s in st] == [(v / 2, 0), (v / 2, h / 2), (v, h / 2), (v, h)]
        # force = pressure x area
        for s in st:
            assert s.vertical_mpa * STUDY_VERTICAL_AREA == pytest.approx(s.vertical_n)
            assert s.horizontal_mpa * STUDY_HORIZONTAL_AREA == pytest.approx(s.horizontal_n)
    assert not prot.warnings


def test_protocol_warns_above_seal_limit_and_uses_calibration():
    cal = PistonCalibration(area=400.0, intercept=20.0, name="vertical")
    with pytest.warns(SealPressureWarning, match="exceeds 3.45 MPa"):
        prot = build_protocol(vertical=1500.0, horizontal=100.0, angle=0.0, vertical_piston=cal)
    over = [s for s in prot.steps if s.over_limit]
    # (1500 - 20) / 400 = 3.7 MPa at 100 %; 75 %: (1125 - 20)/400 = 2.76 MPa, fine
    assert {s.level for s in over} == {100.0}
    assert prot.steps[-1].vertical_mpa == pytest.approx((1500 - 20) / 400)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        build_protocol(vertical=500.0, horizontal=50.0, angle=-20.0)
    with pytest.raises(ValueError, match="needs its angle"):
        build_protocol(vertical=500.0, horizontal=50.0)
    with pytest.raises(ValueError, match="vertical force"):
        build_protocol(vertical=-1.0, horizontal=0.0)


def test_protocol_from_scheme():
    sc = LoadingScheme.from_rows("S2", [{"vertical_N": 700.0, "horizontal_N": 90.0, "angle_deg": 5.0}])
    prot = build_protocol(sc)
    assert prot.subject == "S2" and prot.vertical == 700.0 and prot.insert_angle == 5.0


# ----------------------------------------------------------------------------- thickness
def _foot(nz=60, dz=0.5, skin=2, fat_top=30, bone_top=45, dome=False):
    """Label volume: skin then fat from the plantar side, MT2 bone starting at index fat_top."""
    lab = np.zeros((20, 16, nz), int)
    lab[:, :, 0:skin] = 1
    lab[:, :, skin:fat_top] = 2
    lab[:, :, fat_top:] = 3
    lab[6:14, 4:12, fat_top:bone_top] = 12  # MT2
    if dome:  # one column of the bone reaches 3 voxels lower: the minimum must find it
        lab[10, 8, fat_top - 3 : fat_top] = 12
    return lab


def test_thickness_of_a_known_slab():
    lab = _foot()
    img = Image(lab, spacing=(0.8, 0.8, 0.5))
    assert tissue_thickness(img, TABLE) == pytest.approx(30 * 0.5)
    dome = Image(_foot(dome=True), spacing=(0.8, 0.8, 0.5))
    assert tissue_thickness(dome, TABLE) == pytest.approx(27 * 0.5)


def test_thickness_independent_of_axis_order_and_flip():
    lab = _foot()
    # loading axis stored along index 0 and pointing the other way (dorsal slices first)
    arr = np.moveaxis(lab, 2, 0)[::-1]
    direction = np.column_stack([(0, 0, -1.0), (1.0, 0, 0), (0, 1.0, 0)])  # index 0 -> -z
    img = Image(arr, spacing=(0.5, 0.8, 0.8), origin=(0, 0, 100.0), direction=direction)
    assert tissue_thickness(img, TABLE) == pytest.approx(15.0)
    # with the plate as reference: plate 2 mm below the skin surface
    skin_face = 100.0 - (arr.shape[0] - 1) * 0.5 - 0.25
    assert tissue_thickness(img, TABLE, plate=skin_face - 2.0) == pytest.approx(17.0)
    with pytest.raises(ValueError, match="not parallel"):
        tissue_thickness(img, TABLE, axis=(0, 1, 1))


def test_strain_series_eq_2_1():
    levels = {0: 30, 25: 26, 50: 23, 100: 18}  # fat voxels under the bone at each load level
    vols = {lv: Image(_foot(fat_top=2 + n, bone_top=2 + n + 10), spacing=(1, 1, 0.5)) for lv, n in levels.items()}
    out = thickness_series(vols, TABLE)
    t0 = (30 + 0) * 0.5 + 2 * 0.5  # skin + fat
    for lv, n in levels.items():
        ti = (n + 2) * 0.5
        assert out[lv]["thickness_mm"] == pytest.approx(ti)
        assert out[lv]["strain_pct"] == pytest.approx(100 * (t0 - ti) / t0)
    assert out[0]["strain_pct"] == 0.0
    assert thickness_strain(10.0, [10.0, 7.5]).tolist() == [0.0, 25.0]
    with pytest.raises(ValueError, match="no voxel of bone MT3"):
        tissue_thickness(vols[0], TABLE, bone="MT3")


@pytest.mark.parametrize("name", ["footfe.device", "footfe.device.piston", "footfe.device.protocol", "footfe.device.thickness"])
def test_docstring_examples(name):
    assert doctest.testmod(importlib.import_module(name)).failed == 0


def test_thickness_on_the_phantom_matches_its_design():
    """The SDF phantom (footfe.phantom, built to a prescribed sub-MTH2 soft tissue) measured by this module."""
    from dataclasses import replace

    from footfe.phantom import Forefoot

    ff = Forefoot()
    c = ff.landmarks()["MTH2_centre"]
    box = [[c[0] - 10.0, c[1] - 8.0, 0.0], [c[0] + 10.0, c[1] + 8.0, 26.0]]  # around the MTH2 head
    design = ff.rays[1].sub_head_soft_tissue
    compressed = ff.with_(rays=tuple(replace(r, sub_head_soft_tissue=6.0) if i == 1 else r for i, r in enumerate(ff.rays)))
    vols = {0: ff.rasterize(spacing=(0.5, 0.5, 0.25), bounds=box), 100: compressed.rasterize(spacing=(0.5, 0.5, 0.25), bounds=box)}
    out = thickness_series(vols, TABLE)
    assert out[0]["thickness_mm"] == pytest.approx(design, abs=0.25)  # one z voxel
    assert out[100]["thickness_mm"] == pytest.approx(6.0, abs=0.25)
    assert out[100]["strain_pct"] == pytest.approx(100 * (design - 6.0) / design, abs=100 * 0.5 / design)
    # the plate of the phantom is z = 0, under the skin: same thickness
    assert tissue_thickness(vols[0], TABLE, plate=0.0) == pytest.approx(out[0]["thickness_mm"])


def _sole(f, n=12, size=30.0):
    """A plantar surface z = f(x, y) as triangles of an n x n grid (mm)."""
    g = np.linspace(0.0, size, n + 1)
    X, Y = np.meshgrid(g, g, indexing="ij")
    P = np.stack([X, Y, f(X, Y)], axis=-1)
    a, b, c, d = P[:-1, :-1], P[1:, :-1], P[1:, 1:], P[:-1, 1:]
    return np.concatenate([np.stack([a, b, c], -2).reshape(-1, 3, 3), np.stack([a, c, d], -2).reshape(-1, 3, 3)])


def test_surface_thickness_over_a_tilted_sole_and_rotated():
    """A plane sole z = 2 + 0.1 x - 0.05 y (exact on linear triangles) under a bone's nodes at
    known heights: thickness = min(z_node - z_sole) in closed form, the same after rotating
    the whole configuration and the loading axis; nodes outside the sole are skipped."""
    sole = lambda x, y: 2.0 + 0.1 * x - 0.05 * y  # noqa: E731
    tri = _sole(sole)
    rng = np.random.default_rng(3)
    xy = rng.uniform(1.0, 29.0, (40, 2))
    z = sole(xy[:, 0], xy[:, 1]) + rng.uniform(4.0, 9.0, 40)
    bone = np.column_stack([xy, z])
    expected = float((z - sole(xy[:, 0], xy[:, 1])).min())
    outside = np.array([[45.0, 10.0, 0.5]])  # over no triangle: not a column of the sole
    assert surface_thickness(tri, np.vstack([bone, outside])) == pytest.approx(expected, abs=1e-12)
    from scipy.spatial.transform import Rotation

    R = Rotation.from_rotvec([0.3, -0.5, 0.2]).as_matrix()
    assert surface_thickness(tri @ R.T, bone @ R.T, axis=R[:, 2]) == pytest.approx(expected, abs=1e-9)
    with pytest.raises(ValueError, match="no bone point"):
        surface_thickness(tri, outside)


def test_surface_and_voxel_thickness_agree_on_a_slab():
    """The same foot as a label volume (tissue_thickness) and as its surface: the sole at the
    lower face of the lowest voxel, the bone's nodes at its voxels' lower faces."""
    lab = _foot()
    sp = (0.8, 0.8, 0.5)
    t_img = tissue_thickness(Image(lab, spacing=sp), TABLE)
    k_sole = int(np.argmax(lab.any(axis=(0, 1))))
    bone = np.argwhere(lab == TABLE.label_of_bone("MT2")) * np.array(sp) - np.array([0, 0, 0.5 * sp[2]])
    tri = _sole(lambda x, y: np.full_like(x, k_sole * sp[2] - 0.5 * sp[2]), size=lab.shape[0] * sp[0])
    assert surface_thickness(tri, bone) == pytest.approx(t_img, abs=1e-12)
