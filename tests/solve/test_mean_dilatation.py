"""footfe's cell-chunked solid bodies (mean dilatation; compressible foam) against FElupe's
own assembly (another project's code) and against central differences of their
residuals (mm, N, MPa)."""

import felupe as fem
import numpy as np
import pytest

from footfe.materials.models import Hyperfoam, NeoHooke, Ogden
from footfe.mesh.core import FootMesh
from footfe.solve.bodies import TissueBodies
from footfe.solve.compressible import CompressibleBody
from footfe.solve.kernels import PrincipalStretchMaterial
from footfe.solve.cell_assembly import CHUNK_CELLS
from footfe.solve.mean_dilatation import MeanDilatationBody


def _distorted_block(n=(5, 4, 3), seed=0):
    box = fem.Cube(a=(0, 0, 0), b=(8, 6, 4), n=n)
    rng = np.random.default_rng(seed)
    pts = box.points + 0.15 * rng.uniform(-1, 1, box.points.shape)  # non-parallel hexahedra
    return pts, box.cells


def _deform(points, scale, seed=1):
    """A smooth, clearly nonlinear displacement (mm): compression, shear and twist."""
    x, y, z = points.T
    u = np.stack([0.2 * z * np.sin(y / 3), 0.1 * x * np.cos(z), -0.25 * z * (1 + 0.2 * np.sin(x))], 1)
    return scale * u + 1e-3 * np.random.default_rng(seed).standard_normal(points.shape)


def _pair(umat, bulk, points, cells):
    region = fem.RegionHexahedron(fem.Mesh(points, cells, "hexahedron"))
    field = fem.FieldContainer([fem.Field(region, dim=3)])
    return field, MeanDilatationBody(umat, field, bulk=bulk), fem.SolidBodyNearlyIncompressible(umat, field, bulk=bulk)


UMATS = [
    (PrincipalStretchMaterial.ogden(mu=0.0143, alpha=7.3), 2 / 6.993),  # fat-like, K/mu ~ 20
    (PrincipalStretchMaterial.ogden(mu=(0.1, 0.02), alpha=(4.0, -2.0)), 500.0),  # two terms, nearly incompressible
    (PrincipalStretchMaterial.neo_hooke(0.2), 1.0),
]


@pytest.mark.parametrize("umat,bulk", UMATS)
@pytest.mark.parametrize("scale", [0.0, 0.5, 1.0])
def test_matches_felupe(umat, bulk, scale):
    """Residual and tangent equal FElupe's to round-off, same CSR pattern, at rest and at
    up to ~25 % compression with shear; the state (Jbar, p) is FElupe's exact one."""
    pts, cells = _distorted_block()
    field, new, old = _pair(umat, bulk, pts, cells)
    field[0].values[:] = _deform(pts, scale)
    old._extract(field)  # FElupe's linearized update, made exact at du = 0 below
    r0 = old.assemble.vector(field=field).toarray().ravel()
    r1 = new.assemble.vector(field=field).toarray().ravel()
    np.testing.assert_allclose(new.results.state.J, old.results.state.J, rtol=1e-14)
    np.testing.assert_allclose(new.results.state.p, old.results.state.p, rtol=0, atol=1e-13 * bulk)
    K0, K1 = old.assemble.matrix(), new.assemble.matrix()
    K0.sort_indices()
    assert np.array_equal(K0.indptr, K1.indptr) and np.array_equal(K0.indices, K1.indices)
    assert abs(K1 - K0).max() <= 1e-13 * abs(K0).max()
    assert np.abs(r1 - r0).max() <= 1e-13 * np.abs(r0).max()


def _check_tangent(body, field, u, n_dirs=3, seed=3, h=1e-6):
    """Central differences of the body's residual along random directions (mm)."""
    def residual(x):
        field[0].values[:] = x
        return body.assemble.vector(field=field).toarray().ravel()

    residual(u)
    K = body.assemble.matrix()
    rng = np.random.default_rng(seed)
    for _ in range(n_dirs):
        d = rng.standard_normal(u.shape)
        fd = (residual(u + h * d) - residual(u - h * d)) / (2 * h)
        Kd = K @ d.ravel()
        assert np.linalg.norm(fd - Kd) <= 1e-6 * np.linalg.norm(Kd)


def test_tangent_is_the_derivative_of_the_residual():
    """Central differences of the residual along random directions (h = 1e-6 mm)."""
    umat, bulk = UMATS[1]
    pts, cells = _distorted_block((4, 3, 3))
    field, body, _ = _pair(umat, bulk, pts, cells)
    _check_tangent(body, field, _deform(pts, 0.8))


def test_several_chunks_and_sub_regions():
    """Tissues on sub-regions of one mesh (global point numbering, unused points) and
    more cells than one chunk: the bodies' sum equals FElupe's."""
    box = fem.Cube(a=(0, 0, 0), b=(20, 10, 6), n=(25, 11, 7))  # 1,440 cells
    assert box.ncells > CHUNK_CELLS
    c = box.points[box.cells].mean(1)
    tissue = np.where(c[:, 2] < 2, "skin", np.where(c[:, 0] < 12, "fat", "muscle"))
    mats = {"skin": NeoHooke(mu=0.2, D=2.0), "fat": Ogden(mu=0.0143, alpha=7.3, D=6.993),
            "muscle": Ogden(mu=0.03, alpha=5.0, D=0.0)}
    tb = TissueBodies(FootMesh(box.points, box.cells, tissue), mats)
    tb.field[0].values[:] = _deform(box.points, 0.3)
    diffs = []
    for body in tb.items:
        assert isinstance(body, MeanDilatationBody)
        body.field.link(tb.field)
        ref = fem.SolidBodyNearlyIncompressible(body.umat, body.field, bulk=body.bulk)
        ref._extract(body.field)
        r0 = ref.assemble.vector(field=body.field).toarray().ravel()
        r1 = body.assemble.vector(field=body.field).toarray().ravel()
        K0, K1 = ref.assemble.matrix(), body.assemble.matrix()
        assert K1.shape == K0.shape == (tb.ndof, tb.ndof)
        diffs.append((abs(K1 - K0).max() / abs(K0).max(), np.abs(r1 - r0).max() / np.abs(r0).max()))
    assert max(d for pair in diffs for d in pair) < 1e-13, diffs


def test_falls_back_to_felupe_for_other_materials():
    """A FElupe material (not footfe's kernel) is assembled by FElupe's own path."""
    pts, cells = _distorted_block((3, 3, 3))
    field, body, ref = _pair(fem.NeoHooke(mu=0.3), 2.0, pts, cells)
    field[0].values[:] = _deform(pts, 0.5)
    ref._extract(field)
    r0 = ref.assemble.vector(field=field).toarray()
    ref._extract(field)  # FElupe's body updates by linearization: make both exact
    body._extract(field)
    r1 = body.assemble.vector(field=field).toarray()
    np.testing.assert_allclose(r1, r0, rtol=1e-12, atol=1e-15)
    assert abs(body.assemble.matrix() - ref.assemble.matrix()).max() == 0.0


FOAM = PrincipalStretchMaterial.hyperfoam(mu=(0.12, 0.05), alpha=(8.0, -3.0), beta=(0.1, 0.2))


@pytest.mark.parametrize("scale", [0.0, 1.0, 1.6])
def test_foam_matches_felupe(scale):
    """Compressible hyperfoam body: residual and tangent equal FElupe's SolidBody's."""
    pts, cells = _distorted_block()
    region = fem.RegionHexahedron(fem.Mesh(pts, cells, "hexahedron"))
    field = fem.FieldContainer([fem.Field(region, dim=3)])
    new, old = CompressibleBody(FOAM, field), fem.SolidBody(FOAM, field)
    field[0].values[:] = _deform(pts, scale)
    r0 = old.assemble.vector(field=field).toarray().ravel()
    r1 = new.assemble.vector(field=field).toarray().ravel()
    K0, K1 = old.assemble.matrix(), new.assemble.matrix()
    assert np.abs(r1 - r0).max() <= 1e-13 * np.abs(r0).max()
    assert abs(K1 - K0).max() <= 1e-13 * abs(K0).max()
    np.testing.assert_array_equal(new.results.stress[0], old.results.stress[0])


def test_foam_tangent_is_the_derivative_of_the_residual():
    pts, cells = _distorted_block((4, 3, 3))
    region = fem.RegionHexahedron(fem.Mesh(pts, cells, "hexahedron"))
    field = fem.FieldContainer([fem.Field(region, dim=3)])
    _check_tangent(CompressibleBody(FOAM, field), field, _deform(pts, 1.4), seed=4)


def test_tissue_bodies_use_the_cell_path():
    box = fem.Cube(n=3)
    tissue = np.array(["fat"] * 4 + ["mat"] * 4)
    tb = TissueBodies(FootMesh(box.points, box.cells, tissue),
                      {"fat": Ogden(mu=0.0143, alpha=7.3, D=6.993), "mat": Hyperfoam(mu=0.1, alpha=5.0, beta=0.2)})
    assert isinstance(tb.bodies["fat"], MeanDilatationBody) and isinstance(tb.bodies["mat"], CompressibleBody)


def test_assembler_sum_of_cell_bodies_equals_felupe():
    """The Assembler's one scatter of every cell-path body (tissues and a foam layer on
    sub-regions of one mesh) equals the sum of FElupe's bodies' matrices, and so does
    its residual."""
    from footfe.solve.assembly import Assembler

    box = fem.Cube(a=(0, 0, 0), b=(12, 8, 6), n=(7, 5, 4))
    c = box.points[box.cells].mean(1)
    tissue = np.where(c[:, 2] < 1.5, "mat", np.where(c[:, 0] < 6, "fat", "skin"))
    mats = {"mat": Hyperfoam(mu=0.1, alpha=5.0, beta=0.2), "fat": Ogden(mu=0.0143, alpha=7.3, D=6.993),
            "skin": NeoHooke(mu=0.2, D=2.0)}
    tb = TissueBodies(FootMesh(box.points, box.cells, tissue), mats)
    tb.field[0].values[:] = _deform(box.points, 0.4)
    ref_items = [fem.SolidBodyNearlyIncompressible(b.umat, b.field, bulk=b.bulk) if isinstance(b, MeanDilatationBody)
                 else fem.SolidBody(b.umat, b.field) for b in tb.items]
    new, old = Assembler(tb.field, tb.items), Assembler(tb.field, ref_items)
    r1, r0 = new.assemble_vector(), old.assemble_vector()
    K1, K0 = new.assemble_matrix(), old.assemble_matrix()
    assert np.abs(r1 - r0).max() <= 1e-13 * np.abs(r0).max()
    assert abs(K1 - K0).max() <= 1e-13 * abs(K0).max()
    assert K1.nnz == K0.nnz
