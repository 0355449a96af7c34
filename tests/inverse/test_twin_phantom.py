"""The twin experiment on the phantom (coarse mesh, noise-free recoloured images): from
the "mean" start Gauss-Newton lowers E by >= 99 % and recovers every parameter the
identifiability analysis calls determined within 2 % of the truth (issue 10)."""

import numpy as np
import pytest


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="not reached yet (docs/inverse.md, session 6): at 8 mm, 4 levels, cubic "
                   "rendering / reading and pre-images through the spline, E(truth) is 0.08 % of E(start) and "
                   "Gauss-Newton ends at E -99.92 %, but the floor left (88 % on the sole's nodes) puts the minimum at "
                   "skin.mu +5.1 %, muscle.mu -5.0 %, muscle.alpha +12.7 %, which the verdict calls determined "
                   "(+/- 3.2 / 5.5 / 7.3 %): the 2 % clause fails")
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


@pytest.mark.slow
def test_noisy_twin_reports_intervals_that_hold_the_truth():
    """Rician noise at SNR 20 on every scan (coarse twin: 8 mm, 75 / 150 N, skin's mu and
    alpha): the identification ends near the truth and the truth lies within the 95 %
    interval of every parameter the analysis calls determined; the verdict determines no
    more than it does noise-free (noise only removes information)."""
    from footfe.inverse import identify
    from footfe.studies.twin import phantom_twin

    runs = {}
    for snr in (None, 20.0):
        tw = phantom_twin(element_size=8.0, loads_N=(75.0, 150.0), tissues=("skin",), snr=snr)
        res = identify(tw.forward, tw.objective, tw.space, start="mean", max_evaluations=25)
        runs[snr] = (tw, res.starts[0])
    tw, noisy = runs[20.0]
    clean = runs[None][1]
    assert noisy.failed == 0 and noisy.interval is not None and noisy.determined is not None
    inside = (noisy.interval[:, 0] <= tw.truth) & (tw.truth <= noisy.interval[:, 1])
    assert np.all(inside[noisy.determined]), (noisy.p, noisy.interval, tw.truth, noisy.verdict)
    assert noisy.determined.sum() <= clean.determined.sum(), (noisy.verdict, clean.verdict)
