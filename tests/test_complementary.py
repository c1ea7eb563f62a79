"""The complementary-filter baseline and its time-constant tuning."""
import numpy as np
import pytest

import shipekf as se
from shipekf.core.conventions import specific_force
from shipekf.filters.complementary import run_complementary
from shipekf.sensors.imu_data import ImuData
from shipekf.study.tuning import tune_cf_tau

G = 9.80665


def static_imu(euler, gyro, n=3000, fs=50.0, first_level=False):
    """A motionless sensor at ``euler`` (rad) reading ``gyro`` (rad/s); optionally the
    first accelerometer sample reads level, to start the filter wrong."""
    f = specific_force(np.asarray(euler, dtype=float))
    acc = np.tile(f, (n, 1))
    if first_level:
        acc[0] = [0.0, 0.0, G]
    return ImuData(np.arange(n) / fs, np.tile(gyro, (n, 1)), acc)


def test_static_case_converges_to_the_tilt():
    euler = np.radians([10.0, -5.0, 0.0])
    imu = static_imu(euler, [0.0, 0.0, 0.0], first_level=True)
    est = run_complementary(imu, se.CfConfig(tau=1.0, lowpass_hz=0.0))
    assert abs(est.euler[0, 0]) < 1e-12  # started level, 10 deg off
    # after 10 tau the start error has decayed by e^-10
    assert np.abs(est.euler[600:, :2] - euler[:2]).max() < 2e-5
    np.testing.assert_array_equal(est.gyro_bias, 0.0)
    assert est.P is None


def test_constant_bias_leaves_bias_times_tau():
    """Steady state of e = a (e + dt b) is e = b a dt / (1 - a) = b tau, exactly."""
    b, tau = np.radians(0.1), 2.0
    imu = static_imu([0.0, 0.0, 0.0], [b, 0.0, 0.0])
    est = run_complementary(imu, se.CfConfig(tau=tau, lowpass_hz=0.0))
    np.testing.assert_allclose(est.euler[-1, 0], b * tau, rtol=1e-6)
    assert abs(est.euler[-1, 1]) < 1e-12


def test_yaw_is_gyro_integration():
    imu = static_imu([0.0, 0.0, 0.0], [0.0, 0.0, 0.01], n=500)
    est = run_complementary(imu, se.CfConfig(lowpass_hz=0.0))
    np.testing.assert_allclose(est.euler[:, 2], 0.01 * imu.t, rtol=1e-12, atol=1e-15)


def test_non_uniform_times():
    rng = np.random.default_rng(0)
    n = 400
    t = np.cumsum(rng.uniform(0.01, 0.03, n))
    imu = ImuData(t, np.tile([0.0, 0.0, 0.01], (n, 1)), np.tile([0.0, 0.0, G], (n, 1)))
    est = run_complementary(imu, se.CfConfig(lowpass_hz=0.0))
    np.testing.assert_allclose(est.euler[:, 2], 0.01 * (t - t[0]), rtol=1e-12, atol=1e-15)


def test_bad_tau_raises():
    with pytest.raises(ValueError, match="cf.tau = 0"):
        se.CfConfig(tau=0.0)
    with pytest.raises(ValueError, match="tau = -1"):
        tune_cf_tau(se.Scenario.paper().replace(duration=5.0), [1000], [-1.0])


def test_tune_grid_matches_single_runs_and_has_an_interior_minimum():
    sc = se.Scenario.paper()
    taus = [0.1, 1.0, 20.0]
    grid = tune_cf_tau(sc, [1000, 1001], taus)
    assert list(grid.columns) == ["seed", "tau_s", "rmse_roll_rad", "rmse_pitch_rad", "rmse_sum_rad"]
    assert len(grid) == 6
    sim = se.simulate(sc, 1001)
    est = run_complementary(sim.imu, sc.cf.replace(tau=1.0))
    row = grid[(grid.seed == 1001) & (grid.tau_s == 1.0)].iloc[0]
    err = est.euler[:, :2] - sim.euler[:, :2]
    np.testing.assert_allclose([row.rmse_roll_rad, row.rmse_pitch_rad],
                               np.sqrt(np.mean(err**2, axis=0)), rtol=1e-12)
    # too short a tau passes the accelerometer lag, too long integrates the bias
    mean = grid.groupby("tau_s").rmse_sum_rad.mean()
    assert mean[1.0] < mean[0.1] and mean[1.0] < mean[20.0]


def test_default_tau_is_the_tuned_one():
    assert se.CfConfig().tau == 1.0
    assert se.Scenario.paper().cf.tau == 1.0


def test_the_compiled_filter_equals_the_numpy_reference():
    from shipekf.filters.complementary import complementary_angles, complementary_angles_reference
    rng = np.random.default_rng(7)
    n = 3000
    gyro = rng.normal(0.0, 1.5, (n, 3))                     # fast enough to wrap the roll
    acc = np.column_stack([rng.uniform(-np.pi, np.pi, n), rng.uniform(-1.4, 1.4, n)])
    dt = rng.uniform(0.005, 0.02, n - 1)
    taus = np.array([0.3, 1.0, 30.0])
    a = complementary_angles(gyro, acc, dt, taus)
    b = complementary_angles_reference(gyro, acc, dt, taus)
    assert np.abs(a - b).max() <= 1e-9
    assert np.abs(a[:, :, 0]).max() > 3.0                   # the roll did reach the wrap
