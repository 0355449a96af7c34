"""Interventions beyond a flat mat, as data (mm, N, MPa): the shape and materials of a
:class:`~footfe.model.FoamMat` that is more than a flat slab.

* :class:`MetatarsalPad` -- a dome of the mat's material on its top, proximal to the
  metatarsal heads (it lifts the shafts and unloads the heads).
* :class:`SoftPlug` -- a region of the mat under one metatarsal head (the one of peak
  pressure) made of a softer material: a second material set in the mat mesh.
* :class:`TotalContact` -- the mat's top shaped to the unloaded plantar surface of the
  foot (a total-contact insole).

Each is checked when it is made; they go into a mat as
``FoamMat(pad=..., plug=..., contour=...)`` and :func:`footfe.analysis.compile` meshes
them (:mod:`footfe.analysis.mat_shapes`).

Example
-------
>>> from footfe.model import FoamMat, MetatarsalPad, SoftPlug
>>> mat = FoamMat(pad=MetatarsalPad(height=5.0), plug=SoftPlug(under="MTH2", diameter=15.0))
>>> mat.pad.length, mat.plug.under, mat.is_flat
(30.0, 'MTH2', False)
>>> SoftPlug(under="MTH7")
Traceback (most recent call last):
...
ValueError: SoftPlug.under must be one of MTH1..MTH5, got 'MTH7'
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["MTH_NAMES", "MetatarsalPad", "SoftPlug", "TotalContact"]

#: The metatarsal heads a plug can sit under (landmarks ``MTHi_centre`` of the mesh).
MTH_NAMES = ("MTH1", "MTH2", "MTH3", "MTH4", "MTH5")


def _positive(owner, name, value, allow_zero=False):
    ok = np.isfinite(value) and (value >= 0 if allow_zero else value > 0)
    if not ok:
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{owner}.{name} must be a finite number {bound} mm, got {value!r}")


def _centre(owner, xy):
    if xy is None:
        return None
    c = np.asarray(xy, dtype=float)
    if c.shape != (2,) or not np.all(np.isfinite(c)):
        raise ValueError(f"{owner}.centre_xy must be (x, y) in mm or None, got {xy!r}")
    return tuple(float(v) for v in c)


@dataclass(frozen=True)
class MetatarsalPad:
    """A dome on the mat's top, proximal to the metatarsal heads (mm).

    The top rises by ``height * (1 - r^2)^2`` inside the ellipse
    ``r^2 = ((x - cx) / (length / 2))^2 + ((y - cy) / (width / 2))^2 < 1`` (smooth at
    its rim; volume ``pi * length * width * height / 12``), in the mat's material.

    Parameters
    ----------
    height : float, mm, the dome's peak above the flat top
    length : float, mm, footprint along the foot axis (``x``, anterior)
    width : float, mm, footprint medio-laterally (``y``)
    behind : float, mm, from the pad's distal edge back to the mean ``x`` of the
        metatarsal-head centres (MTH2-4, or those the mesh has)
    centre_xy : (x, y) mm or None
        The dome's centre; None places it from the mesh's MTH landmarks: ``y`` their
        mean, ``x`` their mean less ``behind + length / 2``.
    """

    height: float = 5.0
    length: float = 30.0
    width: float = 25.0
    behind: float = 5.0
    centre_xy: tuple | None = None

    def __post_init__(self):
        for name in ("height", "length", "width"):
            _positive("MetatarsalPad", name, getattr(self, name))
        _positive("MetatarsalPad", "behind", self.behind, allow_zero=True)
        if self.height > min(self.length, self.width) / 2:
            raise ValueError(f"MetatarsalPad.height ({self.height} mm) must be at most half the smaller of its "
                             f"length and width ({min(self.length, self.width) / 2} mm): a steeper dome is a spike")
        object.__setattr__(self, "centre_xy", _centre("MetatarsalPad", self.centre_xy))


@dataclass(frozen=True)
class SoftPlug:
    """A softer cylinder of the mat under one metatarsal head (mm).

    Mat cells whose centroid lies within ``diameter / 2`` (in plan view) of the centre and
    within ``depth`` below the mat's top get the tissue name ``"mat_plug"`` and
    this material.

    Parameters
    ----------
    under : "MTH1".."MTH5" or None
        The head the plug sits under (its landmark ``MTHi_centre``); choose the head of
        peak barefoot pressure (:func:`footfe.studies.interventions.mth_of_peak_pressure`).
    diameter : float, mm
    depth : float, mm, from the top down, or None (the full thickness)
    material : str, Material or None
        The plug's material; None: the mat's material with every ``mu`` times
        ``stiffness_ratio``.
    stiffness_ratio : float in (0, 1), used when ``material`` is None
    centre_xy : (x, y) mm or None, instead of ``under``
    """

    under: str | None = None
    diameter: float = 15.0
    depth: float | None = None
    material: object = None
    stiffness_ratio: float = 0.5
    centre_xy: tuple | None = None

    def __post_init__(self):
        if self.under is None and self.centre_xy is None:
            raise ValueError("SoftPlug needs `under` (MTH1..MTH5) or `centre_xy`")
        if self.under is not None and self.under not in MTH_NAMES:
            raise ValueError(f"SoftPlug.under must be one of MTH1..MTH5, got {self.under!r}")
        _positive("SoftPlug", "diameter", self.diameter)
        if self.depth is not None:
            _positive("SoftPlug", "depth", self.depth)
        if not (np.isfinite(self.stiffness_ratio) and 0 < self.stiffness_ratio < 1):
            raise ValueError(f"SoftPlug.stiffness_ratio must be between 0 and 1 (softer), got {self.stiffness_ratio!r}")
        object.__setattr__(self, "centre_xy", _centre("SoftPlug", self.centre_xy))


@dataclass(frozen=True)
class TotalContact:
    """The mat's top shaped to the unloaded plantar surface of the foot (mm).

    The top follows the lowest plantar skin point above each mat node (beyond the
    footprint: that of the nearest column under the foot), at most ``max_rise`` above the
    lowest plantar point; the columns around a contact node still below the grid's top
    (a toe cleft or a steep side within one grid cell) are lowered by its depth. Like
    every mat, it is then moved so that the foot's contact nodes start on it, none inside (a uniform clearance would only be a rigid offset of
    a foot loaded by its GRF).

    Parameters
    ----------
    max_rise : float, mm, cap of the top above the foot's lowest plantar point (the
        insole's cup height)
    """

    max_rise: float = 8.0

    def __post_init__(self):
        _positive("TotalContact", "max_rise", self.max_rise)
