"""RMSE, comparison tables, confidence intervals and error spectra."""
import numpy as np
import pytest

import shipekf as se
from shipekf.filters.estimate import Estimate
from shipekf.study.metrics import compare, error_psd, mean_ci, psd_slope_db_per_decade, rmse


def test_rmse_per_axis_wraps_yaw():
    truth = np.zeros((4, 3))
    truth[:, 2] = -np.pi + 0.01
    est = np.zeros((4, 3))
    est[:, 0] = [1.0, -1.0, 1.0, -1.0]
    est[:, 1] = [0.0, 0.0, 0.0, 2.0]
    est[:, 2] = np.pi - 0.01
    np.testing.assert_allclose(rmse(est, truth), [1.0, 1.0, 0.02], rtol=1e-9)
    with pytest.raises(ValueError, match="must both have shape"):
        rmse(np.zeros((4, 2)), np.zeros((4, 2)))


def test_compare_is_tidy():
    sim = se.simulate(se.Scenario.paper().replace(duration=5.0), 0)
    n = len(sim.t)
    off = sim.euler + np.radians([1.0, 2.0, 3.0])
    est = Estimate(t=sim.t, euler=off, gyro_bias=np.zeros((n, 3)), name="x")
    df = compare(sim, {"x": est, "acc": sim.euler[:, :2] + np.radians(0.5)})
    assert list(df.columns) == ["estimator", "axis", "rmse_rad", "rmse_deg"]
    assert len(df) == 5  # 3 axes for x, roll and pitch for acc
    got = df.set_index(["estimator", "axis"]).rmse_deg
    np.testing.assert_allclose([got["x", "roll"], got["x", "pitch"], got["x", "yaw"], got["acc", "pitch"]],
                               [1.0, 2.0, 3.0, 0.5], rtol=1e-9)


def test_mean_ci_known_data():
    mean, lo, hi = mean_ci([1.0, 2.0, 3.0, 4.0, 5.0])
    # t_{0.975, 4} = 2.776445; s = sqrt(2.5); half = 2.776445 * sqrt(2.5) / sqrt(5)
    assert mean == 3.0
    np.testing.assert_allclose([lo, hi], [3.0 - 1.963243, 3.0 + 1.963243], rtol=1e-6)
    m90 = mean_ci([1.0, 2.0, 3.0, 4.0, 5.0], level=0.90)
    assert lo < m90[1] < m90[2] < hi
    with pytest.raises(ValueError, match="level = 1"):
        mean_ci([1.0, 2.0], level=1.0)
    with pytest.raises(ValueError, match="at least 2"):
        mean_ci([1.0])


def test_psd_slope_of_white_and_random_walk_noise():
    rng = np.random.default_rng(0)
    fs = 100.0
    white = rng.normal(size=200_000)
    walk = np.cumsum(white) / fs
    f, P = error_psd(np.column_stack([white, walk]), fs, nperseg=8192)
    assert abs(psd_slope_db_per_decade(f, P[:, 0], 0.1, 10.0)) < 0.5
    np.testing.assert_allclose(psd_slope_db_per_decade(f, P[:, 1], 0.1, 10.0), -20.0, atol=0.5)
    # and the white level is 2 sigma^2 / fs (one-sided)
    np.testing.assert_allclose(np.median(P[f > 1, 0]), 2.0 / fs, rtol=0.05)


def test_psd_slope_rejects_an_empty_band():
    f = np.linspace(0, 10, 11)
    with pytest.raises(ValueError, match="holds 1 frequencies"):
        psd_slope_db_per_decade(f, np.ones(11), 2.5, 3.5)
    with pytest.raises(ValueError, match="f_lo = 0"):
        psd_slope_db_per_decade(f, np.ones(11), 0.0, 3.0)
