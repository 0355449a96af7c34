"""``footfe study run | init`` and ``footfe demo``: the whole study from one TOML file to
one ``report.html``.

``footfe study run FILE --out DIR`` checks the study file whole (one line naming the key
or file, exit 2), then runs the stages (:mod:`footfe.studies.pipeline`; cached ones are
read back), shows a live progress display (``--quiet``: none) and writes
``DIR/study.log``, the stage folders, ``DIR/report.html`` and ``DIR/provenance.json``.
``footfe demo`` runs the built-in default study on the phantom at a coarse size with every
section on at a demo scale (:mod:`footfe.studies.demo`); when
the gait-lab example files sit beside the checkout (``../shared/data``) it uses a C3D
trial and the MUN104 footprint from there. Every command prints its total time.
"""

from __future__ import annotations

import time
from pathlib import Path

import typer

from . import app
from .checks import fail, numbers, output_folder, positive

study_app = typer.Typer(help="Run a whole study described by a TOML file, or write a default one.",
                        no_args_is_help=True)
app.add_typer(study_app, name="study")

#: Example gait-lab files used by ``footfe demo`` when found in a ``shared/data`` folder.
DEMO_C3D = "c3d/PiG_Motion3_FF.c3d"
DEMO_FOOTPRINT = "pressure/MUN104.h5.zip"


def _check_out(command: str, out: Path) -> None:
    try:
        output_folder(out, "--out")
    except ValueError as exc:
        fail(command, exc)


def _input_files(config: dict) -> dict:
    from footfe.studies.pipeline import file_hash

    out = {}
    for keys in config.values():
        for v in keys.values():
            for p in (v if isinstance(v, list) else [v]):
                if isinstance(p, Path) and p.exists():
                    out[str(p)] = file_hash(p)
    return out


def run_study(command: str, config: dict, out: Path, study_file: Path | None, quiet: bool) -> None:
    """Run a checked study into ``out`` and write the report (exit 1 with one line if a
    stage fails; no ``report.html`` is left then). An optional stage that fails leaves its
    section marked failed with the reason, the other sections are written, the report says
    at its top that it is incomplete, and the command exits 1."""
    import json

    from footfe.gait import GaitDataError
    from footfe.report import build_report, provenance
    from footfe.solve import SolveFailed
    from footfe.solve.items import NoContactError
    from footfe.studies.pipeline import STAGES, file_hash, run_pipeline
    from footfe.studies.progress import Progress
    from footfe.studies.stages import REPORT_TITLES  # noqa: F401  (registers the built-in stages)

    t0 = time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    for stale in ("report.html", "provenance.json"):  # a failed run must not leave an old, complete-looking report
        (out / stale).unlink(missing_ok=True)
    progress = Progress(out / "study.log", live=not quiet, quiet=quiet)
    progress.message(f"footfe {command}: output in {out}")
    try:
        res = run_pipeline(config, out, progress=progress)
    except Exception as exc:  # every failure ends in one line; the traceback goes to the log
        import traceback

        progress.log_only(traceback.format_exc())
        progress.close()
        what = "" if isinstance(exc, (SolveFailed, NoContactError, GaitDataError, ValueError, OSError)) \
            else f"{type(exc).__name__}: "
        fail(command, f"the {progress.state['stage']} stage failed: {what}{exc} (log: {out / 'study.log'})", 1)
    files = _input_files(config)
    if study_file is not None:
        files[str(study_file)] = file_hash(study_file)
    wall = time.perf_counter() - t0
    prov = provenance(config, files, res.records, wall, study_file)
    (out / "provenance.json").write_text(json.dumps(prov, indent=1, default=str))
    report = build_report(out, [st.key for st in STAGES], prov, title=config["study"]["name"])
    n_cached = sum(1 for r in res.records.values() if r.get("cached"))
    n_done = sum(1 for r in res.records.values() if r.get("status") == "done")
    failed = res.failed
    progress.message(f"report written: {report}" + (" (incomplete)" if failed else ""))
    progress.close()
    summary = (f"{n_done} stage(s) computed, {n_cached} cached; report {report}; "
               f"total {time.perf_counter() - t0:.1f} s")
    if failed:
        what = "; ".join(f"{k}: {why}" for k, why in failed.items())
        fail(command, f"{len(failed)} stage(s) failed ({what}); {summary} (incomplete; log: {out / 'study.log'})", 1)
    typer.echo(f"footfe {command}: {summary}")


def _load(command: str, path: Path) -> dict:
    from footfe.studies.studyfile import StudyFileError, load_study

    if not path.is_file():
        fail(command, f"study file {path} does not exist", 2)
    if path.suffix.lower() != ".toml":
        # any text without tables reads as the default study: a wrong file would run it
        fail(command, f"study file {path}: not a .toml file; give one written by 'footfe study init'", 2)
    try:
        return load_study(path)
    except StudyFileError as exc:
        fail(command, str(exc), 2)


@study_app.command("run")
def study_run(
    file: Path = typer.Argument(..., help="Study file (TOML), e.g. from 'footfe study init'."),
    out: Path = typer.Option(..., "--out", "-o", help="Output folder: stage folders, log, report.html."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress display (the log file is still written)."),
) -> None:
    """Run the study a TOML file describes; cached stages are not recomputed."""
    config = _load("study run", file)
    _check_out("study run", out)
    run_study("study run", config, out, file.resolve(), quiet)


@study_app.command("init")
def study_init(
    file: Path = typer.Argument(..., help="Where to write the commented default study file."),
    force: bool = typer.Option(False, "--force", help="Overwrite an existing file."),
) -> None:
    """Write the default study file (the phantom study), every key commented."""
    from footfe.studies.studyfile import default_text

    t0 = time.perf_counter()
    if file.exists() and not force:
        fail("study init", f"{file} exists (use --force to overwrite)", 2)
    file.parent.mkdir(parents=True, exist_ok=True)
    file.write_text(default_text())
    typer.echo(f"footfe study init: wrote {file}; run it with 'footfe study run {file} --out DIR' "
               f"({time.perf_counter() - t0:.2f} s)")


def _demo_data() -> Path | None:
    here = Path(__file__).resolve()
    for base in (Path.cwd().parent / "shared" / "data", here.parents[3].parent / "shared" / "data"):
        if (base / DEMO_C3D).is_file() and (base / DEMO_FOOTPRINT).is_file():
            return base
    return None


@app.command()
def demo(
    out: Path = typer.Option(Path("footfe_demo"), "--out", "-o", help="Output folder (report.html inside)."),
    element_size: float = typer.Option(5.0, help="Phantom element size (mm); 5 is coarse (~2k cells)."),
    loads: str = typer.Option("75,150,225,300", help="MRI experiment plate forces (N), comma separated."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress display."),
) -> None:
    """The phantom study at a coarse size and demo scale, every section, into OUT/report.html (a few minutes)."""
    from footfe.studies.demo import demo_text
    from footfe.studies.studyfile import StudyFileError, load_study

    try:
        positive(element_size, "--element-size", "mm")
        forces = numbers(loads, "--loads", "plate forces in N separated by commas, e.g. 75,150,225,300")
        for f in forces:
            if not f > 0:
                raise ValueError(f"--loads: {f:g} N is not a positive plate force; give e.g. 75,150,225,300")
        output_folder(out, "--out")
    except ValueError as exc:
        fail("demo", exc)
    data = _demo_data()
    gait = None
    if data is not None:
        gait = {"source": "files", "c3d": [str(data / DEMO_C3D)], "footprint": str(data / DEMO_FOOTPRINT)}
    out.mkdir(parents=True, exist_ok=True)
    study_file = out / "study.toml"
    study_file.write_text(demo_text(element_size, forces, gait))
    try:
        config = load_study(study_file)
    except StudyFileError as exc:
        fail("demo", str(exc), 2)
    run_study("demo", config, out, study_file.resolve(), quiet)
