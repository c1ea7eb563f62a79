r"""Arithmetic of one EKF step for B runs, laid out batch-last for speed.

Arrays are stored with the run index last (``x`` (6, B), ``P`` (6, 6, B)), so every NumPy
call works on contiguous blocks of B numbers and the per-call overhead is shared by all runs;
the 6 x 6 products are written out using the structure of the model instead of calling
``matmul`` on B tiny matrices.  The formulas are those of :mod:`shipekf.ekf` (and filterpy):

* prediction, eqs. (7), (21), (25): :math:`\mathbf x \leftarrow \mathbf x + \Delta t\,\mathbf f`,
  :math:`P \leftarrow F P F^T + Q` with :math:`F = I + \Delta t J`; only J's first three rows
  are non-zero, so :math:`FPF^T = P + \Delta t(JP + (JP)^T) + \Delta t^2 JPJ^T` with (3, 6)
  blocks only;
* update, eqs. (29)-(32) with :math:`H = [I_m\ 0]` and the Joseph form
  :math:`(I-KH)P(I-KH)^T + KRK^T` (computed factored, as filterpy does: the expanded form
  loses precision when R is tiny).
"""
from __future__ import annotations

import numpy as np

# non-zero columns of the first three rows of the Jacobian (kinematics.jacobian)
_JCOLS = ((0, 1, 3, 4, 5), (0, 4, 5), (0, 1, 4, 5))


def jacobian_rows(xe: np.ndarray, u: np.ndarray):
    """Euler rates f[:3] (3, B) and the non-zero Jacobian entries of rows 0-2.

    ``xe`` (6, B) is the state the model is evaluated at, ``u`` (3, B) the gyro reading.
    Returns ``(f, J)`` with ``J[i]`` a tuple of (B,) arrays matching ``_JCOLS[i]``.
    """
    sr, cr = np.sin(xe[0]), np.cos(xe[0])
    cp = np.cos(xe[1])
    tp = np.sin(xe[1]) / cp
    p = u[0] - xe[3]
    q = u[1] - xe[4]
    r = u[2] - xe[5]
    A = q * cr - r * sr          # d(q sin + r cos)/d(roll)
    Bq = q * sr + r * cr
    inv_c = 1.0 / cp
    f = np.stack([p + Bq * tp, A, Bq * inv_c])
    m_sr_tp, m_cr_tp = -sr * tp, -cr * tp
    J = ((A * tp, Bq * inv_c * inv_c, -1.0, m_sr_tp, m_cr_tp),
         (-Bq, -cr, sr),
         (A * inv_c, Bq * tp * inv_c, -sr * inv_c, -cr * inv_c))
    return f, J


def predict(x: np.ndarray, P: np.ndarray, xe: np.ndarray, u: np.ndarray, dt: np.ndarray,
            q: np.ndarray):
    """One prediction; returns the new ``(x, P)`` (6, B) and (6, 6, B).

    ``xe`` is where f and J are evaluated (the state, or its de-singularised copy).
    """
    f, J = jacobian_rows(xe, u)
    x = x.copy()
    x[:3] += dt * f
    JP = np.empty((3, 6, P.shape[2]))
    for i, cols in enumerate(_JCOLS):
        acc = J[i][0] * P[cols[0]]
        for c, j in zip(J[i][1:], cols[1:]):
            acc += c * P[j]
        JP[i] = acc
    JPJ = np.empty((3, 3, P.shape[2]))
    for l, cols in enumerate(_JCOLS):
        acc = JP[:, cols[0]] * J[l][0]
        for c, k in zip(J[l][1:], cols[1:]):
            acc += JP[:, k] * c
        JPJ[:, l] = acc
    dJP = dt * JP
    Pn = P.copy()
    Pn[:3] += dJP
    Pn[:, :3] += dJP.transpose(1, 0, 2)
    Pn[:3, :3] += (dt * dt) * JPJ
    Pn[range(6), range(6)] += q[:, None] * dt
    return x, Pn


def sym_inv(S: np.ndarray) -> np.ndarray:
    """Inverse of symmetric (m, m, B) matrices, m = 2 or 3, by cofactors."""
    out = np.empty_like(S)
    if S.shape[0] == 2:
        a, b, d = S[0, 0], S[0, 1], S[1, 1]
        det = a * d - b * b
        out[0, 0], out[1, 1] = d / det, a / det
        out[0, 1] = out[1, 0] = -b / det
        return out
    a, b, c = S[0, 0], S[0, 1], S[0, 2]
    d, e, f = S[1, 1], S[1, 2], S[2, 2]
    A, B, C = d * f - e * e, c * e - b * f, b * e - c * d
    inv_det = 1.0 / (a * A + b * B + c * C)
    out[0, 0], out[1, 1], out[2, 2] = A * inv_det, (a * f - c * c) * inv_det, (a * d - b * b) * inv_det
    out[0, 1] = out[1, 0] = B * inv_det
    out[0, 2] = out[2, 0] = C * inv_det
    out[1, 2] = out[2, 1] = (b * c - a * e) * inv_det
    return out


def update(x: np.ndarray, P: np.ndarray, y: np.ndarray, r2: np.ndarray):
    """One update with innovation ``y`` (m, B) and measurement variances ``r2`` (m, B) or (m, 1).

    Returns ``(x, P, S)``; R is diagonal (as every R in :mod:`shipekf.tuning` is).
    """
    m = y.shape[0]
    S = P[:m, :m].copy()
    S[range(m), range(m)] += r2
    SI = sym_inv(S)
    K = np.empty((6, m, P.shape[2]))
    for j in range(m):
        acc = P[:, 0] * SI[0, j]
        for l in range(1, m):
            acc += P[:, l] * SI[l, j]
        K[:, j] = acc
    x = x + K[:, 0] * y[0]
    for j in range(1, m):
        x += K[:, j] * y[j]
    # M = (I - KH) P = P - sum_j K_j P_j, then
    # P' = M (I - KH)^T + K R K^T = M - sum_j (M_{:,j} - r_j K_j) K_j^T
    tmp = np.empty_like(P)
    M = P.copy()
    for j in range(m):
        np.multiply(K[:, j][:, None], P[j][None], out=tmp)
        M -= tmp
    Pn = M.copy()
    for j in range(m):
        np.multiply((M[:, j] - r2[j] * K[:, j])[:, None], K[:, j][None], out=tmp)
        Pn -= tmp
    return x, Pn, S


def quad_form(P: np.ndarray, e: np.ndarray) -> np.ndarray:
    """``e^T P^{-1} e`` for symmetric positive-definite (n, n, B) ``P`` and (n, B) ``e``.

    By a Cholesky factorisation written out over the run axis (``numpy.linalg`` would loop
    over B tiny matrices); returns (B,).
    """
    n = P.shape[0]
    L = np.zeros_like(P)
    for j in range(n):
        d = P[j, j] - (L[j, :j] ** 2).sum(axis=0)
        L[j, j] = np.sqrt(d)
        if j + 1 < n:
            L[j + 1:, j] = (P[j + 1:, j] - (L[j + 1:, :j] * L[j, :j][None]).sum(axis=1)) / L[j, j]
    w = np.empty_like(e)
    for i in range(n):
        w[i] = (e[i] - (L[i, :i] * w[:i]).sum(axis=0)) / L[i, i]
    return (w**2).sum(axis=0)
