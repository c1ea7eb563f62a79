r"""The paper's EKF vectorised over many runs at once (NumPy, no per-run Python loop).

:class:`BatchEKF` is :class:`shipekf.ekf.AttitudeEKF` with a leading batch axis: the same
prediction (eqs. 7, 21, 25-28, each run with its own :math:`\Delta t`), the same update with
:math:`H = [I_m\ 0]` (eqs. 29-32, yaw innovation wrapped) and the same Joseph-form covariance
update as filterpy's.  Because H only selects the first m states,

.. math:: S = P_{[:m,:m]} + R,\quad K = P_{[:,:m]} S^{-1},\quad
          I - KH = I - [K\ 0],

so no product with H is formed.  The magnetometer yaw, the adaptive accelerometer noise and
the handling of pitch near +-90 deg are those of :mod:`shipekf.ekf` (its "Beyond the paper"
section), step for step.  :func:`run_ekf_batch` stores what the caller asks for;
:func:`ekf_batch_metrics` keeps nothing per step but running sums (squared errors, NEES,
NIS), so a sweep's memory does not grow with the number of runs times their length.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from . import batch_kernel as kernel
from .conventions import wrap_angle
from .ekf import (SINGULAR_COS, SINGULAR_YAW_R_FACTOR, _check_finite, _warn_singular, _wrap_large,
                  adaptive_r_scale, canonicalize, default_config, desingularize)
from .magnetometer import tilt_compensated_yaw
from .measurements import lowpass
from .estimate import Estimate
from .imu_data import ImuData
from .tuning import EkfConfig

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
    """

    def __init__(self, config: EkfConfig, x0: np.ndarray):
        self.config = config
        self.m = 2 if config.yaw_source == "none" else 3
        self.x = np.array(x0, dtype=float)
        b = self.x.shape[0]
        self.P = np.broadcast_to(np.diag(np.square(config.p0_std)), (b, 6, 6))
        self.R = np.diag(np.square(config.r_std[:self.m]))
        self._r2 = np.square(np.asarray(config.r_std[:self.m], dtype=float))[:, None]
        self.q = np.asarray(config.q_psd, dtype=float)
        self._y = np.full((self.m, b), np.nan)
        self._S = np.ascontiguousarray(np.broadcast_to(self.R[..., None], (self.m, self.m, b)))
        self.singular = np.zeros(b, dtype=bool)
        self.mag = None      # (B, N, 3) readings when config.yaw_source == "magnetometer"
        self.scale = None    # (B, N) adaptive-R factors when config.adaptive_r > 0
        self.prev_singular = np.abs(np.cos(self.x[:, 1])) < SINGULAR_COS   # flags of the last sample
        self.yaw_offset = np.zeros(b)   # re-anchoring of the gyro-integrated yaw (shipekf.ekf)

    # The arithmetic (shipekf.batch_kernel) keeps the run index last; these views give the
    # batch-first shapes documented above without copying.
    x = property(lambda self: self._X.T, lambda self, v: setattr(self, "_X", np.ascontiguousarray(np.asarray(v, dtype=float).T)))
    P = property(lambda self: self._P.transpose(2, 0, 1),
                 lambda self, v: setattr(self, "_P", np.ascontiguousarray(np.asarray(v, dtype=float).transpose(1, 2, 0))))
    y = property(lambda self: self._y.T)
    S = property(lambda self: self._S.transpose(2, 0, 1))

    def predict(self, u: np.ndarray, dt: np.ndarray) -> None:
        """Predict every run over its own ``dt`` (B,) s with gyro readings ``u`` (B, 3) rad/s."""
        self.predict_t(np.asarray(u, dtype=float).T, np.asarray(dt, dtype=float))

    def predict_t(self, uT: np.ndarray, dt: np.ndarray) -> None:
        """:meth:`predict` with the gyro readings run-last, ``uT`` (3, B)."""
        self.singular = np.abs(np.cos(self._X[1])) < SINGULAR_COS
        xe = desingularize(self.x)[0].T if self.singular.any() else self._X  # see shipekf.ekf
        self._X, self._P = kernel.predict(self._X, self._P, xe, uT, dt, self.q)

    def update(self, z: np.ndarray, R: np.ndarray | None = None) -> None:
        r"""Update every run with its measurement ``z`` (B, m) rad (and a diagonal noise ``R``
        (B, m, m), default the configuration's).

        The Joseph form :math:`(I-KH)P(I-KH)^T + KRK^T`, with :math:`I-KH = I-[K\ 0]`, as
        filterpy computes it (:func:`shipekf.batch_kernel.update`).
        """
        self.update_t(np.asarray(z, dtype=float).T,
                      None if R is None else np.diagonal(R, axis1=1, axis2=2).T)

    def update_t(self, zT: np.ndarray, r2: np.ndarray | None = None) -> None:
        """:meth:`update` with ``zT`` (m, B) and the variances ``r2`` (m, B) run-last."""
        m = self.m
        y = zT - self._X[:m]
        for i in (0, 2) if m == 3 else (0,):   # as shipekf.ekf; wrapping only where needed
            big = np.abs(y[i]) > np.pi            # is cheaper and equal to rounding elsewhere
            if big.any():
                y[i] = np.where(big, wrap_angle(y[i]), y[i])
        self._X, self._P, self._S = kernel.update(self._X, self._P, y, self._r2 if r2 is None else r2)
        self._y = y
        if (np.abs(self._X[1]) > np.pi / 2).any() or (np.abs(self._X[0]) > np.pi).any():
            self.x, self.P = canonicalize(self.x, self.P)  # |pitch| <= 90 deg, as shipekf.ekf


def _stack(imus: Sequence[ImuData]):
    if isinstance(imus, ImuData) or not isinstance(imus, (list, tuple)) and not hasattr(imus, "__iter__"):
        raise ValueError(f"imus must be a non-empty sequence of ImuData, got {type(imus).__name__}")
    imus = list(imus)
    if not imus or not all(isinstance(i, ImuData) for i in imus):
        raise ValueError("imus must be a non-empty sequence of ImuData")
    n = len(imus[0])
    if any(len(i) != n for i in imus):
        raise ValueError(f"all runs must have the same length; lengths are {sorted({len(i) for i in imus})}")
    gyroT = np.stack([i.gyro for i in imus], axis=-1)   # (N, 3, B): run-last, see batch_kernel
    dtT = np.stack([i.dt for i in imus], axis=-1)       # (N-1, B)
    return imus, n, gyroT, dtT


def _setup(imus, config):
    imus, n, gyroT, dtT = _stack(imus)
    cfg = default_config(imus[0]) if config is None else config
    if not isinstance(cfg, EkfConfig):
        raise ValueError(f"config must be an EkfConfig, got {type(cfg).__name__}")
    yaw = cfg.yaw_source == "gyro-integrated"
    zT = _measurements(imus, gyroT, dtT, cfg, yaw)     # (N, m, B)
    magT = None
    if cfg.yaw_source == "magnetometer":
        if any(i.mag is None for i in imus):
            raise ValueError("ekf.yaw_source = 'magnetometer' needs magnetometer readings; "
                             f"imus[{[i.mag is None for i in imus].index(True)}].mag is None")
        magT = np.stack([i.mag for i in imus], axis=-1)  # (N, 3, B)
        zT = np.concatenate([zT, np.zeros((n, 1, len(imus)))], axis=1)
        zT[0, 2] = tilt_compensated_yaw(magT[0].T, zT[0, 0], zT[0, 1], cfg.mag_declination)
    x0 = np.zeros((len(imus), 6))
    x0[:, :zT.shape[1]] = zT[0].T
    f = BatchEKF(cfg, x0)
    scale = _accel_scales(imus, cfg)
    f.mag = magT
    f.scale = None if scale is None else np.ascontiguousarray(scale.T)
    return imus, n, gyroT, dtT, zT, cfg, f


def _lowpassed_accel(imus, cfg) -> np.ndarray:
    """The low-passed accelerometer of all runs, shape (N, B, 3) (as in :func:`_measurements`)."""
    fs = np.array([i.fs for i in imus])
    acc = np.stack([i.accel for i in imus], axis=1)  # (N, B, 3)
    if cfg.lowpass_hz > 0.0:
        out = np.empty_like(acc)
        for rate in np.unique(fs):
            sel = fs == rate
            out[:, sel] = lowpass(acc[:, sel], float(rate), cfg.lowpass_hz, cfg.lowpass_order)
        acc = out
    return acc


def _accel_scales(imus, cfg):
    """:func:`shipekf.ekf.adaptive_r_scale` of every run, shape (B, N), or None when off."""
    if cfg.adaptive_r == 0.0:
        return None
    fs = {i.fs for i in imus}
    if len(fs) > 1 and cfg.adaptive_r_tau > 0.0:
        raise ValueError(f"ekf.adaptive_r_tau > 0 needs one sampling rate for all runs; got {sorted(fs)}")
    return adaptive_r_scale(_lowpassed_accel(imus, cfg), cfg.adaptive_r, cfg.adaptive_r_tau, imus[0].fs).T


def _update(f: BatchEKF, zT: np.ndarray, k: int) -> np.ndarray:
    """Step k's update as in :func:`shipekf.run_ekf`: magnetometer yaw at the predicted
    roll/pitch, or the re-anchored gyro-integrated yaw; adaptive R and the singular yaw
    variance; then the update.  ``zT`` (N, m, B) is run-last.  Returns the singular flags (B,)
    of sample k."""
    if f.mag is not None:
        zT[k, 2] = tilt_compensated_yaw(f.mag[k].T, f._X[0], f._X[1], f.config.mag_declination)
    elif f.m == 3:
        leave = f.prev_singular & ~f.singular
        if leave.any():
            f.yaw_offset = np.where(leave, wrap_angle(f._X[2] - zT[k, 2]), f.yaw_offset)
        zT[k, 2] += f.yaw_offset
    r2 = None
    sing_yaw = f.singular.any() and f.m == 3
    if f.scale is not None or sing_yaw:
        r2 = np.repeat(f._r2, f._X.shape[1], axis=1)
        if f.scale is not None:
            r2[:2] *= f.scale[k]
        if sing_yaw:
            r2[2] *= np.where(f.singular, SINGULAR_YAW_R_FACTOR, 1.0)
    f.update_t(zT[k], r2)
    f.prev_singular = _singular_now(f)
    return f.prev_singular


def _singular_now(f: BatchEKF) -> np.ndarray:
    return f.singular | (np.abs(np.cos(f._X[1])) < SINGULAR_COS)


def _warn_batch(sing: np.ndarray, t, what: str) -> None:
    runs = np.flatnonzero(sing.any(axis=1))
    if runs.size:
        _warn_singular(sing[runs[0]], t, what=f"{what}: {runs.size} of {sing.shape[0]} runs, first run "
                       f"{int(runs[0])}", stacklevel=4)


def _measurements(imus, gyroT, dtT, cfg, yaw):
    """:func:`shipekf.ekf.measurements` for all runs at once, run-last: shape (N, m, B).

    The low-pass runs on the stacked (N, 3, B) array (each column sees the same arithmetic
    as in the single-run function).  Like it, the filter uses each record's nominal rate.
    """
    fs = np.array([i.fs for i in imus])
    acc = np.stack([i.accel for i in imus], axis=-1)  # (N, 3, B)
    if cfg.lowpass_hz > 0.0:
        out = np.empty_like(acc)
        for rate in np.unique(fs):
            sel = fs == rate
            out[:, :, sel] = lowpass(acc[:, :, sel], float(rate), cfg.lowpass_hz, cfg.lowpass_order)
        acc = out
    roll = np.arctan2(acc[:, 1], acc[:, 2])                   # (N, B)
    pitch = np.arctan2(-acc[:, 0], np.hypot(acc[:, 1], acc[:, 2]))
    cols = [roll, pitch]
    if yaw:
        lim = np.arccos(SINGULAR_COS)  # as shipekf.ekf.measurements: cos(pitch) >= SINGULAR_COS
        rate = (gyroT[:-1, 1] * np.sin(roll[:-1]) + gyroT[:-1, 2] * np.cos(roll[:-1])) \
            / np.cos(np.clip(pitch[:-1], -lim, lim))
        cols.append(np.concatenate([np.zeros((1, len(imus))), np.cumsum(dtT * rate, axis=0)], axis=0))
    return np.stack(cols, axis=1)


def run_ekf_batch(imus: Sequence[ImuData], config: EkfConfig | None = None, store: str = "full",
                  name: str = "ekf") -> Estimate:
    """Run the EKF on B records of equal length at once.

    Parameters
    ----------
    imus : sequence of ImuData, length B
        Records with the same number of samples N (their times may differ).
    config : EkfConfig, optional
        One configuration for all runs; default :func:`shipekf.ekf.default_config` of the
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
    if store not in STORE:
        raise ValueError(f"store = {store!r} is not allowed; choose one of {', '.join(map(repr, STORE))}")
    imus, n, gyroT, dtT, zT, cfg, f = _setup(imus, config)
    b, m = len(imus), f.m
    # stored run-last while filtering (contiguous writes), transposed once at the end
    xs = np.empty((n, 6, b))
    P = np.empty((n, 6, 6, b)) if store == "full" else None
    sd = np.empty((n, 6, b)) if store == "std" else None
    ys = np.full((n, m, b), np.nan) if store != "none" else None
    Ss = np.empty((n, m, m, b)) if store != "none" else None
    sing = np.zeros((n, b), dtype=bool)

    def keep(k):
        xs[k] = f._X
        if P is not None:
            P[k] = f._P
        if sd is not None:
            sd[k] = np.sqrt(np.clip(f._P[range(6), range(6)], 0.0, None))

    keep(0)
    if Ss is not None:
        Ss[0] = f._S
    sing[0] = np.abs(np.cos(f._X[1])) < SINGULAR_COS
    for k in range(1, n):
        f.predict_t(gyroT[k - 1], dtT[k - 1])
        sing[k] = _update(f, zT, k)
        keep(k)
        if ys is not None:
            ys[k] = f._y
            Ss[k] = f._S
    lead = lambda a: None if a is None else np.ascontiguousarray(np.moveaxis(a, -1, 0))  # noqa: E731
    xs, P, sd, ys, Ss, sing = lead(xs), lead(P), lead(sd), lead(ys), lead(Ss), lead(sing)
    _check_finite("run_ekf_batch", np.swapaxes(xs, 0, 1))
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
        Samples per run flagged near pitch +-90 deg (:mod:`shipekf.ekf`).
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
    imus, n, gyroT, dtT, zT, cfg, f = _setup(imus, config)
    b = len(imus)
    te, tb = np.asarray(truth_euler, dtype=float), np.asarray(truth_bias, dtype=float)
    if te.shape != (b, n, 3) or tb.shape != (b, n, 3):
        raise ValueError(f"truth arrays must have shape ({b}, {n}, 3), got {te.shape} and {tb.shape}")
    truth = np.ascontiguousarray(np.concatenate([te, tb], axis=2).transpose(1, 2, 0))  # (N, 6, B)
    sq = np.zeros((6, b))
    nees_t, att_t, nis_t = np.zeros(n), np.zeros(n), np.zeros(n)
    nees, att, nis = np.zeros(b), np.zeros(b), np.zeros(b)

    def accumulate(k):
        e = f._X - truth[k]
        e[2] = wrap_angle(e[2])
        sq[:] += e**2
        v = kernel.quad_form(f._P, e)
        va = kernel.quad_form(f._P[:2, :2], e[:2])
        nees[:] += v
        att[:] += va
        nees_t[k], att_t[k] = v.sum(), va.sum()

    accumulate(0)
    n_sing = (np.abs(np.cos(f._X[1])) < SINGULAR_COS).astype(int)
    for k in range(1, n):
        f.predict_t(gyroT[k - 1], dtT[k - 1])
        n_sing += _update(f, zT, k)
        accumulate(k)
        s = kernel.quad_form(f._S, f._y)
        nis[:] += s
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
