"""Command-line options that several ``footfe`` commands share, defined once so that their
names, defaults and help read the same everywhere (each call gives a fresh typer option)."""

from __future__ import annotations

import typer

#: The pressure file formats ``footfe.gait.pressure_io.read_pressure_file`` reads.
PRESSURE_FORMATS = ("auto", "pedar", "emed", "array", "mun104")


def pressure_format_option():
    """``--pressure-format``: the measured pressure file's format (default auto)."""
    return typer.Option("auto", help=", ".join(PRESSURE_FORMATS[:-1]) + f" or {PRESSURE_FORMATS[-1]}.")


def side_option():
    """``--side``: the foot side of the recording (right or left, default right)."""
    return typer.Option("right", help="Foot side: right or left (the MUN104 template's side, the pedar insole used).")


def pitch_option():
    """``--pitch``: the sensor pitch (mm) of array and MUN104 pressure files (default: the file's own)."""
    return typer.Option(None, help="Sensor pitch (mm) of array / MUN104 pressure files.")


def element_size_option(default: float = 6.0):
    """``--element-size``: the phantom's element size (mm)."""
    return typer.Option(default, help="Phantom element size (mm): 6 is ~1.3k cells, 4 ~4k, 2 ~26k.")


def spacing_option():
    """``--spacing``: the voxel size (mm) of the phantom's labels before meshing."""
    return typer.Option(0.5, help="Voxel size (mm) of the phantom's labels before meshing.")


def angles_option_file():
    """``--angles FILE``: the joint angles of a ``footfe bone-config`` result (default: the mesh's pose)."""
    return typer.Option(None, "--angles", help="Gait instant's joint angles: the bone_config.json of footfe "
                        "bone-config (default: the mesh's pose).")


def executor_kind_option():
    """``--executor``: where the independent cases run (serial, processes or dask)."""
    return typer.Option("serial", help="Where the cases run: serial, processes or dask.")


def workers_option():
    """``--workers``: local processes of the processes or dask executor."""
    return typer.Option(None, help="Local processes (processes, or dask without --scheduler).")


def scheduler_option():
    """``--scheduler``: the address of a running dask scheduler."""
    return typer.Option(None, help="Address of a running dask scheduler, e.g. tcp://host:8786.")
