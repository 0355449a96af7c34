"""``footfe bone-config``: the joint angles at the instant of peak MTH pressure (Table 4.2).

Measured input: a pressure recording (``--pressure``, any format ``footfe gait`` reads;
the frame of the highest MTH pressure unless ``--frame``) and the GRF (``--scheme``, a
loading scheme JSON of ``footfe gait``, or ``--grf``); or ``--phantom-twin`` angles: the
measured peaks are then the phantom's own at those angles. The phantom is meshed at
``--element-size`` mm; the search runs as :func:`footfe.studies.bone_config.fit_bone_config`
(probes on ``--executor``). With ``--out DIR``: ``bone_config.json``, ``table_4_2.md`` and
``maps.png``, written only when the search and the final solve have converged.
Units: mm, N, kPa, deg.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from ..studies.bone_config import JACOBIANS, RESTARTS, STEP_DEG
from . import app
from .options import pitch_option, pressure_format_option, side_option

CMD = "bone-config"


def _angles(text: str) -> dict:
    out = {}
    for item in [t.strip() for t in text.split(",") if t.strip()]:
        name, sep, value = item.partition("=")
        try:
            out[name.strip()] = float(value)
        except ValueError:
            raise ValueError(f"--phantom-twin: {item!r} is not JOINT=DEGREES (e.g. TMT2=3,MTP1=-4)") from None
        if not sep:
            raise ValueError(f"--phantom-twin: {item!r} is not JOINT=DEGREES (e.g. TMT2=3,MTP1=-4)")
    if not out:
        raise ValueError("--phantom-twin needs at least one JOINT=DEGREES (e.g. TMT2=3,MTP1=-4)")
    return out


@app.command(CMD)
def bone_config_cmd(
    pressure: Optional[Path] = typer.Option(None, "--pressure", "-p", help="Measured pressure recording (kPa)."),
    pressure_format: str = pressure_format_option(),
    side: str = side_option(),
    pitch: Optional[float] = pitch_option(),
    frame: Optional[int] = typer.Option(None, help="0-based frame to fit; default the frame of peak MTH pressure."),
    scheme: Optional[Path] = typer.Option(None, help="Loading scheme JSON (footfe gait --out): its mean GRF."),
    grf: str = typer.Option("11,13,485", help="GRF medio-lateral, antero-posterior, vertical (N) without --scheme."),
    phantom_twin: Optional[str] = typer.Option(None, help="Twin case: known angles JOINT=DEG,... give the measured peaks."),
    joints: Optional[str] = typer.Option(None, help="Joints to adjust, comma separated (default all in the mesh)."),
    element_size: float = typer.Option(6.0, help="Element size of the phantom mesh, mm."),
    sensor_pitch: float = typer.Option(5.0, help="Model mat sensor pitch, mm (5: emed, 4 sensors/cm^2)."),
    step: float = typer.Option(STEP_DEG, help="Finite-difference step of the probes, deg."),
    max_iterations: int = typer.Option(10, help="Trial steps at most (each accepted one: a new Jacobian)."),
    jacobian: str = typer.Option("fd", help="Jacobians: fd (a finite-difference sweep, one probe per joint, every "
                                            "step) or broyden (rank-one updates between sweeps)."),
    noise: Optional[float] = typer.Option(None, help="Noise of a measured peak for the identifiability section, kPa "
                                                     "(default: the sensors' 5 kPa step or the RMS residual, the "
                                                     "larger)."),
    restarts: int = typer.Option(RESTARTS, help="Searches started again when one converges above the noise (a local "
                                                "minimum or a misfit), from beside its optimum; 0: none."),
    executor: str = typer.Option("serial", help="Where the probes run: serial, processes or dask."),
    workers: Optional[int] = typer.Option(None, help="Processes of the processes / dask executor."),
    scheduler: Optional[str] = typer.Option(None, help="dask scheduler address (with --executor dask)."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Output folder."),
) -> None:
    """Adjust the TMT / MTP angles until the phantom's mask peaks match a measured frame."""
    from ..analysis.executor import check_executor
    from ..gait.errors import GaitDataError
    from .checks import fail, numbers, output_folder, positive

    try:
        if (pressure is None) == (phantom_twin is None):
            raise ValueError("give a measured --pressure file or --phantom-twin angles (one of them)")
        if side not in ("right", "left"):
            raise ValueError(f"--side must be right or left, got {side!r}")
        positive(element_size, "--element-size", "mm")
        positive(sensor_pitch, "--sensor-pitch", "mm")
        positive(step, "--step", "deg")
        positive(max_iterations, "--max-iterations", "", integer=True)
        positive(noise, "--noise", "kPa")
        if restarts < 0:
            raise ValueError(f"--restarts must be 0 or more, got {restarts}")
        if jacobian not in JACOBIANS:
            raise ValueError(f"--jacobian must be one of {', '.join(JACOBIANS)}, got {jacobian!r}")
        if not 2.0 <= element_size <= 10.0:
            raise ValueError(f"--element-size must be between 2 and 10 mm, got {element_size:g}")
        if frame is not None and frame < 0:
            raise ValueError(f"--frame must be 0 or more, got {frame}")
        check_executor(executor, workers, scheduler)
        if out is not None:
            output_folder(out, "--out")
        twin = _angles(phantom_twin) if phantom_twin is not None else None
        chosen = [j.strip() for j in joints.split(",") if j.strip()] if joints else None
        from ..model.joints import JOINT_NAME

        for j in (chosen or []) + list(twin or {}):
            if not JOINT_NAME.match(j):
                raise ValueError(f"unknown joint {j!r}; joints are TMT1..TMT5 and MTP1..MTP5")
        if scheme is not None:
            from ..gait.scheme import LoadingScheme

            if not scheme.is_file():
                raise ValueError(f"--scheme {scheme}: no such file")
            s = LoadingScheme.load_json(scheme)
            g = [float(s.mean.get("ml_N") or 0.0), float(s.mean.get("ap_N") or 0.0), s.vertical]
        else:
            g = numbers(grf, "--grf", "three forces in N (medio-lateral, antero-posterior, vertical)", 3)
        if not g[2] > 0:
            raise ValueError(f"the vertical GRF must be positive, got {g[2]:g} N")
        rec = None
        if pressure is not None:
            from ..gait.pressure_io import read_pressure_file

            rec = read_pressure_file(pressure, pressure_format, None, side, pitch)
            from ..studies.bone_config import measured_peaks

            measured, frame = measured_peaks(rec, frame)  # the masks of the frame, before any meshing
    except (ValueError, GaitDataError) as exc:
        fail(CMD, exc)

    import numpy as np
    from rich.console import Console

    from ..analysis.executor import TaskFailed, make_executor
    from ..studies.bone_config import MASKS, fit_bone_config, make_setup, scale_to_phantom, solve_angles
    from ..studies.scenarios import default_mesh

    con = Console()
    if out is not None and (out / "bone_config.json").is_file():
        (out / "bone_config.json").unlink()  # a failed run must not leave an old result looking complete
    con.print(f"meshing the phantom at {element_size:g} mm")
    mesh = default_mesh(element_size=element_size)
    try:
        setup = make_setup(mesh, chosen, tuple(g), pitch=sensor_pitch)
        if twin is not None:
            missing = [j for j in twin if j not in setup.joints]
            if missing:
                raise ValueError(f"--phantom-twin joint(s) {', '.join(missing)} are not adjusted (see --joints)")
            truth = np.radians([twin.get(j, 0.0) for j in setup.joints])
            t = solve_angles((setup, truth, None, False))
            if not t.ok:
                raise ValueError(f"the twin's angles do not solve: {t.reason}")
            measured = t.peaks_kpa
        else:
            rec, factor = scale_to_phantom(rec, mesh)
            con.print(f"measured frame {frame} of {rec.source}")
        con.print("measured peaks (kPa): " + ", ".join(f"{m} {v:.0f}" for m, v in zip(MASKS, measured)))
        with make_executor(executor, workers, scheduler) as ex:
            res = fit_bone_config(setup, measured, executor=ex, step_deg=step, max_iterations=max_iterations,
                                  jacobian=jacobian, noise_kpa=noise, restarts=restarts, log=con.print)
    except TaskFailed as exc:
        fail(CMD, f"a probe solve failed: {exc.error}", 1)
    except ValueError as exc:
        fail(CMD, exc, 1)
    if rec is not None:
        res.show_measured(rec, frame)
    con.print(res.table())
    if twin is not None:
        err = np.abs(res.angles_deg - np.degrees(truth))
        con.print(f"twin: largest angle error {err.max():.3f} deg")
        ok = res.identifiability.determined
        if ok.any():
            con.print(f"twin: largest error of the determined angles {err[ok].max():.3f} deg")
    con.print(f"{res.solves} solves, {res.newton_iterations} Newton iterations, {res.wall_s:.0f} s; {res.message}")
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        res.plot(out / "maps.png")
        (out / "table_4_2.md").write_text(res.table() + "\n")
        (out / "bone_config.json").write_text(res.to_json())  # last: its presence means complete
        con.print(f"wrote {out}")
