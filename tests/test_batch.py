"""The batched EKF (shipekf.batch) against the filterpy loop (shipekf.run_ekf), run by run."""
import numpy as np
import pytest

from shipekf import ImuData, Scenario, run_ekf, simulate
from shipekf.batch import ekf_batch_metrics, run_ekf_batch
from shipekf.conventions import wrap_angle
from shipekf.metrics import rmse

DURATION = 12.0
SEEDS = (0, 1, 2)


def _sims(beaufort, seeds=SEEDS, duration=DURATION):
    sc = Scenario.from_beaufort(beaufort).replace(duration=duration)
    return sc, [simulate(sc, s) for s in seeds]


def _jittered(imu: ImuData, seed: int) -> ImuData:
    """The same readings on non-uniform times (each run its own jitter)."""
    rng = np.random.default_rng(seed)
    dt = np.diff(imu.t) * rng.uniform(0.7, 1.3, size=len(imu) - 1)
    return ImuData(np.concatenate([[imu.t[0]], imu.t[0] + np.cumsum(dt)]), imu.gyro, imu.accel)


@pytest.mark.parametrize("beaufort", [3, 8])
@pytest.mark.parametrize("yaw_source", ["gyro-integrated", "none"])
def test_batch_agrees_with_filterpy_on_every_run(beaufort, yaw_source):
    sc, sims = _sims(beaufort)
    cfg = sc.ekf.replace(yaw_source=yaw_source)
    est = run_ekf_batch([s.imu for s in sims], cfg)
    for i, sim in enumerate(sims):
        ref = run_ekf(sim.imu, cfg)
        np.testing.assert_allclose(est.euler[i], ref.euler, rtol=0, atol=1e-9)
        np.testing.assert_allclose(est.gyro_bias[i], ref.gyro_bias, rtol=0, atol=1e-9)
        np.testing.assert_allclose(est.P[i], ref.P, rtol=0, atol=1e-12)
        np.testing.assert_allclose(est.innovation[i, 1:], ref.innovation[1:], rtol=0, atol=1e-9)
        np.testing.assert_allclose(est.innovation_cov[i], ref.innovation_cov, rtol=0, atol=1e-12)


@pytest.mark.parametrize("yaw_source", ["gyro-integrated", "none"])
def test_batch_agrees_on_non_uniform_times_per_run(yaw_source):
    sc, sims = _sims(6)
    imus = [_jittered(s.imu, 100 + i) for i, s in enumerate(sims)]
    assert not any(i.is_uniform for i in imus)
    assert not np.allclose(imus[0].t, imus[1].t)
    cfg = sc.ekf.replace(yaw_source=yaw_source)
    est = run_ekf_batch(imus, cfg, store="std")
    for i, imu in enumerate(imus):
        ref = run_ekf(imu, cfg)
        np.testing.assert_allclose(est.euler[i], ref.euler, rtol=0, atol=1e-9)
        np.testing.assert_allclose(est.std_[i], ref.std, rtol=0, atol=1e-9)


def test_batch_metrics_rmse_equals_rmse_of_run_ekf():
    sc, sims = _sims(6)
    bm = ekf_batch_metrics([s.imu for s in sims], np.stack([s.euler for s in sims]),
                           np.stack([s.gyro_bias for s in sims]), sc.ekf)
    for i, sim in enumerate(sims):
        ref = run_ekf(sim.imu, sc.ekf)
        np.testing.assert_allclose(bm.rmse[i], rmse(ref.euler, sim.euler), rtol=1e-9, atol=1e-12)
        bias = np.sqrt(np.mean((ref.gyro_bias - sim.gyro_bias) ** 2, axis=0))
        np.testing.assert_allclose(bm.bias_rmse[i], bias, rtol=1e-9, atol=1e-15)


def test_batch_metrics_nees_nis_equal_a_direct_computation():
    sc, sims = _sims(7, seeds=(4, 5), duration=6.0)
    cfg = sc.ekf
    te, tb = np.stack([s.euler for s in sims]), np.stack([s.gyro_bias for s in sims])
    bm = ekf_batch_metrics([s.imu for s in sims], te, tb, cfg)
    n = len(sims[0].t)
    nees_t, att_t, nis_t = np.zeros(n), np.zeros(n), np.zeros(n)
    for i, sim in enumerate(sims):
        ref = run_ekf(sim.imu, cfg)
        e = np.concatenate([ref.euler - sim.euler, ref.gyro_bias - sim.gyro_bias], axis=1)
        e[:, 2] = wrap_angle(e[:, 2])
        nees = np.array([e[k] @ np.linalg.inv(ref.P[k]) @ e[k] for k in range(n)])
        att = np.array([e[k, :2] @ np.linalg.inv(ref.P[k, :2, :2]) @ e[k, :2] for k in range(n)])
        y, S = ref.innovation, ref.innovation_cov
        nis = np.array([0.0] + [y[k] @ np.linalg.inv(S[k]) @ y[k] for k in range(1, n)])
        np.testing.assert_allclose(bm.nees[i], nees.mean(), rtol=1e-7)
        np.testing.assert_allclose(bm.nees_att[i], att.mean(), rtol=1e-7)
        np.testing.assert_allclose(bm.nis[i], nis[1:].mean(), rtol=1e-7)
        nees_t += nees
        att_t += att
        nis_t += nis
    np.testing.assert_allclose(bm.nees_sum_t, nees_t, rtol=1e-7)
    np.testing.assert_allclose(bm.nees_att_sum_t, att_t, rtol=1e-7)
    np.testing.assert_allclose(bm.nis_sum_t, nis_t, rtol=1e-7, atol=1e-12)
    assert bm.nis_sum_t[0] == 0.0
    assert bm.m == 3
