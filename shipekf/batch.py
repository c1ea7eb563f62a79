r"""The paper's EKF vectorised over many runs at once (NumPy, no per-run Python loop).

:class:`BatchEKF` is :class:`shipekf.ekf.AttitudeEKF` with a leading batch axis: the same
prediction (eqs. 7, 21, 25-28, each run with its own :math:`\Delta t`), the same update with
:math:`H = [I_m\ 0]` (eqs. 29-32, yaw innovation wrapped) and the same Joseph-form covariance
update as filterpy's.  Because H only selects the first m states,

.. math:: S = P_{[:m,:m]} + R,\quad K = P_{[:,:m]} S^{-1},\quad
          I - KH = I - [K\ 0],

so no product with H is formed.  :func:`run_ekf_batch` stores what the caller asks for;
:func:`ekf_batch_metrics` keeps nothing per step but running sums (squared errors, NEES,
NIS), so a sweep's memory does not grow with the number of runs times their length.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .conventions import wrap_angle
from .ekf import default_config
from .measurements import lowpass
from .estimate import Estimate
from .imu_data import ImuData
from .kinematics import euler_rates, jacobian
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
        self.m = 3 if config.yaw_source == "gyro-integrated" else 2
        self.x = np.array(x0, dtype=float)
        b = self.x.shape[0]
        self.P = np.broadcast_to(np.diag(np.square(config.p0_std)), (b, 6, 6)).copy()
        self.R = np.diag(np.square(config.r_std[:self.m]))
        self.q = np.asarray(config.q_psd, dtype=float)
        self.y = np.full((b, self.m), np.nan)
        self.S = np.broadcast_to(self.R, (b, self.m, self.m)).copy()

    def predict(self, u: np.ndarray, dt: np.ndarray) -> None:
        """Predict every run over its own ``dt`` (B,) s with gyro readings ``u`` (B, 3) rad/s."""
        dt = np.asarray(dt, dtype=float)
        J = jacobian(self.x, u)
        F = np.multiply(dt[:, None, None], J, out=J)
        F.reshape(-1, 36)[:, ::7] += 1.0                    # F = I + dt J (eq. 21)
        FT = np.ascontiguousarray(np.swapaxes(F, 1, 2))     # contiguous: matmul is faster
        self.x = self.x + dt[:, None] * euler_rates(self.x, u)
        P = F @ self.P @ FT
        P.reshape(-1, 36)[:, ::7] += self.q * dt[:, None]   # + Q, on the diagonal
        self.P = P

    def update(self, z: np.ndarray) -> None:
        """Update every run with its measurement ``z`` (B, m) rad.

        The Joseph form :math:`(I-KH)P(I-KH)^T + KRK^T` is expanded with :math:`H=[I_m\ 0]` to
        :math:`P - KC - (KC)^T + KSK^T`, :math:`C = P_{[:m,:]}`, term by term (no use is made
        of K being optimal, so it keeps the Joseph form's robustness).
        """
        m = self.m
        y = z - self.x[:, :m]
        if m == 3:
            y[:, 2] = wrap_angle(y[:, 2])
        C = self.P[:, :m, :]                               # (B, m, 6) = (P H^T)^T
        S = self.P[:, :m, :m] + self.R
        K = np.ascontiguousarray(np.swapaxes(C, 1, 2)) @ _sym_inv(S)   # (B, 6, m)
        self.x = self.x + np.einsum("bij,bj->bi", K, y)
        KC = K @ C
        KSK = (K @ S) @ np.ascontiguousarray(np.swapaxes(K, 1, 2))
        self.P = self.P - (KC + np.swapaxes(KC, 1, 2)) + KSK
        self.y, self.S = y, S


def _sym_inv(S: np.ndarray) -> np.ndarray:
    """Inverse of symmetric 2x2 or 3x3 matrices, shape (B, m, m), by cofactors.

    ``numpy.linalg.inv`` on many tiny matrices costs far more than the arithmetic.
    """
    if S.shape[-1] == 2:
        a, b, d = S[:, 0, 0], S[:, 0, 1], S[:, 1, 1]
        det = a * d - b * b
        out = np.empty_like(S)
        out[:, 0, 0], out[:, 1, 1] = d / det, a / det
        out[:, 0, 1] = out[:, 1, 0] = -b / det
        return out
    a, b, c = S[:, 0, 0], S[:, 0, 1], S[:, 0, 2]
    d, e, f = S[:, 1, 1], S[:, 1, 2], S[:, 2, 2]
    A, B, C = d * f - e * e, c * e - b * f, b * e - c * d
    det = a * A + b * B + c * C
    out = np.empty_like(S)
    out[:, 0, 0], out[:, 1, 1], out[:, 2, 2] = A / det, (a * f - c * c) / det, (a * d - b * b) / det
    out[:, 0, 1] = out[:, 1, 0] = B / det
    out[:, 0, 2] = out[:, 2, 0] = C / det
    out[:, 1, 2] = out[:, 2, 1] = (b * c - a * e) / det
    return out


def _stack(imus: Sequence[ImuData]):
    imus = list(imus)
    if not imus or not all(isinstance(i, ImuData) for i in imus):
        raise ValueError("imus must be a non-empty sequence of ImuData")
    n = len(imus[0])
    if any(len(i) != n for i in imus):
        raise ValueError(f"all runs must have the same length; lengths are {sorted({len(i) for i in imus})}")
    gyro = np.stack([i.gyro for i in imus])
    dt = np.stack([i.dt for i in imus])
    return imus, n, gyro, dt


def _setup(imus, config):
    imus, n, gyro, dt = _stack(imus)
    cfg = default_config(imus[0]) if config is None else config
    if not isinstance(cfg, EkfConfig):
        raise ValueError(f"config must be an EkfConfig, got {type(cfg).__name__}")
    yaw = cfg.yaw_source == "gyro-integrated"
    z = _measurements(imus, gyro, dt, cfg, yaw)
    x0 = np.zeros((len(imus), 6))
    x0[:, :z.shape[2]] = z[:, 0]
    return imus, n, gyro, dt, z, cfg, BatchEKF(cfg, x0)


def _measurements(imus, gyro, dt, cfg, yaw):
    """:func:`shipekf.ekf.measurements` for all runs at once, shape (B, N, m).

    The low-pass runs on the stacked (N, B, 3) array (each column sees the same arithmetic
    as in the single-run function).  Like it, the filter uses each record's nominal rate.
    """
    fs = np.array([i.fs for i in imus])
    acc = np.stack([i.accel for i in imus], axis=1)  # (N, B, 3)
    if cfg.lowpass_hz > 0.0:
        out = np.empty_like(acc)
        for rate in np.unique(fs):
            sel = fs == rate
            out[:, sel] = lowpass(acc[:, sel], float(rate), cfg.lowpass_hz, cfg.lowpass_order)
        acc = out
    roll = np.arctan2(acc[..., 1], acc[..., 2]).T           # (B, N)
    pitch = np.arctan2(-acc[..., 0], np.hypot(acc[..., 1], acc[..., 2])).T
    cols = [roll, pitch]
    if yaw:
        rate = (gyro[:, :-1, 1] * np.sin(roll[:, :-1]) + gyro[:, :-1, 2] * np.cos(roll[:, :-1])) \
            / np.cos(pitch[:, :-1])
        cols.append(np.concatenate([np.zeros((len(imus), 1)), np.cumsum(dt * rate, axis=1)], axis=1))
    return np.stack(cols, axis=-1)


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
        With a leading batch axis: ``euler`` (B, N, 3), ``gyro_bias`` (B, N, 3), ...; agrees
        with :func:`shipekf.run_ekf` run by run to rounding error.
    """
    if store not in STORE:
        raise ValueError(f"store = {store!r} is not allowed; choose one of {', '.join(map(repr, STORE))}")
    imus, n, gyro, dt, z, cfg, f = _setup(imus, config)
    b, m = len(imus), f.m
    xs = np.empty((b, n, 6))
    xs[:, 0] = f.x
    P = np.empty((b, n, 6, 6)) if store == "full" else None
    sd = np.empty((b, n, 6)) if store == "std" else None
    ys = np.full((b, n, m), np.nan) if store != "none" else None
    Ss = np.empty((b, n, m, m)) if store != "none" else None
    if P is not None:
        P[:, 0] = f.P
    if sd is not None:
        sd[:, 0] = np.sqrt(np.diagonal(f.P, axis1=1, axis2=2))
    if Ss is not None:
        Ss[:, 0] = f.R
    diag = (slice(None), range(6), range(6))
    for k in range(1, n):
        f.predict(gyro[:, k - 1], dt[:, k - 1])
        f.update(z[:, k])
        xs[:, k] = f.x
        if P is not None:
            P[:, k] = f.P
        if sd is not None:
            sd[:, k] = np.sqrt(np.clip(f.P[diag], 0.0, None))
        if ys is not None:
            ys[:, k] = f.y
            Ss[:, k] = f.S
    return Estimate(t=imus[0].t, euler=xs[..., :3], gyro_bias=xs[..., 3:], P=P, std_=sd,
                    innovation=ys, innovation_cov=Ss, name=name)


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
    imus, n, gyro, dt, z, cfg, f = _setup(imus, config)
    b = len(imus)
    te, tb = np.asarray(truth_euler, dtype=float), np.asarray(truth_bias, dtype=float)
    if te.shape != (b, n, 3) or tb.shape != (b, n, 3):
        raise ValueError(f"truth arrays must have shape ({b}, {n}, 3), got {te.shape} and {tb.shape}")
    sq = np.zeros((b, 6))
    nees_t, att_t, nis_t = np.zeros(n), np.zeros(n), np.zeros(n)
    nees, att, nis = np.zeros(b), np.zeros(b), np.zeros(b)

    def errors(k):
        e = f.x - np.concatenate([te[:, k], tb[:, k]], axis=1)
        e[:, 2] = wrap_angle(e[:, 2])
        return e

    def accumulate(k):
        e = errors(k)
        sq[:] += e**2
        v = np.einsum("bi,bi->b", e, np.linalg.solve(f.P, e[..., None])[..., 0])
        va = np.einsum("bi,bi->b", e[:, :2], np.linalg.solve(f.P[:, :2, :2], e[:, :2, None])[..., 0])
        nees[:] += v
        att[:] += va
        nees_t[k], att_t[k] = v.sum(), va.sum()

    accumulate(0)
    for k in range(1, n):
        f.predict(gyro[:, k - 1], dt[:, k - 1])
        f.update(z[:, k])
        accumulate(k)
        s = np.einsum("bi,bi->b", f.y, np.linalg.solve(f.S, f.y[..., None])[..., 0])
        nis[:] += s
        nis_t[k] = s.sum()
    rms = np.sqrt(sq / n)
    return BatchMetrics(rmse=rms[:, :3], bias_rmse=rms[:, 3:], nees=nees / n, nees_att=att / n,
                        nis=nis / (n - 1), nees_sum_t=nees_t, nees_att_sum_t=att_t, nis_sum_t=nis_t,
                        final_std=np.sqrt(np.diagonal(f.P, axis1=1, axis2=2)), m=f.m)
