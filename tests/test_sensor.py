import math

import numpy as np
import pytest

from shipekf.sensors import datasheet
from shipekf.sensors.imu import SensorSpec, measure

DEG = math.pi / 180


def test_datasheet_figures_in_si():
    assert datasheet.si("gyro_noise_density") == pytest.approx(0.007 * DEG)
    assert datasheet.si("gyro_bias_stability") == pytest.approx(8 * DEG / 3600)
    assert datasheet.si("accel_noise_density") == pytest.approx(60e-6 * 9.80665)
    assert datasheet.si("gyro_range") == pytest.approx(2000 * DEG)
    assert datasheet.si("accel_range") == pytest.approx(10 * 9.80665)
    s = SensorSpec()
    assert s.gyro_noise_density == datasheet.si("gyro_noise_density")


def _measure(spec, n=200_000, fs=100.0, seed=0, omega=None, force=None):
    omega = np.zeros((n, 3)) if omega is None else omega
    force = np.tile([0.0, 0.0, 9.80665], (n, 1)) if force is None else force
    g = np.random.default_rng(seed)
    a = np.random.default_rng(seed + 1)
    return measure(spec, omega, force, fs, g, a)


def test_noise_levels_match_density():
    spec = SensorSpec(gyro_turn_on_bias=0.0, gyro_bias_stability=0.0, accel_bias=0.0)
    gyro, accel, _ = _measure(spec)
    fs = 100.0
    np.testing.assert_allclose(gyro.std(0), spec.gyro_noise_density * math.sqrt(fs), rtol=0.02)
    np.testing.assert_allclose(accel.std(0), spec.accel_noise_density * math.sqrt(fs), rtol=0.02)


def test_bias_random_walk_drift_after_one_hour_matches_stability():
    spec = SensorSpec(gyro_turn_on_bias=0.0)
    drifts = []
    for seed in range(40):
        _, _, err = _measure(spec, n=3600, fs=1.0, seed=seed)
        drifts.append(err.gyro_bias[-1] - err.gyro_bias[0])
    assert np.std(drifts) == pytest.approx(spec.gyro_bias_stability, rel=0.2)


def test_resting_accelerometer_reads_g():
    _, accel, err = _measure(SensorSpec(), n=20000)
    np.testing.assert_allclose(accel.mean(0), [0, 0, 9.80665] + err.accel_bias, atol=2.5e-4)  # 6 sigma of the mean
    assert np.linalg.norm(accel.mean(0)) == pytest.approx(9.80665, abs=1e-3)


def test_saturation():
    n = 10
    spec = SensorSpec()
    gyro, accel, _ = _measure(spec, n=n, omega=np.full((n, 3), 100.0), force=np.full((n, 3), -200.0))
    assert np.all(gyro == spec.gyro_range) and np.all(accel == -spec.accel_range)


def test_same_seed_same_draws():
    a = _measure(SensorSpec(), n=100, seed=5)
    b = _measure(SensorSpec(), n=100, seed=5)
    c = _measure(SensorSpec(), n=100, seed=6)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert not np.array_equal(a[0], c[0])


@pytest.mark.parametrize("kw, field", [
    ({"gyro_noise_density": -1.0}, "sensor.gyro_noise_density"),
    ({"accel_range": 0.0}, "sensor.accel_range"),
    ({"accel_model": "full"}, "sensor.accel_model"),
    ({"lever_arm": (0, 0)}, "sensor.lever_arm"),
    ({"gyro_turn_on_bias": 1.0}, "sensor.gyro_turn_on_bias"),
])
def test_bad_sensor_values(kw, field):
    with pytest.raises(ValueError, match=field):
        SensorSpec(**kw)
