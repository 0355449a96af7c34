"""The travel-controlled probe of a force-controlled step is converged only to its loose
``tolerance`` (it is a start, not a result): it stops early, and the step's end state,
converged to the solver's tolerance, is the one a fully converged probe reaches (a
hyperelastic body without friction has one equilibrium per load; the same state also
checked against a force ramp without any probe)."""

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
