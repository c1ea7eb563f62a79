r"""Other attitude filters run on the same :class:`~shipekf.sensors.imu_data.ImuData`: VQF, Madgwick,
Mahony, and smsfusion's VRU and GNSS-aided INS.

Each adapter returns an :class:`~shipekf.filters.estimate.Estimate` in :mod:`shipekf`'s conventions
(``[roll, pitch, yaw]`` in rad from :func:`shipekf.core.conventions.euler_from_quat`), so they
can be scored like the EKF and the complementary filter.  VQF, Madgwick and Mahony are 6D here:
gyro and accelerometer, no magnetometer, so their yaw starts at 0 and drifts like ours; VQF is
9D with ``run_vqf(imu, mag=True)``.  smsfusion's VRU is 6D too; its ``AidedINS``
(:func:`run_smsfusion_ins`) also takes the GNSS velocity and, optionally, a heading.

Conventions checked (the tests check them again on a static tilted sensor)
--------------------------------------------------------------------------
*VQF* (``vqf`` package, Laidig & Seel 2023).  ``VQF(gyrTs)`` takes the sample **period**
(s), not the rate; ``updateBatch`` needs float64, C-contiguous (N, 3) arrays of rad/s and
m/s^2 (z up: +g at rest).  Its ``quat6D`` is ``[w, x, y, z]``, body to an earth frame with z
up: the same as :mod:`shipekf.core.conventions`.  Its ``quat9D`` (with the magnetometer, any
unit) has the same form with the earth frame's y axis along the horizontal field, magnetic
north: it knows no declination.  It estimates the gyro bias (``bias``, rad/s)
and its uncertainty (``biasSigma``); the adapter returns both (the latter as
``bias_sigma``).  VQF assumes a constant rate, so non-uniform times are rejected.

*Madgwick and Mahony* (``ahrs`` package).  ``ahrs`` silently assumes 100 Hz when no rate
is given; the adapters pass each step's own interval ``dt`` to ``updateIMU`` (and the
nominal rate to the constructor).  Units rad/s and m/s^2.  Their quaternion is ``[w, x, y,
z]`` with the accelerometer's expected direction ``R^T [0, 0, 1]`` (``updateIMU``'s
objective function), i.e. body to a z-up earth frame, the same as ours, and they start from
``ahrs.common.orientation.acc2q`` of the first sample (roll and pitch from the
accelerometer, yaw 0).  ``ahrs``' ``updateIMU`` returns the quaternion unchanged for a gyro
sample that is exactly zero (no accelerometer correction either).  Mahony estimates a gyro
bias (``b``, rad/s); the adapter records it at every step.  Madgwick's IMU form has none
(zeros).

``engine="numba"`` runs that transcription compiled, the whole loop in one call; the tests
check it against ``engine="native"`` to 1e-12.

``engine="native"`` runs a plain-Python transcription of the same ``ahrs`` 0.4.0
``updateIMU`` arithmetic, without ``ahrs``' per-call overhead (the book's chapters use it
for speed; no timing of it is kept here, and ``make bench`` does not time the peer filters);
the tests check that it agrees with ``engine="ahrs"`` to rounding error.

Default gains are BROAD's TAGP values (the one setting that minimises the mean total
error over all 39 trials, from the benchmark's ``example_code/out/*average_rmse.json``):
Madgwick beta = 0.12, Mahony Kp = 0.74, Ki = 0.0012.  They were tuned for the 9D
(magnetometer) filters on hand-held motion; nothing here re-tunes them.

*smsfusion* (4Subsea, MIT; ``smsfusion`` 1.9.1, its ``VRU`` and ``AidedINS``, error-state
(multiplicative) Kalman filters stepped once per sample in Python: the VRU costs 150-250 times
VQF's time per sample, the INS 80-100 times, measured in one process; the adapters add under
10 % to a bare loop of smsfusion's ``update``).  Checked in the source and by
``tests/test_peers.py``:

* Frames.  Its navigation frame is ``nav_frame="NED"`` (its default, used here) or ``"ENU"``;
  the body frame is whatever the sensor's axes are, made consistent with the navigation frame
  by the gravity sign alone (NED: :math:`\mathbf g^n = [0, 0, +g]`).  The adapters run it in NED
  with the marine body axes (x forward, y starboard, z down): gyro, accelerometer, lever arms
  and bias go through :data:`~shipekf.core.conventions.SNAME_FROM_BODY`, velocities through
  :data:`~shipekf.core.conventions.NED_FROM_ENU`, the quaternion back through
  :func:`~shipekf.core.conventions.quat_enu_from_ned`.  Run in ENU on our axes instead it gives
  the same quaternion, bias and velocity to rounding (the test runs both).
* Units and signs.  Rad/s (``degrees=False``) and m/s^2; the accelerometer is the specific
  force, as ours (:math:`[0, 0, -g]` at rest in its z-down axes).  ``fs`` is the sampling
  **rate** (Hz) and its step is a fixed ``1/fs``: non-uniform times are rejected.
* Quaternion.  ``[w, x, y, z]``, Hamilton, body to navigation frame (``quaternion()``;
  the state vector ``x`` is position, velocity, quaternion, accelerometer bias, gyro bias,
  16 elements).  After ``update(k)`` the state is the estimate at sample k: propagated with
  sample k - 1, corrected by the aiding given with sample k (it then projects ahead with
  sample k).
* Aiding.  ``update(f, w, vel=..., vel_var=...)``: the velocity of the **IMU** in the
  navigation frame (m/s) with its variance ((m/s)^2) per axis; its ``lever_arm`` applies to
  position aiding only, so the adapter moves the GNSS velocity from the antenna to the IMU
  itself, :math:`\mathbf v - \hat R(\hat{\boldsymbol\omega}\times\boldsymbol\ell)` with
  the prior attitude and bias (smsfusion's velocity Jacobian does not see that term).
  ``head`` is the yaw in the navigation frame, in NED the compass heading: ``HeadingData``'s
  own values.  ``update``'s ``head_degrees`` defaults to True although its docstring says
  radians: the adapter passes ``head_degrees=False``.  A vertical GNSS velocity that is not
  given (NaN) is passed as the prior's own with variance 1e12 (m/s)^2: no information.
* The VRU.  ``VRU.update`` aids the IMU with velocity 0 (``vel_var`` = 10^2 (m/s)^2) and
  position 0 (``pos_var`` = 1000^2 m^2) at **every sample**, so the weight of these
  pseudo-measurements grows with the rate.  With ``lever_arm`` the adapter runs ``AidedINS``
  with the VRU's own settings and moves the pseudo-measurements to the centre of rotation:
  velocity :math:`\hat R(\hat{\boldsymbol\omega}\times\mathbf r)`, position 0 through
  smsfusion's ``lever_arm = -r``.
* Noise.  ``err_acc`` and ``err_gyro`` (white-noise density ``N``, bias stability ``B``,
  bias correlation time ``tau_cb``) default to SMS Motion gen. 2's; the adapters give them the
  MTi-600's ``N`` and ``B`` (:mod:`shipekf.sensors.datasheet`) and smsfusion's ``tau_cb`` of
  50 s (the datasheet has none).  The accelerometer bias is not estimated (its
  ``ignore_bias_acc=True``; the VRU always).
* Start.  smsfusion's default is the identity attitude with a covariance ``P0`` of 1e-6 on
  every error state and a "cold start" that levels the attitude on the first accelerometer
  sample.  On a hull the first sample's tilt is off by several degrees, and with that ``P0``
  the VRU's inclination RMSE was 4.6-10.6 deg from 30 to 200 s and 0.16-0.62 deg after 200 s
  (realistic Beaufort 6 and 8 hulls, two runs each), 0.06-0.08 deg after 200 s with the start
  here.  The adapters start warm: roll and
  pitch from the first accelerometer sample with a 20 deg standard deviation and the velocity
  with 3 m/s (:class:`~shipekf.filters.mekf.design.MekfDesign`'s ``tilt_std`` and
  ``initial_velocity_std``), the gyro bias 0 with 0.2 deg/s (``MekfConfig.gyro_bias_std``).
* Yaw.  Neither filter knows North without a heading, and smsfusion does nothing about it: its
  yaw stays where the start put it, corrected only as far as the aiding observes it.  The VRU's
  yaw starts at 0 (with smsfusion's own 1e-3 rad) and drifts, like the other peers'.  The INS's
  yaw matters to its roll and pitch: it rotates the horizontal specific force that the velocity
  aiding compares, the wave-band accelerations do not correct a large error, and the error
  leaks into the tilt (a 60 deg error held the inclination RMSE at 1.3-3.1 deg on development
  runs).  So the INS takes its first yaw from the first heading sample (with its std), else from
  the course over ground of the mean GNSS velocity of the first 10 s of fixes when that speed is
  1 m/s or more (std 10 deg: drift angle, waves).  Below that speed its yaw starts at 0 with a
  std of pi, unknown: on the realistic hulls at zero speed its inclination RMSE after 200 s was
  then 0.04-1.7 deg, with a heading 0.034-0.036 deg.  Give it a heading.
* ``_dhda_head`` (the heading Jacobian) divides by the square of the rotation matrix's
  element (0, 0): exactly at a heading of +-90 deg it raises ``ZeroDivisionError``; the INS's
  start is moved 1e-9 rad off such a heading.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from shipekf.core.jit import njit   # numba's njit, cached on the sources it compiles

from shipekf.core.conventions import (NED_FROM_ENU, euler_from_quat, quat_enu_from_ned, quat_from_euler,
                                      quat_ned_from_enu, rotation_matrix)
from shipekf.core.validate import check_choice, check_range, check_vector
from shipekf.filters.estimate import Estimate
from shipekf.sensors.datasheet import DEG, si
from shipekf.sensors.gnss_data import GnssData, HeadingData
from shipekf.sensors.imu_data import ImuData

BROAD_MADGWICK_BETA = 0.12
BROAD_MAHONY_KP = 0.74
BROAD_MAHONY_KI = 0.0012
ENGINES = ("ahrs", "native", "numba")
"""The engines of ``run_madgwick`` and ``run_mahony``."""
MAHONY_ENGINES = ENGINES


@dataclass(frozen=True, eq=False)
class PeerEstimate(Estimate):
    """An `Estimate` that also keeps the filter's own quaternion.

    It has the attributes of `Estimate`, and these:

    Attributes
    ----------
    quat : ndarray (N, 4)
        ``[w, x, y, z]``, body to earth (z up).
    bias_sigma : ndarray (N,) or None
        VQF's gyro-bias standard deviation (rad/s); None for the others.
    velocity : ndarray (N, 3) or None
        smsfusion's velocity of the IMU, ENU (m/s); None for the others.
    """

    quat: np.ndarray | None = None
    bias_sigma: np.ndarray | None = None
    velocity: np.ndarray | None = None


def _check(imu) -> None:
    if not isinstance(imu, ImuData):
        raise ValueError(f"imu must be an ImuData, got {type(imu).__name__}")


def _estimate(imu, q, bias, name, bias_sigma=None) -> PeerEstimate:
    return PeerEstimate(t=imu.t, euler=euler_from_quat(q), gyro_bias=bias, name=name, quat=q,
                        bias_sigma=bias_sigma)


# ------------------------------------------------------------------------------------- VQF
def run_vqf(imu: ImuData, name: str = "vqf", mag: bool = False, **params) -> Estimate:
    """VQF on ``imu``: 6D, or 9D with ``mag=True``.

    Parameters
    ----------
    imu : ImuData
        Uniformly sampled (VQF has one fixed period); with ``mag=True`` it must have
        magnetometer samples (``imu.mag``, any unit).
    name : str
    mag : bool
        Use the magnetometer (VQF's ``quat9D``, heading from magnetic north: no declination).
    **params
        Passed to ``vqf.VQF`` (e.g. ``tauAcc`` in s, default 3 s; ``tauMag``, default 9 s).

    Returns
    -------
    PeerEstimate
        ``euler`` from ``quat6D`` or ``quat9D`` (also kept as ``quat``), ``gyro_bias`` VQF's
        bias estimate (rad/s) and ``bias_sigma`` (N,) its standard deviation (rad/s).
    """
    from vqf import VQF

    _check(imu)
    if not imu.is_uniform:
        raise ValueError("VQF needs uniformly sampled data (one fixed period); these times are not uniform")
    if mag and imu.mag is None:
        raise ValueError("run_vqf(mag=True) needs magnetometer samples; this ImuData has none (mag is None)")
    f = VQF(float(np.median(imu.dt)), **params)        # the sample PERIOD (s), not the rate
    arrays = [np.ascontiguousarray(a, dtype=np.float64) for a in
              ((imu.gyro, imu.accel, imu.mag) if mag else (imu.gyro, imu.accel))]
    out = f.updateBatch(*arrays)
    q = np.asarray(out["quat9D" if mag else "quat6D"], dtype=float)
    return _estimate(imu, q, np.asarray(out["bias"], dtype=float), name,
                     bias_sigma=np.asarray(out["biasSigma"], dtype=float))


# ------------------------------------------------------------------------ ahrs: Madgwick, Mahony
def _acc2q(a) -> np.ndarray:
    from ahrs.common.orientation import acc2q
    return np.asarray(acc2q(np.asarray(a, dtype=float).copy()), dtype=float)


def _madgwick_step(q, g, a, beta, dt):
    """One ``ahrs`` 0.4.0 ``Madgwick.updateIMU`` step in plain floats (q normalised)."""
    qw, qx, qy, qz = q
    gx, gy, gz = g
    if gx == 0.0 and gy == 0.0 and gz == 0.0:
        return q
    # qDot = 0.5 q (x) [0, g]
    dw = 0.5 * (-qx * gx - qy * gy - qz * gz)
    dx = 0.5 * (qw * gx + qy * gz - qz * gy)
    dy = 0.5 * (qw * gy - qx * gz + qz * gx)
    dz = 0.5 * (qw * gz + qx * gy - qy * gx)
    an = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
    if an > 0.0:
        ax, ay, az = a[0] / an, a[1] / an, a[2] / an
        f0 = 2.0 * (qx * qz - qw * qy) - ax
        f1 = 2.0 * (qw * qx + qy * qz) - ay
        f2 = 2.0 * (0.5 - qx * qx - qy * qy) - az
        if f0 != 0.0 or f1 != 0.0 or f2 != 0.0:
            # gradient = J^T f
            g0 = -2.0 * qy * f0 + 2.0 * qx * f1
            g1 = 2.0 * qz * f0 + 2.0 * qw * f1 - 4.0 * qx * f2
            g2 = -2.0 * qw * f0 + 2.0 * qz * f1 - 4.0 * qy * f2
            g3 = 2.0 * qx * f0 + 2.0 * qy * f1
            gn = math.sqrt(g0 * g0 + g1 * g1 + g2 * g2 + g3 * g3)
            if gn > 0.0:
                dw -= beta * g0 / gn
                dx -= beta * g1 / gn
                dy -= beta * g2 / gn
                dz -= beta * g3 / gn
    w, x, y, z = qw + dw * dt, qx + dx * dt, qy + dy * dt, qz + dz * dt
    n = math.sqrt(w * w + x * x + y * y + z * z)
    return (w / n, x / n, y / n, z / n)


_madgwick_step_compiled = njit(_madgwick_step)


@njit
def _madgwick_loop(q0, gyr, acc, beta, dt):
    """Quaternions (N, 4) of :func:`_madgwick_step` over a record, compiled."""
    n = gyr.shape[0]
    out = np.empty((n, 4))
    for i in range(4):
        out[0, i] = q0[i]
    q = (q0[0], q0[1], q0[2], q0[3])
    for k in range(1, n):
        q = _madgwick_step_compiled(q, (gyr[k, 0], gyr[k, 1], gyr[k, 2]), (acc[k, 0], acc[k, 1], acc[k, 2]),
                                    beta, dt[k - 1])
        for i in range(4):
            out[k, i] = q[i]
    return out


def _mahony_step(q, b, g, a, kp, ki, dt):
    """One ``ahrs`` 0.4.0 ``Mahony.updateIMU`` step in plain floats; returns (q, b)."""
    qw, qx, qy, qz = q
    gx, gy, gz = g
    if gx == 0.0 and gy == 0.0 and gz == 0.0:
        return q, b
    an = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
    if an > 0.0:
        ax, ay, az = a[0] / an, a[1] / an, a[2] / an
        vx = 2.0 * (qx * qz - qw * qy)                 # R^T [0, 0, 1]
        vy = 2.0 * (qw * qx + qy * qz)
        vz = 1.0 - 2.0 * (qx * qx + qy * qy)
        ex, ey, ez = ay * vz - az * vy, az * vx - ax * vz, ax * vy - ay * vx   # (a/|a|) x v
        b = (b[0] - ki * ex * dt, b[1] - ki * ey * dt, b[2] - ki * ez * dt)
        gx, gy, gz = gx - b[0] + kp * ex, gy - b[1] + kp * ey, gz - b[2] + kp * ez
    dw = 0.5 * (-qx * gx - qy * gy - qz * gz)
    dx = 0.5 * (qw * gx + qy * gz - qz * gy)
    dy = 0.5 * (qw * gy - qx * gz + qz * gx)
    dz = 0.5 * (qw * gz + qx * gy - qy * gx)
    w, x, y, z = qw + dw * dt, qx + dx * dt, qy + dy * dt, qz + dz * dt
    n = math.sqrt(w * w + x * x + y * y + z * z)
    return (w / n, x / n, y / n, z / n), b


_mahony_step_compiled = njit(_mahony_step)


@njit
def _mahony_loop(q0, gyr, acc, kp, ki, dt):
    """Quaternions (N, 4) and biases (N, 3) of :func:`_mahony_step` over a record, compiled."""
    n = gyr.shape[0]
    Q = np.empty((n, 4))
    B = np.zeros((n, 3))
    for i in range(4):
        Q[0, i] = q0[i]
    q = (q0[0], q0[1], q0[2], q0[3])
    b = (0.0, 0.0, 0.0)
    for k in range(1, n):
        q, b = _mahony_step_compiled(q, b, (gyr[k, 0], gyr[k, 1], gyr[k, 2]),
                                     (acc[k, 0], acc[k, 1], acc[k, 2]), kp, ki, dt[k - 1])
        for i in range(4):
            Q[k, i] = q[i]
        for i in range(3):
            B[k, i] = b[i]
    return Q, B


def run_madgwick(imu: ImuData, beta: float = BROAD_MADGWICK_BETA, engine: str = "ahrs",
                 name: str = "madgwick") -> Estimate:
    """Madgwick's gradient-descent filter (IMU form, ``ahrs.filters.Madgwick``) on ``imu``.

    Parameters
    ----------
    imu : ImuData
        Each step uses its own interval.
    beta : float
        Gain (rad/s), > 0; default BROAD's 0.12.
    engine : {"ahrs", "native", "numba"}
        The ``ahrs`` package, the plain-Python transcription, or that transcription compiled
        (module docstring).
    name : str

    Returns
    -------
    PeerEstimate
        ``euler``, ``quat``; ``gyro_bias`` zeros (not estimated).
    """

    _check(imu)
    check_choice("engine", engine, ENGINES)
    beta = check_range("beta", beta, 0.0, None, lo_open=True)
    gyr, acc, dt = imu.gyro, imu.accel, imu.dt
    n = len(imu)
    Q = np.empty((n, 4))
    Q[0] = _acc2q(acc[0])
    if engine == "ahrs":
        from ahrs.filters import Madgwick
        f = Madgwick(frequency=imu.fs, gain=beta)
        for k in range(1, n):
            Q[k] = f.updateIMU(Q[k - 1], gyr[k], acc[k], dt=float(dt[k - 1]))
    elif engine == "numba":
        c = np.ascontiguousarray
        Q = _madgwick_loop(Q[0] / np.linalg.norm(Q[0]), c(gyr, dtype=float), c(acc, dtype=float),
                           float(beta), c(dt, dtype=float))
    else:
        q = tuple(Q[0] / np.linalg.norm(Q[0]))
        g, a, d = gyr.tolist(), acc.tolist(), dt.tolist()
        for k in range(1, n):
            q = _madgwick_step(q, g[k], a[k], beta, d[k - 1])
            Q[k] = q
    return _estimate(imu, Q, np.zeros((n, 3)), name)


def run_mahony(imu: ImuData, kp: float = BROAD_MAHONY_KP, ki: float = BROAD_MAHONY_KI,
               engine: str = "ahrs", name: str = "mahony") -> Estimate:
    """Mahony's explicit complementary filter (IMU form, ``ahrs.filters.Mahony``) on ``imu``.

    Parameters
    ----------
    imu : ImuData
        Each step uses its own interval.
    kp, ki : float
        Proportional (rad/s) and integral (rad/s^2) gains, >= 0 (``kp`` > 0); default
        BROAD's 0.74 and 0.0012.
    engine : {"ahrs", "native", "numba"}
        As for :func:`run_madgwick`.
    name : str

    Returns
    -------
    PeerEstimate
        ``euler``, ``quat``; ``gyro_bias`` the filter's bias estimate ``b`` after each step
        (rad/s).
    """

    _check(imu)
    check_choice("engine", engine, MAHONY_ENGINES)
    kp = check_range("kp", kp, 0.0, None, lo_open=True)
    ki = check_range("ki", ki, 0.0, None)
    gyr, acc, dt = imu.gyro, imu.accel, imu.dt
    n = len(imu)
    Q = np.empty((n, 4))
    B = np.zeros((n, 3))
    Q[0] = _acc2q(acc[0])
    if engine == "ahrs":
        from ahrs.filters import Mahony
        f = Mahony(frequency=imu.fs, k_P=kp, k_I=ki if ki > 0.0 else 1.0)
        f.k_I = ki                  # the constructor rejects k_I = 0, updateIMU takes it
        for k in range(1, n):
            Q[k] = f.updateIMU(Q[k - 1], gyr[k], acc[k], dt=float(dt[k - 1]))
            B[k] = f.b
    elif engine == "numba":
        c = np.ascontiguousarray
        Q, B = _mahony_loop(Q[0] / np.linalg.norm(Q[0]), c(gyr, dtype=float), c(acc, dtype=float),
                            float(kp), float(ki), c(dt, dtype=float))
    else:
        q = tuple(Q[0] / np.linalg.norm(Q[0]))
        b = (0.0, 0.0, 0.0)
        g, a, d = gyr.tolist(), acc.tolist(), dt.tolist()
        for k in range(1, n):
            q, b = _mahony_step(q, b, g[k], a[k], kp, ki, d[k - 1])
            Q[k] = q
            B[k] = b
    return _estimate(imu, Q, B, name)


# -------------------------------------------------------------------- smsfusion: VRU, AidedINS
SMS_TAU_CB = 50.0
"""Bias correlation time (s) given to smsfusion's noise models, its own default (the MTi-600
datasheet gives none)."""
SMS_TILT_STD = 20.0 * DEG
"""Standard deviation (rad) of the first roll and pitch, about the first accelerometer sample's:
``MekfDesign.tilt_std``."""
SMS_VELOCITY_STD = 3.0
"""Standard deviation (m/s) of the first velocity when no fix gives it, ``MekfDesign.initial_velocity_std``."""
SMS_GYRO_BIAS_STD = 0.2 * DEG
"""Standard deviation (rad/s) of the gyro bias at switch-on, ``MekfConfig.gyro_bias_std``."""
SMS_VRU_YAW_STD = 1e-3
"""Standard deviation (rad) of the VRU's first yaw, smsfusion's own (its yaw is relative to the start)."""
SMS_ALIGN_S = 10.0
"""Without a heading, the fixes of the INS's first this many seconds give its first yaw."""
SMS_ALIGN_SPEED = 1.0
"""Without a heading, the least mean speed over ground (m/s) whose course gives the INS's first yaw."""
SMS_COURSE_YAW_STD = 10.0 * DEG
"""Standard deviation (rad) of a first yaw from the course over ground (drift angle, waves)."""
SMS_VRU_VELOCITY_STD = 10.0
"""``VRU.update``'s default zero-velocity standard deviation (m/s), sqrt of its ``vel_var``."""
SMS_VRU_POSITION_STD = 1000.0
"""``VRU.update``'s default zero-position standard deviation (m), sqrt of its ``pos_var``."""
_SMS_NO_INFORMATION = 1e12          # (m/s)^2: a vertical velocity that is not given
_SMS_PARAMS = ("err_acc", "err_gyro", "g", "P0_prior")
_TB = np.array([1.0, -1.0, -1.0])   # the diagonal of SNAME_FROM_BODY: our body axes <-> smsfusion's


def _sms_noise(params: dict) -> dict:
    out = {"err_acc": {"N": si("accel_noise_density"), "B": si("accel_bias"), "tau_cb": SMS_TAU_CB},
           "err_gyro": {"N": si("gyro_noise_density"), "B": si("gyro_bias_stability"), "tau_cb": SMS_TAU_CB}}
    out.update(params)
    return out


def _sms_check(imu, params: dict, allowed: tuple, who: str) -> None:
    _check(imu)
    if not imu.is_uniform:
        raise ValueError(f"{who} needs uniformly sampled data (smsfusion steps a fixed 1/fs); "
                         f"these times are not uniform")
    bad = sorted(set(params) - set(allowed))
    if bad:
        raise ValueError(f"{who} got {', '.join(map(repr, bad))}; allowed smsfusion settings: {', '.join(allowed)}")


def _lever(name: str, value) -> np.ndarray:
    return np.array(check_vector(name, (0.0, 0.0, 0.0) if value is None else value, 3, -200.0, 200.0))


def _accel_quat(a, yaw: float) -> np.ndarray:
    """Our quaternion (body to ENU) of roll and pitch from one accelerometer sample and ``yaw`` (rad)."""
    roll = math.atan2(a[1], a[2])
    pitch = math.atan2(-a[0], math.hypot(a[1], a[2]))
    return quat_from_euler(np.array([roll, pitch, yaw]))


def _sms_p0(q: np.ndarray, n: int, tilt_std: float, yaw_std: float, vel_std, pos_std: float = 1e-3) -> np.ndarray:
    """smsfusion's P0 (n, n), n = 12 or 15 (with the accelerometer bias), for our start attitude ``q``.

    Its attitude error is a body-frame rotation (``q (x) dq``) of its z-down axes; the earth-frame
    errors (roll/pitch ``tilt_std``, yaw ``yaw_std``, rad) are turned into it by ``T_b R^T``."""
    P = np.zeros((n, n))
    P[0:3, 0:3] = np.eye(3) * pos_std**2                          # smsfusion's own 1e-6 m^2
    P[3:6, 3:6] = np.diag(np.broadcast_to(np.asarray(vel_std, dtype=float) ** 2, (3,)))
    M = rotation_matrix(euler_from_quat(q)).T * _TB[:, None]
    P[6:9, 6:9] = M @ np.diag([tilt_std**2, tilt_std**2, yaw_std**2]) @ M.T
    g = slice(9, 12) if n == 12 else slice(12, 15)
    P[g, g] = np.eye(3) * SMS_GYRO_BIAS_STD**2
    if n == 15:
        P[9:12, 9:12] = np.eye(3) * si("accel_bias") ** 2
    return P


def _aid_index(imu: ImuData, t_aid: np.ndarray) -> np.ndarray:
    """For each IMU sample the index of the aiding sample applied with it, -1 for none: each aiding
    sample goes to the nearest IMU sample (within half a period); of several, the nearest wins."""
    t = imu.t
    k = np.rint((t_aid - t[0]) * imu.fs).astype(np.int64)
    j = np.flatnonzero((k >= 0) & (k < t.size))
    out = np.full(t.size, -1, dtype=np.int64)
    order = j[np.argsort(-np.abs(t_aid[j] - t[k[j]]), kind="stable")]
    out[k[order]] = order                                         # the last written (nearest) wins
    return out


@njit
def _lever_velocity(x, w, r):
    """:math:`R(q)((\\mathbf w - \\mathbf b)\\times\\mathbf r)` for smsfusion's state ``x`` (16,)
    (quaternion at 6:10, gyro bias at 13:16), rate ``w`` (3,) and lever arm ``r`` (3,), its axes."""
    qw, qx, qy, qz = x[6], x[7], x[8], x[9]
    a0, a1, a2 = w[0] - x[13], w[1] - x[14], w[2] - x[15]
    c0, c1, c2 = a1 * r[2] - a2 * r[1], a2 * r[0] - a0 * r[2], a0 * r[1] - a1 * r[0]
    out = np.empty(3)
    out[0] = (1.0 - 2.0 * (qy * qy + qz * qz)) * c0 + 2.0 * (qx * qy - qw * qz) * c1 + 2.0 * (qx * qz + qw * qy) * c2
    out[1] = 2.0 * (qx * qy + qw * qz) * c0 + (1.0 - 2.0 * (qx * qx + qz * qz)) * c1 + 2.0 * (qy * qz - qw * qx) * c2
    out[2] = 2.0 * (qx * qz - qw * qy) * c0 + 2.0 * (qy * qz + qw * qx) * c1 + (1.0 - 2.0 * (qx * qx + qy * qy)) * c2
    return out


def _sms_estimate(imu, X, C, name) -> PeerEstimate:
    """Our `PeerEstimate` from smsfusion's states ``X`` (N, 16) and the covariances ``C`` (N, 6, 6) of
    its attitude and gyro-bias errors (its body axes)."""
    from shipekf.filters.mekf.estimate import euler_covariance

    q = quat_enu_from_ned(X[:, 6:10])
    euler = euler_from_quat(q)
    # earth-frame (ENU) attitude error = R T_b da, our bias error = T_b db
    M = np.zeros((len(q), 6, 6))
    M[:, :3, :3] = rotation_matrix(euler) * _TB
    M[:, 3:, 3:] = np.diag(_TB)
    C_earth = M @ C @ np.swapaxes(M, 1, 2)
    P = euler_covariance(q, 0.5 * (C_earth + np.swapaxes(C_earth, 1, 2)))
    return PeerEstimate(t=imu.t, euler=euler, gyro_bias=X[:, 13:16] * _TB, P=P, name=name, quat=q,
                        velocity=X[:, 3:6] @ NED_FROM_ENU.T)


def run_smsfusion_vru(imu: ImuData, name: str = "smsfusion-vru", lever_arm=None,
                      velocity_std: float = SMS_VRU_VELOCITY_STD, position_std: float = SMS_VRU_POSITION_STD,
                      **params) -> PeerEstimate:
    r"""smsfusion's vertical reference unit (``smsfusion.VRU``) on ``imu``: roll and pitch from
    zero-velocity and zero-position pseudo-aiding.

    Conventions, start and noise: the module docstring.

    Parameters
    ----------
    imu : ImuData
        Uniformly sampled (smsfusion steps a fixed ``1/fs``).
    name : str
    lever_arm : 3 floats, optional
        The IMU's position relative to the centre of rotation, our body frame (m), each in
        [-200, 200]: given, the pseudo-measurements are of the centre of rotation (smsfusion's
        ``AidedINS`` with the VRU's settings); None, smsfusion's ``VRU`` itself, of the IMU.
    velocity_std : float
        Standard deviation of the zero-velocity pseudo-measurement (m/s), in (0, 1e4]; applied at
        every sample; smsfusion's default 10 m/s.  The free parameter that matters most.
    position_std : float
        Standard deviation of the zero-position pseudo-measurement (m), in (0, 1e6]; smsfusion's
        default 1000 m.
    **params
        smsfusion's ``err_acc``, ``err_gyro`` (dicts of ``N``, ``B``, ``tau_cb``; default the
        MTi-600's ``N`` and ``B``, ``tau_cb`` 50 s), ``g`` (m/s^2) or ``P0_prior`` ((12, 12), its
        error-state order; default the start of the module docstring).

    Returns
    -------
    PeerEstimate
        ``euler`` (N, 3) rad and ``quat`` (N, 4) (body to ENU), ``gyro_bias`` (N, 3) its bias
        estimate (rad/s, our body axes), ``P`` (N, 6, 6) the covariance of [roll, pitch, yaw, b_p,
        b_q, b_r] from its error covariance (so ``std`` (N, 6) holds their standard deviations,
        rad and rad/s; yaw's grows, unobserved), ``velocity`` (N, 3) its IMU velocity, ENU (m/s).
    """
    import smsfusion

    _sms_check(imu, params, _SMS_PARAMS, "run_smsfusion_vru")
    velocity_std = check_range("velocity_std", velocity_std, 0.0, 1e4, lo_open=True)
    position_std = check_range("position_std", position_std, 0.0, 1e6, lo_open=True)
    r_b = None if lever_arm is None else _lever("lever_arm", lever_arm)
    n = len(imu)
    f = np.ascontiguousarray(imu.accel * _TB)
    w = np.ascontiguousarray(imu.gyro * _TB)
    q0 = _accel_quat(imu.accel[0], 0.0)
    x0 = np.zeros(16)
    x0[6:10] = quat_ned_from_enu(q0)
    kw = _sms_noise(params)
    kw.setdefault("P0_prior", _sms_p0(q0, 12, SMS_TILT_STD, SMS_VRU_YAW_STD, SMS_VELOCITY_STD))
    vel_var = np.full(3, velocity_std**2)
    pos_var = np.full(3, position_std**2)
    X = np.empty((n, 16))
    C = np.empty((n, 6, 6))
    if r_b is None:
        flt = smsfusion.VRU(imu.fs, x0_prior=x0, nav_frame="NED", cold_start=False, **kw)
        for k in range(n):
            flt.update(f[k], w[k], pos_var=pos_var, vel_var=vel_var)
            X[k] = flt.x
            C[k] = flt.P[6:, 6:]
    else:
        r = r_b * _TB
        x0[0:3] = NED_FROM_ENU @ rotation_matrix(euler_from_quat(q0)) @ r_b       # the centre at 0
        flt = smsfusion.AidedINS(imu.fs, x0_prior=x0, nav_frame="NED", lever_arm=-r, ignore_bias_acc=True,
                                 cold_start=False, **kw)
        zero = np.zeros(3)
        for k in range(n):
            vel = _lever_velocity(flt.x_prior, w[k], r)
            flt.update(f[k], w[k], pos=zero, pos_var=pos_var, vel=vel, vel_var=vel_var)
            X[k] = flt.x
            C[k] = flt.P[6:, 6:]
    return _sms_estimate(imu, X, C, name)


def _overlap(imu: ImuData, t_aid: np.ndarray, what: str) -> np.ndarray:
    index = _aid_index(imu, t_aid)
    if not (index >= 0).any():
        raise ValueError(f"{what}.t spans [{t_aid[0]:g}, {t_aid[-1]:g}] s, outside the IMU's [{imu.t[0]:g}, "
                         f"{imu.t[-1]:g}] s; allowed: samples within half a period of an IMU sample")
    return index


def run_smsfusion_ins(imu: ImuData, gnss: GnssData, name: str = "smsfusion-ins", lever_arm=None,
                      gnss_lever_arm=(0.0, 0.0, 0.0), heading: HeadingData | None = None,
                      **params) -> PeerEstimate:
    r"""smsfusion's aided INS (``smsfusion.AidedINS``) on ``imu``, aided with the GNSS velocity
    at the fixes' times and with the heading when given; between them it only predicts.

    Conventions, start, noise and the first yaw: the module docstring.  Each fix (and heading)
    is applied with the IMU sample nearest its time (within half a period, else ignored; of
    several fixes at one sample, the nearest); the velocity of the antenna is moved to the IMU by
    the estimated attitude and rate.  The first velocity is the first fix's, moved so.

    Parameters
    ----------
    imu : ImuData
        Uniformly sampled (smsfusion steps a fixed ``1/fs``).
    gnss : GnssData
        Antenna velocity (ENU, m/s) and its standard deviation; at least one fix within the IMU's
        times.  A vertical that is not given (NaN) aids nothing.
    name : str
    lever_arm : 3 floats, optional
        The IMU's position relative to the centre of rotation (the reference point of
        ``gnss_lever_arm``), our body frame (m), each in [-200, 200]; None is (0, 0, 0).
    gnss_lever_arm : 3 floats
        The GNSS antenna's position relative to the same point, body frame (m), each in [-200, 200].
    heading : HeadingData, optional
        True heading (clockwise from North, rad) and its standard deviation; at least one sample
        within the IMU's times.  Without it the yaw is North-less (module docstring).
    **params
        smsfusion's ``err_acc``, ``err_gyro``, ``g``, ``P0_prior`` (as for
        :func:`run_smsfusion_vru`; (15, 15) with ``ignore_bias_acc=False``) or
        ``ignore_bias_acc`` (default True: the accelerometer bias is not estimated).

    Returns
    -------
    PeerEstimate
        As :func:`run_smsfusion_vru`'s: ``euler``, ``quat``, ``gyro_bias``, ``P`` (``std``) and
        ``velocity`` (the IMU's, ENU, m/s).
    """
    import smsfusion

    from shipekf.core.conventions import yaw_from_compass_heading

    _sms_check(imu, params, _SMS_PARAMS + ("ignore_bias_acc",), "run_smsfusion_ins")
    if not isinstance(gnss, GnssData):
        raise ValueError(f"gnss must be a GnssData, got {type(gnss).__name__}")
    if heading is not None and not isinstance(heading, HeadingData):
        raise ValueError(f"heading must be a HeadingData or None, got {type(heading).__name__}")
    ell = (_lever("gnss_lever_arm", gnss_lever_arm) - _lever("lever_arm", lever_arm)) * _TB  # antenna - IMU
    gi = _overlap(imu, gnss.t, "gnss")
    hi = None if heading is None else _overlap(imu, heading.t, "heading")
    n = len(imu)
    f = np.ascontiguousarray(imu.accel * _TB)
    w = np.ascontiguousarray(imu.gyro * _TB)
    vertical = gnss.has_vertical
    ned = [1, 0, 2]                                 # NED_FROM_ENU without 0 x NaN
    vel_n = gnss.velocity[:, ned] * [1.0, 1.0, -1.0]
    var_n = gnss.velocity_std[:, ned] ** 2
    if not vertical:
        var_n[:, 2] = _SMS_NO_INFORMATION
    fixes = np.unique(gi[gi >= 0])
    j0 = int(fixes[0])
    if heading is not None:
        yaw0 = float(yaw_from_compass_heading(heading.heading[int(hi[hi >= 0].min())]))
        yaw_std = heading.heading_std
    else:
        early = fixes[gnss.t[fixes] <= gnss.t[j0] + SMS_ALIGN_S]
        ve, vn = gnss.velocity[early, 0].mean(), gnss.velocity[early, 1].mean()
        if math.hypot(ve, vn) >= SMS_ALIGN_SPEED:
            yaw0, yaw_std = math.atan2(vn, ve), SMS_COURSE_YAW_STD
        else:
            yaw0, yaw_std = 0.0, math.pi
    q0 = _accel_quat(imu.accel[0], yaw0)
    x0 = np.zeros(16)
    x0[6:10] = quat_ned_from_enu(q0)
    if heading is not None and 1.0 - 2.0 * (x0[8] ** 2 + x0[9] ** 2) == 0.0:
        q0 = _accel_quat(imu.accel[0], yaw0 + 1e-9)     # smsfusion's _dhda_head divides by it
        x0[6:10] = quat_ned_from_enu(q0)
    x0[3:6] = vel_n[j0] - _lever_velocity(x0, w[0], ell)
    vel_std0 = np.sqrt(var_n[j0])
    if not vertical:
        x0[5], vel_std0[2] = 0.0, SMS_VELOCITY_STD
    kw = _sms_noise(params)
    m = 12 if kw.get("ignore_bias_acc", True) else 15
    kw.setdefault("P0_prior", _sms_p0(q0, m, SMS_TILT_STD, yaw_std, vel_std0))
    flt = smsfusion.AidedINS(imu.fs, x0_prior=x0, nav_frame="NED", cold_start=False, **kw)
    head_var = None if heading is None else heading.heading_std ** 2
    X = np.empty((n, 16))
    C = np.empty((n, m - 6, m - 6))
    for k in range(n):
        j = gi[k]
        h = -1 if hi is None else hi[k]
        if j < 0 and h < 0:
            flt.update(f[k], w[k])
        else:
            aid = {}
            if j >= 0:
                prior = flt.x_prior
                vel = vel_n[j] - _lever_velocity(prior, w[k], ell)
                if not vertical:
                    vel[2] = prior[5]
                aid.update(vel=vel, vel_var=var_n[j])
            if h >= 0:
                aid.update(head=float(heading.heading[h]), head_var=head_var, head_degrees=False)
            flt.update(f[k], w[k], **aid)
        X[k] = flt.x
        C[k] = flt.P[6:, 6:]
    if m == 15:
        C = C[:, [0, 1, 2, 6, 7, 8]][:, :, [0, 1, 2, 6, 7, 8]]    # attitude, gyro bias
    return _sms_estimate(imu, X, C, name)


def run_all(imu: ImuData, engine: str = "numba") -> dict:
    """VQF, Madgwick and Mahony with their default settings: ``{name: Estimate}``; Madgwick and
    Mahony by ``engine`` (default the compiled transcription, equal to the Python one within
    1e-12, ``tests/test_peers.py``)."""
    return {"VQF": run_vqf(imu), "Madgwick": run_madgwick(imu, engine=engine),
            "Mahony": run_mahony(imu, engine=engine)}
