"""The study's stages, registered in the study's order on :data:`footfe.studies.pipeline.STAGES`.

Landed: ``subject``, ``gait``, ``mri_experiment``; ``identification``, ``bone_configuration``,
``interventions`` and ``sensitivity`` (off unless the study file switches them on);
``gait_instant``, ``mesh_study``. An analysis that lands replaces its placeholder (registered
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
from .interventions import interventions_stage
from .mesh_study import mesh_study_stage
from .sensitivity import sensitivity_inputs, sensitivity_stage
from .subject import subject_stage

__all__ = ["REPORT_TITLES"]

register_stage("subject", "The subject: images, labels, mesh", tables=("subject", "mesh"), version=2)(subject_stage)
register_stage("gait", "Gait-lab input", tables=("gait",))(gait_stage)
register_stage("mri_experiment", "The MRI experiment (plate under load)", tables=("mri_experiment",),
               needs=("subject",), version=2)(mri_stage)
register_stage("identification", "Identification of the tissue parameters",
               tables=("identification", "mri_experiment"), needs=("subject",))(identification_stage)
register_stage("bone_configuration", "Bone configuration search", tables=("bone_configuration",),
               needs=("subject",))(bone_config_stage)
register_stage("gait_instant", "Internal stress at the gait instant (barefoot)", tables=("gait_instant",),
               needs=("subject",), version=2)(gait_instant_stage)
register_stage("interventions", "Barefoot vs interventions (foam mat, ...)", tables=("interventions", "gait_instant"),
               needs=("subject",))(interventions_stage)
register_stage("sensitivity", "Sensitivity to the tissue parameters",
               tables=("sensitivity", "gait_instant", "mri_experiment"), needs=("subject",),
               inputs=sensitivity_inputs)(sensitivity_stage)
register_stage("mesh_study", "2D mesh study (plane strain, 2nd ray)", tables=("mesh_study",))(mesh_study_stage)

#: Report headings in the study's order (the provenance block comes last).
REPORT_TITLES = {st.key: st.title for st in STAGES}
