"""Study scenarios: the MRI loading experiment, the gait instant and its intervention cases and their comparison (Table 4.5) (mm, N, MPa)."""

from .scenarios import (
    STUDY_LOADS_N,
    default_materials,
    default_mesh,
    gait_instant,
    gait_instant_model,
    mri_experiment,
    mri_experiment_model,
)
from .plane_strain import DensityStudy, PlaneStrainRay, SectionResult, density_study
from .interventions import CASE_NAMES, intervention_cases, mth_of_peak_pressure
from .cases import CaseComparison, compare_cases

__all__ = [
    "CASE_NAMES",
    "CaseComparison",
    "STUDY_LOADS_N",
    "DensityStudy",
    "PlaneStrainRay",
    "SectionResult",
    "compare_cases",
    "density_study",
    "default_materials",
    "default_mesh",
    "gait_instant",
    "gait_instant_model",
    "intervention_cases",
    "mri_experiment",
    "mri_experiment_model",
    "mth_of_peak_pressure",
]
