"""The MEKF's hull switch (shipekf.filters.mekf.switch): the hull test, and run_mekf's choice between its two models."""
from __future__ import annotations

import math

import numpy as np
import pytest

import shipekf as se
from shipekf.cli import model_note
from shipekf.core.conventions import quat_from_euler
from shipekf.filters.mekf import DESIGN, MekfConfig, hull_test_of, run_mekf
from shipekf.filters.mekf.switch import hull_test, settle_index, tilt_agreement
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
    general = run_mekf(imu, MekfConfig(lever_arm=lever, model="general"))
    hull = run_mekf(imu, MekfConfig(model="hull", lever_arm=lever))
    n = int(np.searchsorted(imu.t, imu.t[0] + DESIGN.hull_window))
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
    general = run_mekf(imu, MekfConfig(lever_arm=lever, model="general"))
    hull = run_mekf(imu, MekfConfig(model="hull", lever_arm=lever))
    n = est.switch_index
    assert est.profile == "hull" and n == settle_index(tilt_agreement(hull.quat, general.quat, hull.error_cov[:, :2, :2]),
                                                       imu.t, 1000, DESIGN.hull_settle, DESIGN.hull_settle_level)
    np.testing.assert_array_equal(est.mag_used, np.r_[general.mag_used[:n], hull.mag_used[n:]])
    np.testing.assert_array_equal(est.quat, np.r_[general.quat[:n], hull.quat[n:]])
    assert est.mag_used[n:].any()
    # the window's run is the record's, even when the reference field takes longer than the window
    late = DESIGN.replace(mag_reference_s=30.0)
    late_ref = run_mekf(imu, MekfConfig(lever_arm=lever, design=late))
    np.testing.assert_array_equal(late_ref.quat[:n], run_mekf(imu, MekfConfig(lever_arm=lever, design=late,
                                                                               model="general")).quat[:n])


def test_a_record_that_spans_just_the_window_keeps_the_general_model():
    sim, lever = _hull(duration=30.0)
    cfg = MekfConfig(lever_arm=lever)
    exact = sim.imu.slice(0, 2001)                  # 0 to 20.00 s: no sample after the window
    assert exact.t[-1] - exact.t[0] == pytest.approx(DESIGN.hull_window)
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


def test_the_model_the_switch_switches_to_is_model_hull_with_the_same_settings():
    """The hull model's part of the default's output is MekfConfig(model="hull") with the user's
    own settings: nothing of the config is overridden (the hull model's constants are the design's)."""
    sim, lever = _hull()
    cfg = MekfConfig(lever_arm=lever, gyro_noise_density=2e-4, wave_residual_gain=2.0)
    est = run_mekf(sim.imu, cfg)
    hull = run_mekf(sim.imu, cfg.replace(model="hull"))
    n = est.switch_index
    assert n is not None and est.profile == "hull"
    np.testing.assert_array_equal(est.quat[n:], hull.quat[n:])
    other = run_mekf(sim.imu, cfg.replace(model="hull", wave_residual_gain=1.0))
    assert not np.array_equal(other.quat[n:], hull.quat[n:])       # the user's gain is the one used


def test_a_sensor_at_rest_keeps_the_general_model_and_a_short_record_is_not_tested():
    rng = np.random.default_rng(4)
    n = 3000
    t = np.arange(n) / 100.0
    imu = se.ImuData(t, 1e-4 * rng.standard_normal((n, 3)), np.tile([0.0, 0.0, 9.81], (n, 1))
                     + 1e-3 * rng.standard_normal((n, 3)))
    est = run_mekf(imu)
    assert est.profile == "general" and est.hull_test.rest_fraction > 0.5 and not est.hull_test.hull
    np.testing.assert_array_equal(est.quat, run_mekf(imu, MekfConfig(model="general")).quat)
    assert "general model throughout" in model_note(est)
    short = run_mekf(imu.slice(0, 1000))
    assert short.hull_test is None and short.profile == "general" and hull_test_of(imu.slice(0, 1000)) is None


def test_a_hand_held_trial_keeps_the_general_model_from_its_start_and_from_its_first_movement():
    rec = shipped_broad()["15_undisturbed_fast_translation_A"]
    imu = rec.imu.without_mag()
    est = run_mekf(imu)
    assert est.profile == "general" and est.hull_test.rest_fraction > 0.5
    np.testing.assert_array_equal(est.quat, run_mekf(imu, MekfConfig(model="general")).quat)
    moving = hull_test_of(imu.slice(int(np.argmax(rec.movement))))
    assert not moving.hull and moving.rate_p99 > 2 * DESIGN.hull_rate_limit, math.degrees(moving.rate_p99)


def test_tilt_agreement_is_the_tilt_difference_in_units_of_the_first_covariance():
    n = 3
    qb = _quats(0.0, 0.0, n)
    qa = np.array([quat_from_euler(np.array([e, 0.0, 0.3])) for e in (0.0, 0.01, -0.02)])
    sig = 0.005
    P = np.tile(np.diag([sig**2, (2 * sig)**2]), (n, 1, 1))
    got = tilt_agreement(qa, qb, P)
    # a roll at yaw 0.3: the earth-frame error is the roll turned by the yaw, (e cos y, e sin y)
    e = np.array([0.0, 0.01, -0.02])
    want = ((e * math.cos(0.3) / sig) ** 2 + (e * math.sin(0.3) / (2 * sig)) ** 2) / 2
    np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose(tilt_agreement(qa, qa, P), 0.0, atol=1e-20)
    np.testing.assert_allclose(tilt_agreement(-qa, qb, P), want, rtol=1e-6, atol=1e-12)   # q and -q: one attitude
    # a full covariance: the quadratic form with its inverse
    rng = np.random.default_rng(3)
    M = rng.normal(size=(n, 2, 2)) * sig
    Pf = M @ M.transpose(0, 2, 1) + np.eye(2) * sig**2
    d = np.stack([e * math.cos(0.3), e * math.sin(0.3)], axis=1)
    want_full = np.einsum("ni,nij,nj->n", d, np.linalg.inv(Pf), d) / 2
    np.testing.assert_allclose(tilt_agreement(qa, qb, Pf), want_full, rtol=1e-6, atol=1e-12)
    with pytest.raises(ValueError, match="tilt_agreement needs"):
        tilt_agreement(qa, qb[:2], P)


def test_settle_index_is_the_first_sample_after_hold_seconds_of_agreement():
    t = np.arange(10.0)
    a = np.array([0, 0, 5, 0, 0, 0, 0, 5, 0, 0.0])
    assert settle_index(a, t, 1, 0.0, 2.0) == 1            # sample 0 agrees: the switch may take sample 1
    assert settle_index(a, t, 1, 2.0, 2.0) == 6            # samples 3-5 span 2 s
    assert settle_index(a, t, 5, 3.0, 2.0) == 7            # samples 3-6, begun before start
    assert settle_index(a, t, 8, 3.0, 2.0) is None         # samples 8-9 span 1 s only
    assert settle_index(a, t, 10, 0.0, 2.0) == 10          # one past the last sample
    assert settle_index(np.where(a > 0, np.nan, 0.0), t, 1, 2.0, 2.0) == 6      # a NaN does not agree
    assert settle_index(a, t, 1, 2.0, 5.0) == 3
    with pytest.raises(ValueError, match="settle_index needs"):
        settle_index(a, t, 0, 1.0, 2.0)


def _beam_sea(seed, duration=90.0):
    from shipekf.study import realmotion as rm

    case = rm.HULL_CASES[5]                         # Beaufort 9, beam sea: the hull model settles late
    return se.simulate(rm.hull_scenario(case, duration=duration, fs=50.0), seed).imu, case.lever_arm


@pytest.mark.parametrize("seed", [6, 1])
def test_the_switch_waits_until_the_two_models_tilts_have_agreed(seed):
    imu, lever = _beam_sea(seed)
    cfg = MekfConfig(lever_arm=lever)
    est = run_mekf(imu, cfg)
    general = run_mekf(imu, cfg.replace(model="general"))
    hull = run_mekf(imu, MekfConfig(model="hull", lever_arm=lever))
    n_w = int(np.searchsorted(imu.t, imu.t[0] + DESIGN.hull_window))
    k = est.switch_index
    assert est.profile == "hull" and k > n_w + 5 * imu.fs      # later than the window, past a longer head
    # before: the general model (its runs over longer heads are the record's run), after: the hull model
    for name in ("quat", "P", "gyro_bias", "velocity", "rest"):
        np.testing.assert_array_equal(getattr(est, name)[:k], getattr(general, name)[:k], err_msg=name)
        np.testing.assert_array_equal(getattr(est, name)[k:], getattr(hull, name)[k:], err_msg=name)
    agree = tilt_agreement(hull.quat, general.quat, hull.error_cov[:, :2, :2])
    held = imu.t[k - 1] - imu.t[: k][agree[:k] > DESIGN.hull_settle_level].max()
    assert agree[k - 1] <= DESIGN.hull_settle_level and DESIGN.hull_settle <= held < DESIGN.hull_settle + 1.5 / imu.fs
    assert settle_index(agree, imu.t, n_w, DESIGN.hull_settle, DESIGN.hull_settle_level) == k
    # the step at the switch is bounded by the agreement, not by the hull model's error at 20 s
    step = np.abs(est.euler[k, :2] - est.euler[k - 1, :2]).max()
    step_at_window = np.abs(hull.euler[n_w, :2] - general.euler[n_w - 1, :2]).max()
    assert step < step_at_window
    now = run_mekf(imu, cfg.replace(design=DESIGN.replace(hull_settle=None)))
    assert now.switch_index == n_w
    np.testing.assert_array_equal(now.quat[n_w:], hull.quat[n_w:])
    assert f"hull model from t = {imu.t[k]:.2f} s" in model_note(est)
    assert f"hull model from t = {imu.t[n_w]:.2f} s" in model_note(now)
    assert run_mekf(imu.slice(0, k), cfg).switch_index is None     # a record that ends at the switch: not yet
    part = run_mekf(imu.slice(0, k + 10), cfg)              # causal: a record cut after the switch switches there
    assert part.switch_index == k
    np.testing.assert_array_equal(part.quat, est.quat[: k + 10])


def test_a_record_on_which_the_models_never_agree_keeps_the_general_model():
    imu, lever = _beam_sea(2)
    cfg = MekfConfig(lever_arm=lever)
    est = run_mekf(imu, cfg)
    assert est.profile == "general" and est.switch_index is None and est.hull_test.hull
    np.testing.assert_array_equal(est.quat, run_mekf(imu, cfg.replace(model="general")).quat)
    assert "had not agreed" in model_note(est)
    assert run_mekf(imu, cfg.replace(design=DESIGN.replace(hull_settle=0.0))).switch_index is not None


@pytest.mark.parametrize("make, message", [
    (lambda: MekfConfig(zero_mean="displacement"), r"mekf\.zero_mean is fixed by the model now: model='hull'"),
    (lambda: MekfConfig(hull_switch="yes"), r"mekf\.hull_switch was replaced by model: model='auto'"),
    (lambda: MekfConfig(hull_window=0.0), r"mekf\.hull_window is a design constant now.*DESIGN\.replace\(hull_window"),
    (lambda: MekfConfig(model="sometimes"), r"mekf\.model = 'sometimes' must be one of auto, general, hull"),
    (lambda: DESIGN.replace(hull_window=0.0), r"mekf\.design\.hull_window = 0"),
    (lambda: DESIGN.replace(hull_rate_limit=20.0), r"mekf\.design\.hull_rate_limit = 20"),
    (lambda: DESIGN.replace(hull_tilt_limit=2.0), r"mekf\.design\.hull_tilt_limit = 2"),
    (lambda: DESIGN.replace(hull_settle=-1.0), r"mekf\.design\.hull_settle = -1"),
    (lambda: DESIGN.replace(hull_settle=1e4 + 1), r"mekf\.design\.hull_settle = 10001"),
    (lambda: DESIGN.replace(hull_settle="5"), r"mekf\.design\.hull_settle = '5'"),
    (lambda: DESIGN.replace(hull_settle=True), r"mekf\.design\.hull_settle = True"),
    (lambda: DESIGN.replace(hull_settle=float("nan")), r"mekf\.design\.hull_settle = nan"),
    (lambda: DESIGN.replace(velocity_adapt="yes"), r"mekf\.design\.velocity_adapt = 'yes' must be True or False"),
    (lambda: DESIGN.replace(hull_bias_columns="mean"), r"mekf\.design\.hull_bias_columns = 'mean' must be one of"),
    (lambda: DESIGN.replace(switch_time=3.0), r"MekfDesign has no constant switch_time"),
    (lambda: MekfConfig(design=DESIGN.replace(velocity_adapt=False)), "model = 'auto' needs design.velocity_adapt"),
    (lambda: MekfConfig(model="hull", design=DESIGN.replace(velocity_adapt=False)),
     "model = 'hull' needs design.velocity_adapt"),
    (lambda: MekfConfig(design=DESIGN.replace(rest_detect=False)), "model = 'auto' needs design.rest_detect = True"),
    (lambda: MekfConfig(design=DESIGN.replace(rest_time=15.0)),
     r"hull_window = 20\.0 s must be at least twice rest_time = 15\.0"),
    (lambda: MekfConfig(design={"rest_time": 3.0}), "mekf.design must be a MekfDesign"),
    (lambda: run_mekf(se.ImuData(np.arange(50) / 10.0, np.zeros((50, 3)), np.tile([0.0, 0.0, 9.81], (50, 1))),
                      MekfConfig(design=DESIGN.replace(hull_window=0.05, rest_time=0.01, mag_reference_s=0.01))),
     r"mekf\.design\.hull_window = 0\.05 s holds 1 sample"),
])
def test_bad_switch_settings_are_one_clear_value_error(make, message):
    with pytest.raises(ValueError, match=message) as info:
        make()
    assert "\n" not in str(info.value)


def test_hull_test_of_reads_the_general_model_whatever_the_model():
    sim, lever = _hull(duration=30.0)
    for model in ("hull", "general"):
        assert hull_test_of(sim.imu, MekfConfig(lever_arm=lever, model=model)) == hull_test_of(
            sim.imu, MekfConfig(lever_arm=lever))
