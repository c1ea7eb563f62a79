r"""The MEKF's error-state model: the Jacobians of its error dynamics and of its measurements.

Nominal state: the attitude quaternion :math:`\hat q` (body to earth), the gyro bias
:math:`\hat{\mathbf b}` (rad/s, body frame), the earth-frame velocity :math:`\hat{\mathbf v}`
of the sensor (m/s) integrated from the specific force and, in the hull model, the
displacement :math:`\hat{\mathbf p}` of the centre of rotation (m) and two wave resonators
:math:`(x_a, u_a)` (m, m/s) for the earth's x and y axes.  Error state: the attitude error as an
earth-frame rotation vector, :math:`R = \operatorname{Exp}(\delta\boldsymbol\theta)\hat R`
(rad), then :math:`\delta\mathbf b`, :math:`\delta\mathbf v` (9 states, the general model) and
:math:`\delta\mathbf p`, :math:`\delta x_x, \delta u_x, \delta x_y, \delta u_y` (16, the hull
model).

Error dynamics, with :math:`\hat{\boldsymbol\omega} = \boldsymbol\omega - \hat{\mathbf b}`,
the specific force :math:`\mathbf f` and the lever arm :math:`\mathbf r` (body frame, m):

.. math::
    \delta\dot{\boldsymbol\theta} &= -\bar R\,\delta\mathbf b - \hat R\,\mathbf n_g, \qquad
    \delta\dot{\mathbf b} = \mathbf n_b, \qquad
    \delta\dot{\mathbf v} = -[\hat R\mathbf f]_\times\,\delta\boldsymbol\theta
        - \delta\mathbf v/\tau_v + \hat R\,\mathbf n_a,\\
    \delta\dot{\mathbf p} &= H_c\,\delta\mathbf x_{1..9} - \delta\mathbf p/\tau_p, \qquad
    \dot x_a = u_a, \quad \dot u_a = -\omega_0^2 x_a - 2\zeta\omega_0 u_a + w_a,

with :math:`H_c` the Jacobian of the centre-of-rotation velocity
:math:`\mathbf v_c = \mathbf v - \hat R(\hat{\boldsymbol\omega}\times\mathbf r)`:

.. math:: H_c = \big[\,[\hat R(\hat{\boldsymbol\omega}\times\mathbf r)]_\times,\
          -\bar R[\mathbf r]_\times,\ I_3\,\big].

:math:`\bar R` is :math:`\hat R` in the general model and :math:`R_z(\hat\psi)`, the hull upright
at its current heading, in the hull model (the kernel writes those columns).  The yaw columns of
:math:`[\hat R\mathbf f]_\times` and :math:`[\hat R(\hat{\boldsymbol\omega}\times\mathbf r)]_\times`
are zero: the zero-mean pseudo-measurements constrain the tilt and the biases, never the heading
(an observability constraint; the book's chapter *The MEKF's design* says why).

Measurements: the general model's :math:`\mathbf 0 = \mathbf v_c + \mathbf e` (Jacobian
:math:`H_c`), the hull model's :math:`\mathbf 0 = \mathbf p + \mathbf e` vertically and
:math:`0 = p_a - x_a + e_a` horizontally, and the tilt-compensated magnetometer heading, whose
Jacobian with respect to :math:`\delta\boldsymbol\theta` is
:math:`[-\hat m_x\hat m_z/m_h^2,\ -\hat m_y\hat m_z/m_h^2,\ 1]` for the field
:math:`\hat{\mathbf m} = \hat R\tilde{\mathbf m}` in the estimated earth frame and
:math:`m_h^2 = \hat m_x^2 + \hat m_y^2`.
"""
from __future__ import annotations

import math

import numpy as np

from shipekf.core.jit import njit
from shipekf.filters.mekf.rotations import euler, rot

N_ERR = 9
"""The number of error states of the general model (attitude 3, gyro bias 3, velocity 3)."""
N_HULL = 16
"""The number of error states of the hull model (those nine, the displacement 3, two resonators of 2)."""

__all__ = ["N_ERR", "N_HULL", "jac_F", "jac_F_displacement", "jac_F_wave", "jac_H", "centre", "mag_yaw", "mekf_jacobians",
           "centre_velocity"]


@njit(error_model="numpy")
def jac_F(R, force, leak, F):
    """The first nine rows of the continuous-time error dynamics F (1/s) into ``F`` (module
    docstring), for the attitude ``R`` (3, 3), the specific force ``force`` (3,) (m/s^2) and the
    velocity leak ``leak`` (s)."""
    # only the entries below are ever non-zero: F must come in zeroed once (np.zeros)
    ax = R[0, 0] * force[0] + R[0, 1] * force[1] + R[0, 2] * force[2]      # R f, no BLAS call
    ay = R[1, 0] * force[0] + R[1, 1] * force[1] + R[1, 2] * force[2]
    az = R[2, 0] * force[0] + R[2, 1] * force[1] + R[2, 2] * force[2]
    for i in range(3):
        for j in range(3):
            F[i, 3 + j] = -R[i, j]
        F[6 + i, 6 + i] = -1.0 / leak
    # -[R f]x, without its yaw column (module docstring)
    F[6, 1] = az
    F[7, 0] = -az
    F[8, 0] = ay
    F[8, 1] = -ax


@njit(error_model="numpy")
def jac_F_displacement(R, force, leak, F, omega_hat, r, leak_p):
    """:func:`jac_F` with the rows of the three displacement states (rows 9-11 of F, 12 x 12 or
    more), for the bias-corrected rate ``omega_hat`` (rad/s), the lever arm ``r`` (m) and the
    displacement leak ``leak_p`` (s) (module docstring)."""
    jac_F(R, force, leak, F)
    # displacement rows: the centre velocity's Jacobian
    w0 = omega_hat[1] * r[2] - omega_hat[2] * r[1]
    w1 = omega_hat[2] * r[0] - omega_hat[0] * r[2]
    w2 = omega_hat[0] * r[1] - omega_hat[1] * r[0]
    u0 = R[0, 0] * w0 + R[0, 1] * w1 + R[0, 2] * w2             # R (omega x r)
    u1 = R[1, 0] * w0 + R[1, 1] * w1 + R[1, 2] * w2
    u2 = R[2, 0] * w0 + R[2, 1] * w1 + R[2, 2] * w2
    F[9, 1], F[10, 0], F[11, 0], F[11, 1] = -u2, u2, -u1, u0   # [R(w x r)]x, no yaw column
    F[9, 0], F[10, 1] = 0.0, 0.0
    for i in range(3):                        # -R [r]x
        for j in range(3):
            F[9 + i, 3 + j] = R[i, (j + 2) % 3] * r[(j + 1) % 3] - R[i, (j + 1) % 3] * r[(j + 2) % 3]
        F[9 + i, 6 + i] = 1.0
        F[9 + i, 9 + i] = -1.0 / leak_p


@njit(error_model="numpy")
def jac_F_wave(F, omega0, zeta):
    r"""The rows of the wave-motion states (16 x 16 F): per horizontal axis a, the displacement
    :math:`x_a` and its rate :math:`u_a` of the resonator :math:`\ddot x + 2\zeta\omega_0\dot x
    + \omega_0^2 x = w` (module docstring)."""
    for a in range(2):
        i = 12 + 2 * a
        F[i, i + 1] = 1.0
        F[i + 1, i] = -omega0 * omega0
        F[i + 1, i + 1] = -2.0 * zeta * omega0


@njit(error_model="numpy")
def jac_H(R, omega_hat, r, H):
    r"""Jacobian of the centre-of-rotation velocity into ``H`` (3, n >= 9: every column is zeroed,
    the first nine filled) (module docstring):
    attitude columns :math:`[R(\hat{\boldsymbol\omega}\times\mathbf r)]_\times` without the
    yaw column, bias columns :math:`-R[\mathbf r]_\times`, velocity columns :math:`I_3`
    (written out: no temporary arrays, no BLAS call)."""
    H[:, :] = 0.0
    w0 = omega_hat[1] * r[2] - omega_hat[2] * r[1]              # omega x r
    w1 = omega_hat[2] * r[0] - omega_hat[0] * r[2]
    w2 = omega_hat[0] * r[1] - omega_hat[1] * r[0]
    u0 = R[0, 0] * w0 + R[0, 1] * w1 + R[0, 2] * w2             # R (omega x r)
    u1 = R[1, 0] * w0 + R[1, 1] * w1 + R[1, 2] * w2
    u2 = R[2, 0] * w0 + R[2, 1] * w1 + R[2, 2] * w2
    H[0, 1], H[1, 0] = -u2, u2                                  # [u]x, no yaw column (module
    H[2, 0], H[2, 1] = -u1, u0                                  # docstring)
    for i in range(3):                                          # -R [r]x
        for j in range(3):
            H[i, 3 + j] = R[i, (j + 2) % 3] * r[(j + 1) % 3] - R[i, (j + 1) % 3] * r[(j + 2) % 3]
        H[i, 6 + i] = 1.0


@njit(error_model="numpy")
def centre(R, v, w, r, out):
    """``out = v - R (w x r)``: the earth-frame velocity of the centre of rotation (m/s), from
    the sensor's velocity ``v``, the rate ``w`` and the lever arm ``r`` (no temporary arrays)."""
    c0 = w[1] * r[2] - w[2] * r[1]
    c1 = w[2] * r[0] - w[0] * r[2]
    c2 = w[0] * r[1] - w[1] * r[0]
    for i in range(3):
        out[i] = v[i] - (R[i, 0] * c0 + R[i, 1] * c1 + R[i, 2] * c2)


@njit(error_model="numpy")
def mag_yaw(q, mk, decl, R, Hm, yy):
    r"""The tilt-compensated magnetometer yaw's innovation into ``yy[0]`` (rad, wrapped) and its
    Jacobian with respect to the attitude error into ``Hm[0, :3]`` (module docstring):
    :math:`[-m_x m_z, -m_y m_z, m_x^2 + m_y^2] / (m_x^2 + m_y^2)` of the field
    :math:`\hat R\tilde{\mathbf m}` in the estimated earth frame.  False (nothing written to
    ``yy``) when the field is too close to the vertical for a heading; ``R`` is work space."""
    rot(q, R)
    e0 = R[0, 0] * mk[0] + R[0, 1] * mk[1] + R[0, 2] * mk[2]
    e1 = R[1, 0] * mk[0] + R[1, 1] * mk[1] + R[1, 2] * mk[2]
    e2 = R[2, 0] * mk[0] + R[2, 1] * mk[1] + R[2, 2] * mk[2]
    sh = e0 * e0 + e1 * e1
    if sh <= 1e-6 * (sh + e2 * e2):               # within 0.06 deg of the vertical
        return False
    Hm[0, 0] = -e0 * e2 / sh
    Hm[0, 1] = -e1 * e2 / sh
    Hm[0, 2] = 1.0
    roll, pitch, yaw = euler(q)
    sr, cr, sp, cp = math.sin(roll), math.cos(roll), math.sin(pitch), math.cos(pitch)
    hx = cp * mk[0] + sp * (sr * mk[1] + cr * mk[2])
    hy = cr * mk[1] - sr * mk[2]
    z = math.atan2(hx, hy) - decl
    yy[0] = (z - yaw + math.pi) % (2 * math.pi) - math.pi
    return True


def mekf_jacobians(q, omega_hat, force, lever_arm, leak: float, displacement_leak: float | None = None,
                   wave: tuple | None = None):
    r"""The error-state matrices of one step (module docstring), as the filter computes them
    (with :math:`\bar R = \hat R`, the general model's bias columns).

    Parameters
    ----------
    q : array_like, shape (4,)
        Nominal attitude ``[w, x, y, z]`` (unit).
    omega_hat : array_like, shape (3,)
        Bias-corrected body rate (rad/s).
    force : array_like, shape (3,)
        Specific force at the sensor, body frame (m/s^2).
    lever_arm : array_like, shape (3,)
        r^b (m).
    leak : float
        tau_v (s).
    displacement_leak : float, optional
        tau_p (s): given, the error state has the three displacement states too.
    wave : (float, float), optional
        (omega_0 in rad/s, zeta): given with ``displacement_leak``, the error state has the four
        wave-resonator states too (x, u per horizontal axis), 16 in all.

    Returns
    -------
    F : ndarray, shape (9, 9), (12, 12) with the displacement states, (16, 16) with the wave states
        Continuous-time error dynamics (1/s).
    H : ndarray, shape (3, 9), (3, 12) or (3, 16)
        Jacobian of the centre-of-rotation velocity :func:`centre_velocity` with respect to
        the error state.
    """
    R = np.empty((3, 3))
    rot(np.asarray(q, dtype=float), R)
    ne = N_ERR if displacement_leak is None else N_ERR + (7 if wave is not None else 3)
    F = np.zeros((ne, ne))
    H = np.empty((3, ne))
    w, r = np.asarray(omega_hat, dtype=float), np.asarray(lever_arm, dtype=float)
    if displacement_leak is None:
        jac_F(R, np.asarray(force, dtype=float), float(leak), F)
    else:
        jac_F_displacement(R, np.asarray(force, dtype=float), float(leak), F, w, r, float(displacement_leak))
        if wave is not None:
            jac_F_wave(F, float(wave[0]), float(wave[1]))
    jac_H(R, w, r, H)
    return F, H


def centre_velocity(q, v, omega_hat, lever_arm) -> np.ndarray:
    """Earth-frame velocity of the centre of rotation, :math:`\\mathbf v - R(\\hat{\\boldsymbol\\omega}
    \\times\\mathbf r)` (m/s), shape (3,), from the sensor's velocity ``v`` and attitude ``q``."""
    R = np.empty((3, 3))
    rot(np.asarray(q, dtype=float), R)
    return np.asarray(v, dtype=float) - R @ np.cross(np.asarray(omega_hat, dtype=float),
                                                     np.asarray(lever_arm, dtype=float))

