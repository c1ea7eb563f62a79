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
