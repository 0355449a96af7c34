"""What the data determine at an optimum: J^T J spectrum, correlations, intervals, a verdict.

Given the residual Jacobian ``J`` (n_res x n_par, in any parameter scaling, e.g.
log-parameters: :func:`log_scaled`) and the residual vector ``r`` at a least-squares
optimum of ``E = |r|^2``, the Gauss-Newton approximation gives

* the eigen-decomposition of ``J^T J`` (small eigenvalues = directions the data hardly
  constrain; their eigenvectors say which parameters combine),
* the covariance ``s^2 (J^T J)^-1`` with the noise variance ``s^2 = |r|^2 / (n_res - n_par)``,
  standard errors, the correlation matrix and approximate 95 % intervals
  ``p +/- t_{0.975, dof} * se`` (Student t, ``dof = n_res - n_par``),
* a plain-language verdict (:meth:`Identifiability.verdict`).

Those intervals treat the residual as independent noise. Noise-free data of a model that
is not exact (a twin's interpolation floor, a real foot's modelling error) leave a
residual that is *not* noise: it is correlated in space, and a few thousand residual rows
then shrink the intervals as if the data were far better than they are. With ``groups``
(one label per residual row, e.g. :func:`spatial_blocks`: all load levels of the nodes
in one block of the foot share a label) :func:`analyse` also looks at the blocks' shares
of the optimum (linearised, no solve; ``A = J^T J``):

* the delete-one-block jackknife: block ``g`` left out moves the optimum by ``d_g =
  -(A - J_g^T J_g)^-1 (J^T r - J_g^T r_g)``, ``se_jack^2 = (G-1)/G sum_g (d_g - mean
  d)^2``. For independent noise ``se_jack`` agrees with the noise model's ``se``; when
  it exceeds it by more than a factor 2 the residual is *not noise*
  (:attr:`Identifiability.not_noise`), an error that differs between parts of the foot.
* then the intervals widen to the *model-error bound* ``b = sum_g |A^-1 J_g^T r_g|``
  (per parameter): the shift of the optimum if the contributions of every block's error
  pulled the same way. The true shift is ``A^-1 J^T e`` for an error ``e`` of the data,
  a sum of block contributions, while the residual's own contributions cancel (``J^T r
  = 0`` at the optimum), so their spread, not their sum, is what the data show; summing
  their magnitudes covers an error concentrated in some blocks (a thin layer under the
  bones, one region of the foot) as long as those blocks hold less than half of the
  information.

A bias shared alike by every block cannot be seen from the data alone (a twin sees it as
E(end) < E(truth)).

Directions with eigenvalue below ``rcond * max eigenvalue`` are *undetermined*: a
parameter with more than 10 % of its weight (squared loading 0.01) in them gets an infinite
standard error. :func:`profile` evaluates the true objective along a direction (e.g. the
weakest eigenvector) to check the quadratic picture.

Example
-------
>>> import numpy as np
>>> from footfe.inverse.identifiability import analyse
>>> J = np.array([[1.0, 1.0], [1.0, 1.001], [1.0, 0.999], [1.0, 1.0]])
>>> ident = analyse(J, np.array([0.01, -0.01, 0.02, 0.0]), p=[1.0, 2.0], names=["skin mu", "fat mu"])
>>> round(float(ident.correlation[0, 1]), 3)
-1.0
>>> print(ident.verdict().splitlines()[-1])
skin mu and fat mu trade off: correlation -1.00
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats


def log_scaled(J, p) -> np.ndarray:
    """Jacobian with respect to ``log p``: ``dr/dlog p_j = p_j dr/dp_j`` (p > 0)."""
    p = np.asarray(p, dtype=float)
    if np.any(p <= 0):
        raise ValueError("log_scaled: parameters must be > 0")
    return np.asarray(J, dtype=float) * p[None, :]


@dataclass
class Identifiability:
    """Local identifiability at an optimum (see the module docstring).

    Attributes
    ----------
    names : list of str
    p : (n,) float or None
        The optimum (intervals are around it; zeros if not given).
    eigenvalues : (n,) float
        Of ``J^T J``, ascending.
    eigenvectors : (n, n) float
        Columns, matching ``eigenvalues``.
    sigma2 : float
        Noise variance estimate ``|r|^2 / dof`` (units of r squared).
    dof : int
        ``n_res - n_par``.
    covariance, correlation : (n, n) float
        Correlations of undetermined parameters are NaN.
    std_error : (n,) float
        ``inf`` for undetermined parameters.
    interval : (n, 2) float
        Approximate ``confidence`` intervals.
    undetermined : (n,) bool
    confidence : float
    std_error_noise : (n,) float
        The noise-model standard errors (``std_error`` without groups).
    std_error_blocks : (n,) float or None
        The block jackknife's (``groups`` given), else None.
    n_groups : int
        Number of groups of the jackknife (0 without).
    model_error : (n,) float or None
        The model-error bound ``sum_g |A^-1 J_g^T r_g|`` (``groups`` given); the interval's
        half-width when :attr:`not_noise`.
    bias : (n,) float or None
        The method's own bias at ``p`` as a fraction of ``p`` (``p_end / p - 1`` of its
        simulated experiment, :func:`footfe.inverse.bias.method_bias`; NaN where the step
        is unbounded), set by :meth:`with_bias`; None: not estimated.
    """

    names: list
    p: np.ndarray
    eigenvalues: np.ndarray
    eigenvectors: np.ndarray
    sigma2: float
    dof: int
    covariance: np.ndarray
    correlation: np.ndarray
    std_error: np.ndarray
    interval: np.ndarray
    undetermined: np.ndarray
    confidence: float
    std_error_noise: np.ndarray | None = None
    std_error_blocks: np.ndarray | None = None
    n_groups: int = 0
    model_error: np.ndarray | None = None
    bias: np.ndarray | None = None

    def with_bias(self, bias) -> "Identifiability":
        """A copy with the method's bias (fraction of ``p``, per parameter; non-finite =
        unbounded) taken into the verdict: a parameter is then determined only if its
        interval *and* its bias are within the tolerance."""
        from dataclasses import replace

        b = np.asarray(bias, dtype=float).reshape(len(self.names))
        return replace(self, bias=b)

    @property
    def not_noise(self) -> bool:
        """The block jackknife's standard errors exceed the noise model's by more than a
        factor 2 for some parameter: the residual is correlated in space (model error)."""
        if self.std_error_blocks is None:
            return False
        ok = np.isfinite(self.std_error_noise) & (self.std_error_noise > 0)
        return bool(np.any(self.std_error_blocks[ok] > 2.0 * self.std_error_noise[ok]))

    def determined(self, rel_tol: float = 0.25, abs_tol: float | None = None) -> np.ndarray:
        """(n,) bool: the parameters the verdict calls determined, i.e. not undetermined,
        with an interval half-width within ``rel_tol`` of the value (or, with ``abs_tol``,
        within ``abs_tol`` in the parameter's own unit: for parameters whose value may be 0,
        such as angles) and, where the method's bias is known (:meth:`with_bias`), a bias
        within ``rel_tol`` too."""
        half = 0.5 * (self.interval[:, 1] - self.interval[:, 0])
        with np.errstate(invalid="ignore"):
            if abs_tol is None:
                ok = (~self.undetermined) & (np.abs(self.p) > 0) & (half <= rel_tol * np.abs(self.p))
            else:
                ok = (~self.undetermined) & (half <= abs_tol)
            if self.bias is not None:
                ok &= np.isfinite(self.bias) & (np.abs(self.bias) <= rel_tol)
        return ok

    def without_bias(self) -> "Identifiability":
        """A copy without the bias (the intervals' verdict alone)."""
        from dataclasses import replace

        return replace(self, bias=None)

    @property
    def condition(self) -> float:
        """Largest over smallest eigenvalue of ``J^T J`` (inf if singular)."""
        lo = self.eigenvalues[0]
        return float(self.eigenvalues[-1] / lo) if lo > 0 else float("inf")

    @property
    def weakest(self) -> np.ndarray:
        """Unit eigenvector of the smallest eigenvalue (the least determined combination)."""
        return self.eigenvectors[:, 0].copy()

    def verdict(self, rel_tol: float = 0.25, corr_tol: float = 0.9, abs_tol: float | None = None,
                unit: str = "", max_pairs: int | None = None) -> str:
        """Plain-language summary: which parameters the data determine (interval half-width
        within ``rel_tol`` of the value, or within ``abs_tol`` ``unit``), which not, which
        pairs trade off (|correlation| >= ``corr_tol``; the ``max_pairs`` strongest, if
        given, and how many more) and the weakest direction."""
        half = 0.5 * (self.interval[:, 1] - self.interval[:, 0])
        pct = int(round(100 * self.confidence))
        good, loose, none, biased = [], [], [], []
        ok = self.determined(rel_tol, abs_tol)
        tight = self.without_bias().determined(rel_tol, abs_tol) if self.bias is not None else ok
        unit = f" {unit}" if unit else ""

        def width(i):
            return f"+/- {half[i]:.2g}{unit}" if abs_tol is not None else f"+/- {100 * half[i] / abs(self.p[i]):.2g} %"

        def bias_words(i):
            b = self.bias[i]
            return f"bias {100 * b:+.2g} %" if np.isfinite(b) else "bias unbounded"

        for i, n in enumerate(self.names):
            if self.undetermined[i]:
                none.append(n)
            elif ok[i]:
                extra = "" if self.bias is None else f", {bias_words(i)}"
                good.append(f"{n} ({width(i)}{extra})")
            elif tight[i]:
                biased.append(f"{n} ({bias_words(i)}, {width(i)})")
            else:
                loose.append(f"{n} (+/- {half[i]:.3g}{unit})")
        lines = []
        if self.not_noise:
            ratio = np.nanmax(np.where(self.std_error_noise > 0, self.std_error_blocks / self.std_error_noise, np.nan))
            lines.append(f"The residual is not noise: it differs between parts of the foot (leaving out one of "
                         f"{self.n_groups} blocks moves the optimum up to {ratio:.3g} times more than noise would), "
                         f"so the intervals are the model-error bound: how far the optimum moves if the errors of "
                         f"all blocks pulled the same way.")
        if good:
            lines.append(f"The data determine: {', '.join(good)} ({pct} % intervals).")
        if biased:
            lines.append(f"Biased by the method itself beyond {100 * rel_tol:.2g} % (its experiment simulated at "
                         f"the estimate ends this far off), so not determined: {', '.join(biased)}.")
        if loose:
            lines.append(f"Poorly determined: {', '.join(loose)}.")
        if none:
            lines.append(f"Not determined at all (flat directions of the objective): {', '.join(none)}.")
        v = self.weakest
        big = [(c, n) for c, n in zip(v, self.names) if abs(c) >= 0.1]
        terms = f"{big[0][0]:.2f} {big[0][1]}"
        terms += "".join(f" {'+' if c >= 0 else '-'} {abs(c):.2f} {n}" for c, n in big[1:])
        lines.append(f"Weakest direction: {terms} (eigenvalue {self.eigenvalues[0]:.3g} of J^T J, "
                     f"condition number {self.condition:.3g}).")
        n = len(self.names)
        pairs = [(i, j) for i in range(n) for j in range(i + 1, n)
                 if np.isfinite(self.correlation[i, j]) and abs(self.correlation[i, j]) >= corr_tol]
        hidden = 0
        if max_pairs is not None and len(pairs) > max_pairs:
            shown = sorted(pairs, key=lambda ij: -abs(self.correlation[ij]))[:max_pairs]
            hidden = len(pairs) - len(shown)
            pairs = [ij for ij in pairs if ij in shown]
        for i, j in pairs:
            lines.append(f"{self.names[i]} and {self.names[j]} trade off: correlation {self.correlation[i, j]:.2f}")
        if hidden:
            lines.append(f"{hidden} more pairs trade off with |correlation| >= {corr_tol:g}.")
        return "\n".join(lines)


def spatial_blocks(points, size_mm: float, n_levels: int = 1) -> np.ndarray:
    """Group labels of the residual rows of ``n_levels`` load levels of ``points`` (rows
    level after level, as :meth:`~footfe.inverse.objective.ObjectiveResult.residuals`):
    cubes of side ``size_mm`` (mm) over the points' bounding box, one label per cube, the
    same for a node at every level (its errors at the levels are not independent).

    >>> spatial_blocks([[0, 0, 0], [1, 0, 0], [12, 0, 0]], 10.0, n_levels=2).tolist()
    [0, 0, 1, 0, 0, 1]
    """
    x = np.asarray(points, dtype=float).reshape(-1, 3)
    if not size_mm > 0:
        raise ValueError(f"spatial_blocks: size_mm must be > 0, got {size_mm!r}")
    ijk = np.floor((x - x.min(axis=0)) / float(size_mm)).astype(np.int64)
    _, labels = np.unique(ijk, axis=0, return_inverse=True)
    return np.tile(labels.reshape(-1), int(n_levels))


def _blocks(J, r, groups, V, null):
    """Delete-one-group jackknife standard errors and the model-error bound of the
    linearised optimum (module docstring), on the determined subspace only."""
    Vk = V[:, ~null]
    A = J.T @ J
    Ak = Vk.T @ A @ Vk
    g = J.T @ r
    shifts, shares = [], []
    for lab in np.unique(groups):
        m = groups == lab
        Jg = J[m]
        gg = Jg.T @ r[m]
        shifts.append(-Vk @ np.linalg.lstsq(Ak - Vk.T @ (Jg.T @ Jg) @ Vk, Vk.T @ (g - gg), rcond=None)[0])
        shares.append(Vk @ np.linalg.solve(Ak, Vk.T @ gg))
    D = np.asarray(shifts)
    G = len(D)
    var = (G - 1) / G * np.sum((D - D.mean(axis=0)) ** 2, axis=0)
    return np.sqrt(var), np.sum(np.abs(np.asarray(shares)), axis=0), G


def analyse(J, residuals, p=None, names=None, confidence: float = 0.95, rcond: float = 1e-10,
            groups=None, noise: float | None = None) -> Identifiability:
    """:class:`Identifiability` from the residual Jacobian ``J`` (n_res, n_par) and the
    residuals (n_res,) at an optimum ``p`` (in the same parameter scaling as ``J``);
    ``groups`` (n_res,) labels of rows whose errors may be correlated switch on the block
    jackknife (module docstring; at least 3 groups). ``noise``: a known standard deviation
    of the data (units of the residuals, e.g. a sensor's resolution) instead of the estimate
    from the residual; the intervals then use normal quantiles and need no more residuals
    than parameters (``dof`` may be 0).

    >>> ident = analyse(np.array([[2.0, 0.0], [0.0, 0.5]]), np.zeros(2), names=["a", "b"], noise=1.0)
    >>> np.round(ident.std_error, 3).tolist()
    [0.5, 2.0]
    """
    J = np.asarray(J, dtype=float)
    r = np.asarray(residuals, dtype=float).reshape(-1)
    if J.ndim != 2 or J.shape[0] != len(r):
        raise ValueError(f"analyse: J must be (n_res, n_par) with n_res = {len(r)} residuals, got {J.shape}")
    n_res, n_par = J.shape
    dof = n_res - n_par
    if dof < 1 and noise is None:
        raise ValueError(f"analyse: need more residuals than parameters (got {n_res} for {n_par})")
    names = [f"p{i}" for i in range(n_par)] if names is None else list(names)
    if len(names) != n_par:
        raise ValueError(f"analyse: {len(names)} names for {n_par} parameters")
    p = np.zeros(n_par) if p is None else np.asarray(p, dtype=float).reshape(n_par)
    w, V = np.linalg.eigh(J.T @ J)
    w = np.clip(w, 0.0, None)
    null = w <= rcond * max(float(w[-1]), 1e-300)
    undetermined = np.sum(V[:, null] ** 2, axis=1) > 0.01
    inv = np.zeros(n_par)
    inv[~null] = 1.0 / w[~null]
    if noise is not None and not (np.isfinite(noise) and noise > 0):
        raise ValueError(f"analyse: noise must be a standard deviation > 0, got {noise!r}")
    sigma2 = float(r @ r) / dof if noise is None else float(noise) ** 2
    cov = sigma2 * (V * inv[None, :]) @ V.T
    se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    se[undetermined] = np.inf
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    corr[undetermined, :] = np.nan
    corr[:, undetermined] = np.nan
    np.fill_diagonal(corr, np.where(undetermined, np.nan, 1.0))
    q = float(stats.t.ppf(0.5 + confidence / 2.0, dof) if noise is None else stats.norm.ppf(0.5 + confidence / 2.0))
    half = q * se
    se_noise, se_blocks, n_groups = se.copy(), None, 0
    if groups is not None:
        groups = np.asarray(groups).reshape(-1)
        if groups.shape != r.shape:
            raise ValueError(f"analyse: {len(groups)} group labels for {len(r)} residuals")
        if len(np.unique(groups)) < 3:
            raise ValueError(f"analyse: the jackknife needs at least 3 groups, got {len(np.unique(groups))}")
        se_blocks, bound, n_groups = _blocks(J, r, groups, V, null)
        se_blocks[undetermined] = np.inf
        bound[undetermined] = np.inf
    out = Identifiability(names, p, w, V, sigma2, dof, cov, corr, se, np.column_stack([p - half, p + half]),
                          undetermined, confidence,
                          se_noise, se_blocks, n_groups, None if se_blocks is None else bound)
    if out.not_noise:
        qj = float(stats.t.ppf(0.5 + confidence / 2.0, n_groups - 1))
        half = np.maximum.reduce([half, qj * se_blocks, bound])
        out.std_error = np.maximum(se, se_blocks)
        out.interval = np.column_stack([p - half, p + half])
    return out


def profile(function, p, direction, ts, map_fn=None) -> np.ndarray:
    """``function(p + t * direction)`` for every ``t`` of ``ts`` (e.g. along
    :attr:`Identifiability.weakest`); ``map_fn(function, list)`` evaluates them as one batch.

    >>> import numpy as np
    >>> profile(lambda q: float(q @ q), np.zeros(2), [0.6, 0.8], [-1.0, 0.0, 2.0]).tolist()
    [1.0, 0.0, 4.0]
    """
    p = np.asarray(p, dtype=float)
    d = np.asarray(direction, dtype=float).reshape(p.shape)
    pts = [p + float(t) * d for t in ts]
    vals = map_fn(function, pts) if map_fn is not None else [function(q) for q in pts]
    return np.asarray(list(vals), dtype=float)


#: Largest log-parameter shift (a factor 2 either way) that :func:`floor_shift` words as a
#: percentage: beyond it the one linearised step says only that the data do not hold
#: the parameter near the point.
SHIFT_LIMIT_LOG = float(np.log(2.0))


@dataclass
class FloorShift:
    """Where one Gauss-Newton step from ``p`` on the residual ``r`` there would go (see
    :func:`floor_shift`): for a twin, where an identification should end if the residual
    at the truth (its floor) were the only error.

    Attributes
    ----------
    names : list of str
    log_step : (n,) float
        The step in ``ln p`` (``ln(p_end / p)``), undamped; huge where the data hardly
        hold a parameter, NaN where it has weight in a flat direction (no step defined).
    pct : list of float or "unbounded"
        ``100 (exp(log_step) - 1)`` where ``|log_step| <= limit`` and the parameter has no
        weight (squared loading > 0.01) in a flat direction of ``J^T J``; "unbounded" otherwise.
    limited_pct : (n,) float
        The same step limited to ``|step| <= limit`` (2-norm in ``ln p``; Levenberg-Marquardt
        damping), in percent: the direction the residual pulls, at a size the linearisation
        can still mean.
    limit : float
        The limit in ``ln p``.
    """

    names: list
    log_step: np.ndarray
    pct: list
    limited_pct: np.ndarray
    limit: float

    def to_json(self) -> dict:
        """``{"log_step", "pct", "limited_pct": {name: value}, "limit_log": float}`` (rounded)."""
        def rnd(v):
            return v if isinstance(v, str) else (round(float(v), 4) if np.isfinite(v) else None)

        return {"log_step": {n: rnd(v) for n, v in zip(self.names, self.log_step)},
                "pct": {n: rnd(v) for n, v in zip(self.names, self.pct)},
                "limited_pct": {n: rnd(v) for n, v in zip(self.names, self.limited_pct)},
                "limit_log": rnd(self.limit)}


def floor_shift(J, residuals, p, names=None, limit: float = SHIFT_LIMIT_LOG, rcond: float = 1e-10) -> FloorShift:
    """One Gauss-Newton step in ``ln p`` from ``p`` on ``residuals`` (``J = dr/dp``, not log
    scaled): the linearised shift of the optimum that the residual there implies, with the
    parameters it does not bound flagged rather than exponentiated (:class:`FloorShift`).

    >>> import numpy as np
    >>> J = np.array([[1.0, 0.0], [0.0, 1e-9], [1.0, 0.0]])   # p1 hardly seen by the data
    >>> fs = floor_shift(J, np.array([-0.1, 1.0, -0.1]), p=[1.0, 1.0], names=["a", "b"])
    >>> round(fs.pct[0], 3), fs.pct[1]
    (10.517, 'unbounded')
    """
    p = np.asarray(p, dtype=float).reshape(-1)
    Jx = log_scaled(J, p)
    r = np.asarray(residuals, dtype=float).reshape(-1)
    if Jx.shape != (len(r), len(p)):
        raise ValueError(f"floor_shift: J must be ({len(r)}, {len(p)}), got {Jx.shape}")
    names = [f"p{i}" for i in range(len(p))] if names is None else list(names)
    w, V = np.linalg.eigh(Jx.T @ Jx)
    w = np.clip(w, 0.0, None)
    null = w <= rcond * max(float(w[-1]), 1e-300)
    g = V.T @ (Jx.T @ r)  # the gradient of E / 2 in the eigenbasis

    def step(lam):
        with np.errstate(divide="ignore", invalid="ignore"):
            c = np.where(null & (lam == 0.0), 0.0, -g / (w + lam))
        return V @ c

    x = step(0.0)
    flat = np.sum(V[:, null] ** 2, axis=1) > 0.01
    x[flat] = np.nan
    pct = ["unbounded" if (flat[i] or abs(x[i]) > limit) else 100.0 * float(np.expm1(x[i])) for i in range(len(p))]
    limited = x
    if flat.any() or np.linalg.norm(x) > limit:
        lo, hi = 0.0, max(float(w[-1]), 1e-300)
        while np.linalg.norm(step(hi)) > limit:
            hi *= 10.0
        for _ in range(200):  # bisection in log lambda: |step| falls monotonically with lambda
            mid = np.sqrt(lo * hi) if lo > 0 else hi * 1e-12
            lo, hi = (mid, hi) if np.linalg.norm(step(mid)) > limit else (lo, mid)
            if lo > 0 and hi / lo < 1.0 + 1e-12:
                break
        limited = step(hi)
    return FloorShift(names, x, pct, 100.0 * np.expm1(limited), float(limit))
