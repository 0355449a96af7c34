"""The travel-controlled probe of a force-controlled step is converged only to its loose
``tolerance`` (it is a start, not a result): it stops early, and the step's end state,
converged to the solver's tolerance, is the one a fully converged probe reaches (a
hyperelastic body without friction has one equilibrium per load; the same state also
checked against a force ramp without any probe). A probe whose first Newton step inverts
an element is cut back, or searched where the approach asks for it (``search_first``)."""

import felupe as fem
import numpy as np
import pytest

from footfe.solve import PrincipalStretchMaterial, RampStep, Solver
from footfe.solve.approach import TravelApproach


def _cube():
    """A hyperelastic unit cube (mm), bottom on rollers, the top held but for one node
    loaded by a point force; the boundary that prescribes that node's vertical travel."""
    mesh = fem.Cube(n=3)
    field = fem.FieldContainer([fem.Field(fem.RegionHexahedron(mesh), dim=3)])
    body = fem.SolidBodyNearlyIncompressible(PrincipalStretchMaterial.ogden(1.0, 2.0), field, bulk=100.0)
    top = np.flatnonzero(mesh.points[:, 2] == 1)
    force = fem.PointLoad(field, top[:1])
    others = np.isin(np.arange(mesh.npoints), top[1:])
    fixed = {"bottom": fem.Boundary(field[0], fz=0), "top": fem.Boundary(field[0], mask=others)}
    probe = fem.Boundary(field[0], mask=np.arange(mesh.npoints) == top[0], skip=(1, 1, 0))
    return field, body, force, fixed, probe, 3 * top[0] + 2


def _pull(tolerance, approach=True, load=0.02):
    field, body, force, fixed, probe, dof = _cube()
    app = TravelApproach(probe, force, dof, axis=2, tolerance=tolerance) if approach else None
    step = RampStep("pull", {force: [0.0, 0.0, load]}, increments=1 if approach else 4, approach=app)
    res = Solver(field, [body, force], fixed, rtol_force=1e-10).solve([step])
    return res.steps[0], field[0].values.copy()


def test_a_loose_probe_stops_early_and_the_step_ends_in_the_same_state():
    load = 0.02
    tight, u_tight = _pull(None)
    loose, u_loose = _pull(0.05)
    ramp, u_ramp = _pull(None, approach=False)
    probe_t, probe_l = tight.increments[0], loose.increments[0]
    assert probe_t["approach"] and probe_l["approach"]
    # the loose probe stopped at its tolerance (N), the tight one went on to round-off
    assert probe_l["residuals"][-1] <= 0.05 * load
    assert probe_l["iterations"] < probe_t["iterations"]
    assert probe_t["residuals"][-1] < 1e-6 * load
    # one equilibrium per load: the end states agree to the Newton tolerance
    assert np.abs(u_loose - u_tight).max() == pytest.approx(0.0, abs=1e-8)
    assert np.abs(u_loose - u_ramp).max() == pytest.approx(0.0, abs=1e-8)
    # the step's end is converged to the solver's tolerance, whatever the probe's
    assert loose.increments[-1]["residuals"][-1] <= 1e-10 * max(load, np.abs(loose.force).max())


def _press(approach: bool, side=0.005, load=0.02):
    """The cube pulled at one top node by ``(side, 0, load)`` N: with ``approach``, by
    several short probes (max_travel far below the travel the load needs) and the rest."""
    field, body, force, fixed, probe, dof = _cube()
    app = (TravelApproach(probe, force, dof, axis=2, probes=6, reach=0.8, max_travel=0.002, grow=1.5,
                          follow=0.02) if approach else None)
    step = RampStep("pull", {force: [side, 0.0, load]}, increments=1 if approach else 4, approach=app)
    res = Solver(field, [body, force], fixed, rtol_force=1e-10).solve([step])
    return res, field[0].values.copy()


def test_several_probes_follow_the_other_ramps_and_end_in_the_force_path_state():
    load = 0.02
    res, u = _press(True, load=load)
    ramp, u_ramp = _press(False, load=load)
    probes = [inc for inc in res.steps[0].increments if inc.get("approach")]
    assert len(probes) >= 3  # the cap (0.002 mm, grown by 1.5) keeps each probe short
    carried = [p["load_N"] / load for p in probes]
    assert np.all(np.diff(carried) > 0)  # each probe from where the last ended
    assert carried[-1] >= 0.8 or len(probes) == 6
    assert [p["ramp_t"] for p in probes] == pytest.approx(carried, abs=0.02)  # the side load came along
    # no probe was cut back, and the travel start ends where the force ramp does
    assert not [h for h in res.history if not h["converged"]]
    assert np.abs(u - u_ramp).max() == pytest.approx(0.0, abs=1e-8)
    assert np.abs(u_ramp).max() > 1e-3  # the pull moved the node: the comparison is not empty


def test_probe_options_are_checked():
    with pytest.raises(ValueError, match="probes"):
        TravelApproach(None, None, 0, probes=0)
    with pytest.raises(ValueError, match="reach"):
        TravelApproach(None, None, 0, reach=1.5)
    with pytest.raises(ValueError, match="grow"):
        TravelApproach(None, None, 0, grow=0.5)


def _soft_pull(search_first: bool, approach: bool = True):
    """A soft cube (Ogden mu 0.01 MPa, alpha 6: the fat-like case) pulled up at one top
    node by 0.005 N and sideways at a side node by 0.03 N, started by two probes that
    move the side load along (``follow``) and stop at a loose tolerance: the first full
    Newton step of the first probe inverts an element."""
    mesh = fem.Cube(n=3)
    field = fem.FieldContainer([fem.Field(fem.RegionHexahedron(mesh), dim=3)])
    body = fem.SolidBodyNearlyIncompressible(PrincipalStretchMaterial.ogden(0.01, 6.0), field, bulk=0.3)
    p = mesh.points
    top = np.flatnonzero(p[:, 2] == 1)
    force = fem.PointLoad(field, top[:1])
    lateral = fem.PointLoad(field, np.flatnonzero((p[:, 0] == 1) & (p[:, 1] == 0.5) & (p[:, 2] == 0.5)))
    others = np.isin(np.arange(mesh.npoints), top[1:])
    fixed = {"bottom": fem.Boundary(field[0], mask=p[:, 2] == 0), "top": fem.Boundary(field[0], mask=others)}
    probe = fem.Boundary(field[0], mask=np.arange(mesh.npoints) == top[0], skip=(1, 1, 0))
    app = (TravelApproach(probe, force, 3 * top[0] + 2, axis=2, probes=2, follow=0.05, tolerance=0.05,
                          search_first=search_first) if approach else None)
    step = RampStep("pull", {force: [0.0, 0.0, 0.005], lateral: [0.03, 0.0, 0.0]},
                    increments=1 if approach else 64, approach=app)
    res = Solver(field, [body, force, lateral], fixed, rtol_force=1e-10, max_cutbacks=0 if not approach else 6
                 ).solve([step])
    return res, field[0].values.copy()


def test_a_probe_whose_first_step_inverts_a_cell_is_searched_when_asked_and_ends_in_the_force_path_state():
    """The solver's rule cuts such a probe back (the first step of an increment that moves
    prescribed dofs is not searched); ``search_first`` (the plate's probes) shortens the
    free part of that step instead, and the step still ends in the equilibrium of a finely
    incremented force ramp (no probe, no search)."""
    cut, u_cut = _soft_pull(False)
    failed = [h["reason"] for h in cut.history if not h["converged"]]
    assert failed and all("inverted element" in f for f in failed)
    searched, u = _soft_pull(True)
    assert not [h for h in searched.history if not h["converged"]]
    assert searched.steps[0].increments[0]["approach"]
    ramp, u_ramp = _soft_pull(False, approach=False)
    assert np.abs(u_ramp).max() > 0.5  # the soft cube moved far: the comparison is not empty
    assert np.abs(u - u_ramp).max() == pytest.approx(0.0, abs=1e-8)
    assert np.abs(u_cut - u_ramp).max() == pytest.approx(0.0, abs=1e-8)
