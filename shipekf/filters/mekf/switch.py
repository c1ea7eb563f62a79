r"""The hull switch of :func:`shipekf.run_mekf` (``model="auto"``): which of its two models a
record calls for, and when the output may switch.

The filter has a general model (a zero-mean velocity, for any platform) and a hull model (wave
resonators for the sway and surge, the gyro-bias columns at the hull upright), the more accurate
on a hull and made for one.  With ``model="auto"`` it runs the general model over the first
``MekfDesign.hull_window`` seconds and applies :func:`hull_test` to
those samples and that estimate: a hull in a seaway is never at rest, turns slowly and stays
near upright, so over the window

- no sample was detected at rest;
- the 99th percentile of the gyro's magnitude is below ``hull_rate_limit``;
- the estimate's largest tilt (the angle between its body z axis and the vertical) over the
  window's second half is below ``hull_tilt_limit``.

When the test passes, the output is the hull model's (run from the first sample) from the first
sample after the window before which the two models' tilts have agreed for ``hull_settle``
seconds (:func:`tilt_agreement` at most ``hull_settle_level``, :func:`settle_index`), and the
general model's until then, or throughout when they never agree that long.  Nothing from the
scenario or the truth enters: the test reads the gyro, the estimate's tilt and its rest flags,
the agreement the two estimates.  The book's chapter *The MEKF's design* says how the limits
and the wait were chosen.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shipekf.core.conventions import quat_conj, quat_mult

__all__ = ["HullTest", "hull_test", "tilt_agreement", "settle_index", "PROFILES"]

PROFILES = ("general", "hull")
"""The values of ``MekfEstimate.profile``."""


@dataclass(frozen=True)
class HullTest:
    """The hull test's verdict over a record's first window and the three numbers it read.

    Attributes
    ----------
    hull : bool
        All three conditions hold.
    rest_fraction : float
        Share of the window's samples detected at rest, in [0, 1].
    rate_p99 : float
        99th percentile of the gyro's magnitude over the window (rad/s).
    tilt_max : float
        Largest tilt of the estimate over the window's second half (rad).
    n_window : int
        Samples in the window.
    """

    hull: bool
    rest_fraction: float
    rate_p99: float
    tilt_max: float
    n_window: int


def hull_test(gyro, quat, rest, rate_limit: float, tilt_limit: float) -> HullTest:
    """Apply the hull test (module docstring) to a window of samples.

    Parameters
    ----------
    gyro : array_like, shape (N, 3)
        Gyro samples of the window (rad/s).
    quat : array_like, shape (N, 4)
        The general model's attitude over the window, ``[w, x, y, z]`` body to earth.
    rest : array_like of bool, shape (N,)
        Its rest flags over the window.
    rate_limit, tilt_limit : float
        ``MekfDesign.hull_rate_limit`` (rad/s) and ``hull_tilt_limit`` (rad).

    Returns
    -------
    HullTest

    Raises
    ------
    ValueError
        For an empty window or mismatched lengths.
    """
    gyro, quat, rest = np.asarray(gyro, dtype=float), np.asarray(quat, dtype=float), np.asarray(rest, dtype=bool)
    n = gyro.shape[0] if gyro.ndim == 2 else 0
    if (n == 0 or gyro.shape != (n, 3) or quat.shape != (n, 4) or rest.shape != (n,)):
        raise ValueError(f"hull_test needs a non-empty window, gyro (N, 3), quat (N, 4), rest (N,); got gyro "
                         f"{gyro.shape}, quat {quat.shape}, rest {rest.shape}")
    rate_p99 = float(np.percentile(np.linalg.norm(gyro, axis=1), 99.0))
    x, y = quat[n // 2:, 1], quat[n // 2:, 2]
    cos_tilt = 1.0 - 2.0 * (x * x + y * y) / np.einsum("ij,ij->i", quat[n // 2:], quat[n // 2:])
    tilt_max = float(np.arccos(np.clip(cos_tilt, -1.0, 1.0)).max())
    rest_fraction = float(rest.mean())
    hull = rest_fraction == 0.0 and rate_p99 < rate_limit and tilt_max < tilt_limit
    return HullTest(hull=bool(hull), rest_fraction=rest_fraction, rate_p99=rate_p99, tilt_max=tilt_max,
                    n_window=int(n))



def tilt_agreement(quat_a, quat_b, P_a) -> np.ndarray:
    r"""How far apart two attitude estimates' tilts are, in units of the first one's tilt
    covariance: :math:`\delta^T P_a^{-1} \delta / 2`, with :math:`\delta` the horizontal part
    of the earth-frame rotation vector :math:`\operatorname{Log}(R_a R_b^T)` (rad) and
    :math:`P_a` its 2 x 2 covariance block (the MEKF's own error definition), per sample.
    About 1 when the first estimate's covariance is right and the second is exact; large when
    the first is further off than it reports.

    Parameters
    ----------
    quat_a, quat_b : array_like, shape (N, 4)
        Attitudes ``[w, x, y, z]``, body to earth.
    P_a : array_like, shape (N, 2, 2)
        Covariance of the first one's tilt error (rad^2): ``MekfEstimate.error_cov[:, :2, :2]``.

    Returns
    -------
    ndarray, shape (N,)
    """
    qa, qb, P = np.asarray(quat_a, dtype=float), np.asarray(quat_b, dtype=float), np.asarray(P_a, dtype=float)
    n = qa.shape[0] if qa.ndim == 2 else -1
    if n < 0 or qa.shape != (n, 4) or qb.shape != (n, 4) or P.shape != (n, 2, 2):
        raise ValueError(f"tilt_agreement needs quat_a (N, 4), quat_b (N, 4), P_a (N, 2, 2); got {qa.shape}, "
                         f"{qb.shape}, {P.shape}")
    d = quat_mult(qa, quat_conj(qb))
    d = d * np.where(d[:, :1] < 0.0, -1.0, 1.0)
    s = np.linalg.norm(d[:, 1:], axis=1)
    k = np.where(s > 1e-15, 2.0 * np.arctan2(s, d[:, 0]) / np.where(s > 1e-15, s, 1.0), 2.0)
    x, y = d[:, 1] * k, d[:, 2] * k
    a, b, c = P[:, 0, 0], P[:, 0, 1], P[:, 1, 1]
    return (c * x * x - 2.0 * b * x * y + a * y * y) / (a * c - b * b) / 2.0


def settle_index(agreement, t, start: int, hold: float, level: float) -> int | None:
    """The first sample ``k >= start`` before which the agreement has stayed at or below
    ``level`` for ``hold`` seconds: samples ``j..k-1`` all agree and ``t[k-1] - t[j] >= hold``
    (they may begin before ``start``).  ``k`` may be ``len(t)``, one past the last sample;
    None when there is no such ``k``.  Causal: whether ``k`` qualifies reads samples before it
    only.

    Parameters
    ----------
    agreement : array_like, shape (N,)
        :func:`tilt_agreement` per sample (a NaN does not agree).
    t : array_like, shape (N,)
        Sample times (s), increasing.
    start : int
        The first sample the switch may take, in [1, N].
    hold : float
        Seconds, >= 0.
    level : float
        The bound (``MekfDesign.hull_settle_level``).
    """
    a, t = np.asarray(agreement, dtype=float), np.asarray(t, dtype=float)
    n = a.shape[0]
    if a.shape != (n,) or t.shape != (n,) or not 1 <= start <= n or not hold >= 0.0:
        raise ValueError(f"settle_index needs agreement and t of one length N, 1 <= start <= N and hold >= 0; got "
                         f"{a.shape}, {t.shape}, start = {start!r}, hold = {hold!r}")
    good = a <= level
    idx = np.arange(n)
    last_bad = np.maximum.accumulate(np.where(good, -1, idx))       # last disagreeing sample at or before j
    run_start = last_bad + 1                                         # first sample of the run that ends at j
    ok = good & (t - t[np.minimum(run_start, n - 1)] >= hold)        # j ends a run of hold seconds
    k = np.flatnonzero(ok[start - 1:])
    return None if k.size == 0 else int(start + k[0])
