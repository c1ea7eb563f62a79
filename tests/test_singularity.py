"""Pitch near +-90 deg: detection, warning, flags, a finite state (ekf and batch alike)."""
import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from shipekf import Estimate, ImuData, Scenario, run_ekf, simulate
from shipekf.core.conventions import G, euler_from_matrix, quat_from_euler, rotation_matrix
from shipekf.filters.batch import ekf_batch_metrics, run_ekf_batch
from shipekf.filters.ekf import SINGULAR_COS, canonicalize, desingularize
from shipekf.filters.kinematics import jacobian
from shipekf.logs.broad import read_broad
from shipekf.study.scores import broad_scores, inclination_error

TRIAL_02 = Path(__file__).resolve().parent.parent / "data" / "broad" / "02_undisturbed_slow_rotation_B.npz"
DEG = math.pi / 180


def test_desingularize_moves_only_the_evaluation_pitch():
    x = np.array([[0.1, 0.3, 0.2, 0, 0, 0], [0.1, 89.0 * DEG, 0.2, 0, 0, 0], [0.1, -91.0 * DEG, 0, 0, 0, 0]])
    xe, flagged = desingularize(x)
    assert flagged.tolist() == [False, True, True]
    np.testing.assert_array_equal(xe[0], x[0])
    np.testing.assert_allclose(np.abs(np.cos(xe[1:, 1])), SINGULAR_COS)
    assert xe[1, 1] == pytest.approx(85.0 * DEG) and xe[2, 1] == pytest.approx(-95.0 * DEG)
    same, f = desingularize(x[0])
    assert same is not None and not f


def test_canonicalize_keeps_the_attitude_and_maps_p():
    x = np.array([0.3, 110.0 * DEG, -2.5, 0.01, 0.02, 0.03])
    P = np.arange(36.0).reshape(6, 6)
    P = P + P.T
    xc, Pc = canonicalize(x, P)
    assert abs(xc[1]) <= math.pi / 2 and xc[1] == pytest.approx(70.0 * DEG)
    np.testing.assert_allclose(rotation_matrix(xc[:3]), rotation_matrix(x[:3]), atol=1e-12)
    J = np.diag([1, -1, 1, 1, 1, 1.0])
    np.testing.assert_allclose(Pc, J @ P @ J)
    np.testing.assert_array_equal(xc[3:], x[3:])
    y, Q = canonicalize(np.array([0.1, 0.2, 0.3, 0, 0, 0]), P)
    assert Q is P


def _through_90(fs=100.0, seed=0):
    """Pitch from 0 up through 90 deg to 120 deg and back, with a little roll rate; noisy IMU."""
    n = int(30 * fs)
    t = np.arange(n) / fs
    q = np.where(t < 5, 0.0, np.where(t < 15, 12.0, np.where(t < 25, -12.0, 0.0))) * DEG
    omega = np.column_stack([0.5 * DEG * np.sin(2 * np.pi * 0.2 * t), q, np.zeros(n)])
    R = np.empty((n, 3, 3))
    R[0] = np.eye(3)
    for k in range(1, n):
        R[k] = R[k - 1] @ Rotation.from_rotvec(omega[k - 1] / fs).as_matrix()
    rng = np.random.default_rng(seed)
    acc = np.einsum("nji,j->ni", R, [0.0, 0.0, G]) + rng.normal(0, 0.01, (n, 3))
    gyr = omega + rng.normal(0, 1e-3, (n, 3))
    return ImuData(t, gyr, acc), euler_from_matrix(R)


@pytest.fixture(scope="module")
def through_90():
    imu, truth = _through_90()
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        est = run_ekf(imu)
    return imu, truth, est, [x for x in w if issubclass(x.category, UserWarning)]


def test_pass_through_90_deg_warns_once_flags_and_stays_finite(through_90):
    imu, truth, est, warns = through_90
    assert len(warns) == 1
    msg = str(warns[0].message)
    assert "singularity" in msg and "samples 12" in msg and "Estimate.singular" in msg
    assert np.isfinite(est.euler).all() and np.isfinite(est.P).all() and np.isfinite(est.innovation[1:]).all()
    assert est.singular.dtype == bool and est.singular.shape == (len(imu),)
    near = np.abs(truth[:, 1]) > 88 * DEG
    assert near.any() and est.singular[near].mean() > 0.9           # the samples near 90 deg are flagged
    assert not est.singular[np.abs(truth[:, 1]) < 70 * DEG].any()
    assert np.all(np.abs(est.euler[:, 1]) <= math.pi / 2)            # canonical pitch


def test_pass_through_90_deg_keeps_the_tilt(through_90):
    imu, truth, est, _ = through_90
    inc = np.degrees(inclination_error(quat_from_euler(est.euler), quat_from_euler(truth)))
    assert inc.max() < 3.0 and inc[-200:].max() < 1.0


def test_batch_handles_the_singularity_identically(through_90):
    imu, truth, est, _ = through_90
    with pytest.warns(UserWarning, match="run_ekf_batch: 1 of 2 runs"):
        b = run_ekf_batch([simulate(Scenario.paper().replace(duration=30.0, fs=100.0), 0).imu, imu])
    np.testing.assert_allclose(b.euler[1], est.euler, atol=1e-9)
    np.testing.assert_array_equal(b.singular[1], est.singular)
    assert not b.singular[0].any()
    with pytest.warns(UserWarning, match="ekf_batch_metrics"):
        m = ekf_batch_metrics([imu], truth[None], np.zeros((1, len(imu), 3)))
    assert m.n_singular[0] == est.singular.sum() and np.isfinite(m.rmse).all()


def test_ship_runs_are_never_flagged():
    sim = simulate(Scenario.paper(), 0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        est = run_ekf(sim.imu, sim.scenario.ekf)
    assert est.singular is not None and not est.singular.any()


def test_non_finite_state_raises_instead_of_returning_nan():
    imu, _ = _through_90()
    imu = imu.slice(0, 200)

    def bad_jacobian(x, u):
        F = jacobian(x, u)
        return F * np.nan if x[1] > -1 else F

    with pytest.raises(ValueError, match="non-finite at sample 1"):
        run_ekf(imu, jacobian=bad_jacobian)


def test_estimate_singular_field():
    t = np.arange(4.0)
    e = Estimate(t=t, euler=np.zeros((4, 3)), gyro_bias=np.zeros((4, 3)))
    assert e.singular is None
    with pytest.raises(ValueError, match="Estimate.singular"):
        Estimate(t=t, euler=np.zeros((4, 3)), gyro_bias=np.zeros((4, 3)), singular=np.zeros(3, bool))
    b = Estimate(t=t, euler=np.zeros((2, 4, 3)), gyro_bias=np.zeros((2, 4, 3)),
                 singular=np.array([[0, 1, 0, 0], [0, 0, 0, 0]], bool))
    assert b[0].singular.tolist() == [False, True, False, False]


def test_broad_trial_02_passes_near_90_deg():
    rec = read_broad(TRIAL_02)
    s = slice(27000, 36000)                   # the passage near pitch +-90 deg (t = 94-126 s)
    imu = rec.imu.slice(s.start, s.stop)
    with pytest.warns(UserWarning, match="singularity") as w:
        est = run_ekf(imu)
    assert len([x for x in w if "singularity" in str(x.message)]) == 1
    assert np.isfinite(est.euler).all() and np.isfinite(est.P).all()
    assert 50 < est.singular.sum() < 1000
    ref = rec.quat_ref[s]
    pitch_ref = np.degrees(np.abs(np.arcsin(np.clip(2 * (ref[:, 0] * ref[:, 2] - ref[:, 3] * ref[:, 1]), -1, 1))))
    assert np.nanmax(pitch_ref) > 87.0
    from shipekf.logs.broad import Recording
    sub = Recording(imu=imu, quat_ref=ref, movement=rec.movement[s], fs=rec.fs)
    assert broad_scores(est, sub)["inclination"] < 6 * DEG
