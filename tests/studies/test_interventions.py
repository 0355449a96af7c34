"""Interventions beyond a flat mat (metatarsal pad, soft plug, total-contact top) on the
small block foot: spec errors, geometry against closed forms, the mesh's own landmarks
and the contact's own gap evaluation, and force conservation of the solves."""

import numpy as np
import pytest
from small_foot import MATERIALS, curved_small_foot, small_foot

from footfe.analysis import compile, run
from footfe.materials.models import Hyperfoam
from footfe.mesh.quality import cell_volumes, scaled_jacobian
from footfe.model import FoamMat, MetatarsalPad, SoftPlug, TotalContact
from footfe.studies import gait_instant_model
from footfe.studies.interventions import intervention_cases, mth_of_peak_pressure

MATS = dict(MATERIALS, mat=Hyperfoam(mu=0.5, alpha=4.0, beta=0.05))
GRF = (0.0, 0.0, 4.0)


def _problem(foot, **mat):
    spec = dict(thickness=4.0, layers=4, margin=2.0, element_size=1.0, friction=0.0)
    spec.update(mat)
    return compile(gait_instant_model(foot, grf_N=GRF, materials=MATS, mat=FoamMat(**spec)))


def _mat_cells(problem, tissue=("mat", "mat_plug")):
    return problem.mesh.cells[np.isin(problem.mesh.tissue, tissue)]


def test_specs_fail_with_the_reason():
    with pytest.raises(ValueError, match="height"):
        MetatarsalPad(height=0.0)
    with pytest.raises(ValueError, match="spike"):
        MetatarsalPad(height=10.0, length=30.0, width=12.0)
    with pytest.raises(ValueError, match="MTH1..MTH5"):
        SoftPlug(under="MTH6")
    with pytest.raises(ValueError, match="needs `under`"):
        SoftPlug()
    with pytest.raises(ValueError, match="stiffness_ratio"):
        SoftPlug(under="MTH2", stiffness_ratio=1.5)
    with pytest.raises(ValueError, match="max_rise"):
        TotalContact(max_rise=-1.0)
    with pytest.raises(ValueError, match="FoamMat.pad must be a MetatarsalPad"):
        FoamMat(pad=SoftPlug(under="MTH2"))
    foot = small_foot()
    with pytest.raises(ValueError, match="landmark 'MTH3_centre'"):
        _problem(foot, plug=SoftPlug(under="MTH3"))
    with pytest.raises(ValueError, match="holds no mat cell"):
        _problem(foot, plug=SoftPlug(centre_xy=(500.0, 0.0)))
    with pytest.raises(ValueError, match="flat FoamMat"):
        intervention_cases(foot, mat=FoamMat(contour=TotalContact()), build_mesh=False)


def test_pad_dome_has_its_specified_height_footprint_and_volume():
    foot = small_foot()
    pad = MetatarsalPad(height=1.0, length=8.0, width=8.0, behind=1.0)
    problem = _problem(foot, pad=pad)
    flat = _problem(foot)
    cells = _mat_cells(problem)
    # volume above the flat slab: closed form pi L W h / 12 of the (1 - r^2)^2 dome
    extra = cell_volumes(problem.mesh.points, cells).sum() - cell_volumes(flat.mesh.points, _mat_cells(flat)).sum()
    assert extra == pytest.approx(np.pi * 8.0 * 8.0 * 1.0 / 12.0, rel=0.01)
    top = np.unique(problem.contacts["mat"].triangles)  # the contact's master surface
    z = problem.mesh.points[top, 2]
    flat_top = np.median(z)
    rise = z - flat_top
    assert rise.max() == pytest.approx(pad.height, abs=1e-9)  # a grid node sits on the apex
    raised = problem.mesh.points[top[rise > 1e-9], :2]
    head = np.asarray(foot.landmarks["MTH2_centre"][:2])
    centre = head - [pad.behind + pad.length / 2, 0.0]
    r = np.linalg.norm((raised - centre) / [pad.length / 2, pad.width / 2], axis=1)
    assert r.max() < 1.0  # nothing raised outside the footprint ellipse
    span = raised.max(axis=0) - raised.min(axis=0)
    assert np.all(span >= np.array([pad.length, pad.width]) - 2 * 1.0)  # within an element of the rim
    weights = rise[rise > 1e-9]
    assert np.allclose((raised * weights[:, None]).sum(0) / weights.sum(), centre, atol=1e-6)
    # the unloaded foot starts on the dome (the contact's own gaps: 0 at the lowest skin
    # node, none negative); the apex between the 2 mm skin nodes reaches into the flat
    # sole z = 0 by 1 - (1 - (1/4)^2)^2 (nearest skin nodes 1 mm from the centre)
    gaps = problem.contacts["mat"].gaps()
    assert gaps.min() == pytest.approx(0.0, abs=1e-9)
    assert z.max() == pytest.approx(1.0 - (1.0 - 0.25**2) ** 2, abs=1e-9)
    assert scaled_jacobian(problem.mesh.points, cells, "hexahedron").min() > 0.5
    assert any("min scaled Jacobian" in n for n in problem.notes)


def test_soft_plug_sits_under_its_head_with_its_volume_and_material():
    foot = small_foot()
    plug = SoftPlug(under="MTH2", diameter=8.0, depth=2.0, stiffness_ratio=0.25)
    problem = _problem(foot, plug=plug)
    cells = _mat_cells(problem, ("mat_plug",))
    vol = cell_volumes(problem.mesh.points, cells)
    assert vol.sum() == pytest.approx(np.pi * 4.0**2 * 2.0, rel=0.05)  # cylinder, 1 mm cells
    centroid = (problem.mesh.points[cells].mean(axis=1) * vol[:, None]).sum(0) / vol.sum()
    assert np.allclose(centroid[:2], foot.landmarks["MTH2_centre"][:2], atol=1e-6)
    z = problem.mesh.points[np.unique(cells), 2]
    assert z.max() - z.min() == pytest.approx(2.0, abs=1e-9)  # from the top, two 1 mm layers
    soft, base = problem.materials["mat_plug"], problem.materials["mat"]
    assert np.allclose(np.asarray(soft.mu), 0.25 * np.asarray(base.mu))
    assert soft.K0 == pytest.approx(0.25 * base.K0)


def test_total_contact_top_follows_the_plantar_skin():
    foot = curved_small_foot()
    # a 1.3 mm mat grid does not line up with the 2 mm skin nodes: inside the outline the
    # columns are lowered under each node (measured max gap 0.0003 mm); the grid cells
    # straddling the outline carry the top on level beyond the skin (0.206 mm)
    tol_inside, tol_outline = 0.01, 0.25
    shaped = _problem(foot, contour=TotalContact(), element_size=1.3)
    flat = _problem(foot, element_size=1.3)
    contact = shaped.contacts["mat"]
    g_shaped, g_flat = contact.gaps(), flat.contacts["mat"].gaps()
    x = shaped.mesh.points[contact.points]
    outline = (np.abs(x[:, 0] - 12.0) > 12.0 - 1e-6) | (np.abs(x[:, 1] - 8.0) > 8.0 - 1e-6)
    assert g_shaped.min() >= -1e-9  # never inside the mat
    assert g_shaped[~outline].max() <= tol_inside
    assert g_shaped[outline].max() <= tol_outline
    assert g_flat.max() > 1.5  # the bowl: up to 2 mm above a flat top
    cells = _mat_cells(shaped)
    assert scaled_jacobian(shaped.mesh.points, cells, "hexahedron").min() > 0.5


@pytest.mark.parametrize("case, curved, element_size", [("soft_plug", False, None), ("total_contact", True, 3.0)])
def test_interventions_carry_the_applied_load(case, curved, element_size):
    # the metatarsal pad needs friction and about 2 min: the slow test below
    foot = curved_small_foot() if curved else small_foot()
    cases = intervention_cases(foot, grf_N=GRF, materials=MATS, increments=3, plug=SoftPlug(under="MTH2", diameter=8.0),
                               mat=FoamMat(thickness=4.0, layers=2, margin=2.0, friction=0.0, element_size=element_size))
    s = run(cases[case]).steps[0].summary
    mat = s["contacts"]["mat"]
    assert mat["total_force_N"][2] == pytest.approx(GRF[2], rel=1e-6)  # the mat carries the GRF
    assert np.allclose(mat["total_force_N"][:2], 0.0, atol=1e-6)
    assert s["grf_balance_rel"] <= 1e-6


@pytest.mark.slow
def test_metatarsal_pad_carries_the_applied_load_with_friction():
    # frictionless, a foot free to translate on a dome slides off it (no solve converged);
    # with friction 0.5 it holds: 82 Newton iterations, about 2 min (docs/model.md)
    cases = intervention_cases(small_foot(), grf_N=GRF, materials=MATS, increments=3,
                               mat=FoamMat(thickness=4.0, layers=2, margin=2.0, friction=0.5),
                               pad=MetatarsalPad(height=0.5, length=8.0, width=8.0, behind=1.0))
    s = run(cases["metatarsal_pad"]).steps[0].summary
    assert s["contacts"]["mat"]["total_force_N"][2] == pytest.approx(GRF[2], rel=1e-6)
    assert s["grf_balance_rel"] <= 1e-6


def test_plug_goes_under_the_head_of_peak_pressure():
    from footfe.analysis.results import ContactFields, RunResult, StepRecord
    from footfe.mesh.core import FootMesh

    foot = small_foot()
    heads = {"MTH1_centre": [14.0, 2.0, 6.0], "MTH2_centre": [14.0, 8.0, 6.0], "MTH3_centre": [14.0, 14.0, 6.0]}
    foot = FootMesh(foot.points, foot.cells, foot.tissue, foot.bone, node_sets=foot.node_sets,
                    surface_sets=foot.surface_sets, landmarks=heads)
    nodes = np.asarray(foot.node_sets["plantar"])
    for target, xy in (("MTH3", (15.0, 13.0)), ("MTH1", (12.0, 3.0))):
        # a constructed pressure field peaking at the plantar node nearest xy
        pressure = np.exp(-np.linalg.norm(foot.points[nodes, :2] - xy, axis=1))
        fields = ContactFields(nodes, pressure, np.zeros_like(pressure), np.zeros((len(nodes), 3)))
        result = RunResult([StepRecord("s", {}, np.zeros((foot.n_points, 3)), contacts={"floor": fields})], {}, [], 0.0)
        assert mth_of_peak_pressure(result, foot) == target
    with pytest.raises(ValueError, match="no contact fields"):
        mth_of_peak_pressure(RunResult([StepRecord("s", {}, None)], {}, [], 0.0), foot)
