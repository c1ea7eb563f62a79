"""Magnetometer: the sensor model, tilt-compensated yaw and the EKF's yaw_source="magnetometer"."""
import math

import numpy as np
import pytest

from shipekf import EkfConfig, Scenario, SensorSpec, run_ekf, simulate
from shipekf.core.conventions import rotation_matrix, wrap_angle
from shipekf.filters.batch import run_ekf_batch
from shipekf.filters.config import YAW_R_STD_DEG
from shipekf.sensors.magnetometer import (
    MTI300_MAG_NOISE_UT,
    earth_field,
    mag_yaw_r_std,
    measure_mag,
    tilt_compensated_yaw,
)

DEG = math.pi / 180


def mag_scenario(**changes):
    base = {"sensor.mag_model": "earth", "ekf.yaw_source": "magnetometer", "ship.mean_yaw_deg": 40.0}
    base.update(changes)
    return Scenario.paper().replace(**base)


def test_earth_field_geometry():
    m = earth_field(50.0, 0.0, 60 * DEG)
    np.testing.assert_allclose(m, [0.0, 25.0, -50 * math.sin(60 * DEG)], atol=1e-12)   # north and down
    m = earth_field(50.0, 10 * DEG, 0.0)
    assert math.degrees(math.atan2(m[0], m[1])) == pytest.approx(10.0)                   # east of north
    assert np.linalg.norm(earth_field(48.0, 0.3, -0.4)) == pytest.approx(48.0)


def test_default_noise_is_the_mti300_figure():
    s = SensorSpec()
    assert s.mag_model == "none" and s.mag_noise_ut == MTI300_MAG_NOISE_UT == 0.05   # 0.5 mG
    assert mag_yaw_r_std(s) == pytest.approx(0.05 / (50 * 0.5))


def test_measure_mag_noise_offset_and_frame():
    spec = SensorSpec(mag_model="earth", mag_hard_iron_ut=(1.0, -2.0, 3.0))
    n = 20000
    euler = np.tile([0.1, -0.2, 0.5], (n, 1))
    m = measure_mag(spec, euler, np.random.default_rng(0))
    expected = rotation_matrix(euler[0]).T @ earth_field(50.0, 0.0, spec.mag_inclination) + [1, -2, 3]
    np.testing.assert_allclose(m.mean(0), expected, atol=5 * 0.05 / math.sqrt(n))
    np.testing.assert_allclose(m.std(0), 0.05, rtol=0.03)
    assert measure_mag(SensorSpec(), euler, np.random.default_rng(0)) is None


def test_tilt_compensated_yaw_recovers_yaw_with_declination():
    rng = np.random.default_rng(1)
    euler = np.column_stack([rng.uniform(-1.2, 1.2, 200), rng.uniform(-1.2, 1.2, 200), rng.uniform(-3, 3, 200)])
    decl = 0.2
    m_n = earth_field(50.0, decl, 1.1)
    m_b = np.einsum("nji,j->ni", rotation_matrix(euler), m_n)
    psi = tilt_compensated_yaw(m_b, euler[:, 0], euler[:, 1], decl)
    np.testing.assert_allclose(wrap_angle(psi - euler[:, 2]), 0.0, atol=1e-12)


@pytest.mark.parametrize("kw, field", [
    ({"mag_model": "vector"}, "sensor.mag_model"),
    ({"mag_field_ut": 0.0}, "sensor.mag_field_ut"),
    ({"mag_inclination": 2.0}, "sensor.mag_inclination"),
    ({"mag_declination": -4.0}, "sensor.mag_declination"),
    ({"mag_noise_ut": -0.1}, "sensor.mag_noise_ut"),
    ({"mag_hard_iron_ut": (1.0, 2.0)}, "sensor.mag_hard_iron_ut"),
])
def test_bad_mag_values(kw, field):
    with pytest.raises(ValueError, match=field):
        SensorSpec(**kw)


def test_bad_ekf_mag_values():
    with pytest.raises(ValueError, match="ekf.yaw_source"):
        EkfConfig(yaw_source="compass")
    with pytest.raises(ValueError, match="ekf.mag_declination"):
        EkfConfig(mag_declination=7.0)


def test_simulation_adds_mag_from_its_own_stream():
    plain = simulate(Scenario.paper().replace(duration=10.0), 3)
    with_mag = simulate(mag_scenario(duration=10.0, **{"ship.mean_yaw_deg": 0.0}), 3)
    assert plain.imu.mag is None and with_mag.imu.mag.shape == (500, 3)
    np.testing.assert_array_equal(plain.imu.gyro, with_mag.imu.gyro)       # other streams untouched
    np.testing.assert_array_equal(plain.imu.accel, with_mag.imu.accel)
    assert "mag_x" in with_mag.to_frame()


def test_scenario_derives_the_mag_r_and_declination_and_round_trips(tmp_path):
    s = mag_scenario(**{"sensor.mag_declination": 0.1})
    assert s.ekf.r_std[2] == pytest.approx(mag_yaw_r_std(s.sensor))
    assert s.ekf.mag_declination == 0.1 and s.r_is_derived
    assert Scenario.paper().ekf.r_std[2] == pytest.approx(YAW_R_STD_DEG * DEG)
    p = s.save(tmp_path / "m.toml")
    assert Scenario.load(p) == s


def test_magnetometer_yaw_needs_readings():
    sim = simulate(Scenario.paper().replace(duration=5.0), 0)
    with pytest.raises(ValueError, match="imu.mag is None"):
        run_ekf(sim.imu, EkfConfig(yaw_source="magnetometer"))
    with pytest.raises(ValueError, match="imus\\[0\\].mag is None"):
        run_ekf_batch([sim.imu], EkfConfig(yaw_source="magnetometer"))


@pytest.fixture(scope="module")
def mag_runs():
    s = mag_scenario()
    sim = simulate(s, 2)
    paper = Scenario.paper().replace(**{"ship.mean_yaw_deg": 40.0})
    return sim, run_ekf(sim.imu, s.ekf), run_ekf(sim.imu, paper.ekf), s


def test_heading_and_yaw_rate_bias_become_observable(mag_runs):
    sim, est, paper_est, _ = mag_runs
    yaw_err = np.degrees(wrap_angle(est.euler[:, 2] - sim.euler[:, 2]))
    paper_err = np.degrees(wrap_angle(paper_est.euler[:, 2] - sim.euler[:, 2]))
    late = sim.t > 30
    assert np.sqrt(np.mean(yaw_err[late] ** 2)) < 0.5              # absolute heading, within a fraction of a deg
    assert abs(paper_err[-1]) > 10                                  # the paper's yaw drifts (b_r t) and starts at 0
    br = np.degrees(est.gyro_bias[-1, 2] - sim.gyro_bias[-1, 2])
    br_paper = np.degrees(paper_est.gyro_bias[-1, 2] - sim.gyro_bias[-1, 2])
    assert abs(br) < 0.3 * abs(br_paper)
    assert abs(br) < 3 * np.degrees(est.std[-1, 5])                 # consistent with its own sigma
    assert abs(yaw_err[-1]) < 3 * np.degrees(est.std[-1, 2])


def test_batch_mirrors_the_magnetometer_update(mag_runs):
    sim, est, _, s = mag_runs
    other = simulate(s, 7)
    b = run_ekf_batch([other.imu, sim.imu], s.ekf)
    np.testing.assert_allclose(b.euler[1], est.euler, atol=1e-9)
    np.testing.assert_allclose(b.P[1], est.P, atol=1e-12)
    np.testing.assert_allclose(b.innovation[1, 1:], est.innovation[1:], atol=1e-9)


def test_uncorrected_hard_iron_biases_the_heading():
    s = mag_scenario(duration=30.0, **{"sensor.mag_hard_iron_ut": (5.0, 0.0, 0.0)})
    sim = simulate(s, 1)
    est = run_ekf(sim.imu, s.ekf)
    err = np.degrees(wrap_angle(est.euler[-500:, 2] - sim.euler[-500:, 2])).mean()
    assert abs(err) > 3.0          # 5 uT across a 25 uT horizontal field: about 11 deg at this heading
