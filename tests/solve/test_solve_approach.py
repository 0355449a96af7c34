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


def _pull(tolerance, approach=True, load=0.02):
    mesh = fem.Cube(n=3)
    field = fem.FieldContainer([fem.Field(fem.RegionHexahedron(mesh), dim=3)])
    body = fem.SolidBodyNearlyIncompressible(PrincipalStretchMaterial.ogden(1.0, 2.0), field, bulk=100.0)
    top = np.flatnonzero(mesh.points[:, 2] == 1)
    force = fem.PointLoad(field, top[:1])
    others = np.isin(np.arange(mesh.npoints), top[1:])
    fixed = {"bottom": fem.Boundary(field[0], fz=0), "top": fem.Boundary(field[0], mask=others)}
    probe = fem.Boundary(field[0], mask=np.arange(mesh.npoints) == top[0], skip=(1, 1, 0))
    app = TravelApproach(probe, force, 3 * top[0] + 2, axis=2, tolerance=tolerance) if approach else None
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
