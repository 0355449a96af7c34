"""The interventions of the study's Table 4.5 and beyond, as named gait-instant cases
(mm, N, MPa, rad): barefoot on the rigid floor, the flat foam mat, the mat with a
metatarsal pad, with a softer plug under the head of peak pressure, and shaped as a
total-contact insole (:mod:`footfe.model.interventions`).

:func:`intervention_cases` returns ``{name: Model}`` for one foot mesh, GRF and joint
angles, so any barefoot-vs-cases table can compile and run them (one after the other or
through :func:`footfe.analysis.executor.make_executor`). The plug goes under the head of
peak barefoot pressure: solve ``barefoot`` first and pass
:func:`mth_of_peak_pressure` of its result.

Example
-------
>>> from footfe.studies.interventions import intervention_cases
>>> cases = intervention_cases(mesh=None, plug="MTH2", build_mesh=False)
>>> list(cases)
['barefoot', 'flat_mat', 'metatarsal_pad', 'soft_plug', 'total_contact']
>>> cases["soft_plug"].contacts[0].plug.under, cases["barefoot"].contacts[0].name
('MTH2', 'floor')
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..model.interventions import MTH_NAMES, MetatarsalPad, SoftPlug, TotalContact
from ..model.spec import STUDY_GRF_N, Floor, FoamMat
from .scenarios import gait_instant_model

__all__ = ["CASE_NAMES", "MAT_SETS", "parse_case_names", "intervention_cases", "mth_of_peak_pressure"]

#: The cases :func:`intervention_cases` makes, in table order.
CASE_NAMES = ("barefoot", "flat_mat", "metatarsal_pad", "soft_plug", "total_contact")
#: The mat's hyperfoam sets (:mod:`footfe.materials.presets`): the printed one and the corrected beta3.
MAT_SETS = ("poron", "poron_beta3_0.030")


def parse_case_names(text: str) -> list[str]:
    """The cases compared with barefoot from comma-separated text (``"flat_mat,soft_plug"``),
    in the given order; each of :data:`CASE_NAMES` but barefoot, at most once.

    >>> parse_case_names(" flat_mat, total_contact")
    ['flat_mat', 'total_contact']
    """
    names = [n.strip() for n in str(text).split(",") if n.strip()]
    choices = ", ".join(CASE_NAMES[1:])
    if not names:
        raise ValueError(f"name at least one case of {choices}")
    bad = [n for n in names if n not in CASE_NAMES[1:]]
    if bad:
        raise ValueError(f"{', '.join(bad)} is not a case; cases are {choices} (barefoot is always solved)")
    if len(set(names)) != len(names):
        raise ValueError(f"each case at most once, got {text!r}")
    return names


def intervention_cases(mesh=None, grf_N=STUDY_GRF_N, joint_angles=None, joint_moments=None,
                       mat: FoamMat | None = None, pad: MetatarsalPad | None = None,
                       plug: SoftPlug | str | None = None, contour: TotalContact | None = None,
                       floor: Floor | None = None, materials=None, increments: int = 5,
                       build_mesh: bool = True) -> dict:
    """The gait-instant :class:`~footfe.model.Model` of each case, ``{name: Model}``.

    Parameters
    ----------
    mesh : FootMesh or None (the default phantom, meshed once for all cases)
    grf_N, joint_angles, joint_moments, floor, materials, increments :
        as :func:`footfe.studies.gait_instant_model`, the same for every case
    mat : FoamMat, the flat mat every intervention is made from (default ``FoamMat()``:
        12.7 mm Poron); a shaped ``mat`` is an error (give the pieces instead)
    pad : MetatarsalPad (default ``MetatarsalPad()``)
    plug : SoftPlug, a head name ("MTH2": ``SoftPlug(under="MTH2")``) or None, which
        leaves the ``soft_plug`` case out (its head comes from a barefoot solve)
    contour : TotalContact (default ``TotalContact()``)
    build_mesh : False keeps ``mesh=None`` as is (to inspect the specs without meshing)
    """
    mat = FoamMat() if mat is None else mat
    if not isinstance(mat, FoamMat) or not mat.is_flat:
        raise ValueError(f"mat must be a flat FoamMat (the pad, plug and contour are given separately), got {mat!r}")
    if isinstance(plug, str):
        plug = SoftPlug(under=plug)
    mats = {
        "flat_mat": mat,
        "metatarsal_pad": replace(mat, pad=pad or MetatarsalPad()),
        "soft_plug": replace(mat, plug=plug) if plug is not None else None,
        "total_contact": replace(mat, contour=contour or TotalContact()),
    }
    common = dict(grf_N=grf_N, joint_angles=joint_angles, joint_moments=joint_moments, materials=materials,
                  increments=increments)
    barefoot = gait_instant_model(mesh, floor=floor, build_mesh=build_mesh, **common)
    cases = {"barefoot": barefoot}
    for name in CASE_NAMES[1:]:
        if mats[name] is not None:
            cases[name] = gait_instant_model(barefoot.mesh, mat=mats[name], build_mesh=False, **common)
    return cases


def mth_of_peak_pressure(result, mesh, contact: str | None = None, step: int = -1) -> str:
    """The metatarsal head (``"MTH1"``..``"MTH5"``) nearest in plan view to the node of
    peak contact pressure of ``result`` (a :class:`footfe.analysis.RunResult` collected
    with contact fields) on the foot ``mesh`` (its ``MTHi_centre`` landmarks); ``contact``
    defaults to the step's only contact."""
    record = result.steps[step]
    if not record.contacts:
        raise ValueError("the result has no contact fields (run it with a FieldCollector)")
    if contact is None:
        if len(record.contacts) != 1:
            raise ValueError(f"the result has several contacts {sorted(record.contacts)}; name one")
        contact = next(iter(record.contacts))
    fields = record.contacts[contact]
    heads = [n for n in MTH_NAMES if f"{n}_centre" in mesh.landmarks]
    if not heads:
        raise ValueError("the mesh has no metatarsal-head landmarks (MTH1_centre ...)")
    if len(fields.pressure) == 0 or not np.max(fields.pressure) > 0:
        raise ValueError(f"contact {contact!r} carries no pressure")
    node = int(fields.nodes[int(np.argmax(fields.pressure))])
    xy = mesh.points[node, :2]
    centres = np.array([np.asarray(mesh.landmarks[f"{n}_centre"], float)[:2] for n in heads])
    return heads[int(np.argmin(np.linalg.norm(centres - xy, axis=1)))]
