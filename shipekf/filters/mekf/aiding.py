r"""What the MEKF does besides the zero-mean model on a ship: GNSS velocity, heading, manoeuvres.

**GNSS velocity.**  The antenna's earth-frame velocity is
:math:`\mathbf v_a = \mathbf v - \hat R(\hat{\boldsymbol\omega}\times(\mathbf r - \mathbf r_a))`
for the sensor's velocity :math:`\mathbf v`, the sensor's lever arm :math:`\mathbf r` and the
antenna's :math:`\mathbf r_a` (both from the centre of rotation, body frame): the centre
velocity of :func:`~shipekf.filters.mekf.model.centre` with the lever arm
:math:`\mathbf r - \mathbf r_a`.  Its Jacobian is :func:`~shipekf.filters.mekf.model.jac_H`'s
with the yaw column that the zero-mean model leaves out (:func:`jac_H_yaw`): a velocity in
an earth frame tied to North constrains the heading, through the accelerations and the turns
that rotate the measured velocity.  While aided, the integrated velocity is the sensor's true
velocity (no leak) and the specific force's yaw column is back in F (:func:`jac_F_yaw`).

**Heading.**  The ZYX yaw :math:`\psi = \operatorname{atan2}(R_{10}, R_{00})` of
:math:`R = \operatorname{Exp}(\delta\boldsymbol\theta)\hat R` has the Jacobian
:math:`[-R_{20}R_{00}/h^2,\ -R_{20}R_{10}/h^2,\ 1]` with :math:`h^2 = R_{00}^2 + R_{10}^2`
(:func:`heading_innovation`), the magnetometer's form with the body's x axis for the field.

**The earth frame's North.**  Without a heading sensor or a magnetometer the filter's yaw
starts at an arbitrary value.  :func:`rotate_frame` turns the filter's earth frame about the
vertical by an angle :math:`\alpha` (the attitude, the velocity and the covariance with it),
once, when the frame is tied to North: by the first heading sample, or by the course over
ground averaged over fixes at speed (the kernel's alignment).
"""
from __future__ import annotations

import math

from shipekf.core.jit import njit
from shipekf.filters.mekf.rotations import qmul

__all__ = ["jac_F_yaw", "jac_H_yaw", "heading_innovation", "rotate_frame", "reset_block"]


@njit(error_model="numpy")
def jac_F_yaw(R, force, F, on):
    """The specific force's yaw column of the velocity rows of F, :math:`-[\\hat R\\mathbf f]_\\times`'s
    third column, when ``on`` (aided), else zero (:func:`~shipekf.filters.mekf.model.jac_F`
    never writes it)."""
    if on:
        ax = R[0, 0] * force[0] + R[0, 1] * force[1] + R[0, 2] * force[2]
        ay = R[1, 0] * force[0] + R[1, 1] * force[1] + R[1, 2] * force[2]
        F[6, 2], F[7, 2] = -ay, ax
    else:
        F[6, 2], F[7, 2] = 0.0, 0.0


@njit(error_model="numpy")
def jac_H_yaw(R, omega_hat, r, H):
    """The yaw column of the centre-velocity Jacobian (``H`` from
    :func:`~shipekf.filters.mekf.model.jac_H` with the same arguments): the third column of
    :math:`[\\hat R(\\hat{\\boldsymbol\\omega}\\times\\mathbf r)]_\\times`."""
    w0 = omega_hat[1] * r[2] - omega_hat[2] * r[1]
    w1 = omega_hat[2] * r[0] - omega_hat[0] * r[2]
    w2 = omega_hat[0] * r[1] - omega_hat[1] * r[0]
    u0 = R[0, 0] * w0 + R[0, 1] * w1 + R[0, 2] * w2
    u1 = R[1, 0] * w0 + R[1, 1] * w1 + R[1, 2] * w2
    H[0, 2], H[1, 2], H[2, 2] = u1, -u0, 0.0


@njit(error_model="numpy")
def heading_innovation(R, yaw, Hm):
    """The innovation (rad, wrapped to [-pi, pi)) of a measured yaw ``yaw`` (rad, the book's:
    counter-clockwise from East) against the attitude ``R``, and its Jacobian into ``Hm[0, :3]``
    (module docstring)."""
    h2 = R[0, 0] * R[0, 0] + R[1, 0] * R[1, 0]
    Hm[0, 0] = -R[2, 0] * R[0, 0] / h2
    Hm[0, 1] = -R[2, 0] * R[1, 0] / h2
    Hm[0, 2] = 1.0
    return (yaw - math.atan2(R[1, 0], R[0, 0]) + math.pi) % (2.0 * math.pi) - math.pi


@njit(error_model="numpy")
def rotate_frame(q, v, p, P, alpha, T, A):
    """Turn the filter's earth frame about the vertical by ``alpha`` (rad) in place: the
    attitude ``q`` (returned), the velocity ``v`` and the earth-frame error states of ``P``
    (attitude, velocity and, in the hull model, the displacement and the resonators' x/y pairs),
    :math:`P \\leftarrow TPT^T`.  ``p`` holds the hull model's displacement and resonators
    (rotated as vectors when it has seven entries); ``T`` and ``A`` are work space (n, n)."""
    n = P.shape[0]
    c, s = math.cos(alpha), math.sin(alpha)
    qz = q.copy()
    qz[0], qz[1], qz[2], qz[3] = math.cos(0.5 * alpha), 0.0, 0.0, math.sin(0.5 * alpha)
    q = qmul(qz, q)
    x, y = v[0], v[1]
    v[0], v[1] = c * x - s * y, s * x + c * y
    T[:, :] = 0.0
    for i in range(n):
        T[i, i] = 1.0
    pairs = [(0, 1), (6, 7)]
    if n > 9:
        pairs.append((9, 10))
        pairs.append((12, 14))
        pairs.append((13, 15))
        for a, b in ((0, 1), (3, 5), (4, 6)):
            x, y = p[a], p[b]
            p[a], p[b] = c * x - s * y, s * x + c * y
    for a, b in pairs:
        T[a, a], T[a, b], T[b, a], T[b, b] = c, -s, s, c
    for i in range(n):                            # A = T P
        for j in range(n):
            acc = 0.0
            for k in range(n):
                acc += T[i, k] * P[k, j]
            A[i, j] = acc
    for i in range(n):                            # P = A T^T
        for j in range(n):
            acc = 0.0
            for k in range(n):
                acc += A[i, k] * T[j, k]
            P[i, j] = acc
    return q


@njit(error_model="numpy")
def reset_block(P, lo, hi, var):
    """Forget error states ``lo:hi``: their rows and columns of ``P`` zeroed and their
    variances set to ``var`` (n,), the states' first variances."""
    n = P.shape[0]
    for i in range(lo, hi):
        for j in range(n):
            P[i, j] = 0.0
            P[j, i] = 0.0
    for i in range(lo, hi):
        P[i, i] = var[i]
