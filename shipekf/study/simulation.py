"""`simulate`: waves -> ship motion -> true body rates and specific force -> IMU readings."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable

import numpy as np
import pandas as pd

from shipekf.core import conventions as cv
from shipekf.core.validate import check_vector
from shipekf.sea import ship as shipmod
from shipekf.sea import waves
from shipekf.sensors.imu import draw_gyro_bias, measure
from shipekf.sensors.imu_data import ImuData
from shipekf.sensors.magnetometer import measure_mag
from shipekf.study.scenario import Scenario

ETA_DROP_ENERGY = 1e-4
"""Fraction of the encountered elevation's variance its direct sum may leave out (ship speed > 0):
an amplitude error of about 1 % of its standard deviation (the filters never see it); the hull's responses keep
:data:`shipekf.sea.waves.DROP_ENERGY`."""

STREAMS = ("waves", "gyro", "accel", "mag")
"""Independent random streams spawned from the seed, in this order."""


@dataclass(frozen=True, eq=False)
class Simulation:
    """Truth and simulated measurements of one run.

    Attributes
    ----------
    t : ndarray (N,)
        Time (s), ``arange(N) / fs``.
    eta : ndarray (N,)
        Wave elevation at the centre of rotation (m).
    euler : ndarray (N, 3)
        True roll, pitch, yaw (rad).
    euler_rate : ndarray (N, 3)
        Their time derivatives (rad/s).
    omega : ndarray (N, 3)
        True body rates p, q, r (rad/s).
    position : ndarray (N, 3)
        Surge, sway, heave of the centre of rotation, earth frame (m); zero for ``eq38``.
    force : ndarray (N, 3)
        True specific force at the sensor, body frame (m/s^2).
    gyro_bias : ndarray (N, 3)
        True gyro bias (rad/s).
    accel_bias : ndarray (3,)
        True accelerometer bias (m/s^2).
    imu : ImuData
        The simulated readings.
    scenario : Scenario
    seed : int
    """

    t: np.ndarray
    eta: np.ndarray
    euler: np.ndarray
    euler_rate: np.ndarray
    omega: np.ndarray
    position: np.ndarray
    force: np.ndarray
    gyro_bias: np.ndarray
    accel_bias: np.ndarray
    imu: ImuData
    scenario: Scenario
    seed: int

    def heave_at(self, point=(0.0, 0.0, 0.0)) -> np.ndarray:
        """Heave of a body-frame point, shape (N,) m, positive up.

        The vertical displacement of the point from where it is in calm water:
        ``position[:, 2] + (R point)_z - point_z``, with ``R`` the true attitude and ``point``
        (m) relative to the centre of rotation, each coordinate in [-200, 200].  A point off
        the centre sinks or rises on average as the hull rolls and pitches
        (:math:`(R\\mathbf p)_z - p_z` is second order in the angles, with a non-zero mean):
        that mean is invisible to an accelerometer, so a heave estimate is compared with this
        truth less its mean.
        """
        p = np.asarray(check_vector("point", point, 3, -200.0, 200.0))
        return self.position[:, 2] + (cv.rotation_matrix(self.euler) @ p)[:, 2] - p[2]

    def to_frame(self) -> pd.DataFrame:
        """Truth and readings as a DataFrame with unit-suffixed columns, indexed by row."""
        cols = {"t_s": self.t, "eta_m": self.eta}
        for i, a in enumerate(("roll", "pitch", "yaw")):
            cols[f"{a}_rad"] = self.euler[:, i]
        for i, a in enumerate("pqr"):
            cols[f"{a}_rad_s"] = self.omega[:, i]
        for i, a in enumerate("pqr"):
            cols[f"bias_{a}_rad_s"] = self.gyro_bias[:, i]
        for i, a in enumerate("xyz"):
            cols[f"pos_{a}_m"] = self.position[:, i]
        for i, a in enumerate("xyz"):
            cols[f"gyro_{a}_rad_s"] = self.imu.gyro[:, i]
        for i, a in enumerate("xyz"):
            cols[f"acc_{a}_m_s2"] = self.imu.accel[:, i]
        if self.imu.mag is not None:
            for i, a in enumerate("xyz"):
                cols[f"mag_{a}"] = self.imu.mag[:, i]
        return pd.DataFrame(cols)


def _seed_streams(seed) -> dict:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed = {seed!r} must be a non-negative integer")
    children = np.random.SeedSequence(int(seed)).spawn(len(STREAMS))
    return {name: np.random.Generator(np.random.PCG64(s)) for name, s in zip(STREAMS, children)}


def simulate(scenario: Scenario, seed: int = 0) -> Simulation:
    """Simulate one run of ``scenario`` with random seed ``seed`` (a non-negative integer).

    The same scenario and seed give bit-identical arrays.  Wave phases, gyro errors and
    accelerometer errors come from independent streams spawned from ``seed``.
    """
    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario must be a shipekf.Scenario, got {type(scenario).__name__}")
    rng = _seed_streams(seed)
    n, fs = scenario.n_samples, scenario.fs
    ship = scenario.ship
    comp = waves.wave_components(scenario.sea, n, fs, rng["waves"])
    H = np.vstack([np.ones((1, comp.f.size)), shipmod.transfer(ship, comp.f)])  # eta + 6 channels
    fe = None
    if ship.model in ("rao", "table") and ship.speed > 0.0:
        fe = shipmod.encounter_frequency(comp.f, ship.speed, ship.heading_deg)
    y = waves.synthesize(comp, H if fe is None else H[1:], n, fs, freq_e=fe, derivatives=2)
    if fe is not None:
        y = np.concatenate([np.zeros((3, 1, n)), y], axis=1)
    eta = y[0, 0]
    if fe is not None:
        # the elevation's f^-5 tail (and its derivatives, unused) would keep every component
        # in the direct sum; the encountered elevation is summed apart, to 1e-4 of its variance
        eta = waves.synthesize(comp, H[:1], n, fs, freq_e=fe, derivatives=0, drop_energy=ETA_DROP_ENERGY)[0, 0]
    euler = y[0, 1:4].T.copy()
    euler[:, 2] += math.radians(ship.mean_yaw_deg)
    euler_rate, euler_acc = y[1, 1:4].T, y[2, 1:4].T
    position, accel_n = y[0, 4:7].T, y[2, 4:7].T
    omega = cv.body_rates_from_euler_rates(euler, euler_rate)
    sensor = scenario.sensor
    if sensor.accel_model == "gravity":
        force = cv.specific_force(euler)
    else:
        omega_dot = cv.body_accel_from_euler(euler, euler_rate, euler_acc)
        r = np.asarray(sensor.lever_arm)
        force = (cv.specific_force(euler, accel_n) + np.cross(omega_dot, r)
                 + np.cross(omega, np.cross(omega, r)))
    gyro, accel, errors = measure(sensor, omega, force, fs, rng["gyro"], rng["accel"])
    mag = measure_mag(sensor, euler, rng["mag"])  # None unless sensor.mag_model == "earth"
    t = np.arange(n) / fs
    return Simulation(t=t, eta=eta, euler=euler, euler_rate=euler_rate, omega=omega,
                      position=position, force=force, gyro_bias=errors.gyro_bias,
                      accel_bias=errors.accel_bias, imu=ImuData(t, gyro, accel, mag),
                      scenario=scenario, seed=int(seed))


def simulate_batch(scenario, seeds: Iterable[int]):
    """``(imus, truth_euler (B, N, 3), truth_bias (B, N, 3))`` of ``scenario`` on ``seeds``,
    keeping of each simulation only what the filters and metrics need."""


    imus, te, tb = [], [], []
    for s in seeds:
        sim = simulate(scenario, s)
        imus.append(sim.imu)
        te.append(sim.euler)
        tb.append(sim.gyro_bias)
    return imus, np.stack(te), np.stack(tb)


REPRESENTATIVE_SEEDS = tuple(range(20))
"""The seeds :func:`representative_seed` chooses from: the book's comparison seeds."""


def representative_seed(scenario, seeds: Iterable[int] = REPRESENTATIVE_SEEDS) -> int:
    """The seed of ``seeds`` with the most ordinary gyro turn-on bias, for single-run figures.

    The book's figures of one run show one draw of the sensor errors; a draw far in a tail
    (a turn-on bias of several standard deviations) makes that run's yaw and bias errors
    unlike the typical run's.  For each axis, the seeds are ranked by the absolute value of
    their turn-on bias on that axis; the chosen seed is the one whose ranks are all closest to
    the middle (smallest largest distance from the median rank; the smaller seed on a tie).
    It looks at the simulated sensor only, not at any filter.

    Parameters
    ----------
    scenario : shipekf.Scenario
    seeds : iterable of int
        At least one non-negative integer.

    Returns
    -------
    int
    """
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("seeds is empty; give at least one seed")
    # the turn-on bias is the first draw of each run's gyro stream (sensors.imu.measure)
    b0 = np.abs(np.array([draw_gyro_bias(scenario.sensor, 1, scenario.fs, _seed_streams(s)["gyro"])[0]
                          for s in seeds]))                                       # (S, 3)
    ranks = b0.argsort(axis=0, kind="stable").argsort(axis=0, kind="stable")
    spread = np.abs(ranks - (len(seeds) - 1) / 2.0).max(axis=1)
    order = sorted(range(len(seeds)), key=lambda i: (spread[i], seeds[i]))
    return seeds[order[0]]
