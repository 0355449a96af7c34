"""The twin experiment of the identification on the phantom (mm, N, MPa, s).

Truth: the study's final material set (Table 4.1: skin 232.5 kPa / 21.64, fat 0.73 kPa /
17.97, muscle 167.6 kPa / 25.65; the presets of :mod:`footfe.materials`). The MRI
scenario is solved with the truth, the bones at rest (``bones="poses"``, identity poses)
or, with ``bones="free"``, on the joint chain at zero joint moments so that they turn as a
real foot's would and the foot is pressed into the cast (``mri_experiment_model(...,
bones="free")``; the truth's bone poses are then :func:`solved_poses`). The phantom's images are warped by
those displacements to every load level (cubic B-spline rendering through the spline
itself, :class:`footfe.imaging.spline_deformation.SplineDeformation`; one recipe,
:class:`TwinRender`, also simulates the experiment at an estimate: :func:`twin_method_bias`),
the bone poses are registered from the warped label images, refined on the objective
images inside each bone, as footfe would from real scans (:func:`footfe.inverse.scenario_poses`;
never taken from the truth), and the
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
* the bones move rigidly in the loaded images: besides the nodes, the spline passes
  through points inside every bone cell that move with the bone's rigid motion (fitted
  to its nodes, :func:`bone_controls`). Through the nodes alone the spline bends inside
  a bone between its nodes (at 8 mm, up to the 0.6-1.3 mm the sole below is lifted):
  the warped bone masks are then not a rigid motion of the unloaded ones and their
  registration returns poses 0.6-0.8 mm off at 225 / 300 N, a residual the truth
  cannot remove (docs/inverse.md).
* every voxel of an imaged bone moves exactly with the bone's rigid motion
  (:class:`~footfe.imaging.rigid_regions.RigidRegions`, :class:`TwinRender`): the spline is
  rigid only at the control points and bends the bone's outer millimetre with the tissue
  around it; the registration read that bend as a motion (bones at rest registered up to
  0.09 mm / 0.4 deg off, the posed forward model then up to 0.11 mm from the truth run at
  the truth; docs/inverse.md, session 8).
* with ``bones="free"`` the truth run's bones move on the joint chain (the foot pressed by
  the plate into the cast); the same rigid control points carry each bone's solved motion.
* the loaded images are rendered from the unloaded one, and the objective reads both, by
  the same cubic B-spline interpolation (``INTERPOLATION``; :class:`footfe.imaging.bspline.BSplineImage`):
  trilinear rendering and reading each err by ~h^2/8 |I''| at different places in the
  voxel. The pre-images go through the spline itself
  (:class:`~footfe.imaging.spline_deformation.SplineDeformation`) where its grid copy is off:
  next to the bones' control points it bends within the grid, and a 2 mm trilinear copy
  was up to 0.3 mm off at the sole's nodes. Both together lower E(truth) from 1.6 % to
  0.08 % of E(start) at 8 mm (docs/inverse.md, "The floor's sources"). Since session 10
  the copy is 1 mm and cubic, and the spline itself is evaluated once, at the points a
  two-grid estimate flags (docs/inverse.md, session 10): the images equal the earlier
  recipe's to ~0.015 rms of the 1000 range, and the render no longer scales with the
  spline's centres times the refined voxels times the Newton steps.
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
from ..imaging.warp import warp_image
from ..inverse.bias import MethodBias
from ..inverse.preprocess import SMOOTH_MM, rician_noise, smoothed
from ..inverse.registration import joint_centre
from ..inverse.study_optimiser import STUDY_TISSUES
from ..model.kinematics import fit_rigid, rigid_displacements
from ..model.spec import BonePose
from .scenarios import STUDY_LOADS_N, default_materials, default_mesh, mri_experiment_model

__all__ = ["TWIN_MU_BOUNDS", "TWIN_ALPHA_BOUNDS", "FOV_MARGIN_MM", "INTERPOLATION", "SMOOTH_MM", "Twin", "twin_space", "truth_vector",
           "twin_images", "bone_controls", "bone_motions", "TwinRender", "twin_method_bias", "phantom_twin",
           "solved_poses", "pose_errors", "compression_curves"]

#: Bounds of the twin's parameter space: mu (MPa), alpha.
TWIN_MU_BOUNDS, TWIN_ALPHA_BOUNDS = (1e-4, 1.0), (1.0, 30.0)
#: Air around the phantom in the twin's field of view (mm); the Gaussian sigma (mm) of its
#: objective image is :data:`footfe.inverse.preprocess.SMOOTH_MM` (module docstring).
FOV_MARGIN_MM = 5.0
#: How the twin renders its loaded images and the objective reads them: 3 = cubic B-spline
#: (module docstring; 1 = trilinear, the session-5 recipe).
INTERPOLATION = 3
#: The most mesh nodes the loaded images' spline passes through (:class:`TwinRender`): the
#: phantom up to ~10k cells keeps all of its nodes; at 26k (29k nodes) the spline gets
#: 12k of them, a 1.2 GB kernel matrix instead of 8 GB.
MAX_SPLINE_NODES = 12_000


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


def pose_errors(mesh, registered, truth) -> list[dict]:
    """How far registered bone poses lie from a run's own poses, per level: ``{"mm": largest
    node displacement error, "deg": largest rotation error, "moved_mm": largest truth
    displacement of a bone node, "bone_mm", "bone_deg": the bones where the two errors peak}``.

    Parameters
    ----------
    mesh : FootMesh (points, bones)
    registered, truth : sequences of ``{bone: BonePose}``, one per level (e.g. ``Twin.poses``
        and ``Twin.truth_poses``); bones missing from ``truth`` are left out

    Example
    -------
    >>> from footfe.analysis.geometry import foot_nodes
    >>> from footfe.model.spec import BonePose
    >>> from footfe.studies.scenarios import default_mesh
    >>> mesh = default_mesh(element_size=8.0)
    >>> b = next(iter(foot_nodes(mesh).bone_nodes))
    >>> at = dict(centre=(0.0, 0.0, 0.0))
    >>> e = pose_errors(mesh, [{b: BonePose(translation=(0.1, 0.0, 0.0), **at)}], [{b: BonePose(**at)}])
    >>> round(e[0]["mm"], 6), round(e[0]["deg"], 6)
    (0.1, 0.0)
    """
    from scipy.spatial.transform import Rotation

    from ..analysis.geometry import foot_nodes

    nodes = foot_nodes(mesh).bone_nodes
    X = np.asarray(mesh.points, dtype=float)
    out = []
    for reg, tru in zip(registered, truth):
        row = {"mm": 0.0, "deg": 0.0, "moved_mm": 0.0, "bone_mm": None, "bone_deg": None}
        for b, tp in tru.items():
            rp = reg[b]
            Xb = X[nodes[b]]
            want = rigid_displacements(Xb, tp.rotation, tp.centre, tp.translation)
            got = rigid_displacements(Xb, rp.rotation, rp.centre, rp.translation)
            mm = float(np.linalg.norm(got - want, axis=1).max())
            deg = float(np.degrees((Rotation.from_rotvec(rp.rotation) * Rotation.from_rotvec(tp.rotation).inv()).magnitude()))
            row["moved_mm"] = max(row["moved_mm"], float(np.linalg.norm(want, axis=1).max()))
            if mm >= row["mm"]:
                row["mm"], row["bone_mm"] = mm, b
            if deg >= row["deg"]:
                row["deg"], row["bone_deg"] = deg, b
        out.append(row)
    return out


def twin_images(spacing: float = 1.0, fov_margin: float = FOV_MARGIN_MM, smooth_mm: float = SMOOTH_MM,
                kind: str = "recoloured") -> dict:
    """The phantom's unloaded labels and objective image (``{"labels", kind}``) at
    ``spacing`` mm in a field of view ``fov_margin`` mm larger than the phantom on every
    side; the objective image smoothed by a Gaussian of ``smooth_mm`` (sigma, mm; 0 = as
    made). ``kind``: "recoloured" (the painted segmentation, the study's choice) or "t1"
    (the synthetic raw T1: point spread, bias field, no noise; noise is the twin's
    ``snr``). See the module docstring for why."""
    from ..inverse.preprocess import KINDS
    from ..phantom import Forefoot
    from ..phantom.images import phantom_images

    if kind not in KINDS:
        raise ValueError(f"twin_images: kind must be one of {KINDS}, got {kind!r}")
    foot = Forefoot()
    box = foot.bounds() + np.array([[-1.0], [1.0]]) * float(fov_margin)
    images = phantom_images(foot, spacing=(spacing,) * 3, subvoxel=min(0.5, spacing), bounds=box, noise=0.0)
    return {"labels": images["labels"], kind: smoothed(images[kind], smooth_mm)}


def bone_controls(mesh, displacements, per_axis: int = 2, labels=None, step_mm: float = 3.0, surface: bool = False):
    """Control points of the loaded images' spline (module docstring): the mesh's nodes
    with their displacements plus points inside every bone moving with its rigid motion,
    fitted to the nodes of the bone's rigid body at each level (the nodes the joint chain
    moves with it, :func:`footfe.analysis.geometry.chain_bones`: a node shared by two bones
    goes with the metatarsal). The points: ``per_axis^3`` in every bone
    cell (trilinear points at the centres of ``per_axis`` equal parts of each axis:
    ``xi = +/-0.5`` for 2), or, with ``labels`` (the unloaded label image), the bone's own
    voxels every ``step_mm`` (mm): a coarse mesh's bone cells do not cover the imaged
    bone, whose uncovered parts would bend with the tissue around them. With ``labels``, a
    node of the mesh's soft tissue that lies inside an imaged bone moves with that bone
    (its finite-element displacement would bend the imaged bone by up to 0.25 mm at 8 mm,
    docs/inverse.md). ``surface`` (with ``labels``): also every voxel on the bone's surface,
    so that the spline stays rigid out to it (rms 0.034 -> 0.010 mm in the bone's outer
    1 mm at 8 mm, where the registration reads the image; 5x the points).
    Returns ``(points (m, 3), [displacements (m, 3)])`` (mm).

    >>> import numpy as np
    >>> from footfe.mesh import FootMesh
    >>> cube = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1.0]])
    >>> m = FootMesh(cube * 4.0, np.arange(8)[None], tissue=np.array(["bone"]), bone=np.array(["MT2"]))
    >>> P, (U,) = bone_controls(m, [np.tile([0.0, 0.0, 0.5], (8, 1))])
    >>> P.shape, sorted(set(P[8:, 0].tolist())), bool(np.allclose(U, [0.0, 0.0, 0.5]))
    ((16, 3), [1.0, 3.0], True)
    """
    X = np.asarray(mesh.points, dtype=float)
    cells = np.asarray(mesh.cells)
    bone = np.asarray(mesh.bone).astype(str)
    t = (np.arange(per_axis) + 0.5) * 2.0 / per_axis - 1.0  # centres of per_axis equal parts of [-1, 1]
    xi = np.array(np.meshgrid(t, t, t, indexing="ij")).reshape(3, -1).T
    corners = np.array([[-1, -1, -1], [1, -1, -1], [1, 1, -1], [-1, 1, -1],
                        [-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1]], float)  # hexahedron node order
    N = np.prod(1.0 + xi[:, None, :] * corners[None, :, :], axis=2) / 8.0  # (k, 8) trilinear weights
    names, cell_nodes, _ = _bone_bodies(mesh)
    inside = {}  # soft-tissue nodes inside an imaged bone (labels only)
    if labels is None:
        inner = {b: np.einsum("kj,cjd->ckd", N, X[cells[bone == b]]).reshape(-1, 3) for b in names}
    else:
        from ..anatomy import LabelTable
        from ..imaging.sample import sample

        table, arr = LabelTable.default(), np.asarray(labels.array)
        k = np.maximum(1, np.round(float(step_mm) / np.asarray(labels.spacing)).astype(int))
        sub = arr[::k[0], ::k[1], ::k[2]]
        inner = {b: labels.index_to_physical(np.argwhere(sub == table.label_of_bone(b)) * k) for b in names}
        if surface:
            from scipy import ndimage

            off = np.zeros(arr.shape, dtype=bool)
            off[::k[0], ::k[1], ::k[2]] = True  # voxels already taken on the lattice
            for b in names:
                m = arr == table.label_of_bone(b)
                rim = np.argwhere(m & ~ndimage.binary_erosion(m) & ~off)
                inner[b] = np.concatenate([inner[b], labels.index_to_physical(rim)])
        at = sample(labels, X, order=0)
        in_any = np.zeros(len(X), dtype=bool)
        for b in names:
            in_any[cell_nodes[b]] = True
        inside = {b: np.flatnonzero((at == table.label_of_bone(b)) & ~in_any) for b in names}
    P = np.concatenate([X, *inner.values()]) if names else X
    out = []
    for u, level in zip(displacements, bone_motions(mesh, displacements)):
        u = np.array(u, dtype=float)[:len(X)]
        parts = []
        for b in names:
            r, t = level[b]
            parts.append(rigid_displacements(inner[b], r, translation=t))
            if len(inside.get(b, ())):
                u[inside[b]] = rigid_displacements(X[inside[b]], r, translation=t)
        out.append(np.concatenate([u, *parts]))
    return P, out


def _bone_bodies(mesh):
    """The mesh's bones (sorted), each bone's cell nodes, and the nodes of its rigid body
    (:func:`footfe.analysis.geometry.chain_bones`; the cell nodes where that has < 3)."""
    from ..analysis.geometry import chain_bones

    cells = np.asarray(mesh.cells)
    bone = np.asarray(mesh.bone).astype(str)
    names = sorted(set(bone.tolist()) - {""})
    cell_nodes = {b: np.unique(cells[bone == b]) for b in names}
    own = chain_bones(cell_nodes, len(mesh.points))
    body = {b: own[b] if len(own.get(b, ())) >= 3 else cell_nodes[b] for b in names}
    return names, cell_nodes, body


def bone_motions(mesh, displacements) -> list[dict]:
    """Each mesh bone's rigid motion per level, ``{bone: (rotation vector (rad),
    translation (mm))}`` about the origin (``x = R X + t``), fitted
    (:func:`~footfe.model.kinematics.fit_rigid`) to the displacements (mm) of the nodes of
    the bone's rigid body, as :func:`bone_controls` moves the bone's control points.

    >>> import numpy as np
    >>> from footfe.mesh import FootMesh
    >>> cube = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1.0]])
    >>> m = FootMesh(cube * 4.0, np.arange(8)[None], tissue=np.array(["bone"]), bone=np.array(["MT2"]))
    >>> (r, t), = bone_motions(m, [np.tile([0.0, 0.0, 0.5], (8, 1))])[0].values()
    >>> (np.round(r, 12) + 0.0).tolist(), np.round(t, 12).tolist()
    ([0.0, 0.0, 0.0], [0.0, 0.0, 0.5])
    """
    X = np.asarray(mesh.points, dtype=float)
    names, _, body = _bone_bodies(mesh)
    out = []
    for u in displacements:
        u = np.asarray(u, dtype=float)[:len(X)]
        out.append({b: fit_rigid(X[body[b]], X[body[b]] + u[body[b]]) for b in names})
    return out


@dataclass
class TwinRender:
    """The twin's one recipe for its loaded images (module docstring), used to render the
    truth (:func:`phantom_twin`) and to simulate the experiment at an estimate (the
    method's bias, :func:`twin_method_bias`): the thin-plate spline through the nodes and,
    with ``rigid_bones``, through points moving rigidly with every imaged bone
    (:func:`bone_controls`; ``bone_surface``: every surface voxel too), its pre-images
    through the spline itself (``exact``), and, with ``rigid_regions``, every voxel of an
    imaged bone moved exactly by the bone's rigid motion
    (:class:`~footfe.imaging.rigid_regions.RigidRegions`: the spline is rigid only at its
    points and bends the bone's outer millimetre with the tissue around it, which the
    registration then reads as a pose up to 0.09 mm / 0.4 deg off at rest, docs/inverse.md);
    intensities warped with interpolation ``order``, labels by nearest voxel. A mesh of more
    than ``max_nodes`` nodes gives the spline only that many of them, spread evenly
    (:func:`~footfe.imaging.thin_plate.thin`; the bones' points are all kept): the fit is a
    dense solve in its points, which at the 26k phantom's 29k nodes needs 8 GB for the matrix
    alone, and the FE displacements between 2 mm nodes are smooth on the spline's scale.

    Attributes
    ----------
    mesh : FootMesh of the twin (nodes, bones, landmarks)
    labels : Image, the unloaded label volume (mm)
    order : {1, 3}
    field_spacing : float, mm (the spline's grid copy)
    exact, rigid_bones, bone_surface, rigid_regions : bool
    max_nodes : int, the most mesh nodes the spline passes through
    inverse : {"cubic", "trilinear"}, the pre-image recipe of
        :class:`~footfe.imaging.spline_deformation.SplineDeformation`: "cubic" (session 10,
        with the 1 mm copy) inverts the copy's cubic B-spline and moves only the points where
        a two-grid estimate says the copy is off by one Newton step on the spline itself;
        "trilinear" (with ``field_spacing=2``: the session 7-9 images) iterates on the spline
        at every point where the trilinear copy is off, which at the 26k phantom's 15k
        centres did not finish in 19 CPU minutes for one level (docs/inverse.md)

    Example: (:func:`twin_method_bias` builds one from the twin's options.)
    """

    mesh: object
    labels: object
    order: int = INTERPOLATION
    field_spacing: float = 1.0
    exact: bool = True
    rigid_bones: bool = True
    bone_surface: bool = False
    rigid_regions: bool = True
    max_nodes: int = MAX_SPLINE_NODES
    inverse: str = "cubic"

    def deformations(self, displacements) -> list:
        """One deformation (for :func:`~footfe.imaging.warp.warp_image`) per level of the
        nodal displacements (mm, ``(n_nodes, 3)`` or longer: the foot's nodes first)."""
        from ..anatomy import LabelTable
        from ..imaging.rigid_regions import RigidRegions
        from ..imaging.spline_deformation import SplineDeformation
        from ..imaging.thin_plate import thin

        n = len(self.mesh.points)
        us = [np.asarray(u, dtype=float)[:n] for u in displacements]
        ctrl, ctrl_u = (bone_controls(self.mesh, us, labels=self.labels, surface=self.bone_surface)
                        if self.rigid_bones else (np.asarray(self.mesh.points, dtype=float), us))
        if n > self.max_nodes:  # the nodes come first, the bones' points after them
            keep = np.concatenate([thin(ctrl[:n], self.max_nodes), np.arange(n, len(ctrl))])
            ctrl, ctrl_u = ctrl[keep], [u[keep] for u in ctrl_u]
        fields = SplineDeformation.series(ctrl, ctrl_u, spacing=self.field_spacing, margin=6.0, exact=self.exact,
                                          inverse=self.inverse)
        if not self.rigid_regions:
            return fields
        table = LabelTable.default()
        return [RigidRegions(f, self.labels, {table.label_of_bone(b): m for b, m in level.items()})
                for f, level in zip(fields, bone_motions(self.mesh, us))]

    def images(self, images: dict, displacements) -> list[dict]:
        """``images`` (``{"labels": ..., kind: ...}``, unloaded) warped to every level."""
        return [{k: warp_image(im, f, order=0 if k == "labels" else self.order) for k, im in images.items()}
                for f in self.deformations(displacements)]

    def __call__(self, reference, displacements, points=None) -> list:
        """The loaded images of ``reference`` (an intensity image), one per level: the
        render protocol of :class:`~footfe.inverse.bias.MethodBias` (``points`` unused:
        the twin's mesh gives them)."""
        return [warp_image(reference, f, order=self.order) for f in self.deformations(displacements)]


def twin_method_bias(mesh, spacing: float = 1.0, fov_margin: float = FOV_MARGIN_MM, smooth_mm: float = SMOOTH_MM,
                     kind: str = "recoloured", field_spacing: float = 1.0, interpolation: int = INTERPOLATION,
                     exact_spline: bool = True, rigid_bones: bool = True, bone_surface: bool = False,
                     rigid_regions: bool = True, spline_inverse: str = "cubic") -> MethodBias:
    """:class:`~footfe.inverse.bias.MethodBias` of a twin built by :func:`phantom_twin` on
    ``mesh`` with the same image options (same names and defaults): the noise-free
    unloaded image (:func:`twin_images`, rebuilt: the twin keeps only its nodal values) and
    the twin's own render (:class:`TwinRender`), so that simulating the experiment at an
    estimate renders its images exactly as the truth's were (docs/inverse.md, "The
    method's own bias")."""
    images = twin_images(spacing, fov_margin, smooth_mm, kind)
    render = TwinRender(mesh, images["labels"], interpolation, field_spacing, exact_spline, rigid_bones, bone_surface,
                        rigid_regions, inverse=spline_inverse)
    return MethodBias(images[kind], render)


def phantom_twin(element_size: float = 4.0, loads_N=STUDY_LOADS_N, tissues=STUDY_TISSUES, spacing: float = 1.0,
                 options: dict | None = None, log=None, mesh=None, fov_margin: float = FOV_MARGIN_MM,
                 smooth_mm: float = SMOOTH_MM, field_spacing: float = 1.0, kind: str = "recoloured",
                 snr: float | None = None, seed: int = 0, rigid_bones: bool = True,
                 bones: str = "poses", interpolation: int = INTERPOLATION, exact_spline: bool = True,
                 bone_surface: bool = False, rigid_regions: bool = True, spline_inverse: str = "cubic") -> Twin:
    """Build the twin experiment (module docstring) on the phantom meshed at ``element_size``
    mm (or on ``mesh``, a :class:`~footfe.mesh.FootMesh` of the phantom), images at
    ``spacing`` mm (:func:`twin_images`, ``kind`` "recoloured" or raw "t1"), the
    deformation on a grid of ``field_spacing`` mm; ``log(text)`` gets progress lines.
    ``snr``: Rician noise (:func:`~footfe.inverse.rician_noise`, sigma = the image's
    largest value / snr) added to the unloaded and to every loaded objective image, each
    its own draw (``seed``, ``seed + 1``, ...), as separate scans are; the bone poses are
    still registered from the noise-free label and objective images. ``rigid_bones``: the loaded
    images' spline also passes through points moving rigidly with every bone
    (:func:`bone_controls`; False: through the nodes only, as before). ``bones``: the truth
    run's bones, ``"poses"`` (at rest, the default) or ``"free"`` (on the joint chain, module
    docstring); either way the forward model prescribes the poses registered from the
    images. ``interpolation``: how the loaded images are rendered from the unloaded one
    and how the objective reads both, 3 (cubic B-spline, the default: a bone's interior
    then also moves rigidly to the registration's 0.1 mm / 0.2 deg, where trilinear
    resampling blurs it by an amount that varies with the sub-voxel offset) or 1
    (trilinear); ``exact_spline``: pre-images through the spline itself where its grid
    copy is off (:class:`~footfe.imaging.spline_deformation.SplineDeformation`). ``interpolation=1,
    exact_spline=False`` is the twin's session-5 recipe. ``bone_surface``: the spline also
    passes through every surface voxel of the bones (:func:`bone_controls`; docs/inverse.md).
    ``rigid_regions``: every voxel of an imaged bone moves exactly with the bone's rigid
    motion (:class:`TwinRender`; False: the spline's own map there, the session-7 images).
    ``spline_inverse``: the pre-image recipe (:class:`TwinRender` ``inverse``; "trilinear" with
    ``field_spacing=2`` gives the session 7-9 images).
    Raises ``ValueError`` if the truth does not solve."""
    import time

    from ..analysis import compile

    say = log or (lambda text: None)
    space = twin_space(tissues)
    truth = truth_vector(space)
    mesh = default_mesh(element_size=element_size) if mesh is None else mesh
    say(f"mesh: {len(mesh.points)} nodes, {len(mesh.cells)} cells")
    if snr is not None and not snr > 0:
        raise ValueError(f"phantom_twin: snr must be > 0, got {snr!r}")
    if interpolation not in (1, 3):
        raise ValueError(f"phantom_twin: interpolation must be 1 (trilinear) or 3 (cubic B-spline), got {interpolation!r}")
    images = twin_images(spacing, fov_margin, smooth_mm, kind)
    say(f"unloaded images: {images['labels'].shape} voxels of {spacing} mm")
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
    render = TwinRender(mesh, images["labels"], interpolation, field_spacing, exact_spline, rigid_bones, bone_surface,
                        rigid_regions, inverse=spline_inverse)
    loaded = render.images(images, us)
    say(f"loaded images: {len(loaded)} levels ({field_spacing} mm spline copy, {spline_inverse} pre-images)")
    poses = scenario_poses(images["labels"], [lv["labels"] for lv in loaded], mesh.landmarks,
                           bones=sorted(set(np.unique(mesh.bone).tolist()) - {""}),
                           images=(images[kind], [lv[kind] for lv in loaded]))
    say("bone poses registered from the warped label and (noise-free) objective images")
    forward = ForwardModel(compile(mri_experiment_model(mesh, loads_N, bone_poses=poses)), list(space.names),
                           options=options)
    scans = [objective_image(im, kind) for im in [images, *loaded]]
    if snr is not None:
        signal = float(np.max(scans[0].array))  # one scanner, one noise level for every scan
        scans = [rician_noise(im, snr, seed=seed + i, signal=signal) for i, im in enumerate(scans)]
    objective = IntensityObjective(scans[0], mesh.points, scans[1:], exclude=toe_node_mask(mesh), order=interpolation)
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
