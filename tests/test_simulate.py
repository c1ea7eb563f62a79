import numpy as np
import pytest

import shipekf
from shipekf import Scenario, simulate
from shipekf.core import conventions as cv


@pytest.fixture(scope="module")
def sim():
    return simulate(Scenario.paper(), seed=0)


def test_shapes_and_units(sim):
    n = 4500
    assert sim.t.shape == (n,) and sim.eta.shape == (n,)
    for a in (sim.euler, sim.omega, sim.gyro_bias, sim.imu.gyro, sim.imu.accel):
        assert a.shape == (n, 3)
    assert sim.t[1] - sim.t[0] == pytest.approx(0.02)
    df = sim.to_frame()
    assert {"t_s", "eta_m", "roll_rad", "p_rad_s", "bias_r_rad_s", "gyro_x_rad_s", "acc_z_m_s2"} <= set(df.columns)
    assert len(df) == n


def test_determinism():
    a = simulate(Scenario.paper(), 7)
    b = simulate(Scenario.paper(), 7)
    c = simulate(Scenario.paper(), 8)
    for name in ("eta", "euler", "omega", "gyro_bias"):
        assert np.array_equal(getattr(a, name), getattr(b, name))
        assert not np.array_equal(getattr(a, name), getattr(c, name))
    assert np.array_equal(a.imu.gyro, b.imu.gyro) and np.array_equal(a.imu.accel, b.imu.accel)


def test_kinematics_round_trip(sim):
    # the gyro truth, pushed through eqs. (3)-(5), gives back the Euler-angle rates
    np.testing.assert_allclose(cv.euler_rates_from_body(sim.euler, sim.omega), sim.euler_rate, atol=1e-12)
    # and integrating them gives back the angles
    integ = sim.euler[0] + np.concatenate([[np.zeros(3)], np.cumsum(
        0.5 * (sim.euler_rate[1:] + sim.euler_rate[:-1]) * np.diff(sim.t)[:, None], axis=0)])
    np.testing.assert_allclose(integ, sim.euler, atol=2e-4)


def test_eq38_angles_proportional_to_eta(sim):
    k = shipekf.sea.ship.angle_gains(sim.scenario.ship)
    np.testing.assert_allclose(sim.euler[:, 0], k[0] * sim.eta, atol=1e-12)
    np.testing.assert_allclose(sim.euler[:, 1], k[1] * sim.eta, atol=1e-12)


def test_gravity_accel_gives_true_tilt(sim):
    f = sim.force
    np.testing.assert_allclose(np.arctan2(f[:, 1], f[:, 2]), sim.euler[:, 0], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(f, axis=1), cv.G, rtol=1e-12)


def test_rates_within_paper_bound(sim):
    assert np.degrees(np.abs(sim.omega)).max() < 10.0  # paper: within +-10 deg/s


def test_rigid_body_force_includes_lever_arm():
    s = Scenario.paper().replace(**{"ship.model": "rao", "sensor.accel_model": "rigid-body",
                                    "sensor.lever_arm": (0.0, 0.0, 10.0)}, duration=60.0)
    sim = simulate(s, 1)
    grav = cv.specific_force(sim.euler)
    assert np.abs(sim.force - grav).max() > 0.1  # m/s^2: translations and lever arm matter
    # mean specific force is still about g
    assert np.linalg.norm(sim.force, axis=1).mean() == pytest.approx(cv.G, rel=0.02)


def test_rao_with_speed_uses_encounter_frequency():
    base = Scenario.paper().replace(**{"ship.model": "rao"}, duration=30.0)
    still = simulate(base, 2)
    moving = simulate(base.replace(**{"ship.speed": 6.0, "ship.heading_deg": 180.0}), 2)
    assert not np.allclose(still.euler, moving.euler)
    assert np.all(np.isfinite(moving.omega))


@pytest.mark.parametrize("seed", [-1, 1.5, "0", True])
def test_bad_seed(seed):
    with pytest.raises(ValueError, match="seed"):
        simulate(Scenario.paper(), seed)


def test_imu_data_validation():
    t = np.arange(5.0)
    z = np.zeros((5, 3))
    with pytest.raises(ValueError, match="gyro"):
        shipekf.ImuData(t, np.zeros((4, 3)), z)
    with pytest.raises(ValueError, match=r"t\[3\]"):
        shipekf.ImuData(np.array([0, 1, 2, 2, 3.0]), z, z)
    bad = z.copy(); bad[2, 1] = np.nan
    with pytest.raises(ValueError, match="accel has non-finite values at sample 2"):
        shipekf.ImuData(t, z, bad)
    imu = shipekf.ImuData(t, z, z)
    assert imu.fs == 1.0 and imu.is_uniform and len(imu.slice(1, 3)) == 2


def test_representative_seed_has_the_most_median_turn_on_bias():
    from shipekf.study.simulation import representative_seed
    sc = Scenario.paper()
    seed = representative_seed(sc)
    b0 = np.abs([simulate(sc.replace(duration=1.0), k).gyro_bias[0] for k in range(20)])   # the runs' own draws
    spread = np.abs(b0.argsort(axis=0).argsort(axis=0) - 9.5).max(axis=1)
    assert spread[seed] == spread.min() and seed == int(np.flatnonzero(spread == spread.min())[0])
    with pytest.raises(ValueError, match="seeds is empty"):
        representative_seed(sc, [])
