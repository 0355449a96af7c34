"""The twin experiment of the identification on the phantom (mm, N, MPa, s).

Truth: the study's final material set (Table 4.1: skin 232.5 kPa / 21.64, fat 0.73 kPa /
17.97, muscle 167.6 kPa / 25.65; the presets of :mod:`footfe.materials`). The MRI
scenario is solved with the truth, the bones at rest (``bones="poses"``, identity poses)
or, with ``bones="free"``, on the joint chain at zero joint moments so that they turn as a
real foot's would and the foot is pressed into the cast (``mri_experiment_model(...,
bones="free")``; the truth's bone poses are then :func:`solved_poses`). The phantom's images are warped by
those displacements to every load level (:func:`footfe.phantom.images.loaded_images`),
the bone poses are registered from the warped label images as footfe would from real
scans (:func:`footfe.inverse.scenario_poses`; never taken from the truth), and the
scenario with those poses becomes the forward model of the identification. The objective reads the recoloured images;
nodes only in toe cells are left out (as in the study).

The images are made so that the truth is the objective's minimum up to interpolation
(measured in docs/inverse.md, "Why E(truth) was not ~0"):

* the field of view reaches ``FOV_MARGIN_MM`` beyond the phantom on every side. The
  phantom's own grid ends at the sole (z = 0): the unloaded image then has no air below
  the plantar skin, its nodes read the clamped edge value (skin), and once the plate
  lifts the sole the loaded image shows air there, a residual the truth cannot remove.
  A scanner's field of view holds air around the foot.
* the loaded images are made with the thin-plate spline through the truth's nodal
  displacements (:meth:`footfe.imaging.warp.DisplacementField.smooth_series_from_nodes`).
  The objective reads the images at the nodes only, and there the finite-element
  interpolation has kinks (its gradient jumps across every element face): a kinked
  field is resampled badly exactly where it is read (a 1 mm grid copy of it is 0.2-0.3
  mm off at nodes next to stiff / soft interfaces; inverting it exactly, with
  :class:`footfe.imaging.warp.MeshDeformation`, still leaves the trilinear sampling
  across the kink biased). A tissue's deformation has no kinks; the spline has the
  truth's nodal values and none.
* with ``bones="free"`` the spline also passes through points inside every imaged bone
  (a lattice of ``BONE_SAMPLE_MM``, clear of the tissue nodes by ``BONE_CLEARANCE_MM``)
  moved by that bone's solved pose (:func:`rigid_bone_samples`): a bone is rigid in a
  scan, and the spline through the nodes alone bends the imaged bone wherever the mesh's
  bone (a few hexahedra at 8 mm) is not the imaged one, so registration would read a
  bent bone (measured in docs/inverse.md).
* the recoloured image is smoothed by a Gaussian of ``SMOOTH_MM`` before it is warped:
  Eq. 3.3 assumes each tissue point carries its intensity, and a sampled image can carry
  that only if the intensity is smooth on the voxel scale (an MRI is band-limited by its
  point spread); a painted segmentation's step edges, resampled twice (warp, then the
  objective's trilinear sampling), move by a fraction of a voxel, as much as the
  displacements themselves at the twin's loads.

The identification space widens the study's bounds (mu 0.001-0.050 MPa, alpha 1-15),
which the study's own result lies outside: here mu 1e-4-1 MPa, alpha 1-30, the study's
penalty multipliers and finite-difference steps kept.

Example
-------
>>> twin_space(("fat",)).names, twin_space(("fat",)).upper
(('fat.mu', 'fat.alpha'), (1.0, 30.0))
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..inverse import (ForwardModel, IntensityObjective, ParameterSpace, objective_image, scenario_poses,
                       toe_node_mask)
from ..inverse.registration import joint_centre
from ..inverse.study_optimiser import STUDY_TISSUES
from ..model.kinematics import fit_rigid
from ..model.spec import BonePose
from .scenarios import STUDY_LOADS_N, default_materials, default_mesh, mri_experiment_model

__all__ = ["TWIN_MU_BOUNDS", "TWIN_ALPHA_BOUNDS", "FOV_MARGIN_MM", "SMOOTH_MM", "Twin", "twin_space", "truth_vector",
           "twin_images", "phantom_twin", "solved_poses", "rigid_bone_samples", "compression_curves"]

#: Bounds of the twin's parameter space: mu (MPa), alpha.
TWIN_MU_BOUNDS, TWIN_ALPHA_BOUNDS = (1e-4, 1.0), (1.0, 30.0)
#: Air around the phantom in the twin's field of view (mm), and the Gaussian sigma (mm) of
#: its objective image (module docstring).
FOV_MARGIN_MM, SMOOTH_MM = 5.0, 1.0
#: Lattice (mm) of the rigid points inside each imaged bone, and their least distance (mm)
#: from a tissue node (module docstring).
BONE_SAMPLE_MM, BONE_CLEARANCE_MM = 2.0, 1.5


def twin_space(tissues=STUDY_TISSUES) -> ParameterSpace:
    """``t.mu, t.alpha`` per tissue with the widened bounds (module docstring)."""
    return ParameterSpace.ogden(tissues, mu_bounds=TWIN_MU_BOUNDS, alpha_bounds=TWIN_ALPHA_BOUNDS)


def truth_vector(space: ParameterSpace) -> np.ndarray:
    """The study's final set (the material presets) in ``space`` order."""
    mats = default_materials()
    return space.vector({t: (float(mats[t].mu[0]), float(mats[t].alpha[0])) for t in space.tissues})


@dataclass
class Twin:
    """A built twin experiment: what :func:`footfe.inverse.identify` needs, plus the truth."""

    forward: ForwardModel
    objective: IntensityObjective
    space: ParameterSpace
    truth: np.ndarray
    mesh: object
    poses: list
    truth_wall_s: float
    truth_poses: list | None = None  # bones="free": the truth run's own poses (solved_poses), for checks only
    truth_u: list | None = None  # the truth run's nodal displacements (mm) per level, for checks only


def solved_poses(mesh, bone_nodes: dict, displacements) -> list[dict[str, BonePose]]:
    """The rigid pose of every bone in a solved run, one ``{bone: BonePose}`` per level,
    each fitted (:func:`footfe.model.kinematics.fit_rigid`) to the displacements (mm) of
    the bone's nodes and expressed about its joint centre, as the registration's poses are
    (:func:`footfe.inverse.registration.joint_centre`).

    Parameters
    ----------
    mesh : FootMesh of the run (points and landmarks)
    bone_nodes : dict bone -> node indices (e.g. ``Problem.bone_nodes``); bones with fewer
        than 3 nodes are left out
    displacements : sequence of (n_points, 3) arrays, mm, one per level
    """
    X = np.asarray(mesh.points, dtype=float)
    out = []
    for u in displacements:
        u = np.asarray(u, dtype=float)
        level = {}
        for b, nodes in bone_nodes.items():
            nodes = np.asarray(nodes, dtype=np.int64)
            if len(nodes) < 3:
                continue
            c = joint_centre(b, mesh.landmarks)
            r, t = fit_rigid(X[nodes], X[nodes] + u[nodes], centre=c)
            level[b] = BonePose(tuple(r.tolist()), tuple(t.tolist()), tuple(c.tolist()))
        out.append(level)
    return out


def rigid_bone_samples(labels, mesh, displacements, poses, spacing: float = BONE_SAMPLE_MM,
                       clearance: float = BONE_CLEARANCE_MM):
    """Points (mm) for the twin's spline: the mesh's nodes and a lattice of ``spacing`` mm
    inside every bone of ``poses`` in the unloaded ``labels`` (an Image), without the
    lattice points closer than ``clearance`` mm to a node that is not a bone node; with
    their displacements per level, the nodes' own and the bone's rigid pose at the lattice.

    Returns ``(points (m, 3), [displacements (m, 3) per level])``.
    """
    from scipy.spatial import cKDTree

    from ..analysis.geometry import foot_nodes
    from ..anatomy import LabelTable
    from ..model.kinematics import rigid_displacements

    table = LabelTable.default()
    X = np.asarray(mesh.points, dtype=float)
    tissue = cKDTree(X[~foot_nodes(mesh).is_bone])
    arr = np.asarray(labels.array)
    step = np.maximum(1, np.round(float(spacing) / np.asarray(labels.spacing)).astype(int))
    samples = {}
    for b in sorted({b for level in poses for b in level}):
        ijk = np.argwhere(arr == table.label_of_bone(b))
        ijk = ijk[np.all(ijk % step == 0, axis=1)]
        P = labels.index_to_physical(ijk) if len(ijk) else np.zeros((0, 3))
        if len(P):
            P = P[tissue.query(P)[0] >= clearance]
        samples[b] = P
    points = np.vstack([X, *samples.values()])
    out = []
    for u, level in zip(displacements, poses):
        parts = [np.asarray(u, dtype=float)[: len(X)]]
        for b, P in samples.items():
            pose = level.get(b)
            parts.append(np.zeros_like(P) if pose is None else
                         rigid_displacements(P, pose.rotation, pose.centre, pose.translation))
        out.append(np.vstack(parts))
    return points, out


def twin_images(spacing: float = 1.0, fov_margin: float = FOV_MARGIN_MM, smooth_mm: float = SMOOTH_MM) -> dict:
    """The phantom's unloaded labels and objective image (``{"labels", "recoloured"}``) at
    ``spacing`` mm in a field of view ``fov_margin`` mm larger than the phantom on every
    side; the recoloured image smoothed by a Gaussian of ``smooth_mm`` (sigma, mm; 0 =
    the bare piecewise-constant image). See the module docstring for why."""
    from scipy import ndimage

    from ..phantom import Forefoot
    from ..phantom.images import phantom_images

    foot = Forefoot()
    box = foot.bounds() + np.array([[-1.0], [1.0]]) * float(fov_margin)
    images = phantom_images(foot, spacing=(spacing,) * 3, subvoxel=min(0.5, spacing), bounds=box)
    rec = images["recoloured"]
    if smooth_mm > 0:
        rec = rec.with_array(ndimage.gaussian_filter(np.asarray(rec.array, float),
                                                     float(smooth_mm) / np.asarray(rec.spacing), mode="nearest"))
    return {"labels": images["labels"], "recoloured": rec}


def phantom_twin(element_size: float = 4.0, loads_N=STUDY_LOADS_N, tissues=STUDY_TISSUES, spacing: float = 1.0,
                 options: dict | None = None, log=None, mesh=None, fov_margin: float = FOV_MARGIN_MM,
                 smooth_mm: float = SMOOTH_MM, field_spacing: float = 2.0, bones: str = "poses") -> Twin:
    """Build the twin experiment (module docstring) on the phantom meshed at ``element_size``
    mm (or on ``mesh``, a :class:`~footfe.mesh.FootMesh` of the phantom), images at
    ``spacing`` mm (:func:`twin_images`), the deformation on a grid of ``field_spacing`` mm;
    ``log(text)`` gets progress lines. ``bones``: the truth run's bones, ``"poses"`` (at
    rest, the default) or ``"free"`` (on the joint chain, module docstring); either way the
    forward model prescribes the poses registered from the images. Raises ``ValueError``
    if the truth does not solve."""
    import time

    from ..analysis import compile
    from ..phantom.images import loaded_images

    say = log or (lambda text: None)
    space = twin_space(tissues)
    truth = truth_vector(space)
    mesh = default_mesh(element_size=element_size) if mesh is None else mesh
    say(f"mesh: {len(mesh.points)} nodes, {len(mesh.cells)} cells")
    images = twin_images(spacing, fov_margin, smooth_mm)
    n = len(mesh.points)
    problem = compile(mri_experiment_model(mesh, loads_N, bones=bones))
    t0 = time.perf_counter()
    sol = ForwardModel(problem, list(space.names), sensitivities=False, warm_start=False,
                       options=options).solve(truth)
    if not sol.ok:
        raise ValueError(f"the twin's truth does not solve: {sol.reason}")
    wall = time.perf_counter() - t0
    say(f"truth solved in {wall:.1f} s ({sum(sol.iterations)} Newton iterations)")
    truth_poses = None
    if bones == "free":
        from ..analysis.geometry import foot_nodes

        # a bone with no node of its own at this mesh size moves with its neighbour: its
        # mesh nodes give that pose (the posed forward model poses every mesh bone)
        every = foot_nodes(mesh).bone_nodes
        own = {b: problem.bone_nodes.get(b, ()) for b in every}
        truth_poses = solved_poses(mesh, {b: nodes if len(nodes) >= 3 else every[b] for b, nodes in own.items()},
                                   [u[:n] for u in sol.u])
    us = [u[:n] for u in sol.u]
    where, moved = (mesh, us) if truth_poses is None else rigid_bone_samples(images["labels"], mesh, us, truth_poses)
    loaded = loaded_images(images, where, moved, spacing=field_spacing, margin=6.0, smooth=True)
    poses = scenario_poses(images["labels"], [lv["labels"] for lv in loaded], mesh.landmarks,
                           bones=sorted(set(np.unique(mesh.bone).tolist()) - {""}))
    say("bone poses registered from the warped label images")
    forward = ForwardModel(compile(mri_experiment_model(mesh, loads_N, bone_poses=poses)), list(space.names),
                           options=options)
    objective = IntensityObjective(objective_image(images), mesh.points, [objective_image(lv) for lv in loaded],
                                   exclude=toe_node_mask(mesh))
    return Twin(forward, objective, space, truth, mesh, poses, wall, truth_poses, us)


def compression_curves(path, result, space: ParameterSpace, truth=None):
    """Fig. 3.7-style PNG at ``path``: uniaxial compression curves of the identified
    materials of ``result`` (an :class:`~footfe.inverse.IdentificationResult`), the truth
    (when given) and the start sets used."""
    import dataclasses

    from ..inverse.study_optimiser import STARTS as START_SETS
    from ..materials import get
    from ..materials.curves import plot_compression_curves

    best = space.as_dict(result.best.p)
    mats = [dataclasses.replace(get(t), mu=(mu,), alpha=(a,), name=f"{t} identified") for t, (mu, a) in best.items()]
    if truth is not None:
        mats += [dataclasses.replace(get(t), name=f"{t} truth") for t in space.tissues]
    used = {s.start for s in result.starts}
    for name, (mu, a) in START_SETS.items():
        if name in used:
            mats.append(dataclasses.replace(get("toe"), mu=(mu,), alpha=(a,), name=f"start {name}"))
    return plot_compression_curves(mats, path, log=True, title="identified materials vs start sets (Fig. 3.7 style)")
