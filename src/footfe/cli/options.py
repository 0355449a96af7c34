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
