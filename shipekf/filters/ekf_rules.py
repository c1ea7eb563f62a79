"""The rules the paper's EKF (:mod:`shipekf.filters.ekf`, on filterpy) and its compiled twin
(:mod:`shipekf.filters.batch`) share, in a module that does not import filterpy.

The pitch singular band (:func:`desingularize`, :data:`SINGULAR_YAW_R_FACTOR`), the canonical
range (:func:`canonicalize`), the adaptive accelerometer noise (:func:`adaptive_r_scale`) and a
record's default configuration (:func:`default_config`); the rules themselves are set out in
:mod:`shipekf.filters.ekf`'s docstring.  Kept apart so that the compiled engine and the
``shipekf`` command line start without importing filterpy.
"""
from __future__ import annotations

import math
import warnings

import numpy as np

from shipekf.core.conventions import G, wrap_angle
from shipekf.core.validate import check_range
from shipekf.filters.config import PAPER_LOWPASS_HZ, EkfConfig
from shipekf.filters.kinematics import SINGULAR_COS, SINGULAR_PITCH_DEG
from shipekf.filters.measurements import lowpass
from shipekf.sensors.imu_data import ImuData

SINGULAR_YAW_R_FACTOR = 1e12
"""Factor on the yaw measurement variance during a singular step (no effective yaw update)."""


def canonicalize(x, P):
    """The same attitude with ``|pitch| <= pi/2``, and the covariance mapped alike.

    ``x`` (..., 6), ``P`` (..., 6, 6).  Where ``|pitch| > pi/2``:
    ``(roll, pitch, yaw) -> (roll + pi, +-pi - pitch, yaw + pi)``, roll and yaw wrapped to
    [-pi, pi), and ``P -> J P J`` with ``J = diag(1, -1, 1, 1, 1, 1)``; a roll beyond
    +-pi is wrapped too.  When nothing changes the inputs are returned (the same objects).
    """
    x = np.asarray(x, dtype=float)
    flip = np.abs(x[..., 1]) > np.pi / 2
    if not flip.any():
        if np.any(np.abs(x[..., 0]) > np.pi):
            x = x.copy()
            x[..., 0] = _wrap_large(x[..., 0])
        return x, P
    x = x.copy()
    P = np.array(P, dtype=float)
    th = x[..., 1]
    x[..., 1] = np.where(flip, np.where(th > 0, np.pi, -np.pi) - th, th)
    for i in (0, 2):
        x[..., i] = np.where(flip, wrap_angle(x[..., i] + np.pi), x[..., i])
    sign = np.where(flip, -1.0, 1.0)
    P[..., 1, :] *= sign[..., None]
    P[..., :, 1] *= sign[..., None]
    return x, P


def desingularize(x):
    """The state at which f and F are evaluated, and whether pitch was in the singular band.

    Parameters
    ----------
    x : ndarray, shape (..., 6)
        States (rad, rad/s).

    Returns
    -------
    x_eval : ndarray, shape (..., 6)
        ``x`` itself where ``|cos(pitch)| >= SINGULAR_COS``; elsewhere a copy whose pitch is
        the nearest angle with ``|cos(pitch)| == SINGULAR_COS`` (same signs of sin and cos).
    flagged : ndarray of bool, shape (...)
    """
    x = np.asarray(x, dtype=float)
    c = np.cos(x[..., 1])
    flagged = np.abs(c) < SINGULAR_COS
    if not flagged.any():
        return x, flagged
    s = np.sin(x[..., 1])
    edge = np.arctan2(np.where(s >= 0.0, 1.0, -1.0) * math.sqrt(1.0 - SINGULAR_COS**2),
                      np.where(c >= 0.0, 1.0, -1.0) * SINGULAR_COS)
    x_eval = x.copy()
    x_eval[..., 1] = np.where(flagged, edge, x[..., 1])
    return x_eval, flagged


def adaptive_r_scale(accel, gain: float, tau: float = 0.0, fs: float | None = None) -> np.ndarray:
    r"""Factors on the roll and pitch variances: ``1 + gain * s_k``.

    ``s_k`` is the squared relative departure :math:`d_k^2 = ((|\mathbf f_k| - g)/g)^2`
    itself when ``tau == 0``, else :math:`d^2` smoothed by the causal first-order low-pass
    :math:`s_k = a s_{k-1} + (1 - a) d_k^2`, :math:`a = e^{-1/(f_s\tau)}`, started at
    :math:`s_0 = d_0^2`.

    Parameters
    ----------
    accel : array_like, shape (N, 3) or (N, B, 3)
        The (low-passed) specific force (m/s^2), time along axis 0.
    gain : float
        c >= 0.
    tau : float
        Smoothing time constant (s), >= 0.
    fs : float, optional
        Sampling rate (Hz), needed when ``tau > 0``.

    Returns
    -------
    ndarray, shape (N,) or (N, B)
    """
    norm = np.linalg.norm(np.asarray(accel, dtype=float), axis=-1)
    d2 = ((norm - G) / G) ** 2
    if tau > 0.0:
        from scipy import signal

        a = math.exp(-1.0 / (check_range("fs", fs, 0.0, None, lo_open=True) * tau))
        zi = signal.lfilter_zi([1.0 - a], [1.0, -a]) * d2[:1]
        d2, _ = signal.lfilter([1.0 - a], [1.0, -a], d2, axis=0, zi=zi)
    return 1.0 + gain * d2


def _wrap_large(y):
    """Wrap angles (rad) to [-pi, pi) only where ``|y| > pi`` (bit-identical elsewhere)."""
    return np.where(np.abs(y) > np.pi, wrap_angle(y), y)


def flag_ranges(flags) -> list:
    """Contiguous runs of True in a 1-D boolean array, as (first, last) sample indices."""
    f = np.concatenate([[False], np.asarray(flags, dtype=bool), [False]])
    d = np.flatnonzero(np.diff(f.astype(np.int8)))
    return [(int(a), int(b) - 1) for a, b in zip(d[::2], d[1::2])]


def singular_message(flags, t=None) -> str:
    """Text naming the flagged sample ranges of one run (at most five, then a count)."""
    rng = flag_ranges(flags)
    parts = [f"{a}-{b}" if b > a else f"{a}" for a, b in rng[:5]]
    if t is not None:
        parts = [f"{p} (t = {t[a]:.2f}-{t[b]:.2f} s)" for p, (a, b) in zip(parts, rng[:5])]
    more = f" and {len(rng) - 5} more ranges" if len(rng) > 5 else ""
    return f"samples {', '.join(parts)}{more}; {int(np.sum(flags))} samples in all"


def _check_finite(name: str, *arrays) -> None:
    for a in arrays:
        bad = ~np.isfinite(a.reshape(a.shape[0], -1)).all(axis=1)
        if bad.any():
            raise ValueError(f"{name}: the filter state became non-finite at sample {int(np.flatnonzero(bad)[0])}")


def _warn_singular(flags, t, what: str = "run_ekf", stacklevel: int = 3) -> None:
    warnings.warn(f"{what}: pitch within {90.0 - SINGULAR_PITCH_DEG:g} deg of +-90 deg (Euler-angle "
                  f"singularity) at {singular_message(flags, t)}; the prediction used |cos(pitch)| = "
                  f"{SINGULAR_COS:.3f} there and Estimate.singular flags them", UserWarning,
                  stacklevel=stacklevel)


def default_config(imu: ImuData) -> EkfConfig:
    """``EkfConfig()`` with the low-pass cut-off made valid for the data: min(5 Hz, 0.4 fs)."""
    return EkfConfig(lowpass_hz=min(PAPER_LOWPASS_HZ, 0.4 * imu.fs))


def _accel_scale(imu: ImuData, cfg: EkfConfig):
    """:func:`adaptive_r_scale` of the low-passed accelerometer, shape (N,), or None when off."""
    if cfg.adaptive_r == 0.0:
        return None
    acc = lowpass(imu.accel, imu.fs, cfg.lowpass_hz, cfg.lowpass_order) if cfg.lowpass_hz > 0.0 else imu.accel
    return adaptive_r_scale(acc, cfg.adaptive_r, cfg.adaptive_r_tau, imu.fs)
