"""The solid bodies' cell chunks on a thread pool: the tangent and residual are bitwise the
serial ones (Ogden and foam bodies, bodies of several chunks, the one scatter of several
bodies), the chunks really run on the pool's threads, and the Job's ``threads`` option
reaches the assembly (mm, N, MPa)."""

import threading

import felupe as fem
import numpy as np
import pytest

from footfe.materials.models import Hyperfoam, NeoHooke, Ogden
from footfe.mesh.core import FootMesh
from footfe.solve.assembly import Assembler
from footfe.solve.bodies import TissueBodies
from footfe.solve.cell_assembly import (CHUNK_CELLS, THREADS_VARIABLE, assembly_threads, available_cores, cell_slices,
                                        map_chunks, using_threads)
from footfe.solve.compressible import CompressibleBody
from footfe.solve.kernels import PrincipalStretchMaterial
from footfe.solve.mean_dilatation import MeanDilatationBody


def _box():
    box = fem.Cube(a=(0, 0, 0), b=(20, 10, 6), n=(25, 11, 7))  # 1,440 cells: three chunks
    assert box.ncells > 2 * CHUNK_CELLS
    pts = box.points + 0.1 * np.random.default_rng(0).uniform(-1, 1, box.points.shape)
    return pts, box.cells


def _deform(points, scale=0.3):
    x, y, z = points.T
    return scale * np.stack([0.2 * z * np.sin(y / 3), 0.1 * x * np.cos(z), -0.25 * z * (1 + 0.2 * np.sin(x))], 1)


@pytest.fixture()
def record_threads(monkeypatch):
    """The names of the threads that evaluated the kernel's cell tangents."""
    names = []
    original = PrincipalStretchMaterial.cell_tangent_function

    def spy(self, F):
        tangent = original(self, F)

        def recorded(sl):
            names.append(threading.current_thread().name)
            return tangent(sl)

        return recorded

    monkeypatch.setattr(PrincipalStretchMaterial, "cell_tangent_function", spy)
    return names


def _body(kind, points, cells):
    field = fem.FieldContainer([fem.Field(fem.RegionHexahedron(fem.Mesh(points, cells, "hexahedron")), dim=3)])
    if kind == "ogden":
        body = MeanDilatationBody(PrincipalStretchMaterial.ogden(mu=(0.1, 0.02), alpha=(4.0, -2.0)), field, bulk=500.0)
    else:
        body = CompressibleBody(PrincipalStretchMaterial.hyperfoam(mu=0.1, alpha=5.0, beta=0.2), field)
    field[0].values[:] = _deform(points)
    return body, field


def _assemble(body, field, threads):
    with using_threads(threads):
        r = body.assemble.vector(field=field).toarray().ravel()
        K = body.assemble.matrix()
    return r, K


def _bitwise(K0, K1) -> bool:
    return (np.array_equal(K0.indptr, K1.indptr) and np.array_equal(K0.indices, K1.indices)
            and np.array_equal(K0.data, K1.data))


@pytest.mark.parametrize("kind", ["ogden", "foam"])
@pytest.mark.parametrize("threads", [2, 3])
def test_body_bitwise_serial(kind, threads, record_threads):
    """One body of three chunks: threaded tangent and residual equal the serial ones to
    the bit, and the threaded chunks ran on the pool, the serial ones in this thread."""
    pts, cells = _box()
    body, field = _body(kind, pts, cells)
    r0, K0 = _assemble(body, field, 1)
    assert record_threads == [threading.current_thread().name] * 3
    record_threads.clear()
    r1, K1 = _assemble(body, field, threads)
    assert len(record_threads) == 3 and all(n.startswith("footfe-cells") for n in record_threads)
    assert _bitwise(K0, K1) and np.array_equal(r0, r1)
    assert abs(K0).max() > 0 and np.abs(r0).max() > 0  # a deformed state, not zeros compared
    # and still FElupe's tangent (another project's assembly) to round-off
    ref = (fem.SolidBodyNearlyIncompressible(body.umat, field, bulk=body.bulk) if kind == "ogden"
           else fem.SolidBody(body.umat, field))
    if kind == "ogden":
        ref._extract(field)
    Kf = ref.assemble.matrix(field=field)
    assert abs(K1 - Kf).max() <= 1e-13 * abs(Kf).max()


def test_assembler_of_several_tissues_bitwise(record_threads):
    """Three tissues on sub-regions of one mesh (the Assembler's one scatter of all cell
    bodies) and a foam body: threaded = serial, bitwise, residual and tangent."""
    pts, cells = _box()
    c = pts[cells].mean(1)
    tissue = np.where(c[:, 2] < 2, "skin", np.where(c[:, 0] < 8, "fat", np.where(c[:, 0] < 14, "muscle", "foam")))
    mats = {"skin": NeoHooke(mu=0.2, D=2.0), "fat": Ogden(mu=0.0143, alpha=7.3, D=6.993),
            "muscle": Ogden(mu=0.03, alpha=5.0, D=0.0), "foam": Hyperfoam(mu=0.1, alpha=5.0, beta=0.2)}
    tb = TissueBodies(FootMesh(pts, cells, tissue), mats)
    assert {type(b) for b in tb.items} == {MeanDilatationBody, CompressibleBody}
    tb.field[0].values[:] = _deform(pts)
    out = []
    for threads in (1, 2):
        a = Assembler(tb.field, list(tb.items))
        with using_threads(threads):
            out.append((a.assemble_vector().copy(), a.assemble_matrix()))
    (r0, K0), (r1, K1) = out
    assert _bitwise(K0, K1) and np.array_equal(r0, r1)
    assert any(n.startswith("footfe-cells") for n in record_threads)


def test_map_chunks_order_and_failure():
    """Results in slice order; a failing chunk is raised after every chunk has run."""
    done = []

    def fn(sl):
        done.append(sl.start)
        if sl.start == 2:
            raise FloatingPointError("chunk 2")
        return sl.start

    with using_threads(2):
        assert map_chunks(lambda sl: sl.stop, cell_slices(7, 2)) == [2, 4, 6, 7]
        with pytest.raises(FloatingPointError, match="chunk 2"):
            map_chunks(fn, cell_slices(7, 2))
    assert sorted(done) == [0, 2, 4, 6]


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "2"])
def test_using_threads_rejects(bad):
    with pytest.raises(ValueError, match="positive whole number"):
        with using_threads(bad):
            pass


def test_default_is_the_cores_of_the_process(monkeypatch):
    import os

    monkeypatch.delenv(THREADS_VARIABLE, raising=False)
    with using_threads(None):
        assert assembly_threads() == available_cores() == len(os.sched_getaffinity(0))
    with using_threads(3):
        assert assembly_threads() == 3


@pytest.mark.parametrize("value, expected", [("1", 1), ("3", 3), ("0", None), ("two", None), ("", None)])
def test_the_environment_sets_the_default(monkeypatch, value, expected):
    """A worker's share (the environment variable) is the default; a malformed or zero value is
    ignored; an explicit count still wins."""
    monkeypatch.setenv(THREADS_VARIABLE, value)
    assert assembly_threads() == (expected or available_cores())
    with using_threads(2):
        assert assembly_threads() == 2


def test_job_threads_option_reaches_the_assembly():
    """The MRI scenario's first level on the 7 mm phantom with the Job's ``threads`` 1 and 2: the
    assembly ran on that many threads, the same Newton iterations, the same solution to
    the solver's tolerance (PARDISO's threaded factorization adds in another order)."""
    from footfe.analysis import Job, compile
    from footfe.studies import mri_experiment_model
    from footfe.studies.scenarios import default_mesh

    class Threads:
        seen = []

        def step(self, job, index, record):
            Threads.seen.append(assembly_threads())

    model = mri_experiment_model(default_mesh(element_size=7.0), loads_N=(75.0,))
    runs = []
    for threads in (1, 2):
        runs.append(Job(compile(model), [Threads()], options={"threads": threads}).run())
    assert Threads.seen == [1, 2]
    for a, b in zip(*(r.steps for r in runs)):
        assert a.summary["newton_iterations"] == b.summary["newton_iterations"]
        assert np.abs(a.u - b.u).max() <= 1e-8 * np.abs(a.u).max()
    assert abs(runs[1].steps[-1].summary["contacts"]["plate"]["normal_force_N"] - 75.0) < 1e-3
    assert np.abs(runs[1].steps[-1].u).max() > 0.5  # mm: the plate pressed the foot


def _eliminated_block():
    """A 5 x 2 x 2 mm neo-Hookean block of 3,072 dofs whose nodes at x = 1 are a rigid bone
    on a hinge (eliminated), at a random deformation with the bone turned by 0.2 rad:
    ``(elimination, full tangent, full residual)``."""
    from footfe.model.joints import RevoluteJoint
    from footfe.solve.items import RigidChain
    from footfe.solve.reduction import RigidElimination

    box = fem.Cube(a=(0, 0, 0), b=(5, 2, 2), n=(16, 8, 8))
    X = box.points
    mesh = fem.Mesh(np.vstack([X, [[0, 1, 1], [1, 1, 1]]]), box.cells, "hexahedron")
    ref, jp = len(X), len(X) + 1
    mesh.points_without_cells = np.array([ref, jp])
    field = fem.FieldContainer([fem.Field(fem.RegionHexahedron(mesh), dim=3)])
    solid = fem.SolidBody(fem.NeoHooke(mu=1.0, bulk=5.0), field)
    chain = RigidChain(field, {"MT": np.flatnonzero(np.isclose(X[:, 0], 1))},
                       [RevoluteJoint("TMT", "MT", pivot=(1, 1, 1), axis=(0.1, 1, 0.2))], ref, [jp], multiplier=None)
    elim = RigidElimination(chain)
    asm = Assembler(field, [solid, chain], reduction=None)
    x = 0.03 * np.random.default_rng(4).normal(size=asm.ndof)
    x[3 * jp] = 0.2
    asm.set_values(x)
    elim.place(field)
    r = asm.assemble_vector()
    return elim, asm.assemble_matrix(), r


def test_reduced_tangent_threaded_is_bitwise_serial():
    """T^T K T + G with the row blocks of K T on two threads equals the serial one to the
    bit; a tangent of another pattern (the cached slave mask made anew) equals a fresh
    elimination's."""
    from footfe.solve.reduction import RigidElimination

    elim, K, r = _eliminated_block()
    assert K.shape[0] > 2000 and np.abs(r).max() > 0
    out = []
    for threads in (1, 2):
        with using_threads(threads):
            out.append(elim.reduce_matrix(K, r))
    assert _bitwise(*out) and abs(out[0]).max() > 0
    # another pattern: one more coupling between two free dofs far from the bone
    import scipy.sparse as sp

    far = 3 * 1023  # the opposite corner of the block
    K2 = (K + sp.csr_matrix(([1.0, 1.0], ([0, far], [far, 0])), shape=K.shape)).tocsr()
    assert K2.nnz > K.nnz
    fresh = RigidElimination(elim.chain)
    assert _bitwise(elim.reduce_matrix(K2, r), fresh.reduce_matrix(K2, r))
    # and back to the first pattern
    assert _bitwise(elim.reduce_matrix(K, r), out[0])


def test_solve_on_one_or_two_assembly_threads_is_bitwise_the_same():
    """The small foot's gait instant (rigid bones eliminated: the threaded K T too) with
    every BLAS / MKL pool on one thread, the assembly on one and on two threads: the same
    solution to the bit."""
    import sys
    from pathlib import Path

    from threadpoolctl import threadpool_limits

    from footfe.analysis import Job, compile
    from footfe.solve.linear import LinearSolver
    from footfe.studies import gait_instant_model

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "studies"))
    from small_foot import small_foot

    LinearSolver("auto")  # loads MKL (where there is PARDISO) before its threads are limited
    model = gait_instant_model(small_foot())
    assert model.rigid_method() == "eliminate"
    runs = []
    with threadpool_limits(1):
        for threads in (1, 2):
            with using_threads(threads):
                runs.append(Job(compile(model)).run())
    for a, b in zip(*(r.steps for r in runs)):
        assert np.array_equal(a.u, b.u) and a.summary["newton_iterations"] == b.summary["newton_iterations"]
    assert np.abs(runs[0].steps[-1].u).max() > 0.1  # mm


def _squares_on_two_threads(n):
    out = np.zeros(n)

    def fill(sl):
        out[sl] = np.arange(n)[sl] ** 2

    with using_threads(2):
        map_chunks(fill, cell_slices(n, 3))
    return out.tolist()


def test_a_forked_process_makes_its_own_pool():
    """A pool made before a fork has no threads in the child: the child's map_chunks
    makes its own (it would wait forever on the inherited one)."""
    import multiprocessing

    assert _squares_on_two_threads(7) == [float(i * i) for i in range(7)]  # the parent's pool exists now
    with multiprocessing.get_context("fork").Pool(1) as pool:
        assert pool.apply(_squares_on_two_threads, (7,)) == [float(i * i) for i in range(7)]
