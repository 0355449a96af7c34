"""Which joint angles the 10 mask peaks determine: the bone-configuration search's
identifiability section (angles deg, pressures kPa).

At the search's optimum the finite-difference Jacobian ``J`` (10 masks x joints, kPa/deg)
linearises the mask peaks in the angles. With a noise level ``s`` (kPa) on every measured
peak, the Gauss-Newton covariance of the angles is ``s^2 (J^T J)^-1``
(:func:`footfe.inverse.identifiability.analyse` with a known noise): per angle a standard
error and an approximate 95 % interval. An angle is *determined* when its interval's
half-width is within :data:`ANGLE_TOL_DEG` (the issue's 0.5 deg); directions of ``J^T J``
with eigenvalue below ``1e-10`` of the largest are flat (the peaks do not see them at all).

The noise level is, unless given, the larger of the sensors' quantisation (a uniform error
of one pressure step, :data:`PRESSURE_STEP_KPA` / sqrt(12)) and the RMS residual of the
optimum (for a real frame the model's misfit, for a twin how far the search got): a
residual larger than the sensors' resolution is an error the angles cannot explain, and
an angle whose interval is wider than the tolerance at that level is not fixed by the peaks.

Example
-------
>>> import numpy as np
>>> J = np.zeros((10, 2)); J[0, 0] = 100.0; J[1, 1] = 0.5     # kPa/deg: joint B barely seen
>>> a = angle_identifiability(J, np.zeros(10), [1.0, -2.0], ("TMT2", "MTP4"))
>>> a.determined.tolist()
[True, False]
>>> print(a.verdict().splitlines()[0])
The mask peaks determine: TMT2 (+/- 0.028 deg) (95 % intervals, noise 1.4 kPa: the sensors' resolution).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..inverse.identifiability import Identifiability, analyse

__all__ = ["ANGLE_TOL_DEG", "PRESSURE_STEP_KPA", "AngleIdentifiability", "angle_identifiability", "default_noise_kpa"]

#: An angle is determined when its 95 % interval's half-width is within this, deg (issue 11:
#: a twin recovers the angles to 0.5 deg).
ANGLE_TOL_DEG = 0.5

#: Pressure step of a mat's sensors, kPa: the emed platform's 5 kPa (a pedar insole's is
#: 2.5 kPa, as the steps of ``pedar_example.asc``).
PRESSURE_STEP_KPA = 5.0


#: :attr:`AngleIdentifiability.noise_source` when the noise level is the optimum's residual.
RESIDUAL = "the RMS residual"


def default_noise_kpa(residual_kpa, step_kpa: float = PRESSURE_STEP_KPA) -> tuple[float, str]:
    """``(noise, source)``: the larger of the quantisation error of a ``step_kpa`` sensor
    (``step / sqrt(12)``, kPa) and the RMS of ``residual_kpa``, and which one it is.

    >>> default_noise_kpa([3.0, -3.0])
    (3.0, 'the RMS residual')
    """
    r = np.asarray(residual_kpa, dtype=float).reshape(-1)
    quant = float(step_kpa) / np.sqrt(12.0)
    rms = float(np.sqrt(np.mean(r**2))) if r.size else 0.0
    return (rms, RESIDUAL) if rms > quant else (quant, "the sensors' resolution")


@dataclass
class AngleIdentifiability:
    """Per joint angle: the approximate 95 % interval from the mask-pressure Jacobian and a
    noise level, determined or not, and a verdict in words (module docstring).

    Attributes
    ----------
    joints : tuple of str
    angles_deg : (n,) the optimum, deg
    jacobian : (10, n) d peak / d angle at the optimum, kPa/deg (finite differences)
    noise_kpa : the noise level of a measured peak, kPa
    noise_source : where it comes from, in words
    tol_deg : an angle is determined when its interval's half-width is within this
    ident : the :class:`~footfe.inverse.identifiability.Identifiability` behind it
    residual_rms_kpa : the optimum's RMS residual, kPa
    """

    joints: tuple
    angles_deg: np.ndarray
    jacobian: np.ndarray
    noise_kpa: float
    noise_source: str
    tol_deg: float
    ident: Identifiability
    residual_rms_kpa: float = 0.0

    @property
    def half_width_deg(self) -> np.ndarray:
        """(n,) half-widths of the 95 % intervals, deg (inf along flat directions)."""
        iv = self.ident.interval
        return 0.5 * (iv[:, 1] - iv[:, 0])

    @property
    def determined(self) -> np.ndarray:
        """(n,) bool: the interval's half-width is within :attr:`tol_deg`."""
        return self.ident.determined(abs_tol=self.tol_deg)

    @property
    def at_noise_floor(self) -> bool:
        """The optimum's RMS residual is within the sensors' resolution (else the model does
        not reach the peaks: a misfit, or a local minimum of the search)."""
        return bool(self.residual_rms_kpa <= PRESSURE_STEP_KPA / np.sqrt(12.0))

    @property
    def singular_values(self) -> np.ndarray:
        """Singular values of the Jacobian, kPa/deg, descending: how much the peaks change
        per degree along the best- to the least-seen combination of angles."""
        return np.sqrt(self.ident.eigenvalues[::-1])

    def verdict(self) -> str:
        """Which angles the peaks determine, which not, the weakest combination, in words."""
        text = self.ident.verdict(abs_tol=self.tol_deg, unit="deg", max_pairs=3).replace("The data determine",
                                                                             "The mask peaks determine")
        pct = int(round(100 * self.ident.confidence))
        text = text.replace(f"({pct} % intervals).",
                            f"({pct} % intervals, noise {self.noise_kpa:.2g} kPa: {self.noise_source}).")
        if not self.at_noise_floor:
            text = (f"The optimum's RMS residual ({self.residual_rms_kpa:.2g} kPa) exceeds the sensors' resolution "
                    f"({PRESSURE_STEP_KPA / np.sqrt(12.0):.2g} kPa): the model does not reach the measured peaks "
                    f"here (a misfit of the model, or a local minimum of the search: a twin should reach ~0), and "
                    f"the intervals take the larger of it and the noise as the noise.\n" + text)
        if not self.determined.any():
            text = (f"No angle is determined to {self.tol_deg:g} deg at a noise of {self.noise_kpa:.2g} kPa "
                    f"({self.noise_source}).\n" + text)
        return text

    def to_dict(self) -> dict:
        """JSON-ready dict (deg, kPa)."""
        def num(v):
            return float(v) if np.isfinite(v) else None

        return {"noise_kPa": self.noise_kpa, "noise_source": self.noise_source, "tol_deg": self.tol_deg,
                "at_noise_floor": self.at_noise_floor,
                "confidence": self.ident.confidence,
                "half_width_deg": {j: num(h) for j, h in zip(self.joints, self.half_width_deg)},
                "determined": {j: bool(d) for j, d in zip(self.joints, self.determined)},
                "singular_values_kPa_per_deg": self.singular_values.tolist(),
                "weakest_direction": {j: float(c) for j, c in zip(self.joints, self.ident.weakest)},
                "jacobian_kPa_per_deg": self.jacobian.tolist(), "verdict": self.verdict()}

    def table(self) -> str:
        """Markdown: per joint the optimum, its interval and determined or not; then the verdict."""
        pct = int(round(100 * self.ident.confidence))
        lines = [f"| joint | optimised deg | {pct} % interval, deg | determined to {self.tol_deg:g} deg |",
                 "|---|---|---|---|"]
        for j, a, h, d in zip(self.joints, self.angles_deg, self.half_width_deg, self.determined):
            width = f"+/- {h:.2g}" if np.isfinite(h) else "unbounded"
            lines.append(f"| {j} | {a:.2f} | {width} | {'yes' if d else 'no'} |")
        return "\n".join(lines + ["", self.verdict()])


def angle_identifiability(jacobian, residual_kpa, angles_deg, joints, noise_kpa: float | None = None,
                          tol_deg: float = ANGLE_TOL_DEG, confidence: float = 0.95) -> AngleIdentifiability:
    """:class:`AngleIdentifiability` from the Jacobian (10 masks x joints, kPa/deg) and the
    residual ``model - measured`` (kPa) at the optimum ``angles_deg``; ``noise_kpa`` (default
    :func:`default_noise_kpa` of the residual). Raises ValueError in the user's words."""
    J = np.asarray(jacobian, dtype=float)
    r = np.asarray(residual_kpa, dtype=float).reshape(-1)
    x = np.asarray(angles_deg, dtype=float).reshape(-1)
    if J.shape != (len(r), len(x)) or len(joints) != len(x):
        raise ValueError(f"the Jacobian must be (masks, joints) = ({len(r)}, {len(x)}), got {J.shape}")
    if noise_kpa is None:
        noise, source = default_noise_kpa(r)
    else:
        if not (np.isfinite(noise_kpa) and noise_kpa > 0):
            raise ValueError(f"the noise level must be > 0 kPa, got {noise_kpa!r}")
        noise, source = float(noise_kpa), "given"
    if not tol_deg > 0:
        raise ValueError(f"the angle tolerance must be > 0 deg, got {tol_deg!r}")
    ident = analyse(J, r, p=x, names=list(joints), confidence=confidence, noise=noise)
    return AngleIdentifiability(tuple(joints), x, J, noise, source, float(tol_deg), ident,
                                float(np.sqrt(np.mean(r**2))))
