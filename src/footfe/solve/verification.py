"""Verification cases of the FE core against the closed forms of :mod:`footfe.materials`.

Each case solves a homogeneous deformation of a unit cube (1 mm; a single Hex8 or an
``n x n x n`` Hex8 block) with frictionless (slip) symmetry faces ``x=0, y=0, z=0`` and
compares the FE nominal stresses (reaction force / undeformed area, MPa) and free
stretches with :func:`footfe.materials.uniaxial` / ``biaxial`` / ``planar`` (written
independently of this package). Direction 1 (x) is the loaded direction, as in
:mod:`footfe.materials.homogeneous`.

:func:`patch_test` imposes ``u = (F - I) X`` on the boundary of a mesh with randomly
displaced interior nodes; a consistent element reproduces the homogeneous state: interior
displacements to round-off and the Cauchy stress everywhere equal to the closed-form
:func:`footfe.materials.cauchy_stress` of the principal stretches of F.

Example
-------
>>> from footfe.materials import get
>>> from footfe.solve.verification import homogeneous_case
>>> rec = homogeneous_case(get("toe"), "uniaxial", 0.5, n=1)
>>> rec["rel_error"] < 1e-6
True
"""

from __future__ import annotations

import numpy as np

#: modes and stretch -> (ux, uy fixed or free) on the x=1 and y=1 faces
_MODES = ("uniaxial", "biaxial", "planar")


def _cube(n: int):
    import felupe as fem

    return fem.Cube(n=n + 1)


def homogeneous_case(material, mode: str, stretch: float, *, n: int = 1, increments: int | None = None,
                     method: str = "bfgs", linear_solver="auto") -> dict:
    """Solve one homogeneous case and compare with the closed form.

    Parameters
    ----------
    material : footfe.materials.Material
    mode : {"uniaxial", "biaxial", "planar"}
    stretch : float
        Prescribed stretch of direction 1 (0.5 = 50 % compression, 1.5 = 50 % tension).
    n : int
        Elements per edge (1 = single element, 10 = the 10x10x10 block).

    Returns
    -------
    dict with ``fe`` and ``exact`` (nominal stress P1 in MPa and free stretch), relative
    errors, ``rel_error`` (the max), Newton iterations and the linear solver used.
    """
    from .. import materials as mats
    from ..mesh import FootMesh
    from .bodies import TissueBodies
    from .stepping import Solver
    from .steps import RampStep

    if mode not in _MODES:
        raise ValueError(f"mode must be one of {_MODES}, got {mode!r}")
    box = _cube(n)
    mesh = FootMesh(box.points, box.cells, tissue=np.full(box.ncells, "test"))
    model = TissueBodies(mesh, {"test": material})
    p = mesh.points
    x1 = np.flatnonzero(np.isclose(p[:, 0], 1.0))
    y1 = np.flatnonzero(np.isclose(p[:, 1], 1.0))
    z1 = np.flatnonzero(np.isclose(p[:, 2], 1.0))
    b = {
        "x0": model.boundary(np.flatnonzero(p[:, 0] == 0), 0),
        "y0": model.boundary(np.flatnonzero(p[:, 1] == 0), 1),
        "z0": model.boundary(np.flatnonzero(p[:, 2] == 0), 2),
        "x1": model.boundary(x1, 0),
    }
    if mode in ("biaxial", "planar"):
        b["y1"] = model.boundary(y1, 1)
    ramp = {b["x1"]: stretch - 1.0}
    if mode == "biaxial":
        ramp[b["y1"]] = stretch - 1.0
    if increments is None:
        increments = max(2, int(np.ceil(abs(np.log(stretch)) / 0.1)))
    solver = Solver(model.field, model.items, b, method=method, linear_solver=linear_solver,
                    reaction_sets={"x1": x1, "y1": y1})
    res = solver.solve([RampStep(mode, ramp, increments=increments)])
    step = res.steps[-1]
    P1 = float(step.reactions["x1"][0])
    free = 1.0 + float(model.field[0].values[z1, 2].mean())
    exact = getattr(mats, mode)(material, np.array([stretch]))
    P1x = float(exact.nominal[0, 0])
    freex = float(exact.stretches[0, 2])
    scale = max(abs(P1x), 1e-12)
    e_P = abs(P1 - P1x) / scale
    e_s = abs(free - freex) / abs(freex)
    return {
        "mode": mode, "stretch": stretch, "n": n, "P1": P1, "P1_exact": P1x, "free": free, "free_exact": freex,
        "err_P1": e_P, "err_free": e_s, "rel_error": max(e_P, e_s), "iterations": step.iterations,
        "linear_solver": res.linear_solver,
    }


def patch_test(material, F, *, n: int = 3, seed: int = 0, distortion: float = 0.25, linear_solver="auto") -> dict:
    """Patch test on a distorted ``n^3`` Hex8 mesh under the homogeneous gradient ``F``.

    Returns max nodal displacement error (mm, interior nodes) relative to ``|F - I|``,
    and the max relative Cauchy stress error against the closed form.
    """
    from .. import materials as mats
    from ..mesh import FootMesh
    from .bodies import TissueBodies
    from .results import evaluate
    from .stepping import Solver
    from .steps import RampStep

    F = np.asarray(F, dtype=float)
    if F.shape != (3, 3) or np.linalg.det(F) <= 0:
        raise ValueError("patch_test: F must be a 3x3 matrix with det F > 0")
    box = _cube(n)
    pts = box.points.copy()
    h = 1.0 / n
    interior = np.all((pts > 1e-9) & (pts < 1 - 1e-9), axis=1)
    rng = np.random.default_rng(seed)
    pts[interior] += distortion * h * rng.uniform(-1, 1, (interior.sum(), 3))
    mesh = FootMesh(pts, box.cells, tissue=np.full(box.ncells, "test"))
    model = TissueBodies(mesh, {"test": material})
    target = pts @ (F - np.eye(3)).T
    outer = np.flatnonzero(~interior)
    bnd = model.boundary(outer, value=0.0)
    final = target[outer].ravel()
    solver = Solver(model.field, model.items, {"outer": bnd}, method="newton", linear_solver=linear_solver,
                    rtol_force=1e-12, rtol_energy=None)
    solver.solve([RampStep("patch", {bnd: final}, increments=4)])
    u = model.field[0].values
    e_u = float(np.abs(u[interior] - target[interior]).max() / np.abs(F - np.eye(3)).max())
    res = evaluate(model)
    sig = np.concatenate([np.moveaxis(q["cauchy"], (0, 1), (-2, -1)).reshape(-1, 3, 3) for q in res.qp.values()])
    lam = np.sqrt(np.linalg.eigvalsh(F.T @ F))
    # closed-form sigma = sum_a sigma_a n_a n_a with n_a from the left stretch V
    w, v = np.linalg.eigh(F @ F.T)
    sa = mats.cauchy_stress(material, np.sqrt(w)[None])[0]
    sig_exact = (v * sa) @ v.T
    scale = max(np.abs(sig_exact).max(), 1e-12)
    e_s = float(np.abs(sig - sig_exact).max() / scale)
    return {"err_u": e_u, "err_stress": e_s, "rel_error": max(e_u, e_s), "stretches": lam.tolist(),
            "nodes_interior": int(interior.sum())}
