"""Assembly of the global system from FElupe items (units mm, N).

:class:`Assembler` holds the global field and the items and sums their vectors and
matrices into the full residual ``r`` (internal minus external nodal forces, N) and the
tangent ``K = dr/du`` (csr, N/mm). An item follows FElupe's *Item* protocol
(``field``, ``assemble.vector`` / ``assemble.matrix``, ``results``; optionally
``assemble.multiplier``, ``checkpoint()`` / ``restore()``); its vector and matrix may be
smaller than the global system.
"""

from __future__ import annotations

import math
import time

import numpy as np
import scipy.sparse as sp

__all__ = ["Assembler", "Diverged", "MatrixSum", "as_matrix", "as_vector", "dot", "norm"]


class Diverged(Exception):
    """A Newton increment that cannot converge (the stepping cuts it back)."""


def dot(a, b) -> float:
    """Dot product of 1-D arrays without BLAS: a threaded BLAS ``ddot`` costs
    milliseconds of thread wake-up per call on a loaded machine."""
    return float(np.einsum("i,i->", np.ravel(a), np.ravel(b)))


def norm(v) -> float:
    """Euclidean norm of a 1-D array (see :func:`_dot`)."""
    return math.sqrt(dot(v, v))


def as_vector(r, n: int) -> np.ndarray:
    """Dense 1-D vector of length n from an item's (sparse) vector."""
    if sp.issparse(r):
        r = r.toarray()
    r = np.asarray(r, dtype=float).ravel()
    if r.size > n:
        raise ValueError(f"an item assembled a vector of size {r.size} > system size {n}")
    if r.size < n:
        r = np.concatenate([r, np.zeros(n - r.size)])
    return r


def as_matrix(K, n: int):
    """``K`` as an (n, n) csr matrix (an item may assemble a smaller system)."""
    K = sp.csr_matrix(K)
    if K.shape != (n, n):
        if K.shape[0] > n or K.shape[1] > n:
            raise ValueError(f"an item assembled a matrix of shape {K.shape} > system size {n}")
        K = K.copy()
        K.resize((n, n))
    return K


class MatrixSum:
    """Sum of same-shape csr matrices whose patterns repeat between calls (the items'
    tangents between Newton iterations): the positions of each matrix's entries in the
    union pattern are kept while every pattern is unchanged, so a sum is one scatter-add
    per matrix instead of a merge per pair (the merges were 7 % of the 26k MRI scenario's
    profile, docs/solve.md). The values equal the pairwise sum ``A + B + ...`` bit for bit
    (same order of additions); the pattern may keep entries that cancel to zero. A changed
    pattern re-analyses the union (a sort of every entry, ~10 pairwise merges), so it is
    for matrices of fixed pattern (the solid bodies).

    Example
    -------
    >>> import numpy as np, scipy.sparse as sp
    >>> from footfe.solve.assembly import MatrixSum
    >>> A, B = sp.csr_matrix(np.eye(3)), sp.csr_matrix(np.ones((3, 3)))
    >>> s = MatrixSum()
    >>> np.array_equal(s.add([A, B]).toarray(), (A + B).toarray()), float(s.add([2 * A, B])[0, 0])
    (True, 3.0)
    """

    def __init__(self):
        self._patterns = None  # [(indptr, indices)] of the last call's matrices
        self._union = None  # (indptr, indices) of their union
        self._pos = None  # per matrix: positions of its entries in the union

    def add(self, mats):
        """The sum of ``mats`` (csr, one shape) as a csr matrix."""
        mats = [sp.csr_matrix(M) for M in mats]
        for M in mats:
            if not M.has_canonical_format:
                M.sum_duplicates()
        if len(mats) == 1:
            return mats[0].copy()
        if not self._same(mats):
            self._analyse(mats)
        indptr, indices = self._union
        data = np.zeros(len(indices), dtype=np.result_type(*[M.dtype for M in mats]))
        for M, pos in zip(mats, self._pos):
            data[pos] += M.data
        return sp.csr_matrix((data, indices, indptr), shape=mats[0].shape)

    def _same(self, mats) -> bool:
        return (self._patterns is not None and len(self._patterns) == len(mats)
                and all(np.array_equal(p, M.indptr) and np.array_equal(i, M.indices)
                        for (p, i), M in zip(self._patterns, mats)))

    def _analyse(self, mats) -> None:
        n = mats[0].shape[1]
        keys = [np.repeat(np.arange(M.shape[0], dtype=np.int64), np.diff(M.indptr)) * n + M.indices for M in mats]
        union = np.unique(np.concatenate(keys))
        rows, cols = np.divmod(union, n)
        indptr = np.zeros(mats[0].shape[0] + 1, dtype=np.int32)
        np.cumsum(np.bincount(rows, minlength=mats[0].shape[0]), out=indptr[1:])
        self._union = (indptr, cols.astype(np.int32))
        self._pos = [np.searchsorted(union, k) for k in keys]
        self._patterns = [(M.indptr.copy(), M.indices.copy()) for M in mats]


class Assembler:
    """Residual and tangent of a list of items on one global field (see module docstring).

    Parameters
    ----------
    field : felupe.FieldContainer
        The global unknowns (displacement field first, mm).
    items : list
        FElupe items (solid bodies, contact, constraints, loads).
    release_buffers : bool
        Drop FElupe solid bodies' tangent buffers after each matrix assembly (lower peak
        memory; they are re-allocated at the next assembly).
    reduction : footfe.solve.reduction.RigidElimination or None
        Eliminated rigid bodies: their nodes are placed on the rigid motion whenever the
        unknowns are set, the residual and tangent are the reduced ``T^T r`` and
        ``T^T K T + geometric term`` (slave rows empty; :attr:`r_full` keeps the full
        residual) and :meth:`partition` leaves the slave dofs out.

    Example
    -------
    >>> import felupe as fem
    >>> from footfe.solve.assembly import Assembler
    >>> field = fem.FieldContainer([fem.Field(fem.RegionHexahedron(fem.Cube(n=2)), dim=3)])
    >>> a = Assembler(field, [fem.SolidBody(fem.NeoHooke(mu=1.0, bulk=2.0), field)])
    >>> float(abs(a.assemble_vector()).max()), a.assemble_matrix().shape
    (0.0, (24, 24))
    """

    def __init__(self, field, items, release_buffers: bool = True, reduction=None):
        for i, item in enumerate(items):
            for attr in ("field", "assemble", "results"):
                if not hasattr(item, attr):
                    raise ValueError(f"item {i} ({type(item).__name__}) is not a FElupe item: no {attr!r}")
        self.field = field
        self.items = list(items)
        self.ndof = int(np.sum(field.fieldsizes))
        self.release_buffers = release_buffers
        self.K = None  # last assembled full tangent (csr)
        self._sum = MatrixSum()
        self._cells = None  # CellSum of the cell-path bodies, made on first use
        self.r = None  # last assembled residual (reduced with a reduction)
        self.r_full = None  # the same before the reduction
        self.reduction = reduction
        self.timings = {"assemble_vector": 0.0, "assemble_matrix": 0.0, "n_vector": 0, "n_matrix": 0}

    def values(self) -> np.ndarray:
        return np.concatenate([f.values.ravel() for f in self.field.fields])

    def set_values(self, x: np.ndarray) -> None:
        offsets = np.insert(self.field.offsets, 0, 0)
        for f, o in zip(self.field.fields, offsets):
            f.values[...] = x[o : o + f.values.size].reshape(f.values.shape)
        if self.reduction is not None:
            self.reduction.place(self.field)

    def partition(self, boundaries):
        """``(dof0, dof1)``: prescribed and free dofs of ``boundaries`` (FElupe's
        partition), the free ones without the slaves of the reduction."""
        import felupe as fem

        dof0, dof1 = fem.dof.partition(self.field, boundaries)
        if self.reduction is not None:
            slaves = self.reduction.slaves()
            if np.intersect1d(dof0, slaves).size:
                raise ValueError("a boundary prescribes nodes of an eliminated rigid body; prescribe its joint "
                                 "angles or reference point instead")
            dof1 = np.setdiff1d(dof1, slaves)
        return dof0, dof1

    def reduce_vector(self, v) -> np.ndarray:
        """A full-system vector (e.g. ``dR/dp``) in the solver's unknowns: ``T^T v`` with
        a reduction, ``v`` without."""
        return v if self.reduction is None else self.reduction.reduce_vector(v)

    def expand(self, du) -> np.ndarray:
        """A change of the solver's unknowns (e.g. ``du/dp`` on the free dofs) on every
        dof: ``T du`` with a reduction (the rigid bodies' nodes follow), ``du`` without."""
        return du if self.reduction is None else self.reduction.expand(du)

    def largest_move(self, du1) -> float:
        """Largest change of a nodal displacement component (mm) in a step ``du1`` of the free dofs
        (:attr:`dof1`); with a reduction the eliminated bodies' nodes count, through the
        reference translation and joint angles that move them."""
        if self.reduction is None:
            return float(np.abs(du1).max(initial=0.0))
        du = np.zeros(self.ndof)
        du[self.dof1] = du1
        return self.reduction.largest_move(du)

    def assemble_vector(self) -> np.ndarray:
        """Full residual vector r(x) at the current field values (N)."""
        t0 = time.perf_counter()
        r = np.zeros(self.ndof)
        for item in self.items:
            item.field.link(self.field)
            if self._mean_dilatation(item):
                # FElupe updates the condensed volume ratio by its linearization,
                # Jbar = (v_old + h . du) / V; a first kinematics update at the new u
                # makes the update below exact (du = 0: Jbar = v / V), so r(u) is a
                # function of u alone (consistent tangent, clean BFGS secants)
                item._extract(item.field)
            ri = as_vector(item.assemble.vector(field=item.field), self.ndof)
            m = getattr(item.assemble, "multiplier", None)
            r += ri if m is None else m * ri
        self.timings["assemble_vector"] += time.perf_counter() - t0
        self.timings["n_vector"] += 1
        if not np.all(np.isfinite(r)):
            raise Diverged("non-finite residual")
        self.r_full = r
        if self.reduction is not None:
            r = self.reduction.reduce_vector(r, record=True)
        self.r = r
        return r

    @staticmethod
    def _felupe_solid(item) -> bool:
        import felupe as fem

        return isinstance(item, (fem.SolidBody, fem.SolidBodyNearlyIncompressible))

    def _cell_path(self, item) -> bool:
        """A body footfe assembles by cells (multiplier 1), see :class:`~footfe.solve.cell_assembly.CellSum`."""
        if not (hasattr(item, "cell_matrices") and item.cell_path()
                and getattr(item.assemble, "multiplier", None) in (None, 1)):
            return False
        if self._cells is None:
            from .cell_assembly import CellSum

            self._cells = CellSum()
        return True

    @staticmethod
    def _mean_dilatation(item) -> bool:
        """A FElupe mean-dilatation body whose state update is linearized (footfe's
        :class:`~footfe.solve.mean_dilatation.MeanDilatationBody` updates exactly)."""
        import felupe as fem

        from .mean_dilatation import MeanDilatationBody

        return (isinstance(item, fem.SolidBodyNearlyIncompressible) and hasattr(item, "_extract")
                and not isinstance(item, MeanDilatationBody))

    def assemble_matrix(self):
        """Full tangent matrix (csr) at the state of the last :meth:`assemble_vector`."""
        t0 = time.perf_counter()
        solids, others, cell_bodies = [], [], []
        for item in self.items:
            if self._cell_path(item):
                # footfe's cell-path bodies: element matrices of all of them are scattered
                # at once below (no per-body matrix and no sum of them)
                cell_bodies.append(item)
                continue
            Ki = as_matrix(item.assemble.matrix(), self.ndof)
            m = getattr(item.assemble, "multiplier", None)
            if m is not None:
                Ki = Ki * m
            # the bodies' patterns are fixed (their cells); contacts change theirs with
            # the active set, and re-analysing the union each time costs more than a merge
            (solids if self._felupe_solid(item) else others).append(Ki)
            if self.release_buffers and self._felupe_solid(item):
                # FElupe keeps the 4th-order elasticity (81 values per point) and the
                # element matrices as reusable buffers; dropping them before the
                # factorization lowers the peak memory (docs/solve.md)
                res = item.results
                res.hessian = res.elasticity = res.stiffness_values = res.stiffness = None
        if cell_bodies:
            solids.insert(0, as_matrix(self._cells.matrix(cell_bodies), self.ndof))
        K = (solids[0] if len(solids) == 1 else self._sum.add(solids)) if solids else None
        for Ki in others:
            if Ki.nnz or K is None:
                K = Ki if K is None else K + Ki
        self.timings["assemble_matrix"] += time.perf_counter() - t0
        self.timings["n_matrix"] += 1
        if not np.all(np.isfinite(K.data)):
            raise Diverged("non-finite tangent")
        if self.reduction is not None:
            t1 = time.perf_counter()
            K = self.reduction.reduce_matrix(K, self.r_full)
            self.timings["reduce_matrix"] = self.timings.get("reduce_matrix", 0.0) + time.perf_counter() - t1
        self.K = K
        return K

    def tangent(self, reassemble: bool = True):
        """``(K, dof1, dof0)``: the tangent (csr, N/mm) with the free / prescribed dof
        partition, for adjoint sensitivities (``K[dof1][:, dof1]``).

        ``reassemble=True`` (default) assembles it at the current (converged) state;
        ``False`` returns the last assembled one, which for ``modified`` / ``bfgs`` may
        belong to an earlier increment."""
        if reassemble:
            self.assemble_vector()
            self.assemble_matrix()
        return self.K, self.dof1, self.dof0

    def checkpoint(self):
        """``(x, item checkpoints)``: the unknowns and every item's internal state."""
        items = [item.checkpoint() if hasattr(item, "checkpoint") else None for item in self.items]
        return self.values().copy(), items

    def restore(self, cp) -> None:
        """Restore a :meth:`checkpoint`."""
        x, items = cp
        self.set_values(x)
        for item, c in zip(self.items, items):
            if c is not None:
                item.field.link(self.field)
                item.restore(c)

