"""Chi-square consistency tests (shipekf.study.consistency) and the proposed tuning."""
import numpy as np
import pytest
from scipy import stats

from shipekf import Scenario
from shipekf.filters.batch import BatchMetrics
from shipekf.study import consistency as C
from shipekf.study import tuning as T
from shipekf.study.simulation import simulate_batch


def _metrics(nees_t, att_t, nis_t, m=3):
    b = 4
    z = np.zeros(b)
    return BatchMetrics(rmse=np.zeros((b, 3)), bias_rmse=np.zeros((b, 3)), nees=z, nees_att=z, nis=z,
                        nees_sum_t=np.asarray(nees_t, float), nees_att_sum_t=np.asarray(att_t, float),
                        nis_sum_t=np.asarray(nis_t, float), final_std=np.zeros((b, 6)), m=m)


def test_chi2_bounds_formula():
    lo, hi = C.chi2_bounds(2, 20)
    assert lo == pytest.approx(stats.chi2.ppf(0.025, 40) / 20)
    assert hi == pytest.approx(stats.chi2.ppf(0.975, 40) / 20)
    assert lo < 2 < hi
    with pytest.raises(ValueError):
        C.chi2_bounds(0, 20)
    with pytest.raises(ValueError):
        C.chi2_bounds(2, 20, level=1.0)


def test_fractions_and_tests_on_known_sums():
    lo, hi = C.chi2_bounds(6, 4)
    # 4 runs: sums per step; averages 6 (inside), 0.1 (below), 100 (above), 6 (inside)
    nees = 4 * np.array([6.0, 0.1, 100.0, 6.0])
    res = C.consistency_tests(_metrics(nees, 4 * np.full(4, 2.0), 4 * np.array([0.0, 3.0, 3.0, 30.0])))
    assert res["nees"]["dof"] == 6 and res["nees"]["n_runs"] == 4
    assert res["nees"]["inside"] == pytest.approx(0.5)
    assert res["nees"]["below"] == pytest.approx(0.25) and res["nees"]["above"] == pytest.approx(0.25)
    assert (res["nees"]["lo"], res["nees"]["hi"]) == pytest.approx((lo, hi))
    assert res["nees_att"]["inside"] == 1.0 and res["nees_att"]["ratio"] == pytest.approx(1.0)
    # NIS skips step 0 (no update there): 2 of 3 inside
    assert res["nis"]["inside"] == pytest.approx(2 / 3)
    assert res["nis"]["mean"] == pytest.approx(12.0)
    assert np.isnan(C.per_step(_metrics(nees, nees, nees), "nis")[0])
    frame = C.tests_frame(res)
    assert list(frame.index) == ["nees", "nees_att", "nis"]


def test_runs_summary_on_known_values_and_on_chi_square_draws():
    # 3 runs x 4 steps of a 2-dof statistic: run means 2, 4, 6 (per dof 1, 2, 3)
    v = np.array([[2.0, 2.0, 2.0, 2.0], [4.0, 4.0, 4.0, 4.0], [0.0, 12.0, 0.0, 12.0]])
    res = C.runs_summary(v, 2)
    lo, hi = C.chi2_bounds(2, 3)
    assert res["n_runs"] == 3 and (res["lo"], res["hi"]) == pytest.approx((lo / 2, hi / 2))
    assert res["ratio"] == pytest.approx(2.0) and res["run_max"] == pytest.approx(3.0)
    half = stats.t.ppf(0.975, 2) * 1.0 / np.sqrt(3)          # per-dof run means 1, 2, 3: sd 1
    assert (res["run_lo"], res["run_hi"]) == pytest.approx((2.0 - half, 2.0 + half))
    avg = v.mean(axis=0)                                       # 2, 6, 2, 6 against the band
    assert res["inside"] == pytest.approx(np.mean((avg >= lo) & (avg <= hi)))
    assert res["below"] + res["inside"] + res["above"] == pytest.approx(1.0)
    # independent chi-square(2) draws: the average is in its 95 % band near 95 % of the steps
    draws = np.random.default_rng(7).chisquare(2, size=(12, 4000))
    res = C.runs_summary(draws, 2)
    assert 0.93 < res["inside"] < 0.97 and res["run_lo"] < 1.0 < res["run_hi"]
    assert abs(res["ratio"] - 1.0) < 0.03
    row = C.runs_row(res)
    assert row["n runs"] == 12 and row["NEES / dof"] == round(res["ratio"], 3)
    assert row["% of samples inside / above / below"].startswith(f"{100 * res['inside']:.2f} / ")
    for bad in (np.ones(5), np.ones((1, 5)), np.full((3, 2), np.nan)):
        with pytest.raises(ValueError, match="values"):
            C.runs_summary(bad, 2)
    with pytest.raises(ValueError, match="dof"):
        C.runs_summary(v, 0)


def test_a_consistent_linear_filter_passes():
    """Simulated chi-square statistics of the right dof fall inside ~95 % of the time."""
    rng = np.random.default_rng(1)
    M, N = 30, 400
    sums = [rng.chisquare(d, size=(M, N)).sum(axis=0) for d in (6, 2, 2)]
    bm = BatchMetrics(rmse=np.zeros((M, 3)), bias_rmse=np.zeros((M, 3)), nees=np.zeros(M),
                      nees_att=np.zeros(M), nis=np.zeros(M), nees_sum_t=sums[0], nees_att_sum_t=sums[1],
                      nis_sum_t=sums[2], final_std=np.zeros((M, 6)), m=2)
    res = C.consistency_tests(bm)
    for key in ("nees", "nees_att", "nis"):
        assert 0.9 < res[key]["inside"] <= 1.0
        assert res[key]["ratio"] == pytest.approx(1.0, abs=0.05)


def test_proposed_config():
    sc = Scenario.paper()
    cfg = T.proposed_ekf_config(sc, r_scale=0.5)
    assert cfg.yaw_source == "none"
    assert cfg.q_psd[:3] == pytest.approx((sc.sensor.gyro_noise_density**2,) * 3)
    assert cfg.q_psd[3:] == pytest.approx(sc.ekf.q_psd[3:])
    assert cfg.p0_std[3:] == pytest.approx((sc.sensor.gyro_turn_on_bias,) * 3)
    assert cfg.r_std[:2] == pytest.approx(tuple(0.5 * np.asarray(sc.ekf.r_std[:2])), rel=1e-9)
    with pytest.raises(ValueError):
        T.proposed_ekf_config(sc, r_scale=0.0)


def test_paper_filter_is_pessimistic_in_roll_pitch_and_proposed_is_closer():
    sc = Scenario.paper().replace(duration=30.0)
    data = simulate_batch(sc, range(6))
    paper = C.consistency_tests(T.batch_metrics(sc, range(6), data=data))
    prop = C.consistency_tests(T.batch_metrics(sc, range(6), T.proposed_ekf_config(sc), data=data))
    assert paper["nees_att"]["ratio"] < 0.5
    assert paper["nees"]["ratio"] > 5.0
    assert abs(np.log(prop["nees_att"]["ratio"])) < abs(np.log(paper["nees_att"]["ratio"]))
    assert abs(np.log(prop["nees"]["ratio"])) < abs(np.log(paper["nees"]["ratio"]))
    assert prop["nis"]["dof"] == 2


def test_calibrate_r_scale_brackets_and_interpolates():
    sc = Scenario.paper().replace(duration=20.0)
    scale, grid = T.calibrate_r_scale(sc, seeds=range(1000, 1004), scales=(0.1, 0.3, 3.0))
    assert list(grid.columns) == ["r_scale", "nees_att", "rmse_roll_deg", "rmse_pitch_deg"]
    assert grid["nees_att"].is_monotonic_decreasing
    assert 0.1 < scale < 3.0
    with pytest.raises(ValueError):
        T.calibrate_r_scale(sc, seeds=range(2), scales=(0.5, 0.4))
