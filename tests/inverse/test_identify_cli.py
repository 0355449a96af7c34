"""``footfe identify``: every bad argument ends in one line (exit 2) before any work."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "cli"))
from footfe_run import footfe, one_line_error  # noqa: E402

from footfe.inverse import EvaluationStore  # noqa: E402


def _images(folder: Path, levels) -> Path:
    folder.mkdir()
    for name in ["unloaded.nii.gz", "unloaded_labels.nii.gz", "landmarks.json"]:
        (folder / name).write_text("x")
    for f in levels:
        (folder / f"loaded_{f}N.nii.gz").write_text("x")
        (folder / f"loaded_{f}N_labels.nii.gz").write_text("x")
    return folder


@pytest.mark.parametrize("args, words", [
    (["--levels", "75,abc"], "'abc' is not a number"),
    (["--levels", "75,75"], "distinct positive"),
    (["--start", "firm"], "--start must be one of"),
    (["--method", "newton"], "--method must be one of"),
    (["--objective", "displacement"], "only 'intensity'"),
    (["--tissues", "skin,bone"], "--tissues"),
    (["--element-size", "-1"], "--element-size must be a positive number"),
    (["--resume"], "does not exist (nothing to resume)"),
    (["--workers", "-1"], "--workers must be 0 or a positive"),
    (["--workers", "2", "--scheduler", "tcp://127.0.0.1:8786"], "not both"),
    (["--smooth-mm", "-0.5"], "--smooth-mm must be 0 (images as given) or a positive sigma in mm"),
])
def test_bad_options(tmp_path, args, words):
    line = one_line_error(footfe("identify", "--phantom", "--store", tmp_path / "s.sqlite", "--out", tmp_path / "o",
                                 *args))
    assert words in line and line.startswith("footfe identify:")
    assert not (tmp_path / "o").exists()


def test_missing_level_and_both_sources(tmp_path):
    folder = _images(tmp_path / "imgs", [75, 150])
    line = one_line_error(footfe("identify", "--images", folder, "--levels", "75,150,225",
                                 "--store", tmp_path / "s.sqlite", "--out", tmp_path / "o"))
    assert "no image for load level 225 N (expected loaded_225N.nii.gz)" in line
    line = one_line_error(footfe("identify", "--images", folder, "--phantom", "--out", tmp_path / "o"))
    assert "either --phantom" in line


def test_existing_and_foreign_store(tmp_path):
    store = tmp_path / "s.sqlite"
    EvaluationStore(store, "some other run", ["fat.mu", "fat.alpha"]).close()
    line = one_line_error(footfe("identify", "--phantom", "--store", store, "--out", tmp_path / "o"))
    assert "already exists; pass --resume" in line
    line = one_line_error(footfe("identify", "--phantom", "--store", store, "--resume", "--tissues", "fat",
                                 "--out", tmp_path / "o"))
    assert "was made for other model, images or settings" in line
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_phantom_twin_run_and_resume(tmp_path):
    import json

    args = ["identify", "--phantom", "--element-size", "8", "--levels", "75", "--tissues", "fat",
            "--max-evaluations", "4", "--store", tmp_path / "s.sqlite", "--out", tmp_path / "o"]
    res = footfe(*args, timeout=1200)
    assert res.returncode == 0, res.stderr
    doc = json.loads((tmp_path / "o" / "identification.json").read_text())
    row = doc["starts"][0]
    assert doc["status"] == "ok" and row["start"] == "mean" and row["E_end"] <= row["E_start"]
    assert (tmp_path / "o" / "convergence.png").stat().st_size > 1000
    assert (tmp_path / "o" / "compression_curves.png").stat().st_size > 1000
    again = footfe(*args, "--resume", timeout=1200)
    assert again.returncode == 0, again.stderr
    assert json.loads((tmp_path / "o" / "identification.json").read_text())["starts"][0]["solves"] == 0
    assert "cached" in again.stdout


def test_unreachable_scheduler_fails_before_any_work(tmp_path):
    pytest.importorskip("distributed")
    line = one_line_error(footfe("identify", "--phantom", "--scheduler", "tcp://127.0.0.1:9", "--store",
                                 tmp_path / "s.sqlite", "--out", tmp_path / "o", timeout=120))
    assert line.startswith("footfe identify: --scheduler tcp://127.0.0.1:9: cannot reach the dask scheduler")
    assert not (tmp_path / "o").exists() and not (tmp_path / "s.sqlite").exists()


def test_user_images_get_the_twins_image_model(tmp_path):
    """``--images``: every intensity image is smoothed by the Gaussian of --smooth-mm (the
    twin's 1 mm by default), the labels are not; a step edge then reads 100 Phi(-/+0.5)
    either side (30.9 / 69.1 for the continuous kernel) instead of 0 / 100."""
    import json

    import numpy as np

    from footfe.cli.identify import image_model_line, read_images
    from footfe.imaging import Image, write_image
    from footfe.inverse.preprocess import SMOOTH_MM

    folder = tmp_path / "imgs"
    folder.mkdir()
    a = np.zeros((12, 10, 8), np.float32)
    a[6:] = 100.0
    labels = Image((a > 0).astype(np.uint8), spacing=(1.0, 1.0, 1.0))
    for name in ["unloaded", "loaded_75N"]:
        write_image(Image(a, spacing=(1.0, 1.0, 1.0)), folder / f"{name}.nii.gz")
        write_image(labels, folder / f"{name}_labels.nii.gz")
    (folder / "landmarks.json").write_text(json.dumps({"MTH2_centre": [1.0, 2.0, 3.0]}))
    ref, lab, landmarks, loaded = read_images(folder, [75.0])
    assert SMOOTH_MM == 1.0 and landmarks == {"MTH2_centre": [1.0, 2.0, 3.0]}
    for img in (ref, loaded[0][0]):
        row = np.asarray(img.array)[:, 5, 4]
        assert abs(row[5] - 30.9) < 1.0 and abs(row[6] - 69.1) < 1.0 and row[0] < 0.1 and row[-1] > 99.9
    assert np.array_equal(np.asarray(lab.array), np.asarray(labels.array))  # labels as given
    assert np.array_equal(np.asarray(loaded[0][1].array), np.asarray(labels.array))
    bare = read_images(folder, [75.0], smooth_mm=0.0)[0]
    assert np.array_equal(np.asarray(bare.array), a)
    assert image_model_line(1.0) == ("image model: the objective reads the images smoothed by a Gaussian of "
                                     "sigma 1 mm (--smooth-mm)")
    assert "as given" in image_model_line(0.0)
