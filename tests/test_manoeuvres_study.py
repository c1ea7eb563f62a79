"""The manoeuvre study's scores and aggregates (shipekf.study.manoeuvres), on records built by hand."""
import math

import numpy as np
import pandas as pd
import pytest

from shipekf.sea.manoeuvre import SpeedChange, Turn
from shipekf.sensors.imu_data import ImuData
from shipekf.study import manoeuvres as mn
from shipekf.study.sealed import SEALED


def _run(errors_deg: dict, case=None, n=36001):
    """A run whose truth is zero; ``errors_deg`` maps (t0, t1) to a constant roll error (deg)."""
    case = case or mn.CASES[0]
    t = np.arange(n) / 100.0
    imu = ImuData(t, np.zeros((n, 3)), np.tile([0.0, 0.0, 9.81], (n, 1)))
    run = mn.ManoeuvreRun(case=case, seed=1, imu=imu, gnss=None, euler=np.zeros((n, 3)))
    est = np.zeros((n, 3))
    for (a, b), e in errors_deg.items():
        est[(t >= a) & (t < b), 0] = math.radians(e)
    return run, est


def test_the_windows_are_the_worst_axis_rmse_of_their_spans():
    case = mn.CASES[0]                                   # a turn from 180 s for 60 s, its rate back at 0 at 244 s
    assert case.end == pytest.approx(case.manoeuvre.start + case.manoeuvre.duration + case.manoeuvre.ramp)
    run, est = _run({(0.0, 60.0): 5.0, (case.manoeuvre.start, case.end): 0.4, (case.end, case.end + 60.0): 0.2})
    w = {k: math.degrees(v) for k, v in mn.windows(run, est).items()}
    assert w["before"] == pytest.approx(0.0)            # the first 60 s are left out
    assert w["during"] == pytest.approx(0.4)
    assert w["next"] == pytest.approx(0.2)
    assert w["back"] == pytest.approx(0.0)
    assert w["worst10"] == pytest.approx(0.4)
    n_during, n_next, n_all = (case.end - case.manoeuvre.start), 60.0, 360.0 - mn.SCORE_AFTER
    assert w["all"] == pytest.approx(math.sqrt((0.16 * n_during + 0.04 * n_next) / n_all), rel=1e-3)


def test_a_speed_change_ends_with_its_duration():
    case = mn.ManoeuvreCase(6, 90.0, 6.0, SpeedChange(180.0, 60.0, 10.0))
    assert case.end == 240.0 and "to 10 m/s in 60 s" in case.label


def test_score_run_counts_what_the_flag_caught():
    class Est:
        pass

    run, euler = _run({(200.0, 210.0): 0.5})
    t = run.imu.t
    est = Est()
    est.euler = euler
    est.std = np.full((t.size, 6), math.radians(0.05))
    est.valid = ~((t >= 205.0) & (t < 215.0))            # catches half of the wrong samples
    est.manoeuvre = (t >= 190.0) & (t < 200.0)
    row = mn.score_run(run, "x", est)
    assert row["n_big"] == 1000 and row["n_big_flagged"] == 500
    assert row["n_straight"] == row["n_straight_valid"] == int(((t >= 60.0) & (t < 180.0)).sum())
    assert row["n_inside2"] == row["n_late"] - 1000      # the 0.5 deg error is outside 2 x 0.05 deg
    assert row["detected"] is True


def test_paired_differences_and_flags_pool_over_seeds():
    rows = []
    for seed, (a, b) in enumerate(((0.02, 0.03), (0.03, 0.05), (0.04, 0.04))):
        rows.append({"case": "c", "seed": seed, "filter": "A", "all": a, "n_big": 10, "n_big_flagged": 9,
                     "n_straight": 100, "n_straight_valid": 100, "n_late": 200, "n_inside2": 190, "detected": True})
        rows.append({"case": "c", "seed": seed, "filter": "B", "all": b})
    rows.append({"case": "c", "seed": 9, "filter": "A", "all": 0.01, "n_big": 0, "n_big_flagged": 0,
                 "n_straight": 100, "n_straight_valid": 90, "n_late": 200, "n_inside2": 200, "detected": False})
    scores = pd.DataFrame(rows)
    p = mn.paired(scores, "A", "B").iloc[0]
    assert p["n"] == 3 and p["mean"] == pytest.approx(-0.01) and p["lo"] < p["mean"] < p["hi"]
    f = mn.flags(scores, "A").iloc[0]
    assert f["runs"] == 4 and f["detected"] == 3
    assert f["flagged"][0] == pytest.approx(0.9) and f["flagged n"] == 30
    assert f["straight valid"][0] == pytest.approx(390 / 400)
    s = mn.summary(scores).set_index("filter")
    assert s.loc["A", "n"] == 4 and s.loc["A", "mean"] == pytest.approx(0.025)


def test_the_study_scores_the_sealed_seeds_and_every_filter_has_a_grid():
    assert mn.TEST_SEEDS == SEALED["manoeuvres"]
    assert not set(mn.TRAIN_SEEDS) & set(mn.TEST_SEEDS)
    f = mn.filters()
    assert list(f) == ["MEKF", "MEKF + GNSS", "VQF", "smsfusion VRU", "smsfusion AidedINS"]
    for label, spec in f.items():
        assert len(spec.grid) >= 3, label
        assert spec.aided == ("GNSS" in label or "Aided" in label)
        assert spec.peer == label.startswith("smsfusion")
    for case in mn.CASES:                               # every window has samples; "back" at least 50 s
        assert case.end + 60.0 + 50.0 <= mn.RUN_DURATION
        assert case.manoeuvre.start == mn.MANOEUVRE_START
    assert any(isinstance(c.manoeuvre, Turn) for c in mn.CASES)
    assert any(isinstance(c.manoeuvre, SpeedChange) for c in mn.CASES)


def test_a_run_is_the_same_twice_and_carries_its_gnss():
    a, b = (mn.make_run(mn.CASES[3], 5) for _ in range(2))
    assert a.imu.gyro.tobytes() == b.imu.gyro.tobytes() and a.gnss.velocity.tobytes() == b.gnss.velocity.tobytes()
    assert a.gnss.t[1] - a.gnss.t[0] == pytest.approx(1.0 / mn.GNSS_RATE)
    assert a.imu.t[-1] == pytest.approx(mn.RUN_DURATION - 0.01)
