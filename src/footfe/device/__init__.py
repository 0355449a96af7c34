"""The MRI loading device: piston calibration, loading protocol, tissue thickness strain.

Units: force N, system pressure MPa (1 MPa * 1 mm^2 = 1 N), area mm^2, length mm, deg.
Submodules: :mod:`~footfe.device.piston`, :mod:`~footfe.device.protocol`,
:mod:`~footfe.device.thickness`.

Example
-------
>>> from footfe.device import build_protocol
>>> [round(s.vertical_mpa, 3) for s in build_protocol(vertical=506.7, horizontal=0.0, levels=[100]).steps]
[0.5, 0.5, 1.0, 1.0]
"""

from .piston import SEAL_LIMIT_MPA, STUDY_HORIZONTAL_AREA, STUDY_VERTICAL_AREA, PistonCalibration
from .protocol import LoadingProtocol, ProtocolStep, SealPressureWarning, build_protocol
from .thickness import surface_thickness, thickness_series, thickness_strain, tissue_thickness

__all__ = [
    "SEAL_LIMIT_MPA", "STUDY_HORIZONTAL_AREA", "STUDY_VERTICAL_AREA", "PistonCalibration",
    "LoadingProtocol", "ProtocolStep", "SealPressureWarning", "build_protocol",
    "surface_thickness", "thickness_series", "thickness_strain", "tissue_thickness",
]
