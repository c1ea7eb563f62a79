r"""The paper's EKF (Section 2) as a subclass of filterpy's ``ExtendedKalmanFilter``.

State :math:`\mathbf x = [\phi, \theta, \psi, b_p, b_q, b_r]^T` (rad, rad/s), input the gyro
reading :math:`\mathbf u` (rad/s), process model :mod:`shipekf.kinematics`.

Prediction from :math:`t_{k-1}` to :math:`t_k` (:math:`\Delta t_k = t_k - t_{k-1}`, each
step its own, so non-uniform logs work), eqs. (7), (21), (25)-(28):

.. math::
    \hat{\mathbf x}_{k|k-1} &= \hat{\mathbf x}_{k-1} + \Delta t_k\,
        \mathbf f(\hat{\mathbf x}_{k-1}, \mathbf u_{k-1}),\\
    F_d &= I_6 + \Delta t_k\, \partial\mathbf f/\partial\mathbf x
        \,|_{\hat{\mathbf x}_{k-1}, \mathbf u_{k-1}},\qquad
    Q_k = \operatorname{diag}(\mathbf q)\,\Delta t_k,\\
    P_{k|k-1} &= F_d P_{k-1} F_d^T + Q_k .

The gyro sample :math:`\mathbf u_{k-1}` drives the step, as eq. (7) says (the paper's
eq. (24) writes :math:`\mathbf f(\cdot)` for the whole right-hand side of eq. (7)).  The
Jacobian is the corrected one, :func:`shipekf.kinematics.jacobian`, not eqs. (9)-(20).

Update with :math:`\mathbf z_k = [\phi_{acc}, \theta_{acc}, \psi_{gyro-int}]^T` and the
constant :math:`H = [I_3\ 0]` of eq. (23) (or its first two rows when there is no yaw
measurement), eqs. (29)-(32):

.. math::
    \mathbf y_k &= \mathbf z_k - H\hat{\mathbf x}_{k|k-1}\quad(\text{yaw component wrapped
        to } [-\pi, \pi)),\\
    S_k &= H P_{k|k-1} H^T + R, \qquad K_k = P_{k|k-1} H^T S_k^{-1}, \qquad
    \hat{\mathbf x}_k = \hat{\mathbf x}_{k|k-1} + K_k\mathbf y_k,\\
    P_k &= (I - K_k H) P_{k|k-1} (I - K_k H)^T + K_k R K_k^T .

The last line is the Joseph form that filterpy 1.4.5's ``ExtendedKalmanFilter.update``
uses (``filterpy/kalman/EKF.py``: ``I_KH = self._I - dot(self.K, H)``;
``self.P = dot(I_KH, self.P).dot(I_KH.T) + dot(self.K, R).dot(self.K.T)``), not the
paper's eq. (36) :math:`P_k = (I - K_kH)P_{k|k-1}`.  With the optimal gain the two are
equal in exact arithmetic; the Joseph form keeps P symmetric and positive semi-definite in
floating point.

The measurement noise R is not given in the paper; see :mod:`shipekf.tuning` for the value
used and how it was derived.
"""
from __future__ import annotations

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

from ._validate import check_range
from .conventions import wrap_angle
from .estimate import Estimate
from .imu_data import ImuData
from .kinematics import euler_rates, jacobian

_jacobian = jacobian  # the default of AttitudeEKF's ``jacobian`` argument, which shadows the name
from .measurements import accel_angles, gyro_integrated_yaw
from .tuning import PAPER_LOWPASS_HZ, EkfConfig


class AttitudeEKF(ExtendedKalmanFilter):
    """The paper's attitude and gyro-bias EKF.

    Parameters
    ----------
    config : EkfConfig, optional
        P0, q, R and the yaw source; default ``EkfConfig()``.
    x0 : array_like, shape (6,), optional
        Initial state [roll, pitch, yaw] (rad), [b_p, b_q, b_r] (rad/s); default zeros.
    jacobian : callable, optional
        ``jacobian(x, u) -> F`` (x shape (6,), u shape (3,), F shape (6, 6), 1/s) used for
        the covariance prediction (eq. 21).  Default: the corrected
        :func:`shipekf.kinematics.jacobian`; pass :func:`shipekf.kinematics.paper_jacobian`
        to run the filter with the matrix as printed in eqs. (9)-(20).

    Attributes
    ----------
    x : ndarray, shape (6, 1)
        State (filterpy keeps column vectors).
    P : ndarray, shape (6, 6)
    R : ndarray, shape (dim_z, dim_z)
        ``diag(r_std**2)``, ``dim_z`` = 3, or 2 when ``config.yaw_source == "none"``.
    q_psd : ndarray, shape (6,)
        Process-noise intensities; each prediction uses ``Q = diag(q_psd) * dt``.
    F, Q : ndarray, shape (6, 6)
        Those of the last prediction.

    Examples
    --------
    >>> ekf = AttitudeEKF()
    >>> ekf.predict(u=np.zeros(3), dt=0.02)
    >>> ekf.update_angles(np.zeros(3))
    """

    def __init__(self, config: EkfConfig | None = None, x0=None, jacobian=None):
        cfg = EkfConfig() if config is None else config
        if not isinstance(cfg, EkfConfig):
            raise ValueError(f"config must be an EkfConfig, got {type(cfg).__name__}")
        dim_z = 3 if cfg.yaw_source == "gyro-integrated" else 2
        super().__init__(dim_x=6, dim_z=dim_z)
        self.config = cfg
        self.q_psd = np.asarray(cfg.q_psd, dtype=float)
        self.P = np.diag(np.square(cfg.p0_std))
        self.R = np.diag(np.square(cfg.r_std[:dim_z]))
        if x0 is not None:
            x0 = np.asarray(x0, dtype=float)
            if x0.shape != (6,) or not np.isfinite(x0).all():
                raise ValueError(f"x0 = {x0!r} must be 6 finite numbers")
            self.x = x0.reshape(6, 1).copy()
        self._H = np.eye(dim_z, 6)
        self._dt = 0.0
        if jacobian is not None and not callable(jacobian):
            raise ValueError(f"jacobian must be callable, got {type(jacobian).__name__}")
        self.jacobian_fn = _jacobian if jacobian is None else jacobian

    def predict_x(self, u=0):
        """Eqs. (26)-(28): ``x <- x + dt f(x, u)`` with the ``dt`` given to :meth:`predict`."""
        self.x = self.x + self._dt * euler_rates(self.x[:, 0], u)[:, None]

    def predict(self, u=0, dt=None):
        """Predict over ``dt`` (s, > 0) with gyro reading ``u`` (rad/s, shape (3,)).

        Sets ``F = I + dt * jacobian_fn(x, u)`` (eq. 21) and ``Q = diag(q_psd) * dt`` at the
        current (posterior) state, then runs filterpy's ``predict``, which calls
        :meth:`predict_x` and ``P = F P F^T + Q``.
        """
        dt = check_range("dt", dt, 0.0, None, lo_open=True)
        u = np.asarray(u, dtype=float)
        self._dt = dt
        self.F = self._I + dt * self.jacobian_fn(self.x[:, 0], u)
        self.Q = np.diag(self.q_psd * dt)
        super().predict(u)

    def hjacobian(self, x):
        """H of eq. (23), shape (dim_z, 6)."""
        return self._H

    def hx(self, x):
        """Predicted measurement ``H x``, shape (dim_z, 1)."""
        return self._H @ x

    def residual(self, z, hx):
        """``z - hx`` with the yaw component wrapped to [-pi, pi)."""
        y = z - hx
        if self.dim_z == 3:
            y[2] = wrap_angle(y[2])
        return y

    def update_angles(self, z, R=None):
        """filterpy's ``update`` with z = [roll_acc, pitch_acc(, yaw_gyro_int)] (rad, shape (dim_z,))."""
        z = np.asarray(z, dtype=float).reshape(self.dim_z, 1)
        self.update(z, self.hjacobian, self.hx, R=R, residual=self.residual)


def default_config(imu: ImuData) -> EkfConfig:
    """``EkfConfig()`` with the low-pass cut-off made valid for the data: min(5 Hz, 0.4 fs)."""
    return EkfConfig(lowpass_hz=min(PAPER_LOWPASS_HZ, 0.4 * imu.fs))


def measurements(imu: ImuData, lowpass_hz: float, lowpass_order: int, yaw: bool = True) -> np.ndarray:
    """The EKF's measurement vectors z_k, shape (N, 3) or (N, 2) without yaw (rad).

    Low-passed accelerometer roll and pitch (the filter assumes the nominal rate
    ``imu.fs``) and the gyro-integrated yaw computed with them.
    """
    rp = accel_angles(imu.accel, imu.fs, lowpass_hz, lowpass_order)
    if not yaw:
        return rp
    return np.column_stack([rp, gyro_integrated_yaw(imu, rp)])


def run_ekf(imu: ImuData, config: EkfConfig | None = None, name: str = "ekf",
            jacobian=None) -> Estimate:
    """Run :class:`AttitudeEKF` over a record.

    Parameters
    ----------
    imu : ImuData
        Gyro (rad/s), accelerometer (m/s^2) and times (s); non-uniform times are fine.
    config : EkfConfig, optional
        Default: :func:`default_config` of ``imu`` (``EkfConfig()`` with a cut-off the data
        can carry).
    name : str
        Label of the returned estimate.
    jacobian : callable, optional
        Passed to :class:`AttitudeEKF` (default: the corrected Jacobian).

    Returns
    -------
    Estimate
        Posterior state, P (N, 6, 6), innovation (N, m) and S (N, m, m) at every sample.
        The initial state is the first measurement (accelerometer roll/pitch, yaw 0) with
        zero biases and P0, so no update is made at t_0: its innovation row is NaN and
        its S is R.
    """
    if not isinstance(imu, ImuData):
        raise ValueError(f"imu must be an ImuData, got {type(imu).__name__}")
    cfg = default_config(imu) if config is None else config
    ekf = AttitudeEKF(cfg, jacobian=jacobian)
    z = measurements(imu, cfg.lowpass_hz, cfg.lowpass_order, yaw=ekf.dim_z == 3)
    n, m = len(imu), ekf.dim_z
    x0 = np.zeros(6)
    x0[:m] = z[0]
    ekf.x = x0.reshape(6, 1)
    xs = np.empty((n, 6))
    Ps = np.empty((n, 6, 6))
    ys = np.full((n, m), np.nan)
    Ss = np.empty((n, m, m))
    xs[0], Ps[0], Ss[0] = x0, ekf.P, ekf.R
    dt, gyro = imu.dt, imu.gyro
    for k in range(1, n):
        ekf.predict(gyro[k - 1], dt[k - 1])
        ekf.update_angles(z[k])
        xs[k] = ekf.x[:, 0]
        Ps[k] = ekf.P
        ys[k] = ekf.y[:, 0]
        Ss[k] = ekf.S
    return Estimate(t=imu.t, euler=xs[:, :3], gyro_bias=xs[:, 3:], P=Ps, innovation=ys,
                    innovation_cov=Ss, name=name)
