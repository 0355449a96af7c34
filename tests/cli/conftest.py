"""Fixtures of the command-line tests: a working folder with a few wrong inputs, and a guard
that the heavy work (meshing, mesh reading, phantom imaging, solving) is not entered."""

import pytest

import footfe.mesh.io as mesh_io
import footfe.phantom.images as phantom_images
import footfe.studies as studies
from footfe.gait.scheme import LoadingScheme


@pytest.fixture()
def workdir(tmp_path):
    (tmp_path / "README.md").write_text("# not a folder\n")
    (tmp_path / "header_only.csv").write_text("pressure_MPa,force_N\n")
    LoadingScheme.from_rows("S1", [{"vertical_N": 500.0, "horizontal_N": 20.0, "angle_deg": 5.0}]).save_json(tmp_path / "s.json")
    return tmp_path


@pytest.fixture()
def no_heavy_work(monkeypatch):
    """Meshing, mesh reading, phantom imaging and solving must not be entered."""

    def entered(*a, **k):
        raise AssertionError("heavy work entered before the arguments were checked")

    for mod, name in ((studies, "default_mesh"), (studies, "mri_experiment"),
                      (studies, "gait_instant"), (mesh_io, "read_mesh"),
                      (phantom_images, "phantom_images")):
        monkeypatch.setattr(mod, name, entered)
