"""Large-strain quasi-static FE core (units mm, N, MPa): kernels, bodies, items, solver.

Modules: :mod:`.kernels` (hand-written Ogden / neo-Hooke / hyperfoam stress and tangent),
:mod:`.bodies` (TissueBodies: one FElupe body per tissue of a FootMesh), :mod:`.items`
(contacts, rigid joint chain, contact output), :mod:`.assembly` (global residual and
tangent), :mod:`.newton` (one increment: Newton / modified Newton / BFGS, line search),
:mod:`.steps` (load steps and their outcomes as data), :mod:`.stepping` (the driver: cutback, :class:`Solver`), :mod:`.linear` (PARDISO symmetric / SciPy), :mod:`.results` (Cauchy stress, derived
scalars, VTU), :mod:`.sensitivity` (dR/d material parameter), :mod:`.verification`
(homogeneous cases and patch tests vs :mod:`footfe.materials`). See ``docs/solve.md``.
"""

from .kernels import PrincipalStretchMaterial
from .linear import LinearSolver, asymmetry, pardiso_available
from .bodies import TissueBodies, make_body, make_umat
from .results import FieldResults, evaluate, write_vtu
from .sensitivity import residual_sensitivity
from .stepping import Solver
from .steps import RampStep, SolveFailed, SolveResult, StepResult

__all__ = [
    "TissueBodies",
    "FieldResults",
    "LinearSolver",
    "asymmetry",
    "make_body",
    "make_umat",
    "PrincipalStretchMaterial",
    "SolveFailed",
    "SolveResult",
    "Solver",
    "RampStep",
    "StepResult",
    "evaluate",
    "residual_sensitivity",
    "write_vtu",
    "pardiso_available",
]
