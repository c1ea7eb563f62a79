r"""The paper's EKF on many runs at once, compiled (numba): the batched engine.

:func:`~shipekf.run_ekf_batch` runs B records through the same filter as
:class:`shipekf.filters.ekf.AttitudeEKF` (filterpy's ``ExtendedKalmanFilter``, the reference):
the same prediction (eqs. 7, 21, 25-28, each run with its own :math:`\Delta t`) and the same
update with :math:`H = [I_m\ 0]` (eqs. 29-32, yaw innovation wrapped).  Because H only
selects the first m states,

.. math:: S = P_{[:m,:m]} + R,\quad K = P_{[:,:m]} S^{-1},

so no product with H is formed; the covariance update :math:`P - KSK^T` is computed through
the Cholesky factor of S, symmetric by construction, and equals filterpy's Joseph form in
exact arithmetic (:mod:`shipekf.filters.batch_kernel`, the compiled step, which also says
where the two part in floating point).  The magnetometer yaw, the adaptive accelerometer
noise and the handling of pitch near +-90 deg are those of :mod:`shipekf.filters.ekf` (its
"Beyond the paper" section), run by run.  :func:`~shipekf.run_ekf_batch` stores what the
caller asks for; :func:`ekf_batch_metrics` keeps nothing per step but running sums (squared
errors, NEES, NIS), so a sweep's memory does not grow with the number of runs times their
length.  The inputs are stacked a block of samples at a time (:data:`BLOCK_ELEMENTS`) and the
measurements (low-passed accelerometer angles, the gyro-integrated yaw) made from them in
the kernel, sample by sample; the results do not depend on the block size, bit for bit
(``tests/test_batch.py``).  One run
(``run_ekf(imu, engine="compiled")``) is this engine with B = 1.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from shipekf.core.validate import check_choice
from shipekf.filters import batch_kernel as kernel
from shipekf.filters import kinematics
from shipekf.filters.config import EkfConfig
from shipekf.filters.ekf_rules import _accel_scale, _warn_singular, default_config
from shipekf.filters.kinematics import SINGULAR_COS
from shipekf.filters.estimate import Estimate
from shipekf.filters.measurements import LowpassStream
from shipekf.sensors.imu_data import ImuData

STORE = ("full", "std", "none")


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
    """The filter's inputs for all runs, run-last, stacked block by block as the filter goes.

    Stacking the B records whole makes (N, 3, B) arrays whose first writes and strided
    copies cost a large part of a whole run when B is large (``make bench`` measures the
    time per filter-step); a block of K samples stays in cache, and no (N, B)-sized
    array is made.  Iterating gives, per block of samples s0 .. s0+K-1,
    ``(s0, gyro (K, 3, B), dt (K, B), accel (K, 3, B), mag (K, 3, B) or None)`` (K from
    :data:`BLOCK_ELEMENTS`, less when each (sample, run) also stores ``out_width`` > 8 output
    numbers) with ``dt[j] = t[s0+j+1] - t[s0+j]`` (unset for the last sample); when all runs
    have the same times, dt is (K,) and ``dt[j]`` one number for all runs (multiplying by it
    gives the same bits as by a row of copies).  The measurements are made from them in the
    kernel (:func:`shipekf.filters.batch_kernel.run_block`), whose low-pass state and
    running yaw carry over from block to block, so that they equal the whole-record values
    of :func:`shipekf.filters.measurements.angle_measurements` (to rounding: the kernel's
    libm ``atan2`` and NumPy's vectorised ``arctan2`` may differ in the last bit); like it,
    the filter uses each
    record's nominal rate (:attr:`sos`, one set of low-pass sections per rate).  Two sets
    of buffers alternate, so the arrays of one block stay valid while the next is made.
    """

    def __init__(self, imus, n: int, cfg: EkfConfig, out_width: int = 0):
        self.imus, self.n, self.b = imus, n, len(imus)
        self.cfg = cfg
        self.m = 2 if cfg.yaw_source == "none" else 3
        self.yaw_mode = {"none": 0, "gyro-integrated": 1, "magnetometer": 2}[cfg.yaw_source]
        # a block's outputs (out_width numbers per sample and run) count against the budget too:
        # one block of a long single run with its full P would not fit in the caches
        pairs = BLOCK_ELEMENTS if out_width <= 8 else BLOCK_ELEMENTS * 8 // out_width
        self.block = max(16, min(n, pairs // self.b))
        t0 = imus[0].t
        # the runs of one scenario share their times: then dt is one number per step
        self.shared_t = all(i.t is t0 or np.array_equal(i.t, t0) for i in imus[1:])
        self._dt_shared = np.append(imus[0].dt, np.nan) if self.shared_t else None
        rates, group = np.unique([i.fs for i in imus], return_inverse=True)
        self.group = group.astype(np.int64)
        if cfg.lowpass_hz > 0.0:
            streams = [LowpassStream(float(r), cfg.lowpass_hz, cfg.lowpass_order) for r in rates]
        else:
            streams = []
        if streams and streams[0].sos is not None:
            self.sos = np.ascontiguousarray(np.stack([x.sos for x in streams]))  # (G, S, 6)
            zi_unit = np.stack([x.zi_unit for x in streams])                    # (G, S, 2): sosfilt_zi
        else:                                                                   # no low-pass
            self.sos, zi_unit = np.zeros((len(rates), 0, 6)), np.zeros((len(rates), 0, 2))
        # the low-pass state of every run and axis, a unit step's: the kernel scales it by
        # the run's first sample (sosfilt_zi times x[0], as lowpass() starts)
        self.zi = np.ascontiguousarray(np.broadcast_to(zi_unit[self.group][:, :, None, :],
                                                       (self.b, zi_unit.shape[1], 3, 2)))

    def __iter__(self):
        imus, n, b, kb = self.imus, self.n, self.b, self.block
        mag = self.cfg.yaw_source == "magnetometer"
        bufs = [(np.empty((kb, 3, b)), np.full((kb, b), np.nan), np.empty((kb, 3, b)) if mag else None,
                 np.empty((kb, 3, b))) for _ in range(2)]
        for i, s0 in enumerate(range(0, n, kb)):
            s1 = min(s0 + kb, n)
            k, e = s1 - s0, min(s1, n - 1) - s0        # samples, and intervals, in the block
            g, d, mg, acc = (None if a is None else a[:k] for a in bufs[i % 2])
            np.stack([r.gyro[s0:s1] for r in imus], axis=-1, out=g)
            if self.shared_t:
                d = self._dt_shared[s0:s1]               # (K,): d[j] is one number
            else:
                np.stack([r.dt[s0:s0 + e] for r in imus], axis=-1, out=d[:e])
            np.stack([r.accel[s0:s1] for r in imus], axis=-1, out=acc)
            if mag:
                np.stack([r.mag[s0:s1] for r in imus], axis=-1, out=mg)
            yield s0, g, d, acc, mg


def _prepare(imus, config, store: str | None = None):
    """Checked inputs: ``(imus, n, cfg, inputs, scale)``; raises ValueError on bad input.
    ``store`` (as in :func:`shipekf.run_ekf_batch`; None: nothing stored per sample) sizes
    the blocks."""
    imus, n = _check_imus(imus)
    cfg = default_config(imus[0]) if config is None else config
    if not isinstance(cfg, EkfConfig):
        raise ValueError(f"config must be an EkfConfig, got {type(cfg).__name__}")
    if cfg.yaw_source == "magnetometer" and any(i.mag is None for i in imus):
        raise ValueError("ekf.yaw_source = 'magnetometer' needs magnetometer readings; "
                         f"imus[{[i.mag is None for i in imus].index(True)}].mag is None")
    m = 2 if cfg.yaw_source == "none" else 3
    per_sample = {None: 0, "none": 7, "std": 13 + m + m * m, "full": 43 + m + m * m}[store]   # x, flag, ...
    inputs = _Inputs(imus, n, cfg, per_sample)
    scale = _accel_scales(imus, cfg)
    return imus, n, cfg, inputs, None if scale is None else np.ascontiguousarray(scale.T)


def _accel_scales(imus, cfg):
    """:func:`shipekf.filters.ekf_rules.adaptive_r_scale` of every run, shape (B, N), or None when off."""
    if cfg.adaptive_r == 0.0:
        return None
    fs = {i.fs for i in imus}
    if len(fs) > 1 and cfg.adaptive_r_tau > 0.0:
        raise ValueError(f"ekf.adaptive_r_tau > 0 needs one sampling rate for all runs; got {sorted(fs)}")
    return np.stack([_accel_scale(i, cfg) for i in imus])


def _jacobian_flag(jacobian) -> bool:
    """Whether ``jacobian`` is the paper's printed matrix (True) or the corrected one (False)."""
    if jacobian is None or jacobian is kinematics.jacobian:
        return False
    if jacobian is kinematics.paper_jacobian:
        return True
    raise ValueError(f"jacobian = {jacobian!r} is not allowed by the compiled engine; give "
                     "shipekf.filters.kinematics.jacobian (the default) or paper_jacobian, or use "
                     "run_ekf(..., engine='filterpy') for any other callable")


def _drive(cfg, inputs, scale, outputs: dict, truth=None, jacobian=None) -> dict:
    """Run the compiled filter (:func:`shipekf.filters.batch_kernel.run_block`) over every
    block of ``inputs``.

    ``outputs`` names the per-sample arrays to fill (``x``, ``P``, ``std``, ``y``, ``S``,
    ``sing``, each batch-first); ``truth`` = (truth_euler, truth_bias), each (B, N, 3), turns
    on the running metrics; ``jacobian`` as in :func:`shipekf.run_ekf_batch`.  Returns the
    final state and, with truth, the sums.
    """
    paper = _jacobian_flag(jacobian)
    b, m, n = inputs.b, inputs.m, inputs.n
    X = np.zeros((b, 6))
    P = np.empty((b, 6, 6))
    P[:] = np.diag(np.square(np.asarray(cfg.p0_std, dtype=float)))
    prev_sing = np.zeros(b, dtype=bool)
    yaw_int, yaw_off, dt_prev, g_prev = np.zeros(b), np.zeros(b), np.zeros(b), np.zeros((b, 3))
    r2 = np.square(np.asarray(cfg.r_std[:m], dtype=float))
    q = np.asarray(cfg.q_psd, dtype=float)
    lim = float(np.arccos(SINGULAR_COS))       # as angle_measurements: cos(pitch) >= SINGULAR_COS
    cos_lim = float(np.cos(lim))
    zi = inputs.zi.copy()
    # the kernel writes a block of samples run-last (contiguous in its run loop); each block
    # is then copied into the batch-first outputs in one transposing copy
    kb = inputs.block
    tails = {"x": (6,), "P": (6, 6), "std": (6,), "y": (m,), "S": (m, m), "sing": ()}
    buf = {key: np.empty((kb,) + tail + (b,), dtype=outputs[key].dtype) if key in outputs
           else np.empty((0,) + tail + (1,), dtype=np.bool_ if key == "sing" else float)
           for key, tail in tails.items()}
    shapes = {"sq": (b, 6), "nees": (b,), "att": (b,), "nis": (b,), "nees_t": (n,), "att_t": (n,), "nis_t": (n,),
              "n_sing": (b,)}                  # the running metrics; empty (first axis 0) without truth
    sums = {key: np.zeros(shape if truth is not None else (0,) + shape[1:],
                          dtype=np.int64 if key == "n_sing" else float) for key, shape in shapes.items()}
    if truth is not None:
        truth_buf = np.empty((inputs.block, 6, b))
    no_truth, no_mag = np.empty((0, 6, 1)), np.empty((0, 3, 1))   # "not given", with the kernel's types
    scale = np.empty((0, 0)) if scale is None else scale
    for s0, g, d, acc, mg in inputs:
        k = g.shape[0]
        tr = no_truth
        if truth is not None:                     # the truth, run-last, a block at a time
            tr = truth_buf[:k]
            np.stack([x[s0:s0 + k] for x in truth[0]], axis=-1, out=tr[:, :3])
            np.stack([x[s0:s0 + k] for x in truth[1]], axis=-1, out=tr[:, 3:])
        kernel.run_block(s0, n, g, d.reshape(k, -1), acc, no_mag if mg is None else mg, inputs.group, inputs.sos, zi,
                         cos_lim, lim, m, inputs.yaw_mode, scale, tr, X, P, prev_sing, yaw_int, yaw_off, g_prev,
                         dt_prev, r2, q, float(cfg.mag_declination), paper, buf["x"], buf["P"], buf["std"],
                         buf["y"], buf["S"], buf["sing"], sums["sq"], sums["nees"], sums["att"], sums["nis"],
                         sums["nees_t"], sums["att_t"], sums["nis_t"], sums["n_sing"])
        for key, array in outputs.items():
            array[:, s0:s0 + k] = np.moveaxis(buf[key][:k], -1, 0)
    return {"X": X, "P": P, **sums}


def _warn_batch(sing: np.ndarray, t, what: str) -> None:
    runs = np.flatnonzero(sing.any(axis=1))
    if runs.size:
        _warn_singular(sing[runs[0]], t, what=f"{what}: {runs.size} of {sing.shape[0]} runs, first run "
                       f"{int(runs[0])}", stacklevel=4)


def run_ekf_batch(imus: Sequence[ImuData], config: EkfConfig | None = None, store: str = "full",
                  name: str = "ekf", jacobian=None) -> Estimate:
    """Run the EKF on B records of equal length at once.

    Parameters
    ----------
    imus : sequence of ImuData, length B
        Records with the same number of samples N (their times may differ).
    config : EkfConfig, optional
        One configuration for all runs; default :func:`shipekf.filters.ekf_rules.default_config` of the
        first record, as :func:`shipekf.run_ekf` does.
    store : {"full", "std", "none"}
        Keep P (B, N, 6, 6), only its diagonal's square roots (B, N, 6), or no covariance.
        Innovations and their covariances are kept unless ``"none"``.
    name : str
        Label of the estimate.
    jacobian : callable, optional
        :func:`shipekf.filters.kinematics.jacobian` (the default, corrected) or
        :func:`shipekf.filters.kinematics.paper_jacobian` (the matrix as printed, for the
        comparison of chapter 4); no other callable (the Jacobian is compiled in).

    Returns
    -------
    Estimate
        With a leading batch axis: ``euler`` (B, N, 3), ``gyro_bias`` (B, N, 3), ...,
        ``singular`` (B, N); agrees with :func:`shipekf.run_ekf` run by run to rounding error.
    """
    check_choice("store", store, STORE)
    est, sing, t = _run(imus, config, store, name, "run_ekf_batch", jacobian)
    if sing.any():
        _warn_batch(sing, t, "run_ekf_batch")
    return est


def run_one(imu: ImuData, config: EkfConfig | None = None, name: str = "ekf", jacobian=None,
            store: str = "full") -> Estimate:
    """One record through the compiled engine (``run_ekf(imu, config, engine="compiled")``):
    :func:`shipekf.run_ekf_batch` with B = 1, the batch axis dropped; P kept (``store="full"``)
    or only its standard deviations (``"std"``); a singular band is reported as ``run_ekf``."""
    check_choice("store", store, ("full", "std"))
    est, sing, t = _run([imu], config, store, name, "run_ekf", jacobian)
    if sing.any():
        _warn_singular(sing[0], t, stacklevel=4)
    return Estimate(t=est.t, euler=est.euler[0], gyro_bias=est.gyro_bias[0],
                    P=None if est.P is None else est.P[0], std_=None if est.std_ is None else est.std_[0],
                    innovation=est.innovation[0], innovation_cov=est.innovation_cov[0], name=name,
                    singular=sing[0])


def _run(imus, config, store, name, what, jacobian=None):
    imus, n, cfg, inputs, scale = _prepare(imus, config, store)
    b, m = len(imus), inputs.m
    outputs = {"x": np.empty((b, n, 6)), "sing": np.empty((b, n), dtype=bool)}
    if store == "full":
        outputs["P"] = np.empty((b, n, 6, 6))
    if store == "std":
        outputs["std"] = np.empty((b, n, 6))
    if store != "none":
        outputs["y"], outputs["S"] = np.empty((b, n, m)), np.empty((b, n, m, m))
    _drive(cfg, inputs, scale, outputs, jacobian=jacobian)
    xs, sing = outputs["x"], outputs["sing"]
    P, sd, ys, Ss = (outputs.get(k) for k in ("P", "std", "y", "S"))
    bad = ~np.isfinite(xs).all(axis=(0, 2))
    if P is not None:
        bad |= ~np.isfinite(P).all(axis=(0, 2, 3))
    if bad.any():
        raise ValueError(f"{what}: the filter state became non-finite at sample {int(np.flatnonzero(bad)[0])}")
    return (Estimate(t=imus[0].t, euler=xs[..., :3], gyro_bias=xs[..., 3:], P=P, std_=sd, innovation=ys,
                     innovation_cov=Ss, name=name, singular=sing), sing, imus[0].t)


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
    r = _drive(cfg, inputs, scale, {}, truth=(te, tb))
    rms = np.sqrt(r["sq"] / n)
    if not (np.isfinite(rms).all() and np.isfinite(r["P"]).all()):
        raise ValueError("ekf_batch_metrics: the filter state became non-finite")
    n_sing = r["n_sing"]
    if n_sing.any():
        warnings.warn(f"ekf_batch_metrics: pitch near +-90 deg (Euler-angle singularity) in "
                      f"{int((n_sing > 0).sum())} of {b} runs ({int(n_sing.sum())} samples); see "
                      "BatchMetrics.n_singular", UserWarning, stacklevel=2)
    return BatchMetrics(rmse=rms[:, :3], bias_rmse=rms[:, 3:], nees=r["nees"] / n, nees_att=r["att"] / n,
                        nis=r["nis"] / (n - 1), nees_sum_t=r["nees_t"], nees_att_sum_t=r["att_t"],
                        nis_sum_t=r["nis_t"], final_std=np.sqrt(np.diagonal(r["P"], axis1=1, axis2=2)),
                        m=inputs.m, n_singular=n_sing)


def run_ekf_records(imus, config=None, name: str = "ekf") -> list:
    """:func:`shipekf.run_ekf` on several records of different lengths, batched.

    The records are padded to the longest by repeating their last sample (the filter is
    causal, so the padding cannot change the samples before it), run together with
    :func:`shipekf.run_ekf_batch` (``store="std"``), and cut back.  Each result equals
    ``run_ekf(imu, config)`` to rounding error; ``config`` defaults to
    :func:`shipekf.filters.ekf_rules.default_config` of the first record, so give records of one rate.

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
