"""The forefoot model as data (FEBio style): mesh, materials by tissue, contacts, bones
and joints, load steps. Units mm, N, MPa, rad.

Nothing here touches a solver: :func:`footfe.model.build.build` turns a :class:`Model`
into FE items, boundaries and solver steps, and :func:`footfe.model.build.run` runs it.

Contacts (all under the foot's ``-z`` side except the cast):

* :class:`Plate` -- rigid circular plate (diameter 114.3 mm in the study), force- or
  displacement-controlled, pushing the plantar surface up.
* :class:`Floor` -- rigid floor plane, fixed.
* :class:`Cast` -- fixed rigid dorsal cast: the dorsal skin offset outwards by 1 mm and
  smoothed (frictionless).
* :class:`FoamMat` -- a hyperfoam mat (12.7 mm thick in the study) bonded to the floor,
  the plantar skin on its top (deformable-deformable contact).

Bones: ``bones="poses"`` prescribes every bone's rigid pose per step (exact, Dirichlet);
``bones="joints"`` puts the study's joint chain on the bones (TMT revolute joints through
the MT base centres, MTP joints through the MTH centres, axes medio-lateral; positive
angles lift the distal end, i.e. dorsiflexion), with the angles prescribed or, for
joints listed in ``moment_controlled``, the moments.

Example
-------
>>> from footfe.model.spec import Model, Plate, Cast, LoadStep
>>> steps = [LoadStep(f"{f}N", plate_force=f) for f in (75, 150)]
>>> m = Model(mesh=None, materials={}, contacts=[Plate(), Cast()], steps=steps)
>>> [c.name for c in m.contacts], m.midfoot
(['plate', 'cast'], 'fixed')
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Plate", "Floor", "Cast", "FoamMat", "LoadStep", "BonePose", "Model", "STUDY_GRF_N", "STUDY_PLATE_DIAMETER", "lateral_y"]

#: The study's gait instant: GRF (medio-lateral, antero-posterior, vertical), N.
STUDY_GRF_N = (11.0, 13.0, 485.0)
#: Diameter of the loading plate of the MRI experiment, mm.
STUDY_PLATE_DIAMETER = 114.3


def _check_friction(name, mu):
    if not (mu >= 0):
        raise ValueError(f"{name}: friction must be >= 0, got {mu!r}")


@dataclass(frozen=True, kw_only=True)
class _RigidSupport:
    """Fields shared by the rigid supports under the foot (:class:`Plate`, :class:`Floor`).

    Parameters
    ----------
    friction : float
        Coulomb coefficient (default 0.5; 0 frictionless)
    overlap : float, mm
        Initial overlap with the lowest plantar node (a force-controlled plate must start
        in contact).
    penalty : float
        Penalty factor times the tissue's mean nodal stiffness.
    augmented : bool
        Augmented-Lagrangian passes after each step.
    elastic_slip : "auto", float (mm) or None
        FElupe's allowable elastic slip of sticking nodes (tangential penalty
        proportional to the normal force, as commercial codes); "auto" = 5 % of the mean
        plantar element edge (1 % makes sliding rim nodes flip their slip direction
        between Newton iterations: 3x the iterations on the 4 mm phantom for peak
        pressures within 2 %); None: constant tangential penalty (with it the 4 mm
        phantom's MRI solve stalls near 175 N in stick/slip cycling).
    symmetric_tangent : bool
        Use the symmetric part of the frictional contact tangent (a quasi-Newton
        matrix: the converged state is the same and the symmetric factorization is about
        twice as fast, but Newton converges only linearly: as many iterations on the
        4 mm phantom's MRI scenario, 2-3x as many on the small test foot, 1.6x on the
        26k phantom).
    name : str
    """

    friction: float = 0.5
    overlap: float = 0.01
    penalty: float = 10.0
    augmented: bool = False
    elastic_slip: float | str | None = "auto"
    symmetric_tangent: bool = False
    name: str = "support"

    def __post_init__(self):
        _check_friction(type(self).__name__, self.friction)


@dataclass(frozen=True, kw_only=True)
class Plate(_RigidSupport):
    """Rigid circular plate under the foot (normal ``+z``); keyword fields, those of
    :class:`_RigidSupport` and:

    Parameters
    ----------
    diameter : float, mm
    control : "force" or "displacement"
        Force control: each step's ``plate_force`` (N) is applied and the plate's height
        is an unknown. Displacement control: ``plate_travel`` (mm, upwards) per step.
    centre_xy : (2,) mm or None
        Plate centre; None centres it under the plantar nodes.
    """

    diameter: float = STUDY_PLATE_DIAMETER
    control: str = "force"
    centre_xy: tuple | None = None
    name: str = "plate"

    def __post_init__(self):
        if self.control not in ("force", "displacement"):
            raise ValueError(f"Plate.control must be 'force' or 'displacement', got {self.control!r}")
        if not self.diameter > 0:
            raise ValueError(f"Plate.diameter must be > 0 mm, got {self.diameter!r}")
        super().__post_init__()


@dataclass(frozen=True, kw_only=True)
class Floor(_RigidSupport):
    """Fixed rigid floor ``z = min plantar z + overlap`` (normal ``+z``); keyword fields
    of :class:`_RigidSupport`."""

    name: str = "floor"


@dataclass(frozen=True)
class Cast:
    """Fixed rigid dorsal cast: the upward-facing dorsal skin (facet normal z-component
    above ``min_normal_z``) offset by ``offset`` mm outwards and smoothed by
    ``smoothing`` Taubin passes; frictionless by default. ``small_sliding`` (default):
    each dorsal node meets the cast's tangent plane at its reference closest point
    (:class:`footfe.model.contact.RigidSurfaceContact`); False projects onto the
    triangles in every iteration (finite sliding; a cast with friction always does; it
    converges only linearly where nodes slide across the cast's curved toe clefts)."""

    offset: float = 1.0
    smoothing: int = 3
    min_normal_z: float = 0.3
    friction: float = 0.0
    penalty: float = 10.0
    small_sliding: bool = True
    name: str = "cast"

    def __post_init__(self):
        if not self.offset >= 0:
            raise ValueError(f"Cast.offset must be >= 0 mm, got {self.offset!r}")
        _check_friction("Cast", self.friction)


@dataclass(frozen=True)
class FoamMat:
    """Hyperfoam mat under the foot, bottom bonded to the floor.

    Parameters
    ----------
    thickness : float, mm (12.7 in the study)
    material : str or Material (default the ``"poron"`` preset)
    friction : float, foot-mat Coulomb coefficient
    margin : float, mm, mat extent beyond the plantar footprint
    element_size : float or None, mm in-plane (None: the foot's mean edge length)
    layers : int, elements through the thickness
    """

    thickness: float = 12.7
    material: object = "poron"
    friction: float = 0.5
    margin: float = 8.0
    element_size: float | None = None
    layers: int = 4
    penalty: float = 10.0
    name: str = "mat"

    def __post_init__(self):
        if not self.thickness > 0:
            raise ValueError(f"FoamMat.thickness must be > 0 mm, got {self.thickness!r}")
        if int(self.layers) < 1:
            raise ValueError("FoamMat.layers must be >= 1")
        _check_friction("FoamMat", self.friction)


@dataclass(frozen=True)
class BonePose:
    """Rigid pose of one bone: rotation vector (rad, axis times angle) about ``centre``
    (mm; None = the bone's joint centre: MT base centre or MTH centre), then
    ``translation`` (mm)."""

    rotation: tuple = (0.0, 0.0, 0.0)
    translation: tuple = (0.0, 0.0, 0.0)
    centre: tuple | None = None


@dataclass
class LoadStep:
    """One load level.

    Parameters
    ----------
    name : str
    plate_force : float, N, upward force on a force-controlled plate
    plate_travel : float, mm, upward travel of a displacement-controlled plate
    grf : (3,) N, (medio-lateral, antero-posterior, vertical) ground reaction force the
        contacts must carry; the midfoot point is loaded with its opposite
    joint_angles : dict joint name -> rad (joint chain)
    joint_moments : dict joint name -> N mm (moment-controlled joints)
    bone_poses : dict bone -> BonePose (bones="poses")
    increments : int
        Increments of the level (with ``grow``: ``1 / increments`` is the first one).
    grow : bool
        Adaptive increments (:class:`footfe.solve.Step`): easy increments double the next.
    """

    name: str
    plate_force: float | None = None
    plate_travel: float | None = None
    grf: tuple | None = None
    joint_angles: dict = field(default_factory=dict)
    joint_moments: dict = field(default_factory=dict)
    bone_poses: dict = field(default_factory=dict)
    increments: int = 4
    grow: bool = False

    def grf_xyz(self, lateral_y: float = -1.0) -> np.ndarray:
        """The GRF in the foot frame, N: ``x`` anterior (the antero-posterior component,
        positive anterior), ``z`` up (vertical), and the medio-lateral component (positive
        towards lateral, as :mod:`footfe.gait` reports it) along ``lateral_y * y``. The
        foot frame is right-handed (:mod:`footfe.anatomy`), so lateral is ``-y`` for a
        right foot (the default) and ``+y`` for a left one; :func:`lateral_y` reads it
        off a mesh's landmarks."""
        ml, ap, v = (float(c) for c in self.grf)
        return np.array([ap, lateral_y * ml, v])


@dataclass
class Model:
    """The forefoot model as data.

    Parameters
    ----------
    mesh : FootMesh (with the standard sets and landmarks)
    materials : dict tissue -> Material or preset name (bone must be rigid)
    contacts : list of Plate / Floor / Cast / FoamMat
    midfoot : "fixed" (proximal face clamped) or "free" (translates with the midfoot
        reference point, loaded by the GRF; its rotations are held)
    bones : "poses" or "joints"
    moment_controlled : joints whose moment (not angle) is prescribed
    bone_penalty : rigid-bone penalty factor times the tissue's mean nodal stiffness (1e7:
        bone distances kept to 1.5e-7 of the bone length on the 4 mm phantom at 485 N, in
        the same 48 Newton iterations as 1e6, which keeps them to 1.5e-6)
    steps : list of LoadStep
    solver : dict
        Solver options of this model (FEBio's ``<Control>``), passed to
        :class:`footfe.solve.Solver` by :func:`footfe.model.build.run` unless the call
        overrides them, e.g. ``{"precision": "single"}``.
    """

    mesh: object
    materials: dict
    contacts: list = field(default_factory=list)
    midfoot: str = "fixed"
    bones: str = "poses"
    moment_controlled: tuple = ()
    bone_penalty: float = 1e7
    steps: list = field(default_factory=list)
    solver: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.midfoot not in ("fixed", "free"):
            raise ValueError(f"Model.midfoot must be 'fixed' or 'free', got {self.midfoot!r}")
        if self.bones not in ("poses", "joints"):
            raise ValueError(f"Model.bones must be 'poses' or 'joints', got {self.bones!r}")
        names = [c.name for c in self.contacts]
        if len(set(names)) != len(names):
            raise ValueError(f"contact names must be unique, got {names}")
        for c in self.contacts:
            if not isinstance(c, (Plate, Floor, Cast, FoamMat)):
                raise ValueError(f"unknown contact {c!r}; expected Plate, Floor, Cast or FoamMat")


def lateral_y(mesh) -> float:
    """+1.0 if lateral is ``+y`` in ``mesh`` (a left foot), -1.0 if it is ``-y`` (a right
    foot, footfe's default), from the MTH1 and MTH5 landmarks; -1.0 without them."""
    lm = getattr(mesh, "landmarks", {}) or {}
    if "MTH1_centre" in lm and "MTH5_centre" in lm:
        dy = float(lm["MTH5_centre"][1] - lm["MTH1_centre"][1])
        if dy != 0:
            return 1.0 if dy > 0 else -1.0
    return -1.0
