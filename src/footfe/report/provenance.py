"""The provenance block of a report: versions, input file hashes, solver settings, timings (s).

Example
-------
>>> p = provenance({"mesh": {"element_size": 5.0}}, {}, {"subject": {"status": "done", "wall_s": 2.0}}, 3.0)
>>> p["timings (s)"]["subject"], sorted(p)[:2]
('2.0 (computed)', ['footfe version', 'input files (SHA-256, first 16 hex)'])
"""

from __future__ import annotations

import importlib.metadata as md
import platform
import time
from pathlib import Path

__all__ = ["provenance"]

_PACKAGES = ("felupe", "numpy", "scipy", "matplotlib", "meshio", "SimpleITK", "nibabel", "ezc3d", "pypardiso")


def _version(pkg: str) -> str:
    try:
        return md.version(pkg)
    except md.PackageNotFoundError:
        return "not installed"


def provenance(config: dict, file_hashes: dict, records: dict, wall_s: float, study_file=None) -> dict:
    """JSON-ready provenance of a study run.

    config : the checked study file; file_hashes : {path: hash} of the input files;
    records : per stage (``status``, ``wall_s``, ``provenance`` with the FE solver
    settings); wall_s : the whole command's time.
    """
    solver = {}
    for key, r in records.items():
        p = r.get("provenance") or {}
        if "linear_solver" in p:
            opts = ", ".join(f"{k}={v}" for k, v in sorted(p.get("options", {}).items()))
            solver[key] = f"{p.get('method')} / {p.get('linear_solver')}; {opts}"
    def cpu(r):
        return "" if r.get("cpu_s") is None else f", CPU {r['cpu_s']:.1f}"

    timings = {k: f"{r.get('wall_s', 0.0):.1f}{cpu(r)} "
                  f"({'from the cache, computed before' if r.get('cached') else 'computed'})"
               if r.get("status") in ("done", "cached") else r.get("status", "") for k, r in records.items()}
    timings["whole command"] = f"{wall_s:.1f}"
    settings = {f"[{t}] {k}": (str(Path(v)) if isinstance(v, Path) else v) for t, keys in config.items()
                for k, v in keys.items() if v not in (None, [], "")}
    return {
        "footfe version": _version("footfe"),
        "input files (SHA-256, first 16 hex)": dict(file_hashes) or {"(none)": "built-in phantom and defaults"},
        "study file": str(study_file) if study_file else "built-in default",
        "study settings": settings,
        "solver and settings": solver or {"(none)": "no FE stage ran"},
        "timings (s)": timings,
        "platform": f"Python {platform.python_version()} on {platform.system()} {platform.machine()}",
        "libraries": {p: _version(p) for p in _PACKAGES},
        "written": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
    }
