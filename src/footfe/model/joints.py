"""Revolute joints of the forefoot model as data (mm, rad).

:class:`RevoluteJoint` names a hinge (child body, pivot, axis, parent); :func:`study_joints`
derives the study's chain from a mesh's landmarks: ``TMTi`` (child ``MTi``, pivot
``MTi_base_centre``) and ``MTPi`` (child ``PHi``, parent ``MTi``, pivot ``MTHi_centre``),
axes medio-lateral, oriented so that positive angles lift the distal end (dorsiflexion).
The FE item that enforces them is :class:`footfe.solve.items.RigidChain`.

Example
-------
>>> j = RevoluteJoint("MTP2", "PH2", pivot=(50.0, 0.0, 10.0), axis=(0.0, 2.0, 0.0), parent="MT2")
>>> j.axis
(0.0, 1.0, 0.0)
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

__all__ = ["JOINT_NAME", "JOINTS", "RevoluteJoint", "study_joints"]

#: Names of the study's joints: ``TMT1``..``TMT5`` and ``MTP1``..``MTP5``.
JOINT_NAME = re.compile(r"^(TMT|MTP)[1-5]$")
#: the study's joints in chain order: TMT1..5, then MTP1..5
JOINTS = tuple(f"{j}{i}" for j in ("TMT", "MTP") for i in range(1, 6))


@dataclass(frozen=True)
class RevoluteJoint:
    """A revolute (hinge) joint of a :class:`RigidChain`.

    Parameters
    ----------
    name : str
        Joint name, e.g. ``"TMT2"`` or ``"MTP2"``.
    child : str
        The body turned by the joint.
    pivot : (3,) mm
        A point on the joint axis in reference coordinates (e.g. the MT base centre).
    axis : (3,)
        Axis direction in reference coordinates (normalised here); positive angles turn
        the child counter-clockwise about it.
    parent : str or None
        The body carrying the joint; None means the reference (midfoot) point.
    """

    name: str
    child: str
    pivot: tuple = (0.0, 0.0, 0.0)
    axis: tuple = (0.0, 1.0, 0.0)
    parent: str | None = None

    def __post_init__(self) -> None:
        p = np.asarray(self.pivot, dtype=float)
        a = np.asarray(self.axis, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"joint {self.name!r}: pivot must be a finite 3-vector, got {self.pivot!r}")
        if a.shape != (3,) or not np.linalg.norm(a) > 0:
            raise ValueError(f"joint {self.name!r}: axis must be a non-zero 3-vector, got {self.axis!r}")
        object.__setattr__(self, "pivot", tuple(float(v) for v in p))
        object.__setattr__(self, "axis", tuple(float(v) for v in a / np.linalg.norm(a)))


def study_joints(mesh, bones=None) -> list[RevoluteJoint]:
    """The study's joint chain from the landmarks of ``mesh`` (a FootMesh): ``TMTi`` (child
    ``MTi``, pivot ``MTi_base_centre``) and ``MTPi`` (child ``PHi``, parent ``MTi``, pivot
    ``MTHi_centre``) for the bones present (or those in ``bones``); axes medio-lateral,
    perpendicular to the metatarsal's horizontal direction, oriented so that positive angles
    lift the distal end (dorsiflexion)."""
    present = set(np.unique(mesh.bone)) - {""} if bones is None else set(bones)
    joints = []
    for i in range(1, 6):
        mt, ph = f"MT{i}", f"PH{i}"
        if mt not in present:
            continue
        try:
            base = mesh.landmarks[f"MT{i}_base_centre"]
            head = mesh.landmarks[f"MTH{i}_centre"]
        except KeyError as exc:
            raise ValueError(f"mesh has no landmark {exc.args[0]!r}, needed for the joints of {mt}") from None
        d = np.array([head[0] - base[0], head[1] - base[1], 0.0])
        if not np.linalg.norm(d) > 0:
            raise ValueError(f"landmarks of {mt}: base and head centre coincide in plan view")
        axis = np.cross(d / np.linalg.norm(d), [0.0, 0.0, 1.0])
        joints.append(RevoluteJoint(f"TMT{i}", mt, pivot=tuple(base), axis=tuple(axis)))
        if ph in present:
            joints.append(RevoluteJoint(f"MTP{i}", ph, pivot=tuple(head), axis=tuple(axis), parent=mt))
    return joints
