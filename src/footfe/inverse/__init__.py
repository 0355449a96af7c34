"""Inverse identification of soft-tissue parameters from MRI under load (mm, N, MPa).

The FE-independent parts of the study's inverse finite-element method (docs/inverse.md):

* :mod:`.registration`: rigid pose of every bone between the unloaded and a loaded label
  image, as :class:`footfe.model.spec.BonePose` about the model's joint centres;
* :mod:`.objective`: the intensity objective (Eq. 3.3) on node arrays with its exact
  derivative ``dr/du``, and the displacement objective ``E_u``;
* :mod:`.preprocess`: the image the objective reads (recoloured / T1, median, Rician noise);
* :mod:`.deformable`: B-spline / demons registration giving a measured displacement field;
* :mod:`.study_optimiser`: the study's steepest descent + one-at-a-time optimiser;
* :mod:`.identifiability`: what the data determine at an optimum;
* :mod:`.bias`: the method's own discretisation bias at an estimate (its experiment simulated there);
* :mod:`.store`: a crash-safe SQLite store of evaluations;
* :mod:`.forward`: :class:`ForwardModel`, the compiled MRI scenario re-solved per
  parameter vector (warm starts, du/dp of every level);
* :mod:`.fe_objective`: :class:`FEObjective`, one evaluation (FE solve + image residuals,
  ``dr/dp``) with an in-run cache and the store's replay;
* :mod:`.identify`: :func:`identify`, the FE identification (Gauss-Newton with exact
  Jacobians, L-BFGS-B, or the study's optimiser), results in :mod:`.identify_result`.
"""

from .bias import MethodBias, SplineRender, method_bias, simulated_residuals
from .deformable import register_deformable
from .forward import ForwardModel, ForwardSolution
from .fe_objective import FEObjective, Point
from .identify import METHODS, IdentificationError, identify, identify_starts, resolve_starts
from .identify_result import IdentificationResult, StartResult
from .identifiability import Identifiability, analyse, log_scaled, profile, spatial_blocks
from .objective import (IntensityObjective, LevelResult, ObjectiveResult, displacement_objective, inside_image,
                        sample_with_gradient, toe_node_mask)
from .preprocess import median_filtered, objective_image, rician_noise
from .registration import BoneFit, joint_centre, pose_matrix, register_bone, register_bones, scenario_poses
from .store import EvaluationStore, Record, StoreError, fingerprint
from .study_optimiser import (FAILED_SCORE, STARTS, STUDY_TISSUES, Evaluation, Evaluator, OptimiseResult,
                              ParameterSpace, line_search, optimise, serial_map)

__all__ = [
    "register_bones", "register_bone", "scenario_poses", "BoneFit", "joint_centre", "pose_matrix",
    "IntensityObjective", "LevelResult", "ObjectiveResult", "displacement_objective", "inside_image",
    "sample_with_gradient", "toe_node_mask",
    "objective_image", "median_filtered", "rician_noise",
    "register_deformable",
    "ParameterSpace", "optimise", "Evaluator", "Evaluation", "OptimiseResult", "line_search", "serial_map",
    "STARTS", "STUDY_TISSUES", "FAILED_SCORE",
    "analyse", "Identifiability", "log_scaled", "profile", "spatial_blocks",
    "MethodBias", "SplineRender", "method_bias", "simulated_residuals",
    "EvaluationStore", "Record", "StoreError", "fingerprint",
    "ForwardModel", "ForwardSolution",
    "identify", "identify_starts", "resolve_starts", "FEObjective", "Point", "IdentificationError", "METHODS",
    "IdentificationResult", "StartResult",
]
