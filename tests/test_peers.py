"""Peer filters (VQF, Madgwick, Mahony) through shipekf.filters.peers: conventions, rates, accuracy."""
import math

import numpy as np
import pytest

from shipekf import ImuData, Scenario, simulate
from shipekf.core.conventions import G, quat_from_euler
from shipekf.filters.peers import PeerEstimate, run_all, run_madgwick, run_mahony, run_vqf


def _static(roll_deg, pitch_deg, n=3000, fs=100.0, bias=(0.0, 0.0, 0.0), seed=0):
    r, p = math.radians(roll_deg), math.radians(pitch_deg)
    f = G * np.array([-math.sin(p), math.cos(p) * math.sin(r), math.cos(p) * math.cos(r)])
    rng = np.random.default_rng(seed)
    acc = f + rng.normal(0, 0.005, (n, 3))
    gyr = np.asarray(bias) + rng.normal(0, 1e-3, (n, 3))     # never exactly 0 (ahrs would skip the step)
    return ImuData(np.arange(n) / fs, gyr, acc)


ADAPTERS = {"vqf": run_vqf, "madgwick": lambda imu: run_madgwick(imu, engine="ahrs"),
            "mahony": lambda imu: run_mahony(imu, engine="ahrs"),
            "madgwick-native": lambda imu: run_madgwick(imu, engine="native"),
            "mahony-native": lambda imu: run_mahony(imu, engine="native")}


@pytest.mark.parametrize("name", sorted(ADAPTERS))
@pytest.mark.parametrize("tilt", [(20.0, -15.0), (-30.0, 10.0)])
def test_static_tilt_gives_our_roll_and_pitch_signs(name, tilt):
    est = ADAPTERS[name](_static(*tilt, n=1500))
    assert isinstance(est, PeerEstimate) and est.euler.shape == (1500, 3)
    np.testing.assert_allclose(np.degrees(est.euler[-1, :2]), tilt, atol=0.5)
    np.testing.assert_allclose(np.abs(est.quat[-1]), np.abs(quat_from_euler(est.euler[-1])), atol=1e-9)


def test_native_engines_equal_ahrs():
    sim = simulate(Scenario.paper().replace(duration=30.0), 4)
    for fn in (run_madgwick, run_mahony):
        a, b = fn(sim.imu, engine="ahrs"), fn(sim.imu, engine="native")
        np.testing.assert_allclose(a.quat, b.quat, atol=1e-11)
        np.testing.assert_allclose(a.gyro_bias, b.gyro_bias, atol=1e-14)
    with pytest.raises(ValueError, match="engine"):
        run_madgwick(sim.imu, engine="c")


def test_ahrs_adapters_pass_the_rate_not_the_100_hz_default():
    from ahrs.filters import Madgwick, Mahony
    sim = simulate(Scenario.paper().replace(duration=20.0), 1)            # 50 Hz
    imu = sim.imu
    ours = run_madgwick(imu, beta=0.1, engine="ahrs")
    ref = Madgwick(gyr=imu.gyro, acc=imu.accel, frequency=imu.fs, gain=0.1).Q
    np.testing.assert_allclose(ours.quat, ref, atol=1e-12)
    wrong = Madgwick(gyr=imu.gyro, acc=imu.accel, gain=0.1).Q               # silently 100 Hz
    assert np.abs(wrong - ref).max() > 1e-2
    ours = run_mahony(imu, kp=0.5, ki=0.01, engine="ahrs")
    ref = Mahony(gyr=imu.gyro, acc=imu.accel, frequency=imu.fs, k_P=0.5, k_I=0.01).Q
    np.testing.assert_allclose(ours.quat, ref, atol=1e-12)


def test_each_step_uses_its_own_interval():
    imu = _static(10.0, 5.0, n=400)
    t = imu.t.copy()
    t[200:] += 0.5                                                          # a gap
    gappy = ImuData(t, imu.gyro + [0.0, 0.0, 0.2], imu.accel)
    a = run_madgwick(gappy, engine="native")
    b = run_madgwick(ImuData(imu.t, gappy.gyro, imu.accel), engine="native")
    yaw_a, yaw_b = a.euler[-1, 2], b.euler[-1, 2]
    assert yaw_a - yaw_b == pytest.approx(0.2 * 0.5, abs=0.01)              # 0.5 s more of 0.2 rad/s
    with pytest.raises(ValueError, match="uniform"):
        run_vqf(gappy)


def test_vqf_adapter_passes_the_period_and_contiguous_arrays():
    from vqf import VQF
    imu = _static(5.0, -3.0, n=800, fs=200.0, bias=(0.01, -0.02, 0.005))
    est = run_vqf(imu)
    out = VQF(float(np.median(np.diff(imu.t)))).updateBatch(np.ascontiguousarray(imu.gyro),
                                                              np.ascontiguousarray(imu.accel))
    np.testing.assert_allclose(est.quat, out["quat6D"], atol=0)
    np.testing.assert_allclose(est.gyro_bias, out["bias"], atol=0)
    assert est.bias_sigma.shape == (800,)
    np.testing.assert_allclose(est.gyro_bias[-1], [0.01, -0.02, 0.005], atol=2e-3)   # rest: bias learnt


@pytest.fixture(scope="module")
def paper_sim():
    return simulate(Scenario.paper(), 0)


def test_peers_reach_sane_accuracy_on_the_paper_scenario(paper_sim):
    sim = paper_sim
    ests = run_all(sim.imu)
    ests["VQF, no rest detection"] = run_vqf(sim.imu, restBiasEstEnabled=False)
    for name, est in ests.items():
        if name == "VQF":
            continue        # its rest detector mistakes the slow roll for rest: see notebook 08
        rmse = np.degrees(np.sqrt(np.mean((est.euler[:, :2] - sim.euler[:, :2]) ** 2, axis=0)))
        assert (rmse < 1.0).all(), (name, rmse)
    # Mahony's integral term moves its bias towards the truth on the roll and pitch axes
    b = ests["Mahony"].gyro_bias[-1, :2]
    assert np.all(np.sign(b) == np.sign(sim.gyro_bias[-1, :2]))


def test_run_all_rejects_non_imu():
    with pytest.raises(ValueError, match="ImuData"):
        run_madgwick(np.zeros((10, 3)))


def test_the_compiled_madgwick_equals_the_python_transcription():
    sim = simulate(Scenario.paper().replace(duration=20.0), 4)
    gyro = sim.imu.gyro.copy()
    gyro[50] = 0.0                                   # ahrs' zero-rate early return, too
    imu = ImuData(sim.imu.t, gyro, sim.imu.accel)
    a = run_madgwick(imu, beta=0.05, engine="numba")
    b = run_madgwick(imu, beta=0.05, engine="native")
    assert np.abs(a.quat - b.quat).max() <= 1e-12
    np.testing.assert_array_equal(a.quat[50], a.quat[49])
    with pytest.raises(ValueError, match="engine"):
        run_mahony(imu, engine="cuda")


def test_the_compiled_mahony_equals_the_python_transcription():
    sim = simulate(Scenario.paper().replace(duration=20.0), 4)
    gyro = sim.imu.gyro.copy()
    gyro[50] = 0.0
    imu = ImuData(sim.imu.t, gyro, sim.imu.accel)
    a = run_mahony(imu, kp=0.3, ki=0.01, engine="numba")
    b = run_mahony(imu, kp=0.3, ki=0.01, engine="native")
    assert np.abs(a.quat - b.quat).max() <= 1e-12
    assert np.abs(a.gyro_bias - b.gyro_bias).max() <= 1e-12
    assert np.abs(b.gyro_bias[-1]).max() > 1e-4          # the integral term did work
    np.testing.assert_array_equal(a.quat[50], a.quat[49])


def test_vqf_9d_takes_its_heading_from_the_magnetometer():
    sc = Scenario.paper().replace(duration=60.0, **{"sensor.mag_model": "earth", "sensor.mag_declination": 0.0,
                                                    "ship.mean_yaw_deg": 40.0})
    sim = simulate(sc, 3)
    late = sim.t >= 30.0
    yaw9 = run_vqf(sim.imu, mag=True).euler[late, 2]
    err9 = np.degrees(np.angle(np.exp(1j * (yaw9 - sim.euler[late, 2]))))
    assert np.sqrt(np.mean(err9 ** 2)) < 2.0, np.sqrt(np.mean(err9 ** 2))
    yaw6 = run_vqf(sim.imu).euler[late, 2]                    # 6D: yaw starts at 0, 40 deg off
    assert np.degrees(np.abs(np.angle(np.exp(1j * (yaw6 - sim.euler[late, 2]))))).mean() > 20.0
    with pytest.raises(ValueError, match=r"mag=True\) needs magnetometer samples"):
        run_vqf(sim.imu.without_mag(), mag=True)


def test_vqf_9d_knows_no_declination_and_the_mekf_does():
    """VQF's 9D heading is from magnetic north; the MEKF's subtracts ``mag_declination``."""
    from shipekf.filters.mekf import MekfConfig, run_mekf

    decl = math.radians(10.0)
    sc = Scenario.paper().replace(duration=60.0, **{"sensor.mag_model": "earth", "sensor.mag_declination": decl,
                                                    "ship.mean_yaw_deg": 40.0})
    sim = simulate(sc, 3)
    late = sim.t >= 30.0

    def offset(est):
        return np.degrees(np.angle(np.exp(1j * (est.euler[late, 2] - sim.euler[late, 2])))).mean()

    assert abs(abs(offset(run_vqf(sim.imu, mag=True))) - 10.0) < 1.5
    assert abs(offset(run_mekf(sim.imu, MekfConfig(mag_declination=decl)))) < 0.5
    assert abs(abs(offset(run_mekf(sim.imu))) - 10.0) < 1.0


# ------------------------------------------------------------------------------ smsfusion
from shipekf.core.conventions import (body_accel_from_euler, body_rates_from_euler_rates,  # noqa: E402
                                      compass_heading, rotation_matrix, specific_force, wrap_angle)
from shipekf.filters.peers import run_smsfusion_ins, run_smsfusion_vru  # noqa: E402
from shipekf.sensors.gnss_data import GnssData, HeadingData  # noqa: E402

HULL_LEVER = (5.0, 2.0, -10.0)
ANTENNA = (-20.0, 1.0, 12.0)            # relative to the centre of rotation, as HULL_LEVER


def _still_gnss(imu, rate=5.0):
    step = int(round(imu.fs / rate))
    return GnssData(imu.t[::step], np.zeros((imu.t[::step].size, 3)), 0.05)


def _inclination_deg(euler, truth, mask):
    e = wrap_angle(euler[mask, :2] - truth[mask, :2])
    return float(np.degrees(np.sqrt(np.mean(np.sum(e**2, axis=1)))))


@pytest.mark.parametrize("tilt", [(20.0, -15.0), (-30.0, 10.0)])
def test_smsfusion_static_tilt_gives_our_roll_pitch_and_bias_signs(tilt):
    bias = (0.002, -0.003, 0.001)
    imu = _static(*tilt, n=3000, bias=bias)
    vru = run_smsfusion_vru(imu)
    ins = run_smsfusion_ins(imu, _still_gnss(imu))
    hdg = run_smsfusion_ins(imu, _still_gnss(imu), heading=HeadingData(imu.t[::10], np.full(300, math.radians(30.0))))
    for est, tol in ((vru, 0.5), (ins, 0.1), (hdg, 0.1)):
        assert isinstance(est, PeerEstimate) and est.euler.shape == (3000, 3) and est.std.shape == (3000, 6)
        np.testing.assert_allclose(np.degrees(est.euler[-1, :2]), tilt, atol=tol)
        np.testing.assert_allclose(np.abs(est.quat[-1]), np.abs(quat_from_euler(est.euler[-1])), atol=1e-9)
        assert np.all(np.sign(est.gyro_bias[-1, :2]) == np.sign(bias[:2]))       # our body axes
        assert np.all(np.degrees(est.std[-1, :2]) < 1.5)
    np.testing.assert_allclose(hdg.gyro_bias[-1], bias, atol=3e-4)                # heading: z observed too
    assert math.degrees(hdg.euler[-1, 2]) == pytest.approx(60.0, abs=0.1)        # compass 30 deg = our yaw 60
    assert abs(math.degrees(vru.euler[0, 2])) < 1e-9                            # VRU yaw starts at 0
    np.testing.assert_allclose(ins.velocity[-1], 0.0, atol=0.02)


def _smsfusion_hull(beaufort=6, seed=3106, duration=300.0, **changes):
    sc = Scenario.paper().at_beaufort(beaufort).replace(
        fs=100.0, duration=duration, **{"ship.model": "rao", "sensor.accel_model": "rigid-body",
                                        "sensor.lever_arm": HULL_LEVER, **changes})
    return simulate(sc, seed)


def _gnss_from_truth(sim, antenna=ANTENNA, rate=5.0, std=0.05, seed=0):
    """The antenna's ENU velocity at ``rate`` Hz with noise: the centre's (the forward speed along the
    mean yaw plus the derivative of ``sim.position``, the waves' surge, sway and heave, in the axes the
    simulated accelerometer takes them in) plus the rotation about it; until ``sim.gnss`` lands."""
    fs = sim.scenario.fs
    idx = np.arange(0, len(sim.t), int(round(fs / rate)))
    psi = math.radians(sim.scenario.ship.mean_yaw_deg)
    forward = sim.scenario.ship.speed * np.array([math.cos(psi), math.sin(psi), 0.0])
    v_c = np.gradient(sim.position, 1.0 / fs, axis=0) + forward
    v = v_c[idx] + np.einsum("nij,nj->ni", rotation_matrix(sim.euler[idx]), np.cross(sim.omega[idx], antenna))
    return GnssData(sim.t[idx], v + np.random.default_rng(seed).normal(0.0, std, v.shape), std)


def test_smsfusion_ned_run_equals_smsfusion_run_in_enu_on_our_axes():
    """The adapter's conversions (our axes to its NED and z-down axes and back) against
    smsfusion run in ENU on our axes unconverted, with an axis-free P0."""
    import smsfusion
    imu = _smsfusion_hull(duration=20.0).imu
    noise = {"P0_prior": np.eye(12) * 1e-4, "err_acc": {"N": 6e-4, "B": 1e-4, "tau_cb": 50.0},
             "err_gyro": {"N": 1.2e-4, "B": 4e-5, "tau_cb": 50.0}}
    est = run_smsfusion_vru(imu, **noise)
    a = imu.accel[0]
    x0 = np.zeros(16)
    x0[6:10] = quat_from_euler([math.atan2(a[1], a[2]), math.atan2(-a[0], math.hypot(a[1], a[2])), 0.0])
    f = smsfusion.VRU(imu.fs, x0_prior=x0, nav_frame="ENU", cold_start=False, **noise)
    X, C = np.empty((len(imu), 16)), np.zeros((len(imu), 6, 6))
    for k in range(len(imu)):
        f.update(imu.accel[k], imu.gyro[k])
        X[k], C[k] = f.x, f.P[6:, 6:]
    np.testing.assert_allclose(est.quat * np.sign(est.quat[:, :1] * X[:, 6:7]), X[:, 6:10], atol=1e-12)
    np.testing.assert_allclose(est.gyro_bias, X[:, 13:16], atol=1e-15)
    np.testing.assert_allclose(est.velocity, X[:, 3:6], atol=1e-12)
    # its attitude error is a body-frame rotation: R da in the earth frame, here without axis changes
    from shipekf.filters.mekf.estimate import euler_covariance
    M = np.zeros_like(C)
    M[:, :3, :3] = rotation_matrix(est.euler)
    M[:, 3:, 3:] = np.eye(3)
    np.testing.assert_allclose(est.P, euler_covariance(X[:, 6:10], M @ C @ np.swapaxes(M, 1, 2)), rtol=1e-9, atol=1e-18)


def test_smsfusion_ins_at_a_heading_of_exactly_90_deg_and_with_the_accelerometer_bias():
    """smsfusion's heading Jacobian divides by zero at a heading of exactly +-90 deg (module docstring):
    a noise-free first sample at this tilt and a heading of exactly 90 deg make that start."""
    r, p = math.radians(-10.0), math.radians(5.0)
    acc = np.tile(G * np.array([-math.sin(p), math.cos(p) * math.sin(r), math.cos(p) * math.cos(r)]), (500, 1))
    gyr = np.random.default_rng(0).normal(0.0, 1e-3, (500, 3))
    exact = ImuData(np.arange(500) / 100.0, gyr, acc)
    est = run_smsfusion_ins(exact, _still_gnss(exact), heading=HeadingData(exact.t[::10], np.full(50, math.pi / 2)))
    assert abs(math.degrees(est.euler[-1, 2])) < 0.1                          # bow East: our yaw 0
    imu = _static(4.0, -6.0, n=500)
    full = run_smsfusion_ins(imu, _still_gnss(imu), ignore_bias_acc=False)   # 15 error states
    assert full.std.shape == (500, 6) and np.all(np.degrees(full.std[-1, :2]) < 1.0)
    np.testing.assert_allclose(np.degrees(full.euler[-1, :2]), (4.0, -6.0), atol=0.1)


def test_smsfusion_vru_lever_arm_path_with_zero_arm_is_its_vru():
    imu = _smsfusion_hull(duration=10.0).imu
    a, b = run_smsfusion_vru(imu), run_smsfusion_vru(imu, lever_arm=(0.0, 0.0, 0.0))
    np.testing.assert_allclose(a.quat, b.quat, atol=1e-12)
    np.testing.assert_allclose(a.P, b.P, atol=1e-15)


def _synthetic_motion(duration=120.0, fs=100.0, speed=5.0, yaw0_deg=40.0):
    """Analytic roll, pitch and yaw sinusoids and an earth-frame translation of the centre (forward
    speed along the mean yaw plus surge, sway and heave sinusoids); the IMU at HULL_LEVER, noise-free."""
    t = np.arange(int(duration * fs)) / fs
    amp = np.radians([6.0, 3.0, 2.0])
    w = 2 * np.pi / np.array([9.0, 6.5, 14.0])
    ph = np.array([0.0, 1.0, 2.0])
    s = np.sin(w * t[:, None] + ph)
    c = np.cos(w * t[:, None] + ph)
    euler = amp * s + [0.0, 0.0, math.radians(yaw0_deg)]
    rate, acc = amp * w * c, -amp * w**2 * s
    psi = math.radians(yaw0_deg)
    tamp, tw, tph = np.array([0.8, 1.2, 1.5]), 2 * np.pi / np.array([7.0, 8.5, 9.5]), np.array([0.3, 0.0, 1.1])
    v_c = tamp * tw * np.cos(tw * t[:, None] + tph) + speed * np.array([math.cos(psi), math.sin(psi), 0.0])
    a_n = -tamp * tw**2 * np.sin(tw * t[:, None] + tph)
    omega = body_rates_from_euler_rates(euler, rate)
    omega_dot = body_accel_from_euler(euler, rate, acc)
    r = np.asarray(HULL_LEVER)
    force = specific_force(euler, a_n) + np.cross(omega_dot, r) + np.cross(omega, np.cross(omega, r))
    R = rotation_matrix(euler)
    v_imu = v_c + np.einsum("nij,nj->ni", R, np.cross(omega, r))
    v_ant = v_c + np.einsum("nij,nj->ni", R, np.cross(omega, ANTENNA))
    return ImuData(t, omega, force), euler, v_imu, v_ant


def test_smsfusion_ins_with_exact_gnss_velocity_on_a_synthetic_record():
    imu, euler, v_imu, v_ant = _synthetic_motion()
    idx = np.arange(0, len(imu), 20)
    gnss = GnssData(imu.t[idx], v_ant[idx], 0.05)
    est = run_smsfusion_ins(imu, gnss, lever_arm=HULL_LEVER, gnss_lever_arm=ANTENNA)
    late = imu.t >= 30.0
    assert _inclination_deg(est.euler, euler, late) < 0.04                  # 0.026 deg measured
    # its first yaw is the course over ground of the first 10 s of fixes; without a heading the yaw
    # then wanders a little (a z-gyro bias learnt while the yaw was off: 1.7 deg at 120 s, measured)
    yaw_err = np.degrees(np.abs(wrap_angle(est.euler[:, 2] - euler[:, 2])))
    assert yaw_err[0] < 2.0 and yaw_err.max() < 3.0, (yaw_err[0], yaw_err.max())
    assert np.abs(est.velocity[late] - v_imu[late]).max() < 0.1          # 0.06 measured
    # the antenna's lever arm matters: without it the same fixes give a far worse tilt
    wrong = run_smsfusion_ins(imu, gnss, lever_arm=HULL_LEVER, gnss_lever_arm=HULL_LEVER)
    assert _inclination_deg(wrong.euler, euler, late) > 5 * _inclination_deg(est.euler, euler, late)
    # a vertical that is not given aids nothing, and the rest still holds
    v = gnss.velocity.copy()
    v[:, 2] = np.nan
    flat = run_smsfusion_ins(imu, GnssData(gnss.t, v, 0.05), lever_arm=HULL_LEVER, gnss_lever_arm=ANTENNA)
    assert _inclination_deg(flat.euler, euler, late) < 0.05


def test_smsfusion_bad_inputs_are_one_line_value_errors():
    imu = _static(5.0, 5.0, n=200)
    gnss = _still_gnss(imu)
    t = imu.t.copy()
    t[100:] += 0.5
    gappy = ImuData(t, imu.gyro, imu.accel)
    late = GnssData(imu.t[-1] + 1.0 + np.arange(5), np.zeros((5, 3)), 0.05)
    cases = [(lambda: run_smsfusion_vru(np.zeros((10, 3))), "imu must be an ImuData"),
             (lambda: run_smsfusion_ins(np.zeros((10, 3)), gnss), "imu must be an ImuData"),
             (lambda: run_smsfusion_vru(gappy), "uniformly sampled"),
             (lambda: run_smsfusion_ins(gappy, gnss), "uniformly sampled"),
             (lambda: run_smsfusion_ins(imu, np.zeros((5, 3))), "gnss must be a GnssData"),
             (lambda: run_smsfusion_ins(imu, late),
              r"gnss.t spans \[2\.99, 6\.99\] s, outside the IMU's \[0, 1\.99\] s"),
             (lambda: run_smsfusion_ins(imu, gnss, heading=HeadingData([10.0, 11.0], [0.0, 0.0])),
              "heading.t spans"),
             (lambda: run_smsfusion_ins(imu, gnss, heading=[0.0]), "heading must be a HeadingData"),
             (lambda: run_smsfusion_vru(imu, velocity_std=0.0), r"velocity_std = 0\.0 is out of range"),
             (lambda: run_smsfusion_vru(imu, position_std=-1.0), "position_std"),
             (lambda: run_smsfusion_vru(imu, lever_arm=(1.0, 2.0)), "lever_arm"),
             (lambda: run_smsfusion_ins(imu, gnss, gnss_lever_arm=(0.0, 0.0, 500.0)), r"gnss_lever_arm\[2\]"),
             (lambda: run_smsfusion_vru(imu, nav_frame="ENU"), "allowed smsfusion settings"),
             (lambda: run_smsfusion_ins(imu, gnss, x0_prior=np.zeros(16)), "allowed smsfusion settings")]
    for call, match in cases:
        with pytest.raises(ValueError, match=match) as info:
            call()
        assert "\n" not in str(info.value), str(info.value)


def test_smsfusion_adapters_are_deterministic():
    sim = _smsfusion_hull(duration=10.0)
    gnss = _gnss_from_truth(sim)
    for run in (lambda: run_smsfusion_vru(sim.imu, lever_arm=HULL_LEVER),
                lambda: run_smsfusion_ins(sim.imu, gnss, lever_arm=HULL_LEVER, gnss_lever_arm=ANTENNA)):
        a, b = run(), run()
        for key in ("euler", "quat", "gyro_bias", "P", "velocity"):
            np.testing.assert_array_equal(getattr(a, key), getattr(b, key))


def test_smsfusion_start_values_are_the_mekfs():
    from shipekf.filters import peers
    from shipekf.filters.mekf import DESIGN, MekfConfig
    assert peers.SMS_TILT_STD == DESIGN.tilt_std
    assert peers.SMS_VELOCITY_STD == DESIGN.initial_velocity_std
    assert peers.SMS_GYRO_BIAS_STD == MekfConfig().gyro_bias_std


@pytest.fixture(scope="module")
def sms_hull():
    sim = _smsfusion_hull(beaufort=6, seed=3106, duration=300.0, **{"ship.speed": 4.0, "ship.mean_yaw_deg": 50.0})
    return sim, _gnss_from_truth(sim, seed=3106)


def test_smsfusion_on_a_realistic_hull(sms_hull):
    sim, gnss = sms_hull
    late = sim.t >= 200.0
    vru = run_smsfusion_vru(sim.imu, lever_arm=HULL_LEVER)
    ins = run_smsfusion_ins(sim.imu, gnss, lever_arm=HULL_LEVER, gnss_lever_arm=ANTENNA)
    assert _inclination_deg(vru.euler, sim.euler, late) < 0.15              # 0.076 deg measured
    assert _inclination_deg(ins.euler, sim.euler, late) < 0.10              # 0.034 (course start at 4 m/s)
    # the stated roll/pitch std is of the size of the error
    for est in (vru, ins):
        err = np.degrees(np.sqrt(np.mean(wrap_angle(est.euler[late, :2] - sim.euler[late, :2]) ** 2)))
        std = np.degrees(np.sqrt(np.mean(est.std[late, :2] ** 2)))
        assert 0.3 < std / err < 3.0, (est.name, std, err)
    hdg = HeadingData(sim.t[::10], compass_heading(sim.euler[::10, 2])
                      + np.random.default_rng(1).normal(0.0, math.radians(0.5), sim.t[::10].size))
    aided = run_smsfusion_ins(sim.imu, gnss, lever_arm=HULL_LEVER, gnss_lever_arm=ANTENNA, heading=hdg)
    assert np.degrees(np.abs(wrap_angle(aided.euler[late, 2] - sim.euler[late, 2]))).max() < 0.5
    assert _inclination_deg(aided.euler, sim.euler, late) < 0.10


def test_smsfusion_vru_is_a_tunable_of_the_one_rule():
    from shipekf.study import tuning
    f = tuning.smsfusion_filters()["smsfusion VRU"]
    assert 10.0 in f.grid and f.describe(10.0) == "velocity std = 10 m/s"
    imu = _static(3.0, -2.0, n=300)
    np.testing.assert_array_equal(f.estimate(imu, 5.0).euler, run_smsfusion_vru(imu, velocity_std=5.0).euler)
