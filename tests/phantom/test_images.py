"""Phantom image set and the image set under load (warped by nodal displacements)."""

import numpy as np
import pytest

from footfe.anatomy import LabelTable
from footfe.phantom import Forefoot
from footfe.phantom.images import loaded_images, phantom_images

TABLE = LabelTable.default()


@pytest.fixture(scope="module")
def ff():
    return Forefoot()


@pytest.fixture(scope="module")
def images(ff):
    return phantom_images(ff, spacing=(2.0, 2.0, 2.0), subvoxel=1.0, seed=0)


def test_labels_are_the_majority_of_the_same_subvoxels(ff, images):
    """The image set's labels equal a direct supersampled rasterisation on that grid."""
    lab = images["labels"]
    direct = ff.rasterize(spacing=(2.0, 2.0, 2.0), supersample=(2, 2, 2))
    assert direct.same_grid(lab)
    assert np.array_equal(direct.array, lab.array)
    assert images["t1"].same_grid(lab) and images["recoloured"].same_grid(lab)


def test_loaded_images_follow_an_affine_compression(ff, images):
    """Nodes on a 5 mm lattice, u = (F - I) X: labels move to F X and volumes scale by det F."""
    b = ff.bounds()
    axes = [np.arange(b[0][a] - 5, b[1][a] + 6, 5.0) for a in range(3)]
    nodes = np.array(np.meshgrid(*axes, indexing="ij")).reshape(3, -1).T
    F = np.diag([1.03, 1.02, 0.88])
    levels = loaded_images(images, nodes, [np.zeros_like(nodes), nodes @ F.T - nodes], spacing=2.0)
    ref, loaded = images, levels[1]
    # level 0 (no displacement) reproduces the reference exactly
    assert np.array_equal(levels[0]["labels"].array, ref["labels"].array)
    assert np.allclose(levels[0]["t1"].array, ref["t1"].array, atol=1e-3)
    # volumes scale by det F (nearest sampling: a few % discretisation at 2 mm voxels)
    v0 = (ref["labels"].array > 0).sum()
    v1 = (loaded["labels"].array > 0).sum()
    assert v1 / v0 == pytest.approx(np.linalg.det(F), rel=0.03)
    # against the exact answer from the analytic phantom: label at F^-1 x for each voxel x
    lab = loaded["labels"]
    ijk = np.argwhere(lab.array >= 0)
    x = lab.index_to_physical(ijk)
    exact = ff.label_at(x @ np.linalg.inv(F).T)
    got = lab.array[tuple(ijk.T)]
    foot = (exact > 0) | (got > 0)
    agree = (exact == got)[foot].mean()
    # (two nearest-voxel resamplings at 2 mm: ~1/6 of the foot voxels lie within a voxel
    # of an interface); the wrong direction of the map (x -> F x) agrees much less
    wrong = (ff.label_at(x @ F.T) == got)[foot].mean()
    assert agree > 0.8 and agree > wrong + 0.1, (agree, wrong)
    # the warp itself is exact for this affine field: it equals nearest sampling of the
    # reference labels at F^-1 x
    direct = ref["labels"].sample(x @ np.linalg.inv(F).T, order=0)
    assert (direct == got).mean() > 0.998
    lm = ff.landmarks()
    for i in range(1, 6):
        x = (F @ lm[f"MTH{i}_centre"])[None]
        assert loaded["labels"].sample(x, order=0)[0] == TABLE.label_of_bone(f"MT{i}")


def test_loaded_images_from_a_footfe_mesh(ff, images):
    """With the mesher's hexahedra (footfe.mesh.from_labels) and an affine nodal field the
    loaded labels equal nearest sampling of the reference at the exact inverse map."""
    from footfe.mesh import from_labels

    mesh = from_labels(images["labels"], element_size=4.0, smooth=False, landmarks=ff.landmarks())
    F = np.array([[1.0, 0.0, 0.04], [0.0, 1.02, 0.0], [0.0, 0.0, 0.9]])
    u = mesh.points @ F.T - mesh.points
    loaded = loaded_images({"labels": images["labels"]}, mesh, [u], spacing=1.0)[0]["labels"]
    lab = loaded
    ijk = np.argwhere(lab.array >= 0)
    x = lab.index_to_physical(ijk)
    got = lab.array[tuple(ijk.T)]
    exact = x @ np.linalg.inv(F).T
    direct = images["labels"].sample(exact, order=0)
    # pre-images exactly on a voxel face (x_z / 0.9 often is) have two nearest voxels: a
    # rounding difference of 1e-14 mm picks either, so they are not compared
    idx = images["labels"].physical_to_index(exact)
    tie = np.any(np.abs(np.abs(idx - np.floor(idx)) - 0.5) < 1e-6, axis=1)
    assert (direct == got)[~tie].mean() > 0.998
    assert (got > 0).sum() / (images["labels"].array > 0).sum() == pytest.approx(np.linalg.det(F), rel=0.03)
