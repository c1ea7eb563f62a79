r"""Quaternions and rotations of the MEKF, compiled: the exponential, the product, the
integration of a rate, the rotation matrix and the ZYX Euler angles, and the covariance of the
Euler angles from that of the filter's attitude error.

Conventions are those of :mod:`shipekf.core.conventions`: Hamilton quaternions ``[w, x, y, z]``,
body to earth, ZYX (yaw, pitch, roll) Euler angles, radians.
"""
from __future__ import annotations

import math

import numpy as np

from shipekf.core.jit import njit

__all__ = ["qexp", "qmul", "integrate", "rot", "euler", "euler_rows", "quat_exp", "euler_cov_rows"]


@njit(error_model="numpy")
def qexp(phi):
    """Unit quaternion of the rotation vector ``phi`` (3,) (rad), shape (4,)."""
    a = math.sqrt(phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2])
    out = np.empty(4)
    if a < 1e-8:
        out[0] = 1.0 - 0.125 * a * a
        s = 0.5
    else:
        out[0] = math.cos(0.5 * a)
        s = math.sin(0.5 * a) / a
    out[1] = s * phi[0]
    out[2] = s * phi[1]
    out[3] = s * phi[2]
    return out


@njit(error_model="numpy")
def qmul(p, q):
    """The Hamilton product ``p (x) q`` of two quaternions (4,), normalised."""
    out = np.empty(4)
    out[0] = p[0] * q[0] - p[1] * q[1] - p[2] * q[2] - p[3] * q[3]
    out[1] = p[0] * q[1] + p[1] * q[0] + p[2] * q[3] - p[3] * q[2]
    out[2] = p[0] * q[2] - p[1] * q[3] + p[2] * q[0] + p[3] * q[1]
    out[3] = p[0] * q[3] + p[1] * q[2] - p[2] * q[1] + p[3] * q[0]
    n = math.sqrt(out[0] * out[0] + out[1] * out[1] + out[2] * out[2] + out[3] * out[3])
    return out / n


@njit(error_model="numpy")
def integrate(q, phi):
    """``q <- q (x) Exp(phi)`` in place: :func:`qmul` of :func:`qexp`, the same arithmetic
    without the two temporary arrays (this runs at every sample)."""
    a = math.sqrt(phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2])
    if a < 1e-8:
        ew = 1.0 - 0.125 * a * a
        s = 0.5
    else:
        ew = math.cos(0.5 * a)
        s = math.sin(0.5 * a) / a
    ex, ey, ez = s * phi[0], s * phi[1], s * phi[2]
    w = q[0] * ew - q[1] * ex - q[2] * ey - q[3] * ez
    x = q[0] * ex + q[1] * ew + q[2] * ez - q[3] * ey
    y = q[0] * ey - q[1] * ez + q[2] * ew + q[3] * ex
    z = q[0] * ez + q[1] * ey - q[2] * ex + q[3] * ew
    n = math.sqrt(w * w + x * x + y * y + z * z)
    q[0] = w / n
    q[1] = x / n
    q[2] = y / n
    q[3] = z / n


@njit(error_model="numpy")
def rot(q, R):
    """The rotation matrix (body to earth) of the unit quaternion ``q`` into ``R`` (3, 3)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    R[0, 0] = 1 - 2 * (y * y + z * z)
    R[0, 1] = 2 * (x * y - w * z)
    R[0, 2] = 2 * (x * z + w * y)
    R[1, 0] = 2 * (x * y + w * z)
    R[1, 1] = 1 - 2 * (x * x + z * z)
    R[1, 2] = 2 * (y * z - w * x)
    R[2, 0] = 2 * (x * z - w * y)
    R[2, 1] = 2 * (y * z + w * x)
    R[2, 2] = 1 - 2 * (x * x + y * y)


@njit(error_model="numpy")
def euler(q):
    """ZYX Euler angles of a unit quaternion (as shipekf.core.conventions.euler_from_quat)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    s = 2 * (w * y - z * x)
    pitch = math.asin(min(1.0, max(-1.0, s)))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


@njit(error_model="numpy")
def euler_rows(qs):
    """:func:`euler` of every row of ``qs`` (N, 4) into (N, 3): the same formulas as
    :func:`shipekf.core.conventions.euler_from_quat`, without its temporary arrays (the rows
    are unit quaternions already)."""
    out = np.empty((qs.shape[0], 3))
    for k in range(qs.shape[0]):
        out[k, 0], out[k, 1], out[k, 2] = euler(qs[k])
    return out


def quat_exp(phi) -> np.ndarray:
    """Unit quaternion ``[w, x, y, z]`` of the rotation vector ``phi`` (rad), shape (4,)."""
    return qexp(np.asarray(phi, dtype=float))


@njit(error_model="numpy")
def euler_cov_rows(qs, C, out):
    r"""The covariance of [roll, pitch, yaw, biases] from the error-state covariance ``C``
    (N, 6, 6) at the attitudes ``qs`` (N, 4), into ``out`` (N, 6, 6): ``out[k] = T_k C[k] T_k^T``
    with ``T_k = diag(J_k, I_3)``, exactly symmetric (the upper triangle mirrored).

    ``J`` is the Jacobian of the ZYX Euler angles with respect to the attitude error, the
    earth-frame rotation vector :math:`\delta\boldsymbol\theta` of
    :math:`R = \operatorname{Exp}(\delta\boldsymbol\theta)\hat R`.  With :math:`R =
    R_z(\psi)R_y(\theta)R_x(\phi)`, a change of the angles turns the attitude by
    :math:`\delta\boldsymbol\theta = \mathbf e_z\delta\psi + R_z\mathbf e_y\delta\theta +
    R_zR_y\mathbf e_x\delta\phi`; inverted,

    .. math:: \begin{bmatrix}\delta\phi\\ \delta\theta\\ \delta\psi\end{bmatrix} =
              \begin{bmatrix} c_\psi/c_\theta & s_\psi/c_\theta & 0\\
                               -s_\psi & c_\psi & 0\\
                               t_\theta c_\psi & t_\theta s_\psi & 1\end{bmatrix}
              \delta\boldsymbol\theta ,

    formed from the rotation matrix without trigonometric functions:
    :math:`c_\theta = \sqrt{R_{00}^2 + R_{10}^2}`, :math:`c_\psi = R_{00}/c_\theta`,
    :math:`s_\psi = R_{10}/c_\theta`, :math:`s_\theta = -R_{20}`.  At a heading of 0 the roll error
    is the error about earth x and the pitch error the one about earth y; at 90 deg they swap.  At
    pitch +-90 deg the roll and yaw are undefined and the matrix infinite (:math:`c_\theta` is kept
    at 1e-12 or more, so it is large and finite)."""
    J = np.zeros((3, 3))
    A = np.empty((3, 6))
    for k in range(qs.shape[0]):
        w, x, y, z = qs[k, 0], qs[k, 1], qs[k, 2], qs[k, 3]
        r00 = 1.0 - 2.0 * (y * y + z * z)
        r10 = 2.0 * (x * y + w * z)
        st = -2.0 * (x * z - w * y)
        ct = max(math.sqrt(r00 * r00 + r10 * r10), 1e-12)
        cp, sp = r00 / ct, r10 / ct
        J[0, 0], J[0, 1] = cp / ct, sp / ct
        J[1, 0], J[1, 1] = -sp, cp
        J[2, 0], J[2, 1], J[2, 2] = st / ct * cp, st / ct * sp, 1.0
        c = C[k]
        for i in range(3):                        # A = J C[:3, :]
            for j in range(6):
                A[i, j] = J[i, 0] * c[0, j] + J[i, 1] * c[1, j] + J[i, 2] * c[2, j]
        o = out[k]
        for i in range(3):
            for j in range(i, 3):                 # J C_tt J^T
                v = A[i, 0] * J[j, 0] + A[i, 1] * J[j, 1] + A[i, 2] * J[j, 2]
                o[i, j] = v
                o[j, i] = v
            for j in range(3, 6):                 # J C_tb
                o[i, j] = A[i, j]
                o[j, i] = A[i, j]
        for i in range(3, 6):
            for j in range(3, 6):
                o[i, j] = c[i, j]
