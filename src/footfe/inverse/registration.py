"""Rigid registration of each bone between the unloaded and a loaded label image (mm).

The MRI scenario moves every bone (MT1-MT5, PH1-PH5) rigidly by the pose it has in the
loaded image (:class:`footfe.model.spec.BonePose`). :func:`register_bones` measures those
poses: for each bone, the bone's mask in the unloaded image (fixed) is matched to its mask
in the loaded image (moving) with SimpleITK: an ``Euler3DTransform`` (centred on the
bone's mask centroid), mean squares between the two masks smoothed by a Gaussian of
``smoothing_mm``, conjugate gradients with a line search, two resolution levels (shrink 2 then 1),
30 % of the voxels within ``margin_mm`` of the bone's surface sampled on a regular grid
(seeded, reproducible). The transform that SimpleITK
finds maps unloaded points ``X`` to loaded points ``x``; it is returned as a ``BonePose``
about the bone's joint centre (``MTi_base_centre`` for MTi, ``MTHi_centre`` for PHi, as
the model uses): ``x = c + R (X - c) + t``.

Given the unloaded and loaded intensity images too (``images=``), each pose is then refined
on the intensities inside the bone (:func:`refine_on_intensity`: least squares on cubic
splines, to 1e-10): a binary mask's staircase does not move with the bone, and the masks
alone leave 0.2-0.6 mm / 1.4 deg at 1 mm voxels where the refinement reaches 0.03 mm /
0.15 deg (docs/inverse.md).

Voxels within ``edge_margin_mm`` of the image border are left out of the metric: a bone
that leaves the field of view (a metatarsal cut by the proximal face of the image) is
truncated by the border in both images, and the truncation face does not move with the
bone.

A bone that is (nearly) a body of revolution, like the phantom's phalanx groups (round
cones), has (almost) no image information about its roll about its own axis; the roll
then stays near its start value (zero). The displacement of the bone's points is
determined all the same (accuracy measured in docs/inverse.md).

Example
-------
>>> import numpy as np
>>> from footfe.imaging import Image
>>> from footfe.inverse.registration import register_bone
>>> ijk = np.indices((32, 24, 24)).reshape(3, -1).T * 0.5  # 0.5 mm voxels
>>> def box(shift):  # an 8 x 6 x 4 mm brick, label 12
...     inside = np.all(np.abs(ijk - [7.0 + shift, 6.0, 6.0]) <= [4.0, 3.0, 2.0], axis=1)
...     return Image((inside * 12).reshape(32, 24, 24).astype(np.uint8), spacing=(0.5,) * 3)
>>> fit = register_bone(box(0.0), box(1.5), label=12, centre=(7.0, 6.0, 6.0))
>>> (np.round(fit.pose.translation, 2) + 0.0).tolist()
[1.5, 0.0, 0.0]
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import SimpleITK as sitk
from scipy import ndimage
from scipy.spatial.transform import Rotation

from ..anatomy import BONES, LabelTable
from ..imaging.bspline import BSplineImage
from ..imaging.image import Image
from ..model.spec import BonePose
from .sitk_bridge import as_sitk


@dataclass(frozen=True)
class BoneFit:
    """Result of one bone's rigid registration.

    Attributes
    ----------
    pose : BonePose
        Rotation vector (rad) about ``pose.centre`` (mm), then translation (mm).
    metric : float
        Final mean squares between the smoothed masks (dimensionless, 0 = identical), or,
        refined (:func:`refine_on_intensity`), between the intensities (image units^2).
    iterations : int
        Optimiser iterations at the finest level (refined: residual evaluations).
    stop : str
        SimpleITK's stopping condition (refined: ``"converged"`` or scipy's message).
    voxels : int
        Voxels in the metric mask (the metric samples ``sampling`` of them; refined: the
        bone's points read).
    """

    pose: BonePose
    metric: float
    iterations: int
    stop: str
    voxels: int

    def matrix(self) -> np.ndarray:
        """4x4 homogeneous map ``X -> x`` (mm) of the fitted pose."""
        return pose_matrix(self.pose)


def pose_matrix(pose: BonePose) -> np.ndarray:
    """4x4 homogeneous map ``X -> x = c + R (X - c) + t`` (mm) of a pose with a centre.

    >>> import numpy as np
    >>> from footfe.model.spec import BonePose
    >>> m = pose_matrix(BonePose((0, 0, np.pi / 2), (1.0, 0, 0), centre=(1.0, 0, 0)))
    >>> np.round(m @ [2.0, 0, 0, 1], 12).tolist()
    [2.0, 1.0, 0.0, 1.0]
    """
    if pose.centre is None:
        raise ValueError("pose_matrix: the pose needs an explicit centre (mm)")
    R = Rotation.from_rotvec(np.asarray(pose.rotation, float)).as_matrix()
    c = np.asarray(pose.centre, float)
    m = np.eye(4)
    m[:3, :3] = R
    m[:3, 3] = c - R @ c + np.asarray(pose.translation, float)
    return m


def joint_centre(bone: str, landmarks: dict) -> np.ndarray:
    """The joint centre (mm) a bone's pose turns about in the model: ``MTi_base_centre`` for
    MTi, ``MTHi_centre`` for PHi (as :func:`footfe.analysis.compile` poses them)."""
    key = f"{bone}_base_centre" if bone.startswith("MT") else f"MTH{bone[2:]}_centre"
    if key not in landmarks:
        raise KeyError(f"landmark {key!r} (joint centre of {bone}) is missing")
    return np.asarray(landmarks[key], dtype=float).reshape(3)


def register_bone(unloaded: Image, loaded: Image, label: int, centre, *, loaded_label: int | None = None,
                  images=None, margin_mm: float = 6.0, edge_margin_mm: float = 4.0, smoothing_mm: float = 1.0,
                  iterations: int = 100, sampling: float = 0.3) -> BoneFit:
    """Rigid pose (about ``centre``, mm) that maps the bone ``label`` of ``unloaded`` onto
    the bone ``loaded_label`` (default the same label) of ``loaded``.

    With ``images`` (the unloaded and the loaded intensity image, e.g. the objective's
    images), the pose found on the masks is refined on the intensities inside the bone
    (:func:`refine_on_intensity`): a bone's interior moves rigidly in a scan, while the
    soft tissue next to it does not, and a binary mask's staircase does not move with the
    bone (at 1 mm voxels the masks alone leave 0.2-0.6 mm, docs/inverse.md).

    Parameters
    ----------
    unloaded, loaded : Image
        Integer label volumes (any grids, physical frame mm).
    label : int
        The bone's label in ``unloaded``.
    centre : (3,) float
        Centre (mm) the returned rotation turns about.
    margin_mm : float
        The metric samples the voxels within this distance of the unloaded bone's surface;
        must exceed the motion plus about three ``smoothing_mm``.
    edge_margin_mm : float
        Voxels this close to the unloaded image's border are not sampled.
    smoothing_mm : float
        Gaussian sigma (mm) applied to both masks (sub-voxel accuracy, capture range).
    iterations : int
        Gradient-descent iterations per resolution level (upper bound).
    sampling : float
        Fraction of the masked voxels the metric samples (regular grid; 1 = all).
    images : (Image, Image), optional
        Unloaded and loaded intensity images (any grids, mm) for the refinement.
    """
    lab1 = label if loaded_label is None else loaded_label
    m0 = np.asarray(unloaded.array) == label
    m1 = np.asarray(loaded.array) == lab1
    if not m0.any():
        raise ValueError(f"register_bone: label {label} is absent from the unloaded image")
    if not m1.any():
        raise ValueError(f"register_bone: label {lab1} is absent from the loaded image")
    boxes = []
    for img, m in ((unloaded, m0), (loaded, m1)):
        ijk = np.argwhere(m)
        corners = img.index_to_physical(np.array([[a, b, c] for a in (ijk[:, 0].min(), ijk[:, 0].max())
                                                  for b in (ijk[:, 1].min(), ijk[:, 1].max())
                                                  for c in (ijk[:, 2].min(), ijk[:, 2].max())]))
        boxes.append(corners)
    pts = np.concatenate(boxes)
    lo, hi = pts.min(axis=0) - margin_mm, pts.max(axis=0) + margin_mm
    crops = []
    for img, m in ((unloaded, m0), (loaded, m1)):
        corners = np.array([[a, b, c] for a in (lo[0], hi[0]) for b in (lo[1], hi[1]) for c in (lo[2], hi[2])])
        idx = img.physical_to_index(corners)
        i0 = np.clip(np.floor(idx.min(axis=0)).astype(int), 0, np.asarray(img.shape) - 1)
        i1 = np.clip(np.ceil(idx.max(axis=0)).astype(int) + 1, 1, np.asarray(img.shape))
        sub = m[i0[0]:i1[0], i0[1]:i1[1], i0[2]:i1[2]].astype(np.float32)
        sigma = smoothing_mm / np.asarray(img.spacing)
        # pad with zeros (nothing outside the image) before smoothing the mask
        sub = ndimage.gaussian_filter(sub, sigma=sigma, mode="constant")
        crops.append((img, sub, i0, i1))
    (img0, a0, i0, i1), (img1, a1, j0, _) = crops
    fixed = as_sitk(img0, a0, i0)
    moving = as_sitk(img1, a1, j0)
    # metric mask: the voxels within margin_mm of the unloaded bone's surface (elsewhere both
    # smoothed masks are 0 or 1 for any motion below the margin), minus those near the
    # unloaded image's border
    bone0 = m0[i0[0]:i1[0], i0[1]:i1[1], i0[2]:i1[2]]
    dist = np.where(bone0, ndimage.distance_transform_edt(bone0, sampling=img0.spacing),
                    ndimage.distance_transform_edt(~bone0, sampling=img0.spacing))
    ijk = np.indices(a0.shape).reshape(3, -1).T + i0
    near = np.asarray(edge_margin_mm) / np.asarray(img0.spacing)
    keep = np.all((ijk >= near - 0.5) & (ijk <= np.asarray(img0.shape) - 0.5 - near), axis=1)
    keep &= dist.ravel() <= margin_mm
    mask = as_sitk(img0, keep.reshape(a0.shape), i0)
    mask = sitk.Cast(mask, sitk.sitkUInt8)
    c0 = img0.index_to_physical(np.argwhere(m0).mean(axis=0)[None])[0]
    tx = sitk.Euler3DTransform()
    tx.SetCenter(tuple(float(v) for v in c0))
    reg = sitk.ImageRegistrationMethod()
    reg.SetMetricAsMeanSquares()
    reg.SetMetricFixedMask(mask)
    if sampling < 1.0:  # a regular grid (seeded jitter): reproducible
        reg.SetMetricSamplingStrategy(reg.REGULAR)
        reg.SetMetricSamplingPercentage(float(sampling), seed=1)
    else:
        reg.SetMetricSamplingStrategy(reg.NONE)
    reg.SetInterpolator(sitk.sitkLinear)
    # conjugate gradients with a line search: 5-8 iterations on the phantom's bones where
    # regular-step descent ran out of 400 (docs/inverse.md)
    reg.SetOptimizerAsConjugateGradientLineSearch(learningRate=1.0, numberOfIterations=iterations,
                                                  convergenceMinimumValue=1e-10, convergenceWindowSize=5,
                                                  lineSearchUpperLimit=2.0, maximumStepSizeInPhysicalUnits=1.0)
    reg.SetOptimizerScalesFromPhysicalShift()
    reg.SetShrinkFactorsPerLevel([2, 1])
    reg.SetSmoothingSigmasPerLevel([0, 0])
    reg.SetInitialTransform(tx, inPlace=True)
    reg.Execute(fixed, moving)
    R = np.asarray(tx.GetMatrix()).reshape(3, 3)
    t0 = np.asarray(tx.GetTranslation())
    c = np.asarray(centre, dtype=float).reshape(3)
    # SimpleITK: x = R (X - c0) + c0 + t0; the pose about c: t = x(c) - c
    xc = R @ (c - c0) + c0 + t0
    pose = BonePose(tuple(Rotation.from_matrix(R).as_rotvec().tolist()), tuple((xc - c).tolist()), tuple(c.tolist()))
    fit = BoneFit(pose, float(reg.GetMetricValue()), int(reg.GetOptimizerIteration()),
                  reg.GetOptimizerStopConditionDescription(), int(keep.sum()))
    if images is None:
        return fit
    # the bone's voxels, less those near the border (a truncation face does not move)
    ijk = np.argwhere(m0)
    near = np.asarray(edge_margin_mm) / np.asarray(unloaded.spacing)
    ijk = ijk[np.all((ijk >= near - 0.5) & (ijk <= np.asarray(unloaded.shape) - 0.5 - near), axis=1)]
    return refine_on_intensity(images[0], images[1], unloaded.index_to_physical(ijk), fit.pose)


#: A combination of the six motions whose singular value of the residuals' Jacobian is below
#: this fraction of the largest is not determined by the image (the roll of a bone of
#: revolution) and stays at its start, where the masks put it. Measured (analytic phantom,
#: 0.5 x 0.5 x 2 mm): the phalanges' roll 0.025-0.035 (PH2 rolled 14 deg when left free),
#: every metatarsal's weakest motion 0.08-0.12 (docs/inverse.md).
UNDETERMINED = 0.05


def refine_on_intensity(unloaded: Image, loaded: Image, points, pose: BonePose, *, tol: float = 1e-10) -> BoneFit:
    """The rigid pose (about ``pose.centre``, mm) that best maps the intensities of
    ``unloaded`` at the bone's ``points`` onto ``loaded``, from ``pose``.

    Least squares (:func:`scipy.optimize.least_squares`, trust region, to ``tol``) on
    ``r_k = I1(x(X_k)) - I0(X_k)`` over the points ``X_k`` (n, 3) in mm (e.g. the centres
    of the bone's voxels), with ``x = c + R (X - c) + t`` and ``I0``, ``I1`` the cubic
    splines of the two images (any grids). Only the bone's interior is read: it moves
    rigidly, the tissue around it deforms. The six unknowns are scaled to mm of motion at
    the points' rms radius, so the tolerance is the same for rotations and translations;
    the rotation turns about the points' centroid while iterating (no lever arm from a
    distant ``pose.centre``). Combinations of the motions that the intensities do not
    determine (:data:`UNDETERMINED`, from the Jacobian at the start) are held at the start.
    ``BoneFit.iterations`` counts residual evaluations.

    >>> import numpy as np
    >>> from footfe.imaging import Image
    >>> from footfe.model.spec import BonePose
    >>> x = np.indices((40, 30, 16)).reshape(3, -1).T * [0.5, 0.5, 1.5]  # anisotropic voxels (mm)
    >>> def scan(shift):  # a smooth blob moved along x by shift (mm)
    ...     r2 = (((x - [10.0 + shift, 7.0, 11.0]) / [5.0, 3.0, 4.0]) ** 2).sum(axis=1)
    ...     return Image(np.exp(-r2).reshape(40, 30, 16), spacing=(0.5, 0.5, 1.5))
    >>> inside = x[(((x - [10.0, 7.0, 11.0]) / [5.0, 3.0, 4.0]) ** 2).sum(axis=1) < 1.5]
    >>> fit = refine_on_intensity(scan(0.0), scan(0.7), inside, BonePose((0, 0, 0), (0, 0, 0), (0.0, 0.0, 0.0)))
    >>> (np.round(fit.pose.translation, 2) + 0.0).tolist(), fit.stop
    ([0.7, 0.0, 0.0], 'converged')
    """
    from scipy.optimize import least_squares

    X = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(X) < 6:
        raise ValueError(f"refine_on_intensity: needs at least 6 points of the bone, got {len(X)}")
    f0 = _spline_sampler(unloaded, X.min(axis=0), X.max(axis=0))(X)
    at1 = _spline_sampler(loaded, X.min(axis=0) - 5.0, X.max(axis=0) + 5.0)  # where the bone can go
    c = np.asarray(pose.centre, dtype=float)
    g = X.mean(axis=0)
    L = float(np.sqrt(((X - g) ** 2).sum(axis=1).mean()))
    R0 = Rotation.from_rotvec(np.asarray(pose.rotation, float))
    xg0 = c + R0.apply(g - c) + np.asarray(pose.translation, float)  # the image of the centroid

    def moved(q):
        R = Rotation.from_rotvec(q[:3] / L) * R0
        return R, xg0 + q[3:] + R.apply(X - g)  # rotation about the centroid, then its shift

    def residuals(q):
        return at1(moved(q)[1]) - f0

    h = 1e-4  # mm of motion: the Jacobian at the start by forward differences
    r0 = residuals(np.zeros(6))
    J = np.column_stack([(residuals(h * e) - r0) / h for e in np.eye(6)])
    _, S, Vt = np.linalg.svd(J, full_matrices=False)
    V = Vt[S > UNDETERMINED * S[0]].T  # the determined combinations (6, k)
    sol = least_squares(lambda z: residuals(V @ z), np.zeros(V.shape[1]), xtol=tol, ftol=tol, gtol=tol,
                        diff_step=1e-6)
    sol.x = V @ sol.x
    R, _ = moved(sol.x)
    t = xg0 + sol.x[3:] + R.apply(c - g) - c  # x(c) - c
    refined = BonePose(tuple(R.as_rotvec().tolist()), tuple(t.tolist()), tuple(c.tolist()))
    return BoneFit(refined, float(np.mean(sol.fun ** 2)), int(sol.nfev) + 7,
                   "converged" if sol.status > 0 else sol.message, len(X))


def _spline_sampler(image: Image, lo, hi):
    """Cubic-spline sampling ``f(points (n, 3) mm) -> (n,)`` of ``image`` on a crop that
    covers the box ``lo``-``hi`` (mm) with a margin (nearest value beyond the image)."""
    corners = np.array([[a, b, c] for a in (0, 1) for b in (0, 1) for c in (0, 1)], float)
    lo = np.asarray(lo, float)
    idx = image.physical_to_index(lo + corners * (np.asarray(hi, float) - lo))
    # 6 voxels beyond the box: the crop's edge changes the spline by < 0.27^6 ~ 4e-4 there
    j0 = np.clip(np.floor(idx.min(axis=0)).astype(int) - 6, 0, np.asarray(image.shape) - 1)
    j1 = np.clip(np.ceil(idx.max(axis=0)).astype(int) + 7, 1, np.asarray(image.shape))
    crop = Image(np.asarray(image.array, dtype=float)[j0[0]:j1[0], j0[1]:j1[1], j0[2]:j1[2]], image.spacing,
                 tuple(image.index_to_physical(j0[None].astype(float))[0]), image.direction.copy())
    return BSplineImage(crop).values


def register_bones(unloaded: Image, loaded: Image, landmarks: dict, table: LabelTable | None = None,
                   bones=BONES, images=None, **options) -> dict[str, BoneFit]:
    """:func:`register_bone` for every bone of ``bones`` present in both label volumes.

    Parameters
    ----------
    unloaded, loaded : Image
        Label volumes of the unloaded and the loaded scan (mm).
    landmarks : dict
        Joint centres (mm): ``MTi_base_centre`` and ``MTHi_centre`` (e.g.
        ``FootMesh.landmarks`` of the model's mesh, so the poses turn about the same
        centres the model uses, or ``Forefoot.landmarks()``).
    table : LabelTable, optional
        Label ids of the bones (default :meth:`LabelTable.default`).
    bones : sequence of str
        Bones to register; bones missing from either image are skipped.
    images : (Image, Image), optional
        The unloaded and loaded intensity images: each pose is refined on them
        (:func:`register_bone`).
    options
        Passed to :func:`register_bone`.

    Returns
    -------
    dict bone -> BoneFit
        ``{b: fit.pose for b, fit in result.items()}`` is one level's ``bone_poses`` of
        :func:`footfe.studies.scenarios.mri_experiment`.
    """
    table = table or LabelTable.default()
    present0 = set(np.unique(unloaded.array).tolist())
    present1 = set(np.unique(loaded.array).tolist())
    out = {}
    for b in bones:
        lab = table.label_of_bone(b)
        if lab in present0 and lab in present1:
            out[b] = register_bone(unloaded, loaded, lab, joint_centre(b, landmarks), images=images, **options)
    return out


def scenario_poses(unloaded: Image, loaded_levels, landmarks: dict, table: LabelTable | None = None,
                   bones=BONES, images=None, **options) -> list[dict[str, BonePose]]:
    """``bone_poses`` of :func:`footfe.studies.scenarios.mri_experiment`: one
    ``{bone: BonePose}`` per loaded label volume (load level), from :func:`register_bones`.
    ``images``: optional ``(unloaded intensity image, [loaded intensity image per level])``
    for the refinement on intensities (:func:`register_bone`)."""
    if images is not None and len(images[1]) != len(loaded_levels):
        raise ValueError(f"scenario_poses: {len(images[1])} loaded intensity images for {len(loaded_levels)} levels")
    pairs = [None] * len(loaded_levels) if images is None else [(images[0], im) for im in images[1]]
    return [{b: fit.pose for b, fit in register_bones(unloaded, lv, landmarks, table, bones, images=pair,
                                                       **options).items()}
            for lv, pair in zip(loaded_levels, pairs)]
