"""The bone configuration search's result (Table 4.2, Fig. 4.4): peaks per mask (kPa),
angles (deg), moments (N mm), its table, JSON and figure (:mod:`footfe.studies.bone_config`
makes it).

Example
-------
>>> import numpy as np
>>> rms_kpa(np.array([3.0, 4.0]), np.array([0.0, 0.0]))
3.5355...
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from ..gait.masks import MTH_REGIONS, TOE_REGIONS

__all__ = ["MASKS", "BoneConfigResult", "rms_kpa"]

#: The 10 masks of Table 4.2, in its order.
MASKS = MTH_REGIONS + TOE_REGIONS


def rms_kpa(model, measured) -> float:
    """Root mean square of ``model - measured`` over the masks (same unit as the inputs)."""
    d = np.asarray(model, dtype=float) - np.asarray(measured, dtype=float)
    return float(np.sqrt(np.mean(d**2)))


@dataclass
class BoneConfigResult:
    """The bone configuration search's answer (Table 4.2, Fig. 4.4); see :mod:`footfe.studies.bone_config`.

    Pressures kPa per mask (:data:`MASKS` order), angles deg, moments N mm. ``optimised``
    is read under the search conditions (frictionless, vertical GRF), ``final`` from the
    solve with friction 0.5 and the full GRF at the optimised angles. ``solves``,
    ``newton_iterations``, ``cpu_s`` (summed over the solves, whichever process ran them)
    and ``factorizations`` count every solve of the search; ``fd_sweeps`` Jacobians were
    formed by finite differences (one probe per joint), ``broyden_updates`` by a rank-one
    update; ``restarts`` searches were started again from beside a local minimum. ``identifiability`` (:class:`~footfe.studies.bone_config_ident.AngleIdentifiability`,
    or None) says per angle how well the mask peaks fix it at the optimum.
    """

    joints: tuple
    measured: np.ndarray
    initial: np.ndarray
    optimised: np.ndarray
    final: np.ndarray
    angles_initial_deg: np.ndarray
    angles_deg: np.ndarray
    moments_Nmm: dict
    images: dict
    layout_origin: tuple
    pitch: float
    solves: int
    newton_iterations: int
    wall_s: float
    message: str
    measured_image: np.ndarray | None = None
    measured_extent: tuple | None = None
    cpu_s: float = 0.0
    factorizations: int = 0
    fd_sweeps: int = 0
    broyden_updates: int = 0
    identifiability: object | None = None
    restarts: int = 0

    def show_measured(self, recording, frame: int) -> None:
        """Keep ``frame`` of a grid ``recording`` (kPa) as the measured panel of :meth:`plot`."""
        if recording.grid_shape is None:
            return
        self.measured_image = recording.to_image(recording.pressure[frame])
        lo, hi = recording.positions.min(axis=0), recording.positions.max(axis=0)
        self.measured_extent = (float(lo[1]), float(hi[1]), float(lo[0]), float(hi[0]))

    def show_twin(self, image) -> None:
        """Keep the twin's own map (MPa, on the model's sensor grid) as the measured panel of
        :meth:`plot`."""
        self.measured_image = 1000.0 * np.asarray(image, dtype=float)
        self.measured_extent = self.grid_extent(self.measured_image.shape)

    def grid_extent(self, shape) -> tuple:
        """(left, right, bottom, top) in mm of a map of ``shape`` on the model's sensor grid."""
        rows, cols = shape
        x0, y0 = self.layout_origin
        return (y0, y0 + cols * self.pitch, x0, x0 + rows * self.pitch)

    @property
    def rms(self) -> dict:
        """RMS error (kPa) of the initial, optimised and final model against the measured peaks."""
        return {k: rms_kpa(getattr(self, k), self.measured) for k in ("initial", "optimised", "final")}

    def to_dict(self) -> dict:
        """JSON-ready dict (kPa, deg, N mm)."""
        return {"masks": list(MASKS), "joints": list(self.joints),
                "measured_kPa": self.measured.tolist(), "initial_kPa": self.initial.tolist(),
                "optimised_kPa": self.optimised.tolist(), "final_kPa": self.final.tolist(),
                "rms_kPa": self.rms, "angles_initial_deg": self.angles_initial_deg.tolist(),
                "angles_deg": self.angles_deg.tolist(), "joint_moments_Nmm": dict(self.moments_Nmm),
                "pitch_mm": self.pitch, "solves": self.solves, "newton_iterations": self.newton_iterations,
                "wall_s": self.wall_s, "cpu_s": self.cpu_s, "factorizations": self.factorizations,
                "fd_sweeps": self.fd_sweeps, "broyden_updates": self.broyden_updates, "restarts": self.restarts,
                "message": self.message,
                "identifiability": None if self.identifiability is None else self.identifiability.to_dict()}

    def to_json(self) -> str:
        """:meth:`to_dict` as JSON text."""
        return json.dumps(self.to_dict(), indent=1)

    def table(self) -> str:
        """Table 4.2 as markdown (peak per mask and RMS), then the angles and joint moments, then
        (when known) which angles the peaks determine."""
        cols = ["mask", "measured kPa", "initial kPa", "optimised kPa", "final (friction 0.5, full GRF) kPa"]
        lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
        for i, m in enumerate(MASKS):
            lines.append(f"| {m} | {self.measured[i]:.0f} | {self.initial[i]:.0f} | {self.optimised[i]:.0f} | "
                         f"{self.final[i]:.0f} |")
        r = self.rms
        lines.append(f"| RMS error | | {r['initial']:.0f} | {r['optimised']:.0f} | {r['final']:.0f} |")
        lines += ["", "| joint | initial deg | optimised deg | moment N mm (final solve) |", "|---|---|---|---|"]
        for j, a0, a in zip(self.joints, self.angles_initial_deg, self.angles_deg):
            mom = self.moments_Nmm.get(j)
            lines.append(f"| {j} | {a0:.2f} | {a:.2f} | {'' if mom is None else f'{mom:.0f}'} |")
        if self.identifiability is not None:
            lines += ["", self.identifiability.table()]
        return "\n".join(lines)

    def plot(self, path):
        """Measured / initial / optimised (final solve) maps side by side (Fig. 4.4), PNG;
        returns ``path``."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        panels = []
        if self.measured_image is not None:
            panels.append(("measured", self.measured_image, self.measured_extent))
        ext = self.grid_extent(self.images["initial"].shape)
        panels += [(f"initial (RMS {self.rms['initial']:.0f} kPa)", 1000.0 * self.images["initial"], ext),
                   (f"optimised (RMS {self.rms['final']:.0f} kPa)", 1000.0 * self.images["final"], ext)]
        vmax = max(float(np.nanmax(p[1])) for p in panels)
        fig, axes = plt.subplots(1, len(panels), figsize=(4 * len(panels), 5))
        for ax, (title, img, e) in zip(np.atleast_1d(axes), panels):
            im = ax.imshow(img, origin="lower", extent=e, vmin=0, vmax=vmax, cmap="jet", interpolation="nearest")
            ax.set_title(title, fontsize=9)
            ax.set_aspect("equal")
        fig.colorbar(im, ax=list(np.atleast_1d(axes)), label="peak plantar pressure (kPa)", shrink=0.8)
        fig.savefig(path, dpi=110)
        plt.close(fig)
        return path
