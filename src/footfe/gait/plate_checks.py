"""Data-quality checks of one force plate: dead or clipped channels, COP off the plate, offsets.

Each check returns warnings (one line each, with the time range) instead of silently
letting a bad recording become a loading scheme:

- :func:`constant_stretches`: a plate channel that holds exactly the same value for at
  least ``min_s`` seconds (and 20 samples) while the plate is loaded. A live transducer
  always shows noise; the real integer files here hold a value for at most 8 samples
  (40 ms at 200 Hz) under load, so 0.1 s is well clear of quantisation.
- :func:`saturated_runs`: a channel sitting at its record extreme for at least 5
  samples in a row, where that extreme is far from the channel's resting level (more
  than half its range): the ADC clipped (the real files reach their extremes for at most
  4 samples).
- :func:`cop_outside`: the centre of pressure more than ``tol`` mm outside the plate
  outline while the vertical force exceeds the stance threshold.
- :func:`unloaded_level`: the plate's resting vertical force (5th percentile of the
  record), which should be ~0 N once the baseline is removed.

Units: s, N, mm.

Example
-------
>>> import numpy as np
>>> from footfe.gait.plate_checks import constant_stretches
>>> t = np.arange(1000) / 1000.0
>>> x = np.sin(7 * t) * 100; x[300:500] = 0.0
>>> constant_stretches(x[None], t, np.ones(1000, bool), ["Fz"])
['channel Fz is constant (0) for 0.199 s (0.300-0.499 s) while the plate is loaded: a dead or disconnected transducer?']
"""

from __future__ import annotations

import numpy as np


def true_runs(mask) -> list[tuple[int, int]]:
    """(first, last) inclusive index pairs of the True runs of a 1-D boolean ``mask``.

    >>> true_runs([False, True, True, False, True])
    [(1, 2), (4, 4)]
    """
    d = np.diff(np.concatenate([[0], np.asarray(mask, bool).astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1).tolist(), (np.flatnonzero(d == -1) - 1).tolist()))


def _span(time: np.ndarray, a: int, b: int) -> str:
    return f"{time[a]:.3f}-{time[b]:.3f} s"


def _spans(time: np.ndarray, runs: list[tuple[int, int]], gap_s: float = 0.1, show: int = 3) -> str:
    """Runs closer than ``gap_s`` merged, the first ``show`` as time ranges, the rest counted."""
    merged: list[list[int]] = []
    for a, b in runs:
        if merged and time[a] - time[merged[-1][1]] <= gap_s:
            merged[-1][1] = b
        else:
            merged.append([a, b])
    text = ", ".join(_span(time, a, b) for a, b in merged[:show])
    return text + (f" and {len(merged) - show} more" if len(merged) > show else "")


def _clip_levels(x: np.ndarray) -> set[float]:
    """The record extremes of ``x`` that lie far (over half the range) from its resting level."""
    lo, hi = float(x.min()), float(x.max())
    rest = float(np.median(x))
    return {e for e in (hi, lo) if hi > lo and abs(e - rest) > 0.5 * (hi - lo)}


def loaded_span(vertical: np.ndarray, threshold: float) -> np.ndarray:
    """Boolean mask from the first to the last sample with vertical force above ``threshold``."""
    on = np.flatnonzero(np.asarray(vertical) > threshold)
    mask = np.zeros(len(vertical), bool)
    if on.size:
        mask[on[0] : on[-1] + 1] = True
    return mask


def constant_stretches(channels, time, loaded, labels, min_s: float = 0.1, min_n: int = 20) -> list[str]:
    """Warnings for channels that are exactly constant for ``>= min_s`` s and ``>= min_n``
    samples inside the ``loaded`` mask."""
    out = []
    channels = np.atleast_2d(np.asarray(channels, dtype=float))
    rate = 1.0 / np.median(np.diff(time)) if len(time) > 1 else 1.0
    need = max(min_n, int(np.ceil(min_s * rate)))
    for x, name in zip(channels, labels):
        same = np.concatenate([[False], x[1:] == x[:-1]])
        # a run starts one sample before its first repeat
        clip = _clip_levels(x)  # a run at a clip level is saturation, reported by saturated_runs
        runs = [(a - 1, b) for a, b in true_runs(same)
                if b - a + 2 >= need and loaded[a - 1 : b + 1].all() and x[a] not in clip]
        if runs:
            total = sum(b - a for a, b in runs) / rate
            value = ", ".join(sorted({f"{x[a] + 0.0:g}" for a, _ in runs})[:3])
            out.append(f"channel {name} is constant ({value}) for {total:.3f} s ({_spans(time, runs)}) "
                       f"while the plate is loaded: a dead or disconnected transducer?")
    return out


def saturated_runs(channels, time, labels, min_n: int = 5) -> list[str]:
    """Warnings for channels clipped at their record extreme for ``>= min_n`` samples."""
    out = []
    for x, name in zip(np.atleast_2d(np.asarray(channels, dtype=float)), labels):
        for ext in sorted(_clip_levels(x), reverse=True):
            runs = [(a, b) for a, b in true_runs(x == ext) if b - a + 1 >= min_n]
            if runs:
                n = sum(b - a + 1 for a, b in runs)
                out.append(f"channel {name} is saturated at {ext:g} for {n} samples ({_spans(time, runs)}): "
                           f"the amplifier range was exceeded, forces there are too small")
    return out


def cop_outside(plate, threshold: float, tol: float = 5.0) -> list[str]:
    """Warnings for centre-of-pressure samples more than ``tol`` mm outside the plate while
    the vertical force exceeds ``threshold`` N (the outline from the plate's corners)."""
    local = (plate.cop - plate.centre) @ plate.rotation  # plate axes
    half = np.abs((plate.corners - plate.centre) @ plate.rotation).max(axis=0)
    loaded = plate.vertical > threshold
    with np.errstate(invalid="ignore"):
        off = np.max(np.abs(local[:, :2]) - half[:2], axis=1)
    bad = loaded & np.isfinite(off) & (off > tol)
    runs = true_runs(bad)
    if not runs:
        return []
    return [f"centre of pressure up to {np.nanmax(off[bad]):.0f} mm outside the plate while loaded "
            f"({_spans(plate.time, runs)}): a foot partly off the plate, or wrong FORCE_PLATFORM:ORIGIN/CORNERS"]


def unloaded_level(vertical) -> float:
    """Resting vertical force (N): the 5th percentile of the record."""
    v = np.asarray(vertical, dtype=float)
    return float(np.percentile(v, 5)) if v.size else 0.0
