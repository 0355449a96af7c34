"""Every docstring example of every footfe module runs and prints what it says.

One test per module, found by walking the package, so a new module is covered without
being listed. A module that cannot be imported fails (nothing is skipped).
"""

import doctest
import importlib
import pkgutil

import numpy as np
import pytest

import footfe

#: Modules whose examples are known to fail and are fixed by their owners (xfail, strict:
#: the test fails as soon as one of them passes, so the entry must then be removed).
OWNED_ELSEWHERE_KNOWN_FAILING: set[str] = set()

#: Modules that must have examples (a module's examples deleted by mistake fails here).
WITH_EXAMPLES = (
    {f"footfe.mesh.{m}" for m in ("core", "quality", "fields", "io", "api", "layered", "untangle")}
    | {"footfe.materials"} | {f"footfe.materials.{m}" for m in ("models", "energy", "homogeneous", "stability",
                                                                   "presets", "curves", "fitting")}
    | {f"footfe.solve.{m}" for m in ("kernels", "linear", "bodies", "results", "sensitivity", "stepping", "assembly",
                                     "verification", "approach")}
    | {f"footfe.solve.items.{m}" for m in ("rigid_contact", "surface_contact", "rigid_chain", "contact_output")}
    | {f"footfe.analysis.{m}" for m in ("compile", "geometry", "job", "plugins", "results", "sensitivity",
                                        "summary")}
    | {f"footfe.model.{m}" for m in ("spec", "joints", "kinematics", "examples")} | {"footfe.inverse.forward"}
    | {f"footfe.gait.{m}" for m in ("c3d_file", "c3d_units", "forceplate", "grf", "masks", "plate_checks", "pressure",
                                    "scheme", "sync", "trial")}
    | {f"footfe.export.{m}" for m in ("calculix", "cases", "inp", "tools")}
    | {f"footfe.analysis.{m}" for m in ("executor", "locations", "map_masks", "peaks", "pressure_map", "ripple", "sensors")}
    | {f"footfe.inverse.{m}" for m in ("identifiability", "identify", "objective", "registration", "store",
                                       "study_optimiser")}
    | {f"footfe.studies.{m}" for m in ("pipeline", "studyfile", "plane_strain", "convergence", "progress",
                                       "bone_config", "bone_config_ident", "stages.figures", "sensitivity", "sensitivity_result", "cases",
                                       "interventions")} | {"footfe.report.html", "footfe.report.provenance"}
    | {f"footfe.phantom.{m}" for m in ("forefoot", "raster", "images", "sdf")}
    | {"footfe.anatomy", "footfe.shapes", "footfe.imaging.warp"}
)

MODULES = ["footfe"] + sorted(m.name for m in pkgutil.walk_packages(footfe.__path__, "footfe."))
OPTIONS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE


def _param(name):
    if name in OWNED_ELSEWHERE_KNOWN_FAILING:
        return pytest.param(name, marks=pytest.mark.xfail(strict=True, reason="owned elsewhere, known failing"))
    return name


def test_every_module_is_walked():
    # walk_packages imports the packages it descends into: a broken __init__ would hide modules
    assert {"footfe.mesh.layered", "footfe.shapes", "footfe.phantom.raster", "footfe.solve.stepping"} <= set(MODULES)
    assert OWNED_ELSEWHERE_KNOWN_FAILING <= set(MODULES) and WITH_EXAMPLES <= set(MODULES)


@pytest.mark.parametrize("name", [_param(n) for n in MODULES])
def test_docstring_examples(name):
    module = importlib.import_module(name)
    tests = doctest.DocTestFinder().find(module, name)
    runner = doctest.DocTestRunner(optionflags=OPTIONS)
    printed = []
    old = np.get_printoptions()
    np.set_printoptions(legacy="1.25")  # numpy scalars print as plain numbers, as written
    try:
        for test in sorted(tests, key=lambda t: t.name):
            runner.run(test, out=printed.append)
    finally:
        np.set_printoptions(**old)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, "".join(printed)
    if name in WITH_EXAMPLES:
        assert result.attempted > 0, f"{name} lost its docstring examples"


def test_entry_point_imports_without_running():
    # ``python -m footfe`` runs the CLI; importing the module must not
    module = importlib.import_module("footfe.__main__")
    assert callable(module.main)
