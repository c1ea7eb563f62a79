r"""The EKF's process model: Euler-angle kinematics with gyro biases, and its Jacobian.

State and input (SI units, radians):

.. math:: \mathbf x = [\phi, \theta, \psi, b_p, b_q, b_r]^T, \qquad
          \mathbf u = [p_m, q_m, r_m]^T,

with :math:`\phi,\theta,\psi` in rad, biases and gyro readings in rad/s.  With the corrected
rates :math:`p_c = p_m - b_p,\ q_c = q_m - b_q,\ r_c = r_m - b_r`, eqs. (3)-(6) read

.. math::
    \dot\phi &= p_c + (q_c\sin\phi + r_c\cos\phi)\tan\theta \\
    \dot\theta &= q_c\cos\phi - r_c\sin\phi \\
    \dot\psi &= (q_c\sin\phi + r_c\cos\phi)/\cos\theta \\
    \dot b_p &= \dot b_q = \dot b_r = 0 .

Jacobian
--------
Differentiating (with :math:`s_\phi = \sin\phi` etc., :math:`A = q_c c_\phi - r_c s_\phi`,
:math:`B = q_c s_\phi + r_c c_\phi`) gives the non-zero elements of
:math:`F = \partial\mathbf f/\partial\mathbf x` (1-based indices as in the paper):

.. math::
    F_{11} &= A\tan\theta, & F_{12} &= B\sec^2\theta, & F_{14} &= -1,
    & F_{15} &= -s_\phi\tan\theta, & F_{16} &= -c_\phi\tan\theta,\\
    F_{21} &= -B, & F_{25} &= -c_\phi, & F_{26} &= s_\phi, \\
    F_{31} &= A/c_\theta, & F_{32} &= B\tan\theta/c_\theta, & F_{35} &= -s_\phi/c_\theta,
    & F_{36} &= -c_\phi/c_\theta .

(:math:`\partial\dot\theta/\partial\theta = 0` and :math:`\partial\dot\psi/\partial b_p = 0`.)
:func:`symbolic_jacobian` re-derives this with sympy; the tests check it against both sympy
and central finite differences.

Errors in the paper's eqs. (9)-(20)
-----------------------------------
1. Below eq. (20) the paper defines :math:`q_c = p_m - b_q`; it must be
   :math:`q_c = q_m - b_q`.  This changes :math:`F_{11}, F_{12}, F_{21}, F_{31}` and the
   element of item 2.
2. The element the paper calls :math:`F_{34}`, eq. (18),
   :math:`B\tan\theta/\cos\theta`, is :math:`\partial\dot\psi/\partial\theta`: it belongs
   in column 2 (:math:`F_{32}`, printed as 0 in eq. 9), while
   :math:`F_{34} = \partial\dot\psi/\partial b_p = 0`.
3. Units: eq. (1) puts the angles in degrees, but eqs. (10), (11), (14), (17), (18)
   differentiate :math:`\sin`, :math:`\cos`, :math:`\tan` as functions of radians.  With the
   state in degrees these five elements would need a factor :math:`\pi/180`; they are right
   as printed only for a state in radians, which is what :mod:`shipekf` uses.

Every other printed element (:math:`F_{14}, F_{15}, F_{16}, F_{25}, F_{26}, F_{35}, F_{36}`
and the zero rows 4-6) agrees with the derivation.  :func:`paper_jacobian` implements the
matrix exactly as printed (items 1 and 2 included) so the two can be compared.

All functions accept a leading batch axis: ``x`` of shape (..., 6) and ``u`` of shape
(..., 3), broadcast against each other.  They are singular at :math:`\theta = \pm 90^\circ`.
"""
from __future__ import annotations

import math

import numpy as np

from shipekf.core.conventions import euler_rates_from_body

SINGULAR_PITCH_DEG = 85.0
"""Pitch magnitude (deg) beyond which the Euler-angle prediction is treated as singular."""
SINGULAR_COS = math.cos(math.radians(SINGULAR_PITCH_DEG))
"""The matching bound on ``|cos(pitch)|`` (0.087)."""

STATE_NAMES = ("roll", "pitch", "yaw", "b_p", "b_q", "b_r")
"""Names of the six state components, in order."""

PAPER_JACOBIAN_ERRORS = ((0, 0), (0, 1), (1, 0), (2, 0), (2, 1), (2, 3))
"""0-based (row, column) elements in which :func:`paper_jacobian` differs from
:func:`jacobian` for generic states and inputs (those with :math:`p_m \\ne q_m`):
F11, F12, F21, F31 through :math:`q_c = p_m - b_q`, F32 missing and F34 misplaced."""


def _split(x, u):
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    if x.shape[-1:] != (6,):
        raise ValueError(f"x has shape {x.shape}; allowed: (..., 6)")
    if u.shape[-1:] != (3,):
        raise ValueError(f"u has shape {u.shape}; allowed: (..., 3)")
    return x, u


def euler_rates(x, u) -> np.ndarray:
    """Right-hand side f(x, u) of eqs. (3)-(6).

    Parameters
    ----------
    x : array_like, shape (..., 6)
        ``[roll, pitch, yaw]`` (rad) and gyro biases ``[b_p, b_q, b_r]`` (rad/s).
    u : array_like, shape (..., 3)
        Gyro reading ``[p_m, q_m, r_m]`` (rad/s).

    Returns
    -------
    ndarray, shape (..., 6)
        ``[roll_dot, pitch_dot, yaw_dot]`` (rad/s) followed by three zeros (bias rates).
    """
    x, u = _split(x, u)
    rates = euler_rates_from_body(x[..., :3], u - x[..., 3:])
    return np.concatenate([rates, np.zeros_like(rates)], axis=-1)


def _trig(x, u, qc_from_p: bool = False):
    sr, cr = np.sin(x[..., 0]), np.cos(x[..., 0])
    cp, tp = np.cos(x[..., 1]), np.tan(x[..., 1])
    qc = (u[..., 0] if qc_from_p else u[..., 1]) - x[..., 4]
    rc = u[..., 2] - x[..., 5]
    return sr, cr, cp, tp, qc * cr - rc * sr, qc * sr + rc * cr


def jacobian(x, u) -> np.ndarray:
    """The correct analytic Jacobian df/dx of :func:`euler_rates` (module docstring).

    Parameters
    ----------
    x : array_like, shape (..., 6)
        State (rad, rad/s).
    u : array_like, shape (..., 3)
        Gyro reading (rad/s).

    Returns
    -------
    ndarray, shape (..., 6, 6)
        ``F[..., i, j] = d f_i / d x_j`` (1/s).
    """
    x, u = _split(x, u)
    sr, cr, cp, tp, A, B = _trig(x, u)
    F = np.zeros(np.broadcast_shapes(x.shape[:-1], u.shape[:-1]) + (6, 6))
    F[..., 0, 0] = A * tp
    F[..., 0, 1] = B / cp**2
    F[..., 0, 3] = -1.0
    F[..., 0, 4] = -sr * tp
    F[..., 0, 5] = -cr * tp
    F[..., 1, 0] = -B
    F[..., 1, 4] = -cr
    F[..., 1, 5] = sr
    F[..., 2, 0] = A / cp
    F[..., 2, 1] = B * tp / cp
    F[..., 2, 4] = -sr / cp
    F[..., 2, 5] = -cr / cp
    return F


def paper_jacobian(x, u) -> np.ndarray:
    """The Jacobian exactly as printed in eqs. (9)-(20), errors included.

    It uses :math:`q_c = p_m - b_q` and puts eq. (18) in row 3, column 4 (``F[..., 2, 3]``)
    with ``F[..., 2, 1] = 0``.  Parameters and return as in :func:`jacobian`.  For
    comparison only; see the module docstring and :data:`PAPER_JACOBIAN_ERRORS`.
    """
    x, u = _split(x, u)
    sr, cr, cp, tp, A, B = _trig(x, u, qc_from_p=True)
    F = np.zeros(np.broadcast_shapes(x.shape[:-1], u.shape[:-1]) + (6, 6))
    F[..., 0, 0] = A * tp                      # (10)
    F[..., 0, 1] = B * (1.0 + tp**2)           # (11)
    F[..., 0, 3] = -1.0
    F[..., 0, 4] = -sr * tp                    # (12)
    F[..., 0, 5] = -cr * tp                    # (13)
    F[..., 1, 0] = -B                          # (14)
    F[..., 1, 4] = -cr                         # (15)
    F[..., 1, 5] = sr                          # (16)
    F[..., 2, 0] = A / cp                      # (17)
    F[..., 2, 3] = B * tp / cp                 # (18), in the printed column 4
    F[..., 2, 4] = -sr / cp                    # (19)
    F[..., 2, 5] = -cr / cp                    # (20)
    return F


def symbolic_jacobian():
    """Derive f and df/dx of eqs. (3)-(6) with sympy.

    Returns
    -------
    f : sympy.Matrix, shape (6, 1)
    J : sympy.Matrix, shape (6, 6)
        ``f.jacobian(x)``.
    symbols : tuple of sympy.Symbol
        ``(phi, theta, psi, b_p, b_q, b_r, p_m, q_m, r_m)``: the state, then the input, so
        ``sympy.lambdify(symbols, J)(*x, *u)`` evaluates J.
    """
    import sympy as sp

    phi, theta, psi, bp, bq, br = sp.symbols("phi theta psi b_p b_q b_r", real=True)
    pm, qm, rm = sp.symbols("p_m q_m r_m", real=True)
    pc, qc, rc = pm - bp, qm - bq, rm - br
    f = sp.Matrix([
        pc + qc * sp.sin(phi) * sp.tan(theta) + rc * sp.cos(phi) * sp.tan(theta),
        qc * sp.cos(phi) - rc * sp.sin(phi),
        qc * sp.sin(phi) / sp.cos(theta) + rc * sp.cos(phi) / sp.cos(theta),
        0, 0, 0,
    ])
    state = sp.Matrix([phi, theta, psi, bp, bq, br])
    return f, f.jacobian(state), (phi, theta, psi, bp, bq, br, pm, qm, rm)
