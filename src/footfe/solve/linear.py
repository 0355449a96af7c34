"""Sparse linear solvers for the Newton systems: MKL PARDISO (pypardiso) or SciPy.

PARDISO is used where ``pypardiso`` imports (x86_64); SciPy's SuperLU otherwise. The
tangent of a hyperelastic body is symmetric, so by default PARDISO is run as *real
symmetric indefinite* (``mtype = -2``) on the upper triangle, which roughly halves the
factorization work and memory against the general ``mtype = 11``. The solver keeps its
factorization: :meth:`LinearSolver.solve` may be called many times per
:meth:`LinearSolver.factorize` (modified Newton, BFGS).

Why not ``pypardiso.spsolve``: it always uses the general type 11 and re-checks the whole
matrix on each call; here the factorization is held explicitly.

Example
-------
>>> import numpy as np, scipy.sparse as sp
>>> from footfe.solve.linear import LinearSolver
>>> A = sp.csr_matrix(np.array([[4.0, 1.0], [1.0, 3.0]]))
>>> ls = LinearSolver("scipy")
>>> ls.factorize(A)
>>> np.allclose(A @ ls.solve(np.array([1.0, 2.0])), [1.0, 2.0])
True
"""

from __future__ import annotations

import functools
import os
import time

import numpy as np
import scipy.sparse as sp


def _embed(A, P, cache=None):
    """``(B, same)``: ``A`` (csr, sorted, no duplicates) with the entries of pattern
    ``P`` added as explicit zeros; ``same`` is True when ``A``'s pattern lies inside
    ``P`` (then ``B`` has exactly ``P``'s pattern).

    ``cache`` (a dict owned by the caller) keeps the positions of the last ``A``'s
    pattern in ``P``: Newton's tangents repeat one pattern until a contact node enters or
    leaves, and the search costs more than the copy (at 26k, 7 M entries: a sort-search
    per factorization was 8 % of the MRI scenario, docs/solve.md)."""
    if cache is not None:
        hit = cache.get("pos")
        if (hit is not None and np.array_equal(cache["P_indptr"], P.indptr) and np.array_equal(cache["P_indices"], P.indices)
                and np.array_equal(cache["A_indptr"], A.indptr) and np.array_equal(cache["A_indices"], A.indices)):
            data = np.zeros(P.nnz, dtype=A.dtype)
            data[hit] = A.data
            return sp.csr_matrix((data, P.indices, P.indptr), shape=A.shape), True
    n = A.shape[1]
    rows_a = np.repeat(np.arange(A.shape[0], dtype=np.int64), np.diff(A.indptr))
    key_a = rows_a * n + A.indices
    rows_p = np.repeat(np.arange(P.shape[0], dtype=np.int64), np.diff(P.indptr))
    key_p = rows_p * n + P.indices
    pos = np.searchsorted(key_p, key_a)
    pos_c = np.minimum(pos, len(key_p) - 1)
    if np.all(key_p[pos_c] == key_a):
        data = np.zeros(len(key_p), dtype=A.dtype)
        data[pos_c] = A.data
        if cache is not None:
            cache.update(pos=pos_c, P_indptr=P.indptr.copy(), P_indices=P.indices.copy(),
                         A_indptr=A.indptr.copy(), A_indices=A.indices.copy())
        return sp.csr_matrix((data, P.indices, P.indptr), shape=A.shape), True
    key = np.union1d(key_p, key_a)
    data = np.zeros(len(key), dtype=A.dtype)
    data[np.searchsorted(key, key_a)] = A.data
    rows, cols = np.divmod(key, n)
    indptr = np.zeros(A.shape[0] + 1, dtype=np.int32)
    np.cumsum(np.bincount(rows, minlength=A.shape[0]), out=indptr[1:])
    return sp.csr_matrix((data, cols.astype(np.int32), indptr), shape=A.shape), False


def asymmetry(A) -> float:
    """``max |A - A^T| / max |A|`` of a square sparse matrix (0 for a symmetric one, 0
    for an all-zero one): whether a tangent may be factorized as symmetric.

    >>> import scipy.sparse as sp
    >>> asymmetry(sp.csr_matrix([[2.0, 1.0], [1.0, 3.0]])), asymmetry(sp.csr_matrix([[2.0, 1.0], [0.0, 4.0]]))
    (0.0, 0.25)
    """
    A = sp.csr_matrix(A)
    scale = abs(A).max() if A.nnz else 0.0
    if scale == 0.0:
        return 0.0
    D = (A - A.T).tocsr()
    return float(abs(D).max() / scale) if D.nnz else 0.0


@functools.lru_cache(maxsize=1)
def pardiso_available() -> bool:
    """True if pypardiso and its MKL runtime load (cached)."""
    try:
        import glob
        import sys

        guessed = False
        if "PYPARDISO_MKL_RT" not in os.environ:
            # pypardiso falls back to a recursive search of the whole environment (~1 s,
            # already on import, which creates a module-level solver); MKL from PyPI
            # installs its runtime directly in <prefix>/lib
            hits = sorted(glob.glob(os.path.join(sys.prefix, "lib", "libmkl_rt.so*")), key=len)
            if hits:
                os.environ["PYPARDISO_MKL_RT"] = hits[0]
                guessed = True
        try:
            import pypardiso

            solver = pypardiso.PyPardisoSolver()
        except OSError:
            if not guessed:
                raise
            os.environ.pop("PYPARDISO_MKL_RT", None)  # our guess did not load: let it search
            import pypardiso

            solver = pypardiso.PyPardisoSolver()
        # pypardiso searches the whole environment for mkl_rt on every construction
        # (~1 s); remember the library it found for later handles of this process
        os.environ.setdefault("PYPARDISO_MKL_RT", solver.libmkl._name)
        return True
    except Exception:  # ImportError, OSError of a missing mkl_rt
        return False


class LinearSolver:
    """Factorize once, solve many times.

    Parameters
    ----------
    backend : {"auto", "pardiso", "scipy"}
        ``"auto"`` takes PARDISO where it imports, SciPy otherwise.
    symmetric : bool
        Treat the matrix as symmetric (PARDISO ``mtype=-2`` on the upper triangle;
        SuperLU in symmetric mode). Default True.
    precision : {"double", "single"}
        ``"single"`` (PARDISO only): float32 factorization and solves (MKL
        ``iparm(28) = 1``), ``refine`` steps (default 2) of iterative refinement against the
        double matrix. Each step gains a factor ~1 / (cond * 6e-8), so on ill-conditioned
        systems a Newton or BFGS iteration may need more steps. The Newton convergence
        test always uses the double-precision residual, so results are never less
        accurate. Speed and accuracy are measured in docs/solve.md.
    shapes : int
        PARDISO: factorizations of this many matrix sizes are kept, each with its
        symbolic analysis (least recently used dropped), so a solver that alternates
        between dof partitions (a travel-controlled probe, then force control) analyses
        each once per problem, not once per switch. Each costs the memory of its
        factors.
    matching : bool or None
        PARDISO's weighted matching and scaling (``iparm(11)``, ``iparm(13)``); None:
        MKL's default for the type (on for the general type, off for the symmetric one).
        Off saves ~0.1 s of analysis and factorization at 26k; measured on frictional
        tangents in docs/solve.md.

    Attributes
    ----------
    name : str
        What ran, e.g. ``"pardiso(mtype=-2, symmetric)"``; reported in every result.
    time_factorize, time_solve : float
        Accumulated wall seconds; ``n_factorize``, ``n_solve``, ``n_analysis`` (symbolic
        analyses, PARDISO) count the calls.
    perturbed_pivots : int
        PARDISO's perturbed pivots of the last factorization (> 0: near-singular).
    """

    def __init__(self, backend: str = "auto", symmetric: bool = True, precision: str = "double", refine: int = 2,
                 shapes: int = 2, matching: bool | None = None):
        if precision not in ("double", "single"):
            raise ValueError(f"precision must be 'double' or 'single', got {precision!r}")
        if int(refine) < 0:
            raise ValueError(f"refine must be >= 0, got {refine}")
        if backend not in ("auto", "pardiso", "scipy"):
            raise ValueError(f"linear solver backend must be 'auto', 'pardiso' or 'scipy', got {backend!r}")
        if backend == "auto":
            backend = "pardiso" if pardiso_available() else "scipy"
        elif backend == "pardiso" and not pardiso_available():
            raise ValueError("linear solver backend 'pardiso' requested but pypardiso / MKL does not load here")
        self.backend = backend
        self.symmetric = bool(symmetric)
        # single precision is a PARDISO feature (iparm(28)); SciPy always runs double
        self.precision = precision if backend == "pardiso" else "double"
        self.refine = int(refine)
        if int(shapes) < 1:
            raise ValueError(f"shapes must be >= 1, got {shapes}")
        self.shapes = int(shapes)
        self.matching = None if matching is None else bool(matching)
        self._slots: dict = {}  # matrix size -> (PARDISO handle, analysed pattern), by recent use
        self._full = None
        self._pardiso = None
        self._lu = None
        self._A = None
        self.time_factorize = 0.0
        self.time_solve = 0.0
        self.n_factorize = 0
        self.n_solve = 0
        self.n_analysis = 0
        self.perturbed_pivots = 0
        #: optional sparse matrix whose pattern every analysis of a matrix of a new shape
        #: includes (e.g. every dof coupling a contact may create), so later
        #: factorizations of that shape reuse it
        self.seed = None
        self._embed_cache: dict = {}  # positions of the last tangent's pattern in the analysed one

    @property
    def name(self) -> str:
        if self.backend == "pardiso":
            base = "pardiso(mtype=-2, symmetric" if self.symmetric else "pardiso(mtype=11, general"
            if self.matching is not None:
                base += ", matching" if self.matching else ", no matching"
            if self.precision == "single":
                return base + f", single precision + {self.refine} refinement)"
            return base + ")"
        return "scipy-superlu(symmetric mode)" if self.symmetric else "scipy-superlu(general)"

    def factorize(self, A) -> None:
        """Factorize the square sparse matrix ``A`` (replaces a previous factorization).

        Raises ``numpy.linalg.LinAlgError`` if the factorization fails (singular matrix),
        which the :class:`~footfe.solve.Solver` treats as divergence (cutback)."""
        t0 = time.perf_counter()
        A = sp.csr_matrix(A)
        if A.shape[0] != A.shape[1]:
            raise ValueError(f"matrix must be square, got {A.shape}")
        if A.shape[0] == 0:
            raise ValueError("empty system: every degree of freedom is prescribed")
        if self.backend == "pardiso":
            import pypardiso

            self._select(A.shape[0])
            if self._pardiso is None:  # one handle per kept shape (its init searches for MKL)
                self._pardiso = pypardiso.PyPardisoSolver(mtype=-2 if self.symmetric else 11)
                for k, v in self.iparm().items():
                    self._pardiso.iparm[k] = v
            self._full = A if self.precision == "single" and self.refine else None
            if self.symmetric:
                A = sp.triu(A, format="csr")
            A.sum_duplicates()
            A.sort_indices()
            self._pardiso._check_A(A)
            if self.precision == "single":
                A = sp.csr_matrix((A.data.astype(np.float32), A.indices, A.indptr), shape=A.shape)
            same_pattern = (
                self._A is not None
                and self._A.shape == A.shape
                and np.array_equal(self._A.indptr, A.indptr)
                and np.array_equal(self._A.indices, A.indices)
            )
            new_shape = self._A is None or self._A.shape != A.shape
            if new_shape and self.seed is not None and self.seed.shape == A.shape:
                seed = sp.triu(self.seed, format="csr") if self.symmetric else sp.csr_matrix(self.seed)
                seed.sum_duplicates()
                seed.sort_indices()
                A, _ = _embed(A, seed)
            if not same_pattern and self._A is not None and self._A.shape == A.shape:
                # contact changes the sparsity pattern whenever a node enters or leaves
                # the contact set; embedding A in the union with the analysed pattern
                # keeps the fill-reducing ordering (one PARDISO analysis per solve
                # instead of one per contact change)
                A, same_pattern = _embed(A, self._A, self._embed_cache)
            # same sparsity pattern: numerical factorization only (phase 22), keeping the
            # fill-reducing ordering and symbolic factorization of the last analysis
            self._pardiso.set_phase(22 if same_pattern else 12)
            try:
                self._pardiso._call_pardiso(A, np.zeros((A.shape[0], 1), dtype=A.dtype))
            except pypardiso.pardiso_wrapper.PyPardisoError as exc:
                self._A = None
                self._slots[A.shape[0]] = (self._pardiso, None)
                raise np.linalg.LinAlgError(f"PARDISO factorization failed (error {exc.value})") from None
            self.n_analysis += 0 if same_pattern else 1
            # PARDISO perturbs tiny pivots instead of failing on a (near-)singular matrix;
            # the count is kept so a caller can tell (the Newton residual check still
            # rejects a garbage step)
            self.perturbed_pivots = int(self._pardiso.iparm[13])
            self._A = A
            self._slots[A.shape[0]] = (self._pardiso, A)
        else:
            from scipy.sparse.linalg import splu

            opts = dict(SymmetricMode=True) if self.symmetric else {}
            try:
                self._lu = splu(A.tocsc(), permc_spec="MMD_AT_PLUS_A" if self.symmetric else "COLAMD", options=opts)
            except RuntimeError as exc:  # "Factor is exactly singular"
                raise np.linalg.LinAlgError(f"SuperLU factorization failed: {exc}") from None
        self.time_factorize += time.perf_counter() - t0
        self.n_factorize += 1

    def solve(self, b: np.ndarray) -> np.ndarray:
        """Solve ``A x = b`` with the last factorization (b: 1-D array)."""
        t0 = time.perf_counter()
        b = np.ascontiguousarray(b, dtype=float)
        if self.backend == "pardiso":
            if self._pardiso is None:
                raise RuntimeError("LinearSolver.solve called before factorize")
            self._pardiso.set_phase(33)
            if self.precision == "single":
                x = self._solve32(b)
                for _ in range(self.refine):  # iterative refinement with the double matrix
                    x += self._solve32(b - self._full @ x)
            else:
                x = self._pardiso._call_pardiso(self._A, np.asfortranarray(b))
        else:
            if self._lu is None:
                raise RuntimeError("LinearSolver.solve called before factorize")
            x = self._lu.solve(b)
        self.time_solve += time.perf_counter() - t0
        self.n_solve += 1
        return np.asarray(x).reshape(b.shape)

    def iparm(self) -> dict:
        """The PARDISO ``iparm`` entries (0-based index -> value) this solver sets; empty:
        MKL's defaults for the matrix type (``iparm(1) = 0``).

        Single precision or an explicit ``matching`` needs user-set values: MKL's defaults
        for the type (nested dissection, pivot perturbation 1e-8 symmetric / 1e-13
        general, scaling and matching on for the general type only), then
        ``iparm(28) = 1`` (factorization and solves in float32: ~3x faster, half the
        memory) and ``iparm(11) = iparm(13) = matching``.

        >>> LinearSolver("scipy").iparm()
        {}
        """
        if self.backend != "pardiso" or (self.precision == "double" and self.matching is None):
            return {}
        ip = {0: 1, 1: 2, 9: 8, 10: 0, 12: 0} if self.symmetric else {0: 1, 1: 2, 9: 13, 10: 1, 12: 1}
        ip.update({17: -1, 20: 1})
        if self.matching is not None:
            ip[10] = ip[12] = int(bool(self.matching))
        if self.precision == "single":
            ip[27] = 1
        return ip

    def _select(self, n: int) -> None:
        """Make the kept factorization of size ``n`` the active one (none yet: a new
        handle is made by :meth:`factorize`), dropping the least recently used beyond
        ``shapes``."""
        if n in self._slots:
            self._pardiso, self._A = self._slots.pop(n)
        else:
            self._pardiso = self._A = None
            while len(self._slots) >= self.shapes:
                old = self._slots.pop(next(iter(self._slots)))[0]
                old.free_memory(everything=True)
        self._slots[n] = (self._pardiso, self._A)  # most recent last

    def _solve32(self, b):
        x = self._pardiso._call_pardiso(self._A, np.asfortranarray(b, dtype=np.float32))
        return np.asarray(x, dtype=float).reshape(b.shape)

    def release(self) -> None:
        """Free the factorization memory."""
        for handle, _ in self._slots.values():
            if handle is not None:
                handle.free_memory(everything=True)
        self._slots = {}
        self._pardiso = self._lu = self._A = None

    def __del__(self):
        # MKL holds PARDISO's factors outside Python's heap, so a solver dropped without
        # release() kept them: a 26k bone-configuration search grew to 12 GB in ~20
        # solves (docs/bone_config.md, session 10). Problems share their solvers, so this
        # runs only once nothing can solve with them any more.
        try:
            self.release()
        except Exception:  # interpreter shutdown: MKL may already be gone
            pass
