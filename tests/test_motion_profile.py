"""The MEKF's hull switch: the hull test, and run_mekf's choice between its two models."""
from __future__ import annotations

import math

import numpy as np
import pytest

import shipekf as se
from shipekf.cli import model_note
from shipekf.core.conventions import quat_from_euler
from shipekf.filters.mekf import MekfConfig, hull_test_of, run_mekf
from shipekf.filters.motion_profile import hull_test
from shipekf.logs.broad import shipped_broad

DEG = math.pi / 180.0


def _quats(roll, pitch, n):
    return np.tile(quat_from_euler(np.array([roll, pitch, 0.3])), (n, 1))


def test_the_hull_test_reads_rest_rate_and_tilt():
    n = 400
    slow = np.tile([0.05, 0.02, 0.0], (n, 1))
    upright = _quats(5 * DEG, -3 * DEG, n)
    ok = hull_test(slow, upright, np.zeros(n, bool), 30 * DEG, 30 * DEG)
    assert ok.hull and ok.rest_fraction == 0.0 and ok.n_window == n
    assert ok.rate_p99 == pytest.approx(math.hypot(0.05, 0.02))
    # the tilt is the angle of the body z axis from the vertical: for roll r and pitch p, cos = cos r cos p
    assert ok.tilt_max == pytest.approx(math.acos(math.cos(5 * DEG) * math.cos(3 * DEG)))
    one_rest = np.zeros(n, bool)
    one_rest[7] = True
    assert not hull_test(slow, upright, one_rest, 30 * DEG, 30 * DEG).hull
    fast = slow.copy()
    fast[: n // 10] = [0.0, 0.0, 40 * DEG]          # 10 % of the samples above the limit: the 99th percentile is
    assert not hull_test(fast, upright, np.zeros(n, bool), 30 * DEG, 30 * DEG).hull
    tilted = upright.copy()
    tilted[-1] = quat_from_euler(np.array([0.0, 35 * DEG, 0.0]))      # in the second half: read
    assert not hull_test(slow, tilted, np.zeros(n, bool), 30 * DEG, 30 * DEG).hull
    early = upright.copy()
    early[0] = quat_from_euler(np.array([0.0, 35 * DEG, 0.0]))        # in the first half: not read
    assert hull_test(slow, early, np.zeros(n, bool), 30 * DEG, 30 * DEG).hull
    with pytest.raises(ValueError, match="non-empty window"):
        hull_test(slow[:0], upright[:0], np.zeros(0, bool), 30 * DEG, 30 * DEG)


def _hull(duration=60.0, seed=5):
    lever = (5.0, 2.0, -10.0)
    sc = se.Scenario.paper().at_beaufort(6).replace(
        fs=100.0, duration=duration, **{"ship.model": "rao", "sensor.accel_model": "rigid-body",
                                        "sensor.lever_arm": lever})
    return se.simulate(sc, seed), lever


def test_on_a_hull_the_default_is_the_general_model_then_the_hull_model_to_the_bit():
    sim, lever = _hull()
    imu = sim.imu
    est = run_mekf(imu, MekfConfig(lever_arm=lever))
    general = run_mekf(imu, MekfConfig(lever_arm=lever, hull_switch=False))
    hull = run_mekf(imu, MekfConfig.wave_model(lever_arm=lever))
    n = int(np.searchsorted(imu.t, imu.t[0] + MekfConfig().hull_window))
    assert est.profile == "hull" and est.switch_index == n and est.hull_test.hull
    assert general.profile == "general" and general.switch_index is None and general.hull_test is None
    assert hull.profile == "hull" and hull.switch_index is None
    np.testing.assert_array_equal(est.quat[:n], general.quat[:n])
    np.testing.assert_array_equal(est.P[:n], general.P[:n])
    np.testing.assert_array_equal(est.quat[n:], hull.quat[n:])
    np.testing.assert_array_equal(est.P[n:], hull.P[n:])
    np.testing.assert_array_equal(est.gyro_bias[n:], hull.gyro_bias[n:])
    for name in ("euler", "gyro_bias", "velocity", "rest", "std"):      # every per-sample field, both sides
        np.testing.assert_array_equal(getattr(est, name)[:n], getattr(general, name)[:n], err_msg=name)
        np.testing.assert_array_equal(getattr(est, name)[n:], getattr(hull, name)[n:], err_msg=name)
    assert np.isnan(est.innovation_cov[:n]).all()
    np.testing.assert_array_equal(est.innovation_cov[n:], hull.innovation_cov[n:])
    # the fields only the hull model has, or whose units differ, start at the switch
    assert np.isnan(est.displacement[:n]).all() and np.array_equal(est.displacement[n:], hull.displacement[n:])
    assert np.isnan(est.innovation[:n]).all()
    np.testing.assert_array_equal(est.innovation[n:], hull.innovation[n:])
    assert "hull model from t = 20.00 s" in model_note(est) and model_note(general) is None


def test_with_a_magnetometer_the_heading_fields_are_spliced_too():
    lever = (5.0, 2.0, -10.0)
    sc = se.Scenario.paper().at_beaufort(6).replace(
        fs=50.0, duration=60.0, **{"ship.model": "rao", "sensor.accel_model": "rigid-body", "sensor.lever_arm": lever,
                                   "sensor.mag_model": "earth"})
    imu = se.simulate(sc, 6).imu
    est = run_mekf(imu, MekfConfig(lever_arm=lever))
    general = run_mekf(imu, MekfConfig(lever_arm=lever, hull_switch=False))
    hull = run_mekf(imu, MekfConfig.wave_model(lever_arm=lever))
    n = est.switch_index
    assert est.profile == "hull" and n == 1000
    np.testing.assert_array_equal(est.mag_used, np.r_[general.mag_used[:n], hull.mag_used[n:]])
    np.testing.assert_array_equal(est.quat, np.r_[general.quat[:n], hull.quat[n:]])
    assert est.mag_used[n:].any()
    # the window's run is the record's, even when the reference field takes longer than the window
    late_ref = run_mekf(imu, MekfConfig(lever_arm=lever, mag_reference_s=30.0))
    np.testing.assert_array_equal(late_ref.quat[:n], run_mekf(imu, MekfConfig(lever_arm=lever, mag_reference_s=30.0,
                                                                               hull_switch=False)).quat[:n])


def test_a_record_that_spans_just_the_window_keeps_the_general_model():
    sim, lever = _hull(duration=30.0)
    cfg = MekfConfig(lever_arm=lever)
    exact = sim.imu.slice(0, 2001)                  # 0 to 20.00 s: no sample after the window
    assert exact.t[-1] - exact.t[0] == pytest.approx(cfg.hull_window)
    est = run_mekf(exact, cfg)
    assert est.profile == "general" and est.switch_index is None and est.hull_test is None
    assert run_mekf(sim.imu.slice(0, 2002), cfg).switch_index == 2000


def test_the_switch_is_causal_and_deterministic():
    sim, lever = _hull()
    cfg = MekfConfig(lever_arm=lever)
    full = run_mekf(sim.imu, cfg)
    for stop in (1500, 3000):                       # before and after the switch at sample 2000
        part = run_mekf(sim.imu.slice(0, stop), cfg)
        np.testing.assert_array_equal(full.quat[:stop], part.quat)
        np.testing.assert_array_equal(full.P[:stop], part.P)
    np.testing.assert_array_equal(run_mekf(sim.imu, cfg).quat, full.quat)


def test_hull_config_is_the_wave_model_with_this_configs_sensor_and_mounting():
    cfg = MekfConfig(lever_arm=(1.0, 2.0, 3.0), gyro_noise_density=1e-3, tilt_std=0.1, wave_residual_gain=2.0)
    assert cfg.hull_config() == MekfConfig.wave_model(lever_arm=(1.0, 2.0, 3.0), gyro_noise_density=1e-3,
                                                      tilt_std=0.1, wave_residual_gain=2.0)
    assert not cfg.hull_config().hull_switch and cfg.hull_switch
    assert not MekfConfig.displacement_model().hull_switch


def test_a_sensor_at_rest_keeps_the_general_model_and_a_short_record_is_not_tested():
    rng = np.random.default_rng(4)
    n = 3000
    t = np.arange(n) / 100.0
    imu = se.ImuData(t, 1e-4 * rng.standard_normal((n, 3)), np.tile([0.0, 0.0, 9.81], (n, 1))
                     + 1e-3 * rng.standard_normal((n, 3)))
    est = run_mekf(imu)
    assert est.profile == "general" and est.hull_test.rest_fraction > 0.5 and not est.hull_test.hull
    np.testing.assert_array_equal(est.quat, run_mekf(imu, MekfConfig(hull_switch=False)).quat)
    assert "general model throughout" in model_note(est)
    short = run_mekf(imu.slice(0, 1000))
    assert short.hull_test is None and short.profile == "general" and hull_test_of(imu.slice(0, 1000)) is None


def test_a_hand_held_trial_keeps_the_general_model_from_its_start_and_from_its_first_movement():
    rec = shipped_broad()["15_undisturbed_fast_translation_A"]
    imu = rec.imu.without_mag()
    est = run_mekf(imu)
    assert est.profile == "general" and est.hull_test.rest_fraction > 0.5
    np.testing.assert_array_equal(est.quat, run_mekf(imu, MekfConfig(hull_switch=False)).quat)
    moving = hull_test_of(imu.slice(int(np.argmax(rec.movement))))
    assert not moving.hull and moving.rate_p99 > 2 * MekfConfig().hull_rate_limit, math.degrees(moving.rate_p99)


@pytest.mark.parametrize("make, message", [
    (lambda: MekfConfig(zero_mean="displacement"), "hull_switch = True needs zero_mean = 'velocity'"),
    (lambda: MekfConfig(hull_window=0.0), r"mekf\.hull_window = 0"),
    (lambda: MekfConfig(hull_rate_limit=20.0), r"mekf\.hull_rate_limit = 20"),
    (lambda: MekfConfig(hull_tilt_limit=2.0), r"mekf\.hull_tilt_limit = 2"),
    (lambda: MekfConfig(hull_switch="yes"), r"mekf\.hull_switch = 'yes' must be True or False"),
    (lambda: MekfConfig(velocity_adapt=False), "hull_switch = True needs velocity_adapt = True"),
    (lambda: MekfConfig(rest_detect=False), "hull_switch = True needs rest_detect = True"),
    (lambda: MekfConfig(rest_time=15.0), r"hull_window = 20\.0 s must be at least twice rest_time = 15\.0"),
    (lambda: run_mekf(se.ImuData(np.arange(50) / 10.0, np.zeros((50, 3)), np.tile([0.0, 0.0, 9.81], (50, 1))),
                      MekfConfig(hull_window=0.05, rest_time=0.01, mag_reference_s=0.01)),
     r"mekf\.hull_window = 0\.05 s holds 1 sample"),
    (lambda: hull_test_of(se.ImuData(np.arange(5.0), np.zeros((5, 3)), np.zeros((5, 3))),
                          MekfConfig.wave_model()), "needs the general model"),
])
def test_bad_switch_settings_are_one_clear_value_error(make, message):
    with pytest.raises(ValueError, match=message) as info:
        make()
    assert "\n" not in str(info.value)
