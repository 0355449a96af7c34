"""From a model to its results (mm, N, MPa, s): compile, run, keep every field.

* :func:`compile` (:mod:`.compile`) -- a :class:`footfe.model.Model` into a
  :class:`Problem` (:mod:`.problem`): mesh with mat and extra points, tissue bodies,
  contacts, bones and joints, ramp steps, fixed penalties. :meth:`Problem.with_materials`
  re-solves the same problem with other tissue parameters.
* :class:`Job` (:mod:`.job`) -- runs a Problem and calls its plugins
  (:mod:`.plugins`: :class:`FieldCollector`, :class:`VTUWriter`, :class:`SummaryWriter`,
  :class:`Checkpoint`, :class:`WarmStart`, :class:`ContinueFrom`).
* :class:`RunResult` (:mod:`.results`) -- per step the summary (:mod:`.summary`), the
  displacements, element stresses and strains, contact pressure and shear; saved and
  loaded with :meth:`RunResult.save` / :meth:`RunResult.load`.
* :class:`Sensitivity` (:mod:`.sensitivity`) -- forward sensitivities du/dp of every
  step to tissue parameters, exact dR/dp and one factorization per step.
* :func:`run` (:mod:`.runner`) -- compile and run with the usual plugins.

Reading the fields (plain arrays in and out; ``docs/analysis.md``):

* :mod:`.sensors`, :mod:`.pressure_map` -- plantar pressure integrated over a pressure
  mat's sensors (grid, emed, pedar-like insole); :mod:`.map_masks` -- MTH / toe masks on
  the model's map and tissue columns under them.
* :mod:`.locations`, :mod:`.peaks` -- per-tissue peaks of the internal variables with
  their anatomical location in words, 99th percentiles, mask columns.
* :mod:`.ripple` -- ripple amplitude of a pressure profile.
"""

from .compile import check, compile
from .job import Job, Plugin
from .plugins import Checkpoint, ContinueFrom, FieldCollector, SummaryWriter, VTUWriter, WarmStart, spec_hash
from .problem import Penalties, Problem
from .results import ContactFields, RunResult, StepRecord
from .sensitivity import Sensitivity
from .runner import run
from .summary import step_summary

__all__ = [
    "Checkpoint",
    "ContactFields",
    "FieldCollector",
    "Job",
    "Penalties",
    "Plugin",
    "Problem",
    "RunResult",
    "Sensitivity",
    "StepRecord",
    "SummaryWriter",
    "VTUWriter",
    "WarmStart",
    "ContinueFrom",
    "check",
    "compile",
    "run",
    "spec_hash",
    "step_summary",
]
