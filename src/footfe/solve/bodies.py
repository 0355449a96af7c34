"""FE model from a :class:`~footfe.mesh.FootMesh`: one solid body per tissue set (mm, MPa).

Each tissue (``FootMesh.tissue``) gets the material given for it. Soft tissues become
FElupe items sharing one global displacement field:

* :class:`~footfe.materials.Ogden` / :class:`~footfe.materials.NeoHooke` ->
  ``felupe.SolidBodyNearlyIncompressible`` (mean dilatation Q1/P0, statically condensed,
  does not lock; as :class:`~footfe.solve.mean_dilatation.MeanDilatationBody`, whose
  tangent assembly is cell-chunked) with the hand-written isochoric kernel
  (:class:`~footfe.solve.kernels.PrincipalStretchMaterial`) and
  ``bulk = K = 2 / D_1``. FElupe's volumetric energy is ``K/2 (Jbar - 1)^2``, which
  equals Abaqus's ``(J - 1)^2 / D_1`` exactly. Only the quadratic volumetric term is
  supported: ``D_2, D_3 != 0`` raise ValueError. An incompressible material (``D = 0``)
  is run as nearly incompressible with ``K = incompressible_ratio * mu0`` (default
  ``1e4``, i.e. nu ~ 0.49995); this is recorded in :attr:`TissueBodies.notes`.
* :class:`~footfe.materials.Hyperfoam` -> ``felupe.SolidBody`` (displacement-only,
  compressible; as :class:`~footfe.solve.compressible.CompressibleBody`, cell-chunked
  assembly) with the complete hand-written hyperfoam energy.
* :class:`~footfe.materials.Rigid` cells: ``rigid="exclude"`` (default) adds no body;
  their nodes must then be constrained by another item (rigid-bone multi-point
  constraints of :mod:`footfe.model`), otherwise the solver stops with a clear
  "no stiffness" error. ``rigid="stiff"`` gives them a neo-Hookean placeholder with
  ``mu = rigid_ratio * max soft mu0`` (default 1e3) and ``K = 100 mu`` instead.

Example
-------
>>> import numpy as np, felupe as fem
>>> from footfe.mesh import FootMesh
>>> from footfe.materials import Ogden
>>> from footfe.solve.bodies import TissueBodies
>>> box = fem.Cube(n=3)
>>> mesh = FootMesh(box.points, box.cells, tissue=np.array(["fat"] * box.ncells))
>>> model = TissueBodies(mesh, {"fat": Ogden(mu=0.0143, alpha=7.3, D=6.993)})
>>> sorted(model.bodies), model.ndof
(['fat'], 81)
"""

from __future__ import annotations

import numpy as np

from ..materials.models import Hyperfoam, Material, NeoHooke, Ogden, Rigid
from .kernels import PrincipalStretchMaterial


def make_umat(material: Material, incompressible_ratio: float = 1e4):
    """``(umat, bulk)`` for a material: bulk (MPa) is None for a compressible
    displacement-only body (hyperfoam)."""
    if isinstance(material, Ogden):
        if any(d != 0 for d in material.D[1:]):
            raise ValueError(f"Ogden {material.name or ''}: only D_1 is supported by the FE core (got D={material.D})")
        umat = PrincipalStretchMaterial.ogden(material.mu, material.alpha)
        bulk = incompressible_ratio * material.mu0 if material.incompressible else material.K0
        return umat, bulk
    if isinstance(material, NeoHooke):
        umat = PrincipalStretchMaterial.neo_hooke(material.mu)
        return umat, (incompressible_ratio * material.mu0 if material.incompressible else material.K0)
    if isinstance(material, Hyperfoam):
        return PrincipalStretchMaterial.hyperfoam(material.mu, material.alpha, material.beta), None
    if isinstance(material, Rigid):
        raise ValueError("a Rigid material has no constitutive kernel; constrain its nodes instead")
    raise ValueError(f"unsupported material type {type(material).__name__}")


def make_body(material: Material, field, incompressible_ratio: float = 1e4):
    """A FElupe solid body for ``material`` on the field container ``field``."""
    # imported here: the bodies subclass FElupe's, and importing footfe.solve stays free of FElupe
    from .compressible import CompressibleBody
    from .mean_dilatation import MeanDilatationBody

    umat, bulk = make_umat(material, incompressible_ratio)
    if bulk is None:
        return CompressibleBody(umat, field)
    return MeanDilatationBody(umat, field, bulk=bulk)


class TissueBodies:
    """Global field plus one solid body per tissue of a FootMesh.

    Parameters
    ----------
    mesh : FootMesh
        Hex8 (3D) or Quad4 (2D, plane strain) mesh in mm.
    materials : dict tissue name -> Material
        Material per tissue; every tissue in the mesh needs one.
    rigid : {"exclude", "stiff"}
        What to do with Rigid cells (see module docstring).
    incompressible_ratio, rigid_ratio : float
        Bulk / mu0 for D = 0 materials; placeholder stiffness ratio for rigid cells.

    Attributes
    ----------
    fmesh, region, field : the global felupe Mesh, Region and FieldContainer.
    bodies : dict tissue -> FElupe item; ``items`` the same as a list.
    cells : dict tissue -> cell indices.
    notes : list of str, modelling choices made (penalty bulk moduli, placeholders).
    """

    def __init__(self, mesh, materials: dict, *, rigid: str = "exclude", incompressible_ratio: float = 1e4,
                 rigid_ratio: float = 1e3):
        import felupe as fem

        if rigid not in ("exclude", "stiff"):
            raise ValueError(f"rigid must be 'exclude' or 'stiff', got {rigid!r}")
        self.mesh = mesh
        self.materials = dict(materials)
        self.notes: list[str] = []
        tissues = list(dict.fromkeys(mesh.tissue.tolist()))
        missing = [t for t in tissues if t not in self.materials]
        if missing:
            raise ValueError(f"no material given for tissue(s) {missing}; materials has {sorted(self.materials)}")
        for t, m in self.materials.items():
            if not isinstance(m, Material):
                raise ValueError(f"material for {t!r} must be a footfe.materials Material, got {type(m).__name__}")
        self.plane_strain = mesh.cell_type == "quad"
        self.fmesh = fem.Mesh(mesh.points, mesh.cells, mesh.cell_type)
        Region = fem.RegionQuad if self.plane_strain else fem.RegionHexahedron
        Field = fem.FieldPlaneStrain if self.plane_strain else fem.Field
        self.region = Region(self.fmesh)
        self.field = fem.FieldContainer([Field(self.region, dim=2 if self.plane_strain else 3)])
        soft_mu = [m.mu0 for m in self.materials.values() if not m.is_rigid]
        self.bodies = {}
        self.cells = {}
        for t in tissues:
            idx = np.flatnonzero(mesh.tissue == t)
            self.cells[t] = idx
            mat = self.materials[t]
            if mat.is_rigid:
                if rigid == "exclude":
                    self.notes.append(f"{t}: rigid, no body (nodes must be constrained by another item)")
                    continue
                mu = rigid_ratio * (max(soft_mu) if soft_mu else 1.0)
                mat = NeoHooke(mu=mu, D=2.0 / (100 * mu))
                self.notes.append(f"{t}: rigid placeholder neo-Hooke mu={mu:g} MPa, K={100 * mu:g} MPa")
            if getattr(mat, "incompressible", False):
                self.notes.append(f"{t}: D=0, run with K={incompressible_ratio:g} mu0")
            if len(idx) == mesh.n_cells:  # one tissue: share the global region (no second setup)
                subfield = fem.FieldContainer([Field(self.region, dim=self.field[0].dim)])
            else:
                sub = fem.Mesh(mesh.points, mesh.cells[idx], mesh.cell_type)
                subfield = fem.FieldContainer([Field(Region(sub), dim=self.field[0].dim)])
            self.bodies[t] = make_body(mat, subfield, incompressible_ratio)
        self.items = list(self.bodies.values())
        self.incompressible_ratio = incompressible_ratio

    def with_materials(self, materials: dict) -> "TissueBodies":
        """A copy with new materials for some tissues: new FElupe bodies (kernels, bulk
        moduli) on the same regions, sub-fields and global field; every other tissue keeps
        its body. Nothing is re-meshed and no region is set up again.

        >>> import numpy as np, felupe as fem
        >>> from footfe.mesh import FootMesh
        >>> from footfe.materials import Ogden
        >>> box = fem.Cube(n=3)
        >>> tb = TissueBodies(FootMesh(box.points, box.cells, np.array(["fat"] * 8)), {"fat": Ogden(mu=0.01, alpha=7.0, D=7.0)})
        >>> tb2 = tb.with_materials({"fat": Ogden(mu=0.02, alpha=7.0, D=7.0)})
        >>> tb2.field is tb.field, tb2.bodies["fat"] is tb.bodies["fat"], tb2.materials["fat"].mu
        (True, False, (0.02,))
        """
        import copy

        unknown = sorted(set(materials) - set(self.bodies))
        if unknown:
            raise ValueError(f"no deformable tissue {unknown} in the model; tissues with a body: {sorted(self.bodies)}")
        new = copy.copy(self)
        new.materials = dict(self.materials)
        new.bodies = dict(self.bodies)
        for t, mat in materials.items():
            if not isinstance(mat, Material) or mat.is_rigid:
                raise ValueError(f"material for {t!r} must be a deformable footfe Material, got {mat!r}")
            old = self.materials[t]
            if isinstance(old, Hyperfoam) != isinstance(mat, Hyperfoam):
                raise ValueError(f"tissue {t!r}: cannot swap {type(old).__name__} for {type(mat).__name__} "
                                 "(a compressible and a nearly incompressible body differ in formulation)")
            new.materials[t] = mat
            new.bodies[t] = make_body(mat, self.bodies[t].field, self.incompressible_ratio)
        new.items = list(new.bodies.values())
        return new

    @property
    def ndof(self) -> int:
        return int(self.field[0].values.size)

    def boundary(self, nodes, axes=None, value=0.0):
        """``felupe.Boundary`` fixing ``axes`` (default all) of the given node indices
        to ``value`` (mm; scalar or array broadcastable to the selected dofs)."""
        import felupe as fem

        nodes = np.asarray(nodes, dtype=int).ravel()
        if nodes.size == 0:
            raise ValueError("boundary: empty node set")
        if nodes.min() < 0 or nodes.max() >= self.mesh.n_points:
            raise ValueError(f"boundary: node indices outside 0..{self.mesh.n_points - 1}")
        dim = self.field[0].dim
        axes = tuple(range(dim)) if axes is None else tuple(np.atleast_1d(axes).tolist())
        if any(a < 0 or a >= dim for a in axes):
            raise ValueError(f"boundary: axes must be in 0..{dim - 1}, got {axes}")
        mask = np.zeros((self.mesh.n_points, dim), dtype=bool)
        mask[np.ix_(nodes, axes)] = True
        return fem.Boundary(self.field[0], mask=mask, value=value)
