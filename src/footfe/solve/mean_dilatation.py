"""Nearly incompressible solid body with a cell-by-cell assembly (units mm, N, MPa).

:class:`MeanDilatationBody` is FElupe's ``SolidBodyNearlyIncompressible`` (mean dilatation
Q1/P0, statically condensed; checkpoints and results as FElupe's) whose residual and
tangent are assembled without FElupe's intermediate arrays, for the hand-written
:class:`~footfe.solve.kernels.PrincipalStretchMaterial` on hexahedra, and whose state
update is exact in one step (``Jbar = v / V``; FElupe linearizes it, and the Assembler
made that exact by a second update). The element matrix

    K_e[(a,i),(b,k)] = sum_q dN_a/dX_J (A_iJkL + p d2J/dF_iJ dF_kL) dN_b/dX_L dV_q
                       + K / V h_ai h_bk,        h_ai = int dN_a/dX_J cof_iJ dV

is the one FElupe builds, evaluated for chunks of cells (on the assembly's thread pool,
:func:`~footfe.solve.cell_assembly.map_chunks`, bitwise the serial result):

* the material tangent comes from the kernel in cell-major order, a chunk of cells at a
  time (:meth:`PrincipalStretchMaterial.cell_tangent_function`): its transposition to FElupe's
  layout and the full-size 4th-order buffers are not made;
* the pressure's geometric term ``p d2J/dFdF`` (FElupe: a second 81-value array per
  point) is integrated from the spatial gradients ``c_ai = cof_iJ dN_a/dX_J`` as
  ``p / J (c_ai c_bk - c_ak c_bi)``, one small matrix product per cell;
* the contraction with the shape-function gradients is two batched matrix products
  (the quadrature sum inside the second, 8 x 24 by 24 x 72 per hexahedron) instead of
  FElupe's general einsum;
* the volumetric rank-one part ``K / V h h^T`` is added to the element matrices before
  the one scatter into the body's fixed CSR pattern
  (:class:`~footfe.solve.cell_assembly.CellPattern`, by
  ``numpy.bincount``; made once per region and shared by the bodies of
  ``TissueBodies.with_materials``).

The residual is ``Gt @ (P + p cof F)`` per cell plus the condensed constraint term. Both
are FElupe's to round-off (the order of additions differs); other materials, dimensions
and regions fall back to FElupe's assembly. Measured numbers: docs/solve.md.

Example
-------
>>> import numpy as np, felupe as fem
>>> from footfe.solve.kernels import PrincipalStretchMaterial
>>> from footfe.solve.mean_dilatation import MeanDilatationBody
>>> field = fem.FieldContainer([fem.Field(fem.RegionHexahedron(fem.Cube(n=3)), dim=3)])
>>> field[0].values[:] = 0.1 * np.sin(field.region.mesh.points)
>>> umat = PrincipalStretchMaterial.ogden(mu=0.5, alpha=7.0)
>>> fast = MeanDilatationBody(umat, field, bulk=50.0)
>>> ref = fem.SolidBodyNearlyIncompressible(umat, field, bulk=50.0)
>>> K1, K0 = fast.assemble.matrix(field=field), ref.assemble.matrix(field=field)
>>> bool(abs(K1 - K0).max() < 1e-13 * abs(K0).max())
True
"""

from __future__ import annotations

import numpy as np
from felupe import SolidBodyNearlyIncompressible
from scipy.sparse import csr_matrix

from .cell_assembly import CellPathBody, cell_geometry, cell_path_possible, integrate_cells
from .kernels import cofactor

__all__ = ["MeanDilatationBody"]

class MeanDilatationBody(CellPathBody, SolidBodyNearlyIncompressible):
    """``felupe.SolidBodyNearlyIncompressible`` with the cell-chunked tangent assembly of
    the module docstring (same parameters: ``umat``, ``field``, ``bulk`` in MPa).

    The fast path (residual and tangent) needs a :class:`PrincipalStretchMaterial`, a 3D
    displacement field on a hexahedral region; otherwise ``assemble.vector`` /
    ``assemble.matrix`` are FElupe's. The state update (``_extract``), checkpoints and
    ``results.stress`` / ``force`` / ``stiffness`` are FElupe's; ``results.elasticity`` /
    ``stiffness_values`` / ``force_values`` are not filled by the fast path.
    """

    def __init__(self, umat, field, bulk, **kwargs):
        super().__init__(umat, field, bulk, **kwargs)
        self.assemble.vector = self._fast_vector
        self.assemble.matrix = self._fast_matrix

    def _fast_possible(self) -> bool:
        return cell_path_possible(self.umat, self.field)

    def cell_path(self) -> bool:
        """Whether the tangent is assembled by the cell path (:meth:`cell_matrices`)."""
        return self._fast_possible()

    def _extract(self, field, parallel=False):
        """The kinematics at ``field`` and the exact state there: ``Jbar = v / V``, ``p =
        K (Jbar - 1)``. FElupe updates ``Jbar`` by its linearization about the last state,
        ``(v_old + h . du) / V``, which the Assembler made exact by a second update at
        ``du = 0``; this body is exact in one (the same values, one extraction less)."""
        self.field = field
        state = self.results.state
        self.results.kinematics = state.F = field.extract(out=self.results.kinematics)
        state.J[:] = state.volume() / self.V
        state.p[:] = self.bulk * (state.J - 1)
        state.u[:] = field[0].values
        return self.results.kinematics

    def _volumetric(self, F):
        """``(cof, detF, C, H)`` at ``F``: cofactor [c, q, i, J], det F [c, q], the spatial
        gradients times J ``C[c, q, i, a] = cof_iJ dN_a/dX_J`` and their integral
        ``H[c, (i, a)]`` (FElupe's ``h``, the volume's derivative), from which the
        pressure's geometric term and the condensed volumetric terms are made."""
        _, Gn, _ = cell_geometry(self.field.region, self.field[0].values.shape[0])
        cof = np.ascontiguousarray(cofactor(F).transpose(3, 2, 0, 1))
        detF = np.einsum("cqj,cqj->cq", cof[:, :, 0], F[0].transpose(2, 1, 0))
        C = np.matmul(cof, Gn)
        H = np.einsum("cq,cqia->cia", self.field.region.dV.T, C).reshape(F.shape[-1], -1)
        return cof, detF, C, H

    def _fast_vector(self, field=None, parallel=False, items=None, args=(), kwargs=None, block=True):
        """Internal force vector (N), FElupe's ``_vector`` to round-off: ``int (P + p cof F)
        : grad dN dV + h (K (v / V - 1) - p)``, ``P`` the kernel's isochoric stress."""
        if not self._fast_possible():
            return self._vector(field, parallel=parallel, items=items, args=args, kwargs=kwargs, block=block)
        if field is not None:
            self.results.kinematics = self._extract(field, parallel=parallel)
        Gt, _, pattern = cell_geometry(self.field.region, self.field[0].values.shape[0])
        F = self.results.kinematics[0]
        nc = F.shape[-1]
        p = self.results.state.p
        P, self.results._statevars = self.umat.gradient([F, self.results.statevars])
        cof, detF, _, H = self._volumetric(F)
        Pt = P.transpose(3, 2, 1, 0) + p[:, None, None, None] * np.swapaxes(cof, 2, 3)  # [c, q, J, i]
        self.results.stress = [np.ascontiguousarray(Pt.transpose(3, 2, 1, 0))]
        f = np.matmul(Gt, Pt.reshape(nc, -1, 3))  # [c, a, i]
        # v / V is the state's Jbar (updated exactly at this F): the condensed constraint
        # term K (v / V - 1) - p vanishes here as in FElupe's body after an exact update
        f += (H * (self.bulk * (self.results.state.J - 1) - p)[:, None]).reshape(nc, 3, -1).transpose(0, 2, 1)
        r = np.bincount(pattern.dofs, weights=f.ravel(), minlength=pattern.shape[0])
        self.results.force = csr_matrix(r.reshape(-1, 1))
        return self.results.force

    def _fast_matrix(self, field=None, parallel=False, items=None, args=(), kwargs=None, block=True):
        if not self._fast_possible():
            return self._matrix(field, parallel=parallel, items=items, args=args, kwargs=kwargs, block=block)
        if field is not None:
            self.results.kinematics = self._extract(field, parallel=parallel)
        self.results.stiffness = K = self.cell_pattern().matrix(self.cell_matrices())
        return K

    def cell_matrix_chunks(self, out=None):
        """``(values, chunk)``: the buffer of the element tangent matrices (N/mm) at the
        last kinematics, ``(c, a, i, k, b)`` (``out`` when given), and the function that
        fills ``values[sl]`` for a slice of cells (the chunks of :func:`cell_slices`;
        it writes nothing else, so chunks may run on parallel threads)."""
        Gt, Gn, F = self.cell_arrays()
        nq, nc = F.shape[-2:]
        _, detF, C, H = self._volumetric(F)
        wp = (self.results.state.p[:, None] * self.field.region.dV.T / detF)[:, :, None]
        kv = (self.bulk / self.V)[:, None, None]
        values = np.empty((nc, Gt.shape[1], 3, 3, Gn.shape[-1])) if out is None else out
        tangent = self.umat.cell_tangent_function(F)

        def chunk(sl):
            out = integrate_cells(Gt[sl], tangent(sl), Gn[sl], out=values[sl])
            Cs = C[sl].reshape(-1, nq, H.shape[1])
            Hs = H[sl, None, :]
            # p / J (cof_iJ cof_kL - cof_iL cof_kJ) integrated: M[(i,a),(k,b)] - M[(k,a),(i,b)],
            # and K / V h h^T as one more row of the first product
            M = np.matmul(np.swapaxes(Cs * wp[sl], 1, 2), Cs)
            MR = np.matmul(np.swapaxes(np.concatenate([Cs * wp[sl], kv[sl] * Hs], 1), 1, 2),
                           np.concatenate([Cs, Hs], 1))
            out += MR.reshape(-1, 3, 8, 3, 8).transpose(0, 2, 1, 3, 4)
            out -= M.reshape(-1, 3, 8, 3, 8).transpose(0, 2, 3, 1, 4)

        return values, chunk
