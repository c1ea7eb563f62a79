r"""Which of the MEKF's two models a record calls for: the hull test of ``MekfConfig.hull_switch``.

:func:`shipekf.run_mekf` has a general model (the zero-mean velocity, for any platform) and a
hull model (:meth:`shipekf.MekfConfig.wave_model`: a wave resonator for the sway and surge, the
bias columns at the hull upright), which is the more accurate on a hull and assumes one.  With
``hull_switch`` (the default) the filter decides from the data which to use, causally: it runs
the general model over the first ``hull_window`` seconds, applies the test below to those
samples and that estimate, and from the first sample after the window on outputs the hull
model's estimate (run from the first sample, so that it is settled) when the test passes, else
the general model's.  Nothing from the scenario or the truth enters: the test reads the gyro,
the estimate's tilt and its rest flags.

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
At the switch the output steps from the general model's estimate to the hull model's: on the 72
simulated hull records the worst of the roll and pitch steps had a median of 1.0 deg and was
6.9 deg at most (Beaufort 9).  The large steps are the hull model's own error: in beam seas it
converges from the first sample's tilt more slowly than the general model, is still degrees off
at 20 s, and its reported tilt standard deviation then under-states that error, for some tens of
seconds (the book scores from 200 s; its chapter glues the steps, and the worst one's error and
standard deviation, on its test runs).  A switch deferred until the two models agree would avoid
the step; it is not tried here.  A wrong "general" costs
accuracy on a hull (the general model is the default's old self); a wrong "hull" puts a hand
under the hull model, whose BROAD errors that chapter also shows.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["HullTest", "hull_test", "PROFILES"]

PROFILES = ("general", "hull", "displacement")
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

