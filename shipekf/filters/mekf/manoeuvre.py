r"""The MEKF's manoeuvre test: a turn or a speed change, detected from the data.

Three quantities, each read through two first-order low-passes of ``manoeuvre_time`` s and
less a baseline (a first-order low-pass of ``manoeuvre_baseline`` s, held through a
manoeuvre):

* the yaw rate about the vertical, :math:`(\hat R(\boldsymbol\omega - \hat{\mathbf b}))_z`, whose
  baseline is the unobserved vertical gyro bias (a turn);
* the horizontal specific force :math:`(\hat R\mathbf f)_{x,y}`, whose baseline is the estimate's
  own tilt error times g (a quick speed change);
* the leaky sum over ``manoeuvre_window`` s of the zero-mean model's tilt corrections, which the
  kernel adds in (a slow acceleration, which the tilt takes in before the specific force shows it).

Each is over when above its threshold, the larger of its floor (``manoeuvre_rate``,
``manoeuvre_accel``, ``manoeuvre_tilt``) and ``manoeuvre_accel_k`` times its RMS over straight
running (a cumulative mean, then a running one of ``manoeuvre_learn`` s, of the samples below
half the thresholds, so that a manoeuvre does not raise its own).  The test is armed once the
tilt's variance is within ``manoeuvre_arm_std`` squared or has shrunk by less than half over
``manoeuvre_window`` s, and learns for ``manoeuvre_window`` s after a quiet ``manoeuvre_window`` s
(``manoeuvre_baseline`` s after a manoeuvre).  A manoeuvre starts when any test is over; at its
start the tilt's variance grows by what it may have taken in, :math:`(a_h/g)^2 + s_c^2`.  It ends
when the rate test has been under for ``manoeuvre_hold`` s and the other two for
``manoeuvre_window`` s, or after ``manoeuvre_max`` s; then the test waits to be armed again.

The state lives in a float array (:data:`STATE`, :func:`manoeuvre_state`) so that the compiled
kernel carries it between samples.
"""
from __future__ import annotations

import math

import numpy as np

from shipekf.core.conventions import G
from shipekf.core.jit import njit

__all__ = ["STATE", "MPAR", "manoeuvre_state", "manoeuvre_step"]

STATE = ("mw1", "mw2", "mx1", "mx2", "my1", "my2", "bx", "by", "bw", "ms_w", "ms_a", "ms_c", "n_ms", "csx", "csy",
         "armed", "man", "t_over", "t_man", "t_arm", "t_end", "t_slow", "t_chk", "p_chk")
"""The entries of the test's state: the low-passes' two stages (yaw rate, x and y specific
force), the three baselines, the three mean squares and their sample count, the tilt
corrections' leaky sum (x, y), the armed and manoeuvre flags (1/0), and the times (s) the tests
were last over, the manoeuvre began, the test was armed, the last manoeuvre ended, a slow test
was last over and the arming was last checked, with the tilt variance then."""
(MW1, MW2, MX1, MX2, MY1, MY2, BX, BY, BW, MS_W, MS_A, MS_C, N_MS, CSX, CSY, ARMED, MAN, T_OVER, T_MAN, T_ARM,
 T_END, T_SLOW, T_CHK, P_CHK) = range(len(STATE))

MPAR = ("rate", "accel", "tilt", "k", "window", "base", "hold", "max", "arm_var")
"""The entries of :func:`manoeuvre_step`'s ``c``: the floors of the three thresholds (rad/s, m/s^2,
rad), their multiple of the RMS, the window, baseline, hold and longest manoeuvre (s), and the
arming variance (rad^2)."""
(RATE, ACCEL, TILT, K, WINDOW, BASE, HOLD, MAX, ARM_VAR) = range(len(MPAR))


N_STATE = len(STATE)


@njit(error_model="numpy")
def manoeuvre_state():
    """The test's state before the first sample (:data:`STATE`), shape (len(STATE),)."""
    s = np.zeros(N_STATE)
    s[T_OVER] = s[T_MAN] = s[T_END] = s[T_SLOW] = -1e300
    return s


@njit(error_model="numpy")
def manoeuvre_step(s, first, tk, R, gyro_k, b, accel_k, P, aided, am, ab, al, h_nom, c):
    """One sample of the test (module docstring), in place on the state ``s``; ``first`` at the
    record's first sample, ``tk`` its time (s), ``R`` the attitude, ``gyro_k`` (rad/s) and
    ``accel_k`` (m/s^2) its samples, ``b`` the gyro bias, ``P`` the error covariance (its tilt
    variances grow at a manoeuvre's start unless ``aided``), ``am``, ``ab`` and ``al`` the
    low-passes' gains at this step, ``h_nom`` the nominal sample interval (s), ``c`` the
    constants (:data:`MPAR`).  Returns 1 at a manoeuvre's start, 2 at its end, else 0."""
    wu, ax, ay = 0.0, 0.0, 0.0
    for i in range(3):
        wu += R[2, i] * (gyro_k[i] - b[i])
        ax += R[0, i] * accel_k[i]
        ay += R[1, i] * accel_k[i]
    if first:
        s[MW1], s[MW2], s[MX1], s[MX2], s[MY1], s[MY2], s[BX], s[BY], s[BW] = wu, wu, ax, ax, ay, ay, ax, ay, wu
    s[MW1] += am * (wu - s[MW1])
    s[MW2] += am * (s[MW1] - s[MW2])
    s[MX1] += am * (ax - s[MX1])
    s[MX2] += am * (s[MX1] - s[MX2])
    s[MY1] += am * (ay - s[MY1])
    s[MY2] += am * (s[MY1] - s[MY2])
    ah = math.sqrt((s[MX2] - s[BX]) ** 2 + (s[MY2] - s[BY]) ** 2)
    aw = abs(s[MW2] - s[BW])
    sc = math.sqrt(s[CSX] * s[CSX] + s[CSY] * s[CSY])
    man = s[MAN] > 0.0
    if not man:
        s[BX] += ab * (s[MX2] - s[BX])
        s[BY] += ab * (s[MY2] - s[BY])
        s[BW] += ab * (s[MW2] - s[BW])
    if not s[ARMED] > 0.0:
        if first or tk - s[T_CHK] >= c[WINDOW]:
            pt = max(P[0, 0], P[1, 1])
            s[ARMED] = 1.0 if not first and (pt <= c[ARM_VAR] or pt >= 0.5 * s[P_CHK]) else 0.0
            s[T_CHK], s[P_CHK] = tk, pt
        s[T_ARM] = tk
        return 0
    event = 0
    quiet = tk - s[T_ARM] >= c[WINDOW] and tk - s[T_END] >= c[BASE]
    thr_w = max(c[RATE], c[K] * math.sqrt(s[MS_W]))
    thr_a = max(c[ACCEL], c[K] * math.sqrt(s[MS_A]))
    thr_c = max(c[TILT], c[K] * math.sqrt(s[MS_C]))
    if quiet and not man and (s[N_MS] == 0.0 or (aw < 0.5 * thr_w and ah < 0.5 * thr_a and sc < 0.5 * thr_c)):
        if s[N_MS] == 0.0:
            s[CSX], s[CSY], sc = 0.0, 0.0, 0.0
        s[N_MS] += 1.0
        a_l = max(al, 1.0 / s[N_MS])
        s[MS_W] += a_l * (aw * aw - s[MS_W])
        s[MS_A] += a_l * (ah * ah - s[MS_A])
        s[MS_C] += a_l * (sc * sc - s[MS_C])
    learnt = s[N_MS] * h_nom >= c[WINDOW]
    rate_on = learnt and aw > thr_w
    acc_on = learnt and ah > thr_a
    tilt_on = learnt and quiet and sc > thr_c
    if acc_on or tilt_on:
        s[T_SLOW] = tk
    if rate_on or acc_on or tilt_on:
        s[T_OVER] = tk
        if not man:
            man = True
            s[MAN] = 1.0
            s[T_MAN] = tk
            event = 1
            if not aided:
                infl = (ah / G) ** 2 + sc * sc
                P[0, 0] += infl
                P[1, 1] += infl
            s[CSX], s[CSY] = 0.0, 0.0
    if man and ((tk - s[T_OVER] >= c[HOLD] and tk - s[T_SLOW] >= c[WINDOW]) or tk - s[T_MAN] >= c[MAX]):
        s[MAN] = 0.0
        s[T_END] = tk
        s[ARMED] = 0.0
        s[T_CHK], s[P_CHK] = tk, max(P[0, 0], P[1, 1])
        s[BX], s[BY] = s[MX2], s[MY2]
        s[CSX], s[CSY] = 0.0, 0.0
        event = 2
    return event
