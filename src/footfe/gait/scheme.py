"""A subject's loading scheme: mean +/- SD over trials, and the walking vs device comparison.

:class:`LoadingScheme` is the study's Table 2.2 row for one subject: % stance at peak MTH
pressure, vertical GRF, A-P / M-L / net horizontal shear, shear angle, sagittal
inclination and peak MTH pressure, each as mean and sample SD (n - 1) over the trials.
Angles are averaged on the circle (``scipy.stats.circmean``); their SD is the sample SD
of the deviations from that mean wrapped to +/-180 deg, which equals the ordinary SD for
angles that do not straddle +/-180 deg (scipy's ``circstd``, sqrt(-2 ln R), does not, so
it would not be comparable with the study's table). Saved as JSON (read back by ``footfe device protocol``)
and CSV (one row per subject, ``<quantity>_mean`` / ``<quantity>_sd`` columns).

:func:`table_2_3` is the Table 2.3 row: peak MTH pressure and its region during walking
versus in the loading device.

Units: N, kPa, deg, % of stance.

Example
-------
>>> from footfe.gait.scheme import LoadingScheme
>>> s = LoadingScheme.from_rows("S1", [{"vertical_N": 800.0, "angle_deg": 10.0},
...                                    {"vertical_N": 820.0, "angle_deg": -10.0}])
>>> s.mean["vertical_N"], round(s.sd["vertical_N"], 2), round(s.mean["angle_deg"], 6)
(810.0, 14.14, 0.0)
"""

from __future__ import annotations

import csv
import json
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import GaitDataError
from .masks import MTH_REGIONS, FootMasks
from .pressure import PressureRecording

#: Quantities of Table 2.2, in column order.
QUANTITIES = (
    "percent_stance",
    "vertical_N",
    "ap_N",
    "ml_N",
    "horizontal_N",
    "angle_deg",
    "inclination_deg",
    "peak_mth_kPa",
)
ANGLES = ("angle_deg", "inclination_deg")
SCHEME_FORMAT = "footfe-loading-scheme/1"


def _stats(values: list[float], angle: bool) -> tuple[float | None, float | None]:
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=float)
    if v.size == 0:
        return None, None
    if angle:
        from scipy.stats import circmean

        m = float(circmean(v, high=180.0, low=-180.0))
        dev = (v - m + 180.0) % 360.0 - 180.0
        sd = float(np.sqrt((dev**2).sum() / (v.size - 1))) if v.size > 1 else None
        return float(m), sd
    return float(v.mean()), (float(v.std(ddof=1)) if v.size > 1 else None)


@dataclass
class LoadingScheme:
    """Mean and SD over a subject's trials (see the module doc).

    Attributes
    ----------
    subject : str
    n_trials : int
    mean, sd : dict[str, float or None]
        Keyed by :data:`QUANTITIES` (None where no trial gave the value, SD None for n = 1).
    trials : list of dict
        Per-trial rows (``TrialResult.row()``).
    mth_region : str or None
        Most frequent region of the peak MTH pressure.
    instant : str or None
        What the loading instant of the trials is (``"peak MTH pressure"``, or the
        push-off maximum of Fz without a pressure recording; ``"mixed"`` if they differ).
    """

    subject: str
    n_trials: int
    mean: dict[str, float | None]
    sd: dict[str, float | None]
    trials: list[dict] = field(default_factory=list)
    mth_region: str | None = None
    instant: str | None = None

    @classmethod
    def from_rows(cls, subject: str, rows: list[dict]) -> "LoadingScheme":
        """From per-trial dicts carrying (some of) :data:`QUANTITIES`."""
        if not rows:
            raise GaitDataError(f"loading scheme {subject}: no trials")
        mean, sd = {}, {}
        for q in QUANTITIES:
            mean[q], sd[q] = _stats([r.get(q) for r in rows], q in ANGLES)
        regions = [r.get("peak_mth_region") for r in rows if r.get("peak_mth_region")]
        region = Counter(regions).most_common(1)[0][0] if regions else None
        instants = {r.get("instant") for r in rows if r.get("instant")}
        instant = instants.pop() if len(instants) == 1 else ("mixed" if instants else None)
        return cls(str(subject), len(rows), mean, sd, [dict(r) for r in rows], region, instant)

    @classmethod
    def from_trials(cls, subject: str, trials) -> "LoadingScheme":
        """From :class:`~footfe.gait.trial.TrialResult` objects."""
        return cls.from_rows(subject, [t.row() for t in trials])

    # ---------------------------------------------------------------- the loads to replay
    def _need(self, q: str) -> float:
        v = self.mean.get(q)
        if v is None:
            raise GaitDataError(f"loading scheme {self.subject}: no value for {q}")
        return float(v)

    @property
    def vertical(self) -> float:
        """Mean vertical GRF (N)."""
        return self._need("vertical_N")

    @property
    def horizontal(self) -> float:
        """Mean net horizontal shear (N)."""
        return self._need("horizontal_N")

    @property
    def angle(self) -> float:
        """Mean shear angle (deg, 0 = toe -> heel, 90 = medial -> lateral)."""
        return self._need("angle_deg")

    # ---------------------------------------------------------------- I/O
    def to_dict(self) -> dict:
        return {
            "format": SCHEME_FORMAT,
            "units": {"force": "N", "pressure": "kPa", "angle": "deg", "percent_stance": "%"},
            "subject": self.subject,
            "n_trials": self.n_trials,
            "mean": self.mean,
            "sd": self.sd,
            "mth_region": self.mth_region,
            "instant": self.instant,
            "trials": self.trials,
        }

    def to_json(self) -> str:
        def clean(o):
            if isinstance(o, dict):
                return {k: clean(v) for k, v in o.items()}
            if isinstance(o, list):
                return [clean(v) for v in o]
            if isinstance(o, (float, np.floating)):
                return None if not np.isfinite(o) else float(o)
            if isinstance(o, np.integer):
                return int(o)
            return o

        return json.dumps(clean(self.to_dict()), indent=2)

    def save_json(self, path: str | Path) -> Path:
        path = Path(path)
        path.write_text(self.to_json())
        return path

    @classmethod
    def load_json(cls, path: str | Path) -> "LoadingScheme":
        """Read a scheme written by :meth:`save_json`; :class:`GaitDataError` if it is not one."""
        path = Path(path)
        if path.is_dir():
            raise GaitDataError(f"{path}: is a folder; give the loading scheme JSON written by 'footfe gait --out'")
        try:
            d = json.loads(path.read_text())
        except FileNotFoundError:
            raise GaitDataError(f"{path}: no such loading scheme file") from None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            raise GaitDataError(f"{path}: not a footfe loading scheme (not JSON); give the file written by "
                                f"'footfe gait --out'") from None
        if not isinstance(d, dict) or d.get("format") != SCHEME_FORMAT:
            raise GaitDataError(f"{path}: not a footfe loading scheme (format {SCHEME_FORMAT!r} expected)")
        try:
            return cls(d["subject"], int(d["n_trials"]), dict(d["mean"]), dict(d["sd"]), list(d.get("trials", [])),
                       d.get("mth_region"), d.get("instant"))
        except (KeyError, TypeError, ValueError) as exc:
            raise GaitDataError(f"{path}: loading scheme misses {exc}") from None


def write_table_2_2_csv(schemes: list[LoadingScheme], path: str | Path) -> Path:
    """Table 2.2 as CSV: subject, n_trials, ``<q>_mean``, ``<q>_sd`` for every quantity,
    the MTH region and the instant (how it was chosen: a reader of the CSV alone must know
    whether the row is at peak MTH pressure or at the push-off maximum of Fz)."""
    path = Path(path)
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["subject", "n_trials"] + [f"{q}_{s}" for q in QUANTITIES for s in ("mean", "sd")] + ["mth_region", "instant"])
        for sc in schemes:
            vals = []
            for q in QUANTITIES:
                for v in (sc.mean.get(q), sc.sd.get(q)):
                    vals.append("" if v is None else f"{v:.6g}")
            w.writerow([sc.subject, sc.n_trials] + vals + [sc.mth_region or "", sc.instant or ""])
    return path


def format_mean_sd(mean: float | None, sd: float | None, digits: int = 1) -> str:
    """``"812.3 +/- 14.1"`` (or ``"-"`` for a missing value)."""
    if mean is None:
        return "-"
    return f"{mean:.{digits}f}" + ("" if sd is None else f" +/- {sd:.{digits}f}")


def device_peak_mth(recording: PressureRecording, masks: FootMasks) -> tuple[float, str]:
    """(peak pressure kPa, MTH region) of an in-device pressure recording."""
    per = {r: float(recording.region_peak(masks.region(r)).max()) for r in MTH_REGIONS}
    region = max(per, key=per.get)
    return per[region], region


def table_2_3(walking: LoadingScheme, device: tuple[float, str] | None) -> dict:
    """Table 2.3 row: peak walking vs in-device peak MTH pressure (kPa) and regions."""
    row = {
        "subject": walking.subject,
        "walking_peak_mth_kPa": walking.mean.get("peak_mth_kPa"),
        "walking_peak_mth_sd_kPa": walking.sd.get("peak_mth_kPa"),
        "walking_region": walking.mth_region,
        "device_peak_mth_kPa": None,
        "device_region": None,
        "device_to_walking": None,
    }
    if device is not None:
        row["device_peak_mth_kPa"], row["device_region"] = float(device[0]), device[1]
        w = row["walking_peak_mth_kPa"]
        if w:
            row["device_to_walking"] = float(device[0]) / w
    return row


TABLE_2_3_COLUMNS = (
    "subject", "walking_peak_mth_kPa", "walking_peak_mth_sd_kPa", "walking_region",
    "device_peak_mth_kPa", "device_region", "device_to_walking",
)


def write_table_2_3_csv(rows: list[dict], path: str | Path) -> Path:
    """Table 2.3 rows (from :func:`table_2_3`) as CSV, one subject per line."""
    path = Path(path)
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(TABLE_2_3_COLUMNS)
        for r in rows:
            w.writerow(["" if r.get(c) is None else (f"{r[c]:.6g}" if isinstance(r[c], float) else r[c]) for c in TABLE_2_3_COLUMNS])
    return path
