"""Force plates from C3D files: ground reaction force, moment and centre of pressure.

:func:`footfe.gait.c3d_file.load_c3d` checks the file and hands it to ezc3d (header,
parameters, analog samples, with ANALOG:OFFSET, SCALE and GEN_SCALE already applied:
``value = (raw - OFFSET) * SCALE * GEN_SCALE``); footfe owns the force-plate mechanics so
that every step is explicit and tested:

1. channels: FORCE_PLATFORM:CHANNEL (1-based analog indices); baseline: the mean of the
   frames named by FORCE_PLATFORM:ZERO (1-based, counted from the file's first frame,
   inclusive) is subtracted when that range is valid and the plate is unloaded there
   (otherwise the resting level is reported); units from ANALOG:UNITS, converted to N and
   N*mm (:mod:`footfe.gait.c3d_units`; a file without ANALOG:UNITS is taken as N and N*mm;
   ``force_units`` overrides what the file says);
2. the local wrench at the transducer origin: type 2, the six channels Fx, Fy, Fz, Mx, My,
   Mz; type 4, the same after ``CAL_MATRIX @ channels`` (ezc3d's ``(6, 6, n_plates)``
   array indexed ``[row, column, plate]``; checked against TYPE-2.C3D, same trial);
   type 3 (Kistler, 8 channels fx12, fx34, fy14, fy23, fz1..fz4, ORIGIN = sensor offsets
   a, b and az0): ``F = (fx12 + fx34, fy14 + fy23, sum fz)``,
   ``Mx = b (fz1 + fz2 - fz3 - fz4)``, ``My = a (-fz1 + fz2 + fz3 - fz4)``,
   ``Mz = b (-fx12 + fx34) + a (fy14 - fy23)`` about the centre of the sensor plane, which
   lies ``az0`` below the surface; type 1, channels Fx, Fy, Fz, COP x, COP y (plate axes,
   from the centre of the top surface) and the free moment Tz;
3. plate axes from FORCE_PLATFORM:CORNERS (``x = c1 - c2``, ``y = c1 - c4``, ``z = x * y``,
   which points into the plate, i.e. down) and ORIGIN (vector from the transducer origin to
   the centre of the top surface, plate axes; files that store it with ``z > 0`` are
   negated, the BTK / ezc3d convention; for type 3 the vector is ``(0, 0, az0)``);
4. moment moved to the surface centre ``M_c = M_o + F x ORIGIN``; centre of pressure on the
   surface ``px = -M_c,y / Fz``, ``py = M_c,x / Fz``; free moment ``Tz = M_c,z - px Fy + py Fx`` (reported about the upward normal);
5. rotated to the laboratory frame with the corner axes. For every file here the rotated
   force is the ground reaction on the foot (vertical component positive during stance);
   :attr:`ForcePlate.vertical` is the component along the plate's upward normal;
6. checks (:mod:`footfe.gait.plate_checks`): dead (constant) or saturated channels and a
   centre of pressure off the plate while loaded give warnings with their time range
   (:attr:`ForcePlate.warnings`); what was done to the data is in :attr:`ForcePlate.notes`.

ezc3d's own helper (``ezc3d.c3d(path, extract_forceplat_data=True)``) does the same for
types 2 and 4 (tests compare the two to 1e-6 N); it is not used here because it hides the
steps, cannot report which parameter is inconsistent, and gives no impulse or plate choice.

Units: mm, N, N*mm, s.

Example
-------
>>> from footfe.gait.forceplate import read_c3d_forceplates, pick_plate
>>> plates = read_c3d_forceplates("../shared/data/c3d/Eb015pi.c3d")
>>> len(plates), plates[0].rate, plates[0].notes[0][:46]
(2, 200.0, 'baseline: subtracted the mean of frames 1-10 (')
>>> strike = pick_plate(plates)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import plate_checks
from .c3d_file import load_c3d
from .c3d_units import force_factor, length_factor, moment_factor, override_factors
from .errors import GaitDataError

#: analog channels per plate type
N_CHANNELS = {1: 6, 2: 6, 3: 8, 4: 6}

@dataclass
class ForcePlate:
    """One force plate of a C3D trial, in the laboratory frame (mm, N, N*mm, s).

    Attributes
    ----------
    index : int
        0-based plate number in the file.
    plate_type : int
        C3D plate type (1, 2, 3 or 4).
    rate : float
        Analog sample rate (Hz).
    time : (n,) ndarray
        Sample times (s) from the start of the file's first frame.
    force : (n, 3) ndarray
        Ground reaction force on the foot (N), lab axes.
    moment : (n, 3) ndarray
        Moment (N*mm) about the centre of the plate's top surface, lab axes.
    cop : (n, 3) ndarray
        Centre of pressure (mm) on the plate surface, lab axes; NaN where the vertical force
        is below ``cop_threshold``.
    free_moment : (n,) ndarray
        Free moment about the COP (N*mm), about the plate's upward normal; with the
        horizontal moment about the COP zero, ``moment = (cop - centre) x force + free_moment * up``.
    corners : (4, 3) ndarray
        Plate corners (mm, lab), C3D order.
    rotation : (3, 3) ndarray
        Plate -> lab rotation (columns: plate x, y, z axes in the lab; plate z points down).
    origin : (3,) ndarray
        Transducer origin -> surface centre vector (mm, plate axes).
    source : str
        File the plate came from.
    channels : (k, n) ndarray or None
        The plate's analog channels as read (file units, before the baseline).
    notes : list of str
        What was done to the data (baseline, unit overrides).
    warnings : list of str
        Data-quality problems found (each with its time range).
    """

    index: int
    plate_type: int
    rate: float
    time: np.ndarray
    force: np.ndarray
    moment: np.ndarray
    cop: np.ndarray
    free_moment: np.ndarray
    corners: np.ndarray
    rotation: np.ndarray
    origin: np.ndarray
    source: str = ""
    channels: np.ndarray | None = None
    notes: list = field(default_factory=list)
    warnings: list = field(default_factory=list)

    @property
    def centre(self) -> np.ndarray:
        """Centre of the top surface (mm, lab): the mean of the four corners."""
        return self.corners.mean(axis=0)

    @property
    def up(self) -> np.ndarray:
        """Unit upward normal of the plate in the lab (minus the plate z axis)."""
        return -self.rotation[:, 2]

    @property
    def vertical(self) -> np.ndarray:
        """(n,) vertical ground reaction force (N), positive upwards."""
        return self.force @ self.up

    def impulse(self) -> float:
        """Vertical impulse (N*s) of the positive vertical force, trapezoidal rule."""
        fz = np.clip(self.vertical, 0.0, None)
        return float(np.sum(0.5 * (fz[1:] + fz[:-1])) / self.rate) if fz.size > 1 else 0.0

    def stance(self, threshold: float = 20.0) -> tuple[int, int]:
        """First and last sample (inclusive) of the longest run with vertical force > threshold (N).

        Raises :class:`GaitDataError` if the force never exceeds the threshold.
        """
        return stance_interval(self.vertical, threshold, f"{self.source} plate {self.index + 1}")

    def force_at(self, t: float | np.ndarray) -> np.ndarray:
        """Force (N, lab) linearly interpolated at time(s) ``t`` (s)."""
        t = np.asarray(t, dtype=float)
        return np.stack([np.interp(t, self.time, self.force[:, k]) for k in range(3)], axis=-1)


def contact_runs(signal: np.ndarray, threshold: float) -> list[tuple[int, int]]:
    """All runs of ``signal > threshold`` as (first, last) sample indices, inclusive."""
    return plate_checks.true_runs(np.asarray(signal, dtype=float) > threshold)


def stance_interval(signal: np.ndarray, threshold: float, what: str) -> tuple[int, int]:
    """Longest run of ``signal > threshold``: (first, last) sample indices, inclusive.

    Parameters
    ----------
    signal : (n,) array
        A force curve (N).
    threshold : float
        Contact threshold (N), e.g. 20 N.
    what : str
        Name used in the error message.
    """
    runs = contact_runs(signal, threshold)
    if not runs:
        raise GaitDataError(f"{what}: force never exceeds the contact threshold {threshold} N")
    return max(runs, key=lambda r: r[1] - r[0])


def _param(params: dict, group: str, name: str, source: str, required: bool = True):
    try:
        return params[group][name]["value"]
    except KeyError:
        if required:
            raise GaitDataError(f"{source}: C3D parameter {group}:{name} is missing") from None
        return None


def _first(value, default=None):
    v = np.asarray(value).reshape(-1) if value is not None else np.zeros(0)
    return v[0] if v.size else default


def _zero_window(zero, spf: int, n_samples: int) -> tuple[int, int] | None:
    """Analog sample range [a, b) of the FORCE_PLATFORM:ZERO frames, or None if not valid."""
    if zero is None:
        return None
    z = np.asarray(zero).reshape(-1).astype(int)
    if z.size < 2 or z[0] < 1 or z[1] < z[0] or z[1] * spf > n_samples:
        return None
    return (int(z[0]) - 1) * spf, int(z[1]) * spf


def _local_wrench(ptype: int, ch: np.ndarray, origin: np.ndarray):
    """(force, moment about the surface centre) in plate axes from the unit-converted
    channels ``ch`` (k, n); ``origin`` as in the module doc (mm, z <= 0)."""
    if ptype == 3:
        fx12, fx34, fy14, fy23, fz1, fz2, fz3, fz4 = ch
        a, b = abs(origin[0]), abs(origin[1])
        f = np.column_stack([fx12 + fx34, fy14 + fy23, fz1 + fz2 + fz3 + fz4])
        m = np.column_stack([b * (fz1 + fz2 - fz3 - fz4), a * (-fz1 + fz2 + fz3 - fz4),
                             b * (-fx12 + fx34) + a * (fy14 - fy23)])
        return f, m + np.cross(f, [0.0, 0.0, origin[2]])
    f = ch[:3].T
    if ptype == 1:
        r = np.column_stack([ch[3], ch[4], np.zeros_like(ch[3])])
        return f, np.cross(r, f) + np.column_stack([np.zeros((len(f), 2)), ch[5]])
    return f, ch[3:6].T + np.cross(f, origin)


def _factors(ptype, units, chans, source, p, force_units, lfac, notes):
    """Per-channel factors to N, N*mm, mm (``kinds``: f force, m moment, l length)."""
    kinds = {1: "fffllm", 2: "fffmmm", 3: "ffffffff", 4: "fffmmm"}[ptype]
    if force_units is not None:  # the user's word wins, whatever (or whether) ANALOG:UNITS says
        ff, mf = override_factors(force_units)
        said = sorted({str(units[c]).strip() for c, k in zip(chans, kinds) if k != "l" and c < len(units or ())})
        notes.append(f"units: forces taken as {force_units} and moments as {force_units} mm (--force-units); "
                     + (f"ANALOG:UNITS says {', '.join(repr(u) for u in said)}" if said else "the file gives no ANALOG:UNITS"))
        return np.array([ff if k == "f" else mf if k == "m" else lfac for k in kinds])
    if not units:
        return np.array([lfac if k == "l" else 1.0 for k in kinds])
    if max(chans) >= len(units):
        raise GaitDataError(f"{source}: ANALOG:UNITS has {len(units)} entries, fewer than the channels of plate {p + 1}")
    out = []
    for c, k in zip(chans, kinds):
        fac = {"f": force_factor, "m": moment_factor, "l": length_factor}[k](units[c])
        if fac is None:
            what = {"f": "force", "m": "moment", "l": "length"}[k]
            raise GaitDataError(
                f"{source}: ANALOG:UNITS of plate {p + 1} channel {c + 1} is {str(units[c]).strip()!r}, not a {what} "
                f"unit; if SCALE already converts the channels to N and N mm, say so with --force-units N")
        out.append(fac)
    return np.array(out)


def read_c3d_forceplates(
    path: str | Path,
    cop_threshold: float = 10.0,
    zero_baseline: bool = True,
    force_units: str | None = None,
    length_units: str | None = None,
    threshold: float = 20.0,
) -> list[ForcePlate]:
    """Read every force plate of a C3D file.

    Parameters
    ----------
    path : str or Path
        C3D file: Intel, DEC or MIPS (big-endian, converted before ezc3d reads it)
        processor, integer or float data; plate types 1, 2, 3 and 4.
    cop_threshold : float
        Vertical force (N) below which the centre of pressure is NaN.
    zero_baseline : bool
        Subtract the mean of the frames named by FORCE_PLATFORM:ZERO from each plate
        channel when that range is valid and the plate rests there (see the module doc).
    force_units : "N" or "kN", optional
        Take the plate channels as this force unit (moments: this unit times mm), whatever
        ANALOG:UNITS says (e.g. ``"V"`` when SCALE already converts to N); noted.
    length_units : "mm", "cm" or "m", optional
        Take lengths (CORNERS, ORIGIN) in this unit, whatever POINT:UNITS says; noted.
    threshold : float
        Stance threshold (N) used by the data-quality checks.

    Returns
    -------
    list of ForcePlate
        One per plate in FORCE_PLATFORM:USED order.

    Raises
    ------
    GaitDataError
        Missing, unreadable, truncated or inconsistent file (names the file and the parameter).
    """
    path = Path(path)
    source = str(path)
    c3d, _ = load_c3d(path)
    params = c3d["parameters"]
    if "FORCE_PLATFORM" not in params:
        raise GaitDataError(f"{source}: no FORCE_PLATFORM group, the file has no force plates")
    n_used = int(_first(_param(params, "FORCE_PLATFORM", "USED", source), 0))
    if n_used <= 0:
        raise GaitDataError(f"{source}: FORCE_PLATFORM:USED is {n_used}, the file has no force plates")
    types = np.asarray(_param(params, "FORCE_PLATFORM", "TYPE", source)).reshape(-1).astype(int)
    corners_all = np.asarray(_param(params, "FORCE_PLATFORM", "CORNERS", source), dtype=float)
    origin_all = np.asarray(_param(params, "FORCE_PLATFORM", "ORIGIN", source), dtype=float)
    channel_all = np.asarray(_param(params, "FORCE_PLATFORM", "CHANNEL", source)).astype(int)
    if types.size < n_used:
        raise GaitDataError(f"{source}: FORCE_PLATFORM:TYPE has {types.size} entries for {n_used} plates")
    if corners_all.size % 12 or (corners_all.ndim == 3 and corners_all.shape[:2] != (3, 4)):
        raise GaitDataError(f"{source}: FORCE_PLATFORM:CORNERS has shape {corners_all.shape}, expected 3 x 4 "
                            "(x, y, z of four corners) per plate")
    if origin_all.size % 3:
        raise GaitDataError(f"{source}: FORCE_PLATFORM:ORIGIN has {origin_all.size} values, expected 3 per plate")
    corners_all = corners_all.reshape(3, 4, -1) if corners_all.ndim != 3 else corners_all
    origin_all = origin_all.reshape(3, -1)
    channel_all = channel_all.reshape(channel_all.shape[0], -1) if channel_all.ndim else channel_all.reshape(1, 1)
    if corners_all.shape[2] < n_used or origin_all.shape[1] < n_used or channel_all.shape[1] < n_used:
        raise GaitDataError(f"{source}: FORCE_PLATFORM CORNERS/ORIGIN/CHANNEL describe fewer than {n_used} plates")

    analogs = np.asarray(c3d["data"]["analogs"], dtype=float)[0]  # (channels, samples)
    n_channels, n_samples = analogs.shape
    rate = float(c3d["header"]["analogs"]["frame_rate"])
    if not rate > 0:
        raise GaitDataError(f"{source}: analog rate is {rate}, cannot build a time base")
    point_rate = float(c3d["header"]["points"]["frame_rate"]) or rate
    t0 = float(c3d["header"]["points"]["first_frame"]) / point_rate
    time = t0 + np.arange(n_samples) / rate
    spf = max(1, int(round(rate / point_rate)))
    units = list(_param(params, "ANALOG", "UNITS", source, required=False) or [])
    labels = [str(x).strip() for x in (_param(params, "ANALOG", "LABELS", source, required=False) or [])]
    length_unit = str(_first(_param(params, "POINT", "UNITS", source, required=False), "mm")).strip()
    file_notes = []
    if length_units is not None:
        lfac = length_factor(length_units)
        if lfac is None:
            raise GaitDataError(f"length units {length_units!r}: use mm, cm or m")
        file_notes.append(f"units: lengths taken as {length_units} (--length-units); POINT:UNITS says {length_unit!r}")
    else:
        lfac = length_factor(length_unit)
        if lfac is None:
            raise GaitDataError(f"{source}: POINT:UNITS is {length_unit!r}, not a length unit; give the unit of the "
                                f"plate corners with --length-units mm (or m)")
    cal_all = _param(params, "FORCE_PLATFORM", "CAL_MATRIX", source, required=False)
    zero = _param(params, "FORCE_PLATFORM", "ZERO", source, required=False)
    window = _zero_window(zero, spf, n_samples)

    plates = []
    for p in range(n_used):
        ptype = int(types[p])
        if ptype not in N_CHANNELS:
            raise GaitDataError(f"{source}: plate {p + 1} is type {ptype}; footfe reads types 1, 2, 3 and 4")
        if channel_all.shape[0] < N_CHANNELS[ptype]:
            raise GaitDataError(f"{source}: plate {p + 1} is type {ptype} ({N_CHANNELS[ptype]} channels) but "
                                f"FORCE_PLATFORM:CHANNEL lists {channel_all.shape[0]}")
        chans = channel_all[: N_CHANNELS[ptype], p] - 1
        if np.any(chans < 0) or np.any(chans >= n_channels):
            raise GaitDataError(
                f"{source}: FORCE_PLATFORM:CHANNEL of plate {p + 1} names analog channel(s) "
                f"{(chans + 1).tolist()} but the file has {n_channels}"
            )
        notes = list(file_notes)
        raw = analogs[chans].copy()  # (k, n), file units
        cal = None
        if ptype == 4:
            cal = np.asarray(cal_all, dtype=float) if cal_all is not None else np.zeros(0)
            if cal.size == 0 or cal.ndim != 3 or cal.shape[:2] != (6, 6) or cal.shape[2] <= p:
                raise GaitDataError(f"{source}: plate {p + 1} is type 4 but FORCE_PLATFORM:CAL_MATRIX is missing or not 6x6")
            cal = cal[:, :, p]
        fac = _factors(ptype, units, chans, source, p, force_units, lfac, notes)

        corners = corners_all[:, :, p].T * lfac  # (4, 3)
        ex = corners[0] - corners[1]
        ey = corners[0] - corners[3]
        ez = np.cross(ex, ey)
        if np.linalg.norm(ex) == 0 or np.linalg.norm(ez) == 0:
            raise GaitDataError(f"{source}: FORCE_PLATFORM:CORNERS of plate {p + 1} are degenerate")
        ex /= np.linalg.norm(ex)
        ez /= np.linalg.norm(ez)
        ey = np.cross(ez, ex)
        rot = np.column_stack([ex, ey, ez])
        origin = origin_all[:, p] * lfac
        if origin[2] > 0:
            origin = -origin if ptype != 3 else np.array([origin[0], origin[1], -origin[2]])

        def wrench(ch):
            ch = cal @ ch if cal is not None else ch
            return _local_wrench(ptype, ch * fac[:, None], origin)

        f_local, m_c = wrench(raw)
        rest = plate_checks.unloaded_level(-f_local[:, 2])
        if zero_baseline and window is not None:
            a, b = window
            base = raw[:, a:b].mean(axis=1, keepdims=True)
            if ptype == 1:
                base[3:5] = 0.0  # COP channels are positions, not offsets
            f0, m0 = wrench(raw - base)
            level = plate_checks.unloaded_level(-f0[:, 2])
            fz_window = float(np.mean(-f_local[a:b, 2]))
            if level < -5.0:
                notes.append(f"baseline: FORCE_PLATFORM:ZERO frames {a // spf + 1}-{b // spf} carry load "
                             f"(vertical {fz_window:.1f} N): not subtracted")
            else:
                f_local, m_c, rest = f0, m0, level
                notes.append(f"baseline: subtracted the mean of frames {a // spf + 1}-{b // spf} "
                             f"(FORCE_PLATFORM:ZERO; vertical {fz_window:.1f} N)")
        elif zero_baseline:
            notes.append(f"baseline: none subtracted (FORCE_PLATFORM:ZERO {_zero_text(zero)} names no valid frames)")
        else:
            notes.append("baseline: none subtracted (turned off: --no-zero)")
        fz = f_local[:, 2]
        # plate z points down, so |Fz| is the vertical load whatever the output sign
        ok = np.abs(fz) >= cop_threshold
        with np.errstate(divide="ignore", invalid="ignore"):
            px = np.where(ok, -m_c[:, 1] / fz, np.nan)
            py = np.where(ok, m_c[:, 0] / fz, np.nan)
        # plate z points down: the free moment about the upward normal is minus the z part
        tz = -(m_c[:, 2] - px * f_local[:, 1] + py * f_local[:, 0])
        cop_local = np.column_stack([px, py, np.zeros_like(px)])
        centre = corners.mean(axis=0)
        plate = ForcePlate(
            index=p, plate_type=ptype, rate=rate, time=time, force=f_local @ rot.T, moment=m_c @ rot.T,
            cop=centre + cop_local @ rot.T, free_moment=tz, corners=corners, rotation=rot, origin=origin,
            source=source, channels=raw, notes=notes,
        )
        plate.warnings = _quality(plate, rest, chans, labels, threshold)
        plates.append(plate)
    return plates


def _zero_text(zero) -> str:
    if zero is None:
        return "absent"
    return "-".join(str(int(v)) for v in np.asarray(zero).reshape(-1)[:2])


def _quality(plate: ForcePlate, rest: float, chans, labels, threshold: float) -> list[str]:
    """Data-quality warnings of one plate (see :mod:`footfe.gait.plate_checks`)."""
    names = [labels[c] if c < len(labels) and labels[c] else f"{c + 1}" for c in chans]
    out = []
    if abs(rest) > 5.0:
        out.append(f"the plate reads {rest:.1f} N vertical when unloaded (5th percentile of the record): a baseline "
                   f"offset; stance and loads are off by that much (zero the plate, or set FORCE_PLATFORM:ZERO)")
    loaded = plate_checks.loaded_span(plate.vertical, threshold)
    out += plate_checks.constant_stretches(plate.channels, plate.time, loaded, names)
    out += plate_checks.saturated_runs(plate.channels, plate.time, names)
    out += plate_checks.cop_outside(plate, threshold)
    return [f"plate {plate.index + 1}: {w}" for w in out]


def pick_plate(plates: list[ForcePlate], choice: int | None = None) -> ForcePlate:
    """The plate the foot struck: the user's 1-based ``choice`` or the largest vertical impulse."""
    if not plates:
        raise GaitDataError("pick_plate: no force plates given")
    if choice is not None:
        if not 1 <= choice <= len(plates):
            raise GaitDataError(f"{plates[0].source}: plate {choice} requested, the file has {len(plates)}")
        return plates[choice - 1]
    return max(plates, key=lambda pl: pl.impulse())
