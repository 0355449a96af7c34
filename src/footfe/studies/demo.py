"""The demo's study file: every section of the study on the phantom at a demo scale.

``footfe demo`` runs the default study file (:func:`footfe.studies.studyfile.default_text`)
with the overrides of :func:`demo_overrides`: the phantom meshed coarsely, and the four
opt-in stages switched on at settings that keep the whole run to a few minutes on two
cores (the identification twin on its own 8 mm mesh, one tissue, one start, two load
levels and a cap of evaluations; the bone-configuration twin with two joints; barefoot vs
the flat mat of the corrected Poron set; the four sensitivity cases). Each such choice is commented in the written
file (:data:`DEMO_NOTES`) and stated in its report section, so a reader does not take the
demo for the study. Units mm, N, MPa, s.

Example
-------
>>> from footfe.studies.studyfile import study_from_text
>>> s = study_from_text(demo_text(5.0, [75.0, 150.0, 225.0, 300.0]))
>>> s["identification"]["enabled"], s["identification"]["loads"], s["interventions"]["cases"]
(True, [225.0, 300.0], ['flat_mat'])
>>> "# >> demo scale" in demo_text(5.0, [75.0, 150.0])
True
"""

from __future__ import annotations

from .studyfile import default_text

__all__ = ["DEMO_NOTES", "demo_overrides", "demo_text"]

#: Why each demo-scale setting differs from the study (comments in the demo's study.toml).
DEMO_NOTES = {
    "mesh": {"element_size": "demo scale: 5 mm (~2k cells); the study's mesh has ~40k (1.8 mm)"},
    "identification": {
        "enabled": "demo scale: on, reduced to one tissue, one start, two load levels, a coarse mesh and an "
                   "evaluation cap (the study: skin, fat, muscle, three starts, four levels, 40k cells)",
        "tissues": "demo scale: the skin only, the tissue the images determine best on a coarse mesh (the fat pad "
                   "is a layer one element thick at 8 mm)",
        "element_size": "demo scale: the twin on its own 8 mm phantom mesh (each evaluation a few seconds)",
        "loads": "demo scale: the two highest load levels only",
        "max_evaluations": "demo scale: 10 evaluations (the study's optimiser runs until it converges)",
    },
    "bone_configuration": {
        "enabled": "demo scale: on, the twin case (known angles) with two joints and 3 trial steps "
                   "(the study: ten joints fitted to a measured frame)",
        "max_iterations": "demo scale: 3 trial steps",
    },
    "interventions": {"enabled": "demo scale: on, barefoot vs the flat mat only (the study's Table 4.5 has four "
                                 "interventions)",
                      "mat": "demo: the corrected Poron set (beta3 = -0.030), stable in compression; the printed "
                             "set is Drucker-unstable beyond ~40 % compression and failed to converge once in two "
                             "demo runs on the coarse mesh (docs/study.md)"},
    "sensitivity": {"enabled": "on: the study's four cases, on the demo's coarse mesh"},
}

HEADER = ("footfe demo: the whole phantom study at a DEMO SCALE (lines marked '>> demo scale'). Its numbers\n"
          "show the methods working on a reduced problem, not the study's results; 'footfe study init' writes\n"
          "the default file for a real study.")


def demo_overrides(element_size: float, loads) -> dict:
    """``{table: {key: value}}`` of the demo over the default study file (see the module
    docstring); ``loads`` are the MRI experiment's plate forces (N), of which the
    identification fits the two highest."""
    loads = [float(f) for f in loads]
    return {
        "study": {"name": "footfe demo: the phantom study (coarse, demo scale)"},
        "mesh": {"element_size": float(element_size)},
        "mri_experiment": {"loads": loads},
        "identification": {"enabled": True, "element_size": 8.0, "tissues": "skin", "start": "mean",
                           "max_evaluations": 10, "loads": sorted(loads)[-2:]},
        "bone_configuration": {"enabled": True, "joints": "TMT2,MTP1", "twin_angles": [3.0, -4.0],
                               "max_iterations": 3},
        "interventions": {"enabled": True, "cases": "flat_mat", "mat": "poron_beta3_0.030"},
        "sensitivity": {"enabled": True},
    }


def demo_text(element_size: float, loads, gait: dict | None = None) -> str:
    """The demo's study file text; ``gait`` overrides the ``[gait]`` table (e.g. the
    example C3D trial and footprint when they are at hand)."""
    over = demo_overrides(element_size, loads)
    if gait:
        over["gait"] = dict(gait)
    return default_text(over, DEMO_NOTES, HEADER)
