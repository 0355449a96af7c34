"""Bone configuration search (Table 4.2): twin recovery of known joint angles on the phantom,
measured mask peaks of a real frame, the result's table / JSON / figure, the command's checks."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from footfe.gait.masks import foot_masks
from footfe.gait.pressure import PressureRecording
from footfe.gait.pressure_io import read_mun104
from footfe.studies.bone_config import (MASKS, fit_bone_config, make_setup, measured_peaks, read_angles, rms_kpa,
                                        scale_to_phantom, solve_angles)

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def phantom():
    from footfe.studies.scenarios import default_mesh

    return default_mesh(element_size=6.0)


@pytest.fixture(scope="module")
def twin(phantom):
    """Peaks of the phantom at known angles, and the search started from the mesh's pose."""
    setup = make_setup(phantom, joints=("TMT2", "MTP1"))
    truth = np.array([3.0, -4.0])
    t = solve_angles((setup, np.radians(truth), None, False))
    assert t.ok, t.reason
    return setup, truth, t, fit_bone_config(setup, t.peaks_kpa)


def test_twin_recovers_the_angles(twin):
    setup, truth, t, res = twin
    assert np.abs(res.angles_deg - truth).max() < 0.5, res.angles_deg
    r = res.rms
    assert r["initial"] > 50.0 and r["optimised"] < 0.2 * r["initial"], r
    # the probes ran: one base solve per accepted step and one probe per joint and step
    assert res.solves >= 3 * (1 + len(setup.joints))
    # the final solve (friction 0.5, full GRF) holds the angles with the chain's moments
    assert set(res.moments_Nmm) >= set(setup.joints)
    assert all(np.isfinite(res.moments_Nmm[j]) and res.moments_Nmm[j] != 0.0 for j in setup.joints)


def test_twin_recovers_the_angles_its_identifiability_calls_determined(phantom):
    """6 mm phantom, TMT1 = -1, MTP1 = -3, TMT2 = +2 deg, a noise of 2 kPa per peak: the analysis
    at the search's optimum calls TMT1 and TMT2 determined to 0.5 deg (recovered to that) and
    not MTP1 (reported so). Its interval is checked against FE solves at either end, and a
    search stopped early (one trial step) misses the determined angles (docs/bone_config.md)."""
    setup = make_setup(phantom, joints=("TMT1", "MTP1", "TMT2"))
    truth = np.array([-1.0, -3.0, 2.0])
    t = solve_angles((setup, np.radians(truth), None, False))
    assert t.ok, t.reason
    res = fit_bone_config(setup, t.peaks_kpa, final=False, noise_kpa=2.0)
    idf = res.identifiability
    assert idf.at_noise_floor, idf.verdict()
    assert idf.determined.tolist() == [True, False, True], idf.table()
    assert np.abs(res.angles_deg - truth)[idf.determined].max() < 0.5, res.angles_deg
    assert idf.half_width_deg[1] > 0.5 and "Poorly determined: MTP1" in idf.verdict()
    assert "| MTP1 |" in res.table() and res.to_dict()["identifiability"]["determined"]["MTP1"] is False
    # the interval against the FE model itself: MTP1 moved to either end of its interval, the
    # others along with it as the linearisation trades them off, changes the 10 peaks by 1.96
    # noise (norm) to first order (measured 1.04 / 0.96)
    C = idf.ident.covariance
    for side in (1.0, -1.0):
        dx = side * idf.half_width_deg[1] * C[:, 1] / C[1, 1]
        moved = solve_angles((setup, np.radians(res.angles_deg + dx), None, False))
        ratio = np.linalg.norm(moved.peaks_kpa - res.optimised) / (1.96 * idf.noise_kpa)
        assert 0.8 < ratio < 2.5, (ratio, dx)
    early = fit_bone_config(setup, t.peaks_kpa, final=False, noise_kpa=2.0, max_iterations=1)
    assert np.abs(early.angles_deg - truth)[idf.determined].max() > 0.5, early.angles_deg


@pytest.mark.slow
def test_twin_beside_a_switching_hallux_peak_is_restarted(phantom):
    """6 mm, TMT1 = +2 (MT1 lifted), MTP1 = -3, TMT2 = -1 deg: the first search converges to a
    local minimum (MTP1 -8.5 deg, RMS 4.1 kPa) where the hallux peak switches sensors; a restart
    along the least-seen direction reaches the truth (docs/bone_config.md, session 10)."""
    import re

    setup = make_setup(phantom, joints=("TMT1", "MTP1", "TMT2"))
    truth = np.array([2.0, -3.0, -1.0])
    t = solve_angles((setup, np.radians(truth), None, False))
    assert t.ok, t.reason
    lines = []
    res = fit_bone_config(setup, t.peaks_kpa, final=False, log=lines.append)
    first = [float(m.group(1)) for m in map(re.compile(r"^restart 1 of \d+: RMS ([\d.]+) kPa").match, lines) if m]
    assert first and first[0] > 3.0, lines  # the first search stopped above the noise
    assert res.restarts >= 1 and np.abs(res.angles_deg - truth).max() < 0.5, (res.restarts, res.angles_deg)
    assert res.identifiability.at_noise_floor, res.rms


def test_serial_and_processes_searches_are_identical(twin):
    """The same search on 2 worker processes: every angle, peak and count equal to the bit
    (the probes are single-threaded and start from the base state, whichever worker runs them)."""
    from footfe.analysis.executor import make_executor

    setup, _, t, serial = twin
    with make_executor("processes", workers=2) as ex:
        par = fit_bone_config(setup, t.peaks_kpa, executor=ex)
    assert np.array_equal(par.angles_deg, serial.angles_deg), (par.angles_deg, serial.angles_deg)
    for k in ("initial", "optimised", "final"):
        assert np.array_equal(getattr(par, k), getattr(serial, k)), k
    assert (par.solves, par.newton_iterations) == (serial.solves, serial.newton_iterations)
    assert par.moments_Nmm == serial.moments_Nmm


def test_warm_probe_continues_from_the_base_state(phantom):
    """The phantom at 6 mm, TMT1 +0.1 deg from the mesh's pose: from the base's tissue with
    the bones turned to the probe's angles Newton ran off and inverted a cell (the warm
    start then fell back to a cold solve, 18 iterations as the cold one); continued from
    the base state the probe takes 3 (docs/bone_config.md)."""
    setup = make_setup(phantom, joints=("TMT1", "MTP1"))
    b = solve_angles((setup, np.zeros(2), None, False))
    probe = np.radians([0.1, 0.0])
    warm = solve_angles((setup, probe, b.u, False))
    cold = solve_angles((setup, probe, None, False))
    assert b.ok and warm.ok and cold.ok and not warm.cold_fallback
    assert warm.newton <= cold.newton // 3, (warm.newton, cold.newton)
    assert np.abs(warm.u - cold.u).max() < 1e-6 * np.abs(cold.u - b.u).max()
    assert np.abs(warm.peaks_kpa - cold.peaks_kpa).max() < 1e-6 * np.abs(cold.peaks_kpa - b.peaks_kpa).max()


def test_masks_are_fixed_and_separate(phantom):
    setup = make_setup(phantom, joints=("TMT2",))
    stack = np.array([setup.masks[m] for m in MASKS])
    assert stack.any(axis=1).all(), "every mask has sensors"
    assert stack.sum(axis=0).max() == 1, "no sensor in two masks"
    with pytest.raises(ValueError, match="no bones for joint"):
        make_setup(phantom, joints=("MTP3",))
    with pytest.raises(ValueError, match="unknown joint"):
        make_setup(phantom, joints=("TMT7",))


def test_result_table_json_plot(twin, tmp_path):
    _, _, _, res = twin
    lines = res.table().splitlines()
    assert [ln.split("|")[1].strip() for ln in lines[2:12]] == list(MASKS)
    assert lines[12].startswith("| RMS error")
    d = json.loads(res.to_json())
    assert d["masks"] == list(MASKS) and len(d["final_kPa"]) == 10
    assert d["rms_kPa"]["optimised"] == pytest.approx(rms_kpa(d["optimised_kPa"], d["measured_kPa"]))
    (tmp_path / "bone_config.json").write_text(res.to_json())
    back = read_angles(tmp_path / "bone_config.json")  # what --angles of interventions / sensitivity reads
    assert list(back) == list(res.joints) and np.allclose(list(back.values()), np.radians(res.angles_deg))
    png = res.plot(tmp_path / "maps.png")
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_measured_peaks_of_a_real_frame(shared, phantom):
    rec = read_mun104(shared / "data" / "pressure" / "MUN104.h5.zip", "right")
    img = rec.to_image(rec.pressure[0])
    two = PressureRecording.from_grid(np.stack([0.5 * img, img]), pitch=5.0, rate=100.0, side="right")
    peaks, frame = measured_peaks(two)
    assert frame == 1  # the frame of peak MTH pressure
    fm = foot_masks(two)
    for i, m in enumerate(MASKS):
        assert peaks[i] == pytest.approx(img.ravel()[fm.masks[m]].max())
    assert np.all(peaks > 0)
    assert measured_peaks(two, frame=0)[0] == pytest.approx(0.5 * peaks)
    scaled, s = scale_to_phantom(rec, phantom)
    assert measured_peaks(scaled)[0] == pytest.approx(measured_peaks(rec)[0])  # peaks do not scale
    assert scaled.pitch[0] == pytest.approx(5.0 * s) and 0.2 < s < 1.0


def _footfe(*args):
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run([sys.executable, "-m", "footfe", "bone-config", *map(str, args)], capture_output=True,
                          text=True, env=env)


@pytest.mark.parametrize("args, words", [
    ((), "give a measured --pressure file or --phantom-twin"),
    (("--phantom-twin", "TMT2=3", "--pressure", "x.zip"), "one of them"),
    (("--phantom-twin", "TMT2"), "is not JOINT=DEGREES"),
    (("--phantom-twin", "TMT2=3", "--element-size", "0.5"), "--element-size must be between"),
    (("--phantom-twin", "TMT2=3", "--executor", "threads"), "executor must be one of"),
    (("--pressure", "nothing_here.zip"), "no such pressure file"),
    (("--phantom-twin", "TMT2=3", "--grf", "1,2"), "--grf"),
    (("--phantom-twin", "TMT2=3", "--jacobian", "exact"), "--jacobian must be one of fd, broyden"),
    (("--phantom-twin", "TMT2=3", "--noise", "0"), "--noise must be a positive number of kPa"),
    (("--phantom-twin", "TMT2=3", "--restarts", "-1"), "--restarts must be 0 or more"),
])
def test_cli_errors_are_one_line(args, words, tmp_path):
    r = _footfe(*args)
    assert r.returncode == 2, r.stderr
    assert words in r.stderr and len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr


@pytest.mark.slow
def test_twin_all_joints_of_the_mesh():
    """Every joint the 6 mm phantom has (TMT1-5, MTP1), the final solve included. The truth keeps
    every ray loaded: with MT1 lifted (TMT1 = +2, hallux peak 14 kPa) MTP1 is not identifiable
    from the peaks (the search ends at RMS 3 kPa with MTP1 3 deg off, docs/bone_config.md)."""
    from footfe.studies.scenarios import default_mesh

    setup = make_setup(default_mesh(element_size=6.0))
    truth = np.array([-1.5, -3.0, 2.0, -2.0, 1.5, 1.0])
    t = solve_angles((setup, np.radians(truth), None, False))
    assert t.ok, t.reason
    assert setup.joints == ("TMT1", "MTP1", "TMT2", "TMT3", "TMT4", "TMT5")
    res = fit_bone_config(setup, t.peaks_kpa, max_iterations=15)
    assert np.abs(res.angles_deg - truth).max() < 0.5, (setup.joints, res.angles_deg)


def test_study_stage_twin(phantom, tmp_path):
    """The opt-in study stage on a subject mesh: Table 4.2 and angles as CSV, the maps, the JSON."""
    import pickle

    from footfe.studies.pipeline import STAGES, StageContext
    from footfe.studies.studyfile import default_text, study_from_text

    import footfe.studies.stages  # noqa: F401 - registers the stages

    cfg = study_from_text(default_text({"bone_configuration": {"enabled": True, "joints": "MTP1",
                                                               "twin_angles": [-3.0], "max_iterations": 5}}))
    (tmp_path / "mesh.pkl").write_bytes(pickle.dumps(phantom))
    st = STAGES["bone_configuration"]
    assert st.available and st.is_enabled(cfg)
    ctx = StageContext(st, cfg, tmp_path, {"subject": {"mesh_pickle": "mesh.pkl"}}, None)
    ctx.folder.mkdir(parents=True)
    out = st.fn(ctx)
    assert out["joints"] == ["MTP1"] and abs(out["angles_deg"][0] + 3.0) < 0.5
    rows = (ctx.folder / "table_4_2.csv").read_text().splitlines()
    assert len(rows) == 12 and rows[-1].startswith("RMS error")
    assert (ctx.folder / "maps.png").is_file() and json.loads((ctx.folder / "bone_config.json").read_text())


def test_cli_twin_writes_its_files(tmp_path):
    out = tmp_path / "bones"
    r = _footfe("--phantom-twin", "MTP1=-3", "--joints", "MTP1", "--max-iterations", "4", "--out", out)
    assert r.returncode == 0, r.stderr
    d = json.loads((out / "bone_config.json").read_text())
    assert d["joints"] == ["MTP1"] and abs(d["angles_deg"][0] + 3.0) < 0.5
    assert d["rms_kPa"]["optimised"] < d["rms_kPa"]["initial"]
    assert (out / "maps.png").is_file() and (out / "table_4_2.md").read_text().count("\n") >= 14
    assert "twin: largest angle error" in r.stdout


def test_the_twin_map_is_the_measured_panel(tmp_path):
    """Fig. 4.4 shows measured / initial / optimised side by side; in the twin case the
    measured panel is the twin's own map, on the model's grid (it was left out)."""
    import matplotlib.image as mpimg

    from footfe.studies.bone_config import BoneConfigResult

    img = np.zeros((4, 6))
    img[1, 2] = 0.3  # MPa
    n = 10
    res = BoneConfigResult(("TMT2",), np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(1), np.zeros(1),
                           {}, {"initial": img, "final": img}, (10.0, -20.0), 5.0, 1, 1, 0.0, "")
    two = mpimg.imread(res.plot(tmp_path / "two.png")).shape[1]
    res.show_twin(img)
    assert res.measured_image.max() == 300.0  # kPa
    assert res.measured_extent == (-20.0, 10.0, 10.0, 30.0)  # y from -20 over 6 columns, x from 10 over 4 rows
    three = mpimg.imread(res.plot(tmp_path / "three.png")).shape[1]
    assert three > two  # one panel more
