"""The phantom twin's method-bias estimate (:mod:`footfe.inverse.bias`) with the twin's own
rendering recipe (mm, N, MPa).

The twin renders its truth's loaded images by the thin-plate spline through the nodes and
through points moving rigidly with the imaged bones (:func:`footfe.studies.twin.bone_controls`),
pre-images through the spline itself, warped with the objective's interpolation
(:func:`footfe.studies.twin.phantom_twin`). Simulating the experiment at an estimate with
that same recipe measures the bias the recipe's discretisation gives the identification
there (docs/inverse.md, "The method's own bias").
"""

from __future__ import annotations

import functools

from ..inverse.bias import MethodBias, SplineRender
from .twin import FOV_MARGIN_MM, INTERPOLATION, SMOOTH_MM, bone_controls, twin_images

__all__ = ["twin_method_bias"]


def twin_method_bias(mesh, spacing: float = 1.0, fov_margin: float = FOV_MARGIN_MM, smooth_mm: float = SMOOTH_MM,
                     kind: str = "recoloured", field_spacing: float = 2.0, interpolation: int = INTERPOLATION,
                     exact_spline: bool = True, rigid_bones: bool = True, bone_surface: bool = False) -> MethodBias:
    """:class:`~footfe.inverse.bias.MethodBias` of a twin built by
    :func:`~footfe.studies.twin.phantom_twin` on ``mesh`` with the same image options
    (same names and defaults): the noise-free unloaded image (:func:`twin_images`,
    rebuilt: the twin keeps only its nodal values) and the twin's render."""
    images = twin_images(spacing, fov_margin, smooth_mm, kind)
    controls = (functools.partial(bone_controls, mesh, labels=images["labels"], surface=bone_surface)
                if rigid_bones else None)
    render = SplineRender(points=mesh.points, controls=controls, order=interpolation, field_spacing=field_spacing,
                          exact=exact_spline)
    return MethodBias(images[kind], render)
