"""Drucker stability of a foam mat's material at a solved state (units mm, MPa).

A hyperfoam set can lose Drucker stability in compression (the printed Poron set at
about 41 % uniaxial compression, the corrected ``poron_beta3_0.030`` at about 51 %,
:func:`footfe.materials.drucker_check`). Where the mat under a foot is compressed past
that, the foam softens locally: the equilibrium path under force control can then end at
a limit point that no cutback gets past (docs/solve.md, "Session 9: the foam mat"). A
:class:`~footfe.analysis.Job` on a mat that fails says so in its error, with the counts
from :func:`mat_drucker_state`.
"""

from __future__ import annotations

import numpy as np

from ..materials.stability import drucker_check, drucker_margin

__all__ = ["mat_drucker_state", "instability_note"]


def mat_drucker_state(problem, tissue: str = "mat") -> dict | None:
    """The Drucker margin of ``tissue``'s material at every integration point of its cells,
    at the current displacements of ``problem``'s field: ``{"material", "n_points",
    "n_unstable", "min_margin_MPa", "min_J"}``, or None if the problem has no such
    deformable tissue.

    >>> from footfe.analysis import compile
    >>> from footfe.model.examples import plate_block_model
    >>> mat_drucker_state(compile(plate_block_model())) is None   # no mat in this model
    True
    """
    cells = getattr(problem.bodies, "cells", {}).get(tissue)
    material = problem.materials.get(tissue)
    if cells is None or material is None or material.is_rigid:
        return None
    F = problem.bodies.field[0].extract(grad=True, add_identity=True)[..., cells]  # (3, 3, q, c)
    F = np.moveaxis(F, (0, 1), (-2, -1)).reshape(-1, 3, 3)
    stretches = np.sqrt(np.clip(np.linalg.eigvalsh(np.einsum("nki,nkj->nij", F, F)), 0.0, None))
    margin = drucker_margin(material, stretches)
    return {"material": getattr(material, "name", type(material).__name__), "n_points": int(margin.size),
            "n_unstable": int((margin < 0).sum()), "min_margin_MPa": float(margin.min()),
            "min_J": float(np.linalg.det(F).min())}


def instability_note(problem, tissue: str = "mat") -> str:
    """One sentence for a failed solve on a mat: how many of the mat's integration points
    are past the material's Drucker stability limit at the current state (the last
    converged one after a failure) and the limit in uniaxial compression; "" if none are
    (or the problem has no mat)."""
    state = mat_drucker_state(problem, tissue)
    if state is None or state["n_unstable"] == 0:
        return ""
    limit = drucker_check(problem.materials[tissue]).first_unstable.get(("uniaxial", "compression"))
    where = f" (it loses stability at {-limit:.0%} uniaxial compression)" if limit is not None else ""
    return (f"the mat's foam {state['material']!r} is past its Drucker stability limit{where} at "
            f"{state['n_unstable']} of {state['n_points']} integration points of the last converged state "
            f"(volume ratio down to {state['min_J']:.2f}): the foam collapses there and the load path may "
            "have no nearby equilibrium; a foam set stable at these strains, a thicker mat or a smaller load "
            "gets past this")
