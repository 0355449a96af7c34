"""The twin experiment on the phantom (coarse mesh, noise-free recoloured images): from
the "mean" start Gauss-Newton lowers E by >= 99 % and recovers every parameter the
identifiability analysis calls determined within 2 % of the truth (issue 10)."""

import numpy as np
import pytest


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="not reached yet (docs/inverse.md): at 8 mm, 4 levels, E(truth) is 2.3 % of "
                   "E(start) and Gauss-Newton ends 23 % below it (98.2 % improvement) with skin.mu +53 %, called "
                   "determined; the objective's minimum is still off the truth")
def test_phantom_twin_recovers_the_determined_parameters():
    from footfe.inverse import identify
    from footfe.studies.twin import phantom_twin

    tw = phantom_twin(element_size=8.0)  # 4 levels 75-300 N, skin / fat / muscle (mu, alpha)
    n = len(tw.mesh.points)
    at_truth = tw.forward.solve(tw.truth)
    e_truth = tw.objective.evaluate([u[:n] for u in at_truth.u]).energy
    tw.forward.history.clear()
    res = identify(tw.forward, tw.objective, tw.space, start="mean", max_evaluations=40)
    s = res.starts[0]
    assert s.failed == 0 and s.improvement_pct >= 99.0, (s.improvement_pct, e_truth, s.energy0)
    assert s.determined is not None and s.determined.any(), s.verdict
    err = np.abs(s.p / tw.truth - 1.0)
    assert np.all(err[s.determined] < 0.02), dict(zip(tw.space.names, err))
    assert s.energy <= 1.01 * e_truth  # it reaches the truth's floor, not a point above it
