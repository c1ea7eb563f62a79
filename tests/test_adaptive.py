"""Adaptive accelerometer noise (EkfConfig.adaptive_r): the rule, ekf/batch agreement, its effect."""
import numpy as np
import pytest

from shipekf import EkfConfig, Scenario, run_ekf, simulate
from shipekf.core.conventions import G
from shipekf.filters.batch import ekf_batch_metrics, run_ekf_batch
from shipekf.filters.ekf import adaptive_r_scale

RIGID = {"ship.model": "rao", "sensor.accel_model": "rigid-body", "sensor.lever_arm": (0.0, 0.0, 10.0)}


def test_scale_is_one_at_g_and_follows_the_rule():
    f = np.array([[0.0, 0.0, G], [0.0, 0.0, 1.1 * G], [0.3 * G, 0.0, 0.0]])
    np.testing.assert_allclose(adaptive_r_scale(f, 100.0), [1.0, 1.0 + 100 * 0.01, 1.0 + 100 * 0.49])


def test_smoothed_scale_is_a_causal_average():
    n, fs = 5000, 100.0
    d = np.where(np.arange(n) % 2 == 0, 1.1, 0.9) * G            # |f| alternating +-10 %
    f = np.column_stack([np.zeros(n), np.zeros(n), d])
    s = adaptive_r_scale(f, 1000.0, tau=2.0, fs=fs)
    assert s[-1] == pytest.approx(1.0 + 1000 * 0.01, rel=1e-3)  # the mean of d^2, not its samples
    step = np.concatenate([np.full(100, G), np.full(n - 100, 1.2 * G)])
    s = adaptive_r_scale(np.column_stack([np.zeros(n), np.zeros(n), step]), 1.0, tau=1.0, fs=fs)
    assert s[99] == 1.0 and s[100] < s[300] < s[-1]             # starts at the first value, no look-ahead
    with pytest.raises(ValueError, match="fs"):
        adaptive_r_scale(f, 1.0, tau=1.0)


@pytest.mark.parametrize("kw, field", [({"adaptive_r": -1.0}, "ekf.adaptive_r"),
                                       ({"adaptive_r_tau": -0.5}, "ekf.adaptive_r_tau"),
                                       ({"adaptive_r": float("nan")}, "ekf.adaptive_r")])
def test_bad_adaptive_values(kw, field):
    with pytest.raises(ValueError, match=field):
        EkfConfig(**kw)


def test_off_by_default_and_bit_identical_when_off():
    assert EkfConfig().adaptive_r == 0.0
    sim = simulate(Scenario.paper().replace(duration=20.0), 0)
    a = run_ekf(sim.imu, sim.scenario.ekf)
    b = run_ekf(sim.imu, sim.scenario.ekf.replace(adaptive_r_tau=17.0))   # tau alone changes nothing
    np.testing.assert_array_equal(a.euler, b.euler)


@pytest.mark.parametrize("tau", [0.0, 5.0])
def test_batch_mirrors_the_adaptive_update(tau):
    s = Scenario.paper().replace(duration=30.0, **RIGID)
    sims = [simulate(s, k) for k in (0, 1)]
    cfg = s.ekf.replace(adaptive_r=1e4, adaptive_r_tau=tau)
    b = run_ekf_batch([x.imu for x in sims], cfg)
    e = run_ekf(sims[1].imu, cfg)
    np.testing.assert_allclose(b.euler[1], e.euler, atol=1e-10)
    np.testing.assert_allclose(b.innovation_cov[1], e.innovation_cov, rtol=1e-10)
    assert e.innovation_cov[1:, 0, 0].max() > cfg.r_std[0] ** 2 * 2             # R was inflated


def test_batch_rejects_smoothing_over_mixed_rates():
    a = simulate(Scenario.paper().replace(duration=5.0), 0).imu
    b = simulate(Scenario.paper().replace(duration=2.5, fs=100.0), 0).imu
    with pytest.raises(ValueError, match="one sampling rate"):
        run_ekf_batch([a, b], EkfConfig(adaptive_r=10.0))


@pytest.fixture(scope="module")
def rigid_metrics():
    s = Scenario.paper().replace(**RIGID)
    sims = [simulate(s, k) for k in range(3)]
    args = ([x.imu for x in sims], np.stack([x.euler for x in sims]), np.stack([x.gyro_bias for x in sims]))
    return {c: ekf_batch_metrics(*args, s.ekf.replace(adaptive_r=c)) for c in (0.0, 1e4)}


def test_smoothed_adaptive_r_helps_under_ship_accelerations(rigid_metrics):
    m = rigid_metrics
    base, adapt = m[0.0], m[1e4]
    assert base.rmse[:, 0].mean() > 0.5 * np.pi / 180           # the rigid-body accelerations hurt
    assert adapt.rmse[:, 0].mean() < 0.85 * base.rmse[:, 0].mean()
    assert adapt.rmse[:, 1].mean() < base.rmse[:, 1].mean()
    # the fixed R is overconfident for these errors (NEES above its 2 dof); the inflated one is not
    assert base.nees_att.mean() > 2.0 and adapt.nees_att.mean() < base.nees_att.mean()


def test_gravity_only_accelerometer_is_left_alone():
    s = Scenario.paper().replace(duration=45.0)
    sims = [simulate(s, k) for k in range(2)]
    args = ([x.imu for x in sims], np.stack([x.euler for x in sims]), np.stack([x.gyro_bias for x in sims]))
    a = ekf_batch_metrics(*args, s.ekf)
    b = ekf_batch_metrics(*args, s.ekf.replace(adaptive_r=1e4))
    np.testing.assert_allclose(a.rmse, b.rmse, rtol=1e-3)      # |f| = g: the factor stays about 1
