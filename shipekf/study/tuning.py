r"""Tuning on training seeds: the complementary filter's tau and the consistent EKF's R scale.

Every free parameter the book tunes is tuned here, on seeds kept apart from the ones it is
scored on (:data:`CALIBRATION_SEEDS`; the comparisons use seeds 0-19).

* :func:`tune_cf_tau`: the complementary filter's time constant, by grid search.
* :func:`proposed_ekf_config`: the tuning proposed for consistency (the paper's filter
  with four settings changed, :mod:`shipekf.study.consistency` says why), and
  :func:`calibrate_r_scale`, the factor on its R that makes the roll/pitch NEES average
  its degrees of freedom.
"""
from __future__ import annotations

from typing import Iterable, Sequence

import numpy as np
import pandas as pd

from shipekf.core.conventions import wrap_angle
from shipekf.core.validate import check_range
from shipekf.filters.complementary import complementary_angles
from shipekf.filters.measurements import accel_angles
from shipekf.study.simulation import simulate_batch


def tune_cf_tau(scenario, seeds, taus) -> pd.DataFrame:
    """Roll and pitch RMSE of the complementary filter over a grid of time constants.

    Parameters
    ----------
    scenario : shipekf.Scenario
        Simulated with :func:`shipekf.simulate`; its ``cf`` low-pass settings are used.
    seeds : iterable of int
        Simulation seeds (use seeds not used for the comparison).
    taus : array_like, shape (T,)
        Time constants (s), each in (0, 1e4].

    Returns
    -------
    pandas.DataFrame
        One row per (seed, tau): ``seed``, ``tau_s``, ``rmse_roll_rad``,
        ``rmse_pitch_rad``, ``rmse_sum_rad`` (roll + pitch).  The tuned tau minimises
        the mean of ``rmse_sum_rad`` over seeds:
        ``grid.groupby("tau_s").rmse_sum_rad.mean().idxmin()``.
    """
    from shipekf.study.simulation import simulate

    taus = np.array([check_range("tau", t, 0.0, 1e4, lo_open=True)
                     for t in np.atleast_1d(taus).tolist()])
    cf = scenario.cf
    rows = []
    for seed in seeds:
        sim = simulate(scenario, seed)
        acc = accel_angles(sim.imu.accel, sim.imu.fs, cf.lowpass_hz, cf.lowpass_order)
        euler = complementary_angles(sim.imu.gyro, acc, sim.imu.dt, taus)
        err = wrap_angle(euler[:, :, :2] - sim.euler[:, None, :2])
        rmse = np.sqrt(np.mean(err**2, axis=0))  # (T, 2)
        for tau, (r, p) in zip(taus, rmse):
            rows.append({"seed": int(seed), "tau_s": float(tau), "rmse_roll_rad": r,
                         "rmse_pitch_rad": p, "rmse_sum_rad": r + p})
    return pd.DataFrame(rows)


PROPOSED_R_SCALE = 0.41
"""Default ``r_scale`` of :func:`proposed_ekf_config`, the result of :func:`calibrate_r_scale` on
the paper scenario (Beaufort 6), seeds 1000-1019, rounded to two decimals; the chapter *Sea
states* (notebooks/07-sea-states) runs that calibration."""


CALIBRATION_SEEDS = tuple(range(1000, 1020))
"""Seeds used to calibrate ``r_scale`` (the comparison uses 0-19)."""


def proposed_ekf_config(scenario, r_scale: float = PROPOSED_R_SCALE):
    """The tuning proposed for consistency (module docstring), for ``scenario``.

    Parameters
    ----------
    scenario : shipekf.Scenario
        Its sensor gives the angle random walk and the turn-on bias; its sea, ship, rate and
        EKF low-pass give the equivalent-white R (:func:`shipekf.study.noise_model.accel_angle_r_std`).
    r_scale : float
        Factor on that R's standard deviations, in (0, 10].

    Returns
    -------
    EkfConfig
        ``scenario.ekf`` with Q's angle intensities = N_g², P0's biases = the turn-on bias
        (at least 1e-6 rad/s), R = r_scale x equivalent-white, and ``yaw_source="none"``.
    """
    from shipekf.study.noise_model import accel_angle_r_std

    r_scale = check_range("r_scale", r_scale, 0.0, 10.0, lo_open=True)
    ekf, sensor = scenario.ekf, scenario.sensor
    arw2 = sensor.gyro_noise_density**2
    q = (arw2,) * 3 + tuple(ekf.q_psd[3:])
    b0 = max(sensor.gyro_turn_on_bias, 1e-6)
    p0 = tuple(ekf.p0_std[:3]) + (b0,) * 3
    r = r_scale * accel_angle_r_std(scenario)
    return ekf.replace(q_psd=q, p0_std=p0, r_std=(float(r[0]), float(r[1]), ekf.r_std[2]),
                       yaw_source="none")


def batch_metrics(scenario, seeds: Iterable[int], config=None, data=None):
    """:func:`shipekf.filters.batch.ekf_batch_metrics` of ``scenario`` on ``seeds``.

    ``config`` defaults to ``scenario.ekf``; ``data`` = ``(imus, truth_euler, truth_bias)``
    from an earlier call of :func:`shipekf.study.simulation.simulate_batch` avoids simulating again.
    """
    from shipekf.filters.batch import ekf_batch_metrics

    imus, te, tb = simulate_batch(scenario, seeds) if data is None else data
    return ekf_batch_metrics(imus, te, tb, scenario.ekf if config is None else config)


def calibrate_r_scale(scenario, seeds: Sequence[int] = CALIBRATION_SEEDS,
                      scales: Sequence[float] = (0.3, 0.4, 0.5, 0.7, 1.0)) -> tuple[float, pd.DataFrame]:
    """The ``r_scale`` at which the roll/pitch NEES of :func:`proposed_ekf_config` averages 2.

    Runs the proposed filter on ``seeds`` for each of ``scales`` (increasing), and
    interpolates log(mean NEES) linearly in log(scale) to the value 2 (the roll/pitch
    degrees of freedom).

    Returns
    -------
    r_scale : float
        The interpolated scale (NaN when 2 is not bracketed by the grid).
    grid : pandas.DataFrame
        One row per scale: ``r_scale``, ``nees_att`` (mean over runs and steps),
        ``rmse_roll_deg``, ``rmse_pitch_deg`` (means over runs).
    """
    scales = np.array([check_range("scale", s, 0.0, 10.0, lo_open=True) for s in scales], dtype=float)
    if scales.size < 2 or np.any(np.diff(scales) <= 0):
        raise ValueError("scales must be at least 2 increasing values")
    data = simulate_batch(scenario, seeds)
    rows = []
    for s in scales:
        bm = batch_metrics(scenario, seeds, proposed_ekf_config(scenario, s), data=data)
        rmse = np.degrees(bm.rmse).mean(axis=0)
        rows.append({"r_scale": float(s), "nees_att": float(bm.nees_att.mean()),
                     "rmse_roll_deg": float(rmse[0]), "rmse_pitch_deg": float(rmse[1])})
    grid = pd.DataFrame(rows)
    x, y = np.log(grid["r_scale"].to_numpy()), np.log(grid["nees_att"].to_numpy())
    target = np.log(2.0)
    scale = float("nan")
    for i in range(len(x) - 1):
        if (y[i] - target) * (y[i + 1] - target) <= 0 and y[i] != y[i + 1]:
            scale = float(np.exp(x[i] + (target - y[i]) * (x[i + 1] - x[i]) / (y[i + 1] - y[i])))
            break
    return scale, grid
