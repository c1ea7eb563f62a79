r"""Which of the MEKF's two models a record calls for: the hull test of ``MekfConfig.hull_switch``.

:func:`shipekf.run_mekf` has a general model (the zero-mean velocity, for any platform) and a
hull model (:meth:`shipekf.MekfConfig.wave_model`: a wave resonator for the sway and surge, the
bias columns at the hull upright), which is the more accurate on a hull and assumes one.  With
``hull_switch`` (the default) the filter decides from the data which to use, causally: it runs
the general model over the first ``hull_window`` seconds and applies the test below to those
samples and that estimate.  When the test passes, the output is the hull model's estimate (run
from the first sample) from the first sample after the window before which the two models'
tilts have agreed for ``hull_settle`` seconds (:func:`tilt_agreement` at most
:data:`SETTLE_LEVEL`: their difference within the hull model's own tilt covariance), and the
general model's until then, or throughout when they never agree that long.  Nothing from the
scenario or the truth enters: the test reads the gyro, the estimate's tilt and its rest flags,
and the agreement the two estimates.

The test: a hull in a seaway is never at rest, turns slowly and stays near upright.  Over the
window,

- no sample was detected at rest (the rest test of :mod:`shipekf.filters.mekf`, which a hull in
  a wind sea does not pass and a long swell can: its docstring, *Rest*);
- the 99th percentile of the gyro's magnitude is below ``hull_rate_limit`` (default 30 deg/s:
  a roll of 30 deg amplitude at a 6.3 s period, beyond the motion of a ship);
- the estimate's largest tilt (the angle between its body z axis and the vertical) over the
  window's second half is below ``hull_tilt_limit`` (default 30 deg), since the hull model's
  bias columns assume a hull upright on average.

On 90 development records (72 of the book's six simulated hull cases, Beaufort 4 to 9 with
sensors up to 42 m from the centre of rotation, at seeds 3301-3312; 8 of the tanker's four cases
at seeds 3401-3402; 10 of the paper's scenario at seeds 3501-3510) the test passed on all 90,
with a largest 99th-percentile rate of 12.3 deg/s and a largest tilt of 16.7 deg over the 20 s
window (with the rest stretch of 2 s of that time); on BROAD's four hand-held trials every 20 s
window, taken every 5 s, either held rest (their records start at rest) or had a
99th-percentile rate of 69 deg/s or more (chapter *A filter for real motion* shows the test on
every record it scores).  Those trials were the only hand-held records looked at, so the limits
are not blind to them; the rate limit was set from a ship's motion, with a margin on both sides.
At the switch the output steps from the general model's estimate to the hull model's.  Switched
at the end of the window (``hull_settle=None``), on the 72 simulated hull records the worst of
the roll and pitch steps had a median of 1.0 deg and was 6.9 deg at most (Beaufort 9), and on 44
of the tanker (its four cases at seeds 3411-3421) 0.10 and 3.1 deg.  The large steps are the hull
model's own error: in rough beam seas it converges from the first sample's tilt more slowly than
the general model, is still degrees off at 20 s, and its reported tilt standard deviation then
under-states that error, for some tens of seconds.  Hence the wait for agreement: with
``hull_settle`` = 5 s the switch came at the end of the window on most records and at most
150 s in (the tanker: 101 s; the paper's scenario, seeds 3501-3520: at 20 s on all 20), the
steps' median and largest were 0.48 and 1.8 deg (the tanker: 0.09 and 1.5), and between the
window and 200 s the output's tilt NEES per degree of freedom averaged 0.70 over the hull records
instead of 0.90 and its worst-axis RMSE 0.24 deg instead of 0.28 (the worst record 1.3 instead
of 1.9).  Of six rules tried on these records (a hold of 0, 5 or 10 s, a level of 1 or 2, the
two models' summed covariance instead of the hull model's), 5 s at a level of 2 was chosen: no
hold left steps of 3.6 deg, 10 s held one record past 200 s, and the summed covariance, lenient
where the general model's is large, left steps of 5 deg.  A wrong "general" costs
accuracy on a hull (the general model is the default's old self); a wrong "hull" puts a hand
under the hull model, whose BROAD errors that chapter also shows.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shipekf.core.conventions import quat_conj, quat_mult

__all__ = ["HullTest", "hull_test", "tilt_agreement", "settle_index", "PROFILES", "SETTLE_LEVEL"]

PROFILES = ("general", "hull", "displacement")
"""The values of ``MekfEstimate.profile``."""

SETTLE_LEVEL = 2.0
"""The agreement per degree of freedom (:func:`tilt_agreement`) at or below which the two
models' tilts agree: twice its mean for a consistent hull model and a faultless general one."""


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
        ``MekfConfig.hull_rate_limit`` (rad/s) and ``hull_tilt_limit`` (rad).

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
        Covariance of the first one's tilt error (rad^2): ``MekfEstimate.P[:, :2, :2]``.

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


def settle_index(agreement, t, start: int, hold: float, level: float = SETTLE_LEVEL) -> int | None:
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
        The bound, default :data:`SETTLE_LEVEL`.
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
