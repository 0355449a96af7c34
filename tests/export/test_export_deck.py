"""The Abaqus / CalculiX deck of a scenario model: contents, dialects, geometry of the
rigid tools (checks that need no CalculiX)."""

import re

import numpy as np
import pytest

from footfe.export.cases import domed_block_model
from footfe.export.inp import export_model, material_lines
from footfe.materials import get
from footfe.materials.models import Ogden
from footfe.model.spec import Model


def test_material_lines_ogden_order3_and_hyperfoam_poisson():
    lines = material_lines("M", Ogden(mu=(0.1, -0.2, 0.3), alpha=(2.0, -2.0, 4.0), D=(1.0, 0.5, 0.25)))
    assert lines[1] == "*HYPERELASTIC, OGDEN, N=3"
    # Abaqus layout: mu1, alpha1, mu2, alpha2, mu3, alpha3, D1, D2 / D3
    assert lines[2].split(", ") == ["0.1", "2", "-0.2", "-2", "0.3", "4", "1", "0.5"] and lines[3] == "0.25"
    foam = material_lines("P", get("poron_printed"))
    assert foam[1] == "*HYPERFOAM, N=3"
    vals = [float(v) for v in ", ".join(foam[2:]).split(", ")]
    # the deck takes Poisson's ratios: nu = beta / (1 + 2 beta), beta = -0.029, -0.056, -0.30
    np.testing.assert_allclose(vals[6:], [-0.029 / 0.942, -0.056 / 0.888, -0.75], rtol=1e-9)
    np.testing.assert_allclose(vals[:6], [0.147, 4.613, 0.233, 4.916, 0.260, 4.528])


def _nodes(text):
    """All ``*NODE`` rows (id, x, y, z) of a deck, in file order."""
    rows, inside = [], False
    for line in text.splitlines():
        if line.startswith("*"):
            inside = line.strip() == "*NODE"
        elif inside and line.strip():
            rows.append([float(v) for v in line.split(",")])
    return np.array(rows)


def test_dialects_differ_only_where_documented():
    model = domed_block_model(get("toe"), [0.5, 1.0], h=4.0, friction=0.5)
    abq = export_model(model, "abaqus").text
    ccx = export_model(model, "calculix").text
    assert "TYPE=C3D8H, ELSET=fat" in abq and "TYPE=C3D8, ELSET=fat" in ccx
    assert re.search(r"\*RIGID BODY, REF NODE=\d+, ELSET=T_PLATE", abq)
    assert re.search(r"\*RIGID BODY, ELSET=T_PLATE, REF NODE=\d+, ROT NODE=\d+", ccx)
    assert "*FRICTION, ELASTIC SLIP=" in abq and "*FRICTION\n0.5, " in ccx
    for text in (abq, ccx):
        assert text.count("*STEP, NLGEOM") == 2 and text.count("*END STEP") == 2
        assert "*CLOAD\n" in text and ", 3, 0.5\n" in text and ", 3, 1\n" in text
        # nodes 1..n are the mesh's points, in order, to 12 digits
        xyz = _nodes(text)[: model.mesh.n_points]
        np.testing.assert_array_equal(xyz[:, 0], np.arange(1, model.mesh.n_points + 1))
        np.testing.assert_allclose(xyz[:, 1:], model.mesh.points, rtol=1e-11, atol=1e-11)


def test_slave_surface_is_the_contact_candidates():
    model = domed_block_model(get("toe"), [0.5], h=4.0, radius=1e12)  # flat: 4 mm edges
    deck = export_model(model, "calculix", penalty="estimate")
    m = model.mesh
    cand = np.setdiff1d(m.node_sets["plantar"], m.node_sets["proximal"])
    assert set(deck.slaves["plate"] - 1) == set(cand)
    # the penalty slope: factor 10 times E0 of the tissue over the skin edge (4 mm)
    toe = get("toe")
    E0 = 9 * toe.K0 * toe.mu0 / (3 * toe.K0 + toe.mu0)
    assert deck.contact_slope["plate"] == pytest.approx(10 * E0 / 4.0, rel=1e-9)


def _volumes(text, etype):
    xyz = _nodes(text)[:, 1:]
    m = re.search(rf"\*ELEMENT, TYPE={etype}, ELSET=(\S+)\n(.*?)\n\*", text, re.S)
    conn = np.array([[int(v) for v in line.split(",")[1:]] for line in m.group(2).splitlines()]) - 1
    x = xyz[conn]
    if etype == "C3D6":  # wedge: triple product at the bottom triangle plus the extrusion
        return np.einsum("ij,ij->i", np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0]), x[:, 3:].mean(1) - x[:, :3].mean(1))
    # hexahedron: Jacobian sign at node 1
    return np.einsum("ij,ij->i", np.cross(x[:, 1] - x[:, 0], x[:, 3] - x[:, 0]), x[:, 4] - x[:, 0])


def test_rigid_tools_face_the_foot(small_foot_model):
    deck = export_model(small_foot_model, "calculix")
    text = deck.text
    # positive element orientation of the plate (hexahedra) and cast (wedges) layers
    assert np.all(_volumes(text, "C3D6") > 0)
    # the cast's S1 faces (nodes 1-3) have their outward normal towards the foot
    xyz = _nodes(text)[:, 1:]
    m = re.search(r"\*ELEMENT, TYPE=C3D6, ELSET=T_CAST\n(.*?)\n\*", text, re.S)
    conn = np.array([[int(v) for v in line.split(",")[1:]] for line in m.group(1).splitlines()]) - 1
    x = xyz[conn]
    outward_s1 = -np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0])
    centre = small_foot_model.mesh.points.mean(axis=0)
    towards = centre - x[:, :3].mean(axis=1)
    assert np.mean(np.einsum("ij,ij->i", outward_s1, towards) > 0) > 0.95
    assert set(deck.ref_nodes) == {"plate", "bone:MT2", "bone:PH2"}


def test_joint_chain_is_rejected():
    model = domed_block_model(get("toe"), [0.5], h=4.0)
    bad = Model(mesh=model.mesh, materials=model.materials, contacts=model.contacts, midfoot="free",
                bones="joints", steps=model.steps)
    with pytest.raises(ValueError, match="bones='poses'"):
        export_model(bad)
    with pytest.raises(ValueError, match="dialect"):
        export_model(model, "nastran")


def test_foam_mat_is_a_hyperfoam_block_under_the_foot():
    from footfe.model.spec import FoamMat

    model = domed_block_model(get("toe"), [0.5], h=4.0)
    model.contacts = [FoamMat(thickness=4.0, material="poron_beta3_0.030", margin=2.0, layers=2)]
    deck = export_model(model, "abaqus", penalty="estimate")
    text = deck.text
    assert "*HYPERFOAM, N=3" in text and "*ELEMENT, TYPE=C3D8, ELSET=mat" in text  # foam: not hybrid
    assert "*CONTACT PAIR, INTERACTION=I_MAT, TYPE=NODE TO SURFACE\nS_MAT, M_MAT" in text
    xyz = _nodes(text)[:, 1:]
    n0 = model.mesh.n_points
    mat_nodes = xyz[n0:deck.n_points]
    zmin = model.mesh.points[:, 2].min()
    # the mat's top is the lowest plantar point, its bottom 4 mm below (held)
    assert mat_nodes[:, 2].max() == pytest.approx(zmin) and mat_nodes[:, 2].min() == pytest.approx(zmin - 4.0)
    bottom = [int(v) for v in text.split("*NSET, NSET=N_MAT_BOTTOM\n")[1].split("*")[0].replace("\n", ",").split(",") if v.strip()]
    np.testing.assert_allclose(xyz[np.array(bottom) - 1, 2], zmin - 4.0)
    assert "N_MAT_BOTTOM, 1, 3" in text


def test_soft_plug_of_a_mat_is_its_own_hyperfoam_section():
    from footfe.model import SoftPlug
    from footfe.model.spec import FoamMat

    model = domed_block_model(get("toe"), [0.5], h=4.0)
    centre = model.mesh.points[model.mesh.node_sets["plantar"], :2].mean(axis=0)
    plug = SoftPlug(centre_xy=tuple(centre), diameter=6.0, stiffness_ratio=0.5)
    model.contacts = [FoamMat(thickness=4.0, material="poron_beta3_0.030", margin=2.0, layers=2, plug=plug)]
    text = export_model(model, "abaqus", penalty="estimate").text
    assert text.count("*HYPERFOAM, N=3") == 2
    assert "*SOLID SECTION, ELSET=mat_plug, MATERIAL=MAT_PLUG" in text


def test_penalties_from_a_given_problem_match_a_fresh_compile():
    from footfe.analysis import compile

    model = domed_block_model(get("toe"), [0.5, 1.0], h=4.0, friction=0.5)
    problem = compile(model)
    assert export_model(model, "calculix", problem=problem).text == export_model(model, "calculix").text
    other = domed_block_model(get("toe"), [0.5, 1.0], h=4.0, friction=0.5)
    with pytest.raises(ValueError, match="compiled Problem of this model"):
        export_model(other, "calculix", problem=problem)
