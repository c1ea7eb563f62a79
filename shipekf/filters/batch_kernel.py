r"""Arithmetic of one EKF step for B runs at once, laid out for NumPy.

Layout.  The run index is last, so every NumPy call works on contiguous blocks of B numbers
and its fixed cost is shared by all runs: the state is ``X`` (6, B) and the symmetric
covariance is kept *packed*, its upper triangle row by row, ``Pp`` (21, B): entry (a, b),
a <= b, is row ``PACK[a, b]`` and row a of the matrix from its diagonal on is the contiguous
block ``ROWS[a]``.  The 6 x 6 products are written out entry by entry using the structure of
the model instead of calling ``matmul`` on B tiny matrices.

Prediction, eqs. (7), (21), (25): :math:`\mathbf x \leftarrow \mathbf x + \Delta t\,\mathbf f`
and :math:`P \leftarrow F P F^T + Q` with :math:`F = I + \Delta t J`, :math:`Q =
\mathrm{diag}(q)\,\Delta t`.  Only the first three rows of J are non-zero, so with
:math:`D = \Delta t J`,

.. math:: F P F^T = P + DP + (DP)^T + D P D^T,

where DP is (3, 6) and DPD^T (3, 3); only the upper triangle is formed.

Update, eqs. (29)-(32) with :math:`H = [I_m\ 0]`: :math:`G = PH^T = P_{[:, :m]}`,
:math:`S = P_{[:m,:m]} + R = LL^T` (Cholesky, written out for m = 2, 3) and
:math:`W = G L^{-T}`, so that

.. math:: K = W L^{-1},\quad \mathbf x \leftarrow \mathbf x + W (L^{-1}\mathbf y),\quad
          P \leftarrow P - W W^T,\quad \mathbf y^T S^{-1} \mathbf y = |L^{-1}\mathbf y|^2 .

:math:`P - WW^T = P - KSK^T` equals filterpy's Joseph form
:math:`(I-KH)P(I-KH)^T + KRK^T` in exact arithmetic (expand the Joseph form with
:math:`KS = PH^T`); in floating point they differ by rounding, and this one is symmetric
by construction.  The tests hold the batched filter to the filterpy one within
1e-9 rad on every run (``tests/test_batch.py``), including an hour in a Beaufort 9 sea
(``tests/test_long_run.py``: P positive definite at every step).  Where they part: P - KSK^T
subtracts two matrices of the size of P, so it carries absolute errors of order
:math:`\epsilon\lVert P\rVert`, and with R so small that the posterior variance is of that
order it can lose positive definiteness, which the Joseph form keeps.  At the paper's tuning
(R of a few degrees squared) that is far away: ``tests/test_batch.py`` holds the two filters
within 1e-9 rad, with P positive definite, on the paper's sea down to r_std = 1e-7 rad; far
smaller R is where the two forms can part.  The Joseph form would need K itself and a second
product the size of WW^T in every update.

Cost.  A NumPy call has a fixed overhead worth many element operations, and a binary
operation on contiguous arrays runs at memory speed, so the step is written to do few
element operations in calls on whole (B,) or (k, B) blocks, each intermediate in a buffer
allocated once (:class:`Kernel`); ``python -m shipekf.bench`` measures the result.
"""
from __future__ import annotations

import numpy as np

N_STATE = 6
PACK = np.zeros((N_STATE, N_STATE), dtype=np.intp)
PACK[np.triu_indices(N_STATE)] = np.arange(21)
PACK = np.maximum(PACK, PACK.T)
"""Row of entry (a, b) in the packed covariance (symmetric, ``PACK[a, b] == PACK[b, a]``)."""
ROWS = tuple(slice(int(PACK[a, a]), int(PACK[a, a]) + N_STATE - a) for a in range(N_STATE))
"""``Pp[ROWS[a]]`` are the entries (a, a), (a, a+1), ..., (a, 5)."""
DIAG = np.array([PACK[a, a] for a in range(N_STATE)])
"""Rows of the diagonal entries."""


def pack(P: np.ndarray) -> np.ndarray:
    """(6, 6, B) symmetric matrices -> packed (21, B) (upper triangle, row by row)."""
    return np.ascontiguousarray(P[np.triu_indices(N_STATE)])


def unpack(Pp: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Packed (21, B) -> full (6, 6, B) symmetric matrices (into ``out`` if given)."""
    b = Pp.shape[1]
    if out is None:
        out = np.empty((N_STATE, N_STATE, b))
    np.take(Pp, PACK.ravel(), axis=0, out=out.reshape(N_STATE * N_STATE, b), mode="clip")  # "clip": unbuffered
    return out


def sincos(x: np.ndarray):
    r"""``(sin x, cos x)`` from one tangent of the half angle, :math:`t = \tan(x/2)`:
    :math:`\sin x = 2t/(1+t^2)`, :math:`\cos x = (1-t^2)/(1+t^2)`.

    NumPy evaluates float64 ``tan`` with vector instructions where the CPU has them but
    ``sin`` and ``cos`` one number at a time, so one ``tan`` can be cheaper than
    ``np.sin`` plus ``np.cos`` (``make bench`` times the whole filter step, this included).
    ``tests/test_batch.py`` holds the results within 2.3e-16 of ``np.sin`` and ``np.cos``
    for ``|x| <= pi``.
    """
    t = np.tan(0.5 * x)
    t2 = t * t
    d = 1.0 / (1.0 + t2)
    t *= 2.0
    t *= d
    np.subtract(1.0, t2, out=t2)
    t2 *= d
    return t, t2


_PRED_ROWS = PACK[[0, 1, 4, 5, 3]].ravel()


class Kernel:
    """Work buffers and the step arithmetic for B runs with an m-dimensional measurement.

    Parameters
    ----------
    b : int
        Number of runs.
    m : {2, 3}
        Measured states: roll, pitch (and yaw).
    """

    def __init__(self, b: int, m: int):
        if m not in (2, 3):
            raise ValueError(f"m = {m} is not allowed; the kernel handles m = 2 or 3")
        self.b, self.m = b, m
        self._D4 = np.zeros((3, 4, b))                   # D = dt J, columns 0, 1, 4, 5
        self._Pr = np.empty((5, N_STATE, b))             # rows 0, 1, 4, 5, 3 of P
        self._DP = np.empty((3, N_STATE, b))
        self._DPD = np.empty((3, 3, b))
        self._t6 = np.empty((N_STATE, b))
        self._gidx = PACK[:m].ravel()                   # G^T = rows 0..m-1 of P
        self._W = np.empty((m, N_STATE, b))             # G^T, then W^T
        self.S = np.empty((m, m, b))
        """Innovation covariances of the last update (m, m, B)."""
        self.v = np.empty((m, b))
        """Whitened innovations of the last update, L^{-1} y (m, B)."""
        self._L = np.zeros((m, m, b))
        self._inv = np.empty((m, b))
        self._A = np.empty((21, b))                      # Cholesky workspace (quad forms)
        self._w = np.empty((N_STATE, b))

    def predict(self, X: np.ndarray, Pp: np.ndarray, trig, xe: np.ndarray, u: np.ndarray,
                dt: np.ndarray, q: np.ndarray) -> None:
        """One prediction, in place on ``X`` (6, B) and ``Pp`` (21, B).

        ``xe`` (6, B) is where f and J are evaluated (the state, or its de-singularised
        copy; it may be ``X`` itself), ``trig = (sin, cos)`` of ``xe[:2]``, each (2, B);
        ``u`` (3, B) the gyro readings (rad/s), ``dt`` (B,) s (or one number for all runs),
        ``q`` (6,) the process-noise intensities.
        """
        (sr, sp), (cr, cp) = trig
        ic = 1.0 / cp
        tp = sp * ic
        p, qr, rr = u - xe[3:]                 # bias-corrected body rates (3, B)
        A = qr * cr - rr * sr                  # q cos(roll) - r sin(roll)
        Bq = qr * sr + rr * cr                 # q sin(roll) + r cos(roll)
        # D = dt J (kinematics.jacobian): rows 0-2, columns 0, 1, 4, 5 in D4; column 2 is
        # zero and column 3 is -dt in row 0 only, so it is added separately
        ad, bd, sd, cd = A * dt, Bq * dt, sr * dt, cr * dt
        D4 = self._D4
        np.multiply(ad, tp, out=D4[0, 0])
        np.multiply(bd * ic, ic, out=D4[0, 1])
        np.multiply(sd, tp, out=D4[0, 2])
        np.multiply(cd, tp, out=D4[0, 3])
        np.negative(D4[0, 2:], out=D4[0, 2:])
        np.negative(bd, out=D4[1, 0])
        np.negative(cd, out=D4[1, 2])
        D4[1, 3] = sd
        np.multiply(ad, ic, out=D4[2, 0])
        np.multiply(bd * tp, ic, out=D4[2, 1])
        np.multiply(sd, ic, out=D4[2, 2])
        np.multiply(cd, ic, out=D4[2, 3])
        np.negative(D4[2, 2:], out=D4[2, 2:])
        # x <- x + dt f(x_eval, u), eqs. (26)-(28); xe is no longer read below
        X[0] += dt * (p + Bq * tp)
        X[1] += dt * A
        X[2] += dt * (Bq * ic)

        Pr, DP, DPD, t6 = self._Pr, self._DP, self._DPD, self._t6
        np.take(Pp, _PRED_ROWS, axis=0, out=Pr.reshape(-1, self.b), mode="clip")  # rows 0, 1, 4, 5, 3 of P
        np.einsum("ikb,kjb->ijb", D4, Pr[:4], out=DP)          # D P
        np.multiply(Pr[4], dt, out=t6)
        DP[0] -= t6
        np.einsum("akb,lkb->alb", DP[:, :2], D4[:, :2], out=DPD)  # D P D^T
        DPD += np.einsum("akb,lkb->alb", DP[:, 4:], D4[:, 2:])
        np.multiply(DP[:, 3], dt, out=t6[:3])
        DPD[:, 0] -= t6[:3]
        for a in range(3):                      # upper triangle of P + DP + DP^T + DPD^T
            row = Pp[ROWS[a]]
            row += DP[a, a:]
            np.add(DP[a:3, a], DPD[a, a:3], out=t6[:3 - a])
            row[:3 - a] += t6[:3 - a]
        np.multiply(q[:, None], dt, out=t6)     # Q = diag(q) dt
        for a in range(N_STATE):
            Pp[DIAG[a]] += t6[a]

    def update(self, X: np.ndarray, Pp: np.ndarray, y: np.ndarray, r2: np.ndarray) -> None:
        """One update with innovations ``y`` (m, B) and measurement variances ``r2`` (m, B)
        or (m, 1) (R is diagonal, as every R in :mod:`shipekf.filters.config` is); in place on
        ``X`` and ``Pp``.  Leaves S in :attr:`S` and :math:`L^{-1}y` in :attr:`v`.
        """
        m, W, S, v = self.m, self._W, self.S, self.v
        # G^T (rows of P) into W, which becomes W^T in place below
        np.take(Pp, self._gidx, axis=0, out=W.reshape(m * N_STATE, self.b), mode="clip")
        for j in range(m):
            np.add(W[j, j], r2[j], out=S[j, j])
            for i in range(j + 1, m):
                S[i, j] = S[j, i] = W[j, i]
        # Cholesky S = L L^T (L lower) and inv[j] = 1 / L[j, j]
        L, inv, t6 = self._L, self._inv, self._t6
        for j in range(m):
            d = S[j, j].copy()
            for k in range(j):
                d -= L[j, k] * L[j, k]
            np.sqrt(d, out=L[j, j])
            np.divide(1.0, L[j, j], out=inv[j])
            for i in range(j + 1, m):
                s = S[i, j].copy()
                for k in range(j):
                    s -= L[i, k] * L[j, k]
                np.multiply(s, inv[j], out=L[i, j])
        # W^T = L^{-1} G^T and v = L^{-1} y by forward substitution
        for j in range(m):
            np.copyto(v[j], y[j])
            if j:
                np.einsum("kb,kcb->cb", L[j, :j], W[:j], out=t6)
                W[j] -= t6
                v[j] -= np.einsum("kb,kb->b", L[j, :j], v[:j])
            W[j] *= inv[j]
            v[j] *= inv[j]
        X += np.einsum("jab,jb->ab", W, v)      # x += W v
        for a in range(N_STATE):                # upper triangle of P - W W^T
            tmp = t6[:N_STATE - a]
            np.einsum("jb,jcb->cb", W[:, a], W[:, a:], out=tmp)
            Pp[ROWS[a]] -= tmp

    def quad_forms(self, Pp: np.ndarray, e: np.ndarray, lead: int = 2):
        """``e^T P^{-1} e`` for packed SPD ``Pp`` (21, B) and ``e`` (6, B), and the same
        for the leading ``lead`` x ``lead`` block; returns two (B,) arrays.

        By a Cholesky factorisation written out over the run axis (``numpy.linalg`` would
        loop over B tiny matrices); the leading block's form comes for free, because the
        Cholesky factor of a leading block is the leading block of the factor.
        """
        A, w = self._A, self._w
        A[:] = Pp
        w[:] = e
        lead_form = None
        for j in range(N_STATE):
            rj = ROWS[j]
            piv = A[rj.start]
            np.sqrt(piv, out=piv)               # L[j, j]
            inv = 1.0 / piv
            col = A[rj.start + 1:rj.stop]       # entries (j, i > j) become L[i, j]
            col *= inv
            w[j] *= inv
            if j + 1 < N_STATE:
                w[j + 1:] -= col * w[j]
            for i in range(j + 1, N_STATE):     # trailing update of row i
                A[ROWS[i]] -= col[i - j - 1] * col[i - j - 1:]
            if j + 1 == lead:
                lead_form = np.einsum("ib,ib->b", w[:lead], w[:lead])
        return np.einsum("ib,ib->b", w, w), lead_form
