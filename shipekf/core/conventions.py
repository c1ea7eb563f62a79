r"""Frames, angles and signs used everywhere in :mod:`shipekf`.

Every other module follows this page; the book's *Conventions* chapter renders it.

Frames
------
Earth frame ``n``
    Local level, right-handed, **z up** (x and y horizontal; with a magnetometer x is
    East and y North, i.e. ENU as in Xsens and BROAD).  Gravity is
    :math:`\mathbf g^n = [0, 0, -g]^T`.
Body / sensor frame ``b``
    Right-handed, **x forward, y to port (left), z up** (Xsens sensor frame).  The sensor
    is aligned with the hull; its position relative to the centre of rotation is the
    lever arm :math:`\mathbf r^b` (m).

Euler angles
------------
Sequence **ZYX** (yaw :math:`\psi`, then pitch :math:`\theta`, then roll :math:`\phi`),
stored as ``[roll, pitch, yaw]`` in rad.  The body-to-earth rotation is

.. math:: R^n_b = R_z(\psi)\,R_y(\theta)\,R_x(\phi),

so a vector with body coordinates :math:`v^b` has earth coordinates :math:`R^n_b v^b`.
Signs, all right-handed about the *body* axes of the step they belong to:

* roll  :math:`\phi > 0`: port side up, starboard down (rotation about x forward);
* pitch :math:`\theta > 0`: **bow down** (rotation about y to port; Xsens convention);
* yaw   :math:`\psi > 0`: bow turns to port, counter-clockwise seen from above.

The gyro measures :math:`\boldsymbol\omega^b = [p, q, r]^T` (rad/s) about the body x, y,
z axes.  The Euler-angle kinematics are eqs. (3)-(5) of the paper,

.. math::
    \dot\phi &= p + q\sin\phi\tan\theta + r\cos\phi\tan\theta\\
    \dot\theta &= q\cos\phi - r\sin\phi\\
    \dot\psi &= (q\sin\phi + r\cos\phi)/\cos\theta,

singular at :math:`\theta=\pm 90^\circ`; their inverse is

.. math::
    p &= \dot\phi - \dot\psi\sin\theta\\
    q &= \dot\theta\cos\phi + \dot\psi\sin\phi\cos\theta\\
    r &= -\dot\theta\sin\phi + \dot\psi\cos\phi\cos\theta .

Specific force
--------------
The accelerometer measures :math:`\mathbf f^b = (R^n_b)^T(\mathbf a^n - \mathbf g^n)`, so a
sensor at rest and level reads :math:`[0, 0, +g]` (Xsens convention), and

.. math:: \phi_{acc} = \operatorname{atan2}(f_y, f_z), \qquad
          \theta_{acc} = \operatorname{atan2}(-f_x, \sqrt{f_y^2+f_z^2}).

Quaternions
-----------
Hamilton, scalar first ``[w, x, y, z]``, rotating body to earth (the same as
:math:`R^n_b`; VQF and BROAD use this form).

Waves and response phases
-------------------------
A wave component is :math:`\eta(t) = \Re\{A e^{i(\omega_e t + \varepsilon)}\}`, and a
response with complex RAO :math:`H` is :math:`\Re\{H A e^{i(\omega_e t + \varepsilon)}\}`:
a positive phase of :math:`H` is a *lead* on the wave elevation at the centre of rotation.
Wave heading :math:`\beta` is the direction the waves travel relative to the bow:
:math:`0^\circ` following seas, :math:`90^\circ` beam seas travelling towards port
(coming from starboard), :math:`180^\circ` head seas; the encounter frequency is
:math:`\omega_e = \omega - \omega^2 U\cos\beta / g` for ship speed :math:`U`.

Compass heading and NED (SNAME)
-------------------------------
A ship's navigation reports a *compass heading* (clockwise from North) and the marine
(SNAME) attitude: earth frame NED (North, East, Down), body x forward, y to starboard,
z down, ZYX Euler angles with roll positive starboard down, pitch positive **bow up** and
yaw equal to the heading.  Both frames differ from the book's by fixed axis changes,
:data:`NED_FROM_ENU` (:math:`T_e`) and :data:`SNAME_FROM_BODY` (:math:`T_b`), so

.. math::
    R^{NED}_{SNAME} = T_e\,R^n_b\,T_b
    = R_z(\pi/2 - \psi)\,R_y(-\theta)\,R_x(\phi),

    \phi' = \phi,\quad \theta' = -\theta,\quad
    \psi' = (\pi/2 - \psi) \bmod 2\pi,

and the quaternion is :math:`q' = \tfrac{1}{\sqrt 2}[w+z,\ x+y,\ x-y,\ w-z]`:
:func:`compass_heading`, :func:`euler_ned_from_enu`, :func:`quat_ned_from_enu` and their
inverses.
"""
from __future__ import annotations

import numpy as np

from shipekf.core.validate import finite_array

G = 9.80665
"""Standard gravity (m/s^2), the paper's value."""


def rotation_matrix(euler: np.ndarray) -> np.ndarray:
    """Body-to-earth rotation matrices :math:`R^n_b` from ZYX Euler angles.

    Parameters
    ----------
    euler : array_like, shape (..., 3)
        ``[roll, pitch, yaw]`` in rad.

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    e = np.asarray(euler, dtype=float)
    cr, sr = np.cos(e[..., 0]), np.sin(e[..., 0])
    cp, sp = np.cos(e[..., 1]), np.sin(e[..., 1])
    cy, sy = np.cos(e[..., 2]), np.sin(e[..., 2])
    R = np.empty(e.shape[:-1] + (3, 3))
    R[..., 0, 0] = cy * cp
    R[..., 0, 1] = cy * sp * sr - sy * cr
    R[..., 0, 2] = cy * sp * cr + sy * sr
    R[..., 1, 0] = sy * cp
    R[..., 1, 1] = sy * sp * sr + cy * cr
    R[..., 1, 2] = sy * sp * cr - cy * sr
    R[..., 2, 0] = -sp
    R[..., 2, 1] = cp * sr
    R[..., 2, 2] = cp * cr
    return R


def euler_from_matrix(R: np.ndarray) -> np.ndarray:
    """ZYX Euler angles ``[roll, pitch, yaw]`` (rad), shape (..., 3), from :math:`R^n_b`."""
    R = np.asarray(R, dtype=float)
    roll = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    pitch = -np.arcsin(np.clip(R[..., 2, 0], -1.0, 1.0))
    yaw = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    return np.stack([roll, pitch, yaw], axis=-1)


def quat_from_euler(euler: np.ndarray) -> np.ndarray:
    """Unit quaternion ``[w, x, y, z]`` (body to earth), shape (..., 4), from ZYX Euler angles."""
    e = np.asarray(euler, dtype=float) / 2.0
    cr, sr = np.cos(e[..., 0]), np.sin(e[..., 0])
    cp, sp = np.cos(e[..., 1]), np.sin(e[..., 1])
    cy, sy = np.cos(e[..., 2]), np.sin(e[..., 2])
    return np.stack([
        cy * cp * cr + sy * sp * sr,
        cy * cp * sr - sy * sp * cr,
        cy * sp * cr + sy * cp * sr,
        sy * cp * cr - cy * sp * sr,
    ], axis=-1)


def euler_from_quat(q: np.ndarray) -> np.ndarray:
    """ZYX Euler angles (rad), shape (..., 3), from quaternions ``[w, x, y, z]`` (body to earth)."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = (q[..., i] for i in range(4))
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=-1)


def euler_rates_from_body(euler: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """Euler-angle rates (rad/s) from body rates, eqs. (3)-(5) with zero bias.

    Parameters
    ----------
    euler : array_like, shape (..., 3)
        ``[roll, pitch, yaw]`` in rad.
    omega : array_like, shape (..., 3)
        Body rates ``[p, q, r]`` in rad/s.

    Returns
    -------
    ndarray, shape (..., 3)
        ``[roll_dot, pitch_dot, yaw_dot]`` in rad/s.
    """
    e = np.asarray(euler, dtype=float)
    w = np.asarray(omega, dtype=float)
    sr, cr = np.sin(e[..., 0]), np.cos(e[..., 0])
    cp, tp = np.cos(e[..., 1]), np.tan(e[..., 1])
    p, q, r = w[..., 0], w[..., 1], w[..., 2]
    qs = q * sr + r * cr
    return np.stack([p + qs * tp, q * cr - r * sr, qs / cp], axis=-1)


def body_rates_from_euler_rates(euler: np.ndarray, euler_dot: np.ndarray) -> np.ndarray:
    """Body rates ``[p, q, r]`` (rad/s), the inverse of :func:`euler_rates_from_body`.

    Shapes as in :func:`euler_rates_from_body`.  Unlike eqs. (3)-(5) this direction is not
    singular at pitch +-90 deg.
    """
    e = np.asarray(euler, dtype=float)
    d = np.asarray(euler_dot, dtype=float)
    sr, cr = np.sin(e[..., 0]), np.cos(e[..., 0])
    sp, cp = np.sin(e[..., 1]), np.cos(e[..., 1])
    rd, pd, yd = d[..., 0], d[..., 1], d[..., 2]
    return np.stack([rd - yd * sp, pd * cr + yd * sr * cp, -pd * sr + yd * cr * cp], axis=-1)


def body_accel_from_euler(euler: np.ndarray, euler_dot: np.ndarray,
                          euler_ddot: np.ndarray) -> np.ndarray:
    """Body angular acceleration :math:`\\dot{\\boldsymbol\\omega}^b` (rad/s^2), shape (..., 3).

    The time derivative of :func:`body_rates_from_euler_rates` given the Euler angles and
    their first and second derivatives (rad, rad/s, rad/s^2).
    """
    e = np.asarray(euler, dtype=float)
    d = np.asarray(euler_dot, dtype=float)
    a = np.asarray(euler_ddot, dtype=float)
    sr, cr = np.sin(e[..., 0]), np.cos(e[..., 0])
    sp, cp = np.sin(e[..., 1]), np.cos(e[..., 1])
    rd, pd, yd = d[..., 0], d[..., 1], d[..., 2]
    ra, pa, ya = a[..., 0], a[..., 1], a[..., 2]
    p_dot = ra - cp * pd * yd - sp * ya
    q_dot = (-sr * rd * pd + cr * pa + cr * cp * rd * yd - sr * sp * pd * yd + sr * cp * ya)
    r_dot = (-cr * rd * pd - sr * pa - sr * cp * rd * yd - cr * sp * pd * yd + cr * cp * ya)
    return np.stack([p_dot, q_dot, r_dot], axis=-1)


def specific_force(euler: np.ndarray, accel_n: np.ndarray | None = None) -> np.ndarray:
    """Specific force in the body frame (m/s^2), shape (..., 3).

    :math:`\\mathbf f^b = (R^n_b)^T(\\mathbf a^n - \\mathbf g^n)` with
    :math:`\\mathbf g^n = [0, 0, -g]`; ``accel_n`` (shape (..., 3), m/s^2) is the
    translational acceleration in the earth frame (zero if omitted).
    """
    R = rotation_matrix(euler)
    a = np.zeros(R.shape[:-1]) if accel_n is None else np.asarray(accel_n, dtype=float)
    a = a + np.array([0.0, 0.0, G])
    return np.einsum("...ji,...j->...i", R, a)


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Wrap angles (rad) to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def quat_mult(p, q) -> np.ndarray:
    """Hamilton product ``p (x) q`` of ``[w, x, y, z]`` quaternions, shapes (..., 4)."""
    p = np.asarray(p, dtype=float)
    q = np.asarray(q, dtype=float)
    pw, px, py, pz = (p[..., i] for i in range(4))
    qw, qx, qy, qz = (q[..., i] for i in range(4))
    return np.stack([pw * qw - px * qx - py * qy - pz * qz,
                     pw * qx + px * qw + py * qz - pz * qy,
                     pw * qy - px * qz + py * qw + pz * qx,
                     pw * qz + px * qy - py * qx + pz * qw], axis=-1)


def quat_conj(q) -> np.ndarray:
    """Conjugate (inverse of a unit quaternion), shape (..., 4)."""
    q = np.array(q, dtype=float)
    q[..., 1:] *= -1.0
    return q


def quat_from_rotation_vector(phi) -> np.ndarray:
    r"""Unit quaternions ``[w, x, y, z]`` of rotation vectors ``phi`` (rad), shape (..., 3) to (..., 4):
    :math:`\operatorname{Exp}(\boldsymbol\phi) = [\cos(|\phi|/2),\ \sin(|\phi|/2)\,\phi/|\phi|]`."""
    r = np.asarray(phi, dtype=float)
    a = np.linalg.norm(r, axis=-1)
    small = a < 1e-12
    s = np.where(small, 0.5, np.sin(0.5 * a) / np.where(small, 1.0, a))
    return np.concatenate([np.cos(0.5 * a)[..., None], r * s[..., None]], axis=-1)


def rotation_vector_from_quat(q) -> np.ndarray:
    r"""Rotation vectors (rad), shape (..., 3), of unit quaternions ``[w, x, y, z]`` (..., 4):
    :math:`\operatorname{Log}`, the inverse of :func:`quat_from_rotation_vector`, angle in [0, pi]."""
    q = np.asarray(q, dtype=float)
    q = q * np.where(q[..., :1] < 0.0, -1.0, 1.0)
    v = q[..., 1:]
    n = np.linalg.norm(v, axis=-1)
    angle = 2.0 * np.arctan2(n, q[..., 0])
    return v * (angle / np.where(n > 0.0, n, 1.0))[..., None]


# ------------------------------------------------------------ compass heading, NED / SNAME
NED_FROM_ENU = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
""":math:`T_e`: earth coordinates East-North-Up to North-East-Down, :math:`v^{NED} = T_e v^n`
(a proper rotation, its own inverse)."""


SNAME_FROM_BODY = np.diag([1.0, -1.0, -1.0])
""":math:`T_b`: the book's body axes (x forward, y port, z up) to the SNAME body axes (x forward,
y starboard, z down), :math:`v^{SNAME} = T_b v^b` (a rotation by pi about x, its own inverse)."""


_TWO_PI = 2.0 * np.pi
_HALF_SQRT2 = np.sqrt(0.5)


def _heading(yaw: np.ndarray) -> np.ndarray:
    h = np.mod(np.pi / 2 - yaw, _TWO_PI)
    return np.where(h >= _TWO_PI, h - _TWO_PI, h)   # a tiny negative angle rounds up to 2 pi


def compass_heading(yaw):
    r"""Compass heading (clockwise from North) from the book's yaw (counter-clockwise from East).

    :math:`\chi = (\pi/2 - \psi) \bmod 2\pi`: yaw 0 (bow East) is heading pi/2, yaw pi/2
    (bow North) is heading 0.  Referenced to whatever North the yaw is: a yaw from a
    magnetometer with zero declination gives the magnetic heading.

    Parameters
    ----------
    yaw : float or array_like, shape (...)
        The book's yaw :math:`\psi` (rad), any finite value (not necessarily wrapped).

    Returns
    -------
    float or ndarray, shape (...)
        Heading :math:`\chi` (rad), in [0, 2*pi).

    Raises
    ------
    ValueError
        If ``yaw`` is not real or holds a non-finite value.
    """
    h = _heading(finite_array("yaw", yaw))
    return h[()] if h.ndim == 0 else h


def yaw_from_compass_heading(heading):
    r"""The book's yaw (counter-clockwise from East) from a compass heading (clockwise from North).

    The inverse of :func:`compass_heading`: :math:`\psi = \pi/2 - \chi`, wrapped.

    Parameters
    ----------
    heading : float or array_like, shape (...)
        Heading :math:`\chi` (rad), any finite value.

    Returns
    -------
    float or ndarray, shape (...)
        Yaw :math:`\psi` (rad), in [-pi, pi).

    Raises
    ------
    ValueError
        If ``heading`` is not real or holds a non-finite value.
    """
    y = wrap_angle(np.pi / 2 - finite_array("heading", heading))
    return y[()] if y.ndim == 0 else y


def euler_ned_from_enu(euler) -> np.ndarray:
    r"""Marine (SNAME) Euler angles from the book's: NED earth frame, body x forward, y starboard,
    z down.

    :math:`T_e R^n_b T_b = R_z(\pi/2 - \psi)\,R_y(-\theta)\,R_x(\phi)` (module docstring),
    so roll keeps its sign (positive starboard down in both), pitch changes sign (the book's
    is positive bow down, SNAME's bow up) and yaw becomes the compass heading.

    Parameters
    ----------
    euler : array_like, shape (..., 3)
        The book's ``[roll, pitch, yaw]`` (rad), body to ENU, ZYX.

    Returns
    -------
    ndarray, shape (..., 3)
        SNAME ``[roll, pitch, yaw]`` (rad), body to NED, ZYX; yaw is the heading, in [0, 2*pi).

    Raises
    ------
    ValueError
        If ``euler`` does not have 3 elements on its last axis or holds a non-finite value.
    """
    e = finite_array("euler", euler, 3, " ([roll, pitch, yaw] in rad)")
    return np.stack([e[..., 0], -e[..., 1], _heading(e[..., 2])], axis=-1)


def euler_enu_from_ned(euler_ned) -> np.ndarray:
    """The book's Euler angles from marine (SNAME) ones, the inverse of :func:`euler_ned_from_enu`.

    Parameters
    ----------
    euler_ned : array_like, shape (..., 3)
        SNAME ``[roll, pitch, yaw]`` (rad): body (x forward, y starboard, z down) to NED, ZYX,
        roll positive starboard down, pitch positive bow up, yaw the heading.

    Returns
    -------
    ndarray, shape (..., 3)
        The book's ``[roll, pitch, yaw]`` (rad), body to ENU; yaw in [-pi, pi).

    Raises
    ------
    ValueError
        If ``euler_ned`` does not have 3 elements on its last axis or holds a non-finite value.
    """
    e = finite_array("euler_ned", euler_ned, 3, " ([roll, pitch, yaw] in rad)")
    return np.stack([e[..., 0], -e[..., 1], wrap_angle(np.pi / 2 - e[..., 2])], axis=-1)


def _swap_quat(name: str, q) -> np.ndarray:
    q = finite_array(name, q, 4, " ([w, x, y, z])")
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    zero = np.flatnonzero(norm.reshape(-1) == 0.0)
    if zero.size:
        idx = np.unravel_index(int(zero[0]), q.shape[:-1])
        at = f"[{', '.join(map(str, idx))}]" if idx else ""
        raise ValueError(f"{name}{at} = [0, 0, 0, 0] is not a rotation (zero norm)")
    q = q / norm
    w, x, y, z = (q[..., i] for i in range(4))
    return _HALF_SQRT2 * np.stack([w + z, x + y, x - y, w - z], axis=-1)


def quat_ned_from_enu(quat) -> np.ndarray:
    r"""Marine (SNAME) attitude quaternion from the book's: body (x forward, y starboard, z down)
    to NED.

    :math:`q' = q_e \otimes q \otimes q_b` with :math:`q_b = [0, 1, 0, 0]` (:data:`SNAME_FROM_BODY`)
    and :math:`q_e = -[0, 1, 1, 0]/\sqrt 2` (:data:`NED_FROM_ENU`), which is

    .. math:: q' = \tfrac{1}{\sqrt 2}\,[w + z,\ x + y,\ x - y,\ w - z] .

    The map is linear, so a continuous series stays continuous (no sign flips are added), and it
    is its own inverse.  It is the rotation of :func:`euler_ned_from_enu`:
    ``quat_from_euler(euler_ned_from_enu(e))`` equals it up to the sign of the quaternion.

    Parameters
    ----------
    quat : array_like, shape (..., 4)
        The book's ``[w, x, y, z]`` (Hamilton, body to ENU, e.g. the ``q_w``..``q_z`` columns of
        ``shipekf filter`` or BROAD's ``opt_quat`` without its missing rows); normalised first.

    Returns
    -------
    ndarray, shape (..., 4)
        Unit ``[w, x, y, z]``, Hamilton, SNAME body to NED.

    Raises
    ------
    ValueError
        If ``quat`` does not have 4 elements on its last axis, holds a non-finite value or a
        zero quaternion.
    """
    return _swap_quat("quat", quat)


def quat_enu_from_ned(quat_ned) -> np.ndarray:
    """The book's attitude quaternion (body to ENU) from a marine (SNAME, body to NED) one.

    The inverse of :func:`quat_ned_from_enu`, which is the same formula (the map is its own
    inverse).

    Parameters
    ----------
    quat_ned : array_like, shape (..., 4)
        ``[w, x, y, z]``, Hamilton, body (x forward, y starboard, z down) to NED; normalised first.

    Returns
    -------
    ndarray, shape (..., 4)
        Unit ``[w, x, y, z]``, body (x forward, y port, z up) to ENU.

    Raises
    ------
    ValueError
        As :func:`quat_ned_from_enu`.
    """
    return _swap_quat("quat_ned", quat_ned)
