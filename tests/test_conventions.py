import numpy as np
import pytest

from shipekf.core import conventions as cv


@pytest.fixture
def angles():
    rng = np.random.default_rng(42)
    return np.column_stack([rng.uniform(-1.2, 1.2, 200), rng.uniform(-1.2, 1.2, 200),
                            rng.uniform(-np.pi, np.pi, 200)])


def test_matrix_round_trip(angles):
    np.testing.assert_allclose(cv.euler_from_matrix(cv.rotation_matrix(angles)), angles, atol=1e-12)


def test_matrix_is_rotation(angles):
    R = cv.rotation_matrix(angles)
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)


def test_quaternion_round_trip_and_matches_matrix(angles):
    q = cv.quat_from_euler(angles)
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-12)
    np.testing.assert_allclose(cv.euler_from_quat(q), angles, atol=1e-10)
    w, x, y, z = q.T
    R00 = 1 - 2 * (y * y + z * z)
    R10 = 2 * (x * y + w * z)
    R20 = 2 * (x * z - w * y)
    R = cv.rotation_matrix(angles)
    np.testing.assert_allclose(np.column_stack([R00, R10, R20]), R[:, :, 0], atol=1e-12)


def test_rates_round_trip(angles):
    rng = np.random.default_rng(0)
    omega = rng.normal(size=angles.shape)
    back = cv.body_rates_from_euler_rates(angles, cv.euler_rates_from_body(angles, omega))
    np.testing.assert_allclose(back, omega, atol=1e-10)


def test_rates_match_finite_difference_of_rotation():
    # R_dot = R [omega]x for body rates
    e = np.array([0.3, -0.2, 1.0])
    ed = np.array([0.05, -0.1, 0.2])
    h = 1e-6
    Rd = (cv.rotation_matrix(e + h * ed) - cv.rotation_matrix(e - h * ed)) / (2 * h)
    W = cv.rotation_matrix(e).T @ Rd
    omega = np.array([W[2, 1], W[0, 2], W[1, 0]])
    np.testing.assert_allclose(cv.body_rates_from_euler_rates(e, ed), omega, atol=1e-8)


def test_body_accel_matches_finite_difference():
    t = np.linspace(0, 10, 2001)
    e = np.column_stack([0.3 * np.sin(0.7 * t), 0.2 * np.cos(1.1 * t), 0.1 * np.sin(0.3 * t) + 0.5])
    ed = np.gradient(e, t, axis=0)
    edd = np.gradient(ed, t, axis=0)
    w = cv.body_rates_from_euler_rates(e, ed)
    wd = cv.body_accel_from_euler(e, ed, edd)
    np.testing.assert_allclose(wd[10:-10], np.gradient(w, t, axis=0)[10:-10], atol=1e-3)


def test_resting_level_sensor_reads_plus_g_on_z():
    f = cv.specific_force(np.zeros(3))
    np.testing.assert_allclose(f, [0.0, 0.0, cv.G], atol=1e-15)


def test_signs_of_angles():
    # positive roll: port side (+y) goes up
    assert (cv.rotation_matrix([0.1, 0, 0]) @ [0, 1, 0])[2] > 0
    # positive pitch: bow (+x) goes down
    assert (cv.rotation_matrix([0, 0.1, 0]) @ [1, 0, 0])[2] < 0
    # positive yaw: bow turns towards +y (port), counter-clockwise from above
    assert (cv.rotation_matrix([0, 0, 0.1]) @ [1, 0, 0])[1] > 0


def test_tilted_sensor_specific_force_gives_back_angles():
    e = np.array([0.2, -0.1, 0.7])
    f = cv.specific_force(e)
    assert np.arctan2(f[1], f[2]) == pytest.approx(0.2)
    assert np.arctan2(-f[0], np.hypot(f[1], f[2])) == pytest.approx(-0.1)


def test_wrap_angle():
    np.testing.assert_allclose(cv.wrap_angle(np.array([np.pi, -np.pi, 3 * np.pi / 2, 0.1])),
                               [-np.pi, -np.pi, -np.pi / 2, 0.1])
