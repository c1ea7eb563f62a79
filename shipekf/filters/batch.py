r"""The paper's EKF vectorised over many runs at once (NumPy, no per-run Python loop).

:class:`BatchEKF` is :class:`shipekf.filters.ekf.AttitudeEKF` with a leading batch axis: the same
prediction (eqs. 7, 21, 25-28, each run with its own :math:`\Delta t`) and the same update
with :math:`H = [I_m\ 0]` (eqs. 29-32, yaw innovation wrapped).  Because H only selects the
first m states,

.. math:: S = P_{[:m,:m]} + R,\quad K = P_{[:,:m]} S^{-1},

so no product with H is formed; the covariance update :math:`P - KSK^T` is computed through
the Cholesky factor of S, symmetric by construction, and equals filterpy's Joseph form in
exact arithmetic (:mod:`shipekf.filters.batch_kernel`, which also says where the two part in
floating point).  The magnetometer yaw, the adaptive accelerometer noise and the handling of
pitch near +-90 deg are those of :mod:`shipekf.filters.ekf` (its "Beyond the paper" section), step
for step.  :func:`~shipekf.run_ekf_batch` stores what the caller asks for; :func:`ekf_batch_metrics`
keeps nothing per step but running sums (squared errors, NEES, NIS), so a sweep's memory does
not grow with the number of runs times their length.  Inputs are stacked, and outputs
transposed, a block of samples at a time (:data:`BLOCK_ELEMENTS`); the results do not depend
on the block size, bit for bit (``tests/test_batch.py``).
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from shipekf.core.conventions import wrap_angle
from shipekf.core.validate import check_choice
from shipekf.filters import batch_kernel as kernel
from shipekf.filters.config import EkfConfig
from shipekf.filters.ekf import (
    SINGULAR_COS,
    SINGULAR_YAW_R_FACTOR,
    _accel_scale,
    _warn_singular,
    _wrap_large,
    canonicalize,
    default_config,
    desingularize,
)
from shipekf.filters.estimate import Estimate
from shipekf.filters.measurements import LowpassStream
from shipekf.sensors.imu_data import ImuData
from shipekf.sensors.magnetometer import tilt_compensated_yaw

STORE = ("full", "std", "none")


class BatchEKF:
    """B independent copies of the attitude EKF, advanced together.

    Parameters
    ----------
    config : EkfConfig
    x0 : ndarray, shape (B, 6)
        Initial states (rad, rad/s); P starts at ``diag(p0_std**2)`` for every run.

    Attributes
    ----------
    x : ndarray (B, 6)
    P : ndarray (B, 6, 6)
    y : ndarray (B, m)
        Innovations of the last update (rad).
    S : ndarray (B, m, m)
        Their covariances (rad^2).

    Notes
    -----
    These four are copies; the filter itself keeps its arrays run-last, ``_X`` (6, B) and
    the packed covariance ``_P`` (21, B) (:mod:`shipekf.filters.batch_kernel`), and advances them in
    place.
    """

    def __init__(self, config: EkfConfig, x0: np.ndarray):
        self.config = config
        self.m = 2 if config.yaw_source == "none" else 3
        self.x = np.array(x0, dtype=float)
        b = self._X.shape[1]
        self.P = np.broadcast_to(np.diag(np.square(config.p0_std)), (b, 6, 6))
        self.R = np.diag(np.square(config.r_std[:self.m]))
        self._r2 = np.square(np.asarray(config.r_std[:self.m], dtype=float))[:, None]
        self.q = np.asarray(config.q_psd, dtype=float)
        self._kernel = kernel.Kernel(b, self.m)
        self._kernel.S[:] = self.R[..., None]
        self._y = np.full((self.m, b), np.nan)
        self.singular = np.zeros(b, dtype=bool)
        self.scale = None    # (B, N) adaptive-R factors when config.adaptive_r > 0
        self.prev_singular = np.abs(self.trig()[1][1]) < SINGULAR_COS   # flags of the last sample
        self.yaw_offset = np.zeros(b)   # re-anchoring of the gyro-integrated yaw (shipekf.filters.ekf)

    def _set_x(self, v):
        self._X = np.ascontiguousarray(np.asarray(v, dtype=float).T)
        self._trig = None    # sin and cos of _X[:2], cached between an update and a predict

    x = property(lambda self: self._X.T.copy(), _set_x)
    P = property(lambda self: kernel.unpack(self._P).transpose(2, 0, 1),
                 lambda self, v: setattr(self, "_P", kernel.pack(np.asarray(v, dtype=float).transpose(1, 2, 0))))
    y = property(lambda self: self._y.T.copy())
    S = property(lambda self: self._kernel.S.transpose(2, 0, 1).copy())
    _S = property(lambda self: self._kernel.S)

    def trig(self):
        """``(sin, cos)`` of roll and pitch of the current state, each (2, B) (cached)."""
        if self._trig is None:
            self._trig = kernel.sincos(self._X[:2])
        return self._trig

    def predict(self, u: np.ndarray, dt: np.ndarray) -> None:
        """Predict every run over its own ``dt`` (B,) s with gyro readings ``u`` (B, 3) rad/s."""
        self.predict_t(np.asarray(u, dtype=float).T, np.asarray(dt, dtype=float))

    def predict_t(self, uT: np.ndarray, dt: np.ndarray) -> None:
        """:meth:`predict` with the gyro readings run-last, ``uT`` (3, B)."""
        trig = self.trig()
        self.singular = np.abs(trig[1][1]) < SINGULAR_COS
        xe = self._X
        if np.count_nonzero(self.singular):      # see shipekf.filters.ekf
            xe = np.ascontiguousarray(desingularize(self.x)[0].T)
            trig = kernel.sincos(xe[:2])
        self._kernel.predict(self._X, self._P, trig, xe, uT, dt, self.q)
        self._trig = None

    def update(self, z: np.ndarray, R: np.ndarray | None = None) -> None:
        r"""Update every run with its measurement ``z`` (B, m) rad (and a diagonal noise ``R``
        (B, m, m), default the configuration's).

        The covariance update :math:`P - KSK^T`, computed symmetric through the Cholesky
        factor of S; equal to filterpy's Joseph form in exact arithmetic
        (:mod:`shipekf.filters.batch_kernel`).
        """
        self.update_t(np.asarray(z, dtype=float).T,
                      None if R is None else np.diagonal(R, axis1=1, axis2=2).T)

    def update_t(self, zT: np.ndarray, r2: np.ndarray | None = None) -> None:
        """:meth:`update` with ``zT`` (m, B) and the variances ``r2`` (m, B) run-last."""
        m = self.m
        y = zT - self._X[:m]
        for i in (0, 2) if m == 3 else (0,):   # as shipekf.filters.ekf; wrapping only where needed
            if np.count_nonzero(np.abs(y[i]) > np.pi):   # is cheaper, and equal elsewhere
                y[i] = _wrap_large(y[i])
        self._kernel.update(self._X, self._P, y, self._r2 if r2 is None else r2)
        self._y = y
        self._trig = None
        if np.count_nonzero(np.abs(self._X[1]) > np.pi / 2) or np.count_nonzero(np.abs(self._X[0]) > np.pi):
            self.x, self.P = canonicalize(self.x, self.P)  # |pitch| <= 90 deg, as shipekf.filters.ekf


def _check_imus(imus: Sequence[ImuData]):
    if isinstance(imus, ImuData) or not isinstance(imus, (list, tuple)) and not hasattr(imus, "__iter__"):
        raise ValueError(f"imus must be a non-empty sequence of ImuData, got {type(imus).__name__}")
    imus = list(imus)
    if not imus or not all(isinstance(i, ImuData) for i in imus):
        raise ValueError("imus must be a non-empty sequence of ImuData")
    n = len(imus[0])
    if any(len(i) != n for i in imus):
        raise ValueError(f"all runs must have the same length; lengths are {sorted({len(i) for i in imus})}")
    return imus, n


BLOCK_ELEMENTS = 1 << 19
"""Inputs are made in blocks of about this many (sample, run) pairs (``_Inputs``)."""


class _Inputs:
    """The filter's inputs for all runs, run-last, made block by block as the filter goes.

    Stacking the B records whole makes (N, 3, B) arrays whose first writes and strided
    copies cost a large part of a whole run when B is large (``make bench`` measures the
    time per filter-step); a block of K samples stays in cache, and no (N, B)-sized
    array is made.  Iterating gives, per block of samples s0 .. s0+K-1,
    ``(s0, gyro (K, 3, B), dt (K, B), z (K, m, B), mag (K, 3, B) or None)`` with
    ``dt[j] = t[s0+j+1] - t[s0+j]`` (unset for the last sample); when all runs have the same
    times, dt is (K,) and ``dt[j]`` one number for all runs (multiplying by it gives the
    same bits as by a row of copies).  The measurements ``z`` are
    :func:`shipekf.filters.measurements.angle_measurements` of each run (roll and pitch from the low-passed
    accelerometer, the gyro-integrated yaw), with the low-pass state and the running yaw sum
    carried from block to block, so that they equal the whole-record values; like it, the
    filter uses each record's nominal rate.  Two sets of buffers alternate, so the arrays
    of one block stay valid while the next is made.
    """

    def __init__(self, imus, n: int, cfg: EkfConfig):
        self.imus, self.n, self.b = imus, n, len(imus)
        self.cfg = cfg
        self.m = 2 if cfg.yaw_source == "none" else 3
        self.block = max(16, min(n, BLOCK_ELEMENTS // self.b))
        t0 = imus[0].t
        # the runs of one scenario share their times: then dt is one number per step
        self.shared_t = all(i.t is t0 or np.array_equal(i.t, t0) for i in imus[1:])
        self._dt_shared = np.append(imus[0].dt, np.nan) if self.shared_t else None
        fs = np.array([i.fs for i in imus])
        rates = np.unique(fs)
        self.groups = [fs == r for r in rates]   # runs of each rate, used when there are several
        self.filters = ([LowpassStream(float(r), cfg.lowpass_hz, cfg.lowpass_order) for r in rates]
                        if cfg.lowpass_hz > 0.0 else None)

    def __iter__(self):
        imus, n, b, m, kb = self.imus, self.n, self.b, self.m, self.block
        mag = self.cfg.yaw_source == "magnetometer"
        yaw = self.cfg.yaw_source == "gyro-integrated"
        lim = np.arccos(SINGULAR_COS)  # as shipekf.filters.ekf.measurements: cos(pitch) >= SINGULAR_COS
        cos_lim = np.cos(lim)
        bufs = [(np.empty((kb, 3, b)), np.full((kb, b), np.nan), np.zeros((kb, m, b)),
                 np.empty((kb, 3, b)) if mag else None, np.empty((kb, 3, b))) for _ in range(2)]
        yaw_at_s0 = np.zeros(b)
        for i, s0 in enumerate(range(0, n, kb)):
            s1 = min(s0 + kb, n)
            k, e = s1 - s0, min(s1, n - 1) - s0        # samples, and intervals, in the block
            g, d, z, mg, acc = (None if a is None else a[:k] for a in bufs[i % 2])
            np.stack([r.gyro[s0:s1] for r in imus], axis=-1, out=g)
            if self.shared_t:
                d = self._dt_shared[s0:s1]               # (K,): d[j] is one number
            else:
                np.stack([r.dt[s0:s0 + e] for r in imus], axis=-1, out=d[:e])
            np.stack([r.accel[s0:s1] for r in imus], axis=-1, out=acc)
            if mag:
                np.stack([r.mag[s0:s1] for r in imus], axis=-1, out=mg)
            if self.filters is not None and len(self.filters) == 1:
                acc = self.filters[0](acc)
            elif self.filters is not None:              # runs at different rates
                for sel, lp in zip(self.groups, self.filters):
                    acc[:, :, sel] = lp(acc[:, :, sel])
            ax, ay, az = acc[:, 0], acc[:, 1], acc[:, 2]
            roll, pitch = z[:, 0], z[:, 1]
            h = np.hypot(ay, az)
            np.arctan2(ay, az, out=roll)
            np.arctan2(-ax, h, out=pitch)
            if yaw:                                     # psi_{j+1} = psi_j + dt_j * rate_j
                # rate = (q sin(roll) + r cos(roll)) / cos(pitch clipped to the singular band),
                # with sin(roll) = f_y/h, cos(roll) = f_z/h, cos(pitch) = h/|f| (h >= 0): no trig
                he = h[:e]
                inc = g[:e, 1] * ay[:e]
                inc += g[:e, 2] * az[:e]
                with np.errstate(divide="ignore", invalid="ignore"):   # h = 0: replaced below
                    inc /= he * np.maximum(he / np.hypot(ax[:e], he), cos_lim)
                de = d[:e, None] if self.shared_t else d[:e]
                inc *= de
                if not he.all():                        # f_y = f_z = 0: atan2's own conventions
                    w = he == 0.0
                    inc[w] = ((g[:e, 1] * np.sin(roll[:e]) + g[:e, 2] * np.cos(roll[:e]))
                              / np.cos(np.clip(pitch[:e], -lim, lim)) * de)[w]
                # cumsum of [psi_s0, inc...] repeats the whole-record sum's additions exactly
                terms = np.concatenate([yaw_at_s0[None], inc[:k - 1]])
                np.cumsum(terms, axis=0, out=z[:, 2])
                if e == k:
                    yaw_at_s0 = z[k - 1, 2] + inc[k - 1]
            yield s0, g, d, z, mg


def _prepare(imus, config):
    """Checked inputs: ``(imus, n, cfg, inputs, scale)``; raises ValueError on bad input."""
    imus, n = _check_imus(imus)
    cfg = default_config(imus[0]) if config is None else config
    if not isinstance(cfg, EkfConfig):
        raise ValueError(f"config must be an EkfConfig, got {type(cfg).__name__}")
    if cfg.yaw_source == "magnetometer" and any(i.mag is None for i in imus):
        raise ValueError("ekf.yaw_source = 'magnetometer' needs magnetometer readings; "
                         f"imus[{[i.mag is None for i in imus].index(True)}].mag is None")
    inputs = _Inputs(imus, n, cfg)
    scale = _accel_scales(imus, cfg)
    return imus, n, cfg, inputs, None if scale is None else np.ascontiguousarray(scale.T)


def _steps(cfg, inputs, scale):
    """Run the filter; yields ``(k, f, singular)`` after sample k's update (k = 0: the
    initial state), ``singular`` (B,) the flags of sample k (:func:`shipekf.run_ekf`)."""
    f = None
    for s0, g, d, z, mg in inputs:
        for j in range(z.shape[0]):
            k = s0 + j
            if k == 0:
                if mg is not None:
                    z[0, 2] = tilt_compensated_yaw(mg[0].T, z[0, 0], z[0, 1], cfg.mag_declination)
                x0 = np.zeros((inputs.b, 6))
                x0[:, :inputs.m] = z[0].T
                f = BatchEKF(cfg, x0)
                f.scale = scale
                yield 0, f, f.prev_singular
            else:
                f.predict_t(g_prev, d_prev)  # noqa: F821 (set at k - 1)
                yield k, f, _update(f, z[j], None if mg is None else mg[j], k)
            g_prev, d_prev = g[j], d[j]


def _accel_scales(imus, cfg):
    """:func:`shipekf.filters.ekf.adaptive_r_scale` of every run, shape (B, N), or None when off."""
    if cfg.adaptive_r == 0.0:
        return None
    fs = {i.fs for i in imus}
    if len(fs) > 1 and cfg.adaptive_r_tau > 0.0:
        raise ValueError(f"ekf.adaptive_r_tau > 0 needs one sampling rate for all runs; got {sorted(fs)}")
    return np.stack([_accel_scale(i, cfg) for i in imus])


def _update(f: BatchEKF, z: np.ndarray, mag: np.ndarray | None, k: int) -> np.ndarray:
    """Sample k's update as in :func:`shipekf.run_ekf`: magnetometer yaw at the predicted
    roll/pitch, or the re-anchored gyro-integrated yaw; adaptive R and the singular yaw
    variance; then the update.  ``z`` (m, B) and ``mag`` (3, B) are run-last; ``z[2]`` is
    filled in or re-anchored in place.  Returns the singular flags (B,) of sample k."""
    if mag is not None:
        z[2] = tilt_compensated_yaw(mag.T, f._X[0], f._X[1], f.config.mag_declination)
    elif f.m == 3:
        leave = f.prev_singular & ~f.singular
        if np.count_nonzero(leave):
            f.yaw_offset = np.where(leave, wrap_angle(f._X[2] - z[2]), f.yaw_offset)
        if np.count_nonzero(f.yaw_offset):
            z[2] += f.yaw_offset
    r2 = None
    sing_yaw = f.m == 3 and np.count_nonzero(f.singular) > 0
    if f.scale is not None or sing_yaw:
        r2 = np.repeat(f._r2, f._X.shape[1], axis=1)
        if f.scale is not None:
            r2[:2] *= f.scale[k]
        if sing_yaw:
            r2[2] *= np.where(f.singular, SINGULAR_YAW_R_FACTOR, 1.0)
    f.update_t(z, r2)
    f.prev_singular = _singular_now(f)
    return f.prev_singular


def _singular_now(f: BatchEKF) -> np.ndarray:
    return f.singular | (np.abs(f.trig()[1][1]) < SINGULAR_COS)


def _warn_batch(sing: np.ndarray, t, what: str) -> None:
    runs = np.flatnonzero(sing.any(axis=1))
    if runs.size:
        _warn_singular(sing[runs[0]], t, what=f"{what}: {runs.size} of {sing.shape[0]} runs, first run "
                       f"{int(runs[0])}", stacklevel=4)


class _Blocked:
    """A batch-first (B, N, ...) output written one sample at a time, run-last.

    :meth:`row` is the (..., B) buffer row of sample k; :meth:`done` copies a finished block
    of rows into :attr:`out` in one transposing copy (writing (B, ...) rows straight into
    ``out`` would touch B cache lines per sample).
    """

    def __init__(self, n: int, b: int, tail: tuple, dtype=float):
        self.n = n
        self.out = np.empty((b, n) + tail, dtype=dtype)
        self.kb = max(1, min(n, BLOCK_ELEMENTS // (b * int(np.prod(tail, dtype=int)))))
        self.buf = np.empty((self.kb,) + tail + (b,), dtype=dtype)

    def row(self, k: int) -> np.ndarray:
        return self.buf[k % self.kb]

    def done(self, k: int) -> None:
        j = k % self.kb
        if j == self.kb - 1 or k == self.n - 1:
            self.out[:, k - j:k + 1] = np.moveaxis(self.buf[:j + 1], -1, 0)


def run_ekf_batch(imus: Sequence[ImuData], config: EkfConfig | None = None, store: str = "full",
                  name: str = "ekf") -> Estimate:
    """Run the EKF on B records of equal length at once.

    Parameters
    ----------
    imus : sequence of ImuData, length B
        Records with the same number of samples N (their times may differ).
    config : EkfConfig, optional
        One configuration for all runs; default :func:`shipekf.filters.ekf.default_config` of the
        first record, as :func:`shipekf.run_ekf` does.
    store : {"full", "std", "none"}
        Keep P (B, N, 6, 6), only its diagonal's square roots (B, N, 6), or no covariance.
        Innovations and their covariances are kept unless ``"none"``.

    Returns
    -------
    Estimate
        With a leading batch axis: ``euler`` (B, N, 3), ``gyro_bias`` (B, N, 3), ...,
        ``singular`` (B, N); agrees with :func:`shipekf.run_ekf` run by run to rounding error.
    """
    check_choice("store", store, STORE)
    imus, n, cfg, inputs, scale = _prepare(imus, config)
    b, m = len(imus), inputs.m
    xs = _Blocked(n, b, (6,))
    P = _Blocked(n, b, (6, 6)) if store == "full" else None
    sd = _Blocked(n, b, (6,)) if store == "std" else None
    ys = _Blocked(n, b, (m,)) if store != "none" else None
    Ss = _Blocked(n, b, (m, m)) if store != "none" else None
    sing = _Blocked(n, b, (), dtype=bool)
    for k, f, flags in _steps(cfg, inputs, scale):
        xs.row(k)[:] = f._X
        sing.row(k)[:] = flags
        if P is not None:
            kernel.unpack(f._P, out=P.row(k))
        if sd is not None:
            np.sqrt(np.clip(f._P[kernel.DIAG], 0.0, None), out=sd.row(k))
        if Ss is not None:
            Ss.row(k)[:] = f._S
            ys.row(k)[:] = f._y if k > 0 else np.nan
        for a in (xs, sing, P, sd, ys, Ss):
            if a is not None:
                a.done(k)
    xs, P, sd, ys, Ss, sing = (None if a is None else a.out for a in (xs, P, sd, ys, Ss, sing))
    bad = ~np.isfinite(xs).all(axis=(0, 2))
    if bad.any():
        raise ValueError(f"run_ekf_batch: the filter state became non-finite at sample {int(np.flatnonzero(bad)[0])}")
    if sing.any():
        _warn_batch(sing, imus[0].t, "run_ekf_batch")
    return Estimate(t=imus[0].t, euler=xs[..., :3], gyro_bias=xs[..., 3:], P=P, std_=sd,
                    innovation=ys, innovation_cov=Ss, name=name, singular=sing)


@dataclass(frozen=True, eq=False)
class BatchMetrics:
    """Running sums of one batch of EKF runs against their truth.

    Attributes
    ----------
    rmse : ndarray (B, 3)
        RMSE of roll, pitch, yaw (rad; yaw error wrapped) over all samples.
    bias_rmse : ndarray (B, 3)
        RMSE of b_p, b_q, b_r (rad/s).
    nees : ndarray (B,)
        Mean normalised estimation error squared of the full 6-state (dof 6).
    nees_att : ndarray (B,)
        Mean NEES of roll and pitch only (dof 2).
    nis : ndarray (B,)
        Mean normalised innovation squared (dof m).
    nees_sum_t, nees_att_sum_t, nis_sum_t : ndarray (N,)
        Per-step sums over the B runs (for the M-run chi-square test); step 0 of NIS is 0.
    final_std : ndarray (B, 6)
        Posterior standard deviations at the last sample.
    m : int
        Measurement dimension.
    n_singular : ndarray (B,), or None
        Samples per run flagged near pitch +-90 deg (:mod:`shipekf.filters.ekf`).
    """

    rmse: np.ndarray
    bias_rmse: np.ndarray
    nees: np.ndarray
    nees_att: np.ndarray
    nis: np.ndarray
    nees_sum_t: np.ndarray
    nees_att_sum_t: np.ndarray
    nis_sum_t: np.ndarray
    final_std: np.ndarray
    m: int
    n_singular: np.ndarray | None = None


def ekf_batch_metrics(imus: Sequence[ImuData], truth_euler: np.ndarray, truth_bias: np.ndarray,
                      config: EkfConfig | None = None) -> BatchMetrics:
    """Run the batched EKF and accumulate error metrics as it goes (nothing stored per step).

    Parameters
    ----------
    imus : sequence of ImuData, length B, each N samples
    truth_euler : ndarray (B, N, 3)
        True roll, pitch, yaw (rad).
    truth_bias : ndarray (B, N, 3)
        True gyro biases (rad/s).
    config : EkfConfig, optional
    """
    imus, n, cfg, inputs, scale = _prepare(imus, config)
    b = len(imus)
    te, tb = np.asarray(truth_euler, dtype=float), np.asarray(truth_bias, dtype=float)
    if te.shape != (b, n, 3) or tb.shape != (b, n, 3):
        raise ValueError(f"truth arrays must have shape ({b}, {n}, 3), got {te.shape} and {tb.shape}")
    sq = np.zeros((6, b))
    nees_t, att_t, nis_t = np.zeros(n), np.zeros(n), np.zeros(n)
    nees, att, nis = np.zeros(b), np.zeros(b), np.zeros(b)
    n_sing = np.zeros(b, dtype=int)
    e = np.empty((6, b))
    kb = inputs.block
    truth = np.empty((kb, 6, b))
    for k, f, sing in _steps(cfg, inputs, scale):
        if k % kb == 0:   # the truth, run-last, a block at a time (as the inputs)
            k1 = min(k + kb, n)
            np.stack([x[k:k1] for x in te], axis=-1, out=truth[:k1 - k, :3])
            np.stack([x[k:k1] for x in tb], axis=-1, out=truth[:k1 - k, 3:])
        np.subtract(f._X, truth[k % kb], out=e)
        if np.count_nonzero(np.abs(e[2]) > np.pi):
            e[2] = _wrap_large(e[2])
        sq += e * e
        v, va = f._kernel.quad_forms(f._P, e, lead=2)
        nees += v
        att += va
        nees_t[k], att_t[k] = v.sum(), va.sum()
        n_sing += sing
        if k > 0:
            s = np.einsum("ib,ib->b", f._kernel.v, f._kernel.v)   # y^T S^-1 y = |L^-1 y|^2
            nis += s
            nis_t[k] = s.sum()
    sq = sq.T
    rms = np.sqrt(sq / n)
    if not (np.isfinite(rms).all() and np.isfinite(f.P).all()):
        raise ValueError("ekf_batch_metrics: the filter state became non-finite")
    if n_sing.any():
        warnings.warn(f"ekf_batch_metrics: pitch near +-90 deg (Euler-angle singularity) in "
                      f"{int((n_sing > 0).sum())} of {b} runs ({int(n_sing.sum())} samples); see "
                      "BatchMetrics.n_singular", UserWarning, stacklevel=2)
    return BatchMetrics(rmse=rms[:, :3], bias_rmse=rms[:, 3:], nees=nees / n, nees_att=att / n,
                        nis=nis / (n - 1), nees_sum_t=nees_t, nees_att_sum_t=att_t, nis_sum_t=nis_t,
                        final_std=np.sqrt(np.diagonal(f.P, axis1=1, axis2=2)), m=f.m, n_singular=n_sing)


def run_ekf_records(imus, config=None, name: str = "ekf") -> list:
    """:func:`shipekf.run_ekf` on several records of different lengths, batched.

    The records are padded to the longest by repeating their last sample (the filter is
    causal, so the padding cannot change the samples before it), run together with
    :func:`shipekf.run_ekf_batch` (``store="std"``), and cut back.  Each result equals
    ``run_ekf(imu, config)`` to rounding error; ``config`` defaults to
    :func:`shipekf.filters.ekf.default_config` of the first record, so give records of one rate.

    Returns
    -------
    list of Estimate
        One per record, with ``std_`` (no full P), innovations and ``singular``.
    """

    from shipekf.sensors.imu_data import ImuData

    imus = list(imus)
    n = max(len(i) for i in imus)
    padded = []
    for imu in imus:
        k = n - len(imu)
        if k == 0:
            padded.append(imu)
            continue
        step = float(np.median(imu.dt))
        t = np.concatenate([imu.t, imu.t[-1] + step * np.arange(1, k + 1)])
        rep = lambda a: None if a is None else np.vstack([a, np.repeat(a[-1:], k, axis=0)])  # noqa: E731
        padded.append(ImuData(t, rep(imu.gyro), rep(imu.accel), rep(imu.mag)))
    b = run_ekf_batch(padded, config, store="std", name=name)
    out = []
    for i, imu in enumerate(imus):
        m = len(imu)
        out.append(Estimate(t=imu.t, euler=b.euler[i, :m], gyro_bias=b.gyro_bias[i, :m], std_=b.std_[i, :m],
                            innovation=b.innovation[i, :m], innovation_cov=b.innovation_cov[i, :m],
                            singular=b.singular[i, :m], name=name))
    return out
