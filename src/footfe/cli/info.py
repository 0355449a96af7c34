"""``footfe info``: versions of footfe and of the libraries it stands on."""

from __future__ import annotations

import importlib.metadata as md
import platform

from . import app
from .checks import timed


@app.command()
@timed("info")
def info() -> None:
    """Print footfe's version, Python and the versions of its core libraries."""
    from rich.console import Console
    from rich.table import Table

    table = Table(title="footfe environment")
    table.add_column("package")
    table.add_column("version")
    table.add_row("footfe", md.version("footfe"))
    table.add_row("python", platform.python_version())
    for pkg in ("felupe", "numpy", "scipy", "meshio", "nibabel", "SimpleITK", "ezc3d", "pypardiso"):
        try:
            table.add_row(pkg, md.version(pkg))
        except md.PackageNotFoundError:
            table.add_row(pkg, "not installed")
    Console().print(table)
