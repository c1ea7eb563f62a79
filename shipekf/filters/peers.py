r"""Other attitude filters run on the same :class:`~shipekf.sensors.imu_data.ImuData`: VQF, Madgwick, Mahony.

Each adapter returns an :class:`~shipekf.filters.estimate.Estimate` in :mod:`shipekf`'s conventions
(``[roll, pitch, yaw]`` in rad from :func:`shipekf.core.conventions.euler_from_quat`), so they
can be scored like the EKF and the complementary filter.  All three are 6D here: gyro and
accelerometer, no magnetometer, so their yaw starts at 0 and drifts like ours; VQF is 9D with
``run_vqf(imu, mag=True)``.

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
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from shipekf.core.jit import njit   # numba's njit, cached on the sources it compiles

from shipekf.core.conventions import euler_from_quat
from shipekf.core.validate import check_choice, check_range
from shipekf.filters.estimate import Estimate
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
    """

    quat: np.ndarray | None = None
    bias_sigma: np.ndarray | None = None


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


def run_all(imu: ImuData, engine: str = "numba") -> dict:
    """VQF, Madgwick and Mahony with their default settings: ``{name: Estimate}``; Madgwick and
    Mahony by ``engine`` (default the compiled transcription, equal to the Python one within
    1e-12, ``tests/test_peers.py``)."""
    return {"VQF": run_vqf(imu), "Madgwick": run_madgwick(imu, engine=engine),
            "Mahony": run_mahony(imu, engine=engine)}
