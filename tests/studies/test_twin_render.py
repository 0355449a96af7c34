"""The twin's render through its node thinning (footfe.studies.twin.TwinRender.max_nodes):
a mesh with more nodes than ``max_nodes`` gives the loaded images' spline an even subset
of them (footfe.imaging.thin_plate.thin) plus every bone point; for a displacement field
that is smooth on the nodes' scale, the thinned spline passes through the nodes it keeps
and its images stay near the render through every node (mm; intensities of the recoloured
image, 0-1000)."""

import numpy as np
import pytest


def smooth_field(X) -> np.ndarray:
    """A load-like displacement (mm) at points X (n, 3) mm: the sole pushed up by up to
    0.8 mm, fading with height, with a gentle sideways sway (wavelengths >= 60 mm)."""
    x, y, z = X[:, 0], X[:, 1], X[:, 2]
    uz = 0.8 * np.exp(-z / 15.0) * (1.0 + 0.3 * np.sin(x / 25.0))
    return np.column_stack([0.1 * np.sin(y / 30.0), 0.1 * np.cos(x / 30.0), uz])


@pytest.fixture(scope="module")
def renders():
    """The 8 mm phantom (736 nodes), 2 mm images, one level: rendered through every node
    and through at most 80 % of them."""
    from footfe.studies.scenarios import default_mesh
    from footfe.studies.twin import TwinRender, twin_images

    mesh = default_mesh(element_size=8.0)
    images = twin_images(spacing=2.0)
    u = [smooth_field(np.asarray(mesh.points, dtype=float))]
    n = len(mesh.points)
    out = {}
    for name, cap in (("all", n), ("thinned", int(0.8 * n))):
        render = TwinRender(mesh, images["labels"], max_nodes=cap)
        (field,) = render.deformations(u)
        (level,) = render.images(images, u)
        out[name] = (field, level)
    return mesh, images, out


def test_thinned_render_passes_through_its_nodes_and_stays_near_the_full_render(renders):
    """The thinned spline has at most ``max_nodes`` nodes plus every bone point; the
    deformed position of every node it kept maps back onto the node (the spline
    interpolates its points; nodes inside an imaged bone, which move with the bone instead,
    are left out: 97.6 % of the kept nodes map back within 1e-3 mm through the full render);
    and the images stay near the render through every node. At 8 mm
    dropping 20 % of the nodes leaves 10 mm gaps, so "near" is loose: measured pre-images
    0.36 mm apart at most (on tissue next to the bones), the recoloured image 18.9 max /
    0.68 rms of its 1000 range, 81 label voxels of 85k; the bounds are twice those. At 26k
    the kept nodes are ~2.7 mm apart."""
    mesh, images, out = renders
    X = np.asarray(mesh.points, dtype=float)
    n, u = len(X), smooth_field(X)
    (full, a), (thin, b) = out["all"], out["thinned"]
    P = thin.base.points
    kept = np.flatnonzero((np.abs(X[:, None, :] - P[None, :, :]).max(axis=2) == 0).any(axis=1))
    assert len(kept) <= int(0.8 * n) and len(P) - len(kept) == len(full.base.points) - n  # every bone point kept
    back = np.linalg.norm(full.base.inverse_map(X[kept] + u[kept])[0] - X[kept], axis=1) < 1e-3
    assert back.mean() > 0.8, back.mean()
    on = X[kept][back]
    assert np.abs(thin.base.spline(on)[:, :3] - u[kept][back]).max() < 1e-8  # measured 1.2e-11 mm
    miss = np.linalg.norm(thin.base.inverse_map(on + u[kept][back])[0] - on, axis=1)
    assert miss.max() < 0.012, miss.max()  # the 1 mm copy with one spline step: measured 0.006 mm
    grid = images["labels"]
    dX = float(np.linalg.norm(full.preimages(grid)[0] - thin.preimages(grid)[0], axis=1).max())
    dI = np.abs(a["recoloured"].array - b["recoloured"].array)
    assert dX < 0.72, dX
    assert dI.max() < 38.0 and np.sqrt((dI ** 2).mean()) < 1.4, (dI.max(), np.sqrt((dI ** 2).mean()))
    assert int((a["labels"].array != b["labels"].array).sum()) <= 160
