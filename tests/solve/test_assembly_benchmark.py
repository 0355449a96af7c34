"""benchmarks/assembly.py at a tiny size: both paths give the same matrices and residuals,
per body and through the solver's Assembler; bad arguments are one line, exit 2."""

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests" / "studies"))
from small_foot import small_foot  # noqa: E402


def _load():
    sys.path.insert(0, str(ROOT / "benchmarks"))
    spec = importlib.util.spec_from_file_location("assembly_benchmark", ROOT / "benchmarks" / "assembly.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("scenario", ["mri", "mat"])
def test_tiny_foot_same_matrices(scenario):
    out = _load().measure(small_foot(), scenario, repeat=1)
    kinds = {b["kind"] for b in out["bodies"].values()}
    assert kinds == ({"MeanDilatationBody"} if scenario == "mri" else {"MeanDilatationBody", "CompressibleBody"})
    assert all(b["same_pattern"] for b in out["bodies"].values())
    assert out["matrix_rel_diff"] < 1e-13 and out["vector_rel_diff"] < 1e-13
    assert out["assembler"]["matrix_rel_diff"] < 1e-13 and out["assembler"]["vector_rel_diff"] < 1e-13
    assert out["new_matrix_cpu_s"] > 0 and out["old_matrix_cpu_s"] > 0


def test_tiny_foot_threads_column():
    """The serial vs threaded column: bitwise equal tangent, residual and (bones
    eliminated) reduced tangent, with CPU and wall times."""
    out = _load().threads_column(small_foot(), "gait", repeat=1, threads=2)
    assert out["threads"] == 2
    assert out["matrix_bitwise_equal"] and out["vector_bitwise_equal"] and out["reduction_bitwise_equal"]
    assert out["serial_matrix_cpu_s"] > 0 and out["threaded_reduction_wall_s"] > 0


@pytest.mark.parametrize("argv", [["--sizes", "4k"], ["--sizes", "10"], ["--scenario", "floor"], ["--repeat", "0"],
                                  ["--threads", "0"]])
def test_bad_arguments(argv, capsys):
    assert _load().main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err and "\n" not in err and "Traceback" not in err
