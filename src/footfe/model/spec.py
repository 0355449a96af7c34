"""The forefoot model as data (FEBio style): mesh, materials by tissue, contacts, bones
and joints, load steps. Units mm, N, MPa, rad.

Nothing here touches a solver: :func:`footfe.analysis.compile` turns a :class:`Model`
into a :class:`footfe.analysis.Problem` (FE items, boundaries, ramp steps) and
:class:`footfe.analysis.Job` runs it. Every field is checked when the object is made, so
bad input fails in milliseconds, before any meshing or FE work.

Contacts (all under the foot's ``-z`` side except the cast):

* :class:`Plate` -- rigid circular plate (diameter 114.3 mm in the study), force- or
  displacement-controlled, pushing the plantar surface up.
* :class:`Floor` -- rigid floor plane, fixed.
* :class:`Cast` -- fixed rigid dorsal cast: the dorsal skin offset outwards by 1 mm and
  smoothed (frictionless).
* :class:`FoamMat` -- a hyperfoam mat (12.7 mm thick in the study) bonded to the floor,
  the plantar skin on its top (deformable-deformable contact); optionally with a
  metatarsal pad, a soft plug or a total-contact top (:mod:`.interventions`).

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

from .interventions import MetatarsalPad, SoftPlug, TotalContact
from .joints import JOINT_NAME

__all__ = ["Plate", "Floor", "Cast", "FoamMat", "LoadStep", "BonePose", "Model", "STUDY_GRF_N", "STUDY_PLATE_DIAMETER", "lateral_y"]

#: The study's gait instant: GRF (medio-lateral, antero-posterior, vertical), N.
STUDY_GRF_N = (11.0, 13.0, 485.0)
#: Diameter of the loading plate of the MRI experiment, mm.
STUDY_PLATE_DIAMETER = 114.3


def _check_friction(name, mu):
    if not (mu >= 0):
        raise ValueError(f"{name}: friction must be >= 0, got {mu!r}")


def _check_elastic_slip(name, slip):
    if slip is None or slip == "auto":
        return
    if isinstance(slip, str) or not slip > 0:
        raise ValueError(f"{name}: elastic_slip must be 'auto', None or > 0 mm, got {slip!r}")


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
        Penalty factor times the mean nodal stiffness of the tissue under the support,
        with the model's materials at compile time (then fixed).
    augmented : bool
        Augmented-Lagrangian passes after each step.
    elastic_slip : "auto", float (mm) or None
        FElupe's allowable elastic slip of sticking nodes (tangential penalty
        proportional to the normal force, as commercial codes); "auto" = 5 % of the mean
        plantar element edge (a smaller slip makes sliding rim nodes flip their slip
        direction between Newton iterations; see docs/model.md); None: constant
        tangential penalty (stick/slip cycling).
    symmetric_tangent : bool
        Use the symmetric part of the frictional contact tangent (a quasi-Newton
        matrix: the same converged state and a cheaper symmetric factorization, but
        only linear convergence; measured in docs/model.md).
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
        _check_elastic_slip(type(self).__name__, self.elastic_slip)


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
    approach : "travel" or "force"
        How a force-controlled plate starts the first step: ``"travel"`` prescribes its
        travel for one probe increment (sized so that the linearized start carries half
        the load, at most a quarter of the plantar element edge), then applies the rest
        of the load as force (:mod:`footfe.solve.approach`; fewer Newton iterations
        while the contact forms); ``"force"`` ramps the force from zero in the step's
        increments (the path before; the same converged states without friction).
    edge_radius : float, mm
        Radius of the plate's rounded rim (0: a sharp edge). Over a sharp rim the gap of a
        skin node that the soft tissue has pressed below the plate's face jumps between a
        penetration and none, and Newton cycles (the 40k phantom, docs/solve.md); 1 mm
        rounds it off beyond the 0.4-0.55 mm the sole wraps below the face there.
    """

    diameter: float = STUDY_PLATE_DIAMETER
    control: str = "force"
    centre_xy: tuple | None = None
    approach: str = "travel"
    edge_radius: float = 1.0
    name: str = "plate"

    def __post_init__(self):
        if self.control not in ("force", "displacement"):
            raise ValueError(f"Plate.control must be 'force' or 'displacement', got {self.control!r}")
        if self.approach not in ("travel", "force"):
            raise ValueError(f"Plate.approach must be 'travel' or 'force', got {self.approach!r}")
        if not self.diameter > 0:
            raise ValueError(f"Plate.diameter must be > 0 mm, got {self.diameter!r}")
        if not 0 <= self.edge_radius < 0.5 * self.diameter:
            raise ValueError(f"Plate.edge_radius must be in [0, diameter / 2) mm, got {self.edge_radius!r}")
        super().__post_init__()


@dataclass(frozen=True, kw_only=True)
class Floor(_RigidSupport):
    """Fixed rigid floor ``z = min plantar z + overlap`` (normal ``+z``); keyword fields
    of :class:`_RigidSupport` and:

    Parameters
    ----------
    approach : "travel" or "force"
        How a free midfoot (joint chain) starts the first step on the floor:
        ``"travel"`` (default) lowers it by prescribed vertical travel in a few probes,
        each sized from the tangent where the last ended, until half the vertical GRF is
        carried (the step's other ramps follow the carried share), then applies the rest
        as force (:mod:`footfe.solve.approach`); ``"force"`` ramps the GRF from zero in
        the step's increments (the path before: the same converged state without
        friction, within the increment-path spread with it; docs/solve.md).
    """

    approach: str = "travel"
    name: str = "floor"

    def __post_init__(self):
        if self.approach not in ("travel", "force"):
            raise ValueError(f"Floor.approach must be 'travel' or 'force', got {self.approach!r}")
        super().__post_init__()


@dataclass(frozen=True)
class Cast:
    """Fixed rigid dorsal cast: the upward-facing dorsal skin (facet normal z-component
    above ``min_normal_z``) offset by ``offset`` mm outwards and smoothed by
    ``smoothing`` Taubin passes; frictionless by default. ``small_sliding`` (default):
    each dorsal node meets the cast's tangent plane at its reference closest point
    (:class:`footfe.solve.items.RigidSurfaceContact`); False projects onto the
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
    penalty : float
        Penalty factor times the mean nodal stiffness of the tissue over the mat (as
        :class:`Floor`).
    elastic_slip : "auto", float (mm) or None
        Allowable elastic slip of sticking skin nodes: the tangential penalty is
        proportional to the normal force, as :class:`Floor`'s; "auto" = 5 % of the mean
        plantar element edge. None: a constant tangential penalty (the normal one),
        whose stick/slip cycling stalls Newton on the phantom (docs/model.md).
    pad : MetatarsalPad or None, a dome on the top proximal to the metatarsal heads
    plug : SoftPlug or None, a softer region under one metatarsal head
    contour : TotalContact or None, the top shaped to the unloaded plantar surface
        (a total-contact insole); see :mod:`footfe.model.interventions`
    approach : "force" or "travel"
        How a free midfoot starts the first step on the mat: ``"force"`` (default) ramps
        the GRF from zero in the step's increments; ``"travel"`` (opt-in) prescribes its
        vertical travel for one probe increment (sized so that the linearized start
        carries half the load, at most a quarter of the mat's thickness), then applies
        the rest of the GRF as force (:mod:`footfe.solve.approach`, as
        :class:`Plate`'s), with the Job's ``FOAM_MAT_TRAVEL_OPTIONS``: on the phantom
        a third to a half of the Newton iterations, but on the small test foot at 60 N
        it failed, and with friction it ends in a different state (peak nodal mat
        pressure 23-38 % lower on the 4 mm phantom; docs/model.md).
    border_rule : bool
        True (the default since session 10): a skin node is kept off the mat only past the
        mat's border, not where its closest point lies on an inner edge of the faceted top
        (a node over or under a fold), which left nodes sunk into the mat unresisted
        (docs/solve.md, "session 9: mat contact selection"). False: session 9's rule.
    reselect : bool
        Opt-in (implies ``border_rule``): before an increment is accepted the contact
        re-chooses each node's mat triangle and whether it may touch at the converged
        state; Newton goes on in the same increment where that changes a force
        (:meth:`footfe.solve.items.NodeToSurfaceContact.reselect`). Not the default: the
        small test foot at 60 N on the corrected set then failed at 0.6-0.67 of the load,
        where the foam was still stable, so the failure could not be explained
        (docs/solve.md, "Session 10: the mat's defaults and the step cap").
    name : str
    """

    thickness: float = 12.7
    material: object = "poron"
    friction: float = 0.5
    margin: float = 8.0
    element_size: float | None = None
    layers: int = 4
    penalty: float = 10.0
    elastic_slip: float | str | None = "auto"
    name: str = "mat"
    pad: MetatarsalPad | None = None
    plug: SoftPlug | None = None
    contour: TotalContact | None = None
    approach: str = "force"
    reselect: bool = False
    border_rule: bool = True

    def __post_init__(self):
        if self.approach not in ("travel", "force"):
            raise ValueError(f"FoamMat.approach must be 'travel' or 'force', got {self.approach!r}")
        for field_name, kind in (("pad", MetatarsalPad), ("plug", SoftPlug), ("contour", TotalContact)):
            value = getattr(self, field_name)
            if value is not None and not isinstance(value, kind):
                raise ValueError(f"FoamMat.{field_name} must be a {kind.__name__} or None, got {value!r}")
        if not self.thickness > 0:
            raise ValueError(f"FoamMat.thickness must be > 0 mm, got {self.thickness!r}")
        if int(self.layers) < 1:
            raise ValueError("FoamMat.layers must be >= 1")
        _check_friction("FoamMat", self.friction)
        _check_elastic_slip("FoamMat", self.elastic_slip)

    @property
    def is_flat(self) -> bool:
        """True for the plain flat slab (no pad, plug or contour)."""
        return self.pad is None and self.plug is None and self.contour is None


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
        Adaptive increments (:class:`footfe.solve.RampStep`): easy increments double the next.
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

    def __post_init__(self):
        where = f"load step {self.name!r}"
        if not isinstance(self.name, str) or not self.name:
            raise ValueError("a load step needs a non-empty name")
        if self.plate_force is not None and not (np.isfinite(self.plate_force) and self.plate_force > 0):
            raise ValueError(f"{where}: the plate force must be a positive number of N, got {self.plate_force!r}")
        if self.plate_travel is not None and not np.isfinite(self.plate_travel):
            raise ValueError(f"{where}: the plate travel must be a finite number of mm, got {self.plate_travel!r}")
        if self.grf is not None:
            g = np.asarray(self.grf, dtype=float)
            if g.shape != (3,) or not np.all(np.isfinite(g)) or not g[2] > 0:
                raise ValueError(f"{where}: the GRF must be (medio-lateral, antero-posterior, vertical > 0) in N, "
                                 f"got {self.grf!r}")
            self.grf = tuple(float(v) for v in g)
        for name, a in self.joint_angles.items():
            if not JOINT_NAME.match(str(name)):
                raise ValueError(f"{where}: unknown joint {name!r}; joints are TMT1..TMT5 and MTP1..MTP5")
            if not (np.isfinite(a) and abs(a) < np.pi / 2):
                raise ValueError(f"{where}: joint angle {name} must be a finite angle below 90 degrees in rad, got {a!r}")
        for name, m in self.joint_moments.items():
            if not JOINT_NAME.match(str(name)):
                raise ValueError(f"{where}: unknown joint {name!r}; joints are TMT1..TMT5 and MTP1..MTP5")
            if not np.isfinite(m):
                raise ValueError(f"{where}: joint moment {name} must be a finite number of N mm, got {m!r}")
        for b, pose in self.bone_poses.items():
            if not isinstance(pose, BonePose):
                raise ValueError(f"{where}: the pose of {b!r} must be a BonePose, got {pose!r}")
        if isinstance(self.increments, bool) or int(self.increments) != self.increments or self.increments < 1:
            raise ValueError(f"{where}: increments must be a whole number >= 1, got {self.increments!r}")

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
    moment_controlled : joints whose moment (not angle) is prescribed, or ``"all"``:
        every joint of the chain (those a coarse mesh leaves out included), e.g. all
        joints free at zero moment (:func:`footfe.studies.scenarios.mri_experiment_model`
        with ``bones="free"``); test a joint with :meth:`moment_controls`
    rigid_bones : "auto", "eliminate" or "penalty" (``bones="joints"``): how the bones'
        nodes follow the joint chain -- exactly, by master-slave elimination
        (:class:`footfe.solve.reduction.RigidElimination`: rigid to round-off, a smaller
        system, no penalty in the conditioning), or by the penalty ``bone_penalty``
        (measured against each other in docs/model.md). "auto" (the default, resolved by
        :meth:`rigid_method`): elimination, on a :class:`FoamMat` too since session 10
        (the penalty chain had been kept there for a small test foot at a load past the
        foam's stability limit; docs/model.md, "Session 10: the mat's defaults")
    bone_penalty : rigid-bone penalty factor times the mean nodal stiffness of the bone
        nodes with the compile-time materials (then fixed; bone rigidity it gives is
        measured in docs/model.md); used with ``rigid_bones="penalty"`` only
    steps : list of LoadStep
    solver : dict
        Solver options of this model (FEBio's ``<Control>``), passed to
        :class:`footfe.solve.Solver` by :class:`footfe.analysis.Job` unless the job
        overrides them, e.g. ``{"precision": "single"}``.
    """

    mesh: object
    materials: dict
    contacts: list = field(default_factory=list)
    midfoot: str = "fixed"
    bones: str = "poses"
    moment_controlled: tuple | str = ()
    bone_penalty: float = 1e7
    steps: list = field(default_factory=list)
    solver: dict = field(default_factory=dict)
    rigid_bones: str = "auto"

    def __post_init__(self):
        if self.midfoot not in ("fixed", "free"):
            raise ValueError(f"Model.midfoot must be 'fixed' or 'free', got {self.midfoot!r}")
        if self.bones not in ("poses", "joints"):
            raise ValueError(f"Model.bones must be 'poses' or 'joints', got {self.bones!r}")
        if self.rigid_bones not in ("auto", "eliminate", "penalty"):
            raise ValueError(f"Model.rigid_bones must be 'auto', 'eliminate' or 'penalty', got {self.rigid_bones!r}")
        if isinstance(self.moment_controlled, str) and self.moment_controlled != "all":
            raise ValueError(f"Model.moment_controlled must be joint names or 'all', got {self.moment_controlled!r}")
        for j in () if self.moment_controlled == "all" else self.moment_controlled:
            if not JOINT_NAME.match(str(j)):
                raise ValueError(f"moment-controlled joint {j!r} is not a joint; joints are TMT1..TMT5 and MTP1..MTP5")
        if not (np.isfinite(self.bone_penalty) and self.bone_penalty > 0):
            raise ValueError(f"Model.bone_penalty must be > 0, got {self.bone_penalty!r}")
        names = [c.name for c in self.contacts]
        if len(set(names)) != len(names):
            raise ValueError(f"contact names must be unique, got {names}")
        for c in self.contacts:
            if not isinstance(c, (Plate, Floor, Cast, FoamMat)):
                raise ValueError(f"unknown contact {c!r}; expected Plate, Floor, Cast or FoamMat")

    def moment_controls(self, joint: str) -> bool:
        """True if the moment (not the angle) of ``joint`` is prescribed.

        >>> Model(mesh=None, materials={}, bones="joints", moment_controlled="all").moment_controls("MTP3")
        True
        """
        return self.moment_controlled == "all" or joint in self.moment_controlled

    def rigid_method(self) -> str:
        """How the joint chain's bones are held: ``rigid_bones`` resolved ("auto":
        elimination, on a foam mat too).

        >>> Model(mesh=None, materials={}).rigid_method(), Model(mesh=None, materials={}, contacts=[FoamMat()]).rigid_method()
        ('eliminate', 'eliminate')
        """
        return "eliminate" if self.rigid_bones == "auto" else self.rigid_bones

    def support(self):
        """The contact that carries the foot: its one :class:`Plate`, :class:`Floor` or
        :class:`FoamMat` (a :class:`Cast` holds the dorsum, it does not carry the load)."""
        under = [c for c in self.contacts if isinstance(c, (Plate, Floor, FoamMat))]
        if len(under) != 1:
            raise ValueError(f"the model needs exactly one plate, floor or mat under the foot, "
                             f"got {[c.name for c in under]}")
        return under[0]


def lateral_y(mesh) -> float:
    """+1.0 if lateral is ``+y`` in ``mesh`` (a left foot), -1.0 if it is ``-y`` (a right
    foot, footfe's default), from the MTH1 and MTH5 landmarks; -1.0 without them."""
    lm = getattr(mesh, "landmarks", {}) or {}
    if "MTH1_centre" in lm and "MTH5_centre" in lm:
        dy = float(lm["MTH5_centre"][1] - lm["MTH1_centre"][1])
        if dy != 0:
            return 1.0 if dy > 0 else -1.0
    return -1.0
