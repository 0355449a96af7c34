"""Synchronisation, foot-frame GRF, trial analysis and the loading scheme."""

import dataclasses
import json

import numpy as np
import pytest

from footfe.gait import GaitDataError
from footfe.gait.forceplate import ForcePlate, pick_plate, read_c3d_forceplates
from footfe.gait.grf import FootFrame, foot_grf
from footfe.gait.masks import MTH_REGIONS, foot_masks
from footfe.gait.pressure_io import read_speedpp2ds
from footfe.gait.scheme import LoadingScheme, device_peak_mth, table_2_3, write_table_2_2_csv
from footfe.gait.sync import lag_by_cross_correlation
from footfe.gait.trial import analyse_trial


@pytest.fixture(scope="module")
def pig(shared):
    return read_c3d_forceplates(shared / "data" / "c3d" / "PiG_Motion3_FF.c3d")


# ----------------------------------------------------------------------------- sync
@pytest.mark.parametrize("lag", [0.0372, -0.0815, 0.2504])
def test_known_lag_recovered_from_real_fz(pig, lag):
    plate = pig[1]
    rng = np.random.default_rng(3)
    i0, i1 = plate.stance(20.0)
    # a 100 Hz insole clock starting at 0, ending well outside the step
    tp = np.arange(0.0, 2.0, 0.01)
    t_on = plate.time[i0] - 0.5  # pressure clock zero sits 0.5 s before contact, minus the lag
    true_lag = t_on + lag
    fp = 0.85 * np.interp(tp + true_lag, plate.time, plate.vertical, left=0, right=0)
    fp = np.clip(fp + rng.normal(0, 5.0, fp.size), 0, None)
    res = lag_by_cross_correlation(plate.time, plate.vertical, tp, fp)
    assert res.lag == pytest.approx(true_lag, abs=1.5e-3)  # within 1.5 force samples
    assert res.correlation > 0.95


def test_sync_rejects_flat_curves():
    t = np.linspace(0, 1, 50)
    with pytest.raises(GaitDataError, match="constant"):
        lag_by_cross_correlation(t, np.ones(50), t, np.sin(t))


# ----------------------------------------------------------------------------- GRF
def test_foot_grf_components_and_angle_convention():
    right = FootFrame.from_anterior([0, 1, 0], side="right")
    left = FootFrame.from_anterior([0, 1, 0], side="left")
    np.testing.assert_allclose(right.lateral, [1, 0, 0])
    np.testing.assert_allclose(left.lateral, [-1, 0, 0])
    push = foot_grf([0, 150, 700], right, inclination=12.0)  # ground pushes the foot forward
    assert (push.vertical, push.ap, push.ml, push.horizontal) == (700, 150, 0, 150)
    assert push.angle == pytest.approx(0.0) and push.inclination == 12.0  # foot shears the plate toe -> heel
    medial_grf = foot_grf([-40, 0, 700], right)  # ground pushes a right foot medially
    assert medial_grf.ml == pytest.approx(-40) and medial_grf.angle == pytest.approx(90.0)
    # the same world force is lateral for the left foot
    assert foot_grf([-40, 0, 700], left).angle == pytest.approx(-90.0)
    g = foot_grf([30, 40, 0], right)
    assert g.horizontal == pytest.approx(50.0)
    with pytest.raises(GaitDataError, match="side"):
        FootFrame.from_anterior([1, 0, 0], side="up")


# ----------------------------------------------------------------------------- trials
def test_force_plate_only_trial_on_real_walk(pig):
    plate = pick_plate(pig)
    res = analyse_trial(plate, side="right")
    assert res.instant_from == "force push-off peak"
    assert 55 < res.percent_stance < 95
    assert 600 < res.grf.vertical < 1000
    # at push-off the ground pushes the foot forward: positive A-P, shear angle near 0
    assert res.grf.ap > 20
    assert abs(res.grf.angle) < 45
    # the COP moves along the walking direction on every plate
    dirs = []
    for pl in pig:
        i0, i1 = pl.stance(20.0)
        c = pl.cop[i0 : i1 + 1]
        c = c[np.isfinite(c[:, 0])]
        dirs.append(np.sign(c[-1, 1] - c[0, 1]))
    assert len(set(dirs)) == 1


def _synthetic_plate(rec, lag, shear, rate=1000.0):
    """A force plate whose vertical force is the recording's pressure sum, on a clock ahead by ``lag``."""
    t = np.arange(-0.2, rec.time[-1] + 0.3, 1.0 / rate) + lag
    fz = np.interp(t - lag, rec.time, rec.force(), left=0, right=0)
    f = np.column_stack([shear[0] * fz, shear[1] * fz, fz])
    n = t.size
    return ForcePlate(
        index=0, plate_type=2, rate=rate, time=t, force=f, moment=np.zeros((n, 3)),
        cop=np.full((n, 3), np.nan), free_moment=np.zeros(n),
        corners=np.array([[500.0, 250, 0], [0, 250, 0], [0, -250, 0], [500, -250, 0]]),
        rotation=np.diag([1.0, -1.0, -1.0]), origin=np.zeros(3), source="synthetic plate",
    )


def test_pressure_and_plate_trial_with_unknown_lag():
    rec = read_speedpp2ds(0, 0)
    fm = foot_masks(rec)
    lag = 1.2345
    plate = _synthetic_plate(rec, lag, shear=(0.05, 0.15))
    frame = FootFrame.from_plane_axes(fm.axis, fm.lateral, (1, 0, 0), (0, 1, 0), (0, 0, 1))
    res = analyse_trial(plate, rec, fm, frame=frame, sync="xcorr", inclination=8.0, name="S0T0")
    assert res.sync.lag == pytest.approx(lag, abs=2e-3)
    # brute force: the frame of the highest pressure under any MTH sensor
    mth = np.logical_or.reduce([fm.masks[r] for r in MTH_REGIONS])
    k = int(np.argmax(rec.pressure[:, mth].max(axis=1)))
    assert res.peak_time == pytest.approx(rec.time[k] + res.sync.lag)
    assert res.peak_mth_pressure == pytest.approx(rec.pressure[k, mth].max())
    assert res.peak_mth_region in MTH_REGIONS
    # GRF at that instant equals the designed force, split along the footprint axes
    fz = rec.force()[k]
    np.testing.assert_allclose(res.grf_lab, [0.05 * fz, 0.15 * fz, fz], rtol=2e-2)
    assert res.grf.vertical == pytest.approx(fz, rel=2e-2)
    assert res.grf.horizontal == pytest.approx(np.hypot(0.05, 0.15) * fz, rel=2e-2)
    # stance from the 20 N threshold on the plate
    on = np.flatnonzero(rec.force() > 20)
    pct = 100 * (rec.time[k] - rec.time[on[0]]) / (rec.time[on[-1]] - rec.time[on[0]])
    assert res.percent_stance == pytest.approx(pct, abs=1.0)
    assert 40 < res.percent_stance < 95  # MTH pressure peaks in the second half of stance
    # the pressure sum defines the same stance here (the plate force is that sum)
    res_p = analyse_trial(plate, rec, fm, frame=frame, sync="xcorr", stance_from="pressure")
    assert res_p.percent_stance == pytest.approx(pct, abs=1e-6)
    # clocks far apart: a shared clock finds no frame in stance, "auto" falls back to cross-correlation
    far = _synthetic_plate(rec, 50.0, (0, 0))
    with pytest.raises(GaitDataError, match="no pressure frame falls inside"):
        analyse_trial(far, rec, fm, frame=frame, sync="time")
    auto = analyse_trial(far, rec, fm, frame=frame, sync="auto")
    assert auto.sync.method == "cross-correlation" and auto.sync.lag == pytest.approx(50.0, abs=2e-3)
    same = analyse_trial(_synthetic_plate(rec, 0.0, (0, 0)), rec, fm, frame=frame, sync="auto")
    assert same.sync.method == "shared clock"


def test_pressure_only_trial():
    rec = read_speedpp2ds(3, 5)
    fm = foot_masks(rec)
    res = analyse_trial(None, rec, fm)
    k = int(np.flatnonzero(rec.time == res.peak_time)[0])
    assert res.grf.horizontal == 0 and res.grf.vertical == pytest.approx(rec.force()[k])
    assert res.peak_mth_pressure == pytest.approx(rec.pressure[k, fm.region("MTH")].max())
    assert res.peak_pressure == rec.pressure.max() >= res.peak_mth_pressure


# ----------------------------------------------------------------------------- scheme
def test_scheme_statistics_io_and_tables(tmp_path):
    rows = [
        {"vertical_N": 800.0, "ap_N": 100.0, "angle_deg": 350.0, "peak_mth_kPa": 400.0, "peak_mth_region": "MTH2"},
        {"vertical_N": 840.0, "ap_N": 120.0, "angle_deg": 10.0, "peak_mth_kPa": 420.0, "peak_mth_region": "MTH2"},
        {"vertical_N": 790.0, "ap_N": 90.0, "angle_deg": 20.0, "peak_mth_kPa": 380.0, "peak_mth_region": "MTH3"},
    ]
    s = LoadingScheme.from_rows("S01", rows)
    v = np.array([800.0, 840, 790])
    assert s.mean["vertical_N"] == pytest.approx(v.mean())
    assert s.sd["vertical_N"] == pytest.approx(v.std(ddof=1))
    assert s.angle == pytest.approx(np.degrees(np.arctan2(np.sin(np.radians([350, 10, 20])).sum(), np.cos(np.radians([350, 10, 20])).sum())))
    assert s.sd["angle_deg"] == pytest.approx(np.std([-10, 10, 20], ddof=1), abs=0.5)
    assert s.mth_region == "MTH2" and s.mean["percent_stance"] is None
    back = LoadingScheme.load_json(s.save_json(tmp_path / "s.json"))
    assert back.mean["vertical_N"] == pytest.approx(s.mean["vertical_N"]) and back.n_trials == 3
    assert json.loads((tmp_path / "s.json").read_text())["units"]["force"] == "N"
    named = dataclasses.replace(back, instant="peak MTH pressure")
    csv_text = write_table_2_2_csv([s, named], tmp_path / "t.csv").read_text().splitlines()
    assert csv_text[0].startswith("subject,n_trials,percent_stance_mean,percent_stance_sd,vertical_N_mean")
    assert csv_text[0].endswith(",mth_region,instant")
    assert len(csv_text) == 3 and csv_text[1].endswith(",MTH2,") and csv_text[2].endswith(",MTH2,peak MTH pressure")
    row = table_2_3(s, (300.0, "MTH2"))
    assert row["device_to_walking"] == pytest.approx(300 / 400)
    (tmp_path / "bad.json").write_text("{}")
    with pytest.raises(GaitDataError, match="bad.json: not a footfe loading scheme"):
        LoadingScheme.load_json(tmp_path / "bad.json")


def test_device_peak_mth_on_a_recording():
    rec = read_speedpp2ds(0, 1)
    fm = foot_masks(rec)
    kpa, region = device_peak_mth(rec, fm)
    assert region in MTH_REGIONS
    assert kpa == pytest.approx(rec.pressure[:, fm.region("MTH")].max())


def test_peak_mth_in_late_stance_across_speedpp2ds_subjects():
    """Forefoot pressure peaks at push-off: late stance, under the medial/central MTHs."""
    pct, regions = [], []
    for subj in range(10):
        for trial in (0, 30):
            rec = read_speedpp2ds(subj, trial)
            res = analyse_trial(None, rec, foot_masks(rec))
            pct.append(res.percent_stance)
            regions.append(res.peak_mth_region)
    assert 70 < np.mean(pct) < 92
    assert sum(r in ("MTH1", "MTH2", "MTH3") for r in regions) >= 0.8 * len(regions)


def test_stance_from_pressure_picks_the_step_on_the_plate():
    """An insole records two steps; only the second is on the plate: its contact defines stance."""
    from footfe.gait.forceplate import contact_runs
    from footfe.gait.pressure import PressureRecording

    one = read_speedpp2ds(5, 3)
    gap = np.zeros((100, one.n_sensors))
    two = np.vstack([one.pressure, gap, one.pressure])
    rec = PressureRecording(two, np.arange(two.shape[0]) / 500.0, one.positions, one.areas, one.grid_shape, one.pitch)
    fm = foot_masks(one)
    second = rec.select_frames(one.n_frames + 100, two.shape[0])
    plate = _synthetic_plate(second, 0.0, (0.0, 0.1))
    frame = FootFrame.from_plane_axes(fm.axis, fm.lateral, (1, 0, 0), (0, 1, 0), (0, 0, 1))
    runs = contact_runs(rec.force(), 20.0)
    assert len(runs) == 2
    res = analyse_trial(plate, rec, fm, frame=frame, sync="time", stance_from="pressure")
    t0, t1 = rec.time[runs[1][0]], rec.time[runs[1][1]]
    assert (res.stance_start, res.stance_end) == (pytest.approx(t0), pytest.approx(t1))
    assert t0 <= res.peak_time <= t1 and res.grf.vertical > 100
