r"""The paper's EKF step, compiled (numba): one run's arithmetic, and a block of samples of
B runs.

The filter of :mod:`shipekf.filters.ekf` (filterpy's ``ExtendedKalmanFilter``) stays the
reference; ``tests/test_batch.py`` holds this kernel to it within 1e-9 rad on every run.

Prediction, eqs. (7), (21), (25): :math:`\mathbf x \leftarrow \mathbf x + \Delta t\,\mathbf f`
and :math:`P \leftarrow F P F^T + Q` with :math:`F = I + \Delta t J`, :math:`Q =
\mathrm{diag}(q)\,\Delta t`.  Only the first three rows of J are non-zero and its column 2
is zero, so with :math:`D = \Delta t J`,

.. math:: F P F^T = P + DP + (DP)^T + D P D^T,

where DP is (3, 6) and DPD^T (3, 3); only the upper triangle is formed and mirrored, so P
stays exactly symmetric.

Update, eqs. (29)-(32) with :math:`H = [I_m\ 0]`: :math:`G = PH^T = P_{[:, :m]}`,
:math:`S = P_{[:m,:m]} + R = LL^T` (Cholesky) and :math:`W = G L^{-T}`, so that

.. math:: K = W L^{-1},\quad \mathbf x \leftarrow \mathbf x + W (L^{-1}\mathbf y),\quad
          P \leftarrow P - W W^T,\quad \mathbf y^T S^{-1} \mathbf y = |L^{-1}\mathbf y|^2 .

:math:`P - WW^T = P - KSK^T` equals filterpy's Joseph form
:math:`(I-KH)P(I-KH)^T + KRK^T` in exact arithmetic (expand the Joseph form with
:math:`KS = PH^T`); in floating point they differ by rounding, and this one is symmetric
by construction.  Where they part: P - KSK^T subtracts two matrices of the size of P, so it
carries absolute errors of order :math:`\epsilon\lVert P\rVert`, and with R so small that
the posterior variance is of that order it can lose positive definiteness, which the Joseph
form keeps.  At the paper's tuning (R of a few degrees squared) that is far away:
``tests/test_batch.py`` holds the two filters within 1e-9 rad, with P positive definite,
on the paper's sea down to r_std = 1e-7 rad, and ``tests/test_long_run.py`` over an hour in a
Beaufort 9 sea.

:func:`run_block` advances B runs over a block of samples, time outer and run inner, so that
each input row (K, ..., B) is read contiguously and the runs' independent steps overlap in
the processor; it makes each sample's measurements itself (the low-pass, the accelerometer
angles, the gyro-integrated yaw, as :func:`shipekf.filters.measurements.angle_measurements`
does), and the rules of :mod:`shipekf.filters.ekf`'s
"Beyond the paper" section (magnetometer yaw at the predicted tilt, adaptive R, the
singular band near pitch +-90 deg, the canonical range) are applied run by run, as the
single-run filter applies them.  ``python -m shipekf.bench`` measures its cost per
filter-step against VQF's C++ on the same samples.
"""
from __future__ import annotations

import math

import numpy as np
from shipekf.core.jit import njit   # numba's njit, cached on the sources it compiles

from shipekf.filters import batch_step
from shipekf.filters.ekf_rules import SINGULAR_YAW_R_FACTOR
from shipekf.filters.kinematics import SINGULAR_COS

N_STATE = 6
# The step's functions below are inlined into run_block by numba (inline="always"): called,
# they cost about 15 % of a step with the running metrics (make bench; min over repeats).
_SING_SIN = math.sqrt(1.0 - SINGULAR_COS**2)
_TWO_PI = 2.0 * math.pi


@njit(error_model="numpy", inline="always")
def _wrap(a):
    """[-pi, pi), as :func:`shipekf.core.conventions.wrap_angle`."""
    return (a + math.pi) % _TWO_PI - math.pi


@njit(error_model="numpy", inline="always")
def _wrap_large(a):
    """``a`` itself unless ``|a| > pi`` (as :func:`shipekf.filters.ekf_rules._wrap_large`)."""
    return _wrap(a) if abs(a) > math.pi else a


@njit(error_model="numpy", inline="always")
def predict(x, P, u0, u1, u2, dt, q, paper_jacobian=False):
    """One prediction of one run over ``dt`` (s) with gyro reading ``(u0, u1, u2)`` (rad/s),
    in place on ``x`` (6,) and ``P`` (6, 6); ``q`` (6,) the process-noise intensities.
    Returns whether the prediction started in the singular band
    (:func:`shipekf.filters.ekf_rules.desingularize`: f and F evaluated at the band's edge,
    the state itself not moved).  ``paper_jacobian``: F from the matrix as printed
    (:func:`shipekf.filters.kinematics.paper_jacobian`, errors included) instead of the
    corrected one; the state is propagated by the correct f either way.  The covariance
    arithmetic is :func:`shipekf.filters.batch_step.propagate`, these loops unrolled::

        DP = D P                                   (3, 6), D = dt J, column 2 zero
        P <- P + DP + DP^T + D P D^T + diag(q) dt  (upper triangle, mirrored)
    """
    s, c = math.sin(x[1]), math.cos(x[1])
    singular = abs(c) < SINGULAR_COS
    if singular:
        edge = math.atan2(_SING_SIN if s >= 0.0 else -_SING_SIN, SINGULAR_COS if c >= 0.0 else -SINGULAR_COS)
        s, c = math.sin(edge), math.cos(edge)
    sr, cr = math.sin(x[0]), math.cos(x[0])
    ic = 1.0 / c
    tp = s * ic
    p, qq, rr = u0 - x[3], u1 - x[4], u2 - x[5]
    A = qq * cr - rr * sr                       # q cos(roll) - r sin(roll)
    B = qq * sr + rr * cr                       # q sin(roll) + r cos(roll)
    # D = dt J (kinematics.jacobian); column 2 is zero
    d00, d01, d03, d04, d05 = A * tp * dt, B * ic * ic * dt, -dt, -sr * tp * dt, -cr * tp * dt
    d10, d11, d13, d14, d15 = -B * dt, 0.0, 0.0, -cr * dt, sr * dt
    d20, d21, d23, d24, d25 = A * ic * dt, B * tp * ic * dt, 0.0, -sr * ic * dt, -cr * ic * dt
    if paper_jacobian:                          # eqs. (9)-(20) as printed: q_c = p_m - b_q,
        Ap = (u0 - x[4]) * cr - rr * sr         # eq. (11) as 1 + tan^2, eq. (18) in column 4
        Bp = (u0 - x[4]) * sr + rr * cr
        d00 = Ap * tp * dt
        d01 = Bp * (1.0 + tp * tp) * dt
        d10 = -Bp * dt
        d20 = Ap * ic * dt
        d21 = 0.0
        d23 = Bp * tp * ic * dt
    x[0] += dt * (p + B * tp)                   # eqs. (26)-(28)
    x[1] += dt * A
    x[2] += dt * (B * ic)
    batch_step.propagate(P, d00, d01, d03, d04, d05, d10, d11, d13, d14, d15, d20, d21, d23, d24, d25, q, dt)
    return singular


@njit(error_model="numpy", inline="always")
def update(x, P, y, r2, m, S, v):
    """One update of one run with innovation ``y`` (m,) and measurement variances ``r2``
    (m,) (R diagonal), in place on ``x`` and ``P``; ``S`` (m, m) receives the innovation
    covariance, ``v`` (m,) the whitened innovation :math:`L^{-1}\\mathbf y`.  The arithmetic
    is :func:`shipekf.filters.batch_step.update3` (``update2`` for m = 2), these loops
    unrolled::

        S = P[:m, :m] + diag(r2) = L L^T            (Cholesky, column by column)
        W[j, c] = (P[j, c] - sum_k<j L[j, k] W[k, c]) / L[j, j],  v likewise from y
        x += W^T v,  P -= W^T W                       (upper triangle, mirrored)
    """
    if m == 3:
        batch_step.update3(x, P, y[0], y[1], y[2], r2[0], r2[1], r2[2], S, v)
    elif m == 2:
        batch_step.update2(x, P, y[0], y[1], r2[0], r2[1], S, v)
    else:
        raise ValueError("update: m must be 2 or 3")


@njit(error_model="numpy", inline="always")
def canonicalize(x, P):
    """The same attitude with ``|pitch| <= pi/2`` (:func:`shipekf.filters.ekf_rules.canonicalize`),
    in place on one run's ``x`` (6,) and ``P`` (6, 6)."""
    th = x[1]
    if abs(th) > 0.5 * math.pi:
        x[1] = (math.pi if th > 0.0 else -math.pi) - th
        x[0] = _wrap(x[0] + math.pi)
        x[2] = _wrap(x[2] + math.pi)
        for j in range(N_STATE):
            if j != 1:
                P[1, j] = -P[1, j]
                P[j, 1] = -P[j, 1]
    elif abs(x[0]) > math.pi:
        x[0] = _wrap(x[0])


@njit(error_model="numpy", inline="always")
def quad_forms(P, e):
    """``(e^T P^-1 e, e_l^T P_l^-1 e_l)`` for SPD ``P`` (6, 6), ``e`` (6,) and the leading
    2 x 2 block, by one Cholesky factorisation (the factor of a leading block is the leading
    block of the factor): :func:`shipekf.filters.batch_step.quad_forms`, which unrolls the
    Cholesky factorisation of P, column by column, and the forward substitution ``w = L^-1 e``."""
    return batch_step.quad_forms(P, e[0], e[1], e[2], e[3], e[4], e[5])


@njit(error_model="numpy")
def run_block(s0, n_total, gyro, dt, accel, mag, group, sos, zi, cos_lim, lim, m, yaw_mode, scale, truth,
              X, P, prev_sing, yaw_int, yaw_off, g_prev, dt_prev, r2_base, q, decl, paper_jacobian,
              out_x, out_P, out_std, out_y, out_S, out_sing,
              sq, nees, att, nis, nees_t, att_t, nis_t, n_sing):
    r"""Advance B runs over samples ``s0 .. s0 + K - 1`` of records of ``n_total`` samples, in
    place: each sample's measurements, then the filter step.

    Inputs, run-last: ``gyro`` and ``accel`` (K, 3, B) rad/s and m/s^2, ``dt`` (K, 1) or
    (K, B) s (``dt[j]`` from sample s0+j to the next), ``mag`` (K, 3, B) or (0, 3, 1) when
    not used, ``scale`` (N, B) adaptive-R factors or (0, 0), ``truth`` (K, 6, B) or
    (0, 6, 1).  The measurements, as :func:`shipekf.filters.measurements.angle_measurements`
    makes them: ``group`` (B,) each run's row of ``sos`` (G, S, 6), the accelerometer
    low-pass sections (``scipy.signal.butter``; S = 0: none), applied as
    ``scipy.signal.sosfilt`` does (direct form II transposed, section by section) from the
    state ``zi`` (B, S, 3, 2); roll ``atan2(f_y, f_z)``, pitch ``atan2(-f_x, hypot(f_y,
    f_z))``; with ``yaw_mode`` 1 the gyro-integrated yaw, the running sum ``yaw_int`` (B,)
    of :math:`\Delta t_k (q\sin\phi + r\cos\phi)/\cos\theta`, its pitch clipped to the
    band (``cos_lim``, ``lim``); with ``yaw_mode`` 2 the magnetometer yaw at the predicted
    tilt (at sample 0 at the accelerometer's); 0: no yaw (``m`` = 2).  State, run-first,
    carried from block to block: ``X`` (B, 6), ``P`` (B, 6, 6; the initial covariance at
    sample 0), ``prev_sing`` (B,) flags of the last sample, ``yaw_int`` and ``yaw_off`` (B,),
    ``g_prev`` (B, 3) and ``dt_prev`` (B,) the last sample's gyro reading and interval.
    Sample 0 (``s0 == 0``) is the initial state, the first measurement: recorded, not
    updated.  ``paper_jacobian``: as in :func:`predict`.  Time is the outer loop and the runs
    the inner one: the runs' steps are independent, so the processor overlaps them.

    Outputs of the block, time first and run last (so that the run loop writes contiguous
    memory), each skipped when its first axis is empty: ``out_x`` (K, 6, B), ``out_P``
    (K, 6, 6, B), ``out_std`` (K, 6, B), ``out_y`` (K, m, B), ``out_S`` (K, m, m, B),
    ``out_sing`` (K, B); metrics when ``truth`` is given: ``sq`` (B, 6) sums of squared
    errors, ``nees``/``att``/``nis`` (B,) and ``nees_t``/``att_t``/``nis_t`` (N,) sums,
    ``n_sing`` (B,) flagged samples.
    """
    kb, b_runs = gyro.shape[0], gyro.shape[2]
    n_sec = sos.shape[1]
    use_mag = yaw_mode == 2
    gyro_yaw = yaw_mode == 1
    use_scale = scale.shape[0] > 0
    metrics = truth.shape[0] > 0
    per_run_dt = dt.shape[1] > 1
    S = np.empty((m, m))
    v = np.empty(m)
    y = np.empty(m)
    z = np.empty(3)
    r2 = np.empty(m)
    e = np.empty(N_STATE)
    for j in range(kb):
        k = s0 + j
        for b in range(b_runs):
            x = X[b]
            Pb = P[b]
            gi = group[b]
            for a in range(3):                  # the low-passed specific force
                xc = accel[j, a, b]
                if k == 0:
                    for s in range(n_sec):      # the filter at rest on the first sample
                        zi[b, s, a, 0] *= xc
                        zi[b, s, a, 1] *= xc
                for s in range(n_sec):
                    xn = sos[gi, s, 0] * xc + zi[b, s, a, 0]
                    zi[b, s, a, 0] = sos[gi, s, 1] * xc - sos[gi, s, 4] * xn + zi[b, s, a, 1]
                    zi[b, s, a, 1] = sos[gi, s, 2] * xc - sos[gi, s, 5] * xn
                    xc = xn
                e[a] = xc
            fx, fy, fz = e[0], e[1], e[2]
            h = math.hypot(fy, fz)
            z[0] = math.atan2(fy, fz)
            z[1] = math.atan2(-fx, h)
            z[2] = yaw_int[b]
            if gyro_yaw and k + 1 < n_total:    # the next sample's gyro-integrated yaw
                if h != 0.0:
                    inc = gyro[j, 1, b] * fy + gyro[j, 2, b] * fz
                    inc /= h * max(h / math.hypot(fx, h), cos_lim)
                else:                           # f_y = f_z = 0: atan2's own conventions
                    inc = ((gyro[j, 1, b] * math.sin(z[0]) + gyro[j, 2, b] * math.cos(z[0]))
                           / math.cos(min(max(z[1], -lim), lim)))
                yaw_int[b] += inc * (dt[j, b] if per_run_dt else dt[j, 0])
            if k == 0:                          # the initial state: the first measurement
                if use_mag:
                    sr, cr = math.sin(z[0]), math.cos(z[0])
                    sp, cp = math.sin(z[1]), math.cos(z[1])
                    mx, my, mz = mag[j, 0, b], mag[j, 1, b], mag[j, 2, b]
                    z[2] = math.atan2(cp * mx + sp * (sr * my + cr * mz), cr * my - sr * mz) - decl
                for i in range(m):
                    x[i] = z[i]
                sing = abs(math.cos(x[1])) < SINGULAR_COS
                prev_sing[b] = sing
            else:
                sing = predict(x, Pb, g_prev[b, 0], g_prev[b, 1], g_prev[b, 2], dt_prev[b], q, paper_jacobian)
                if use_mag:
                    sr, cr = math.sin(x[0]), math.cos(x[0])
                    sp, cp = math.sin(x[1]), math.cos(x[1])
                    mx, my, mz = mag[j, 0, b], mag[j, 1, b], mag[j, 2, b]
                    z[2] = math.atan2(cp * mx + sp * (sr * my + cr * mz), cr * my - sr * mz) - decl
                elif gyro_yaw:
                    if prev_sing[b] and not sing:      # leaving the band: re-anchor
                        yaw_off[b] = _wrap(x[2] - z[2])
                    z[2] += yaw_off[b]
                for i in range(m):
                    r2[i] = r2_base[i]
                    y[i] = z[i] - x[i]
                if use_scale:
                    r2[0] *= scale[k, b]
                    r2[1] *= scale[k, b]
                y[0] = _wrap_large(y[0])
                if m == 3:
                    y[2] = _wrap_large(y[2])
                    if sing:
                        r2[2] *= SINGULAR_YAW_R_FACTOR
                update(x, Pb, y, r2, m, S, v)
                canonicalize(x, Pb)
                sing = sing or abs(math.cos(x[1])) < SINGULAR_COS
                prev_sing[b] = sing
            for i in range(3):
                g_prev[b, i] = gyro[j, i, b]
            dt_prev[b] = dt[j, b] if per_run_dt else dt[j, 0]
            if out_x.shape[0] > 0:
                for i in range(N_STATE):
                    out_x[j, i, b] = x[i]
            if out_P.shape[0] > 0:
                for i in range(N_STATE):
                    for c in range(N_STATE):
                        out_P[j, i, c, b] = Pb[i, c]
            if out_std.shape[0] > 0:
                for i in range(N_STATE):
                    out_std[j, i, b] = math.sqrt(max(Pb[i, i], 0.0))
            if out_y.shape[0] > 0:
                for i in range(m):
                    out_y[j, i, b] = y[i] if k > 0 else np.nan
                    for c in range(m):
                        out_S[j, i, c, b] = S[i, c] if k > 0 else (r2_base[i] if i == c else 0.0)
            if out_sing.shape[0] > 0:
                out_sing[j, b] = sing
            if metrics:
                for i in range(N_STATE):
                    e[i] = x[i] - truth[j, i, b]
                e[2] = _wrap_large(e[2])
                for i in range(N_STATE):
                    sq[b, i] += e[i] * e[i]
                full, lead = quad_forms(Pb, e)
                nees[b] += full
                att[b] += lead
                nees_t[k] += full
                att_t[k] += lead
                if sing:
                    n_sing[b] += 1
                if k > 0:
                    s = 0.0
                    for i in range(m):
                        s += v[i] * v[i]
                    nis[b] += s
                    nis_t[k] += s
