r"""The EKF's measurements: accelerometer roll/pitch and gyro-integrated yaw (eq. 22).

Accelerometer angles
--------------------
At rest the accelerometer measures :math:`\mathbf f^b = (R^n_b)^T[0, 0, g]^T
= g\,[-\sin\theta,\ \cos\theta\sin\phi,\ \cos\theta\cos\phi]^T`, hence
(:mod:`shipekf.core.conventions`)

.. math:: \phi_{acc} = \operatorname{atan2}(f_y, f_z), \qquad
          \theta_{acc} = \operatorname{atan2}\!\big(-f_x, \sqrt{f_y^2 + f_z^2}\big).

The paper low-passes the accelerometer first (5 Hz, 4th order).  :func:`lowpass` is the
causal Butterworth filter, started in its steady state for the first sample, so a constant
input gives a constant output from sample 0.  Being causal, it delays the signal: at low
frequency :math:`H(e^{i\omega}) \approx e^{-i\omega\tau_g}` with the DC group delay
:math:`\tau_g` of :func:`lowpass_delay` (0.083 s at 5 Hz, 4th order; :math:`2.613/\omega_c`
for the analogue prototype), so an angle changing at rate :math:`\dot\phi` is seen with an
error of about :math:`\tau_g\dot\phi`.

Gyro-integrated yaw
-------------------
The paper's third measurement, :math:`\psi_{gyro-int}`, is eq. (5) integrated with the *raw*
gyro (no bias correction), from 0, with the given roll and pitch, by the same forward-Euler
rule as the EKF's prediction (eq. 7):

.. math:: \psi_k = \psi_{k-1} + \Delta t_k\,
          \frac{q_{m,k-1}\sin\phi_{k-1} + r_{m,k-1}\cos\phi_{k-1}}{\cos\theta_{k-1}},
          \qquad \Delta t_k = t_k - t_{k-1}.

It carries the full gyro bias: a constant :math:`b_r` makes it drift by :math:`b_r t`.
"""
from __future__ import annotations

import functools
import math

import numpy as np
from scipy import signal

from shipekf.core.validate import check_range, real_array
from shipekf.filters.kinematics import SINGULAR_COS
from shipekf.sensors.imu_data import ImuData

MAX_ORDER = 8


def _check_filter(fs, cutoff_hz, order):
    fs = check_range("fs", fs, 0.0, None, lo_open=True)
    cutoff = check_range("cutoff_hz", cutoff_hz, 0.0, fs / 2.0, hi_open=True)
    n = check_range("order", order, 1, MAX_ORDER)
    if n != int(n):
        raise ValueError(f"order = {order!r} must be an integer in [1, {MAX_ORDER}]")
    return fs, cutoff, int(n)


def _finite_array(name: str, value) -> np.ndarray:
    """``value`` as a float array of finite numbers, or a one-line ``ValueError`` naming it."""
    a = real_array(name, value)
    bad = ~np.isfinite(a)
    if bad.any():
        where = np.unravel_index(int(np.flatnonzero(bad)[0]), a.shape)
        raise ValueError(f"{name} has a non-finite value at index {tuple(int(i) for i in where)}")
    return a


def butter_sos(fs: float, cutoff_hz: float, order: int) -> np.ndarray:
    """Second-order sections of the digital Butterworth low-pass.

    Parameters
    ----------
    fs : float
        Sampling rate (Hz), > 0.
    cutoff_hz : float
        -3 dB frequency (Hz), in (0, fs/2).
    order : int
        1 to 8.

    Returns
    -------
    ndarray, shape (n_sections, 6)
    """
    fs, cutoff, n = _check_filter(fs, cutoff_hz, order)
    if cutoff == 0.0:
        raise ValueError("cutoff_hz = 0 has no filter; allowed: (0, fs/2)")
    return _designed(fs, cutoff, n)[0].copy()


@functools.lru_cache(maxsize=64)
def _designed(fs: float, cutoff: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    """``(sos, sosfilt_zi(sos))`` of the Butterworth low-pass, read-only (callers copy them): designed once per
    (fs, cut-off, order).  The design costs about 0.7 ms, as much as filtering a minute of
    samples, and the studies filter thousands of short runs with a handful of designs."""
    sos = signal.butter(n, cutoff, btype="low", output="sos", fs=fs)
    zi = signal.sosfilt_zi(sos)
    sos.flags.writeable = False
    zi.flags.writeable = False
    return sos, zi


def lowpass(x, fs: float, cutoff_hz: float, order: int = 4) -> np.ndarray:
    """Causal Butterworth low-pass along axis 0, without start-up transient.

    The filter state starts at the steady state of a constant input equal to the first
    sample (``sosfilt_zi`` scaled by ``x[0]``).

    Parameters
    ----------
    x : array_like, shape (N,) or (N, ...)
        Signal, sampled at ``fs`` (uniformly, as the filter assumes).
    fs : float
        Sampling rate (Hz), > 0.
    cutoff_hz : float
        -3 dB frequency (Hz), in [0, fs/2); 0 returns ``x`` unfiltered.
    order : int
        Filter order, 1 to 8.

    Returns
    -------
    ndarray, same shape as ``x``
    """
    fs, cutoff, n = _check_filter(fs, cutoff_hz, order)
    x = _finite_array("x", x)
    if cutoff == 0.0:
        return x.copy()
    if x.ndim == 0 or x.shape[0] == 0:
        raise ValueError(f"x has shape {x.shape}; allowed: (N, ...) with N >= 1")
    return LowpassStream(fs, cutoff, n)(x)


class LowpassStream:
    """:func:`lowpass` fed one block of samples at a time.

    Calling it on consecutive blocks of a signal (along axis 0, the same trailing shape)
    gives exactly the values of one :func:`lowpass` call on the whole signal: the filter
    state carries over, and it starts from the first block's first sample.  The blocks are
    not checked for finite values (:func:`lowpass` checks its input).

    Parameters as in :func:`lowpass`.

    Attributes
    ----------
    sos : ndarray, shape (n_sections, 6), or None
        The filter's second-order sections (None: cut-off 0, no filter).
    zi_unit : ndarray, shape (n_sections, 2), or None
        ``scipy.signal.sosfilt_zi(sos)``: the state after a unit step.
    """

    def __init__(self, fs: float, cutoff_hz: float, order: int = 4):
        fs, cutoff, n = _check_filter(fs, cutoff_hz, order)
        self.sos = self.zi_unit = None
        if cutoff != 0.0:                     # copies: scipy's sosfilt wants a writeable sos
            self.sos, self.zi_unit = (a.copy() for a in _designed(fs, cutoff, n))
        self.zi = None

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """The filtered block, same shape as ``x`` (N_block, ...)."""
        x = np.asarray(x, dtype=float)
        if self.sos is None:
            return x.copy()
        if self.zi is None:
            zi = self.zi_unit                 # (n_sections, 2), sosfilt_zi: for a unit step
            self.zi = zi.reshape(zi.shape + (1,) * (x.ndim - 1)) * x[0]
        y, self.zi = signal.sosfilt(self.sos, x, axis=0, zi=self.zi)
        return y


def lowpass_delay(fs: float, cutoff_hz: float, order: int = 4) -> float:
    """DC group delay of :func:`lowpass` (s); 0 when ``cutoff_hz`` is 0.

    Parameters as in :func:`lowpass`.  Computed with ``scipy.signal.group_delay`` at
    :math:`\\omega = 0`.
    """
    fs, cutoff, n = _check_filter(fs, cutoff_hz, order)
    if cutoff == 0.0:
        return 0.0
    b, a = signal.butter(n, cutoff, btype="low", output="ba", fs=fs)
    _, gd = signal.group_delay((b, a), w=[0.0])
    return float(gd[0]) / fs


def accel_angles(accel, fs: float | None = None, cutoff_hz: float = 0.0,
                 order: int = 4) -> np.ndarray:
    """Roll and pitch from the accelerometer (gravity direction), optionally low-passed first.

    Parameters
    ----------
    accel : array_like, shape (N, 3)
        Specific force (m/s^2), sensor frame (x forward, y left, z up).
    fs : float, optional
        Sampling rate (Hz); needed when ``cutoff_hz > 0``.
    cutoff_hz : float
        Low-pass cut-off (Hz), in [0, fs/2); 0 (default) means no filtering.
    order : int
        Low-pass order, 1 to 8.

    Returns
    -------
    ndarray, shape (N, 2)
        ``[roll, pitch]`` (rad): ``atan2(fy, fz)``, ``atan2(-fx, hypot(fy, fz))``.
    """
    a = _finite_array("accel", accel)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"accel has shape {a.shape}; allowed: (N, 3)")
    if cutoff_hz != 0.0:
        if fs is None:
            raise ValueError(f"cutoff_hz = {cutoff_hz!r} needs fs; allowed: fs > 0")
        a = lowpass(a, fs, cutoff_hz, order)
    roll = np.arctan2(a[:, 1], a[:, 2])
    pitch = np.arctan2(-a[:, 0], np.hypot(a[:, 1], a[:, 2]))
    return np.stack([roll, pitch], axis=1)


def gyro_integrated_yaw(imu: ImuData, roll_pitch) -> np.ndarray:
    """The paper's "yaw integrated from the gyroscope" (module docstring).

    Parameters
    ----------
    imu : ImuData
        Raw gyro readings (rad/s) and their times (s); each step uses its own interval.
    roll_pitch : array_like, shape (N, 2)
        Roll and pitch (rad) used in eq. (5), e.g. :func:`~shipekf.accel_angles`.

    Returns
    -------
    ndarray, shape (N,)
        Yaw (rad), 0 at ``imu.t[0]``, not wrapped.
    """
    rp = np.asarray(roll_pitch, dtype=float)
    if rp.shape != (len(imu), 2):
        raise ValueError(f"roll_pitch has shape {rp.shape}; allowed: ({len(imu)}, 2)")
    g = imu.gyro
    rate = (g[:-1, 1] * np.sin(rp[:-1, 0]) + g[:-1, 2] * np.cos(rp[:-1, 0])) / np.cos(rp[:-1, 1])
    return np.concatenate([[0.0], np.cumsum(imu.dt * rate)])


def angle_measurements(imu: ImuData, lowpass_hz: float, lowpass_order: int, yaw: bool = True) -> np.ndarray:
    """The EKF's measurement vectors z_k, which are also the accelerometer baseline (rad).

    Low-passed accelerometer roll and pitch (:func:`~shipekf.accel_angles`; the filter assumes the
    nominal rate ``imu.fs``) and, with ``yaw``, the gyro-integrated yaw
    (:func:`gyro_integrated_yaw`) computed with them, its pitch clipped to the edge of the
    Euler singular band (:data:`shipekf.filters.kinematics.SINGULAR_PITCH_DEG`) because the
    yaw rate divides by cos(pitch).  The EKF's update, ``shipekf sweep``'s ``accel``
    estimator and ``make bench`` all use this one function.

    Parameters
    ----------
    imu : ImuData
    lowpass_hz : float
        Cut-off (Hz), in [0, fs/2); 0 disables the low-pass.
    lowpass_order : int
        1 to 8.
    yaw : bool
        Include the gyro-integrated yaw column.

    Returns
    -------
    ndarray, shape (N, 3) or (N, 2)
        ``[roll, pitch(, yaw)]`` (rad); (N, 2) without ``yaw``.
    """
    rp = accel_angles(imu.accel, imu.fs, lowpass_hz, lowpass_order)
    if not yaw:
        return rp
    lim = math.acos(SINGULAR_COS)
    rp_yaw = np.column_stack([rp[:, 0], np.clip(rp[:, 1], -lim, lim)])
    return np.column_stack([rp, gyro_integrated_yaw(imu, rp_yaw)])
