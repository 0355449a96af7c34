"""Compressible (displacement-only) solid body with a cell-by-cell assembly (mm, N, MPa).

:class:`CompressibleBody` is ``felupe.SolidBody`` (the hyperfoam of the mat) whose residual
``int P : grad dN dV`` and tangent ``int grad dN : A : grad dN dV`` are integrated a chunk
of cells at a time (the tangent's chunks on the assembly's thread pool,
:func:`~footfe.solve.cell_assembly.map_chunks`) from the kernel's cell-major arrays and scattered into a fixed CSR
pattern (:mod:`footfe.solve.cell_assembly`), without FElupe's einsum, its tangent's
transposition and its full-size 4th-order buffers. It gives FElupe's vector and matrix to
round-off; other materials, fields, ``apply`` / ``grad`` options fall back to FElupe's.

Example
-------
>>> import numpy as np, felupe as fem
>>> from footfe.solve.kernels import PrincipalStretchMaterial
>>> from footfe.solve.compressible import CompressibleBody
>>> field = fem.FieldContainer([fem.Field(fem.RegionHexahedron(fem.Cube(n=3)), dim=3)])
>>> field[0].values[:] = 0.1 * np.sin(field.region.mesh.points)
>>> umat = PrincipalStretchMaterial.hyperfoam(mu=0.1, alpha=5.0, beta=0.2)
>>> K1 = CompressibleBody(umat, field).assemble.matrix(field=field)
>>> K0 = fem.SolidBody(umat, field).assemble.matrix(field=field)
>>> bool(abs(K1 - K0).max() < 1e-13 * abs(K0).max())
True
"""

from __future__ import annotations

import numpy as np
from felupe import SolidBody
from scipy.sparse import csr_matrix

from .cell_assembly import CellPathBody, cell_geometry, cell_path_possible, integrate_cells

__all__ = ["CompressibleBody"]


class CompressibleBody(CellPathBody, SolidBody):
    """``felupe.SolidBody`` with the cell-chunked residual and tangent of the module
    docstring (parameters as FElupe's). ``results.stress`` / ``force`` / ``stiffness`` are
    filled as by FElupe; ``results.elasticity`` / ``stiffness_values`` are not."""

    def __init__(self, umat, field, **kwargs):
        super().__init__(umat, field, **kwargs)
        self.assemble.vector = self._fast_vector
        self.assemble.matrix = self._fast_matrix

    def _fast_possible(self, items, apply) -> bool:
        return (items is None and apply is None and self.apply is None and self.grad is None
                and cell_path_possible(self.umat, self.field))

    def _fast_vector(self, field=None, parallel=False, items=None, args=(), kwargs=None, block=None, apply=None):
        """Internal force vector (N) at ``field`` (or the last kinematics)."""
        if field is not None:
            self.field = field
        if not self._fast_possible(items, apply):
            return self._vector(field, parallel=parallel, items=items, args=args, kwargs=kwargs, block=block,
                                apply=apply)
        if field is not None:
            self.results.kinematics = self._extract(self.field)
        Gt, _, pattern = cell_geometry(self.field.region, self.field[0].values.shape[0])
        F = self.results.kinematics[0]
        P, self.results._statevars = self.umat.gradient([F, self.results.statevars])
        self.results.gradient = P
        self.results.stress = [P]
        f = np.matmul(Gt, np.ascontiguousarray(P.transpose(3, 2, 1, 0)).reshape(F.shape[-1], -1, 3))  # [c, a, i]
        r = np.bincount(pattern.dofs, weights=f.ravel(), minlength=pattern.shape[0])
        self.results.force = csr_matrix(r.reshape(-1, 1))
        return self.results.force

    def _fast_matrix(self, field=None, parallel=False, items=None, args=(), kwargs=None, block=None, apply=None):
        """Tangent matrix (N/mm) at ``field`` (or the last kinematics)."""
        if field is not None:
            self.field = field
        if not self._fast_possible(items, apply):
            return self._matrix(field, parallel=parallel, items=items, args=args, kwargs=kwargs, block=block,
                                apply=apply)
        if field is not None:
            self.results.kinematics = self._extract(self.field)
        self.results.stiffness = K = self.cell_pattern().matrix(self.cell_matrices())
        return K

    def cell_path(self) -> bool:
        """Whether the tangent is assembled by the cell path (:meth:`cell_matrices`)."""
        return self._fast_possible(None, None)

    def cell_matrix_chunks(self, out=None):
        """``(values, chunk)``: the buffer of the element tangent matrices (N/mm) at the
        last kinematics, ``(c, a, i, k, b)`` (``out`` when given), and the function that
        fills ``values[sl]`` for a slice of cells (it writes nothing else, so chunks may
        run on parallel threads)."""
        Gt, Gn, F = self.cell_arrays()
        values = np.empty((F.shape[-1], Gt.shape[1], 3, 3, Gn.shape[-1])) if out is None else out
        tangent = self.umat.cell_tangent_function(F)

        def chunk(sl):
            integrate_cells(Gt[sl], tangent(sl), Gn[sl], out=values[sl])

        return values, chunk
