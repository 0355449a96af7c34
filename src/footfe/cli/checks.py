"""Checks shared by the footfe commands (registers no command): one-line errors, option
parsing with context, output paths, the mesh volume warning, and :func:`timed`, the
whole-command time line every quick command ends with.

Every check runs before any heavy work (imaging, meshing, solving) and ends the command
with :func:`fail`: one line on stderr in the user's words, exit code 2.

Example
-------
>>> from footfe.cli.checks import numbers
>>> numbers("25, 50,75", "--levels", "load levels in %")
[25.0, 50.0, 75.0]
"""

from __future__ import annotations

import functools
import math
import os
import time
from pathlib import Path

import typer

#: element size (mm) that keeps every tissue and bone of the default phantom within 2 %
#: of its label volume (docs/mesh.md: 2.026 mm, 26k hexahedra, worst PH3 -1.5 %)
SIZE_WITHIN_2PCT = 2.0
#: relative volume error above which a mesh gets a warning
VOLUME_WARN = 0.10


def fail(command: str, message: str, code: int = 2):
    """End ``footfe <command>`` with one line on stderr and exit ``code`` (2: bad input)."""
    typer.echo(f"footfe {command}: {' '.join(str(message).split())}", err=True)
    raise typer.Exit(code)


def timed(command: str):
    """Decorator for a command function: when it returns normally, one line
    ``footfe <command>: whole command X.X s`` on stderr (stdout stays clean for JSON).

    The time runs from the command function's start (argument checks, imports of the heavy
    libraries, the work, the output files) to its end; a command that fails with
    :func:`fail` prints only its error line. The signature is kept (typer reads it).
    """

    def deco(fn):
        @functools.wraps(fn)
        def wrapper(*args, **kwargs):
            t0 = time.perf_counter()
            out = fn(*args, **kwargs)
            typer.echo(f"footfe {command}: whole command {time.perf_counter() - t0:.1f} s", err=True)
            return out

        return wrapper

    return deco


def warn(message: str) -> None:
    """One ``warning:`` line on stderr."""
    typer.echo(f"warning: {' '.join(str(message).split())}", err=True)


def numbers(text: str, option: str, what: str, count: int | None = None) -> list[float]:
    """Comma-separated finite numbers; ``ValueError`` naming ``option`` and the bad item."""
    items = [t.strip() for t in str(text).split(",")]
    out = []
    for t in items:
        try:
            v = float(t)
        except ValueError:
            raise ValueError(f"{option}: {t!r} is not a number; expected {what}") from None
        if not math.isfinite(v):
            raise ValueError(f"{option}: {t!r} is not a finite number; expected {what}")
        out.append(v)
    if count is not None and len(out) != count:
        raise ValueError(f"{option}: got {len(out)} value(s) in {text!r}; expected {what}")
    return out


def positive(value, option: str, unit: str, integer: bool = False) -> None:
    """``ValueError`` unless ``value`` is a positive (integer) number."""
    if value is None:
        return
    if not (math.isfinite(value) and value > 0) or (integer and int(value) != value):
        kind = "a positive whole number" if integer else "a positive number"
        raise ValueError(f"{option} must be {kind}{' of ' + unit if unit else ''}, got {value:g}")


def _writable_ancestor(path: Path) -> Path:
    p = path.absolute().parent
    while not p.exists():
        p = p.parent
    return p


def output_file(path: Path | None, option: str) -> None:
    """``ValueError`` unless ``path`` can be written as a file (its folder must exist)."""
    if path is None:
        return
    if path.is_dir():
        raise ValueError(f"{option} {path}: is a folder; give a file name")
    parent = path.absolute().parent
    if parent.exists() and not parent.is_dir():
        raise ValueError(f"{option} {path}: {parent} is a file, not a folder")
    if not parent.is_dir():
        raise ValueError(f"{option} {path}: the folder {parent} does not exist; create it first")
    if not os.access(parent, os.W_OK):
        raise ValueError(f"{option} {path}: cannot write in {parent} (no permission)")


def mesh_file(path: Path | None, option: str = "--mesh") -> None:
    """``ValueError`` unless ``path`` (None: the phantom) is an existing mesh file of a
    type footfe reads (:data:`footfe.mesh.io.MESH_FORMATS`)."""
    if path is None:
        return
    from ..mesh.io import MESH_FORMATS  # here, not at the top: keeps `footfe --help` fast

    suffixes = tuple(MESH_FORMATS)
    if path.is_dir():
        raise ValueError(f"{option} {path}: is a folder, give a mesh file ({', '.join(suffixes)})")
    if path.suffix.lower() not in suffixes:
        raise ValueError(f"{option} {path}: unsupported mesh file type {path.suffix!r}; use {', '.join(suffixes)}")
    if not path.is_file():
        raise ValueError(f"{option} {path}: no such file")


def scenario_mesh(command: str, mesh: Path | None, n_cells: int, element_size: float | None):
    """The phantom mesh (with its volume warning) or the mesh file ``mesh`` (checked by
    :func:`mesh_file`; a file that does not read ends the command with exit 2)."""
    if mesh is None:
        return phantom_mesh(command, element_size, n_cells)
    from ..mesh.io import read_mesh

    try:
        return read_mesh(mesh, standard_sets=True)
    except (ValueError, OSError) as exc:
        fail(command, exc)


def output_folder(path: Path, option: str) -> None:
    """``ValueError`` unless ``path`` is (or can be created as) a writable folder."""
    if path.exists() and not path.is_dir():
        raise ValueError(f"{option} {path}: is an existing file, not a folder; give a folder name")
    base = path if path.is_dir() else _writable_ancestor(path)
    if not base.is_dir():
        raise ValueError(f"{option} {path}: {base} is a file, cannot create a folder below it")
    if not os.access(base, os.W_OK):
        raise ValueError(f"{option} {path}: cannot write in {base} (no permission)")


def volume_warnings(mesh) -> list[str]:
    """Warnings for tissues / bones whose mesh volume is off by more than 10 % of the label
    volume (from ``mesh.quality``, the report :func:`footfe.mesh.from_labels` attaches)."""
    q = getattr(mesh, "quality", None)
    if q is None or not getattr(q, "label_volume", None):
        return []
    err = q.volume_error()
    bad = sorted((k for k, e in err.items() if abs(e) > VOLUME_WARN), key=lambda k: err[k])
    if not bad:
        return []
    listed = ", ".join(f"{k} {100 * err[k]:+.0f} %" for k in bad)
    return [f"at element size {q.element_size:.3g} mm the mesh volume of {listed} is off by more than "
            f"{100 * VOLUME_WARN:.0f} % from the labels; --element-size {SIZE_WITHIN_2PCT:g} (about 26000 cells) "
            f"keeps every tissue and bone of the phantom (labels at 0.5 mm) within 2 % (docs/mesh.md)"]


def phantom_mesh(command: str, element_size: float | None = None, n_cells: int = 26_000, spacing: float = 0.5,
                 announce: bool = False):
    """The default phantom meshed for ``footfe <command>``
    (:func:`footfe.studies.default_mesh`), its volume warnings on stderr; a meshing failure
    ends the command with one line (exit 1). ``announce``: say on stderr that it is
    meshing (tens of seconds), for commands whose progress goes to stderr."""
    from ..studies import default_mesh

    size = f"at {element_size:g} mm" if element_size is not None else f"to about {n_cells} cells"
    if announce:
        typer.echo(f"footfe {command}: meshing the phantom {size}", err=True)
    try:
        m = default_mesh(element_size=element_size, n_cells=n_cells, spacing=spacing)
    except ValueError as exc:
        fail(command, f"meshing the phantom failed: {exc}", code=1)
    for w in volume_warnings(m):
        warn(w)
    return m


def angles_option(path) -> dict | None:
    """The joint angles (rad) of ``--angles FILE`` (a ``footfe bone-config`` result), read and
    checked before any heavy work (``ValueError`` naming ``--angles``); None without it."""
    if path is None:
        return None
    from ..studies.bone_config import read_angles

    try:
        return read_angles(path)
    except ValueError as exc:
        raise ValueError(f"--angles: {exc}") from None


def angles_in_mesh(command: str, angles: dict | None, mesh) -> None:
    """End ``footfe <command>`` with one line (exit 2) when ``--angles`` names a joint whose
    bones the ``mesh`` lacks (a coarser mesh loses phalanges)."""
    if not angles:
        return
    from ..model.joints import study_joints

    present = {j.name for j in study_joints(mesh)}
    missing = [j for j in angles if j not in present]
    if missing:
        fail(command, f"--angles: the mesh has no bones for joint(s) {', '.join(missing)} (it has "
                      f"{', '.join(sorted(present))}); mesh at the element size of the bone-config run")


def executor_option(executor: str, workers, scheduler) -> None:
    """``ValueError`` naming ``--executor`` unless :func:`footfe.analysis.executor.check_executor`
    accepts the executor options (cheap: before any heavy work)."""
    from ..analysis.executor import check_executor

    try:
        check_executor(executor, workers, scheduler)
    except ValueError as exc:
        raise ValueError(f"--executor {executor}: {exc}") from None


def study_options(executor: str, workers, scheduler, angles, out) -> dict | None:
    """The options the phantom study commands share, checked before any heavy work
    (``ValueError`` naming the option): the executor, ``--angles FILE`` and the ``--out``
    folder; returns the joint angles (rad) or None."""
    executor_option(executor, workers, scheduler)
    joint_angles = angles_option(angles)
    if out is not None:
        output_folder(out, "--out")
    return joint_angles


def phantom_at_angles(command: str, element_size: float, spacing: float, angles: dict | None):
    """The phantom meshed for ``footfe <command>`` (announced on stderr, see
    :func:`phantom_mesh`), the command ended with one line when ``angles`` name a joint it
    lacks (:func:`angles_in_mesh`)."""
    mesh = phantom_mesh(command, element_size, spacing=spacing, announce=True)
    angles_in_mesh(command, angles, mesh)
    return mesh


def progress(command: str):
    """``say(message)``: one progress line ``footfe <command>: message`` on stderr."""
    def say(message: str) -> None:
        typer.echo(f"footfe {command}: {message}", err=True)

    return say


def json_with_cells(result, mesh):
    """``write(path)`` for :func:`write_files`: ``result.to_json()`` with the mesh's cell
    count added as ``mesh_cells``."""
    import json

    def write(path: Path) -> None:
        doc = json.loads(result.to_json())
        doc["mesh_cells"] = int(mesh.n_cells)
        path.write_text(json.dumps(doc, indent=1))

    return write


def write_files(out: Path, writers: dict) -> None:
    """Write a set of output files into ``out``: ``writers`` maps file name -> ``write(path)``;
    all are written into a temporary folder inside ``out`` first and moved in the given
    order (the last one, e.g. the JSON, marks a complete set), so a failure leaves no partial set."""
    import tempfile

    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out) as tmp:
        for name, write in writers.items():
            write(Path(tmp) / name)
        for name in writers:
            (Path(tmp) / name).replace(out / name)


def solve_errors() -> tuple:
    """The exceptions a command ends with one line on (exit 1) when its solves fail: a
    solve that does not converge, a contact that never forms, a failed executor task, a
    bad value found late, a file error (imported here, when a command has its arguments)."""
    from ..analysis.executor import TaskFailed
    from ..solve import SolveFailed
    from ..solve.items import NoContactError

    return SolveFailed, NoContactError, TaskFailed, ValueError, OSError
