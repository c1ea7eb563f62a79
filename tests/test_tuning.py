"""The book's one tuning rule: grid on training seeds, score on disjoint test seeds."""
import numpy as np
import pytest

from shipekf import Scenario
from shipekf.study import tuning
from shipekf.study.metrics import rmse
from shipekf.study.simulation import simulate_batch

SC = Scenario.paper().replace(duration=12.0)


def _grid_filter(values):
    """A filter of which at_edge reads only the grid."""
    return tuning.Tunable("fake", None, tuple(values), str)


def test_tune_and_compare_picks_the_lowest_mean_training_score_and_scores_on_test_seeds():
    filters = tuning.simulated_filters(SC)
    chosen = {k: filters[k] for k in ("EKF", "Madgwick")}
    res = tuning.tune_and_compare(SC, chosen, (1000, 1001), (3, 4))
    for label in chosen:
        tr = res.training[res.training["filter"] == label]
        assert len(tr) == len(chosen[label].grid)
        best = tr.loc[tr["sum_deg"].idxmin(), "value"]
        assert res.picks[label] == best
    # the test rows are the tuned filter's RMSE on the test seeds, recomputed here
    imus, truth, _ = simulate_batch(SC, (3, 4))
    eul = chosen["Madgwick"].run(imus, res.picks["Madgwick"])
    row = res.test[(res.test["estimator"] == "Madgwick") & (res.test["seed"] == 4)].iloc[0]
    np.testing.assert_allclose([row["roll"], row["pitch"]], np.degrees(rmse(eul[1], truth[1]))[:2], rtol=1e-12)
    sm = res.summary()
    assert list(sm.index) == ["EKF", "Madgwick"] and (sm["n"] == 2).all()
    assert (sm["roll_lo"] <= sm["roll_deg"]).all() and (sm["roll_deg"] <= sm["roll_hi"]).all()
    tab = res.table(chosen)
    assert tab.loc["Madgwick", "tuned on the training seeds"].startswith("beta = ")
    assert "[" in tab.loc["EKF", "roll RMSE (deg)"]


def test_the_single_run_estimate_matches_the_batch_run():
    f = tuning.simulated_filters(SC)["EKF"]
    imus, _, _ = simulate_batch(SC, (5,))
    np.testing.assert_allclose(f.estimate(imus[0], 0.05).euler, f.run(imus, 0.05)[0], atol=1e-9)


def test_train_and_test_seeds_must_be_disjoint_and_non_empty():
    f = {"EKF": tuning.simulated_filters(SC)["EKF"]}
    with pytest.raises(ValueError, match="disjoint"):
        tuning.tune_and_compare(SC, f, (1, 2), (2, 3))
    with pytest.raises(ValueError, match="non-empty"):
        tuning.tune_and_compare(SC, f, (), (2, 3))


def test_at_edge_names_picks_on_the_edge_of_a_grid_of_three_or_more():
    grid = {"a": _grid_filter((0.1, 0.3, 1.0)), "b": _grid_filter((0.1, 0.3, 1.0)),
            "c": tuning.Tunable("c", None, ((1.0, 0.0), (1.0, 5.0), (2.0, 0.0), (2.0, 5.0), (3.0, 0.0), (3.0, 5.0)),
                                str)}
    res = tuning.Comparison({"a": 0.3, "b": 1.0, "c": (2.0, 5.0)}, None, None, (), ())
    assert res.at_edge(grid) == ["b"]          # c's second parameter has two values: not counted


def test_design_scenario_tunes_tau_and_r_by_the_grids_and_at_beaufort_keeps_them():
    sc, cf_grid, r_grid = tuning.design_scenario(SC, seeds=(1000, 1001), taus=(0.5, 1.0, 3.0),
                                                 r_grid_deg=(1.0, 5.0, 20.0))
    assert sc.cf.tau == float(cf_grid.groupby("tau_s").rmse_sum_rad.mean().idxmin())
    r = np.radians(r_grid.loc[r_grid["rmse_sum_deg"].idxmin(), "r_deg"])
    assert sc.ekf.r_std[:2] == (r, r) and sc.ekf.r_std[2] == SC.ekf.r_std[2]
    assert sc.at_beaufort(8).ekf.r_std == sc.ekf.r_std          # set by hand: kept
    assert SC.at_beaufort(8).ekf.r_std != SC.ekf.r_std          # derived: derived again


def test_proportion_ci_is_the_wilson_interval():
    from shipekf.study.metrics import proportion_ci
    p, lo, hi = proportion_ci(15, 20)
    assert p == 0.75
    # Wilson score interval, z = 1.959964: (p + z^2/2n -+ z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n)
    z, n = 1.959963984540054, 20
    c = (p + z**2 / (2 * n)) / (1 + z**2 / n)
    h = z * np.sqrt(p * (1 - p) / n + z**2 / (4 * n**2)) / (1 + z**2 / n)
    np.testing.assert_allclose([lo, hi], [c - h, c + h], rtol=1e-9)
    assert proportion_ci(0, 20)[1] == 0.0 and proportion_ci(20, 20)[2] == 1.0
    for bad in ((21, 20), (-1, 20), (1, 0), (1.5, 3)):
        with pytest.raises(ValueError, match="k ="):
            proportion_ci(*bad)


def test_design_scenario_and_tune_and_compare_apply_the_same_rule():
    seeds = (1000, 1001)
    sc, _, _ = tuning.design_scenario(SC, seeds=seeds)
    f = tuning.simulated_filters(SC)
    res = tuning.tune_and_compare(SC, {k: f[k] for k in ("EKF", "CF")}, seeds, (7,))
    assert res.picks["EKF"] == sc.ekf.r_std[0]
    assert res.picks["CF"] == sc.cf.tau


def test_moving_rms_ignores_missing_samples_and_matches_a_direct_window():
    from shipekf.study.metrics import moving_rms
    rng = np.random.default_rng(3)
    x = rng.normal(size=200)
    x[50:60] = np.nan
    r = moving_rms(x, fs=10.0, window_s=0.5)                   # 5 samples, centred
    i = 100
    np.testing.assert_allclose(r[i], np.sqrt(np.mean(x[i - 2:i + 3] ** 2)), rtol=1e-12)
    ok = x[53:58]
    assert np.isnan(r[55]) and np.all(np.isnan(ok))
    with pytest.raises(ValueError, match="window_s"):
        moving_rms(x, 10.0, 0.0)
