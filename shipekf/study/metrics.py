r"""Error metrics: RMSE per axis, comparison tables, confidence intervals, error spectra.

RMSE of axis :math:`j` over :math:`N` samples, with the yaw error wrapped to
:math:`[-\pi, \pi)`:

.. math:: \mathrm{RMSE}_j = \sqrt{\tfrac1N\textstyle\sum_k e_{kj}^2},\qquad
          e_{kj} = \hat x_{kj} - x_{kj}.

Over independent runs (seeds) with values :math:`v_1..v_n`, :func:`mean_ci` gives the
Student-t interval :math:`\bar v \pm t_{n-1,(1+\ell)/2}\, s/\sqrt n`.

Error spectra (:func:`error_psd`) are Welch estimates (one-sided, rad^2/Hz);
:func:`psd_slope_db_per_decade` fits :math:`10\log_{10}P = a + m\log_{10}f` by least
squares over a band, so white noise gives :math:`m = 0` and a random walk
(:math:`P \propto f^{-2}`) gives :math:`m = -20` dB/decade.
"""
from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import signal, stats

from shipekf.core.conventions import wrap_angle
from shipekf.core.validate import check_range

AXES = ("roll", "pitch", "yaw")


def rmse(est, truth) -> np.ndarray:
    """Root-mean-square error per axis, yaw (column 2) wrapped.

    Parameters
    ----------
    est, truth : array_like, shape (N, 3)
        Roll, pitch, yaw (rad).

    Returns
    -------
    ndarray, shape (3,)
        RMSE (rad).
    """
    e = np.asarray(est, dtype=float)
    x = np.asarray(truth, dtype=float)
    if e.shape != x.shape or e.ndim != 2 or e.shape[1] != 3:
        raise ValueError(f"est {e.shape} and truth {x.shape} must both have shape (N, 3)")
    err = e - x
    err[:, 2] = wrap_angle(err[:, 2])
    return np.sqrt(np.mean(err**2, axis=0))


def compare(sim, estimates: dict) -> pd.DataFrame:
    """RMSE of several estimates of one simulation, as a tidy table.

    Parameters
    ----------
    sim : Simulation
        Its ``euler`` (N, 3) is the truth.
    estimates : dict
        Estimator name (str) -> estimate: an `Estimate`, or Euler angles (N, 3) in rad.  An array of
        shape (N, 2) (roll, pitch only, e.g. accelerometer angles) gives no yaw row.

    Returns
    -------
    pandas.DataFrame
        Columns ``estimator``, ``axis``, ``rmse_rad``, ``rmse_deg``.
    """
    rows = []
    for name, est in estimates.items():
        e = np.asarray(getattr(est, "euler", est), dtype=float)
        m = e.shape[1] if e.ndim == 2 else 0
        if m not in (2, 3) or e.shape[0] != sim.euler.shape[0]:
            raise ValueError(f"estimate {name!r} has shape {e.shape}; allowed: ({sim.euler.shape[0]}, 2 or 3)")
        full = np.column_stack([e, sim.euler[:, 2:3]]) if m == 2 else e
        r = rmse(full, sim.euler)[:m]
        for axis, v in zip(AXES, r):
            rows.append({"estimator": name, "axis": axis, "rmse_rad": float(v),
                         "rmse_deg": float(np.degrees(v))})
    return pd.DataFrame(rows, columns=["estimator", "axis", "rmse_rad", "rmse_deg"])


def mean_ci(values, level: float = 0.95) -> tuple[float, float, float]:
    """Mean and Student-t confidence interval of independent values.

    Parameters
    ----------
    values : array_like, shape (n,)
        n >= 2 finite values.
    level : float
        Confidence level, in (0, 1).

    Returns
    -------
    (mean, lo, hi) : tuple of float
    """
    level = check_range("level", level, 0.0, 1.0, lo_open=True, hi_open=True)
    v = np.asarray(values, dtype=float).ravel()
    if v.size < 2 or not np.isfinite(v).all():
        raise ValueError(f"values must be at least 2 finite numbers, got {v.size} values")
    mean = float(v.mean())
    half = float(stats.t.ppf(0.5 + level / 2.0, v.size - 1) * v.std(ddof=1) / np.sqrt(v.size))
    return mean, mean - half, mean + half


def proportion_ci(k: int, n: int, level: float = 0.95) -> tuple[float, float, float]:
    """A proportion k/n with its Wilson score confidence interval (``scipy.stats.binomtest``).

    Parameters
    ----------
    k, n : int
        Successes and trials, 0 <= k <= n, n >= 1.
    level : float
        Confidence level, in (0, 1).

    Returns
    -------
    (p, lo, hi) : tuple of float
        In [0, 1].
    """
    level = check_range("level", level, 0.0, 1.0, lo_open=True, hi_open=True)
    if isinstance(k, bool) or isinstance(n, bool) or int(k) != k or int(n) != n or not 0 <= k <= n or n < 1:
        raise ValueError(f"k = {k!r}, n = {n!r}: need integers with 0 <= k <= n and n >= 1")
    ci = stats.binomtest(int(k), int(n)).proportion_ci(confidence_level=level, method="wilson")
    return float(k) / float(n), float(ci.low), float(ci.high)


def moving_rms(x, fs: float, window_s: float) -> np.ndarray:
    r"""Centred moving RMS of a signal over ``window_s`` seconds, ignoring NaN samples.

    Parameters
    ----------
    x : array_like, shape (N,)
        The signal (any unit); NaN where it is missing.
    fs : float
        Sampling rate (Hz), > 0.
    window_s : float
        Window length (s), > 0; at least one sample.

    Returns
    -------
    ndarray, shape (N,)
        :math:`\sqrt{\overline{x^2}}` over the window around each sample (same unit as
        ``x``), NaN where the window holds no valid sample.  The window is shortened at the ends
        (``scipy.ndimage.uniform_filter1d`` with ``mode="constant"``, normalised by the number of
        valid samples).
    """
    from scipy.ndimage import uniform_filter1d

    fs = check_range("fs", fs, 0.0, None, lo_open=True)
    window_s = check_range("window_s", window_s, 0.0, None, lo_open=True)
    x = np.asarray(x, dtype=float)
    if x.ndim != 1:
        raise ValueError(f"x must be one-dimensional, got shape {x.shape}")
    n = max(1, int(round(window_s * fs)))
    ok = np.isfinite(x)
    num = uniform_filter1d(np.where(ok, x * x, 0.0), n, mode="constant")
    den = uniform_filter1d(ok.astype(float), n, mode="constant")
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 1e-12, np.sqrt(np.maximum(num, 0.0) / np.where(den > 1e-12, den, 1.0)), np.nan)


def error_psd(err, fs: float, nperseg: int | None = None):
    """Welch power spectral density of an error signal.

    Parameters
    ----------
    err : array_like, shape (N,) or (N, k)
        Error (rad), sampled uniformly at ``fs``; columns are separate signals.
    fs : float
        Sampling rate (Hz), > 0.
    nperseg : int, optional
        Welch segment length; default min(N, 1024).

    Returns
    -------
    f : ndarray, shape (F,)
        Frequencies (Hz).
    Pxx : ndarray, shape (F,) or (F, k)
        One-sided PSD (rad^2/Hz).
    """
    fs = check_range("fs", fs, 0.0, None, lo_open=True)
    e = np.asarray(err, dtype=float)
    if e.ndim not in (1, 2) or e.shape[0] < 2:
        raise ValueError(f"err has shape {e.shape}; allowed: (N,) or (N, k) with N >= 2")
    n = e.shape[0]
    nperseg = min(n, 1024) if nperseg is None else int(check_range("nperseg", nperseg, 2, n))
    f, P = signal.welch(e, fs=fs, nperseg=nperseg, axis=0)
    return f, P


def psd_fit_db(f, P, f_lo: float, f_hi: float) -> tuple[float, float]:
    r"""Least-squares line :math:`10\log_{10}P = a + m\log_{10}f` over [f_lo, f_hi].

    Parameters
    ----------
    f : array_like, shape (F,)
        Frequencies (Hz).
    P : array_like, shape (F,)
        PSD (any unit), > 0 in the band.
    f_lo, f_hi : float
        Band edges (Hz), 0 < f_lo < f_hi; at least 2 frequencies must fall inside.

    Returns
    -------
    slope : float
        m (dB/decade).
    intercept : float
        a (dB re 1 unit of P at 1 Hz).
    """
    f = np.asarray(f, dtype=float)
    P = np.asarray(P, dtype=float)
    if f.shape != P.shape or f.ndim != 1:
        raise ValueError(f"f {f.shape} and P {P.shape} must be 1-D of the same length")
    f_lo = check_range("f_lo", f_lo, 0.0, None, lo_open=True)
    f_hi = check_range("f_hi", f_hi, f_lo, None, lo_open=True)
    band = (f >= f_lo) & (f <= f_hi)
    if band.sum() < 2:
        raise ValueError(f"[f_lo, f_hi] = [{f_lo:g}, {f_hi:g}] Hz holds {band.sum()} frequencies; need >= 2")
    if (P[band] <= 0).any():
        raise ValueError("P must be > 0 in [f_lo, f_hi]")
    slope, intercept = np.polyfit(np.log10(f[band]), 10.0 * np.log10(P[band]), 1)
    return float(slope), float(intercept)


def psd_slope_db_per_decade(f, P, f_lo: float, f_hi: float) -> float:
    """Slope m (dB/decade) of :func:`psd_fit_db`; same parameters."""
    return psd_fit_db(f, P, f_lo, f_hi)[0]


def group_mean_ci(values, groups, level: float = 0.95) -> tuple[np.ndarray, np.ndarray]:
    """:func:`mean_ci` of ``values`` within each distinct value of ``groups``.

    Parameters
    ----------
    values, groups : array_like, shape (N,)
        The values (e.g. one RMSE per run) and the group of each (e.g. its Beaufort number).
    level : float
        Confidence level, in (0, 1).

    Returns
    -------
    keys : ndarray, shape (G,)
        The distinct groups, sorted.
    stats : ndarray, shape (G, 3)
        Mean, lower and upper bound of each group's interval.
    """
    v = np.asarray(values, dtype=float)
    g = np.asarray(groups)
    if v.shape != g.shape or v.ndim != 1:
        raise ValueError(f"values {v.shape} and groups {g.shape} must be 1-D of the same length")
    keys = np.unique(g)
    return keys, np.array([mean_ci(v[g == k], level) for k in keys]).reshape(len(keys), 3)
