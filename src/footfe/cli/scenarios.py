"""``footfe mri-experiment`` and ``footfe gait-instant``: the study's two scenarios on
the default phantom (or a mesh file), VTU per load level plus ``summary.json``.

Every option is checked before the mesh is built or read (:mod:`footfe.cli.checks`);
bad input ends the command with one line and exit code 2. A solve that fails leaves
``summary.json`` with ``"status": "failed"`` and the reason beside whatever step files
were written, and exits 1.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import typer

from . import app
from .checks import fail, mesh_file, numbers, output_folder, positive, scenario_mesh

#: largest joint angle accepted (rad): a right angle; larger values are degrees by mistake
MAX_ANGLE = math.pi / 2


def _check_common(mesh: Path | None, n_cells: int, element_size: float | None, increments: int, out: Path) -> None:
    positive(n_cells, "--n-cells", "", integer=True)
    positive(element_size, "--element-size", "mm")
    positive(increments, "--increments", "", integer=True)
    mesh_file(mesh)
    output_folder(out, "--out")


def _failed_summary(out: Path, command: str, reason: str) -> None:
    """Mark the output folder as a failed run (only if the run created or used it, and
    unless the run's own summary writer already marked it, with the converged steps)."""
    import json

    if not out.is_dir():
        return
    try:
        if json.loads((out / "summary.json").read_text()).get("status") == "failed":
            return
    except (OSError, ValueError):
        pass
    partial = sorted(str(p) for p in out.glob("*.vtu"))
    doc = {"status": "failed", "command": f"footfe {command}", "reason": reason,
           "partial_files": partial}
    (out / "summary.json").write_text(json.dumps(doc, indent=2))


def _solve(command: str, run, out: Path):
    """Run a scenario. Lost contact or a failed solve: ``summary.json`` with status
    "failed" and the reason in ``out`` (if it exists), one line on stderr, exit code 1."""
    from ..solve.items import NoContactError
    from ..solve import SolveFailed

    try:
        return run()
    except (ValueError, NoContactError, SolveFailed) as exc:
        reason = " ".join(str(exc).split())
        _failed_summary(out, command, reason)
        where = f"; {out / 'summary.json'} says status failed" if out.is_dir() else ""
        fail(command, f"solve failed: {reason}{where}", code=1)
    except BaseException as exc:  # unknown failure: mark the folder, keep the traceback
        _failed_summary(out, command, f"{type(exc).__name__}: {exc}")
        raise


def _report(result, out: Path, started: float, grf=None) -> None:
    from rich.console import Console

    con = Console()
    for s in result.summaries:
        line = f"{s['name']}: {s.get('newton_iterations', '?')} Newton iterations"
        if "plate_force_balance_rel" in s:
            line += f", plate force balance {s['plate_force_balance_rel']:.2e}"
        if "grf_balance_rel" in s:
            line += f", GRF balance {s['grf_balance_rel']:.2e}, moment balance {s.get('moment_balance_rel', float('nan')):.2e}"
        con.print(line)
    if grf is not None:
        con.print(f"GRF applied: ML {grf[0]:g} N (towards lateral), AP {grf[1]:g} N (anterior), V {grf[2]:g} N (up)")
    total = time.perf_counter() - started
    con.print(f"wall time {total:.1f} s for the whole command (meshing, solve {result.wall_s:.1f} s, output); "
              f"files in {out}")


@app.command("mri-experiment")
def mri_experiment_cmd(
    out: Path = typer.Option(Path("mri_experiment"), help="Output folder (VTU per load level, summary.json)."),
    loads: str = typer.Option("75,150,225,300", help="Plate forces in N, comma separated."),
    mesh: Path = typer.Option(None, help="Mesh file (Abaqus .inp / meshio); default: the phantom."),
    n_cells: int = typer.Option(26000, help="Approximate phantom element count."),
    element_size: float = typer.Option(None, help="Phantom element size in mm (overrides --n-cells)."),
    increments: int = typer.Option(8, help="1 / size of the first increment of the first level (later levels start as one increment; all adapt)."),
    bones: str = typer.Option("rest", help="rest: bones kept at their unloaded pose (the study); free: bones turn on their TMT / MTP joints (zero moment) until plate, cast and tissue balance."),
) -> None:
    """Scenario A: the foot between the fixed dorsal cast and the force-controlled plate."""
    started = time.perf_counter()
    try:
        forces = tuple(numbers(loads, "--loads", "plate forces in N separated by commas, e.g. 75,150,225,300"))
        for f in forces:
            if not f > 0:
                raise ValueError(f"--loads: {f:g} N is not a positive plate force; give e.g. 75,150,225,300")
        if bones not in ("rest", "free"):
            raise ValueError(f"--bones must be rest or free, got {bones!r}")
        _check_common(mesh, n_cells, element_size, increments, out)
    except ValueError as exc:
        fail("mri-experiment", exc)
    from ..studies import mri_experiment

    m = scenario_mesh("mri-experiment", mesh, n_cells, element_size)
    kind = "free" if bones == "free" else "poses"
    res = _solve("mri-experiment", lambda: mri_experiment(m, loads_N=forces, increments=increments, out_dir=out,
                                                          bones=kind), out)
    _report(res, out, started)


def _grf_from_scheme(path: Path) -> tuple[tuple[float, float, float], str]:
    """(ML, AP, V) in N and a line describing the instant, from a ``footfe gait`` scheme."""
    from ..gait.scheme import LoadingScheme

    sc = LoadingScheme.load_json(path)
    m = sc.mean
    missing = [k for k in ("ml_N", "ap_N", "vertical_N") if m.get(k) is None]
    if missing:
        raise ValueError(f"--scheme {path}: the loading scheme has no {', '.join(missing)} (a scheme from pressure "
                         f"only has no shear); give --grf ML,AP,V instead")
    try:
        g = tuple(float(m[k]) for k in ("ml_N", "ap_N", "vertical_N"))
    except (TypeError, ValueError):
        g = (math.nan,) * 3
    bad = [k for k, v in zip(("ML", "AP", "vertical"), g) if not math.isfinite(v)]
    if bad:
        raise ValueError(f"--scheme {path}: the {', '.join(bad)} force of the loading scheme is not a number")
    pct = m.get("percent_stance")
    what = (f"subject {sc.subject}, {sc.n_trials} trial(s), instant: {sc.instant or 'unknown'}"
            + (f" at {pct:.1f} % of stance" if pct is not None else ""))
    return g, what


@app.command("gait-instant")
def gait_instant_cmd(
    out: Path = typer.Option(Path("gait_instant"), help="Output folder (VTU, summary.json)."),
    grf: str = typer.Option(None, help="GRF ML,AP,V in N: medio-lateral (+ lateral), antero-posterior (+ anterior), vertical (> 0); default 11,13,485."),
    scheme: Path = typer.Option(None, help="Take the GRF from this 'footfe gait --out' loading scheme JSON (mean over its trials)."),
    angle: list[str] = typer.Option([], help="Joint angle NAME=RAD, e.g. MTP1=0.35 (repeatable; TMT1-5, MTP1-5)."),
    mat: bool = typer.Option(False, help="Stand on a 12.7 mm poron foam mat instead of the rigid floor."),
    mesh: Path = typer.Option(None, help="Mesh file; default: the phantom."),
    n_cells: int = typer.Option(26000, help="Approximate phantom element count."),
    element_size: float = typer.Option(None, help="Phantom element size in mm (overrides --n-cells)."),
    increments: int = typer.Option(5, help="Load increments."),
) -> None:
    """Scenario B: a gait instant, GRF on the midfoot, prescribed TMT/MTP joint angles."""
    started = time.perf_counter()
    from ..gait.errors import GaitDataError

    expected = "three numbers ML,AP,V in N with V > 0, e.g. 11,13,485"
    try:
        if grf is not None and scheme is not None:
            raise ValueError("give either --grf or --scheme, not both")
        if scheme is not None:
            g, what = _grf_from_scheme(scheme)
        else:
            g, what = tuple(numbers(grf or "11,13,485", "--grf", expected, count=3)), None
        if not g[2] > 0:
            raise ValueError(f"--grf: the vertical force must be positive (up), got {g[2]:g} N; expected {expected}")
        from ..model.joints import JOINTS

        angles = {}
        for a in angle:
            name, sep, value = a.partition("=")
            name = name.strip().upper()
            if not sep or name not in JOINTS:
                raise ValueError(f"--angle {a!r}: expected NAME=RAD with NAME one of {', '.join(JOINTS)}")
            rad = numbers(value, f"--angle {name}", "an angle in radians, e.g. MTP1=0.35", count=1)[0]
            if abs(rad) > MAX_ANGLE:
                raise ValueError(f"--angle {name}={value}: {rad:g} rad is more than a right angle; angles are in "
                                 f"radians (0.35 rad = 20 deg)")
            angles[name] = rad
        _check_common(mesh, n_cells, element_size, increments, out)
    except (ValueError, GaitDataError) as exc:
        fail("gait-instant", exc)
    from ..model.spec import FoamMat
    from ..studies import gait_instant

    if what:
        typer.echo(f"GRF from {scheme}: ML {g[0]:.1f} N, AP {g[1]:.1f} N, V {g[2]:.1f} N ({what})")
    m = scenario_mesh("gait-instant", mesh, n_cells, element_size)
    res = _solve("gait-instant", lambda: gait_instant(m, grf_N=g, joint_angles=angles, mat=FoamMat() if mat else None,
                                                     increments=increments, out_dir=out), out)
    _report(res, out, started, g)
