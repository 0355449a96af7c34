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

__all__ = ["Assembler", "Diverged", "as_matrix", "as_vector", "dot", "norm"]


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

    @staticmethod
    def _mean_dilatation(item) -> bool:
        import felupe as fem

        return isinstance(item, fem.SolidBodyNearlyIncompressible) and hasattr(item, "_extract")

    def assemble_matrix(self):
        """Full tangent matrix (csr) at the state of the last :meth:`assemble_vector`."""
        t0 = time.perf_counter()
        K = None
        for item in self.items:
            Ki = as_matrix(item.assemble.matrix(), self.ndof)
            m = getattr(item.assemble, "multiplier", None)
            if m is not None:
                Ki = Ki * m
            K = Ki if K is None else K + Ki
            if self.release_buffers and self._felupe_solid(item):
                # FElupe keeps the 4th-order elasticity (81 values per point) and the
                # element matrices as reusable buffers; dropping them before the
                # factorization lowers the peak memory (docs/solve.md)
                res = item.results
                res.hessian = res.elasticity = res.stiffness_values = res.stiffness = None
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

