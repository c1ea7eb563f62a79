r"""Filter consistency: NEES and NIS against chi-square bounds, and a consistent tuning.

Tests (Bar-Shalom, Li & Kirubarajan 2001, Sec. 5.4)
---------------------------------------------------
A filter is *consistent* when its errors match its own covariances.  With M independent
Monte Carlo runs, the M-run average at step k of the normalised estimation error squared
:math:`\epsilon_k = \tilde{\mathbf x}_k^T P_k^{-1}\tilde{\mathbf x}_k` (n states) and of the
normalised innovation squared :math:`\nu_k = \mathbf y_k^T S_k^{-1}\mathbf y_k` (m measurements),

.. math:: \bar\epsilon_k = \frac1M\sum_{i=1}^M \epsilon_k^{(i)}, \qquad
          M\bar\epsilon_k \sim \chi^2_{Mn},

lies, for a consistent filter, inside :math:`[\chi^2_{Mn}(0.025),\ \chi^2_{Mn}(0.975)]/M` at
about 95 % of the steps (likewise :math:`\bar\nu_k` with :math:`Mm` degrees of freedom).
An average above the band means the filter is over-confident (P too small), below it
pessimistic (P too large).  The tests are run on the full state (n = 6), on roll and pitch
alone (n = 2) and on the innovations (m = 3, or 2 without the yaw measurement), from the
per-step sums of :class:`shipekf.batch.BatchMetrics`.

A tuning for consistency
------------------------
:func:`proposed_ekf_config` changes four settings of the paper's filter, each for a stated
reason (the chapter "Sea states" measures the effect):

* *Q of the angles* = the gyro's angle random walk :math:`N_g^2` (rad²/s), the variance the
  integrated gyro noise really adds per second, instead of the paper's
  (0.05 deg/sqrt(s))² for roll and pitch and (0.5 deg/sqrt(s))² for yaw.
* *P0 of the biases* = the turn-on bias the simulation draws
  (:attr:`shipekf.sensor.SensorSpec.gyro_turn_on_bias`), instead of 1 deg/s.
* *No yaw measurement* (``yaw_source="none"``).  The gyro-integrated yaw integrates the same
  raw gyro the prediction uses, so its innovation is :math:`\int \hat b_r\,dt` and it drives
  :math:`\hat b_r` to zero with a confidence the data do not carry; its error,
  :math:`\int b_r\,dt`, is not independent of the state error, which no R can express.
* *R of roll and pitch* = ``r_scale`` times the equivalent-white value
  :func:`shipekf.tuning.accel_angle_r_std`.  The equivalent-white variance matches the
  accelerometer error's spectral level *in the wave band*; the error
  (:math:`\approx\tau_g\dot\phi`) has almost no power below it, where a filter as slow as
  this one averages, so the filter's P comes out too large.  No diagonal R can make both
  tests pass: the R that makes the *estimation* error consistent is far larger than the
  per-sample error variance that the *innovations* show (coloured measurement error).
  ``r_scale`` is calibrated (:func:`calibrate_r_scale`) so that the roll/pitch NEES averages
  its 2 degrees of freedom on seeds kept apart from the comparison ones.
"""
from __future__ import annotations

from typing import Iterable, Sequence

import numpy as np
import pandas as pd
from scipy import stats

from ._validate import check_range

LEVEL = 0.95
PROPOSED_R_SCALE = 0.41
"""Default ``r_scale`` of :func:`proposed_ekf_config`: :func:`calibrate_r_scale` on the paper
scenario (Beaufort 6), seeds 1000-1019, rounded to two decimals."""
CALIBRATION_SEEDS = tuple(range(1000, 1020))
"""Seeds used to calibrate ``r_scale`` (the comparison uses 0-19)."""
TESTS = {"nees": "full state", "nees_att": "roll and pitch", "nis": "innovations"}


def chi2_bounds(dof: int, n_runs: int, level: float = LEVEL) -> tuple[float, float]:
    """Two-sided ``level`` bounds of the M-run average of a chi-square(``dof``) statistic.

    ``chi2.ppf([(1 - level)/2, (1 + level)/2], n_runs * dof) / n_runs``.
    """
    dof = int(check_range("dof", dof, 1, None))
    n_runs = int(check_range("n_runs", n_runs, 1, None))
    level = check_range("level", level, 0.0, 1.0, lo_open=True, hi_open=True)
    lo, hi = stats.chi2.ppf([(1.0 - level) / 2.0, (1.0 + level) / 2.0], n_runs * dof) / n_runs
    return float(lo), float(hi)


def run_average(sum_t, n_runs: int) -> np.ndarray:
    """Per-step M-run average ``sum_t / n_runs`` (e.g. ``BatchMetrics.nees_sum_t``)."""
    return np.asarray(sum_t, dtype=float) / int(check_range("n_runs", n_runs, 1, None))


def fractions(values, lo: float, hi: float) -> dict:
    """Fractions of ``values`` below ``lo``, inside ``[lo, hi]`` and above ``hi``."""
    v = np.asarray(values, dtype=float).ravel()
    if v.size == 0:
        raise ValueError("values is empty")
    below, above = float(np.mean(v < lo)), float(np.mean(v > hi))
    return {"below": below, "inside": 1.0 - below - above, "above": above}


def _dof(metrics, key: str) -> int:
    return {"nees": 6, "nees_att": 2, "nis": metrics.m}[key]


def per_step(metrics, key: str) -> np.ndarray:
    """M-run average per step of ``key`` ("nees", "nees_att" or "nis") from BatchMetrics.

    The NIS has no value at step 0 (no update there); it is NaN.
    """
    if key not in TESTS:
        raise ValueError(f"key = {key!r}; allowed: {', '.join(TESTS)}")
    avg = run_average(getattr(metrics, f"{key}_sum_t"), metrics.nees.size)
    if key == "nis":
        avg = avg.copy()
        avg[0] = np.nan
    return avg


def consistency_tests(metrics, level: float = LEVEL) -> dict:
    """The three chi-square tests of a batch of M runs (module docstring).

    Parameters
    ----------
    metrics : shipekf.batch.BatchMetrics
        From :func:`shipekf.batch.ekf_batch_metrics` on M runs.
    level : float
        Two-sided probability of the bounds (default 0.95).

    Returns
    -------
    dict
        ``{"nees": {...}, "nees_att": {...}, "nis": {...}}``, each with ``dof``, ``n_runs``,
        ``lo`` and ``hi`` (bounds of the M-run average), ``mean`` (its mean over steps; the
        NIS from step 1), ``ratio`` (``mean / dof``: 1 when consistent, above 1
        over-confident, below pessimistic) and the fractions of steps ``below``, ``inside``
        and ``above`` the bounds.
    """
    m_runs = int(metrics.nees.size)
    out = {}
    for key in TESTS:
        dof = _dof(metrics, key)
        avg = per_step(metrics, key)
        avg = avg[np.isfinite(avg)]
        lo, hi = chi2_bounds(dof, m_runs, level)
        out[key] = {"dof": dof, "n_runs": m_runs, "lo": lo, "hi": hi, "mean": float(avg.mean()),
                    "ratio": float(avg.mean()) / dof, **fractions(avg, lo, hi)}
    return out


def tests_frame(tests: dict) -> pd.DataFrame:
    """:func:`consistency_tests`' dict as a table, one row per test."""
    return pd.DataFrame.from_dict(tests, orient="index").rename_axis("test")


# ---------------------------------------------------------------------------- the proposed tuning
def proposed_ekf_config(scenario, r_scale: float = PROPOSED_R_SCALE):
    """The tuning proposed for consistency (module docstring), for ``scenario``.

    Parameters
    ----------
    scenario : shipekf.Scenario
        Its sensor gives the angle random walk and the turn-on bias; its sea, ship, rate and
        EKF low-pass give the equivalent-white R (:func:`shipekf.tuning.accel_angle_r_std`).
    r_scale : float
        Factor on that R's standard deviations, in (0, 10].

    Returns
    -------
    EkfConfig
        ``scenario.ekf`` with Q's angle intensities = N_g², P0's biases = the turn-on bias
        (at least 1e-6 rad/s), R = r_scale x equivalent-white, and ``yaw_source="none"``.
    """
    from .tuning import accel_angle_r_std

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
    """:func:`shipekf.batch.ekf_batch_metrics` of ``scenario`` on ``seeds``.

    ``config`` defaults to ``scenario.ekf``; ``data`` = ``(imus, truth_euler, truth_bias)``
    from an earlier call of :func:`simulate_batch` avoids simulating again.
    """
    from .batch import ekf_batch_metrics

    imus, te, tb = simulate_batch(scenario, seeds) if data is None else data
    return ekf_batch_metrics(imus, te, tb, scenario.ekf if config is None else config)


def simulate_batch(scenario, seeds: Iterable[int]):
    """``(imus, truth_euler (B, N, 3), truth_bias (B, N, 3))`` of ``scenario`` on ``seeds``,
    keeping of each simulation only what the filters and metrics need."""
    from .simulate import simulate

    imus, te, tb = [], [], []
    for s in seeds:
        sim = simulate(scenario, s)
        imus.append(sim.imu)
        te.append(sim.euler)
        tb.append(sim.gyro_bias)
    return imus, np.stack(te), np.stack(tb)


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
