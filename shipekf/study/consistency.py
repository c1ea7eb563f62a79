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
per-step sums of :class:`shipekf.filters.batch.BatchMetrics`.

A tuning for consistency
------------------------
:func:`shipekf.study.tuning.proposed_ekf_config` changes four settings of the paper's filter, each for a stated
reason (the chapter "Sea states" measures the effect):

* *Q of the angles* = the gyro's angle random walk :math:`N_g^2` (rad²/s), the variance the
  integrated gyro noise really adds per second, instead of the paper's
  (0.05 deg/sqrt(s))² for roll and pitch and (0.5 deg/sqrt(s))² for yaw.
* *P0 of the biases* = the turn-on bias the simulation draws
  (``gyro_turn_on_bias`` of :class:`shipekf.SensorSpec`), instead of 1 deg/s.
* *No yaw measurement* (``yaw_source="none"``).  The gyro-integrated yaw integrates the same
  raw gyro the prediction uses, so its innovation is :math:`\int \hat b_r\,dt` and it drives
  :math:`\hat b_r` to zero with a confidence the data do not carry; its error,
  :math:`\int b_r\,dt`, is not independent of the state error, which no R can express.
* *R of roll and pitch* = ``r_scale`` times the equivalent-white value
  :func:`shipekf.study.noise_model.accel_angle_r_std`.  The equivalent-white variance matches the
  accelerometer error's spectral level *in the wave band*; the error
  (:math:`\approx\tau_g\dot\phi`) has almost no power below it, where a filter as slow as
  this one averages, so the filter's P comes out too large.  No diagonal R can make both
  tests pass: the R that makes the *estimation* error consistent is far larger than the
  per-sample error variance that the *innovations* show (coloured measurement error).
  ``r_scale`` is calibrated (:func:`shipekf.study.tuning.calibrate_r_scale`) so that the roll/pitch NEES averages
  its 2 degrees of freedom on seeds kept apart from the comparison ones.
"""
from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import stats

from shipekf.core.validate import check_range
from shipekf.study.metrics import mean_ci

LEVEL = 0.95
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


def runs_summary(values, dof: int, level: float = LEVEL) -> dict:
    """The chi-square test of M runs' NEES (or NIS), given per run and per step.

    Parameters
    ----------
    values : array_like, shape (M, N)
        The statistic of each of M >= 2 independent runs at each of N steps (the steps to be
        scored), chi-square with ``dof`` degrees of freedom for a consistent filter.
    dof : int
        Its degrees of freedom.
    level : float
        Two-sided probability of the band (default 0.95).

    Returns
    -------
    dict
        ``n_runs``; ``lo``, ``hi``, the band of the M-run average divided by ``dof``
        (:func:`chi2_bounds`); ``ratio``, the mean over steps of the M-run average divided by
        ``dof`` (1 when consistent); ``run_lo`` and ``run_hi``, the ``level`` t-interval of the M
        per-run means divided by ``dof`` (each run's mean is one independent value, however
        correlated its steps are); ``run_max``, the largest of them; and the fractions of the
        steps at which the M-run average is ``below``, ``inside`` and ``above`` the band.
    """
    v = np.asarray(values, dtype=float)
    if v.ndim != 2 or v.shape[0] < 2 or v.shape[1] < 1:
        raise ValueError(f"values must have shape (M, N) with M >= 2 runs and N >= 1 steps, got {v.shape}")
    if not np.isfinite(v).all():
        raise ValueError("values must be finite")
    dof = int(check_range("dof", dof, 1, None))
    m_runs = v.shape[0]
    lo, hi = chi2_bounds(dof, m_runs, level)
    avg = v.mean(axis=0)
    per_run = v.mean(axis=1) / dof
    _, run_lo, run_hi = mean_ci(per_run, level)
    return {"n_runs": m_runs, "lo": lo / dof, "hi": hi / dof, "ratio": float(avg.mean()) / dof,
            "run_lo": run_lo, "run_hi": run_hi, "run_max": float(per_run.max()), **fractions(avg, lo, hi)}


def runs_row(res: dict) -> dict:
    """One table row of a NEES test, for the book's tables.

    Parameters
    ----------
    res : dict
        :func:`runs_summary`'s result.

    Returns
    -------
    dict
        ``"NEES / dof"`` (float, 3 decimals), ``"95 % interval of the run means"`` and
        ``"% of samples inside / above / below"`` (text), ``"n runs"`` (int).
    """
    return {"NEES / dof": round(float(res["ratio"]), 3),
            "95 % interval of the run means": f"{res['run_lo']:.3f} to {res['run_hi']:.3f}",
            "% of samples inside / above / below":
                f"{100 * res['inside']:.2f} / {100 * res['above']:.1f} / {100 * res['below']:.1f}",
            "n runs": int(res["n_runs"])}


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
    metrics : shipekf.filters.batch.BatchMetrics
        From :func:`shipekf.filters.batch.ekf_batch_metrics` on M runs.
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


