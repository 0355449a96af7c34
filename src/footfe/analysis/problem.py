"""The compiled FE problem of a :class:`footfe.model.Model` (mm, N, MPa, rad).

A :class:`Problem` is what :func:`footfe.analysis.compile` makes of a model: the mesh with
the mat and the extra points, the tissue bodies, the contact and bone items, the
boundaries, point loads and ramp steps, and the penalty stiffnesses. It is solved by a
:class:`footfe.analysis.Job`.

:meth:`Problem.with_materials` swaps tissue materials without compiling again: new
kernels on the same regions, and everything else (mesh, contacts, joint chain, penalties,
the linear solver with its symbolic analysis) shared. Penalties are absolute values
(N/mm per node) fixed at compile time from the reference materials, so an optimiser over
a tissue parameter never moves them. Problems made by ``with_materials`` share their
items' state: run them one after the other (a :class:`~footfe.analysis.Job` resets the
state it starts from), or each in its own process.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from ..materials.models import Material
from ..mesh.core import FootMesh
from ..model.spec import Model
from ..solve.bodies import TissueBodies
from ..solve.items import RigidChain
from ..solve.linear import LinearSolver
from ..solve.steps import RampStep

__all__ = ["Penalties", "Problem", "resolve_material"]


def resolve_material(m) -> Material:
    """A footfe Material, or the preset of that name (:func:`footfe.materials.get`)."""
    from ..materials import get

    if isinstance(m, Material):
        return m
    if isinstance(m, str):
        return get(m)
    raise ValueError(f"material must be a footfe Material or a preset name, got {m!r}")


@dataclass(frozen=True)
class Penalties:
    """Penalty stiffnesses of a problem, N/mm per node: one per contact (normal and
    tangential alike) and one for the rigid-bone coupling of the joint chain (None without
    one). Decided once, from the reference materials, by :func:`footfe.analysis.compile`."""

    contacts: dict = field(default_factory=dict)
    bones: float | None = None

    def to_dict(self) -> dict:
        """Plain JSON-ready dict."""
        return {"contacts": {k: float(v) for k, v in self.contacts.items()},
                "bones": None if self.bones is None else float(self.bones)}


@dataclass
class Problem:
    """A compiled model, ready for a :class:`~footfe.analysis.Job` (see module docstring).

    Attributes
    ----------
    model : Model
        The spec it was compiled from (materials as given).
    mesh : FootMesh
        The foot mesh plus the mat's cells and the extra points (mm).
    bodies : TissueBodies
        The global field and one FElupe solid body per deformable tissue.
    materials : dict tissue -> Material
        The resolved materials of every tissue (bone rigid).
    items : list
        Everything the solver assembles, in order: bodies, contacts, point loads, chain.
    boundaries : dict name -> felupe.Boundary
    steps : list of RampStep
        One per :class:`~footfe.model.LoadStep`, same names.
    contacts : dict name -> contact item; ``facets``: name -> the foot's facets (quads)
        over which its nodal pressure is spread.
    loads : dict name -> felupe.PointLoad (force-controlled plate, midfoot, joint moments).
    chain : RigidChain or None
    reduction : RigidElimination or None
        The elimination of the chain's bones (``Model.rigid_bones="eliminate"``), given to
        the :class:`~footfe.solve.Solver`; None for penalty bones and posed bones.
    points : dict name -> index of the extra points (``"plate"``, ``"midfoot"``,
        ``"joint:TMT2"``, ...).
    bone_nodes : dict bone -> node indices it moves.
    n_foot_points : int
        Points of the foot mesh (the first ones of :attr:`mesh`).
    penalties : Penalties
    symmetric : bool
        Whether the tangent is symmetric (frictionless contacts only).
    linear_solvers : dict
        The linear solvers made by :meth:`linear_solver`, shared by every Problem of one
        compile, so the sparsity pattern is analysed once for all of them.
    notes : list of str
        Modelling choices made while compiling.
    """

    model: Model
    mesh: FootMesh
    bodies: TissueBodies
    materials: dict
    items: list
    boundaries: dict
    steps: list[RampStep]
    contacts: dict
    facets: dict
    loads: dict
    chain: RigidChain | None
    points: dict
    bone_nodes: dict
    n_foot_points: int
    penalties: Penalties
    symmetric: bool
    notes: list = field(default_factory=list)
    initial: dict = field(default_factory=dict, repr=False)
    linear_solvers: dict = field(default_factory=dict, repr=False)
    reduction: object = None

    def linear_solver(self, backend: str = "auto", symmetric: bool | None = None,
                      precision: str = "double") -> LinearSolver:
        """The problem's :class:`~footfe.solve.LinearSolver` for these options (one per
        option set, kept with its PARDISO analysis for the next solve)."""
        symmetric = self.symmetric if symmetric is None else bool(symmetric)
        precision = "double" if precision == "auto" else precision
        key = (backend, symmetric, precision)
        if key not in self.linear_solvers:
            self.linear_solvers[key] = LinearSolver(backend, symmetric, precision=precision)
        return self.linear_solvers[key]

    @property
    def field(self):
        """The global FieldContainer (displacements in mm, first field)."""
        return self.bodies.field

    @property
    def refpoint(self) -> int:
        """Index of the midfoot reference point."""
        return self.points["midfoot"]

    def with_materials(self, materials: dict) -> "Problem":
        """The same problem with new materials for some tissues (Material or preset name
        per tissue name): no re-meshing, no re-compiling, same penalties.

        Raises ValueError for a tissue the model does not have, a rigid tissue, or a
        material of another formulation (hyperfoam vs nearly incompressible)."""
        new = {t: resolve_material(m) for t, m in dict(materials).items()}
        bodies = self.bodies.with_materials(new)
        swap = {id(self.bodies.bodies[t]): bodies.bodies[t] for t in new}
        items = [swap.get(id(item), item) for item in self.items]
        spec = dict(self.model.materials)
        spec.update(new)
        return dataclasses.replace(
            self,
            model=dataclasses.replace(self.model, materials=spec),
            bodies=bodies,
            materials={**self.materials, **new},
            items=items,
            notes=list(self.notes),
        )

    def reset(self) -> None:
        """Back to the compiled start: zero displacements, every boundary at its compiled
        value, every item's state as compiled (what a :class:`Job` starts from)."""
        for f in self.field.fields:
            f.values[...] = 0.0
        for name, value in self.initial.get("boundaries", {}).items():
            self.boundaries[name].update(np.array(value, copy=True) if np.ndim(value) else float(value))
        for item, cp in zip(self.items, self.initial.get("items", [])):
            if cp is not None:
                item.field.link(self.field)
                item.restore(cp)

    def capture_initial(self) -> None:
        """Record the state :meth:`reset` returns to (called by compile)."""
        self.initial = {
            "boundaries": {k: np.array(bc.value, copy=True) for k, bc in self.boundaries.items()},
            "items": [item.checkpoint() if hasattr(item, "checkpoint") else None for item in self.items],
        }
