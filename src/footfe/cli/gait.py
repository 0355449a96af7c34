"""``footfe gait``: trials -> table of loading instants (peak MTH pressure, or the push-off
maximum of Fz without pressure) and the subject's loading scheme."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from . import app
from .options import PRESSURE_FORMATS, pitch_option, pressure_format_option, side_option
from .checks import timed


def _trial_table(subject: str, results) -> "object":
    """The per-trial table: the title says what the instant is; empty columns dropped."""
    from rich.table import Table

    instants = {r.instant for _, r in results}
    title = f"Trials of {subject} (instant: {instants.pop() if len(instants) == 1 else 'see the instant column'})"
    cols = {
        "trial": [r.name for _, r in results],
        "plate": [str(pl.index + 1) for pl, _ in results],
        "% stance": [f"{r.percent_stance:.1f}" for _, r in results],
        "V N": [f"{r.grf.vertical:.1f}" for _, r in results],
        "AP N": [f"{r.grf.ap:.1f}" for _, r in results],
        "ML N": [f"{r.grf.ml:.1f}" for _, r in results],
        "H N": [f"{r.grf.horizontal:.1f}" for _, r in results],
        "angle": [f"{r.grf.angle:.1f}" for _, r in results],
        "MTH kPa": ["" if r.peak_mth_pressure is None else f"{r.peak_mth_pressure:.0f} {r.peak_mth_region}"
                    for _, r in results],
        "lag s": ["" if r.sync is None else f"{r.sync.lag:.4f}" for _, r in results],
    }
    cols = {k: v for k, v in cols.items() if any(v)}
    t = Table(title=title, caption="V vertical, AP antero-posterior, ML medio-lateral (N); angle of the shear (deg)")
    for k in cols:
        t.add_column(k, overflow="fold")
    for row in zip(*cols.values()):
        t.add_row(*row)
    return t


@app.command()
@timed("gait")
def gait(
    trial_files: list[Path] = typer.Argument(..., metavar="TRIAL.c3d...", help="C3D force-plate trials of one subject (first steps)."),
    pressure: Optional[list[Path]] = typer.Option(None, "--pressure", "-p", help="Pressure file per trial, in trial order (repeat the option)."),
    pressure_format: str = pressure_format_option(),
    layout: Optional[Path] = typer.Option(None, help="Sensor layout CSV (sensor,x_mm,y_mm,area_mm2) for pedar insoles."),
    side: str = side_option(),
    plate: Optional[int] = typer.Option(None, help="1-based force plate; default: largest vertical impulse."),
    foot_angle: Optional[float] = typer.Option(None, help="Foot axis (heel -> 2nd toe) angle in the lab x-y plane from +x towards +y (deg); default: footprint or COP path."),
    pressure_angle: float = typer.Option(0.0, help="Angle (deg) of the pressure plate's row axis from lab +x towards +y."),
    threshold: float = typer.Option(20.0, help="Stance threshold (N)."),
    stance_from: str = typer.Option("plate", help="Stance (and % of stance) from the plate's Fz or the pressure sum: plate or pressure."),
    sync: str = typer.Option("auto", help="auto, time (shared clock) or xcorr (align pressure sum with Fz); auto = time if the pressure covers the stance."),
    inclination: Optional[list[float]] = typer.Option(None, help="Sagittal GRF inclination from video (deg), one or one per trial."),
    pitch: Optional[float] = pitch_option(),
    rate: Optional[float] = typer.Option(None, help="Frame rate (Hz) for array pressure files."),
    subject: str = typer.Option("subject", help="Subject name in the scheme."),
    device_pressure: Optional[Path] = typer.Option(None, help="In-device pressure recording, for the Table 2.3 comparison."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Write the loading scheme JSON here."),
    csv: Optional[Path] = typer.Option(None, help="Write the Table 2.2 CSV here."),
    table23: Optional[Path] = typer.Option(None, help="Write the Table 2.3 CSV here (needs --device-pressure)."),
    zero: bool = typer.Option(True, "--zero/--no-zero", help="Subtract the plate baseline of the FORCE_PLATFORM:ZERO frames when they are valid and unloaded."),
    force_units: Optional[str] = typer.Option(None, help="Take the plate channels as N (or kN), moments as N mm, whatever ANALOG:UNITS says (e.g. 'V' already scaled to N); warns."),
    length_units: Optional[str] = typer.Option(None, help="Take the plate geometry as mm, cm or m, whatever POINT:UNITS says; warns."),
) -> None:
    """Analyse gait trials: per-trial loading instant and GRF, and the subject's loading scheme.

    The instant is that of peak MTH pressure; without a pressure recording, the push-off
    maximum of the vertical force (the tables and the JSON say which). Units: N, kPa,
    deg, % of stance.
    """
    import math

    from rich.console import Console
    from rich.table import Table

    from footfe.gait.c3d_units import FORCE_CHOICES, LENGTH_CHOICES
    from footfe.gait.errors import GaitDataError
    from footfe.gait.forceplate import pick_plate, read_c3d_forceplates
    from footfe.gait.grf import FootFrame
    from footfe.gait.masks import foot_masks
    from footfe.gait.scheme import (
        QUANTITIES,
        LoadingScheme,
        device_peak_mth,
        format_mean_sd,
        table_2_3,
        write_table_2_2_csv,
        write_table_2_3_csv,
    )
    from footfe.gait.pressure_io import read_pressure_file
    from footfe.gait.trial import analyse_trial

    from .checks import fail, output_file, positive, warn

    try:  # every option before any file is read
        if side not in ("left", "right"):
            raise GaitDataError(f"--side must be left or right, got {side!r}")
        if pressure and len(pressure) != len(trial_files):
            raise GaitDataError(f"{len(pressure)} pressure files for {len(trial_files)} trials; give one per trial")
        if inclination and len(inclination) not in (1, len(trial_files)):
            raise GaitDataError(f"--inclination: give one value or one per trial ({len(trial_files)})")
        if table23 is not None and device_pressure is None:
            raise GaitDataError("--table23 needs an in-device recording (--device-pressure)")
        if force_units is not None and force_units not in FORCE_CHOICES:
            raise GaitDataError(f"--force-units {force_units!r}: use {' or '.join(FORCE_CHOICES)}")
        if length_units is not None and length_units not in LENGTH_CHOICES:
            raise GaitDataError(f"--length-units {length_units!r}: use {', '.join(LENGTH_CHOICES)}")
        if plate is not None and plate < 1:
            raise GaitDataError(f"--plate counts from 1, got {plate}")
        positive(threshold, "--threshold", "N")
        positive(pitch, "--pitch", "mm")
        positive(rate, "--rate", "Hz")
        for value, option, choices in ((pressure_format, "--pressure-format", PRESSURE_FORMATS),
                                       (stance_from, "--stance-from", ("plate", "pressure")),
                                       (sync, "--sync", ("auto", "time", "xcorr"))):
            if value not in choices:
                raise GaitDataError(f"{option} {value!r}: use {', '.join(choices)}")
        for value, option in ((foot_angle, "--foot-angle"), (pressure_angle, "--pressure-angle"),
                              *((v, "--inclination") for v in (inclination or []))):
            if value is not None and not math.isfinite(value):
                raise GaitDataError(f"{option} must be a finite angle in degrees, got {value}")
        for path in trial_files:  # all of them before the first is analysed
            if not Path(path).exists():
                raise GaitDataError(f"{path}: no such C3D file")
        for path, option in ([(p_, "--pressure") for p_ in (pressure or [])]
                             + [(layout, "--layout"), (device_pressure, "--device-pressure")]):
            if path is not None and not Path(path).exists():
                raise GaitDataError(f"{option} {path}: no such file")
        for path, option in ((out, "--out"), (csv, "--csv"), (table23, "--table23")):
            output_file(path, option)
    except ValueError as exc:
        fail("gait", exc)

    console = Console()
    try:
        results = []
        for k, path in enumerate(trial_files):
            plates = read_c3d_forceplates(path, zero_baseline=zero, force_units=force_units,
                                          length_units=length_units, threshold=threshold)
            pl = pick_plate(plates, plate)
            inc = None if not inclination else (inclination[0] if len(inclination) == 1 else inclination[k])
            rec = masks = frame = None
            if pressure:
                rec = read_pressure_file(pressure[k], pressure_format, layout, side, pitch, rate)
                masks = foot_masks(rec)
                if rec.grid_shape is not None:  # pressure plate on the force plate
                    c, s_ = math.cos(math.radians(pressure_angle)), math.sin(math.radians(pressure_angle))
                    frame = FootFrame.from_plane_axes(masks.axis, masks.lateral, (c, s_, 0), (-s_, c, 0), pl.up)
            if foot_angle is not None:
                a = math.radians(foot_angle)
                frame = FootFrame.from_anterior((math.cos(a), math.sin(a), 0.0), side=side, up=pl.up)
            res = analyse_trial(pl, rec, masks, frame=frame, side=side, threshold=threshold, sync=sync, inclination=inc, name=path.name,
                stance_from=stance_from if pressure else "plate",
            )
            results.append((pl, res))
        scheme = LoadingScheme.from_trials(subject, [r for _, r in results])
        device_row = None
        if device_pressure is not None:
            drec = read_pressure_file(device_pressure, pressure_format, layout, side, pitch, rate)
            device_row = table_2_3(scheme, device_peak_mth(drec, foot_masks(drec)))
    except (GaitDataError, ValueError, OSError) as exc:
        fail("gait", exc)

    for pl, r in results:
        for note in r.notes:
            console.print(f"{r.name} plate {pl.index + 1}: {note}")
        for w in r.warnings:
            warn(f"{r.name}: {w}")
    console.print(_trial_table(subject, results))
    console.print(f"Loading scheme of {subject} at the {scheme.instant}: mean +/- SD over {scheme.n_trials} trial(s)")
    s = Table()
    s.add_column("quantity")
    s.add_column("value")
    for q in QUANTITIES:
        if scheme.mean[q] is not None:
            s.add_row(q, format_mean_sd(scheme.mean[q], scheme.sd[q]))
    console.print(s)
    m = scheme.mean
    if None not in (m["ml_N"], m["ap_N"], m["vertical_N"]):
        console.print(f"GRF at the instant ({scheme.instant}): ML {m['ml_N']:.1f} N, AP {m['ap_N']:.1f} N, "
                      f"V {m['vertical_N']:.1f} N; for the model: footfe gait-instant --grf "
                      f"{m['ml_N']:.1f},{m['ap_N']:.1f},{m['vertical_N']:.1f}"
                      + (f" or --scheme {out}" if out is not None else ""))
    if device_row is not None:
        console.print(
            f"Table 2.3: walking peak MTH {format_mean_sd(device_row['walking_peak_mth_kPa'], device_row['walking_peak_mth_sd_kPa'], 0)} kPa "
            f"({device_row['walking_region']}) vs device {device_row['device_peak_mth_kPa']:.0f} kPa ({device_row['device_region']})"
        )
    if out is not None:
        scheme.save_json(out)
        console.print(f"loading scheme written to {out}")
    if csv is not None:
        write_table_2_2_csv([scheme], csv)
        console.print(f"Table 2.2 CSV written to {csv}")
    if table23 is not None:
        write_table_2_3_csv([device_row], table23)
        console.print(f"Table 2.3 CSV written to {table23}")
