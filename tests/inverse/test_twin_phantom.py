"""The twin experiment on the phantom (coarse mesh, noise-free recoloured images): from
the "mean" start Gauss-Newton lowers E by >= 99 % and recovers every parameter the
identifiability analysis calls determined within 2 % of the truth (issue 10)."""

import numpy as np
import pytest


@pytest.mark.slow
def test_phantom_twin_recovers_the_determined_parameters():
    """Noise-free, 8 mm, 4 levels: E falls >= 99 %, and every parameter called determined
    within 2 % (the clause's tolerance: interval *and* the method's own bias at the end
    point, footfe.inverse.bias, within 2 %) is within 2 % of the truth; at least one is.

    Measured (docs/inverse.md, session 8): E 7.893e6 -> 9.018e3 (-99.89 %, 16 solves),
    2.7 % below E(truth) 9.267e3; determined: skin.alpha only (interval +/- 1.6 %, bias
    -1.3 %), 1.04 % below the truth. The registered poses reproduce the truth run exactly
    since the twin's imaged bones move rigidly (studies.twin.TwinRender)."""
    from footfe.inverse import identify
    from footfe.studies.twin import phantom_twin, twin_method_bias

    tw = phantom_twin(element_size=8.0)  # 4 levels 75-300 N, skin / fat / muscle (mu, alpha)
    n = len(tw.mesh.points)
    at_truth = tw.forward.solve(tw.truth)
    e_truth = tw.objective.evaluate([u[:n] for u in at_truth.u]).energy
    # the forward model with footfe's registered poses reproduces the truth run at the truth
    # (session 7: up to 0.111 mm apart, the imaged bones bent by the render)
    miss = max(float(np.abs(u[:n] - t).max()) for u, t in zip(at_truth.u, tw.truth_u))
    assert miss < 1e-6, miss
    tw.forward.history.clear()
    res = identify(tw.forward, tw.objective, tw.space, start="mean", max_evaluations=40,
                   bias=twin_method_bias(tw.mesh), rel_tol=0.02)
    s = res.starts[0]
    err = np.abs(s.p / tw.truth - 1.0)
    assert s.failed == 0 and s.improvement_pct >= 99.0, (s.improvement_pct, e_truth, s.energy0)
    assert s.determined is not None and s.determined.any(), (s.verdict, dict(zip(tw.space.names, s.bias)))
    assert np.all(err[s.determined] < 0.02), (dict(zip(tw.space.names, err)), s.verdict)
    assert s.energy <= 1.01 * e_truth  # it reaches the truth's floor, not a point above it


def noisy_objective(tw, snr: float, seed: int = 0):
    """The twin's objective with Rician noise at ``snr`` on every scan, each its own draw
    (sigma = the unloaded image's largest value / snr), built on ``tw``'s own loaded images
    so the truth solve, the warps and the registration are not made again."""
    from footfe.inverse import IntensityObjective, objective_image, rician_noise
    from footfe.studies.twin import twin_images

    ref = objective_image(twin_images())  # the twin keeps its unloaded scan only as nodal values
    signal = float(np.max(ref.array))
    scans = [rician_noise(im, snr, seed=seed + i, signal=signal) for i, im in enumerate([ref, *tw.objective.loaded])]
    return IntensityObjective(scans[0], tw.mesh.points, scans[1:], exclude=tw.objective.exclude)


@pytest.mark.slow
def test_noisy_twin_reports_intervals_that_hold_the_truth():
    """Rician noise at SNR 20 on every scan of the coarse twin (8 mm, 75 / 150 N, skin's mu
    and alpha), against the same twin noise-free. Noise only adds to what the data leave
    open, and the twin's floor (its bias) is common to both, so:

    * the noisy identification reaches its own objective's value at the truth;
    * every noisy 95 % interval is at least as wide as the noise-free one and holds the
      noise-free end point (what noise moved);
    * the truth lies within the interval of every parameter called determined, and no more
      are determined than noise-free.

    (The measured values, made with the session-7 images, are in docs/inverse.md; they
    were not re-measured with the rigidly moved bones.)
    """
    from footfe.inverse import FEObjective, identify
    from footfe.studies.twin import phantom_twin

    tw = phantom_twin(element_size=8.0, loads_N=(75.0, 150.0), tissues=("skin",))
    noisy_obj = noisy_objective(tw, 20.0)
    e_truth = FEObjective(tw.forward, noisy_obj)(tw.truth, jacobian=False).energy
    runs = {}
    for name, obj in (("clean", tw.objective), ("noisy", noisy_obj)):
        tw.forward.history.clear()
        runs[name] = identify(tw.forward, obj, tw.space, start="mean", max_evaluations=25).starts[0]
    clean, noisy = runs["clean"], runs["noisy"]
    assert clean.failed == noisy.failed == 0 and noisy.interval is not None and clean.interval is not None
    assert noisy.energy <= e_truth, (noisy.energy, e_truth)
    width = {k: r.interval[:, 1] - r.interval[:, 0] for k, r in runs.items()}
    assert np.all(width["noisy"] >= width["clean"]), (width, noisy.verdict, clean.verdict)
    assert np.all((noisy.interval[:, 0] <= clean.p) & (clean.p <= noisy.interval[:, 1])), (clean.p, noisy.interval)
    inside = (noisy.interval[:, 0] <= tw.truth) & (tw.truth <= noisy.interval[:, 1])
    assert np.all(inside[noisy.determined]), (noisy.p, noisy.interval, tw.truth, noisy.verdict)
    assert noisy.determined.sum() <= clean.determined.sum(), (noisy.verdict, clean.verdict)
