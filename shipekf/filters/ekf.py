r"""The paper's EKF (Section 2) as a subclass of filterpy's ``ExtendedKalmanFilter``.

State :math:`\mathbf x = [\phi, \theta, \psi, b_p, b_q, b_r]^T` (rad, rad/s), input the gyro
reading :math:`\mathbf u` (rad/s), process model :mod:`shipekf.filters.kinematics`.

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
Jacobian is the corrected one, :func:`shipekf.filters.kinematics.jacobian`, not eqs. (9)-(20).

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

The measurement noise R is not given in the paper; see :mod:`shipekf.filters.config` for the value
used and how it was derived.

Beyond the paper
----------------
All three are shared with :mod:`shipekf.filters.batch`, which mirrors them step for step.

*Magnetometer yaw* (``yaw_source="magnetometer"``).  After each prediction the yaw
measurement is the tilt-compensated magnetometer yaw computed with the filter's *predicted*
roll and pitch (:func:`shipekf.sensors.magnetometer.tilt_compensated_yaw`; at :math:`t_0` with the
accelerometer angles).  H stays :math:`[I_3\ 0]`: the dependence of this yaw on roll and
pitch is not linearised, i.e. they are treated as known.  Its R is ``r_std[2]``, from the
magnetometer noise (:func:`shipekf.study.noise_model.ekf_config_for`).

*Adaptive accelerometer noise* (``adaptive_r = c > 0``).  The roll and pitch entries of R at
step k are multiplied by :func:`~shipekf.filters.ekf_rules.adaptive_r_scale`, :math:`1 + c\,s_k`, where :math:`s_k`
is the squared relative departure :math:`((|\mathbf f_k| - g)/g)^2` of the low-passed
specific force whose direction gives the angles, smoothed over ``adaptive_r_tau`` seconds
(0: used sample by sample).  A sensor whose specific force is not :math:`g` long is
accelerating, and its tilt is trusted less.

*Pitch near +-90 deg.*  Eqs. (3)-(5) and the Jacobian divide by :math:`\cos\theta`; at
:math:`\theta = \pm 90^\circ` roll and yaw turn about the same axis and only their sum or
difference is defined.  The rule, the same in :mod:`shipekf.filters.batch`:

1. When :math:`|\cos\hat\theta| <` :data:`~shipekf.filters.kinematics.SINGULAR_COS`
   (pitch within 90 - :data:`~shipekf.filters.kinematics.SINGULAR_PITCH_DEG` = 5 deg of
   +-90 deg) at the state a prediction starts from, f and F are evaluated at the nearest
   pitch with :math:`|\cos\theta|` = ``SINGULAR_COS`` (:func:`~shipekf.filters.ekf_rules.desingularize`; the state
   itself is not moved), so the Euler rates stay below :math:`|\boldsymbol\omega|/` ``SINGULAR_COS``.
2. During such a step the yaw measurement is not used: its variance is multiplied by
   :data:`~shipekf.filters.ekf_rules.SINGULAR_YAW_R_FACTOR`.  The gyro-integrated yaw is computed with the
   accelerometer pitch clipped to the same band, and when the filter leaves the band it is
   re-anchored (offset) to the filter's yaw, since its integral through the singularity is
   meaningless.
3. After each update the state is kept in the canonical range :math:`|\theta| \le 90^\circ`:
   :math:`(\phi, \theta, \psi) \to (\phi + \pi, \pm\pi - \theta, \psi + \pi)` (the same
   attitude; roll and yaw wrapped), with :math:`P \to JPJ^T`,
   :math:`J = \operatorname{diag}(1, -1, 1, 1, 1, 1)` (:func:`~shipekf.filters.ekf_rules.canonicalize`), and roll in
   [-180, 180) deg.  Roll innovations beyond +-180 deg (the accelerometer roll wraps when
   the sensor is upside down) are wrapped, as the yaw innovation always is.
4. A sample is flagged in ``Estimate.singular`` when its prediction used rule 1 or its
   posterior pitch is in the band; a run with flagged samples gives one
   :class:`UserWarning` naming their sample ranges.  A state or covariance that still
   becomes non-finite raises ``ValueError`` naming the first such sample: no NaN is
   returned silently.

None of this changes a run whose pitch stays below 85 deg: every ship scenario of the book
gives bit-identical results with and without it.
"""
from __future__ import annotations

import math

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

from shipekf.core.conventions import wrap_angle
from shipekf.core.validate import check_choice, check_range
from shipekf.filters.config import EkfConfig
from shipekf.filters.ekf_rules import (  # noqa: F401  (the rules' names stay importable from here)
    SINGULAR_YAW_R_FACTOR, _accel_scale, _check_finite, _warn_singular, _wrap_large, adaptive_r_scale,
    canonicalize, default_config, desingularize, flag_ranges, singular_message)
from shipekf.filters.estimate import Estimate
from shipekf.filters.kinematics import SINGULAR_COS, SINGULAR_PITCH_DEG, euler_rates, jacobian  # noqa: F401
from shipekf.filters.measurements import angle_measurements
from shipekf.sensors.imu_data import ImuData
from shipekf.sensors.magnetometer import tilt_compensated_yaw

_jacobian = jacobian  # the default of AttitudeEKF's ``jacobian`` argument, which shadows the name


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
        :func:`shipekf.filters.kinematics.jacobian`; pass :func:`shipekf.filters.kinematics.paper_jacobian`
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
    singular : bool
        Whether the last prediction started in the band near pitch +-90 deg (module
        docstring, rule 1).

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
        dim_z = 2 if cfg.yaw_source == "none" else 3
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
        self._x_eval = self.x[:, 0]
        self.singular = False
        if jacobian is not None and not callable(jacobian):
            raise ValueError(f"jacobian must be callable, got {type(jacobian).__name__}")
        self.jacobian_fn = _jacobian if jacobian is None else jacobian

    def predict_x(self, u=0):
        """Eqs. (26)-(28): ``x <- x + dt f(x, u)`` with the ``dt`` given to :meth:`predict`
        (f evaluated at :func:`~shipekf.filters.ekf_rules.desingularize` of x)."""
        self.x = self.x + self._dt * euler_rates(self._x_eval, u)[:, None]

    def predict(self, u=0, dt=None):
        """Predict over ``dt`` (s, > 0) with gyro reading ``u`` (rad/s, shape (3,)).

        Sets ``F = I + dt * jacobian_fn(x, u)`` (eq. 21) and ``Q = diag(q_psd) * dt`` at the
        current (posterior) state, then runs filterpy's ``predict``, which calls
        :meth:`predict_x` and ``P = F P F^T + Q``.  Near pitch +-90 deg both use
        :func:`~shipekf.filters.ekf_rules.desingularize` of the state, and :attr:`singular` is set True.
        """
        dt = check_range("dt", dt, 0.0, None, lo_open=True)
        u = np.asarray(u, dtype=float)
        self._dt = dt
        self._x_eval, flagged = desingularize(self.x[:, 0])
        self.singular = bool(flagged)
        self.F = self._I + dt * self.jacobian_fn(self._x_eval, u)
        self.Q = np.diag(self.q_psd * dt)
        super().predict(u)

    def hjacobian(self, x):
        """H of eq. (23), shape (dim_z, 6)."""
        return self._H

    def hx(self, x):
        """Predicted measurement ``H x``, shape (dim_z, 1)."""
        return self._H @ x

    def residual(self, z, hx):
        """``z - hx`` with the yaw component wrapped to [-pi, pi), and the roll component
        where it exceeds +-pi."""
        y = z - hx
        y[0] = _wrap_large(y[0])
        if self.dim_z == 3:
            y[2] = wrap_angle(y[2])
        return y

    def update_angles(self, z, R=None):
        """filterpy's ``update`` with z = [roll_acc, pitch_acc(, yaw_gyro_int)] (rad, shape (dim_z,))."""
        z = np.asarray(z, dtype=float).reshape(self.dim_z, 1)
        self.update(z, self.hjacobian, self.hx, R=R, residual=self.residual)
        x, self.P = canonicalize(self.x[:, 0], self.P)   # |pitch| <= 90 deg (module docstring)
        self.x = x.reshape(6, 1)


ENGINES = ("filterpy", "compiled")
"""Engines of :func:`shipekf.run_ekf`: filterpy's ``ExtendedKalmanFilter`` (the reference the
book shows) or the compiled twin (:mod:`shipekf.filters.batch_kernel`)."""


def run_ekf(imu: ImuData, config: EkfConfig | None = None, name: str = "ekf",
            jacobian=None, engine: str = "filterpy") -> Estimate:
    """Run :class:`AttitudeEKF` over a record.

    Parameters
    ----------
    imu : ImuData
        Gyro (rad/s), accelerometer (m/s^2) and times (s); non-uniform times are fine.
    config : EkfConfig, optional
        Default: :func:`~shipekf.filters.ekf_rules.default_config` of ``imu`` (``EkfConfig()`` with
        a cut-off the data can carry).
    name : str
        Label of the returned estimate.
    jacobian : callable, optional
        Passed to :class:`AttitudeEKF` (default: the corrected Jacobian); the compiled engine
        takes only :func:`~shipekf.filters.kinematics.jacobian` and
        :func:`~shipekf.filters.kinematics.paper_jacobian`.
    engine : {"filterpy", "compiled"}
        ``"filterpy"``: :class:`AttitudeEKF`, a Python loop over filterpy's
        ``ExtendedKalmanFilter`` (the reference).  ``"compiled"``: the same filter compiled
        with numba (:func:`shipekf.run_ekf_batch` with one run), equal to it within 1e-9 rad
        (``tests/test_batch.py``) and far faster; its P update is :math:`P - KSK^T` (through
        the Cholesky factor of S) instead of the Joseph form, see
        :mod:`shipekf.filters.batch_kernel`.

    Returns
    -------
    Estimate
        Posterior state, P (N, 6, 6), innovation (N, m) and S (N, m, m) at every sample,
        and ``singular`` (N,) (module docstring; a :class:`UserWarning` when any is set).
        The initial state is the first measurement (accelerometer roll/pitch, yaw 0, or the
        magnetometer yaw) with zero biases and P0, so no update is made at t_0: its
        innovation row is NaN and its S is R.

    Raises
    ------
    ValueError
        For a bad input, ``yaw_source="magnetometer"`` without ``imu.mag``, or a state that
        became non-finite.
    """
    if not isinstance(imu, ImuData):
        raise ValueError(f"imu must be an ImuData, got {type(imu).__name__}")
    check_choice("engine", engine, ENGINES)
    if engine == "compiled":
        from shipekf.filters.batch import run_one

        return run_one(imu, config, name, jacobian)
    cfg = default_config(imu) if config is None else config
    use_mag = isinstance(cfg, EkfConfig) and cfg.yaw_source == "magnetometer"
    if use_mag and imu.mag is None:
        raise ValueError("ekf.yaw_source = 'magnetometer' needs magnetometer readings; imu.mag is None")
    ekf = AttitudeEKF(cfg, jacobian=jacobian)
    z = angle_measurements(imu, cfg.lowpass_hz, cfg.lowpass_order, yaw=cfg.yaw_source == "gyro-integrated")
    n, m = len(imu), ekf.dim_z
    if use_mag:
        z = np.column_stack([z, np.zeros(n)])
        z[0, 2] = tilt_compensated_yaw(imu.mag[0], z[0, 0], z[0, 1], cfg.mag_declination)
    scale = _accel_scale(imu, cfg)
    x0 = np.zeros(6)
    x0[:m] = z[0]
    ekf.x = x0.reshape(6, 1)
    xs = np.empty((n, 6))
    Ps = np.empty((n, 6, 6))
    ys = np.full((n, m), np.nan)
    Ss = np.empty((n, m, m))
    singular = np.zeros(n, dtype=bool)
    xs[0], Ps[0], Ss[0] = x0, ekf.P, ekf.R
    singular[0] = abs(math.cos(x0[1])) < SINGULAR_COS
    dt, gyro = imu.dt, imu.gyro
    yaw_offset = 0.0
    for k in range(1, n):
        ekf.predict(gyro[k - 1], dt[k - 1])
        if use_mag:
            z[k, 2] = tilt_compensated_yaw(imu.mag[k], ekf.x[0, 0], ekf.x[1, 0], cfg.mag_declination)
        elif m == 3:
            if singular[k - 1] and not ekf.singular:   # leaving the band: re-anchor (rule 2)
                yaw_offset = float(wrap_angle(ekf.x[2, 0] - z[k, 2]))
            z[k, 2] += yaw_offset
        R = None
        if scale is not None or (ekf.singular and m == 3):
            R = ekf.R.copy()
            if scale is not None:
                R[0, 0] *= scale[k]
                R[1, 1] *= scale[k]
            if ekf.singular and m == 3:
                R[2, 2] *= SINGULAR_YAW_R_FACTOR
        try:
            ekf.update_angles(z[k], R=R)
        except (ValueError, np.linalg.LinAlgError) as exc:   # e.g. NaN from a custom Jacobian
            raise ValueError(f"run_ekf: the filter state became non-finite at sample {k} ({exc})") from None
        xs[k] = ekf.x[:, 0]
        Ps[k] = ekf.P
        ys[k] = ekf.y[:, 0]
        Ss[k] = ekf.S
        singular[k] = ekf.singular or abs(math.cos(xs[k, 1])) < SINGULAR_COS
    _check_finite("run_ekf", xs, Ps)
    if singular.any():
        _warn_singular(singular, imu.t)
    return Estimate(t=imu.t, euler=xs[:, :3], gyro_bias=xs[:, 3:], P=Ps, innovation=ys,
                    innovation_cov=Ss, name=name, singular=singular)
