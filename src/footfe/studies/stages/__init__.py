"""The study's stages, registered in the study's order on :data:`footfe.studies.pipeline.STAGES`.

Landed: ``subject``, ``gait``, ``mri_experiment``; ``identification``, ``bone_configuration``,
``interventions`` and ``sensitivity`` (off unless the study file switches them on);
``gait_instant``, ``mesh_study``. The four opt-in stages are ``optional``: an error ends
their own section ("failed" and why), not the study. When the bone configuration search
runs, the gait instant, the interventions and the gait-instant sensitivity solve at its
optimised angles (:func:`.bone_config.searched_angles`). An analysis that lands replaces its placeholder (registered
with ``available=False``) in place, keeping the order::

    from footfe.studies.pipeline import register_stage

    @register_stage("sensitivity", "Sensitivity to the tissue parameters",
                    tables=("sensitivity",), needs=("subject",))
    def sensitivity_stage(ctx):
        ...  # write files into ctx.folder, ctx.figure / ctx.table / ctx.text
        return {"peaks": ...}
"""

from __future__ import annotations

from ..pipeline import STAGES, register_stage
from .bone_config import bone_config_stage
from .fe import gait_instant_stage, mri_stage
from .gait_lab import gait_stage
from .identification import identification_stage
from .identification import planned_solves as identification_solves
from .interventions import interventions_stage
from .mesh_study import mesh_study_stage
from .sensitivity import sensitivity_inputs, sensitivity_stage
from .subject import subject_stage

__all__ = ["REPORT_TITLES"]

def _bone_solves(config: dict) -> int:
    cfg = config["bone_configuration"]
    n = len([j for j in cfg["joints"].split(",") if j.strip()]) or 10
    # twin solve, start, per trial step one base solve and one probe per joint, the final solve
    return (1 if cfg["pressure"] is None else 0) + 1 + int(cfg["max_iterations"]) * (1 + n) + 1


def _steps(config: dict, scenario: str) -> int:
    return len(config["mri_experiment"]["loads"]) if scenario == "mri_experiment" else 1


def _case_solves(config: dict) -> int:
    cfg = config["interventions"]
    return 1 + len(cfg["cases"]) * (2 if cfg["moments"] else 1)


register_stage("subject", "The subject: images, labels, mesh", tables=("subject", "mesh"), version=2)(subject_stage)
register_stage("gait", "Gait-lab input", tables=("gait",))(gait_stage)
register_stage("mri_experiment", "The MRI experiment (plate under load)", tables=("mri_experiment",),
               needs=("subject",), version=2, plan=lambda c: _steps(c, "mri_experiment"))(mri_stage)
register_stage("identification", "Identification of the tissue parameters",
               tables=("identification", "mri_experiment"), needs=("subject",), version=2, optional=True,
               plan=identification_solves)(identification_stage)
register_stage("bone_configuration", "Bone configuration search", tables=("bone_configuration", "gait_instant"),
               needs=("subject",), version=2, optional=True, plan=_bone_solves)(bone_config_stage)
# the gait-instant stages solve at the Table 4.2 angles when the search ran ("uses")
register_stage("gait_instant", "Internal stress at the gait instant (barefoot)", tables=("gait_instant",),
               needs=("subject",), uses=("bone_configuration",), version=3, plan=lambda c: 1)(gait_instant_stage)
register_stage("interventions", "Barefoot vs interventions (foam mat, ...)", tables=("interventions", "gait_instant"),
               needs=("subject",), uses=("bone_configuration",), version=2, optional=True,
               plan=_case_solves)(interventions_stage)
register_stage("sensitivity", "Sensitivity to the tissue parameters",
               tables=("sensitivity", "gait_instant", "mri_experiment"), needs=("subject",),
               uses=("bone_configuration",), version=2, optional=True, inputs=sensitivity_inputs,
               plan=lambda c: 5 * _steps(c, c["sensitivity"]["scenario"]))(sensitivity_stage)
register_stage("mesh_study", "2D mesh study (plane strain, 2nd ray)", tables=("mesh_study",),
               plan=lambda c: len(c["mesh_study"]["densities"]))(mesh_study_stage)

#: Report headings in the study's order (the provenance block comes last).
REPORT_TITLES = {st.key: st.title for st in STAGES}
