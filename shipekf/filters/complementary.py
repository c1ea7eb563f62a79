r"""The paper's baseline: a first-order complementary filter on roll and pitch.

With the gyro-propagated Euler rates :math:`\dot{\mathbf e}(\hat\phi, \hat\theta, \mathbf u)`
of eqs. (3)-(5) (zero bias; :func:`shipekf.core.conventions.euler_rates_from_body`, evaluated at
the current estimate) and the low-passed accelerometer angles
:math:`\phi_{acc}, \theta_{acc}` (:func:`shipekf.accel_angles`),

.. math::
    \hat\phi_k = a_k\big(\hat\phi_{k-1} + \Delta t_k\,\dot\phi(\hat{\mathbf e}_{k-1},
                 \mathbf u_{k-1})\big) + (1 - a_k)\,\phi_{acc,k},
    \qquad a_k = \frac{\tau}{\tau + \Delta t_k},

and likewise for pitch.  The gyro sample :math:`\mathbf u_{k-1}` drives the step from
:math:`t_{k-1}` to :math:`t_k`, as in the EKF.  For small angles this is the discrete form of

.. math:: \hat\phi(s) = \frac{\tau s}{1 + \tau s}\,\frac{\dot\phi_{gyro}(s)}{s}
          + \frac{1}{1 + \tau s}\,\phi_{acc}(s):

the gyro is trusted above :math:`1/(2\pi\tau)` Hz, the accelerometer below.  Yaw has no
reference, so it is the gyro integration (same forward-Euler rule, from 0).

The filter does **not** estimate gyro biases: the returned ``gyro_bias`` is zero.  A constant
bias :math:`b` leaves a steady-state angle error of about :math:`b\tau`, and the
accelerometer's low-pass lag :math:`\tau_g\dot\phi` passes through attenuated by
:math:`|1/(1 + i\omega\tau)|`; :func:`shipekf.study.tuning.tune_cf_tau` trades the two (see
:class:`shipekf.filters.config.CfConfig` for the tuned default).
"""
from __future__ import annotations

import math

import numpy as np
from shipekf.core.jit import njit   # numba's njit, cached on the sources it compiles

from shipekf.core.conventions import euler_rates_from_body, wrap_angle
from shipekf.filters.config import PAPER_LOWPASS_HZ, CfConfig
from shipekf.filters.estimate import Estimate
from shipekf.filters.measurements import accel_angles
from shipekf.sensors.imu_data import ImuData


@njit
def _wrap(a):
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit
def _cf_kernel(gyro, acc, dt, taus):
    """The loop of :func:`complementary_angles_reference`, compiled, one time constant after
    the other (same arithmetic per step; tested against it)."""
    n, T = gyro.shape[0], taus.size
    out = np.empty((n, T, 3))
    for j in range(T):
        e0, e1, e2 = acc[0, 0], acc[0, 1], 0.0
        out[0, j, 0], out[0, j, 1], out[0, j, 2] = e0, e1, e2
        for k in range(1, n):
            h = dt[k - 1]
            p, q, r = gyro[k - 1, 0], gyro[k - 1, 1], gyro[k - 1, 2]
            sr, cr = math.sin(e0), math.cos(e0)
            cp, tp = math.cos(e1), math.tan(e1)
            qs = q * sr + r * cr
            p0 = e0 + h * (p + qs * tp)
            p1 = e1 + h * (q * cr - r * sr)
            e2 = e2 + h * (qs / cp)
            a = taus[j] / (taus[j] + h)
            e0 = _wrap(p0 + (1.0 - a) * _wrap(acc[k, 0] - p0))
            e1 = p1 + (1.0 - a) * _wrap(acc[k, 1] - p1)
            out[k, j, 0], out[k, j, 1], out[k, j, 2] = e0, e1, e2
    return out


def complementary_angles(gyro: np.ndarray, acc: np.ndarray, dt: np.ndarray, taus: np.ndarray) -> np.ndarray:
    """Run the filter for several time constants at once (compiled).

    gyro (N, 3) rad/s, acc (N, 2) rad, dt (N-1,) s, taus (T,) s -> euler (N, T, 3) rad.
    Agrees with :func:`complementary_angles_reference` to rounding error (tested).
    """
    c = np.ascontiguousarray
    return _cf_kernel(c(gyro, dtype=float), c(acc, dtype=float), c(dt, dtype=float),
                      c(np.atleast_1d(taus), dtype=float))


def complementary_angles_reference(gyro: np.ndarray, acc: np.ndarray, dt: np.ndarray,
                                   taus: np.ndarray) -> np.ndarray:
    """The filter in plain NumPy, vectorised over the time constants: the reference the
    compiled :func:`complementary_angles` is tested against.

    gyro (N, 3) rad/s, acc (N, 2) rad, dt (N-1,) s, taus (T,) s -> euler (N, T, 3) rad.
    """
    n, T = gyro.shape[0], taus.size
    out = np.empty((n, T, 3))
    e = np.zeros((T, 3))
    e[:, :2] = acc[0]
    out[0] = e
    for k in range(1, n):
        pred = e + dt[k - 1] * euler_rates_from_body(e, gyro[k - 1])
        a = taus / (taus + dt[k - 1])
        e = pred
        # a*pred + (1-a)*acc, blended along the shorter arc so that an upside-down roll
        # (accelerometer roll jumping between +pi and -pi) is not averaged through zero
        e[:, :2] = pred[:, :2] + (1.0 - a[:, None]) * wrap_angle(acc[k] - pred[:, :2])
        e[:, 0] = wrap_angle(e[:, 0])
        out[k] = e
    return out


def run_complementary(imu: ImuData, config: CfConfig | None = None, name: str = "cf") -> Estimate:
    """Complementary-filter roll and pitch, gyro-integrated yaw (module docstring).

    Parameters
    ----------
    imu : ImuData
        Gyro (rad/s), accelerometer (m/s^2), times (s); each step uses its own interval.
    config : CfConfig, optional
        Time constant and accelerometer low-pass.  Default: ``CfConfig()`` with the
        cut-off made valid for the data, min(5 Hz, 0.4 fs).
    name : str
        Label of the returned estimate.

    Returns
    -------
    Estimate
        ``euler`` (N, 3) rad; ``gyro_bias`` zeros (not estimated); no P or innovations.
    """
    if not isinstance(imu, ImuData):
        raise ValueError(f"imu must be an ImuData, got {type(imu).__name__}")
    cfg = CfConfig(lowpass_hz=min(PAPER_LOWPASS_HZ, 0.4 * imu.fs)) if config is None else config
    if not isinstance(cfg, CfConfig):
        raise ValueError(f"config must be a CfConfig, got {type(cfg).__name__}")
    acc = accel_angles(imu.accel, imu.fs, cfg.lowpass_hz, cfg.lowpass_order)
    euler = complementary_angles(imu.gyro, acc, imu.dt, np.array([cfg.tau]))[:, 0]
    return Estimate(t=imu.t, euler=euler, gyro_bias=np.zeros_like(euler), name=name)


