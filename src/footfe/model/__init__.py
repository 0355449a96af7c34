"""The forefoot model as data (FEBio style; mm, N, MPa, rad): nothing here touches a solver.

* :mod:`.spec` -- :class:`Model`: mesh, materials by tissue name, contacts (:class:`Plate`,
  :class:`Floor`, :class:`Cast`, :class:`FoamMat`), bones and joints, :class:`LoadStep` s.
* :mod:`.interventions` -- a mat that is more than a flat slab: :class:`MetatarsalPad`,
  :class:`SoftPlug`, :class:`TotalContact` (``FoamMat(pad=..., plug=..., contour=...)``).
* :mod:`.joints` -- :class:`RevoluteJoint` and the study's joint chain from landmarks.
* :mod:`.kinematics` -- rigid poses (rotation about a centre, then translation).

:func:`footfe.analysis.compile` turns a Model into a solvable
:class:`footfe.analysis.Problem`; :class:`footfe.analysis.Job` runs it.
"""

from .interventions import MetatarsalPad, SoftPlug, TotalContact
from .joints import RevoluteJoint, study_joints
from .kinematics import rigid_displacements, rotation_matrix
from .spec import (
    STUDY_GRF_N,
    STUDY_PLATE_DIAMETER,
    BonePose,
    Cast,
    Floor,
    FoamMat,
    LoadStep,
    Model,
    Plate,
    lateral_y,
)

__all__ = [
    "STUDY_GRF_N",
    "STUDY_PLATE_DIAMETER",
    "BonePose",
    "Cast",
    "Floor",
    "FoamMat",
    "LoadStep",
    "MetatarsalPad",
    "Model",
    "Plate",
    "RevoluteJoint",
    "SoftPlug",
    "TotalContact",
    "lateral_y",
    "rigid_displacements",
    "rotation_matrix",
    "study_joints",
]
