"""Element integration and scatter of hexahedral solid bodies, a chunk of cells at a time
(units: the caller's; mm, MPa, N in footfe).

* :func:`integrate_cells`: element matrices ``sum_q dN_a/dX_J A_iJkL dN_b/dX_L dV`` as two
  batched matrix products (the quadrature sum inside the second, 8 x 24 by 24 x 72 per
  hexahedron) instead of FElupe's general einsum;
* :class:`CellPattern`: the CSR pattern of a set of cells and the position of every
  element-matrix value in its data, so that a tangent is one ``numpy.bincount`` into a
  fixed pattern (no COO to CSR conversion);
* :func:`cell_geometry`: the cell-major shape-function gradients and the pattern of a
  FElupe region, cached per region;
* :class:`CellSum`: the tangent of several such bodies as one scatter of all their
  element matrices into the pattern of all their cells (no per-body matrix, no sum);
* :func:`map_chunks`: the chunks of cells on a small thread pool (numpy's batched
  products release the GIL), each chunk writing its own slice, so the result is bitwise
  the serial one; :func:`assembly_threads` / :func:`using_threads` set how many threads
  (default: :data:`THREADS_VARIABLE` from the environment where it is set, e.g. by a
  process-pool worker's share of the cores, else the cores this process may run on,
  ``os.sched_getaffinity``).

Used by :mod:`footfe.solve.mean_dilatation` and :mod:`footfe.solve.compressible`.
"""

from __future__ import annotations

import contextlib
import os
import threading
import weakref
from concurrent.futures import ThreadPoolExecutor, wait

import numpy as np
import scipy.sparse as sp

__all__ = ["CHUNK_CELLS", "THREADS_VARIABLE", "CellPattern", "CellSum", "assembly_threads", "available_cores", "cell_geometry",
           "cell_path_possible", "cell_slices", "integrate_cells", "map_chunks", "using_threads"]

#: cells per chunk of the element integration (~5 MB of temporaries for hexahedra)
CHUNK_CELLS = 512

#: environment variable holding this process's default number of assembly threads (a
#: positive whole number; read at every assembly, so a worker can set it when it starts)
THREADS_VARIABLE = "FOOTFE_THREADS"

_THREADS = {"n": None}  # None: the environment's default, else available_cores()
_POOLS: dict = {}  # (process id, threads) -> ThreadPoolExecutor
_POOL_LOCK = threading.Lock()


def available_cores() -> int:
    """The cores this process may run on (``os.sched_getaffinity``; ``os.cpu_count`` where
    that does not exist): the default number of assembly threads."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def assembly_threads() -> int:
    """Threads the cell chunks are assembled on now (:func:`using_threads`; default
    :data:`THREADS_VARIABLE` where the environment sets it to a positive whole number,
    else :func:`available_cores`)."""
    return _THREADS["n"] or _environment_threads() or available_cores()


def _environment_threads() -> int | None:
    text = os.environ.get(THREADS_VARIABLE, "").strip()
    # a malformed value is ignored, as OMP_NUM_THREADS is: the default stays usable
    return int(text) if text.isdigit() and int(text) > 0 else None


@contextlib.contextmanager
def using_threads(threads):
    """Context in which the cell chunks are assembled on ``threads`` threads (a positive
    whole number; None: the default of :func:`assembly_threads`; 1: serially in the calling thread). The
    result does not depend on it, to the bit.

    >>> with using_threads(1):
    ...     assembly_threads()
    1
    """
    if threads is not None and (isinstance(threads, bool) or not isinstance(threads, (int, np.integer))
                                or threads < 1):
        raise ValueError(f"threads must be a positive whole number or None, got {threads!r}")
    before = _THREADS["n"]
    _THREADS["n"] = None if threads is None else int(threads)
    try:
        yield
    finally:
        _THREADS["n"] = before


def cell_slices(n_cells: int, chunk: int = CHUNK_CELLS) -> list:
    """Consecutive slices of at most ``chunk`` cells covering ``n_cells`` (the chunks of
    the kernel's :meth:`~footfe.solve.kernels.PrincipalStretchMaterial.cell_tangents`).

    >>> cell_slices(5, 2)
    [slice(0, 2, None), slice(2, 4, None), slice(4, 5, None)]
    """
    return [slice(s, min(s + chunk, n_cells)) for s in range(0, n_cells, chunk)]


def _pool(threads: int) -> ThreadPoolExecutor:
    # per process: a pool inherited through fork has no threads behind it
    key = (os.getpid(), threads)
    with _POOL_LOCK:
        if key not in _POOLS:
            _POOLS[key] = ThreadPoolExecutor(threads, thread_name_prefix="footfe-cells")
        return _POOLS[key]


def map_chunks(fn, slices) -> list:
    """``[fn(s) for s in slices]``, on :func:`assembly_threads` threads when there is more
    than one slice (or any other item). ``fn`` must write only what belongs to its slice
    (then the result is the serial one, bitwise). Every call has finished when this
    returns or raises (the first failure in slice order is raised).

    >>> import numpy as np
    >>> out = np.zeros(5)
    >>> def square(sl):
    ...     out[sl] = np.arange(5)[sl] ** 2
    >>> _ = map_chunks(square, cell_slices(5, 2)); out.tolist()
    [0.0, 1.0, 4.0, 9.0, 16.0]
    """
    slices = list(slices)
    threads = min(assembly_threads(), len(slices))
    if threads <= 1 or threading.current_thread().name.startswith("footfe-cells"):
        return [fn(s) for s in slices]
    futures = [_pool(threads).submit(fn, s) for s in slices]
    wait(futures)
    return [f.result() for f in futures]


def integrate_cells(Gt, A, Gn, out=None) -> np.ndarray:
    """Element matrices ``K[c, a, i, k, b] = sum_(q,J,L) Gt[c, a, (q,J)] A[c, q, J, i, k, L]
    Gn[c, q, L, b]`` as two batched matrix products.

    ``Gt`` (c, a, q*3): test-function gradients times the volume element, ``A`` (c, q, 3,
    3, 3, 3) the tangent in ``[J, i, k, L]`` order, ``Gn`` (c, q, 3, b): trial-function
    gradients. Returns (c, a, 3, 3, b).

    >>> import numpy as np
    >>> rng = np.random.default_rng(1)
    >>> Gt, A, Gn = rng.random((2, 8, 24)), rng.random((2, 8, 3, 3, 3, 3)), rng.random((2, 8, 3, 8))
    >>> ref = np.einsum("caqJ,cqJikL,cqLb->caikb", Gt.reshape(2, 8, 8, 3), A, Gn)
    >>> bool(np.allclose(integrate_cells(Gt, A, Gn), ref, rtol=1e-14))
    True
    """
    nc, nq = A.shape[:2]
    na, nb = Gt.shape[1], Gn.shape[-1]
    T = np.matmul(A.reshape(nc, nq, 27, 3), Gn)  # [c, q, (J, i, k), b]
    if out is None:
        out = np.empty((nc, na, 3, 3, nb))
    np.matmul(Gt, T.reshape(nc, nq * 3, 9 * nb), out=out.reshape(nc, na, 9 * nb))
    return out


class CellPattern:
    """CSR pattern of the element matrices of point-wise numbered vector dofs (``dof =
    3 point + i``) and, for each value of the ``(c, a, i, k, b)`` element matrices, its
    position in the CSR data (columns sorted within a row, no duplicates).

    Parameters
    ----------
    cells : (c, a) int array of point indices; n_points : int; dim : int (3)

    >>> import numpy as np
    >>> pat = CellPattern(np.array([[0, 1], [1, 2]]), 3, dim=1)
    >>> K = pat.matrix(np.ones((2, 2, 1, 1, 2)))
    >>> K.toarray().tolist()
    [[1.0, 1.0, 0.0], [1.0, 2.0, 1.0], [0.0, 1.0, 1.0]]
    """

    def __init__(self, cells, n_points: int, dim: int = 3):
        cells = np.asarray(cells, dtype=np.int64)
        nc, na = cells.shape
        keys = (cells[:, :, None] * n_points + cells[:, None, :]).ravel()  # point pairs (c, a, b)
        pairs, inverse = np.unique(keys, return_inverse=True)
        prow = pairs // n_points
        per_row = np.bincount(prow, minlength=n_points)  # column points of each point row
        first = np.concatenate([[0], np.cumsum(per_row)[:-1]])
        rank = np.arange(pairs.size) - first[prow]  # of the column point within its row
        # row point P has dim rows of dim * per_row[P] entries each, in sorted columns
        row_start = dim * dim * first  # first entry of point row P's first dof row
        width = dim * per_row
        i = np.arange(dim)
        indptr = np.append((row_start[:, None] + i * width[:, None]).ravel(), dim * dim * pairs.size)
        # entry (P, Q, i, k) sits at row_start[P] + i * width[P] + dim * rank + k
        base = (row_start[prow] + dim * rank)[inverse].reshape(nc, na, na)  # (c, a, b)
        wid = width[prow][inverse].reshape(nc, na, na)
        position = (base[:, :, None, None, :] + i[:, None, None] * wid[:, :, None, None, :]
                    + i[None, :, None])  # (c, a, i, k, b)
        indices = np.empty(dim * dim * pairs.size, dtype=np.int64)
        indices[position.ravel()] = (dim * cells[:, None, None, None, :] + i[None, :, None]
                                     + 0 * position).ravel()
        small = indices.size < np.iinfo(np.int32).max
        itype = np.int32 if small else np.int64
        self.shape = (dim * n_points, dim * n_points)
        self.indptr, self.indices = indptr.astype(itype), indices.astype(itype)
        # kept as intp: numpy.bincount converts narrower indices on every call (1.6x slower)
        self.position = position.ravel().astype(np.intp)
        self.nnz = int(indices.size)
        #: dof of each value of (c, a, i) element vectors
        self.dofs = (dim * cells[:, :, None] + i).ravel().astype(np.intp)

    def matrix(self, values) -> sp.csr_matrix:
        """The csr matrix of element matrices ``values`` (c, a, i, k, b), duplicates summed."""
        data = np.bincount(self.position, weights=np.ravel(values), minlength=self.nnz)
        K = sp.csr_matrix((data, self.indices.copy(), self.indptr.copy()), shape=self.shape)
        K.has_canonical_format = True
        return K


_GEOMETRY: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def cell_geometry(region, n_points: int):
    """``(Gt, Gn, pattern)`` of a hexahedral FElupe region whose mesh numbers ``n_points``
    points: ``Gt[c, a, (q, J)] = dN_a/dX_J dV`` (mm^2), ``Gn[c, q, L, b] = dN_b/dX_L``
    (1/mm) and the :class:`CellPattern` of its cells; made on first use and kept while the
    region lives (the bodies of one region, e.g. after ``with_materials``, share them)."""
    if region not in _GEOMETRY:
        dhdX, dV = region.dhdX, region.dV  # (a, J, q, c), (q, c)
        na, _, nq, nc = dhdX.shape
        Gt = np.ascontiguousarray((dhdX * dV).transpose(3, 0, 2, 1)).reshape(nc, na, nq * 3)  # [c, a, (q, J)]
        Gn = np.ascontiguousarray(dhdX.transpose(3, 2, 1, 0))  # [c, q, L, b]
        _GEOMETRY[region] = (Gt, Gn, CellPattern(region.mesh.cells, n_points, dim=3))
    return _GEOMETRY[region]


def cell_path_possible(umat, field) -> bool:
    """Whether a body of ``umat`` on ``field`` can be assembled here: footfe's
    :class:`~footfe.solve.kernels.PrincipalStretchMaterial` (it gives the cell-major
    tangent) and one 3D displacement field on linear hexahedra."""
    from .kernels import PrincipalStretchMaterial

    f = field[0]
    return (isinstance(umat, PrincipalStretchMaterial) and len(field.fields) == 1 and type(f).__name__ == "Field"
            and f.dim == 3 and field.region.dhdX.shape[:2] == (8, 3))


class CellSum:
    """Sum of the tangents of bodies on the cell path (``cell_path()``, ``cell_matrices(out)``,
    ``field``; :class:`~footfe.solve.mean_dilatation.MeanDilatationBody`,
    :class:`~footfe.solve.compressible.CompressibleBody`): their element matrices are
    written into one buffer and scattered once into the :class:`CellPattern` of all their
    cells, kept while the bodies' regions are the same. Equal to the sum of the bodies'
    own matrices to round-off (the order of additions differs).

    >>> import numpy as np, felupe as fem
    >>> from footfe.solve.compressible import CompressibleBody
    >>> from footfe.solve.kernels import PrincipalStretchMaterial
    >>> mesh = fem.Cube(n=3)
    >>> field = fem.FieldContainer([fem.Field(fem.RegionHexahedron(mesh), dim=3)])
    >>> halves = [fem.FieldContainer([fem.Field(fem.RegionHexahedron(fem.Mesh(mesh.points, mesh.cells[s], "hexahedron")), dim=3)])
    ...           for s in (slice(0, 4), slice(4, 8))]
    >>> umat = PrincipalStretchMaterial.hyperfoam(0.1, 5.0, 0.2)
    >>> bodies = [CompressibleBody(umat, f) for f in halves]
    >>> K = CellSum().matrix(bodies)
    >>> bool(abs(K - bodies[0].assemble.matrix() - bodies[1].assemble.matrix()).max() < 1e-15)
    True
    """

    def __init__(self):
        self._key = None
        self._pattern = None
        self._offsets = None

    def matrix(self, bodies) -> sp.csr_matrix:
        """The sum of the tangents of ``bodies`` (csr) at their last kinematics."""
        regions = [b.field.region for b in bodies]
        if self._key is None or len(self._key) != len(regions) or any(
                r is not k for r, k in zip(regions, self._key)):
            cells = np.concatenate([r.mesh.cells for r in regions])
            self._pattern = CellPattern(cells, bodies[0].field[0].values.shape[0], dim=3)
            self._offsets = np.cumsum([0] + [r.mesh.ncells for r in regions])
            self._key = regions
        na = regions[0].mesh.cells.shape[1]
        values = np.empty((self._offsets[-1], na, 3, 3, na))
        tasks = []  # the chunks of all bodies on one pool (a small body is one chunk)
        for b, o0, o1 in zip(bodies, self._offsets[:-1], self._offsets[1:]):
            _, chunk = b.cell_matrix_chunks(out=values[o0:o1])
            tasks += [(chunk, sl) for sl in cell_slices(o1 - o0)]
        map_chunks(lambda task: task[0](task[1]), tasks)
        return self._pattern.matrix(values)


class CellPathBody:
    """Mixin of the cell-path bodies (:class:`~footfe.solve.mean_dilatation.MeanDilatationBody`,
    :class:`~footfe.solve.compressible.CompressibleBody`): their cached cell geometry and
    pattern, looked up from the body's field (one place, as both bodies share it), and
    their element matrices from the body's ``cell_matrix_chunks`` on the thread pool."""

    def cell_matrices(self, out=None) -> np.ndarray:
        """Element tangent matrices (N/mm) at the last kinematics, ``(c, a, i, k, b)``
        (written into ``out`` when given), the cell path's values before the scatter;
        the chunks of cells on :func:`map_chunks` (bitwise the serial result)."""
        values, chunk = self.cell_matrix_chunks(out)
        map_chunks(chunk, cell_slices(len(values)))
        return values

    def cell_arrays(self):
        """``(Gt, Gn, F)``: the cached cell-major shape-gradient arrays of
        :func:`cell_geometry` and the deformation gradient of the last kinematics."""
        Gt, Gn, _ = cell_geometry(self.field.region, self.field[0].values.shape[0])
        return Gt, Gn, self.results.kinematics[0]

    def cell_pattern(self):
        """The :class:`~footfe.solve.cell_assembly.CellPattern` of this body's cells."""
        return cell_geometry(self.field.region, self.field[0].values.shape[0])[2]

