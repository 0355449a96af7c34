"""The study's two loading scenarios on the forefoot model (units mm, N, MPa, rad).

* :func:`mri_experiment` -- scenario A, the MRI loading experiment: the foot between
  the fixed dorsal cast and the force-controlled circular plate (114.3 mm), four load
  levels (75, 150, 225, 300 N), midfoot fixed, every bone's pose prescribed per level
  (identity by default, e.g. poses registered from the loaded images otherwise), or with
  ``bones="free"`` the bones on the gait instant's TMT / MTP joints hung on the clamped
  midfoot point at zero joint moment, so they find their equilibrium and the plate presses
  the foot into the cast (the twin experiment's truth run).
* :func:`gait_instant` -- scenario B, one instant of gait: the midfoot reference point
  free to translate and loaded by the GRF (485 N vertical, 13 N antero-posterior, 11 N
  medio-lateral), metatarsals on TMT revolute joints and phalanx groups on MTP joints
  with prescribed angles (or moments), on the rigid floor (barefoot) or on a foam mat.

Both run on the default phantom mesh when no mesh is given, write a VTU per load level,
``summary.json`` and ``results.npz`` when ``out_dir`` is given, and return a
:class:`footfe.analysis.RunResult` with every step's stress and contact fields. Every
argument is checked before the phantom is meshed.

Example
-------
>>> from footfe.studies.scenarios import gait_instant_model
>>> m = gait_instant_model(mesh=None, build_mesh=False)
>>> m.midfoot, m.bones, m.steps[0].grf
('free', 'joints', (11.0, 13.0, 485.0))
"""

from __future__ import annotations

from ..analysis import RunResult, run
from ..model.spec import STUDY_GRF_N, BonePose, Cast, Floor, FoamMat, LoadStep, Model, Plate

__all__ = [
    "STUDY_LOADS_N",
    "default_mesh",
    "default_materials",
    "mri_experiment",
    "mri_experiment_model",
    "gait_instant",
    "gait_instant_model",
]

#: Plate loads of the MRI experiment, N.
STUDY_LOADS_N = (75.0, 150.0, 225.0, 300.0)


def default_materials() -> dict:
    """The study's tissue presets: skin, fat, muscle, toe (Ogden) and rigid bone."""
    from ..materials import get

    return {t: get(t) for t in ("skin", "fat", "muscle", "toe", "bone")}


def default_mesh(element_size: float | None = None, n_cells: int = 26_000, spacing: float = 0.5):
    """The default phantom forefoot meshed with about ``n_cells`` hexahedra (or with the
    given ``element_size`` in mm); labels rasterised at ``spacing`` mm."""
    from ..mesh import element_size_for, from_labels
    from ..phantom import Forefoot

    foot = Forefoot()
    labels = foot.rasterize(spacing=(spacing, spacing, spacing))
    h = element_size if element_size is not None else element_size_for(labels, None, n_cells)
    return from_labels(labels, None, h, landmarks=foot.landmarks())


def _mesh(mesh):
    return default_mesh() if mesh is None else mesh


def mri_experiment_model(mesh=None, loads_N=STUDY_LOADS_N, bone_poses=None, plate: Plate | None = None,
                         cast: Cast | None = None, materials=None, increments: int = 8, build_mesh: bool = True,
                         later_increments: int = 1, bones: str = "poses") -> Model:
    """The :class:`Model` of scenario A (see :func:`mri_experiment`)."""
    if bones not in ("poses", "free"):
        raise ValueError(f"bones must be 'poses' (prescribed) or 'free' (on the joint chain), got {bones!r}")
    if bones == "free" and bone_poses is not None:
        raise ValueError("bone_poses are prescribed poses; with bones='free' the bones find their own")
    try:
        loads = [float(f) for f in loads_N]
    except (TypeError, ValueError):
        raise ValueError(f"loads_N must be positive forces in N, got {loads_N!r}") from None
    if not loads or any(not f > 0 for f in loads):
        raise ValueError(f"loads_N must be positive forces in N, got {loads_N!r}")
    if bone_poses is not None and len(bone_poses) != len(loads):
        raise ValueError(f"bone_poses needs one dict per load level ({len(loads)}), got {len(bone_poses)}")
    steps = []
    for i, f in enumerate(loads):
        poses = {} if bone_poses is None else {b: (p if isinstance(p, BonePose) else BonePose(*p))
                                                for b, p in bone_poses[i].items()}
        # the first level establishes contact (small first increments); the others
        # start as one increment; all adapt (cutback, growth after easy increments)
        steps.append(LoadStep(f"{f:g}N", plate_force=f, bone_poses=poses,
                              increments=increments if i == 0 else later_increments, grow=True))
    contacts = [plate or Plate(), cast or Cast()]
    if bones == "free":
        # the gait instant's chain hung on the clamped midfoot point, every joint at zero
        # moment: the bones turn until plate, cast and tissue balance (docs/model.md). The
        # penalty is for rigid_bones="penalty" only (the default eliminates the bones): a free
        # joint angle's stiffness is the tissue's, left over from the bone penalty's; at
        # 1e7 Newton stalls (small foot) or crawls (phantom), 1e4 keeps bones rigid to ~1e-6
        # of their strain and the angles equal to 1e5's to 2e-7 rad.
        return Model(mesh=_mesh(mesh) if build_mesh else mesh, materials=materials or default_materials(),
                     contacts=contacts, midfoot="fixed", bones="joints", moment_controlled="all", steps=steps,
                     bone_penalty=1e4)
    return Model(
        mesh=_mesh(mesh) if build_mesh else mesh,
        materials=materials or default_materials(),
        contacts=contacts,
        midfoot="fixed",
        bones="poses",
        steps=steps,  # single-precision factors: the Job's default (analysis.job.default_precision)
    )


def mri_experiment(mesh=None, loads_N=STUDY_LOADS_N, bone_poses=None, plate: Plate | None = None,
                   cast: Cast | None = None, materials=None, increments: int = 8, out_dir=None,
                   verbose: bool = False, later_increments: int = 1, bones: str = "poses",
                   **solver_kwargs) -> RunResult:
    """Scenario A: the foot between the fixed dorsal cast and the force-controlled plate.

    Parameters
    ----------
    mesh : FootMesh or None (default phantom, ~26k hexahedra)
    loads_N : plate forces (N), one load level each
    bone_poses : None (identity) or one ``{bone: BonePose or (rotation, translation)}``
        per level; rotations (rad vectors) about the bone's joint centre
    plate, cast : :class:`Plate` / :class:`Cast` specs (defaults: the study's)
    materials : dict tissue -> Material or preset name (default the study's)
    increments : 1 / size of the first increment of the first level (contact forms)
    later_increments : the same for the later levels; every level adapts its increments
        (cutback on failure, doubling after an increment of <= 8 Newton iterations)
    out_dir : folder for ``step_<i>_<load>.vtu`` and ``summary.json``
    bones : "poses" (prescribed by ``bone_poses``, the study's way) or "free" (every TMT /
        MTP joint at zero moment, the midfoot point clamped; no ``bone_poses``): the bones
        turn until plate, cast and tissue balance; the summaries then carry the joint
        angles (rad) and moments (N mm)
    """
    model = mri_experiment_model(mesh, loads_N, bone_poses, plate, cast, materials, increments,
                                 later_increments=later_increments, bones=bones)
    return run(model, out_dir=out_dir, prefix="mri", verbose=verbose, **solver_kwargs)


def gait_instant_model(mesh=None, grf_N=STUDY_GRF_N, joint_angles=None, joint_moments=None, mat=None,
                       floor: Floor | None = None, materials=None, increments: int = 5,
                       build_mesh: bool = True) -> Model:
    """The :class:`Model` of scenario B (see :func:`gait_instant`)."""
    try:
        grf = tuple(float(g) for g in grf_N)
    except (TypeError, ValueError):
        grf = ()
    if len(grf) != 3 or not grf[2] > 0:
        raise ValueError(f"grf_N must be (medio-lateral, antero-posterior, vertical > 0) in N, got {grf_N!r}")
    if mat is not None and not isinstance(mat, FoamMat):
        raise ValueError(f"mat must be None or a FoamMat, got {mat!r}")
    contacts = [mat] if mat is not None else [floor or Floor()]
    moments = dict(joint_moments or {})
    step = LoadStep("gait_instant", grf=grf, joint_angles=dict(joint_angles or {}), joint_moments=moments,
                    increments=increments, grow=True)
    return Model(
        mesh=_mesh(mesh) if build_mesh else mesh,
        materials=materials or default_materials(),
        contacts=contacts,
        midfoot="free",
        bones="joints",
        moment_controlled=tuple(moments),
        steps=[step],  # on a mat the Job caps Newton steps (analysis.job.FOAM_MAT_OPTIONS)
    )


def gait_instant(mesh=None, grf_N=STUDY_GRF_N, joint_angles=None, joint_moments=None, mat=None,
                 floor: Floor | None = None, materials=None, increments: int = 5, out_dir=None,
                 verbose: bool = False, **solver_kwargs) -> RunResult:
    """Scenario B: one gait instant on the floor (``mat=None``) or on a :class:`FoamMat`.

    Parameters
    ----------
    grf_N : (medio-lateral, antero-posterior, vertical) GRF in N (study: 11, 13, 485)
    joint_angles : {joint: rad}, e.g. ``{"MTP1": 0.35}``; unlisted angle-controlled
        joints stay at 0 (``TMT1..5``, ``MTP1..5``; positive = dorsiflexion)
    joint_moments : {joint: N mm} for moment-controlled joints (their angle is free)
    mat : None (barefoot on the rigid floor) or FoamMat(...)
    increments : 1 / size of the first increment; increments adapt (cutback, doubling
        after an increment of <= 8 Newton iterations)
    """
    model = gait_instant_model(mesh, grf_N, joint_angles, joint_moments, mat, floor, materials, increments)
    return run(model, out_dir=out_dir, prefix="gait", verbose=verbose, **solver_kwargs)
