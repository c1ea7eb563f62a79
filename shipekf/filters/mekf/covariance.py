r"""The MEKF's covariance arithmetic, compiled: the prediction, the Joseph-form updates, the
magnetometer's consider update and the reset.

Prediction: :math:`P \leftarrow \Phi P\Phi^T + \operatorname{diag}(\mathbf q)\,h` with
:math:`\Phi = I + hF` for a step of :math:`h` seconds (:func:`propagate`, written out for the
sparsity of :mod:`shipekf.filters.mekf.model`'s F).  Update: with :math:`U = PH^T`,
:math:`S = HU + R = LL^T` and :math:`K = US^{-1}`, the Joseph form
:math:`P \leftarrow (I-KH)P(I-KH)^T + KRK^T`, upper triangle mirrored, so P stays exactly
symmetric (:func:`update`; :func:`update_sparse` for an H of a few ones per row, the same sums
without their zero terms).  Reset: the error is folded into the nominal state,
:math:`\hat q \leftarrow \operatorname{Exp}(\delta\boldsymbol\theta)\otimes\hat q`,
:math:`\hat{\mathbf b} \mathrel{+}= \delta\mathbf b`, and so on, and P is kept as it is (the
reset Jacobian :math:`I + \tfrac12[\delta\boldsymbol\theta]_\times` would pour an unobserved
yaw's variance into the tilt; the book's chapter *The MEKF's design*).

Every sum runs in a fixed order and no function calls BLAS or allocates in the loop:
``tests/test_mekf.py`` pins each entry's order against plain Python, so a rewrite that changes
a result by one bit fails there.
"""
from __future__ import annotations

import math

import numpy as np

from shipekf.core.jit import njit
from shipekf.filters.mekf.model import N_ERR
from shipekf.filters.mekf.rotations import qexp, qmul

__all__ = ["propagate", "workspace", "gain", "times", "joseph_tail", "update", "update_sparse", "update_heading",
           "reset"]


@njit(error_model="numpy")
def propagate(P, F, h, q_white, A):
    """``P <- (I + h F) P (I + h F)^T + diag(q_white) h`` in place for 9, 12 or 16 error states
    (the displacement and wave rows too; ``A`` is work space).

    Written out for the sparsity of F (attitude rows: bias columns only; velocity rows:
    attitude columns (the yaw column is zero but while GNSS-aided: its zero terms leave every
    sum as it was) and the diagonal; displacement rows: roll/pitch, bias, velocity and the
    diagonal; the wave rows couple only among themselves), about a tenth of the dense
    product's work: ``A`` row by row, then ``P``'s upper triangle column by column, so that
    each block of columns loads its row of F once and no inner loop branches.
    ``tests/test_mekf.py`` checks it against the dense product, and each
    entry's sum against plain Python."""
    n = P.shape[0]
    for i in range(3):                            # A = (I + h F) P
        f3, f4, f5 = F[i, 3], F[i, 4], F[i, 5]
        for j in range(n):
            A[i, j] = P[i, j] + h * (f3 * P[3, j] + f4 * P[4, j] + f5 * P[5, j])
    for i in range(3, 6):
        for j in range(n):
            A[i, j] = P[i, j]
    for i in range(6, 9):
        f0, f1, f2, fi = F[i, 0], F[i, 1], F[i, 2], F[i, i]
        for j in range(n):
            A[i, j] = P[i, j] + h * (f0 * P[0, j] + f1 * P[1, j] + f2 * P[2, j] + fi * P[i, j])
    for i in range(9, min(n, 12)):                # displacement rows: roll/pitch, bias, velocity, own
        f0, f1, f3, f4, f5, fi = F[i, 0], F[i, 1], F[i, 3], F[i, 4], F[i, 5], F[i, i]
        for j in range(n):
            A[i, j] = P[i, j] + h * (f0 * P[0, j] + f1 * P[1, j] + f3 * P[3, j]
                                     + f4 * P[4, j] + f5 * P[5, j] + P[i - 3, j] + fi * P[i, j])
    for i in range(12, n, 2):                     # wave-motion rows: x' = u, u' = -w0^2 x - 2 z w0 u
        fx, fu = F[i + 1, i], F[i + 1, i + 1]
        for j in range(n):
            A[i, j] = P[i, j] + h * P[i + 1, j]
            A[i + 1, j] = P[i + 1, j] + h * (fx * P[i, j] + fu * P[i + 1, j])
    for j in range(3):                            # P = A (I + h F)^T: upper triangle by columns, mirrored
        f3, f4, f5 = F[j, 3], F[j, 4], F[j, 5]
        for i in range(j + 1):
            v = A[i, j] + h * (A[i, 3] * f3 + A[i, 4] * f4 + A[i, 5] * f5)
            P[i, j] = v
            P[j, i] = v
    for j in range(3, 6):
        for i in range(j + 1):
            v = A[i, j] + 0.0                     # no F terms; + 0.0 as the sum it replaced
            P[i, j] = v
            P[j, i] = v
    for j in range(6, 9):
        f0, f1, f2, fj = F[j, 0], F[j, 1], F[j, 2], F[j, j]
        for i in range(j + 1):
            v = A[i, j] + h * (A[i, 0] * f0 + A[i, 1] * f1 + A[i, 2] * f2 + A[i, j] * fj)
            P[i, j] = v
            P[j, i] = v
    for j in range(9, min(n, 12)):
        f0, f1, f3, f4, f5, fj = F[j, 0], F[j, 1], F[j, 3], F[j, 4], F[j, 5], F[j, j]
        for i in range(j + 1):
            v = A[i, j] + h * (A[i, 0] * f0 + A[i, 1] * f1 + A[i, 3] * f3 + A[i, 4] * f4
                               + A[i, 5] * f5 + A[i, j - 3] + A[i, j] * fj)
            P[i, j] = v
            P[j, i] = v
    for c in range(12, n, 2):
        fx, fu = F[c + 1, c], F[c + 1, c + 1]
        for i in range(c + 1):
            v = A[i, c] + h * A[i, c + 1]
            P[i, c] = v
            P[c, i] = v
        for i in range(c + 2):
            v = A[i, c + 1] + h * (fx * A[i, c] + fu * A[i, c + 1])
            P[i, c + 1] = v
            P[c + 1, i] = v
    for i in range(n):
        P[i, i] += q_white[i] * h


@njit(error_model="numpy")
def workspace(n):
    """Work space of :func:`update` and :func:`update_sparse` for ``n`` error states: P H^T,
    K, (I - K H) P H^T, K R (each (n, 3)), (I - K H) P (n, n); S, its Cholesky factor L, L^-1
    and S^-1 (each (3, 3)); the columns of H's non-zeros per row (3, n) and their counts (3,)."""
    return (np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, n)),
            np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 3)),
            np.zeros((3, n), dtype=np.int64), np.zeros(3, dtype=np.int64))


@njit(error_model="numpy")
def gain(U, S, Rm, n, m, W):
    """K = U S^-1, through the Cholesky factor of S (m, m), and K R, into ``W``: the part
    :func:`update` and :func:`update_sparse` share."""
    K, KR, L, Z, Si = W[1], W[3], W[6], W[7], W[8]
    for a in range(m):                            # S = L L^T (Cholesky)
        for c in range(a + 1):
            s = S[a, c]
            for l in range(c):
                s -= L[a, l] * L[c, l]
            L[a, c] = math.sqrt(s) if a == c else s / L[c, c]
    for c in range(m):                            # Z = L^-1 (lower triangular)
        Z[c, c] = 1.0 / L[c, c]
        for a in range(c + 1, m):
            s = 0.0
            for l in range(c, a):
                s -= L[a, l] * Z[l, c]
            Z[a, c] = s / L[a, a]
    for a in range(m):                            # S^-1 = Z^T Z
        for c in range(a, m):
            s = 0.0
            for l in range(c, m):
                s += Z[l, a] * Z[l, c]
            Si[a, c] = s
            Si[c, a] = s
    times(U, Si, K, n, m, m)                     # K = U S^-1
    times(K, Rm, KR, n, m, m)                    # K R


@njit(error_model="numpy")
def times(A, C, out, n, k, m):
    """``out[:n, :m] = A[:n, :k] C[:k, :m]``, each sum in order, without a BLAS call."""
    if k == 3 and m == 3:                         # three measurements: the same sums, unrolled
        c00, c01, c02, c10, c11, c12 = C[0, 0], C[0, 1], C[0, 2], C[1, 0], C[1, 1], C[1, 2]
        c20, c21, c22 = C[2, 0], C[2, 1], C[2, 2]
        for i in range(n):
            a0, a1, a2 = A[i, 0], A[i, 1], A[i, 2]
            out[i, 0] = 0.0 + a0 * c00 + a1 * c10 + a2 * c20
            out[i, 1] = 0.0 + a0 * c01 + a1 * c11 + a2 * c21
            out[i, 2] = 0.0 + a0 * c02 + a1 * c12 + a2 * c22
        return
    for i in range(n):
        for a in range(m):
            s = 0.0
            for c in range(k):
                s += A[i, c] * C[c, a]
            out[i, a] = s


@njit(error_model="numpy")
def joseph_tail(P, K, U, KR, G, n, m):
    r"""The last step of :func:`update` and :func:`update_sparse`, in place:
    :math:`P \leftarrow B - GK^T + (KR)K^T` on the upper triangle, mirrored, with
    :math:`B = P - KU^T` formed entry by entry as it is used (P is read at ``[i, j]``, j >= i,
    before it is written)."""
    if m == 3:                                    # three measurements: the same sums, unrolled
        for i in range(n):
            k0, k1, k2 = K[i, 0], K[i, 1], K[i, 2]
            d0, d1, d2 = KR[i, 0] - G[i, 0], KR[i, 1] - G[i, 1], KR[i, 2] - G[i, 2]
            for j in range(i, n):
                s = P[i, j] - k0 * U[j, 0] - k1 * U[j, 1] - k2 * U[j, 2] + d0 * K[j, 0] + d1 * K[j, 1] + d2 * K[j, 2]
                P[i, j] = s
                P[j, i] = s
        return
    for i in range(n):
        for j in range(i, n):
            s = P[i, j]
            for a in range(m):
                s -= K[i, a] * U[j, a]
            for a in range(m):
                s += (KR[i, a] - G[i, a]) * K[j, a]
            P[i, j] = s
            P[j, i] = s


@njit(error_model="numpy")
def update(P, dx, H, Rm, y, W):
    """Joseph-form update of the error state ``dx`` (n,) and ``P`` (n, n) in place, for
    ``m <= 3`` measurements; returns the innovation covariance S (m, m), a view into the work
    space ``W`` (:func:`workspace`), valid until the next update.

    With :math:`U = P H^T`, :math:`S = H U + R = L L^T` and :math:`K = U S^{-1}`, the Joseph
    form :math:`(I - KH) P (I - KH)^T + K R K^T` is evaluated as :math:`B = P - K U^T`
    (that is :math:`(I - KH)P`, P being symmetric), then :math:`B - (B H^T) K^T + (KR) K^T`,
    upper triangle mirrored: O(n^2 m) operations, no allocation and no BLAS call."""
    n, m = dx.shape[0], y.shape[0]
    U, K, G, KR, B, S = W[0], W[1], W[2], W[3], W[4], W[5]
    times(P, H.T, U, n, n, m)                    # U = P H^T
    for a in range(m):                            # S = H U + R
        for c in range(m):
            s = Rm[a, c]
            for l in range(n):
                s += H[a, l] * U[l, c]
            S[a, c] = s
    gain(U, S, Rm, n, m, W)
    for a in range(m):                            # dx += K (y - H dx)
        r = y[a]
        for l in range(n):
            r -= H[a, l] * dx[l]
        G[0, a] = r
    for i in range(n):
        for a in range(m):
            dx[i] += K[i, a] * G[0, a]
    for i in range(n):                            # B = P - K U^T
        k0, k1, k2 = K[i, 0], K[i, min(1, m - 1)], K[i, min(2, m - 1)]
        for j in range(n):
            if m == 3:                            # three measurements: the same sum, unrolled
                B[i, j] = P[i, j] - k0 * U[j, 0] - k1 * U[j, 1] - k2 * U[j, 2]
            else:
                s = P[i, j]
                for a in range(m):
                    s -= K[i, a] * U[j, a]
                B[i, j] = s
    times(B, H.T, G, n, n, m)                    # G = B H^T
    joseph_tail(P, K, U, KR, G, n, m)
    return S[:m, :m]


@njit(error_model="numpy")
def update_sparse(P, dx, H, Rm, y, W):
    """:func:`update` for an ``H`` that is mostly zeros (the displacement's and the rest's
    pseudo-measurements, a few ones per row): the products with H run over its non-zeros only,
    and B is formed only where it is used (at H's columns for :math:`BH^T`, and on the upper
    triangle).  Each sum runs in the order of :func:`update`'s, without its zero terms, so
    for a finite P the result is the same to the bit (``tests/test_mekf.py``; a non-finite P,
    a run already lost, no longer spreads to every entry); for an H with few zeros it is the
    slower of the two."""
    n, m = dx.shape[0], y.shape[0]
    U, K, G, KR, S, nz, cnt = W[0], W[1], W[2], W[3], W[5], W[9], W[10]
    for a in range(m):                            # the non-zeros of each row of H
        c = 0
        for l in range(n):
            if H[a, l] != 0.0:
                nz[a, c] = l
                c += 1
        cnt[a] = c
    for i in range(n):                            # U = P H^T
        for a in range(m):
            s = 0.0
            for e in range(cnt[a]):
                l = nz[a, e]
                s += P[i, l] * H[a, l]
            U[i, a] = s
    for a in range(m):                            # S = H U + R
        for c in range(m):
            s = Rm[a, c]
            for e in range(cnt[a]):
                l = nz[a, e]
                s += H[a, l] * U[l, c]
            S[a, c] = s
    gain(U, S, Rm, n, m, W)
    for a in range(m):                            # dx += K (y - H dx)
        r = y[a]
        for e in range(cnt[a]):
            l = nz[a, e]
            r -= H[a, l] * dx[l]
        G[0, a] = r
    for i in range(n):
        for a in range(m):
            dx[i] += K[i, a] * G[0, a]
    for i in range(n):                            # G = B H^T (B at H's columns)
        k0, k1, k2 = K[i, 0], K[i, min(1, m - 1)], K[i, min(2, m - 1)]
        for a in range(m):
            s = 0.0
            for e in range(cnt[a]):
                l = nz[a, e]
                if m == 3:                        # three measurements: the same sum, unrolled
                    bl = P[i, l] - k0 * U[l, 0] - k1 * U[l, 1] - k2 * U[l, 2]
                else:
                    bl = P[i, l]
                    for c in range(m):
                        bl -= K[i, c] * U[l, c]
                s += bl * H[a, l]
            G[i, a] = s
    joseph_tail(P, K, U, KR, G, n, m)
    return S[:m, :m]


@njit(error_model="numpy")
def update_heading(P, dx, H, r, y, gate, U, K, R):
    r"""The magnetometer's heading update: a consider (Schmidt-Kalman) update
    that corrects only the yaw error :math:`\delta\theta_z` and the gyro bias along the body
    vertical :math:`\mathbf g = R^T\mathbf e_z` (the last row of ``R``, the attitude's rotation
    matrix, body to earth), with the full Jacobian ``H`` (1, n) of :func:`shipekf.filters.mekf.model.mag_yaw`, zero
    beyond its first three columns:
    :math:`\mathbf u = PH^T`, :math:`S = H\mathbf u + r`, :math:`K_{\theta_z} = u_{\theta_z}/S`,
    :math:`K_b = \mathbf g(\mathbf g^T\mathbf u_b)/S`, zero elsewhere, and the Joseph form
    :math:`P \leftarrow P - K\mathbf u^T - \mathbf uK^T + S\,KK^T`.  Nothing is done, and
    False returned, when :math:`y^2/S` exceeds ``gate``; ``U`` and ``K`` are work space (n,)."""
    n = dx.shape[0]
    for i in range(n):                            # U = P H^T
        U[i] = P[i, 0] * H[0, 0] + P[i, 1] * H[0, 1] + P[i, 2] * H[0, 2]
    s = r + H[0, 0] * U[0] + H[0, 1] * U[1] + H[0, 2] * U[2]
    if not s > 0.0 or y * y / s > gate:          # (s <= 0 only if P has lost its definiteness)
        return False
    for i in range(n):
        K[i] = 0.0
    K[2] = U[2] / s
    gu = (R[2, 0] * U[3] + R[2, 1] * U[4] + R[2, 2] * U[5]) / s    # the bias along the vertical only
    for i in range(3):
        K[3 + i] = R[2, i] * gu
    for i in range(n):
        dx[i] += K[i] * y
    for i in range(n):                            # Joseph form with the full H: P - K U^T - U K^T + s K K^T
        for j in range(i, n):
            v = P[i, j] - K[i] * U[j] - U[i] * K[j] + s * K[i] * K[j]
            P[i, j] = v
            P[j, i] = v
    return True


@njit(error_model="numpy")
def reset(q, b, v, p, dx):
    """Fold ``dx`` into the nominal state ``q``, ``b``, ``v``, ``p`` (the displacement and wave
    states; P is kept: module docstring) and zero it; returns the new q."""
    q = qmul(qexp(dx[0:3]), q)
    for i in range(3):
        b[i] += dx[3 + i]
        v[i] += dx[6 + i]
    for i in range(dx.shape[0] - N_ERR):
        p[i] += dx[N_ERR + i]
    dx[:] = 0.0
    return q

