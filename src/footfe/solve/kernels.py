"""Hand-written principal-stretch stress and tangent kernels (units MPa) for FElupe.

One kernel serves every isotropic hyperelastic family footfe uses, because each is a sum
of terms of the principal stretches ``l_a`` (``a = 1..3``):

* Ogden, isochoric part only (Abaqus)::

      W = sum_i 2 mu_i / alpha_i^2 (lb1^a_i + lb2^a_i + lb3^a_i - 3),  lb_a = J^(-1/3) l_a

  the volumetric part ``(J - 1)^2 / D_1`` is added by FElupe's mean-dilatation body
  (``U = K/2 (J - 1)^2`` with ``K = 2 / D_1``, identical to Abaqus).
* Neo-Hooke (isochoric) is Ogden with ``alpha = 2``: ``mu/2 (I1b - 3)``.
* Hyperfoam (Abaqus), compressible, complete energy::

      W = sum_i 2 mu_i / alpha_i^2 [l1^a_i + l2^a_i + l3^a_i - 3 + (J^(-a_i b_i) - 1) / b_i]

For each term the principal Kirchhoff stresses ``tau_a = l_a dW/dl_a``, their log-stretch
derivatives ``h_ab = d tau_a / d ln l_b`` and the shear coefficients
``g_ab = (tau_a l_b^2 - tau_b l_a^2) / (l_a^2 - l_b^2)`` are closed-form. ``g_ab`` is
rewritten so that the difference quotient it contains,
``(l_a^(k) - l_b^(k)) / (l_a^2 - l_b^2)``, is evaluated with ``expm1`` of log-stretch
differences: it is accurate to round-off for near-equal stretches and takes its exact
L'Hopital limit ``k / 2 * l^(k-2)`` for exactly repeated stretches (no perturbation).

The material tangent in principal form (Simo & Taylor 1991, Holzapfel 2000 eq. 6.196)

    C = sum_ab (h_ab - 2 tau_a d_ab) / (l_a^2 l_b^2) N_a N_a N_b N_b
        + sum_(a != b) g_ab / (l_a^2 l_b^2) (N_a N_b N_a N_b + N_a N_b N_b N_a)

is pushed to the first Piola-Kirchhoff form FElupe expects,
``A_iJkL = d P_iJ / d F_kL = delta_ik S_JL + F_iI F_kK C_IJKL``, using the dyads
``D_ab = (F N_a) x N_b``. All arrays use FElupe's trailing ``(..., q, c)`` layout.

Why hand-written: FElupe's automatic-differentiation Ogden (tensortrax) is ~4x slower per
tangent than a closed-form kernel; this is the largest cost after the linear solver.

Example
-------
>>> import numpy as np
>>> from footfe.solve.kernels import PrincipalStretchMaterial
>>> umat = PrincipalStretchMaterial.ogden(mu=0.0143, alpha=7.3)
>>> F = np.eye(3).reshape(3, 3, 1, 1) * np.array([1.1, 1.0, 1.0]).reshape(3, 1, 1, 1)
>>> P, _ = umat.gradient([F, None])
>>> P.shape, umat.hessian([F, None])[0].shape
((3, 3, 1, 1), (3, 3, 3, 3, 1, 1))
"""

from __future__ import annotations

import numpy as np

#: (a, b) pairs a < b of principal directions
_PAIRS = ((0, 1), (0, 2), (1, 2))
_PAIR_A, _PAIR_B = [a for a, _ in _PAIRS], [b for _, b in _PAIRS]


def _ratio(k: float, d: np.ndarray) -> np.ndarray:
    """``expm1(k d) / expm1(2 d)``, with its limit ``k / 2`` at ``d = 0``."""
    den = np.expm1(2.0 * d)
    small = den == 0.0
    out = np.expm1(k * d) / np.where(small, 1.0, den)
    return np.where(small, 0.5 * k, out)


def _quotient(alpha: float, lam: np.ndarray, loglam: np.ndarray, a: int, b: int) -> np.ndarray:
    """``Q_ab = l_a^2 l_b^2 (l_a^(alpha-2) - l_b^(alpha-2)) / (l_a^2 - l_b^2)``, stable."""
    d = loglam[a] - loglam[b]
    return np.exp(2.0 * loglam[a] + (alpha - 2.0) * loglam[b]) * _ratio(alpha - 2.0, d)


def cofactor(F) -> np.ndarray:
    """``cof F = det(F) F^-T`` of 3x3 matrices in FElupe's layout (3, 3, ...), from the
    explicit 2x2 minors.

    >>> import numpy as np
    >>> F = np.array([[1.1, 0.2, 0.0], [0.0, 0.9, 0.1], [0.3, 0.0, 1.2]])
    >>> bool(np.allclose(cofactor(F), np.linalg.det(F) * np.linalg.inv(F).T, rtol=1e-14))
    True
    """
    F = np.asarray(F)
    cof = np.empty_like(F)
    for i in range(3):
        i1, i2 = (i + 1) % 3, (i + 2) % 3
        for j in range(3):
            j1, j2 = (j + 1) % 3, (j + 2) % 3
            cof[i, j] = F[i1, j1] * F[i2, j2] - F[i1, j2] * F[i2, j1]
    return cof


def symmetric_eigh(C: np.ndarray, tol: float = 1e-15, max_sweeps: int = 15):
    """Eigenvalues (Q, 3) and eigenvectors (Q, 3, 3, columns) of symmetric 3x3 matrices.

    Cyclic Jacobi rotations on the six unique entries stored as separate contiguous
    arrays (structure of arrays), so that each rotation is a handful of vectorized
    operations over all Q points: ~2x faster than ``numpy.linalg.eigh``'s per-matrix
    LAPACK loop for 3x3 matrices, and as accurate (backward error ~1e-15, exactly
    repeated eigenvalues need no special case). Falls back to ``numpy.linalg.eigh`` if a
    point has not converged after ``max_sweeps`` sweeps. Eigenvalues are not sorted.
    """
    Q = C.shape[0]
    a = [[np.array(C[:, i, j]) for j in range(3)] for i in range(3)]
    a[1][0], a[2][0], a[2][1] = a[0][1], a[0][2], a[1][2]
    zero = np.zeros(Q)
    v = [[np.ones(Q) if i == j else np.zeros(Q) for j in range(3)] for i in range(3)]
    scale = np.maximum(np.abs(a[0][0]) + np.abs(a[1][1]) + np.abs(a[2][2]), 1e-300)
    converged = False
    with np.errstate(over="ignore", invalid="ignore"):
        for _ in range(max_sweeps):
            if np.all(np.abs(a[0][1]) + np.abs(a[0][2]) + np.abs(a[1][2]) <= tol * scale):
                converged = True
                break
            for p, q, r in ((0, 1, 2), (0, 2, 1), (1, 2, 0)):
                apq = a[p][q]
                small = np.abs(apq) <= 1e-300 * scale
                theta = (a[q][q] - a[p][p]) / np.where(small, 1.0, 2.0 * apq)
                t = np.copysign(1.0, theta) / (np.abs(theta) + np.sqrt(theta * theta + 1.0))
                t[small | ~np.isfinite(t)] = 0.0
                c = 1.0 / np.sqrt(t * t + 1.0)
                sn = t * c
                app = a[p][p] - t * apq
                aqq = a[q][q] + t * apq
                arp = c * a[r][p] - sn * a[r][q]
                arq = sn * a[r][p] + c * a[r][q]
                a[p][p], a[q][q] = app, aqq
                a[p][q] = a[q][p] = zero
                a[r][p] = a[p][r] = arp
                a[r][q] = a[q][r] = arq
                for i in range(3):
                    vip, viq = v[i][p], v[i][q]
                    v[i][p] = c * vip - sn * viq
                    v[i][q] = sn * vip + c * viq
    if not converged:
        return np.linalg.eigh(C)
    w = np.stack([a[0][0], a[1][1], a[2][2]], 1)
    V = np.stack([np.stack(v[i], 1) for i in range(3)], 1)
    return w, V


class PrincipalStretchMaterial:
    """FElupe constitutive material: sum of Ogden (isochoric) and hyperfoam terms.

    Parameters
    ----------
    ogden : sequence of (mu, alpha)
        Isochoric Ogden terms, mu in MPa.
    foam : sequence of (mu, alpha, beta)
        Hyperfoam terms (complete energy, compressible), mu in MPa.

    Notes
    -----
    ``gradient([F, statevars])`` returns ``[P, statevars]`` (first Piola-Kirchhoff
    stress, MPa, shape (3, 3, q, c)); ``hessian([F, statevars])`` returns ``[A]`` with
    ``A[i, J, k, L] = dP_iJ / dF_kL`` (shape (3, 3, 3, 3, q, c)). For plane strain,
    FElupe passes a 3x3 F with ``F33 = 1``; it is handled the same way.
    """

    def __init__(self, ogden=(), foam=()):
        self.ogden_terms = tuple((float(m), float(a)) for m, a in ogden)
        self.foam_terms = tuple((float(m), float(a), float(b)) for m, a, b in foam)
        if not self.ogden_terms and not self.foam_terms:
            raise ValueError("PrincipalStretchMaterial needs at least one Ogden or foam term")
        self.kwargs = {"ogden": self.ogden_terms, "foam": self.foam_terms}
        self.x = [np.eye(3), np.zeros(0)]
        self._cache = None

    @classmethod
    def ogden(cls, mu, alpha):
        """Isochoric Ogden material; ``mu`` (MPa) and ``alpha`` scalars or sequences."""
        mu, alpha = np.atleast_1d(mu), np.atleast_1d(alpha)
        if mu.shape != alpha.shape:
            raise ValueError("Ogden mu and alpha must have the same number of terms")
        return cls(ogden=list(zip(mu, alpha)))

    @classmethod
    def neo_hooke(cls, mu):
        """Isochoric neo-Hooke ``mu/2 (I1b - 3)`` = Ogden with ``alpha = 2`` (mu in MPa)."""
        return cls(ogden=[(mu, 2.0)])

    @classmethod
    def hyperfoam(cls, mu, alpha, beta):
        """Abaqus hyperfoam; ``mu`` (MPa), ``alpha``, ``beta`` scalars or sequences."""
        mu, alpha, beta = np.atleast_1d(mu), np.atleast_1d(alpha), np.atleast_1d(beta)
        if not mu.shape == alpha.shape == beta.shape:
            raise ValueError("hyperfoam mu, alpha and beta must have the same number of terms")
        return cls(foam=list(zip(mu, alpha, beta)))

    # -- principal quantities -------------------------------------------------------------
    # Internally every array is quadrature-point-first, (Q, ...), Q = q * c, so that the
    # per-point 3x3 algebra runs as batched matmuls; the FElupe layout is restored at the end.
    def _principal(self, F):
        """Stretches (Q, 3), directions N (Q, 3, 3) (columns N_a), m = F N (Q, 3, 3)."""
        F = np.asarray(F, dtype=float)
        cache = self._cache
        if cache is not None and cache[0].shape == F.shape and np.array_equal(cache[0], F):
            return cache[1], cache[2], cache[3], cache[4]
        Fq = np.ascontiguousarray(F.reshape(9, -1).T).reshape(-1, 3, 3)
        detF = (  # explicit 3x3 determinant: numpy's LAPACK loop is ~10x slower here
            Fq[:, 0, 0] * (Fq[:, 1, 1] * Fq[:, 2, 2] - Fq[:, 1, 2] * Fq[:, 2, 1])
            - Fq[:, 0, 1] * (Fq[:, 1, 0] * Fq[:, 2, 2] - Fq[:, 1, 2] * Fq[:, 2, 0])
            + Fq[:, 0, 2] * (Fq[:, 1, 0] * Fq[:, 2, 1] - Fq[:, 1, 1] * Fq[:, 2, 0])
        )
        if not np.all(detF > 0):
            raise FloatingPointError("inverted element: det F <= 0 at a quadrature point")
        C = np.matmul(np.swapaxes(Fq, 1, 2), Fq)
        w, N = symmetric_eigh(C)
        lam = np.sqrt(w)
        m = np.matmul(Fq, N)
        # gradient and hessian are evaluated for the same F in each Newton iteration:
        # keep the decomposition of the last F (one eigh per iteration instead of two)
        self._cache = (F.copy(), lam, N, m, Fq)
        return lam, N, m, Fq

    def _coefficients(self, lam, need_tangent: bool):
        """tau (Q, 3); h (Q, 3, 3) and g (Q, 3) for the pairs (0,1), (0,2), (1,2)."""
        loglam = np.log(lam)
        logJ = loglam.sum(1)
        tau = np.zeros_like(lam)
        h = np.zeros(lam.shape + (3,)) if need_tangent else None
        g = np.zeros_like(lam) if need_tangent else None
        lt = lam.T
        llt = loglam.T
        for mu, alpha in self.ogden_terms:
            Jm = np.exp(-alpha / 3.0 * logJ)
            b = Jm[:, None] * np.exp(alpha * loglam)  # isochoric lb_a^alpha
            B = b.sum(1)
            tau += 2.0 * mu / alpha * (b - B[:, None] / 3.0)
            if need_tangent:
                h += 2.0 * mu * (b[:, :, None] * np.eye(3) - (b[:, :, None] + b[:, None, :]) / 3.0 + B[:, None, None] / 9.0)
                for k, (a, c) in enumerate(_PAIRS):
                    g[:, k] += 2.0 * mu / alpha * (Jm * _quotient(alpha, lt, llt, a, c) + B / 3.0)
        for mu, alpha, beta in self.foam_terms:
            Jf = np.exp(-alpha * beta * logJ)
            la = np.exp(alpha * loglam)
            tau += 2.0 * mu / alpha * (la - Jf[:, None])
            if need_tangent:
                h += 2.0 * mu * (la[:, :, None] * np.eye(3) + (beta * Jf)[:, None, None])
                for k, (a, c) in enumerate(_PAIRS):
                    g[:, k] += 2.0 * mu / alpha * (_quotient(alpha, lt, llt, a, c) + Jf)
        return tau, h, g

    # -- FElupe interface -----------------------------------------------------------------
    def gradient(self, x, out=None, **kwargs):
        """``[P, statevars]``: first Piola-Kirchhoff stress (MPa) of ``x = [F, statevars]``."""
        F, statevars = x[0], x[-1]
        lam, N, m, _ = self._principal(F)
        tau, _, _ = self._coefficients(lam, need_tangent=False)
        S = tau / lam**2
        P = np.matmul(m * S[:, None, :], np.swapaxes(N, 1, 2))  # sum_a S_a m_a x N_a
        P = P.reshape(-1, 9).T.reshape(F.shape)
        if out is not None:
            out[...] = P
            return [out, statevars]
        return [np.ascontiguousarray(P), statevars]

    def stress_derivative(self, F, family: str, term: int, param: str) -> np.ndarray:
        """``dP/dp`` (MPa per unit of ``p``, FElupe layout (3, 3, q, c)): the exact
        derivative of the first Piola-Kirchhoff stress at ``F`` in one material parameter,
        for adjoint / forward sensitivities of a converged state.

        ``family`` is ``"ogden"`` or ``"foam"``, ``term`` the term index, ``param`` one of
        ``"mu"``, ``"alpha"`` (and ``"beta"`` for foam). ``P`` is linear in the principal
        Kirchhoff stresses, so ``dP/dp`` follows from ``dtau/dp``: for an Ogden term
        ``tau_a = 2 mu / alpha (b_a - B / 3)`` with ``b_a = lb_a^alpha``, ``B = sum b``,
        ``dtau_a/dmu = tau_a / mu`` and ``dtau_a/dalpha = -tau_a / alpha + 2 mu / alpha
        (ln lb_a b_a - sum_b ln lb_b b_b / 3)``; for a foam term ``tau_a = 2 mu / alpha
        (l_a^alpha - J^(-alpha beta))`` likewise.

        >>> import numpy as np
        >>> m = PrincipalStretchMaterial.ogden(mu=0.01, alpha=7.0)
        >>> F = np.diag([1.1, 0.95, 0.97]).reshape(3, 3, 1, 1)
        >>> h = 1e-6
        >>> fd = (PrincipalStretchMaterial.ogden(0.01, 7.0 + h).gradient([F, None])[0]
        ...       - PrincipalStretchMaterial.ogden(0.01, 7.0 - h).gradient([F, None])[0]) / (2 * h)
        >>> bool(np.allclose(m.stress_derivative(F, "ogden", 0, "alpha"), fd, rtol=1e-7, atol=1e-12))
        True
        """
        terms = {"ogden": self.ogden_terms, "foam": self.foam_terms}.get(family)
        if terms is None:
            raise ValueError(f"family must be 'ogden' or 'foam', got {family!r}")
        if not 0 <= term < len(terms):
            raise ValueError(f"{family} term {term} does not exist (the material has {len(terms)})")
        allowed = ("mu", "alpha") if family == "ogden" else ("mu", "alpha", "beta")
        if param not in allowed:
            raise ValueError(f"{family} parameters are {allowed}, got {param!r}")
        lam, N, m, _ = self._principal(F)
        loglam = np.log(lam)
        logJ = loglam.sum(1)
        if family == "ogden":
            mu, alpha = terms[term]
            lbar = loglam - logJ[:, None] / 3.0
            b = np.exp(alpha * lbar)
            tau = 2.0 * mu / alpha * (b - b.sum(1)[:, None] / 3.0)
            if param == "mu":
                dtau = tau / mu
            else:
                lb = lbar * b
                dtau = -tau / alpha + 2.0 * mu / alpha * (lb - lb.sum(1)[:, None] / 3.0)
        else:
            mu, alpha, beta = terms[term]
            la = np.exp(alpha * loglam)
            Jf = np.exp(-alpha * beta * logJ)
            tau = 2.0 * mu / alpha * (la - Jf[:, None])
            if param == "mu":
                dtau = tau / mu
            elif param == "alpha":
                dtau = -tau / alpha + 2.0 * mu / alpha * (loglam * la + (beta * logJ * Jf)[:, None])
            else:
                dtau = np.repeat((2.0 * mu * logJ * Jf)[:, None], 3, axis=1)
        dS = dtau / lam**2
        dP = np.matmul(m * dS[:, None, :], np.swapaxes(N, 1, 2))
        return np.ascontiguousarray(dP.reshape(-1, 9).T.reshape(np.shape(F)))

    def hessian(self, x, out=None, **kwargs):
        """``[A]``: ``A_iJkL = dP_iJ/dF_kL`` (MPa) of ``x = [F, statevars]``.

        Evaluated in chunks of :attr:`chunk` quadrature points, written straight into the
        FElupe-layout output, so the temporaries stay small (~80 MB) at any mesh size.
        """
        F = x[0]
        lam, N, m, _ = self._principal(F)
        tau, h, g = self._coefficients(lam, need_tangent=True)
        Q = lam.shape[0]
        shape = (3, 3, 3, 3) + F.shape[2:]
        if out is None or out.shape != shape or not out.flags.c_contiguous:
            out = np.empty(shape)
        view = out.reshape(81, Q)
        for s0 in range(0, Q, self.chunk):
            sl = slice(s0, min(s0 + self.chunk, Q))
            view[:, sl] = self._tangent_chunk(lam[sl], N[sl], m[sl], tau[sl], h[sl], g[sl]).reshape(-1, 81).T
        return [out]

    #: quadrature points per chunk of the tangent evaluation
    chunk = 32768

    def cell_tangents(self, F, chunk: int):
        """Yield ``(cells, A)`` for consecutive slices ``cells`` of at most ``chunk`` cells
        (the last axis of ``F``): the tangent ``A_iJkL = dP_iJ / dF_kL`` (MPa) of those
        cells laid out ``[c, q, J, i, k, L]`` (cell-major, the gradient index of the test
        function first), for an element integration that runs over chunks of cells. The
        values are those of :meth:`hessian`, by the same operations per point.

        >>> import numpy as np
        >>> umat = PrincipalStretchMaterial.ogden(mu=0.0143, alpha=7.3)
        >>> F = (np.eye(3)[:, :, None, None] + 0.1 * np.random.default_rng(0).random((3, 3, 8, 3)))
        >>> A = umat.hessian([F, None])[0]
        >>> [(sl, At.shape) for sl, At in umat.cell_tangents(F, 2)]
        [(slice(0, 2, None), (2, 8, 3, 3, 3, 3)), (slice(2, 3, None), (1, 8, 3, 3, 3, 3))]
        >>> At = next(umat.cell_tangents(F, 2))[1]
        >>> bool(np.allclose(At[1].transpose(0, 2, 1, 3, 4), np.moveaxis(A[..., 1], -1, 0), rtol=0, atol=1e-15))
        True
        """
        tangent = self.cell_tangent_function(F)
        nc = F.shape[-1]
        for s0 in range(0, nc, chunk):
            sl = slice(s0, min(s0 + chunk, nc))
            yield sl, tangent(sl)

    def cell_tangent_function(self, F):
        """A function of a slice of cells (the last axis of ``F``) giving their tangent as
        :meth:`cell_tangents` does (``[c, q, J, i, k, L]``, MPa). The principal stretches
        of ``F`` are computed (or taken from the cache) here, once; the function reads
        them only, so calls for disjoint slices may run in parallel threads.

        >>> import numpy as np
        >>> umat = PrincipalStretchMaterial.ogden(mu=0.0143, alpha=7.3)
        >>> F = (np.eye(3)[:, :, None, None] + 0.1 * np.random.default_rng(0).random((3, 3, 8, 3)))
        >>> bool(np.array_equal(umat.cell_tangent_function(F)(slice(2, 3)), list(umat.cell_tangents(F, 2))[1][1]))
        True
        """
        lam, N, m, _ = self._principal(F)
        nq, nc = F.shape[-2], F.shape[-1]

        def tangent(sl: slice) -> np.ndarray:
            idx = (np.arange(sl.start, sl.stop)[:, None] + nc * np.arange(nq)[None, :]).ravel()  # (c, q) order
            li, Ni, mi = lam[idx], N[idx], m[idx]
            tau, h, g = self._coefficients(li, need_tangent=True)
            return self._tangent_chunk(li, Ni, mi, tau, h, g, rows_ji=True).reshape(-1, nq, 3, 3, 3, 3)

        return tangent

    @staticmethod
    def _tangent_chunk(lam, N, m, tau, h, g, rows_ji: bool = False):
        """(n, 9, 9) tangent A[(i,J), (k,L)] of n points from their principal quantities;
        ``rows_ji``: rows ordered (J, i) instead, i.e. ``A[(J,i), (k,L)]``."""
        n = lam.shape[0]
        l2 = lam**2
        # basis rows (n, 6, 9): D_aa = m_a x N_a (a = 0..2), Y_ab = m_a x N_b + m_b x N_a
        mt = np.ascontiguousarray(np.swapaxes(m, 1, 2))  # (n, a, i)
        Nt = np.ascontiguousarray(np.swapaxes(N, 1, 2))  # (n, a, J)
        Bt = np.empty((n, 6, 3, 3))
        pa, pb = _PAIR_A, _PAIR_B
        np.multiply(mt[:, :, :, None], Nt[:, :, None, :], out=Bt[:, :3])
        np.multiply(mt[:, pa, :, None], Nt[:, pb, None, :], out=Bt[:, 3:])
        Bt[:, 3:] += mt[:, pb, :, None] * Nt[:, pa, None, :]
        Bt = Bt.reshape(n, 6, 9)
        # coefficients, block diagonal (n, 6, 6): [(h_ab - 2 tau_a d_ab) / (l_a^2 l_b^2), 0;
        # 0, g_ab / (l_a^2 l_b^2)], applied block by block
        H = h - 2.0 * tau[:, :, None] * np.eye(3)
        GB = np.empty((n, 6, 9))
        np.matmul(H / (l2[:, :, None] * l2[:, None, :]), Bt[:, :3], out=GB[:, :3])
        np.multiply((g / (l2[:, pa] * l2[:, pb]))[:, :, None], Bt[:, 3:], out=GB[:, 3:])
        left = Bt.reshape(n, 6, 3, 3).transpose(0, 1, 3, 2).reshape(n, 6, 9) if rows_ji else Bt
        A = np.matmul(np.swapaxes(left, 1, 2), GB)  # (n, 9, 9)
        # geometric part delta_ik S_JL, S = sum_a S_a N_a x N_a
        S = tau / l2
        Smat = np.matmul(N * S[:, None, :], Nt)
        if rows_ji:
            A5 = A.reshape(n, 3, 3, 3, 3)  # [J, i, k, L]
            for i in range(3):
                A5[:, :, i, i, :] += Smat
            return A
        for i in range(3):
            A[:, 3 * i : 3 * i + 3, 3 * i : 3 * i + 3] += Smat
        return A
