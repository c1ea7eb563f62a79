"""The attitude EKF, its measurements, the Estimate container and the R derivation."""
import numpy as np
import pytest

import shipekf as se
from shipekf.core.conventions import specific_force
from shipekf.filters import config
from shipekf.filters.complementary import run_complementary
from shipekf.filters.ekf import AttitudeEKF, run_ekf
from shipekf.filters.estimate import Estimate
from shipekf.filters.kinematics import jacobian
from shipekf.filters.measurements import accel_angles, gyro_integrated_yaw, lowpass, lowpass_delay
from shipekf.sensors.imu_data import ImuData
from shipekf.study import noise_model
from shipekf.study.metrics import rmse

G = 9.80665
ZERO_SENSOR = se.SensorSpec(gyro_noise_density=0.0, gyro_bias_stability=0.0, gyro_turn_on_bias=0.0,
                            accel_noise_density=0.0, accel_bias=0.0)


@pytest.fixture(scope="module")
def paper_runs():
    """Seeds 0-2 of the paper scenario: (sim, ekf estimate) with the scenario's derived R."""
    sc = se.Scenario.paper()
    cfg = noise_model.ekf_config_for(sc)
    out = []
    for seed in range(3):
        sim = se.simulate(sc, seed)
        out.append((sim, run_ekf(sim.imu, cfg)))
    return out


# ----------------------------------------------------------------------------- measurements
def test_accel_angles_at_rest_level_are_zero():
    acc = np.tile([0.0, 0.0, G], (10, 1))
    np.testing.assert_array_equal(accel_angles(acc), np.zeros((10, 2)))
    np.testing.assert_allclose(accel_angles(acc, fs=50.0, cutoff_hz=5.0), 0.0, atol=1e-15)


def test_accel_angles_recover_a_static_tilt():
    euler = np.array([[0.3, -0.4, 1.2]])
    f = specific_force(euler)
    np.testing.assert_allclose(accel_angles(f), euler[:, :2], rtol=1e-12)


@pytest.mark.parametrize("kwargs, match", [
    (dict(fs=50.0, cutoff_hz=25.0), "cutoff_hz = 25"),
    (dict(fs=50.0, cutoff_hz=-1.0), "cutoff_hz = -1"),
    (dict(fs=0.0, cutoff_hz=1.0), "fs = 0"),
    (dict(fs=50.0, cutoff_hz=5.0, order=9), "order = 9"),
    (dict(fs=50.0, cutoff_hz=5.0, order=2.5), "order = 2.5"),
])
def test_lowpass_rejects_bad_settings(kwargs, match):
    with pytest.raises(ValueError, match=match):
        lowpass(np.ones(10), **kwargs)


def test_accel_angles_need_fs_to_filter():
    with pytest.raises(ValueError, match="needs fs"):
        accel_angles(np.tile([0.0, 0.0, G], (4, 1)), cutoff_hz=5.0)


def test_lowpass_has_no_start_transient_and_zero_cutoff_passes_through():
    x = np.tile([1.0, -2.0, 9.8], (200, 1))
    np.testing.assert_allclose(lowpass(x, 50.0, 5.0, 4), x, rtol=1e-12)
    rng = np.random.default_rng(0)
    y = rng.normal(size=100)
    np.testing.assert_array_equal(lowpass(y, 50.0, 0.0), y)


def test_lowpass_delays_a_slow_sine_by_the_group_delay():
    fs, f0 = 50.0, 0.1
    t = np.arange(0, 100, 1 / fs)
    y = lowpass(np.sin(2 * np.pi * f0 * t), fs, 5.0, 4)
    tau = lowpass_delay(fs, 5.0, 4)
    assert 0.075 < tau < 0.085  # 2.613 / (2 pi 5 Hz) = 0.083 s for the analogue prototype
    late = t > 20
    np.testing.assert_allclose(y[late], np.sin(2 * np.pi * f0 * (t[late] - tau)), atol=2e-4)
    assert lowpass_delay(fs, 0.0, 4) == 0.0


def test_gyro_integrated_yaw_uses_each_step_interval():
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(0.01, 0.03, 300))
    gyro = np.tile([0.0, 0.0, 0.02], (300, 1))
    imu = ImuData(t, gyro, np.tile([0.0, 0.0, G], (300, 1)))
    yaw = gyro_integrated_yaw(imu, np.zeros((300, 2)))
    np.testing.assert_allclose(yaw, 0.02 * (t - t[0]), rtol=1e-12, atol=1e-15)
    with pytest.raises(ValueError, match="roll_pitch has shape"):
        gyro_integrated_yaw(imu, np.zeros((299, 2)))


def test_gyro_integrated_yaw_keeps_the_raw_bias():
    sc = se.Scenario.paper().replace(duration=30.0)
    sim = se.simulate(sc, 7)
    yaw = gyro_integrated_yaw(sim.imu, sim.euler[:, :2])
    drift = (yaw - (sim.euler[:, 2] - sim.euler[0, 2]))[-1]
    b_r = sim.gyro_bias[0, 2]
    assert abs(drift - b_r * 30.0) < 0.05 * abs(b_r) * 30.0 + 2e-3


# ----------------------------------------------------------------------------- Estimate
def test_estimate_std_and_frame():
    n = 5
    P = np.tile(np.diag([4.0, 9.0, 16.0, 1.0, 0.25, 0.01]), (n, 1, 1))
    est = Estimate(t=np.arange(n) * 0.1, euler=np.zeros((n, 3)), gyro_bias=np.ones((n, 3)), P=P)
    np.testing.assert_allclose(est.std[0], [2, 3, 4, 1, 0.5, 0.1])
    df = est.to_frame()
    assert list(df.columns[:7]) == ["t_s", "roll_rad", "pitch_rad", "yaw_rad", "bias_p_rad_s",
                                    "bias_q_rad_s", "bias_r_rad_s"]
    assert "pitch_std_rad" in df and "bias_r_std_rad_s" in df
    bare = Estimate(t=np.arange(n), euler=np.zeros((n, 3)), gyro_bias=np.zeros((n, 3)))
    assert bare.std is None and "roll_std_rad" not in bare.to_frame()
    with pytest.raises(ValueError, match="euler must have shape"):
        Estimate(t=np.arange(n), euler=np.zeros((n, 2)), gyro_bias=np.zeros((n, 3)))


# ----------------------------------------------------------------------------- one step
def _reference_step(x, P, u, dt, z, q_psd, r_std):
    """Eqs. (7), (21), (25), (29)-(32) and the Joseph update, written out in plain NumPy."""
    phi, th = x[0], x[1]
    p, q, r = u - x[3:]
    f = np.array([p + (q * np.sin(phi) + r * np.cos(phi)) * np.tan(th),
                  q * np.cos(phi) - r * np.sin(phi),
                  (q * np.sin(phi) + r * np.cos(phi)) / np.cos(th), 0, 0, 0])
    F = np.eye(6) + dt * jacobian(x, u)
    x_pred = x + dt * f
    P_pred = F @ P @ F.T + np.diag(q_psd) * dt
    H = np.eye(3, 6)
    R = np.diag(np.square(r_std))
    y = z - H @ x_pred
    y[2] = (y[2] + np.pi) % (2 * np.pi) - np.pi
    S = H @ P_pred @ H.T + R
    K = P_pred @ H.T @ np.linalg.inv(S)
    IKH = np.eye(6) - K @ H
    return x_pred + K @ y, IKH @ P_pred @ IKH.T + K @ R @ K.T, y, S


def test_one_step_equals_numpy_reference():
    rng = np.random.default_rng(2)
    A = rng.normal(size=(6, 6)) * 0.05
    P0 = A @ A.T + np.eye(6) * 1e-3
    x0 = np.array([0.2, -0.1, 3.1, 0.01, -0.02, 0.005])
    u, dt = np.array([0.05, -0.1, 0.2]), 0.02
    z = np.array([0.21, -0.09, -3.12])  # yaw across the +-pi cut
    cfg = se.EkfConfig(q_psd=(1e-4, 2e-4, 3e-4, 1e-6, 2e-6, 3e-6), r_std=(0.02, 0.03, 0.05))
    ekf = AttitudeEKF(cfg, x0=x0)
    ekf.P = P0.copy()
    ekf.predict(u, dt)
    ekf.update_angles(z)
    x_ref, P_ref, y_ref, S_ref = _reference_step(x0, P0, u, dt, z, np.array(cfg.q_psd), np.array(cfg.r_std))
    np.testing.assert_allclose(ekf.x[:, 0], x_ref, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(ekf.P, P_ref, rtol=1e-10, atol=1e-16)
    np.testing.assert_allclose(ekf.y[:, 0], y_ref, rtol=1e-12)
    np.testing.assert_allclose(ekf.S, S_ref, rtol=1e-12)
    assert abs(y_ref[2]) < 0.1  # wrapped, not ~2 pi


def test_predict_rejects_bad_dt():
    ekf = AttitudeEKF()
    with pytest.raises(ValueError, match="dt = 0"):
        ekf.predict(np.zeros(3), 0.0)


def test_no_yaw_measurement_has_two_rows():
    sc = se.Scenario.paper().replace(duration=10.0)
    sim = se.simulate(sc, 0)
    est = run_ekf(sim.imu, se.EkfConfig(yaw_source="none"))
    assert est.innovation.shape == (len(sim.t), 2) and est.innovation_cov.shape == (len(sim.t), 2, 2)
    assert np.isnan(est.innovation[0]).all() and np.isfinite(est.innovation[1:]).all()


def test_default_config_follows_the_data_rate():
    sc = se.Scenario.paper().replace(fs=8.0, duration=20.0, **{"ekf.lowpass_hz": 3.0, "cf.lowpass_hz": 3.0})
    sim = se.simulate(sc, 0)
    est = run_ekf(sim.imu)  # 5 Hz would be invalid at 8 Hz; the default takes 3.2 Hz
    assert np.isfinite(est.euler).all()
    with pytest.raises(ValueError, match="cutoff_hz = 5"):
        run_ekf(sim.imu, se.EkfConfig())


def test_non_uniform_times_are_integrated_with_their_own_dt():
    """Level, constant yaw rate 0.02 rad/s on jittered times: yaw must be 0.02 (t - t0)."""
    rng = np.random.default_rng(3)
    n = 2000
    t = np.cumsum(rng.uniform(0.01, 0.03, n))
    imu = ImuData(t, np.tile([0.0, 0.0, 0.02], (n, 1)), np.tile([0.0, 0.0, G], (n, 1)))
    est = run_ekf(imu, se.EkfConfig(lowpass_hz=0.0))
    np.testing.assert_allclose(est.euler[:, 2], 0.02 * (t - t[0]), atol=1e-9)
    np.testing.assert_allclose(est.euler[:, :2], 0.0, atol=1e-12)


# ----------------------------------------------------------------------------- long runs
def test_covariance_stays_symmetric_positive_definite_over_20_min():
    sc = se.Scenario.paper().replace(duration=1200.0)
    sim = se.simulate(sc, 11)
    est = run_ekf(sim.imu, sc.ekf)
    P = est.P
    asym = np.abs(P - np.swapaxes(P, 1, 2)).max(axis=(1, 2)) / np.abs(P).max(axis=(1, 2))
    assert asym.max() < 1e-12
    eig_min = np.linalg.eigvalsh(0.5 * (P + np.swapaxes(P, 1, 2)))[:, 0]
    assert (eig_min > 0).all()
    # the bias variances shrink and stay bounded
    assert (est.std[-1, 3:5] < est.std[len(est) // 10, 3:5]).all()


def test_noise_free_case_converges_to_truth():
    """Perfect sensor, no low-pass: after 30 s roll/pitch are within the forward-Euler floor.

    Eq. (7) integrates with u_{k-1} over [t_{k-1}, t_k], a half-sample lag: the floor is
    about (dt/2) * rms angle rate = 0.01 s * 3.1 deg/s = 0.03 deg rms.
    """
    sc = se.Scenario.paper().replace(sensor=ZERO_SENSOR)
    sim = se.simulate(sc, 3)
    est = run_ekf(sim.imu, noise_model.ekf_config_for(sc).replace(lowpass_hz=0.0))
    late = sim.t > 30.0
    err = np.degrees(est.euler[late, :2] - sim.euler[late, :2])
    rate_rms = np.degrees(sim.euler_rate[late, :2].std(axis=0))
    floor = 0.5 * 0.02 * rate_rms
    assert (np.sqrt(np.mean(err**2, axis=0)) < 1.5 * floor).all()
    assert (np.abs(err).max(axis=0) < 0.15).all()
    assert (np.abs(np.degrees(est.gyro_bias[-1, :2])) < 2e-3).all()


def test_roll_pitch_biases_converge(paper_runs):
    """After 90 s, |b_p, b_q error| < 0.006 deg/s: the filter's own 1-sigma (0.0060, 0.0057
    deg/s) and twice the largest error seen on tuning seeds 1000-1019 (0.0028 deg/s); the
    true turn-on biases are ~0.1 deg/s."""
    for sim, est in paper_runs:
        err = np.degrees(np.abs(est.gyro_bias[-1, :2] - sim.gyro_bias[-1, :2]))
        assert (err < 0.006).all(), err
        assert (err < 3 * np.degrees(est.std[-1, 3:5])).all()


def test_yaw_bias_is_not_estimated_with_gyro_integrated_yaw(paper_runs):
    """The pseudo-measurement integrates the raw gyro, so it pulls b_r towards 0: the b_r
    estimate stays far from a large true bias (seed 0 has b_r = -0.35 deg/s)."""
    sim, est = paper_runs[0]
    b_true, b_est = np.degrees(sim.gyro_bias[-1, 2]), np.degrees(est.gyro_bias[-1, 2])
    assert abs(b_true) > 0.3 and abs(b_est) < 0.5 * abs(b_true)


@pytest.mark.parametrize("beaufort", [6, 8])
def test_ekf_beats_accelerometer_and_complementary_filter(beaufort):
    sc = se.Scenario.paper().at_beaufort(beaufort)
    cfg = noise_model.ekf_config_for(sc)
    for seed in range(3):
        sim = se.simulate(sc, seed)
        ekf = rmse(run_ekf(sim.imu, cfg).euler, sim.euler)[:2]
        cf = rmse(run_complementary(sim.imu, sc.cf).euler, sim.euler)[:2]
        acc = accel_angles(sim.imu.accel, sc.fs, sc.ekf.lowpass_hz, sc.ekf.lowpass_order)
        acc_rmse = np.sqrt(np.mean((acc - sim.euler[:, :2]) ** 2, axis=0))
        assert (ekf < cf).all(), (seed, np.degrees(ekf), np.degrees(cf))
        assert (ekf < acc_rmse).all(), (seed, np.degrees(ekf), np.degrees(acc_rmse))


# ----------------------------------------------------------------------------- R derivation
def test_accel_angle_sigma_predicts_the_accelerometer_rmse():
    sc = se.Scenario.paper()
    predicted = noise_model.accel_angle_sigma(sc)
    measured = []
    for seed in range(1000, 1006):
        sim = se.simulate(sc, seed)
        acc = accel_angles(sim.imu.accel, sc.fs, 5.0, 4)
        measured.append(np.sqrt(np.mean((acc - sim.euler[:, :2]) ** 2, axis=0)))
    np.testing.assert_allclose(np.mean(measured, axis=0), predicted, rtol=0.15)


def test_default_r_is_the_derived_value_of_the_paper_scenario():
    r = np.degrees(noise_model.accel_angle_r_std(se.Scenario.paper()))
    np.testing.assert_allclose(r, config.PAPER_ACCEL_R_STD_DEG, atol=0.006)
    assert se.Scenario.paper().ekf.r_std[:2] == pytest.approx(se.EkfConfig().r_std[:2], rel=2e-3)
    # rougher sea: faster motion and a narrower band, so a larger R
    assert (noise_model.accel_angle_r_std(se.Scenario.paper().at_beaufort(8)) > 1.5 * np.radians(r)).all()
