"""``footfe identify``: inverse FE identification of Ogden tissue parameters from images
under load (mm, N, MPa, s; docs/inverse.md).

``--phantom`` runs the twin experiment (:mod:`footfe.studies.twin`): truth = the study's
final set, images of the phantom warped by the truth's displacements, bone poses
registered from them, then identification from the chosen start(s). ``--images DIR``
reads ``unloaded.nii.gz``, ``unloaded_labels.nii.gz``, ``landmarks.json`` and per load
level ``loaded_<N>N.nii.gz`` / ``loaded_<N>N_labels.nii.gz`` (e.g. ``loaded_75N.nii.gz``).
Both read images through the same image model: a Gaussian of ``--smooth-mm`` (sigma,
default :data:`footfe.inverse.preprocess.SMOOTH_MM`, the twin's; 0 = as given) smooths
every image before the objective reads it (:func:`footfe.inverse.preprocess.smoothed`;
a segmentation painted with uniform intensities needs it, an MRI's own point spread may
already be enough); the run states it in its output and in ``identification.json``.

Writes to ``--out``: ``identification.json`` (the results table per start, the verdict,
the twin's truth), ``convergence.png`` (E and every parameter per evaluation) and
``compression_curves.png`` (Fig. 3.7 style: identified materials, start sets, truth).
Every evaluation goes to the ``--store`` SQLite file as it is made; ``--resume`` reuses a
store of the same model, images and settings, so evaluations done before a crash are
not solved again. ``--workers N`` runs the starts on N local processes, ``--scheduler
ADDRESS`` on a dask.distributed cluster (:mod:`footfe.analysis.executor`: checked with the
options and connected before any work; each task builds its own problem, this process
builds none; results equal the serial run's). A start that fails is recorded in
``identification.json`` (``failed_starts``) and the others finish. Every option is
checked first (one line, exit 2).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import typer

from . import app
from ..analysis.executor import check_executor, make_executor
from ..inverse.preprocess import SMOOTH_MM
from .checks import fail, numbers, output_folder, positive, timed

STARTS = ("mean", "stiff", "soft", "all")
METHODS = ("gauss-newton", "lbfgs", "study")
TISSUES = ("skin", "fat", "muscle")


def level_files(folder: Path, levels) -> dict:
    """The expected file names of ``--images`` (see module docstring)."""
    out = {"unloaded": folder / "unloaded.nii.gz", "unloaded_labels": folder / "unloaded_labels.nii.gz",
           "landmarks": folder / "landmarks.json"}
    for f in levels:
        out[f"{f:g}"] = (folder / f"loaded_{f:g}N.nii.gz", folder / f"loaded_{f:g}N_labels.nii.gz")
    return out


def _check(phantom, images, levels, start, method, objective, store, resume, element_size, out, tissues,
           max_evaluations, smooth_mm=SMOOTH_MM) -> tuple[list, list]:
    if phantom == (images is not None):
        raise ValueError("give either --phantom (twin experiment) or --images DIR, not both or neither")
    loads = numbers(levels, "--levels", "plate forces in N, e.g. 75,150,225,300")
    if any(f <= 0 for f in loads) or len(set(loads)) != len(loads):
        raise ValueError(f"--levels: load levels must be distinct positive forces in N, got {levels!r}")
    if start not in STARTS:
        raise ValueError(f"--start must be one of {', '.join(STARTS)}, got {start!r}")
    if method not in METHODS:
        raise ValueError(f"--method must be one of {', '.join(METHODS)}, got {method!r}")
    if objective != "intensity":
        raise ValueError(f"--objective: only 'intensity' (Eq. 3.3) is wired to the FE model, got {objective!r}")
    positive(element_size, "--element-size", "mm")
    if not smooth_mm >= 0:
        raise ValueError(f"--smooth-mm must be 0 (images as given) or a positive sigma in mm, got {smooth_mm:g}")
    positive(max_evaluations, "--max-evaluations", "", integer=True)
    ts = [t.strip() for t in tissues.split(",") if t.strip()]
    bad = [t for t in ts if t not in TISSUES]
    if not ts or bad or len(set(ts)) != len(ts):
        raise ValueError(f"--tissues: a comma-separated selection of {', '.join(TISSUES)}, got {tissues!r}")
    if store.is_dir():
        raise ValueError(f"--store {store}: is a folder; give a file name such as run.sqlite")
    if store.exists() and not resume:
        raise ValueError(f"--store {store}: already exists; pass --resume to reuse its evaluations or choose a new file")
    if resume and not store.exists():
        raise ValueError(f"--resume: the store {store} does not exist (nothing to resume)")
    if images is not None:
        if images.exists() and not images.is_dir():
            raise ValueError(f"--images {images}: is a file; give the folder of the unloaded and loaded images")
        if not images.is_dir():
            raise ValueError(f"--images {images}: no such folder")
        files = level_files(images, loads)
        for key, f in files.items():
            for p in (f if isinstance(f, tuple) else (f,)):
                if not p.is_file():
                    what = f"load level {key} N" if isinstance(f, tuple) else key.replace("_", " ")
                    raise ValueError(f"--images {images}: no image for {what} (expected {p.name})")
    output_folder(out, "--out")
    return loads, ts


def read_images(folder: Path, loads, smooth_mm: float = SMOOTH_MM):
    """The images of ``--images folder``: ``(unloaded, unloaded labels, landmarks, [(loaded,
    loaded labels) per level])``, every intensity image smoothed by the image model's
    Gaussian of ``smooth_mm`` (mm; 0 = as given), labels as given."""
    from ..imaging import read_image
    from ..inverse.preprocess import smoothed

    files = level_files(folder, loads)
    ref = smoothed(read_image(files["unloaded"]), smooth_mm)
    labels = read_image(files["unloaded_labels"])
    landmarks = json.loads(files["landmarks"].read_text())
    loaded = [(smoothed(read_image(files[f"{f:g}"][0]), smooth_mm), read_image(files[f"{f:g}"][1])) for f in loads]
    return ref, labels, landmarks, loaded


def image_model_line(smooth_mm: float) -> str:
    """The progress line that states the image model of a run."""
    how = "as given (no smoothing)" if smooth_mm == 0 else f"smoothed by a Gaussian of sigma {smooth_mm:g} mm"
    return f"image model: the objective reads the images {how} (--smooth-mm)"


def _setup(phantom: bool, images: Path | None, loads, tissues, element_size, say, smooth_mm: float = SMOOTH_MM):
    """``(forward, objective, space, truth or None, mesh)``."""
    import numpy as np

    say(image_model_line(smooth_mm))
    if phantom:
        from ..studies.twin import phantom_twin

        tw = phantom_twin(element_size, loads, tissues, log=say, smooth_mm=smooth_mm)
        return tw.forward, tw.objective, tw.space, tw.truth, tw.mesh
    from ..analysis import compile
    from ..inverse import ForwardModel, IntensityObjective, scenario_poses, toe_node_mask
    from ..mesh import from_labels
    from ..studies import mri_experiment_model
    from ..studies.twin import twin_space

    ref, labels, landmarks, loaded = read_images(images, loads, smooth_mm)
    mesh = from_labels(labels, None, element_size, landmarks=landmarks)
    say(f"mesh: {len(mesh.points)} nodes, {len(mesh.cells)} cells")
    poses = scenario_poses(labels, [lab for _, lab in loaded], mesh.landmarks,
                           bones=sorted(set(np.unique(mesh.bone).tolist()) - {""}),
                           images=(ref, [img for img, _ in loaded]))
    space = twin_space(tissues)
    forward = ForwardModel(compile(mri_experiment_model(mesh, loads, bone_poses=poses)), list(space.names))
    objective = IntensityObjective(ref, mesh.points, [img for img, _ in loaded], exclude=toe_node_mask(mesh))
    return forward, objective, space, None, mesh


def setup_task(phantom: bool, images, loads, tissues, element_size, smooth_mm: float = SMOOTH_MM):
    """Picklable ``setup()`` of an executor task: ``(forward, objective, space)``."""
    forward, objective, space, _, _ = _setup(phantom, images, loads, tissues, element_size, lambda text: None,
                                             smooth_mm)
    return forward, objective, space


def print_progress(label, pt):
    """Progress line of an evaluation in an executor task (no running best there)."""
    e = f"E = {pt.energy:.6g}" if pt.ok else f"failed ({pt.error[:60]})"
    src = "cached" if pt.cached else f"solve {pt.seconds:.1f} s"
    p = ", ".join(f"{v:.4g}" for v in pt.p)
    typer.echo(f"{label}: {e} at ({p}) ({src})")


def _key(phantom, images, loads, tissues, element_size, smooth_mm: float = SMOOTH_MM) -> str:
    from ..inverse import fingerprint

    settings = {"scenario": "mri_experiment", "levels": list(loads), "tissues": list(tissues),
                "element_size": element_size, "objective": "intensity", "version": 1}
    if smooth_mm != SMOOTH_MM:  # stores made with the default before the option existed stay valid
        settings["smooth_mm"] = float(smooth_mm)
    if phantom:
        return fingerprint({"phantom": "default", **settings})
    import hashlib

    digest = hashlib.sha256()
    for f in sorted(p for p in images.iterdir() if p.is_file()):
        digest.update(f.name.encode() + f.read_bytes())
    return fingerprint({"images": digest.hexdigest(), **settings})


def _parallel(ex, setup_args, space, start, method, store, key, max_evaluations):
    """The starts as tasks on the entered executor ``ex`` (each task builds its own problem;
    the problem is not built here)."""
    from functools import partial

    from ..inverse.identify import identify_starts

    return identify_starts(partial(setup_task, *setup_args), space, start, executor=ex, method=method,
                           store_path=store, store_key=key, max_evaluations=max_evaluations, progress=print_progress)


def _executor_kind(workers: int, scheduler: str | None) -> tuple[str, int | None]:
    if workers < 0:
        raise ValueError(f"--workers must be 0 or a positive whole number, got {workers}")
    if workers and scheduler:
        raise ValueError("give --workers (local processes) or --scheduler (dask), not both")
    if scheduler:
        return "dask", None
    return ("processes", workers) if workers else ("serial", None)


@app.command("identify")
@timed("identify")
def identify_cmd(
    phantom: bool = typer.Option(False, "--phantom", help="Twin experiment on the phantom (truth: the study's final set)."),
    images: Path = typer.Option(None, help="Folder of unloaded / loaded images (see footfe.cli.identify)."),
    levels: str = typer.Option("75,150,225,300", help="Plate forces of the load levels in N, comma separated."),
    start: str = typer.Option("mean", help="Start set: mean, stiff, soft or all."),
    method: str = typer.Option("gauss-newton", help="gauss-newton (exact Jacobian), lbfgs, or study (baseline)."),
    objective: str = typer.Option("intensity", help="Objective: intensity (Eq. 3.3)."),
    store: Path = typer.Option(Path("identify.sqlite"), help="SQLite store of every evaluation."),
    resume: bool = typer.Option(False, "--resume", help="Reuse the evaluations of an existing --store."),
    element_size: float = typer.Option(4.0, help="Element size of the mesh in mm."),
    smooth_mm: float = typer.Option(SMOOTH_MM, "--smooth-mm",
                                    help="Image model: Gaussian sigma in mm smoothing every image the objective "
                                         "reads (0: as given)."),
    tissues: str = typer.Option("skin,fat,muscle", help="Tissues whose (mu, alpha) are identified."),
    max_evaluations: int = typer.Option(100, help="Objective evaluations per start at most."),
    workers: int = typer.Option(0, help="Run the starts on this many local processes (0: one after the other)."),
    scheduler: str = typer.Option(None, help="dask.distributed scheduler address for the starts (e.g. tcp://host:8786)."),
    out: Path = typer.Option(Path("identification"), help="Output folder."),
) -> None:
    """Identify Ogden (mu, alpha) of the soft tissues from images under load."""
    try:
        loads, ts = _check(phantom, images, levels, start, method, objective, store, resume, element_size, out,
                           tissues, max_evaluations, smooth_mm)
        kind, n_workers = _executor_kind(workers, scheduler)
        try:
            check_executor(kind, n_workers, scheduler)
        except ValueError as exc:
            raise ValueError(f"--scheduler: {exc}" if scheduler else f"--workers: {exc}") from None
    except ValueError as exc:
        fail("identify", exc)
    from ..inverse import EvaluationStore, StoreError

    key = _key(phantom, images, loads, ts, element_size, smooth_mm)
    names = [f"{t}.{p}" for t in ts for p in ("mu", "alpha")]
    executor = make_executor(kind, n_workers, scheduler)
    try:
        executor.__enter__()  # a scheduler that cannot be reached ends here, before any work
    except (OSError, TimeoutError) as exc:
        fail("identify", f"--scheduler {scheduler}: cannot reach the dask scheduler ({exc})")
    try:
        try:
            EvaluationStore(store, key, names).close()  # a foreign store ends here, before any work
        except StoreError as exc:
            fail("identify", f"--store {exc}")
        _run(phantom, images, loads, ts, element_size, start, method, store, key, names, max_evaluations, out,
             executor, smooth_mm)
    finally:
        executor.__exit__(None, None, None)


def _run(phantom, images, loads, ts, element_size, start, method, store, key, names, max_evaluations, out, executor,
         smooth_mm=SMOOTH_MM):
    """Set up (in this process only when the starts run here), identify, write the outputs."""
    from ..inverse import EvaluationStore
    from ..inverse.identify import IdentificationError, identify

    t0 = time.perf_counter()

    def say(text):
        typer.echo(f"[{time.perf_counter() - t0:7.1f} s] {text}")

    serial = executor.kind == "serial"
    if serial:
        try:
            forward, obj, space, truth, mesh = _setup(phantom, images, loads, ts, element_size, say, smooth_mm)
        except ValueError as exc:
            fail("identify", f"setting up the identification failed: {exc}", code=1)
        mesh_doc = {"nodes": len(mesh.points), "cells": len(mesh.cells), "element_size_mm": element_size}
    else:  # the tasks build the problem; here only what names the parameters and the truth
        from ..studies.twin import truth_vector, twin_space

        space = twin_space(ts)
        truth = truth_vector(space) if phantom else None
        mesh_doc = {"element_size_mm": element_size}
        say(f"{executor.kind} executor ready; every start builds its own problem")
        say(image_model_line(smooth_mm))
    best = {}

    def progress(label, pt):
        n = best.setdefault(label, [0, None, None])
        n[0] += 1
        if pt.ok and (n[1] is None or pt.energy < n[1]):
            n[1], n[2] = pt.energy, pt.p
        e = f"E = {pt.energy:.6g}" if pt.ok else f"failed ({pt.error[:60]})"
        bp = ", ".join(f"{k} {v:.4g}" for k, v in zip(space.names, n[2])) if n[2] is not None else "-"
        src = "cached" if pt.cached else f"solve {pt.seconds:.1f} s"
        say(f"{label} #{n[0]}: {e} ({src}); best: {bp}")

    out.mkdir(parents=True, exist_ok=True)
    for stale in ("identification.json", "convergence.png", "compression_curves.png"):
        (out / stale).unlink(missing_ok=True)
    try:
        if not serial:
            result = _parallel(executor, (phantom, images, loads, ts, element_size, smooth_mm), space, start, method,
                               store, key, max_evaluations)
        else:
            with EvaluationStore(store, key, names) as st:
                result = identify(forward, obj, space, method=method, start=start, store=st,
                                  max_evaluations=max_evaluations, progress=progress)
    except IdentificationError as exc:
        (out / "identification.failed.json").write_text(json.dumps({"status": "failed", "reason": str(exc)}))
        fail("identify", exc, code=1)
    doc = {"status": "ok", **result.to_json(), "levels_N": loads, "store": str(store),
           "mesh": mesh_doc, "image_model": {"smooth_mm": float(smooth_mm)}}
    if truth is not None:
        doc["truth"] = dict(zip(space.names, map(float, truth)))
        doc["error_pct"] = {s.start: {n: 100 * (float(v) / float(t) - 1) for n, v, t in zip(space.names, s.p, truth)}
                            for s in result.starts}
    result.plot(out / "convergence.png")
    from ..studies.twin import compression_curves

    compression_curves(out / "compression_curves.png", result, space, truth)
    (out / "identification.json").write_text(json.dumps(doc, indent=2))  # last: the run is complete
    (out / "identification.failed.json").unlink(missing_ok=True)
    typer.echo(result.table())
    typer.echo(result.best.verdict)
    for f in result.failed:
        say(f"start {f.start} failed (recorded in identification.json): {f.error}")
    say(f"files in {out}")
