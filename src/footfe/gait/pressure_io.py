"""Readers that turn plantar-pressure files into :class:`~footfe.gait.pressure.PressureRecording`.

Formats (units: kPa, mm, s):

``read_pedar_asc``
    novel pedar ASCII export (``.asc``): header (``time per frame [secs]``, ``pressure
    values in kPa``, ``mask definition``), then one tab-separated line per frame: time and
    99 sensors per insole (left then right). pedar insoles have no regular grid and the
    file does not carry sensor positions or areas; footfe does not ship a pedar layout (the
    manufacturer's per-size geometry is not public data here). Pass a ``layout``
    (:class:`SensorLayout`, e.g. from :func:`load_layout_csv`: ``sensor,x_mm,y_mm,area_mm2``)
    to get force, area and COP; without one the recording has pressures only.
``read_emed_asc``
    novel emed ASCII export: a header of ``key: value`` lines, then one page per frame: a
    line starting with ``Frame``/``Page``/``Picture`` (optionally with the time, e.g.
    ``Frame 3  time: 20.0 ms``) followed by the rows of the sensor matrix (space or tab
    separated, decimal point or comma). Header keys read: ``sensor size`` / ``sensor
    width`` & ``sensor length`` (mm or cm, e.g. ``0.5 x 0.5 cm``), ``time per frame`` (s or
    ms) or ``scanning rate`` / ``frequency`` (Hz), ``pressure values in`` / ``unit``
    (kPa or N/cm^2). Every page must have the same matrix size.
``read_pressure_array``
    generic arrays, ``(frames, rows, cols)`` kPa with a sensor pitch (mm) and frame rate
    (Hz): ``.npy``, ``.npz`` / ``.h5`` (array ``pressure``, optional scalars ``pitch``,
    ``rate``), ``.csv`` (one frame per line, flattened row-major, with ``grid_shape``; or
    one peak-pressure picture ``rows x cols``).
``read_mun104``
    the MUN104 left/right mean peak-pressure templates (Pataky et al. 2011), from the
    shared ``MUN104.h5.zip`` / ``MUN104.csv.zip`` or the extracted ``MUN104{L,R}.h5/.csv``
    (63 x 27, heel in row 0). The template carries no pitch; the default 5 mm is the
    nominal emed sensor spacing (4 sensors/cm^2) and only scales lengths and areas.
``read_speedpp2ds``
    SpeedPP2DS (Pataky et al. 2008, shipped by the ``jiku-data`` package): 10 subjects x
    60 walking trials, 500 Hz, 63 x 33 sensors, heel in row 0; read straight from the
    package's HDF5 files with h5py (jiku-data's own loader needs PyTables and reads all 60
    trials). The default pitch 5.08 mm (rows) x 7.62 mm (columns) is the RSscan footscan
    sensor size; that orientation gives plausible foot lengths (~280 mm) and widths
    (~100 mm) on these registered images, and it makes the peak force about one body weight.
"""

from __future__ import annotations

import io
import re
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import GaitDataError
from .pressure import PressureRecording

_NUM = re.compile(r"[-+]?\d+(?:[.,]\d+)?(?:[eE][-+]?\d+)?")


@dataclass
class SensorLayout:
    """Positions (mm) and areas (mm^2) of an irregular sensor set, e.g. one pedar insole.

    Parameters
    ----------
    positions : (n, 2) array
        Sensor centres (mm), x along the insole (heel -> toe), y across it.
    areas : (n,) array
        Sensor areas (mm^2).
    """

    positions: np.ndarray
    areas: np.ndarray

    def __post_init__(self) -> None:
        self.positions = np.asarray(self.positions, dtype=float)
        self.areas = np.asarray(self.areas, dtype=float).reshape(-1)
        if self.positions.ndim != 2 or self.positions.shape[1] != 2 or self.positions.shape[0] != self.areas.size:
            raise GaitDataError(f"sensor layout: positions {self.positions.shape} and areas {self.areas.shape} disagree")
        if not np.all(self.areas > 0):
            raise GaitDataError("sensor layout: areas must be positive (mm^2)")


def load_layout_csv(path: str | Path) -> SensorLayout:
    """Sensor layout from a CSV with header ``sensor,x_mm,y_mm,area_mm2`` (sensors 1..n in order)."""
    path = Path(path)
    try:
        data = np.genfromtxt(path, delimiter=",", names=True, dtype=float)
    except (OSError, ValueError) as exc:
        raise GaitDataError(f"{path}: cannot read sensor layout ({exc})") from None
    need = ("sensor", "x_mm", "y_mm", "area_mm2")
    if data.dtype.names is None or any(n not in data.dtype.names for n in need):
        raise GaitDataError(f"{path}: sensor layout needs columns {', '.join(need)}")
    data = np.atleast_1d(data)
    order = np.argsort(data["sensor"])
    if not np.array_equal(data["sensor"][order], np.arange(1, data.size + 1)):
        raise GaitDataError(f"{path}: sensors must be numbered 1..{data.size}")
    d = data[order]
    return SensorLayout(np.column_stack([d["x_mm"], d["y_mm"]]), d["area_mm2"])


def _floats(line: str) -> list[float]:
    return [float(t.replace(",", ".")) for t in _NUM.findall(line)]


# --------------------------------------------------------------------------- pedar
def _read_lines(path: Path, kind: str) -> list[str]:
    """The text lines of an ASCII export; an unreadable file is a :class:`GaitDataError`."""
    try:
        return path.read_text(errors="replace").splitlines()
    except OSError as exc:
        raise GaitDataError(f"{path}: cannot read {kind} ({exc})") from None


def read_pedar_asc(
    path: str | Path,
    layout: SensorLayout | dict[str, SensorLayout] | None = None,
) -> dict[str, PressureRecording]:
    """Read a pedar ASCII export; returns ``{"left": rec, "right": rec}`` for the insoles present.

    ``layout`` is one :class:`SensorLayout` for both insoles or a dict per side.
    Raises :class:`GaitDataError` on a truncated or inconsistent file.
    """
    path = Path(path)
    src = str(path)
    lines = _read_lines(path, "pedar file")
    dt = None
    unit = None
    total = None
    masks: dict[str, list[int]] = {}
    header_row = None
    for k, line in enumerate(lines):
        low = line.lower()
        if "time per frame" in low:
            m = re.search(r"time per frame \[secs\]:\s*([\d.]+)", low)
            dt = float(m.group(1)) if m else None
            m = re.search(r"total time \[secs\]:\s*([\d.]+)", low)
            total = float(m.group(1)) if m else None
        elif low.startswith("pressure values in"):
            unit = line.split("in", 1)[1].strip()
        elif low.startswith(("left insole", "right insole")):
            side = "left" if low.startswith("left") else "right"
            masks[side] = [int(v) for v in re.findall(r"\d+", line.split(":", 1)[1])]
        elif low.startswith("time[secs]"):
            header_row = k
            break
    if header_row is None:
        raise GaitDataError(f"{src}: not a pedar ASCII export (no 'time[secs]' column header)")
    if dt is None or not dt > 0:
        raise GaitDataError(f"{src}: pedar header lacks 'time per frame [secs]'")
    if unit is None or unit.lower() not in ("kpa",):
        raise GaitDataError(f"{src}: pedar pressure unit {unit!r}; footfe reads kPa exports")
    if not masks:
        raise GaitDataError(f"{src}: pedar header lacks the 'mask definition' of the insoles")
    cols = lines[header_row].split("\t")[1:]
    cols = [c.strip() for c in cols if c.strip()]
    n_expected = sum(len(v) for v in masks.values())
    if len(cols) != n_expected:
        raise GaitDataError(f"{src}: {len(cols)} sensor columns but the mask definition lists {n_expected} sensors")
    rows = []
    for k in range(header_row + 1, len(lines)):
        line = lines[k].strip()
        if not line:
            continue
        vals = line.split("\t")
        try:
            num = [float(v) for v in vals if v.strip()]
        except ValueError:
            raise GaitDataError(f"{src}, line {k + 1}: non-numeric value in a pedar data row") from None
        if len(num) != n_expected + 1:
            raise GaitDataError(
                f"{src}, line {k + 1}: {len(num) - 1} sensor values, expected {n_expected} (truncated file?)"
            )
        rows.append(num)
    if not rows:
        raise GaitDataError(f"{src}: pedar file has no data rows")
    data = np.asarray(rows)
    if total is not None:
        n_declared = int(round(total / dt))
        if data.shape[0] < n_declared:
            raise GaitDataError(
                f"{src}: truncated pedar file: the header declares {total} s ({n_declared} frames), "
                f"the file holds {data.shape[0]}"
            )
    out: dict[str, PressureRecording] = {}
    start = 1
    for side in ("left", "right"):
        if side not in masks:
            continue
        n = len(masks[side])
        lay = layout.get(side) if isinstance(layout, dict) else layout
        if lay is not None and lay.areas.size != n:
            raise GaitDataError(f"{src}: the {side} layout has {lay.areas.size} sensors, the insole {n}")
        out[side] = PressureRecording(
            pressure=data[:, start : start + n],
            time=data[:, 0],
            positions=None if lay is None else lay.positions,
            areas=None if lay is None else lay.areas,
            sensor_ids=[str(s) for s in masks[side]],
            side=side,
            source=f"{src} ({side} insole)",
        )
        start += n
    return out


# --------------------------------------------------------------------------- emed
def _length_mm(key: str, text: str, src: str) -> list[float]:
    """Numbers of a header value in mm; the unit (cm or mm) may sit in the key or the value."""
    vals = _floats(text)
    if not vals or min(vals) <= 0:
        raise GaitDataError(f"{src}: emed sensor size {text!r} has no positive length")
    fac = 10.0 if re.search(r"\bcm\b", (key + " " + text).lower()) else 1.0
    return [v * fac for v in vals]


def _positive(text: str, what: str, src: str) -> float:
    vals = _floats(text)
    if not vals or not vals[0] > 0:
        raise GaitDataError(f"{src}: emed {what} {text!r} is not a positive number")
    return vals[0]


def read_emed_asc(path: str | Path) -> PressureRecording:
    """Read a novel emed ASCII export (pages of a sensor matrix, one per frame); see the module doc."""
    path = Path(path)
    src = str(path)
    lines = _read_lines(path, "emed file")
    page_re = re.compile(r"^\s*(frame|page|picture)\b", re.IGNORECASE)
    header: dict[str, str] = {}
    pages: list[tuple[str, list[list[float]], int]] = []
    current = None
    for k, line in enumerate(lines):
        if page_re.match(line):
            current = (line, [], k + 1)
            pages.append(current)
            continue
        if current is None:
            if ":" in line or "=" in line:
                key, _, val = line.replace("=", ":", 1).partition(":")
                header[key.strip().lower()] = val.strip()
            continue
        if line.strip():
            vals = _floats(line)
            if len(vals) != len(line.replace(",", ".").split()):
                raise GaitDataError(f"{src}, line {k + 1}: non-numeric entry in an emed sensor row")
            current[1].append(vals)
    if not pages:
        raise GaitDataError(f"{src}: no 'Frame'/'Page' sections, not an emed ASCII export")
    shape = None
    frames = []
    for title, rows, lineno in pages:
        widths = {len(r) for r in rows}
        if not rows or len(widths) != 1:
            raise GaitDataError(f"{src}, line {lineno}: page '{title.strip()}' has ragged or no sensor rows")
        s = (len(rows), widths.pop())
        if shape is None:
            shape = s
        elif s != shape:
            raise GaitDataError(
                f"{src}, line {lineno}: page '{title.strip()}' is {s[0]}x{s[1]}, earlier pages {shape[0]}x{shape[1]} (truncated file?)"
            )
        frames.append(rows)
    arr = np.asarray(frames, dtype=float)

    def find(*keys):
        for key, val in header.items():
            if any(k in key for k in keys):
                return key, val
        return None, None

    # pitch
    skey, size = find("sensor size", "sensor dimension")
    if size is not None:
        dims = _length_mm(skey, size, src)
        pitch = (dims[0], dims[1] if len(dims) > 1 else dims[0])
    else:
        wkey, w = find("sensor width")
        lkey, ln = find("sensor length", "sensor height")
        if w is None or ln is None:
            raise GaitDataError(f"{src}: emed header gives no sensor size")
        pitch = (_length_mm(lkey, ln, src)[0], _length_mm(wkey, w, src)[0])
    # time base
    key, tpf = find("time per frame", "time per picture", "frame time", "picture time")
    if tpf is not None:
        dt = _positive(tpf, "time per frame", src)
        if "ms" in (key + " " + tpf).lower():
            dt *= 1e-3
    else:
        _, hz = find("scanning rate", "frequency", "frame rate")
        if hz is None:
            raise GaitDataError(f"{src}: emed header gives neither time per frame nor scanning rate")
        dt = 1.0 / _positive(hz, "scanning rate", src)
    times = []
    for title, _, _ in pages:
        m = re.search(r"(?:time|t)\s*[:=]?\s*([-+]?\d+(?:[.,]\d+)?)\s*(ms|s)\b", title, re.IGNORECASE)
        if m:
            v = float(m.group(1).replace(",", "."))
            times.append(v * (1e-3 if m.group(2).lower() == "ms" else 1.0))
    time = np.asarray(times) if len(times) == len(pages) else np.arange(len(pages)) * dt
    # units
    _, unit = find("pressure values in", "unit")
    fac = 1.0
    if unit is not None and re.search(r"n\s*/\s*cm", unit.lower()):
        fac = 10.0  # 1 N/cm^2 = 10 kPa
    elif unit is not None and "kpa" not in unit.lower():
        raise GaitDataError(f"{src}: unknown emed pressure unit {unit!r}")
    return PressureRecording.from_grid(arr * fac, pitch=pitch, time=time, source=src)


# --------------------------------------------------------------------------- arrays
def read_pressure_array(
    path: str | Path,
    pitch: float | tuple[float, float] | None = None,
    rate: float | None = None,
    key: str = "pressure",
    grid_shape: tuple[int, int] | None = None,
) -> PressureRecording:
    """Read ``(frames, rows, cols)`` kPa from .npy, .npz, .h5/.hdf5 or .csv (see module doc).

    ``pitch`` (mm) and ``rate`` (Hz) override values stored in the file; they are required
    when the file has none.
    """
    path = Path(path)
    src = str(path)
    if not path.is_file():
        raise GaitDataError(f"{src}: no such pressure file")
    suffix = path.suffix.lower()
    stored_pitch = stored_rate = None
    try:
        if suffix == ".npy":
            arr = np.load(path, allow_pickle=False)
        elif suffix == ".npz":
            with np.load(path, allow_pickle=False) as z:
                if key not in z:
                    raise GaitDataError(f"{src}: no array {key!r} (has {', '.join(z.files)})")
                arr = z[key]
                stored_pitch = z["pitch"] if "pitch" in z else None
                stored_rate = float(z["rate"]) if "rate" in z else None
        elif suffix in (".h5", ".hdf5"):
            import h5py

            with h5py.File(path, "r") as f:
                if key not in f:
                    raise GaitDataError(f"{src}: no dataset {key!r} (has {', '.join(f.keys())})")
                ds = f[key]
                arr = ds[()]
                stored_pitch = ds.attrs.get("pitch", f.attrs.get("pitch"))
                r = ds.attrs.get("rate", f.attrs.get("rate"))
                stored_rate = None if r is None else float(np.asarray(r).reshape(-1)[0])
        elif suffix == ".csv":
            arr = np.loadtxt(path, delimiter=",", ndmin=2)
            if grid_shape is not None:
                r, c = grid_shape
                if arr.shape[1] != r * c:
                    raise GaitDataError(f"{src}: {arr.shape[1]} values per line, grid {r}x{c} needs {r * c}")
                arr = arr.reshape(-1, r, c)
        else:
            raise GaitDataError(f"{src}: unknown pressure array format {suffix!r} (.npy, .npz, .h5, .csv)")
    except GaitDataError:
        raise
    except (OSError, ValueError) as exc:
        raise GaitDataError(f"{src}: cannot read pressure array ({exc})") from None
    pitch = pitch if pitch is not None else (None if stored_pitch is None else np.asarray(stored_pitch, float).reshape(-1))
    if pitch is None:
        raise GaitDataError(f"{src}: sensor pitch (mm) is neither stored nor given")
    if not np.isscalar(pitch):
        pitch = tuple(float(v) for v in (list(pitch) * 2)[:2]) if len(pitch) == 1 else tuple(float(v) for v in pitch)
    rate = rate if rate is not None else stored_rate
    arr = np.asarray(arr, dtype=float)
    if arr.ndim == 2:
        arr = arr[None]
    return PressureRecording.from_grid(arr, pitch=pitch, rate=rate if arr.shape[0] > 1 else (rate or 1.0), source=src)


# --------------------------------------------------------------------------- MUN104
def read_mun104(path: str | Path, side: str = "right", pitch: float | tuple[float, float] = 5.0) -> PressureRecording:
    """One MUN104 template (``side`` "left" or "right") as a one-frame recording.

    ``path`` is ``MUN104.h5.zip`` / ``MUN104.csv.zip`` or an extracted ``.h5`` / ``.csv``.
    """
    path = Path(path)
    src = str(path)
    if side not in ("left", "right"):
        raise GaitDataError(f"read_mun104: side must be 'left' or 'right', got {side!r}")
    letter = "L" if side == "left" else "R"
    if not path.is_file():
        raise GaitDataError(f"{src}: no such MUN104 file")
    try:
        if path.suffix.lower() == ".zip":
            with zipfile.ZipFile(path) as z:
                names = [n for n in z.namelist() if Path(n).stem.upper() == f"MUN104{letter}"]
                if not names:
                    raise GaitDataError(f"{src}: no MUN104{letter} member (has {', '.join(z.namelist())})")
                name = names[0]
                blob = z.read(name)
            kind = Path(name).suffix.lower()
            src = f"{src}:{name}"
        else:
            blob = path.read_bytes()
            kind = path.suffix.lower()
        if kind == ".h5":
            import h5py

            with h5py.File(io.BytesIO(blob), "r") as f:
                img = np.asarray(f["I"][()], dtype=float)
        elif kind == ".csv":
            img = np.loadtxt(io.StringIO(blob.decode()), delimiter=",", ndmin=2)
        else:
            raise GaitDataError(f"{src}: MUN104 member must be .h5 or .csv")
    except GaitDataError:
        raise
    except (OSError, KeyError, ValueError, zipfile.BadZipFile) as exc:
        raise GaitDataError(f"{src}: cannot read MUN104 template ({exc})") from None
    if img.shape != (63, 27):
        raise GaitDataError(f"{src}: MUN104 template is 63x27, got {img.shape[0]}x{img.shape[1]}")
    return PressureRecording.from_grid(img, pitch=pitch, rate=1.0, side=side, source=src)


# --------------------------------------------------------------------------- SpeedPP2DS
def speedpp2ds_dir() -> Path:
    """Folder of jiku-data's SpeedPP2DS files in site-packages (no download, no import of PyTables)."""
    import importlib.util

    spec = importlib.util.find_spec("jikudata")
    if spec is None or not spec.submodule_search_locations:
        raise GaitDataError("SpeedPP2DS: the jiku-data package is not installed (pip install jiku-data)")
    d = Path(list(spec.submodule_search_locations)[0]) / "datasets" / "SpeedPP2DS"
    if not (d / "data_y").is_dir():
        raise GaitDataError(f"SpeedPP2DS: {d / 'data_y'} is missing from the jiku-data installation")
    return d


def read_speedpp2ds(
    subject: int,
    trial: int,
    pitch: tuple[float, float] = (5.08, 7.62),
    rate: float = 500.0,
    unpad: bool = True,
) -> PressureRecording:
    """One SpeedPP2DS walking trial (subject 0..9, trial 0..59) as a recording.

    ``unpad`` drops the trailing all-zero frames the dataset adds to reach 500 frames.
    """
    if not (0 <= int(subject) <= 9 and 0 <= int(trial) <= 59):
        raise GaitDataError(f"SpeedPP2DS: subject must be 0..9 and trial 0..59, got {subject}, {trial}")
    import h5py

    fpath = speedpp2ds_dir() / "data_y" / f"subj{int(subject):03d}.h5"
    with h5py.File(fpath, "r") as f:
        y = np.asarray(f[f"img{int(trial):03d}"][()], dtype=float)  # (rows, cols, time)
    y = np.moveaxis(y, -1, 0)
    if unpad:
        loaded = np.flatnonzero(y.reshape(y.shape[0], -1).max(axis=1) > 0)
        if loaded.size:
            y = y[: loaded[-1] + 2]
    return PressureRecording.from_grid(
        y, pitch=pitch, rate=rate, source=f"SpeedPP2DS subject {int(subject)} trial {int(trial)}"
    )


def speedpp2ds_speeds(subject: int) -> tuple[np.ndarray, np.ndarray]:
    """(condition 1/2/3 = slow/normal/fast, walking speed m/s) of the 60 trials of a subject."""
    d = speedpp2ds_dir() / "data_x"
    cond = np.loadtxt(d / "conditions.csv", delimiter=",", skiprows=1, dtype=int)[:, 1 + int(subject)]
    speed = np.loadtxt(d / "speeds.csv", delimiter=",", skiprows=1)[:, 1 + int(subject)]
    return cond, speed


# --------------------------------------------------------------------------- any format
PRESSURE_FORMATS = ("auto", "pedar", "emed", "array", "mun104")


def read_pressure_file(path, fmt: str = "auto", layout=None, side: str = "right", pitch: float | None = None,
                       rate: float | None = None) -> PressureRecording:
    """A pressure file in any format above as a recording (kPa).

    ``fmt`` "auto" picks by suffix (``.asc``: pedar or emed by its header; ``.lst`` /
    ``.txt``: emed; ``.zip``: MUN104; else an array file); ``side`` is the pedar insole
    or MUN104 template; ``layout`` a pedar layout CSV; ``pitch`` (mm) / ``rate`` (Hz)
    for array and MUN104 files. Raises :class:`GaitDataError` in the user's words.
    """
    path = Path(path)
    if path.is_dir():
        raise GaitDataError(f"{path}: is a directory, not a pressure file")
    if not path.is_file():
        raise GaitDataError(f"{path}: no such pressure file")
    suffix = path.suffix.lower()
    if fmt == "auto":
        if suffix == ".asc":
            head = path.read_text(errors="replace")[:4000].lower()
            fmt = "pedar" if "time[secs]" in head else "emed"
        elif suffix in (".lst", ".txt"):
            fmt = "emed"
        elif suffix == ".zip":
            fmt = "mun104"
        else:
            fmt = "array"
    if fmt == "pedar":
        lay = load_layout_csv(layout) if layout else None
        recs = read_pedar_asc(path, layout=lay)
        if side not in recs:
            raise GaitDataError(f"{path}: no {side} insole in the file")
        return recs[side]
    if fmt == "emed":
        return read_emed_asc(path)
    if fmt == "mun104":
        return read_mun104(path, side, pitch=pitch or 5.0)
    if fmt == "array":
        return read_pressure_array(path, pitch=pitch, rate=rate)
    raise GaitDataError(f"unknown pressure format {fmt!r} ({', '.join(PRESSURE_FORMATS)})")
