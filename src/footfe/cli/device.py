"""``footfe device ...``: the MRI loading device (protocol, piston calibration)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from . import app
from .checks import timed

device_app = typer.Typer(help="MRI loading device: pressures to pump, piston calibration (N, MPa, mm^2).", no_args_is_help=True)
app.add_typer(device_app, name="device")


def _read_pairs(path: Path):
    """(pressures MPa, forces N) of a calibration CSV with a header line; ``ValueError``
    in the user's words for a missing, empty or malformed file."""
    import warnings

    import numpy as np

    if path.is_dir():
        raise ValueError(f"{path}: is a folder; give the calibration CSV (pressure_MPa,force_N)")
    if not path.is_file():
        raise ValueError(f"{path}: no such calibration file")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # numpy's "input contained no data" is handled below
            data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except (OSError, ValueError, UnicodeDecodeError):
        raise ValueError(f"{path}: cannot read calibration pairs; expected a header line, then lines "
                         f"'pressure_MPa,force_N' with two numbers each") from None
    if data.size == 0:
        raise ValueError(f"{path}: no calibration pairs below the header; add lines 'pressure_MPa,force_N'")
    if data.shape[1] < 2:
        raise ValueError(f"{path}: calibration CSV needs two columns pressure_MPa,force_N")
    return data[:, 0], data[:, 1]


def _piston(csv: Optional[Path], area: float, name: str):
    from footfe.device.piston import PistonCalibration

    if csv is None:
        return PistonCalibration.nominal(area, name)
    p, f = _read_pairs(csv)
    return PistonCalibration.fit(p, f, name=name)


@device_app.command("protocol")
@timed("device protocol")
def protocol(
    scheme: Path = typer.Argument(..., help="Loading scheme JSON written by 'footfe gait --out'."),
    vertical_area: float = typer.Option(506.7, help="Vertical piston area (mm^2) when no calibration is given."),
    horizontal_area: float = typer.Option(285.0, help="Horizontal piston area (mm^2) when no calibration is given."),
    vertical_calibration: Optional[Path] = typer.Option(None, help="CSV pressure_MPa,force_N for the vertical piston."),
    horizontal_calibration: Optional[Path] = typer.Option(None, help="CSV pressure_MPa,force_N for the horizontal piston."),
    levels: str = typer.Option("25,50,75,100", help="Load levels in % of the scheme's GRF."),
) -> None:
    """Print the system pressures (MPa) to pump at each step of each load level."""
    import warnings

    from rich.console import Console
    from rich.table import Table

    from footfe.device.protocol import SealPressureWarning, build_protocol
    from footfe.gait.errors import GaitDataError
    from footfe.gait.scheme import LoadingScheme

    from .checks import fail, numbers

    console = Console()
    try:
        lv = numbers(levels, "--levels", "load levels in % of the scheme's GRF separated by commas, e.g. 25,50,75,100")
        if any(not 0 < v <= 150 for v in lv):
            raise ValueError(f"--levels: {levels!r}: each level must be a percentage above 0 and at most 150")
        sc = LoadingScheme.load_json(scheme)
        vp = _piston(vertical_calibration, vertical_area, "vertical piston")
        hp = _piston(horizontal_calibration, horizontal_area, "horizontal piston")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SealPressureWarning)
            prot = build_protocol(sc, vertical_piston=vp, horizontal_piston=hp, levels=lv)
    except (GaitDataError, ValueError) as exc:
        fail("device protocol", str(exc).removeprefix("build_protocol: "))
    console.print(
        f"subject {prot.subject}: 100 % = {prot.vertical:.1f} N vertical, {prot.horizontal:.1f} N shear; "
        f"rotating insert at {prot.insert_angle:.1f} deg (0 = toe->heel, 90 = medial->lateral)"
    )
    console.print(
        f"pistons: vertical {vp.area:.1f} mm^2 (R^2 {vp.r2:.4f}), horizontal {hp.area:.1f} mm^2 (R^2 {hp.r2:.4f})"
    )
    over = any(s.over_limit for s in prot.steps)  # the limit column only when it says something
    t = Table(title="Pumping steps")
    for col in ("level %", "step", "phase", "vertical N", "vertical MPa", "shear N", "shear MPa") + (("",) if over else ()):
        t.add_column(col)
    for s in prot.steps:
        row = [f"{s.level:g}", str(s.step), s.phase, f"{s.vertical_n:.1f}", f"{s.vertical_mpa:.3f}",
               f"{s.horizontal_n:.1f}", f"{s.horizontal_mpa:.3f}"]
        t.add_row(*row, *(("[red]> 3.45 MPa[/red]" if s.over_limit else "",) if over else ()))
    console.print(t)
    for w in prot.warnings:
        console.print(f"[yellow]warning:[/yellow] {w}")


@device_app.command("calibrate")
@timed("device calibrate")
def calibrate(
    pairs: Path = typer.Argument(..., help="CSV with header, columns pressure_MPa,force_N."),
    through_origin: bool = typer.Option(False, help="Fit force = area * pressure without intercept."),
) -> None:
    """Fit a piston calibration line: slope = piston area (mm^2), intercept (N), R^2."""
    from footfe.device.piston import PistonCalibration

    from .checks import fail

    try:
        p, f = _read_pairs(pairs)
        cal = PistonCalibration.fit(p, f, through_origin=through_origin, name=str(pairs))
    except ValueError as exc:
        fail("device calibrate", exc)
    typer.echo(f"area {cal.area:.2f} mm^2  intercept {cal.intercept:.2f} N  R^2 {cal.r2:.5f}  n {cal.n}")


@device_app.command("strain")
@timed("device strain")
def strain(
    volumes: list[str] = typer.Argument(..., help="LEVEL=LABELS pairs, e.g. 0=unloaded.nii.gz 50=half.nii.gz (label table JSON beside each)."),
    bone: str = typer.Option("MT2", help="Bone whose sub-bone tissue thickness is measured."),
    unloaded: str = typer.Option("0", help="Level of the unloaded reference volume."),
) -> None:
    """Tissue thickness under a bone (mm) and its Eq. 2.1 thickness strain (%) per load level."""
    from rich.console import Console
    from rich.table import Table

    from footfe.device.thickness import thickness_series
    from footfe.imaging.io import read_labels

    from .checks import fail

    console = Console()
    try:
        vols, table = {}, None
        for item in volumes:
            level, sep, path = item.partition("=")
            if not sep or not path:
                raise ValueError(f"{item!r}: give LEVEL=PATH, e.g. 0=unloaded.nii.gz")
            img, table = read_labels(path, required=())
            vols[level.strip()] = img
        out = thickness_series(vols, table, bone=bone, unloaded=unloaded)
    except (ValueError, OSError) as exc:
        fail("device strain", exc)
    t = Table(title=f"Soft tissue under {bone} (Eq. 2.1: eps = 100 (t0 - ti) / t0)")
    for col in ("level", "thickness mm", "strain %"):
        t.add_column(col)
    for level, row in out.items():
        t.add_row(level, f"{row['thickness_mm']:.2f}", f"{row['strain_pct']:.1f}")
    console.print(t)
