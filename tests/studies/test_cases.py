"""Barefoot vs the foam mat (Table 4.5) on the small block foot: the % changes are those of
the base case's own numbers, each case's support carries the applied GRF, the table lists
every section-2 variable, and the serial and processes executors give the same numbers."""

import math

import numpy as np
import pytest
from small_foot import MATERIALS, small_foot

from footfe.analysis.peaks import QUANTITIES
from footfe.materials.models import Hyperfoam
from footfe.model import Floor, FoamMat
from footfe.studies.cases import MOMENTS_SUFFIX, CaseComparison, compare_cases
from footfe.studies.interventions import intervention_cases
from footfe.studies.sensitivity_result import PRESSURE, SKIN_UNDER_PEAK

MATS = dict(MATERIALS, mat=Hyperfoam(mu=0.5, alpha=4.0, beta=0.05))
GRF = (0.0, 0.0, 4.0)


def _models():
    cases = intervention_cases(small_foot(), grf_N=GRF, materials=MATS, increments=2,
                               mat=FoamMat(thickness=4.0, layers=2, margin=2.0, friction=0.0),
                               floor=Floor(friction=0.0))
    # the mat first: the base is found by name, not by position
    return {"flat_mat": cases["flat_mat"], "barefoot": cases["barefoot"]}


@pytest.fixture(scope="module")
def serial():
    return compare_cases(_models(), base="barefoot", moment_controlled=("flat_mat",))


def test_changes_are_against_the_base_cases_own_numbers(serial):
    assert serial.names == ["barefoot", "flat_mat", "flat_mat" + MOMENTS_SUFFIX]
    bare, mat = serial.case("barefoot"), serial.case("flat_mat")
    # independent of CaseComparison.entry: straight from the case dicts
    for p in bare["peaks"]:
        q = next(r for r in mat["peaks"] if r["quantity"] == p["quantity"] and r["group"] == p["group"])
        var = f"{p['quantity']} | {p['group']}"
        assert serial.change("flat_mat", var) == pytest.approx(100 * (q["value"] - p["value"]) / abs(p["value"]))
    b, m = bare["plantar_pressure"]["value"], mat["plantar_pressure"]["value"]
    assert serial.change("flat_mat", PRESSURE) == pytest.approx(100 * (m - b) / b)
    assert serial.change("barefoot", PRESSURE) == 0.0


def test_each_support_carries_the_grf(serial):
    bare, mat, free = (serial.case(n) for n in serial.names)
    assert bare["plantar_pressure"]["contact"] == "floor"  # picked from each model
    assert mat["plantar_pressure"]["contact"] == free["plantar_pressure"]["contact"] == "mat"
    for c in (bare, mat, free):
        assert np.allclose(c["grf_N"], GRF)
        assert np.allclose(c["plantar_pressure"]["contact_force_N"], GRF, atol=1e-6 * GRF[2])
    assert max(serial.load_balance().values()) < 1e-6


def test_moment_controlled_case_holds_the_base_moments_and_adapts_its_posture(serial):
    bare, mat, free = (serial.case(n)["joints"] for n in serial.names)
    assert set(bare["moment_Nmm"]) == {"TMT2", "MTP2"}
    # held to the Newton force tolerance (1e-6 of the release increment's out-of-balance,
    # in which the largest moment dominates): measured 2e-7 of the largest moment
    big = max(abs(m) for m in bare["moment_Nmm"].values())
    for j, m in bare["moment_Nmm"].items():
        assert free["moment_Nmm"][j] == pytest.approx(m, abs=1e-5 * big)
        assert mat["angle_rad"][j] == pytest.approx(bare["angle_rad"][j], abs=1e-12)  # angles held alike
    # on the mat the moments of the held angles differ from barefoot, so freeing them moves the joints
    assert max(abs(free["angle_rad"][j] - mat["angle_rad"][j]) for j in bare["angle_rad"]) > 1e-4


def test_skin_under_the_peak_is_a_skin_stress_no_higher_than_the_skin_peak(serial):
    for name in serial.names:
        vm = serial.value(name, SKIN_UNDER_PEAK)
        assert 0 < vm <= serial.value(name, "von_mises | plantar skin")


def test_table_lists_every_variable_with_value_location_and_change(serial):
    groups = {p["group"] for p in serial.case("barefoot")["peaks"]}
    assert groups == {"plantar skin", "fat pad"}  # the block foot's tissues
    table = serial.table()
    rows = [line for line in table.splitlines() if line.startswith("| ") and "---" not in line][1:]
    assert len(rows) == len(QUANTITIES) * len(groups) + 2
    for q in QUANTITIES:
        for g in groups:
            assert any(r.startswith(f"| {q}, {g} |") for r in rows)
    assert any(r.startswith(f"| {PRESSURE} |") for r in rows) and any(r.startswith(f"| {SKIN_UNDER_PEAK} |")
                                                                      for r in rows)
    c = serial.change("flat_mat", PRESSURE)
    assert f"({c:+.1f} %)" in next(r for r in rows if r.startswith(f"| {PRESSURE} |"))
    assert all("sub-MTH2" in r or "from MTH2" in r for r in rows)  # location words in every row


def test_json_round_trip_and_plot(serial, tmp_path):
    import json

    back = CaseComparison.from_dict(json.loads(serial.to_json()))
    assert back.table() == serial.table()
    png = serial.plot(tmp_path / "cases.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_processes_executor_gives_the_serial_numbers(serial):
    par = compare_cases(_models(), base="barefoot", executor="processes", workers=2, moment_controlled=("flat_mat",))
    assert par.names == serial.names
    for name in serial.names:
        for var in serial.variables():
            (a, wa), (b, wb) = serial.entry(name, var), par.entry(name, var)
            # the same arithmetic; the sparse solver's threads may order sums differently
            # (1e-15), and the moment case starts from the base's moments, which carry that
            # round-off through its Newton tolerance (2.6e-10 measured)
            assert a == pytest.approx(b, rel=1e-8, abs=1e-14) or (math.isnan(a) and math.isnan(b)), (name, var)
            assert wa == wb


def test_bad_inputs_fail_before_any_solve():
    models = _models()
    with pytest.raises(ValueError, match="base case 'shoe'"):
        compare_cases(models, base="shoe")
    with pytest.raises(ValueError, match="moment-controlled cases must be cases other than the base"):
        compare_cases(models, moment_controlled=("barefoot",))
    with pytest.raises(ValueError, match="at least one case"):
        compare_cases({"barefoot": models["barefoot"]})


def test_the_support_is_the_plate_floor_or_mat_of_the_model():
    from footfe.model import Cast, Model, Plate

    assert Model(None, {}, contacts=[Cast(), Plate()]).support().name == "plate"
    assert Model(None, {}, contacts=[FoamMat(name="poron")]).support().name == "poron"  # not by its name
    with pytest.raises(ValueError, match="exactly one plate, floor or mat"):
        Model(None, {}, contacts=[Cast()]).support()
    with pytest.raises(ValueError, match="exactly one plate, floor or mat"):
        Model(None, {}, contacts=[Floor(), FoamMat()]).support()


def test_json_round_trip_keeps_a_missing_value_as_nan(serial):
    """A case whose skin stress under the peak is undefined (NaN, written as null) reads back
    as NaN instead of failing (found on the 4 mm total-contact case)."""
    import json
    import math

    doc = json.loads(serial.to_json())
    doc["cases"][1]["plantar_pressure"]["skin_von_mises_MPa"] = None
    back = CaseComparison.from_dict(json.loads(json.dumps(doc)))
    name = doc["cases"][1]["case"]
    assert math.isnan(back.value(name, SKIN_UNDER_PEAK))
    assert back.table()  # the table still renders


def test_posture_table_gives_the_settled_angles_against_the_base(serial):
    post = serial.posture()
    bare, free = serial.case("barefoot")["joints"], serial.case("flat_mat" + MOMENTS_SUFFIX)["joints"]
    table = serial.posture_table()
    rows = {r.split(" | ")[0][2:]: r for r in table.splitlines() if r.startswith("| ") and "---" not in r}
    assert set(rows) == {"joint", "TMT2", "MTP2"}
    for j in ("TMT2", "MTP2"):
        a0, af = math.degrees(bare["angle_rad"][j]), math.degrees(free["angle_rad"][j])
        assert post["flat_mat" + MOMENTS_SUFFIX][j] == pytest.approx((af, free["moment_Nmm"][j]))
        # the row's last cell: the moment case's angle, its change against barefoot, its moment
        assert rows[j].rstrip(" |").endswith(f"{af:+.2f} ({af - a0:+.2f}), {free['moment_Nmm'][j]:.0f}")
        held = rows[j].split(" | ")[2]  # the held mat: barefoot's angle, no change
        assert held.startswith(f"{a0:+.2f} (") and abs(float(held.split("(")[1].split(")")[0])) == 0.0


def test_a_case_with_progress_reports_each_increment_on_stderr(capsys):
    from footfe.studies.cases import ModelCase, solve_model_case

    out = solve_model_case(ModelCase("barefoot", _models()["barefoot"], progress=True))
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("barefoot, step ")]
    assert len(lines) >= 2, lines  # the model ramps in 2 increments (more with cutbacks)
    assert all(ln.endswith(" Newton iterations") for ln in lines)
    assert "load fraction 1.00" in lines[-1] and out["plantar_pressure"]["contact"] == "floor"
    solve_model_case(ModelCase("barefoot", _models()["barefoot"]))
    assert "barefoot, step" not in capsys.readouterr().err  # silent without progress
