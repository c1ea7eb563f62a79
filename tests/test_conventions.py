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


# ------------------------------------------------ compass heading and NED / SNAME attitude
# The fixed frame changes written out from the axis names, independently of the module:
# NED rows (North, East, Down) in ENU coordinates; SNAME body rows (forward, starboard, down)
# in the book's body coordinates (forward, port, up).
EAST, NORTH, UP = np.eye(3)
T_E = np.array([NORTH, EAST, -UP])
FORWARD, PORT, BODY_UP = np.eye(3)
T_B = np.array([FORWARD, -PORT, -BODY_UP])


@pytest.fixture
def wide_angles():
    """Roll and yaw over the whole circle, pitch up to just short of +-90 deg, and the edges."""
    rng = np.random.default_rng(7)
    n = 500
    e = np.column_stack([rng.uniform(-np.pi, np.pi, n), rng.uniform(-1.55, 1.55, n),
                         rng.uniform(-np.pi, np.pi, n)])
    edges = np.array([[0.0, 0.0, -np.pi], [0.0, 0.0, np.pi / 2], [0.0, 0.0, np.pi / 2 + 1e-15],
                      [0.0, 0.0, 0.0], [0.3, -0.2, np.pi - 1e-12]])
    return np.vstack([e, edges])


def test_module_axis_changes_are_the_named_swaps():
    np.testing.assert_array_equal(cv.NED_FROM_ENU, T_E)
    np.testing.assert_array_equal(cv.SNAME_FROM_BODY, T_B)
    for T in (T_E, T_B):
        assert np.linalg.det(T) == pytest.approx(1.0)   # proper rotations: the frames stay right-handed
        np.testing.assert_array_equal(T @ T, np.eye(3))


@pytest.mark.parametrize("yaw_deg, heading_deg", [(0, 90), (90, 0), (180, 270), (-90, 180), (-180, 270),
                                                  (45, 45), (135, 315), (450, 0)])
def test_compass_heading_known_cases(yaw_deg, heading_deg):
    h = cv.compass_heading(np.radians(yaw_deg))
    assert isinstance(h, float)
    assert h == pytest.approx(np.radians(heading_deg), abs=1e-12)


def test_compass_heading_is_the_bows_bearing(wide_angles):
    # the bow's horizontal direction in ENU, as a bearing clockwise from North
    bow = cv.rotation_matrix(wide_angles)[:, :, 0]
    bearing = np.mod(np.arctan2(bow[:, 0], bow[:, 1]), 2 * np.pi)
    h = cv.compass_heading(wide_angles[:, 2])
    d = np.angle(np.exp(1j * (h - bearing)))
    np.testing.assert_allclose(d, 0.0, atol=1e-9)


def test_compass_heading_range_and_round_trip(wide_angles):
    yaw = np.concatenate([wide_angles[:, 2], [np.pi / 2 + 1e-17, np.pi / 2 - 1e-17, 7.0, -20.0]])
    h = cv.compass_heading(yaw)
    assert h.shape == yaw.shape
    assert np.all(h >= 0.0) and np.all(h < 2 * np.pi)
    back = cv.yaw_from_compass_heading(h)
    assert np.all(back >= -np.pi) and np.all(back < np.pi)
    np.testing.assert_allclose(np.angle(np.exp(1j * (back - yaw))), 0.0, atol=1e-12)
    assert cv.yaw_from_compass_heading(0.0) == pytest.approx(np.pi / 2)   # heading North: yaw 90 deg


def test_ned_rotation_is_the_enu_one_conjugated_by_the_axis_changes(wide_angles):
    R_ned = T_E @ cv.rotation_matrix(wide_angles) @ T_B
    e_ned = cv.euler_ned_from_enu(wide_angles)
    np.testing.assert_allclose(cv.rotation_matrix(e_ned), R_ned, atol=1e-12)
    q_ned = cv.quat_ned_from_enu(cv.quat_from_euler(wide_angles))
    np.testing.assert_allclose(np.linalg.norm(q_ned, axis=-1), 1.0, atol=1e-12)
    np.testing.assert_allclose(cv.rotation_matrix(cv.euler_from_quat(q_ned)), R_ned, atol=1e-9)
    # the quaternion's own matrix, without going through Euler angles
    w, x, y, z = q_ned.T
    col0 = np.column_stack([1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)])
    np.testing.assert_allclose(col0, R_ned[:, :, 0], atol=1e-12)


def test_ned_euler_agree_with_ned_quaternion_up_to_sign(wide_angles):
    q1 = cv.quat_ned_from_enu(cv.quat_from_euler(wide_angles))
    q2 = cv.quat_from_euler(cv.euler_ned_from_enu(wide_angles))
    np.testing.assert_allclose(np.abs(np.sum(q1 * q2, axis=-1)), 1.0, atol=1e-12)


def test_level_ship_heading_east_and_north():
    np.testing.assert_allclose(cv.euler_ned_from_enu([0.0, 0.0, 0.0]), [0.0, 0.0, np.pi / 2], atol=1e-15)
    np.testing.assert_allclose(cv.euler_ned_from_enu([0.0, 0.0, np.pi / 2]), [0.0, 0.0, 0.0], atol=1e-15)
    # level, bow East: a yaw of 90 deg about Down, i.e. [cos 45, 0, 0, sin 45]
    np.testing.assert_allclose(cv.quat_ned_from_enu([1.0, 0.0, 0.0, 0.0]), cv.quat_from_euler([0, 0, np.pi / 2]),
                               atol=1e-15)


def test_bow_down_pitch_is_negative_sname_pitch():
    theta = np.radians(5.0)
    e = np.array([0.0, theta, np.pi / 2])           # the book's pitch > 0: bow down, heading North
    bow_enu = cv.rotation_matrix(e) @ FORWARD
    assert bow_enu[2] < 0                            # the book's sign: the bow really goes down
    e_ned = cv.euler_ned_from_enu(e)
    np.testing.assert_allclose(e_ned, [0.0, -theta, 0.0], atol=1e-15)
    bow_ned = cv.rotation_matrix(e_ned) @ FORWARD     # SNAME body x is forward too
    assert bow_ned[2] > 0                            # z is Down: the bow is below the horizon
    assert e_ned[1] < 0                              # SNAME pitch > 0 is bow up


def test_starboard_down_roll_keeps_its_sign():
    phi = np.radians(10.0)
    e = np.array([phi, 0.0, 0.3])                   # the book's roll > 0
    starboard_enu = cv.rotation_matrix(e) @ -PORT
    assert starboard_enu[2] < 0                      # starboard goes down (z up)
    e_ned = cv.euler_ned_from_enu(e)
    assert e_ned[0] == pytest.approx(phi)
    starboard_ned = cv.rotation_matrix(e_ned) @ np.array([0.0, 1.0, 0.0])   # SNAME body y: starboard
    assert starboard_ned[2] > 0                      # z is Down: starboard is down


def test_ned_euler_round_trip(wide_angles):
    e = cv.euler_ned_from_enu(wide_angles)
    assert np.all(e[:, 2] >= 0.0) and np.all(e[:, 2] < 2 * np.pi)
    back = cv.euler_enu_from_ned(e)
    np.testing.assert_allclose(back[:, :2], wide_angles[:, :2], atol=1e-15)
    np.testing.assert_allclose(np.angle(np.exp(1j * (back[:, 2] - wide_angles[:, 2]))), 0.0, atol=1e-12)
    assert np.all(back[:, 2] >= -np.pi) and np.all(back[:, 2] < np.pi)


def test_quat_round_trip_and_continuity(wide_angles):
    q = cv.quat_from_euler(wide_angles)
    np.testing.assert_allclose(cv.quat_enu_from_ned(cv.quat_ned_from_enu(q)), q, atol=1e-15)
    # a smooth series stays smooth: a linear map adds no sign flips
    t = np.linspace(0.0, 20.0, 2001)
    e = np.column_stack([0.3 * np.sin(t), 0.1 * np.cos(0.7 * t), 0.5 * t])
    qs = cv.quat_ned_from_enu(cv.quat_from_euler(e))
    assert np.max(np.linalg.norm(np.diff(qs, axis=0), axis=-1)) < 0.01


def test_quat_is_normalised_and_broadcasts():
    q = 3.0 * cv.quat_from_euler(np.array([[[0.1, 0.2, 0.3]] * 2] * 3))
    out = cv.quat_ned_from_enu(q)
    assert out.shape == (3, 2, 4)
    np.testing.assert_allclose(out, cv.quat_ned_from_enu(q / 3.0), atol=1e-15)
    assert cv.euler_ned_from_enu(np.zeros((4, 5, 3))).shape == (4, 5, 3)


@pytest.mark.parametrize("call, arg, message", [
    (cv.compass_heading, np.nan, "yaw = nan is not finite"),
    (cv.compass_heading, [0.0, np.inf], "yaw[1] = inf is not finite"),
    (cv.compass_heading, "90", "yaw must be an array of real numbers, got str"),
    (cv.compass_heading, 1j, "yaw must be an array of real numbers"),
    (cv.yaw_from_compass_heading, [[0.0], [-np.inf]], "heading[1, 0] = -inf is not finite"),
    (cv.euler_ned_from_enu, [0.1, 0.2], "euler must have shape (..., 3) ([roll, pitch, yaw] in rad), got shape (2,)"),
    (cv.euler_ned_from_enu, 0.1, "euler must have shape (..., 3)"),
    (cv.euler_ned_from_enu, [[0, 0, 0], [0, np.nan, 0]], "euler[1, 1] = nan is not finite"),
    (cv.euler_enu_from_ned, np.zeros((2, 4)), "euler_ned must have shape (..., 3)"),
    (cv.quat_ned_from_enu, np.zeros((5, 3)), "quat must have shape (..., 4) ([w, x, y, z]), got shape (5, 3)"),
    (cv.quat_ned_from_enu, [[1, 0, 0, 0], [0, 0, 0, 0]], "quat[1] = [0, 0, 0, 0] is not a rotation (zero norm)"),
    (cv.quat_ned_from_enu, [np.nan, 0, 0, 0], "quat[0] = nan is not finite"),
    (cv.quat_enu_from_ned, [0, 0, 0, 0], "quat_ned = [0, 0, 0, 0] is not a rotation"),
])
def test_bad_input_gives_one_line_naming_it(call, arg, message):
    with pytest.raises(ValueError) as info:
        call(arg)
    text = str(info.value)
    assert message in text, text
    assert "\n" not in text
