"""Phantom bone label volumes with bones moved by known rigid poses (analytic, not warped)."""

import numpy as np
from scipy.spatial.transform import Rotation

from footfe.anatomy import LabelTable
from footfe.imaging import Image
from footfe.phantom import Forefoot

TABLE = LabelTable.default()


def bone_segment(ff: Forefoot, bone: str) -> tuple[np.ndarray, np.ndarray]:
    """Proximal and distal end (mm) of a bone's axis from the phantom's landmarks."""
    lm = ff.landmarks()
    i = bone[2]
    if bone.startswith("MT"):
        return lm[f"MT{i}_base_centre"], lm[f"MTH{i}_centre"]
    return lm[f"PH{i}_base_centre"], lm[f"PH{i}_tip"]


def _segment_distance(p, a, e) -> np.ndarray:
    d = e - a
    s = np.clip((p - a) @ d / (d @ d), 0.0, 1.0)
    return np.linalg.norm(p - a - s[:, None] * d, axis=1)


def posed_labels(ff: Forefoot, grid: Image, poses: dict, reach: float = 16.0) -> tuple[Image, Image]:
    """(unloaded, loaded) label volumes on ``grid`` of the bones in ``poses``
    (``{bone: (rotvec rad, t mm, centre mm)}``), other voxels muscle.

    A voxel centre x is bone b where the phantom's signed distance of b is < 0 at x
    (unloaded) or at the pre-image c + R^T (x - c - t) (loaded), proximal of the cut
    plane excluded as in the phantom's own labels. Only voxels within ``reach`` mm of a
    bone's axis segment are evaluated (no bone surface lies farther out).
    """
    muscle = TABLE.labels_of("muscle")[0]
    lab0 = np.full(grid.shape, muscle, dtype=np.uint8)
    lab1 = lab0.copy()
    for b, pose in poses.items():
        for lab, (ijk, sdf) in zip((lab0, lab1), _bone_sdf_near(ff, grid, b, pose, reach)):
            lab[tuple(ijk[sdf < 0].T)] = TABLE.label_of_bone(b)
    return grid.with_array(lab0), grid.with_array(lab1)


def _bone_sdf_near(ff: Forefoot, grid: Image, b: str, pose, reach: float):
    """For the unloaded and the loaded image: ``(voxel indices, bone b's signed distance
    there)`` of the voxels within ``reach`` mm of b's axis and distal of the cut
    plane, at the voxel centre x (unloaded) or its pre-image c + R^T (x - c - t) (loaded)."""
    rv, t, c = pose
    R = Rotation.from_rotvec(rv).as_matrix()
    c = np.asarray(c, float)
    a, e = bone_segment(ff, b)
    idx = grid.physical_to_index(np.array([a, e]))
    pad = reach / np.asarray(grid.spacing)
    lo = np.clip(np.floor(idx.min(axis=0) - pad), 0, np.asarray(grid.shape)).astype(int)
    hi = np.clip(np.ceil(idx.max(axis=0) + pad) + 1, 0, np.asarray(grid.shape)).astype(int)
    ijk = np.indices(hi - lo).reshape(3, -1).T + lo
    x = grid.index_to_physical(ijk)
    X = c + (x - c - np.asarray(t, float)) @ R  # R^T (x - c - t), row-wise
    in_model = x[:, 0] >= ff.cut_x
    out = []
    for pts in (x, X):
        near = np.flatnonzero(in_model & (_segment_distance(pts, a, e) < reach))
        out.append((ijk[near], ff.bone_sdf(pts[near], b)))
    return out


def posed_scans(ff: Forefoot, grid: Image, poses: dict, psf_mm: float = 1.0, reach: float = 16.0) -> tuple[Image, Image]:
    """(unloaded, loaded) intensity images on ``grid`` of the bones in ``poses`` (as
    :func:`posed_labels`): a scan of the moved anatomy with a Gaussian point spread of
    sigma ``psf_mm``, bone 1 and the rest 0, i.e. ``Phi(-sdf / psf_mm)`` of the bone's signed
    distance at the voxel centre (unloaded) or at its pre-image (loaded), proximal of the
    cut plane 0. A voxel is evaluated where it lies within ``reach`` mm of a bone's axis."""
    from scipy.special import ndtr

    img0 = np.zeros(grid.shape)
    img1 = img0.copy()
    for b, pose in poses.items():
        for img, (ijk, sdf) in zip((img0, img1), _bone_sdf_near(ff, grid, b, pose, reach)):
            sel = tuple(ijk.T)
            img[sel] = np.maximum(img[sel], ndtr(-sdf / psf_mm))
    return grid.with_array(img0), grid.with_array(img1)
