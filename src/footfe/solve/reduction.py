"""Rigid bones by elimination: the master-slave reduction of a joint chain (mm, N, rad).

:class:`RigidElimination` makes the nodes of every body of an eliminated
:class:`~footfe.solve.items.RigidChain` (``multiplier=None``) follow its rigid motion
exactly, as Abaqus' and FEBio's rigid bodies do::

    x_n = x_J(q) + R(q) (X_n - X_J)

with the *reduced* (master) unknowns ``m``: the three translations ``t`` of the reference
point and one angle ``q`` per joint. The bodies' nodes (and the unused components of the
joint points) are *slaves*: they leave the system of equations and are placed on their
rigid motion whenever the unknowns are set (:meth:`place`). With ``T = du/dm`` (identity
on the other dofs; ``I`` and ``dy/dq = w x (y - p)`` on a slave node), Newton solves

    reduced residual   T^T r
    reduced tangent    T^T K T + sum_n r_n . d2y_n/dm2

where ``r_n`` is the residual at slave node ``n`` (the force its bone exerts on it) and the
second term is the geometric stiffness of the finite rotations (exact; only joint-angle
pairs have second derivatives). A prescribed angle stays a Dirichlet boundary on its
joint point (its reduced reaction is the joint moment); a moment is a point load there.

The solver (:class:`~footfe.solve.assembly.Assembler` with ``reduction=``) calls
:meth:`place` in ``set_values``, :meth:`reduce_vector` / :meth:`reduce_matrix` after
assembling, :meth:`slaves` when it partitions the dofs and :meth:`reduce_pattern` for the
sparsity pattern it analyses; :meth:`expand` maps a reduced increment (e.g. ``du/dp``)
back to every dof, :meth:`largest_move` measures a Newton step in mm (the step cap).

Example
-------
A soft 1 mm cube, its base held, its top face a rigid lid on a y-hinge along its left top
edge, opened by a prescribed 10 degrees: the lid stays rigid to round-off.

>>> import numpy as np, felupe as fem
>>> from footfe.model.joints import RevoluteJoint
>>> from footfe.solve import Solver, RampStep
>>> from footfe.solve.items import RigidChain
>>> from footfe.solve.reduction import RigidElimination
>>> X = fem.Cube(n=3).points
>>> mesh = fem.Mesh(np.vstack([X, [[0, 0, 1], [0, 0, 1]]]), fem.Cube(n=3).cells, "hexahedron")
>>> field = fem.FieldContainer([fem.Field(fem.RegionHexahedron(mesh), dim=3)])
>>> lid, base = np.flatnonzero(X[:, 2] == 1), np.flatnonzero(X[:, 2] == 0)
>>> hinge = RevoluteJoint("hinge", "lid", pivot=(0, 0, 1), axis=(0, -1, 0))
>>> chain = RigidChain(field, {"lid": lid}, [hinge], refpoint=27, jointpoints=[28], multiplier=None)
>>> i = np.arange(mesh.npoints)
>>> q = fem.Boundary(field[0], mask=i == 28, skip=(0, 1, 1))
>>> bc = {"base": fem.Boundary(field[0], mask=np.isin(i, base)), "t": fem.Boundary(field[0], mask=i == 27), "q": q}
>>> solver = Solver(field, [fem.SolidBody(fem.NeoHooke(mu=1, bulk=10), field), chain], bc,
...                 linear_solver="scipy", reduction=RigidElimination(chain))
>>> _ = solver.solve([RampStep("open", {q: np.radians(10)}, increments=2)])
>>> x = X[lid] + field[0].values[lid]
>>> d0, d1 = (np.linalg.norm(p[:, None] - p[None], axis=2) for p in (X[lid], x))
>>> far = X[lid, 0] == 1   # the free edge: at (cos 10, y, 1 + sin 10)
>>> bool(np.abs(d1 - d0).max() < 1e-13), np.unique(np.round(x[far][:, [0, 2]], 9), axis=0).tolist()
(True, [[0.984807753, 1.173648178]])
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .cell_assembly import assembly_threads, map_chunks

__all__ = ["RigidElimination", "row_blocks_product"]


def row_blocks_product(A, B) -> sp.csr_matrix:
    """``A @ B`` (csr) computed in blocks of ``A``'s rows on :func:`~footfe.solve.cell_assembly.assembly_threads`
    threads (scipy's sparse product releases the GIL); each row of the product is computed
    as in one product, so the result is bitwise the serial one.

    >>> import numpy as np, scipy.sparse as sp
    >>> A = sp.random(50, 40, density=0.2, format="csr", random_state=1)
    >>> B = sp.random(40, 5, density=0.3, format="csr", random_state=2)
    >>> P, Q = row_blocks_product(A, B), (A @ B).tocsr()
    >>> bool(np.array_equal(P.indptr, Q.indptr) and np.array_equal(P.indices, Q.indices) and np.array_equal(P.data, Q.data))
    True
    """
    A, B = sp.csr_matrix(A), sp.csr_matrix(B)
    n = min(assembly_threads(), max(1, A.shape[0] // 1000))
    if n <= 1:
        return (A @ B).tocsr()
    edges = np.linspace(0, A.shape[0], n + 1).astype(int)

    def block(sl):  # the rows of A as views of its arrays (A[sl] would copy them)
        i0, i1 = A.indptr[sl.start], A.indptr[sl.stop]
        rows = sp.csr_matrix((A.data[i0:i1], A.indices[i0:i1], A.indptr[sl.start:sl.stop + 1] - i0),
                             shape=(sl.stop - sl.start, A.shape[1]), copy=False)
        return (rows @ B).tocsr()

    return sp.vstack(map_chunks(block, [slice(a, b) for a, b in zip(edges[:-1], edges[1:])]), format="csr")


class RigidElimination:
    """Master-slave elimination of the bodies of an eliminated ``RigidChain`` (see the
    module docstring).

    Parameters
    ----------
    chain : footfe.solve.items.RigidChain
        Built with ``multiplier=None`` (it then assembles nothing itself).

    Attributes
    ----------
    masters : (3 + n_joints,) int
        The reduced dofs: the reference point's three, then each joint point's angle.
    """

    def __init__(self, chain):
        if chain.multiplier is not None:
            raise ValueError("RigidElimination needs a RigidChain built with multiplier=None (a penalty chain "
                             "already couples its bodies)")
        self.chain = chain
        dof = chain.field[0].indices.dof
        self.ndof = int(dof.size)
        self._tdof = dof[chain.refpoint].astype(np.int64)
        self._qdof = np.array([dof[p][0] for p in chain.jointpoints], dtype=np.int64)
        self.masters = np.concatenate([self._tdof, self._qdof])
        nodes = np.concatenate([np.zeros(0, np.int64), *chain.bodies.values()])
        unused = dof[np.asarray(chain.jointpoints, dtype=np.int64)][:, 1:].ravel()
        self._slaves = np.union1d(dof[nodes].ravel(), unused).astype(np.int64)
        keep = np.ones(self.ndof, dtype=bool)
        keep[self._slaves] = False
        self._keep = keep
        self._unused = unused

    # ---------------------------------------------------------------- kinematics
    def slaves(self) -> np.ndarray:
        """Dofs removed from the system (sorted): every body node's three, and the unused
        components 1, 2 of the joint points."""
        return self._slaves

    def place(self, field) -> None:
        """Put the slave dofs of ``field`` (the solver's FieldContainer) on the rigid motion
        of the current reference translation and joint angles (exact)."""
        ch = self.chain
        ch.field.link(field)
        u = ch.field[0].values
        _, _, _, _, per_body = ch.kinematics()
        for nodes, _, y, _ in per_body.values():
            u[nodes] = y - ch.mesh.points[nodes]
        u.reshape(-1)[self._unused] = 0.0

    def _tc(self, per_body) -> sp.csr_matrix:
        """``du/dm`` of the slave dofs, ``(ndof, n_masters)`` (zero rows elsewhere)."""
        dof = self.chain.field[0].indices.dof
        nm = len(self.masters)
        R, C, V = [], [], []
        for nodes, _, _, jac in per_body.values():
            d = dof[nodes]
            for i in range(3):
                R.append(d[:, i])
                C.append(np.full(len(nodes), i))
                V.append(np.ones(len(nodes)))
            for ji, J, _ in jac:
                R.append(d.ravel())
                C.append(np.full(d.size, 3 + ji))
                V.append(J.ravel())
        R, C, V = (np.concatenate(a) if a else np.zeros(0) for a in (R, C, V))
        return sp.csr_matrix((V, (R.astype(np.int64), C.astype(np.int64))), shape=(self.ndof, nm))

    def _spread(self, B) -> sp.csr_matrix:
        """``(ndof, n_masters)`` -> ``(ndof, ndof)`` with the columns at the master dofs."""
        B = sp.csr_matrix(B)
        return sp.csr_matrix((B.data, self.masters[B.indices], B.indptr), shape=(B.shape[0], self.ndof))

    def _masked(self, A) -> sp.csr_matrix:
        """``A`` (csr) without its entries in slave rows and columns (the selection is
        kept for the next matrix of the same pattern: a tangent's pattern changes only
        with the contacts' active sets)."""
        A = sp.csr_matrix(A)
        cached = getattr(self, "_mask_cache", None)
        if cached is None or not (np.array_equal(cached[0], A.indptr) and np.array_equal(cached[1], A.indices)):
            rows = np.repeat(np.arange(A.shape[0]), np.diff(A.indptr))
            ok = np.flatnonzero(self._keep[rows] & self._keep[A.indices])
            counts = np.bincount(rows[ok], minlength=A.shape[0])
            indptr = np.concatenate([[0], np.cumsum(counts)])
            cached = self._mask_cache = (A.indptr.copy(), A.indices.copy(), ok, A.indices[ok], indptr)
        _, _, ok, indices, indptr = cached
        return sp.csr_matrix((A.data[ok], indices.copy(), indptr.copy()), shape=A.shape)

    # ---------------------------------------------------------------- reduction
    def reduce_vector(self, r, record: bool = False) -> np.ndarray:
        """``T^T r`` (slave entries 0). ``record``: also let the chain record its joint
        moments and body forces from ``r`` (the solver's full residual)."""
        r = np.asarray(r, dtype=float)
        ch = self.chain
        _, _, _, _, per_body = ch.kinematics()
        out = r.copy()
        out[self.masters] += self._tc(per_body).T @ r
        out[self._slaves] = 0.0
        if record:
            ch.record(r)
        return out

    def reduce_matrix(self, K, r) -> sp.csr_matrix:
        """``T^T K T + sum_n r_n . d2y_n/dm2`` (csr, slave rows and columns empty) at the
        current state, with ``r`` the full residual there."""
        ch = self.chain
        _, _, w, _, per_body = ch.kinematics()
        K = sp.csr_matrix(K)
        Tc = self._tc(per_body)
        TcT = Tc.T.tocsr()  # csr: scipy would otherwise convert the whole K to csc for T^T K
        right = row_blocks_product(K, Tc).tocoo()  # K T on the master columns, (ndof, nm)
        left = (TcT @ K).tocoo()  # T^T K on the master rows (a frictional K is unsymmetric)
        C = TcT @ right.tocsr()  # T^T K T of the masters, (nm, nm)
        C = C.toarray()
        nj = len(ch.joints)
        r = np.asarray(r, dtype=float)
        dof = ch.field[0].indices.dof
        G = np.zeros((nj, nj))
        for nodes, _, _, jac in per_body.values():
            rn = r[dof[nodes]]
            for ja, jb, _, _, H in ch.second_derivatives(w, jac):
                G[ja, jb] += np.einsum("ai,ai->", rn, H)
        C[3:, 3:] += G
        m, keep, nm = self.masters, self._keep, len(self.masters)
        kr, kl = keep[right.row], keep[left.col]
        rows = np.concatenate([right.row[kr], m[left.row[kl]], np.repeat(m, nm)])
        cols = np.concatenate([m[right.col[kr]], left.col[kl], np.tile(m, nm)])
        vals = np.concatenate([right.data[kr], left.data[kl], C.ravel()])
        extra = sp.csr_matrix((vals, (rows, cols)), shape=K.shape)
        return self._masked(K) + extra

    def reduce_pattern(self, P) -> sp.csr_matrix:
        """Pattern (abs values) of ``T^T P T`` with every slave coupled to all its masters,
        so a reduced tangent never leaves the analysed pattern when an entry of ``dy/dq``
        happens to vanish."""
        ch = self.chain
        dof = ch.field[0].indices.dof
        R, C = [], []
        for nodes, _, _, jac in ch.kinematics()[4].values():
            d = dof[nodes].ravel()
            for c in [0, 1, 2] + [3 + ji for ji, _, _ in jac]:
                R.append(d)
                C.append(np.full(d.size, c))
        nm = len(self.masters)
        R, C = (np.concatenate(a) if a else np.zeros(0, np.int64) for a in (R, C))
        Tc = sp.csr_matrix((np.ones(len(R)), (R, C)), shape=(self.ndof, nm))
        P = abs(sp.csr_matrix(P))
        P = P + P.T
        B = self._masked(self._spread(P @ Tc))
        m = self.masters
        Cm = sp.csr_matrix((np.ones(nm * nm), (np.repeat(m, nm), np.tile(m, nm))), shape=P.shape)
        return (self._masked(P) + B + B.T + Cm).tocsr()

    def largest_move(self, du) -> float:
        """Largest change of a nodal displacement component (mm) in a reduced increment ``du`` (every
        dof, slave entries ignored): a joint angle (rad) counts through the bone nodes it
        moves, not as a length (a Newton step cap in mm would otherwise let a bone swing by
        ``angle * lever arm`` unchecked)."""
        d = self.expand(du)
        d[self._qdof] = 0.0
        return float(np.abs(d).max(initial=0.0))

    def expand(self, du) -> np.ndarray:
        """``T du``: a reduced increment (slave entries ignored) on every dof, e.g. the
        sensitivity ``du/dp`` of the bone nodes."""
        du = np.asarray(du, dtype=float).copy()
        _, _, _, _, per_body = self.chain.kinematics()
        du[self._slaves] = 0.0
        du += self._tc(per_body) @ du[self.masters]
        return du
