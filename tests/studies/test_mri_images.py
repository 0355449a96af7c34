"""The MRI section's image comparison: the model's thickness under a bone on a block with a
known closed form, and the overlay figure drawn with a legend for every contour."""

import numpy as np
import pytest

from footfe.mesh.core import FootMesh
from footfe.studies.stages.mri_images import model_thickness


def _block(n=(6, 6, 8), h=(2.0, 2.0, 1.0), bone_layers=(5, 7)):
    """A hex block n cells of size h (mm); the cells of layers bone_layers[0]..[1]-1 in the
    middle 2 x 2 columns are the MT2 bone, the rest fat."""
    g = [np.arange(k + 1) * s for k, s in zip(n, h)]
    X, Y, Z = np.meshgrid(*g, indexing="ij")
    pts = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])
    idx = np.arange(pts.shape[0]).reshape(X.shape)
    cells, bone = [], []
    for i in range(n[0]):
        for j in range(n[1]):
            for k in range(n[2]):
                c = idx[i:i + 2, j:j + 2, k:k + 2]
                cells.append([c[0, 0, 0], c[1, 0, 0], c[1, 1, 0], c[0, 1, 0], c[0, 0, 1], c[1, 0, 1], c[1, 1, 1], c[0, 1, 1]])
                inside = 2 <= i < 4 and 2 <= j < 4 and bone_layers[0] <= k < bone_layers[1]
                bone.append("MT2" if inside else "")
    bone = np.array(bone)
    return FootMesh(pts, np.array(cells), np.where(bone == "", "fat", "bone"), bone)


def test_model_thickness_of_a_block_and_under_compression():
    """Bone from layer 5 (z = 5 mm) over a sole at z = 0: 5 mm. A uniform compression
    z -> 0.8 z about the sole gives 4 mm (20 % thickness strain); a rigid lift of everything
    changes nothing; a sole pushed up by a bump under the bone's columns thins it."""
    m = _block()
    assert model_thickness(m) == pytest.approx(5.0, abs=1e-12)
    u = np.zeros_like(m.points)
    u[:, 2] = -0.2 * m.points[:, 2]
    assert model_thickness(m, u) == pytest.approx(4.0, abs=1e-12)
    assert model_thickness(m, u + [0.3, -0.2, 7.0]) == pytest.approx(4.0, abs=1e-12)
    bump = np.zeros_like(m.points)
    sole = m.points[:, 2] == 0
    centre = (np.abs(m.points[:, 0] - 6.0) <= 2.0) & (np.abs(m.points[:, 1] - 6.0) <= 2.0)
    bump[sole & centre, 2] = 1.5
    assert model_thickness(m, bump) == pytest.approx(3.5, abs=1e-12)
    with pytest.raises(ValueError, match="no cells of bone MT3"):
        model_thickness(m, bone="MT3")


def test_overlay_has_a_legend_entry_for_every_contour(tmp_path, monkeypatch):
    """Every colour drawn over the loaded image is named: each label tissue, the model's
    outer surface and interfaces, and the plate."""
    import matplotlib.figure

    from footfe.anatomy import LabelTable
    from footfe.imaging.image import Image
    from footfe.studies.stages import figures

    table = LabelTable.default()
    lab = np.zeros((8, 8, 10), np.uint8)
    lab[:, :, :7] = 2  # fat
    lab[3:5, 3:5, 4:6] = table.label_of_bone("MT2")
    labels = Image(lab, spacing=(1.5, 1.5, 1.0), origin=(0.75, 0.75, 0.5))
    m = _block()
    seen = {}
    save = matplotlib.figure.Figure.savefig

    def spy(fig, *a, **k):
        seen["legend"] = [t.get_text() for leg in fig.legends for t in leg.get_texts()]
        return save(fig, *a, **k)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", spy)
    panels = [{"title": "75N", "image": labels, "labels": labels, "mesh": m, "axis": 1, "position": 6.0,
               "plate": 0.0}]
    png = figures.model_overlay(tmp_path / "o.png", panels, table)
    assert png.stat().st_size > 1000
    assert table.tissue_of(2) == "fat"
    assert seen["legend"] == ["loaded image label: fat", "loaded image label: bone",
                              "model: tissue interfaces (deformed)", "model: outer surface (deformed)",
                              "model: plate surface"]
