"""`run_mekf`: the MEKF over a record, each model through the one kernel, and the hull switch."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from shipekf.core.conventions import quat_from_euler
from shipekf.filters.mekf.config import MekfConfig
from shipekf.filters.mekf.estimate import MekfEstimate, euler_covariance
from shipekf.filters.mekf.kernel import PAR, run_kernel
from shipekf.filters.mekf.rotations import euler_rows
from shipekf.filters.mekf.switch import HullTest, hull_test, settle_index, tilt_agreement
from shipekf.sensors.imu_data import ImuData
from shipekf.sensors.magnetometer import tilt_compensated_yaw

__all__ = ["run_mekf", "hull_test_of"]


def run_mekf(imu: ImuData, config: MekfConfig | None = None, name: str = "mekf") -> MekfEstimate:
    """Run the multiplicative (error-state) quaternion EKF over a record.

    With ``config.model = "auto"`` (the default) the output is the general model's until the
    end of the design's hull window and, when the hull test (:mod:`shipekf.filters.mekf.switch`)
    passes on that window, the hull model's (run from the first sample) from the first sample
    after it before which the two models' tilts have agreed for the design's settle time; else
    still the general model's.  At the switch the estimate steps from one model's to the
    other's, by no more than their agreement allows.  The general model then runs over the
    window, and over twice as many samples each time the two have not yet agreed, up to the
    whole record.  ``"general"`` and ``"hull"`` run that model throughout.

    Each output uses samples up to its own time, but for three start values: the magnetometer's
    reference field is the median over the design's first ``mag_reference_s`` seconds, the
    update rate is capped at the record's median sample rate, and the resonators' stability
    bound uses the record's mean sample interval.

    Parameters
    ----------
    imu : ImuData
        Times (s, strictly increasing, need not be uniform), gyro (rad/s), accelerometer
        (m/s^2) and, optionally, magnetometer samples (any unit).
    config : MekfConfig, optional
        Default ``MekfConfig()``: the MTi-600 datasheet figures, no lever arm, the hull switch.
    name : str
        Label of the returned estimate.

    Returns
    -------
    MekfEstimate
        ``euler`` (N, 3) rad (ZYX, from ``quat``), ``quat`` (N, 4), ``gyro_bias`` (N, 3) rad/s,
        ``P`` (N, 6, 6) the covariance of the Euler angles and biases and ``std`` (N, 6) their
        standard deviations, ``error_cov`` (N, 6, 6) the filter's error-state covariance,
        ``velocity`` (N, 3) m/s, ``displacement`` (N, 3) m from the hull model (else None),
        ``mag_used`` (N,) bool with a magnetometer (else None) and ``rest`` (N,) bool.  The
        innovation fields hold the zero-mean innovations (m/s in the general model, m in the
        hull model) and their covariances where that update ran (NaN elsewhere, and before
        ``switch_index``).  ``profile``, ``switch_index`` and ``hull_test`` say which model
        the output is.

    Raises
    ------
    ValueError
        For an input that is not an ``ImuData`` or a config that is not a ``MekfConfig``
        (``ImuData`` itself rejects non-finite samples, wrong shapes and non-increasing
        times), or a state that became non-finite.
    """
    cfg = _checked(imu, config)
    est = _switched(imu, cfg, name) if cfg.model == "auto" else _run_model(imu, cfg, cfg.model, name)
    return replace(est, P=euler_covariance(est.quat, est.error_cov))


def hull_test_of(imu: ImuData, config: MekfConfig | None = None) -> HullTest | None:
    """What the hull switch of :func:`shipekf.run_mekf` reads on ``imu`` with ``config`` (default
    ``MekfConfig()``), without running the rest of the record: the general model over the
    design's hull window and :func:`shipekf.filters.mekf.switch.hull_test` on it; None for a
    record no longer than the window.  ``config.model`` is not consulted."""
    head = _head(imu, _checked(imu, config), "mekf")
    return None if head is None else head[2]


def _checked(imu, config) -> MekfConfig:
    """The config (default ``MekfConfig()``), after the types of both arguments are checked."""
    if not isinstance(imu, ImuData):
        raise ValueError(f"imu must be an ImuData, got {type(imu).__name__}")
    cfg = MekfConfig() if config is None else config
    if not isinstance(cfg, MekfConfig):
        raise ValueError(f"config must be a MekfConfig, got {type(cfg).__name__}")
    return cfg


def _switched(imu: ImuData, cfg: MekfConfig, name: str) -> MekfEstimate:
    """``model="auto"``: the hull switch (:func:`shipekf.run_mekf`)."""
    d = cfg.design
    head = _head(imu, cfg, name)
    if head is None:
        return _run_model(imu, cfg, "general", name)
    n_w, est, test, start = head
    if not test.hull:
        return replace(_run_model(imu, cfg, "general", name, start=start), hull_test=test)
    hull = _run_model(imu, cfg, "hull", name, start=start)
    if d.hull_settle is None:
        return _splice(est, hull, n_w, test)
    n = len(imu)
    while True:                                   # the general model over twice the samples each time
        n_h = len(est)
        agree = tilt_agreement(hull.quat[:n_h], est.quat, hull.error_cov[:n_h, :2, :2])
        k = settle_index(agree, imu.t[:n_h], n_w, d.hull_settle, d.hull_settle_level)
        if k is not None and k < n:
            return _splice(est, hull, k, test)
        if n_h == n:
            return replace(est, hull_test=test)   # never settled: the general model throughout
        n_h = min(n, 2 * n_h)
        est = _run_model(imu if n_h == n else imu.slice(0, n_h), cfg, "general", name, start=start)


def _head(imu: ImuData, cfg: MekfConfig, name: str):
    """(n_w, the general model's estimate over the first n_w samples, its hull test, the
    record's start values that run took: :func:`_run_model`'s ``start``), or None when the
    record is no longer than the design's hull window."""
    d = cfg.design
    if imu.t[-1] - imu.t[0] <= d.hull_window:
        return None
    n_w = int(np.searchsorted(imu.t, imu.t[0] + d.hull_window))
    if n_w < 2:
        raise ValueError(f"mekf.design.hull_window = {d.hull_window!r} s holds {n_w} sample of this record "
                         f"(t[1] - t[0] = {imu.t[1] - imu.t[0]:g} s); it needs at least 2")
    start = (*_initial_attitude(imu, cfg), imu.fs)
    est = _run_model(imu.slice(0, n_w), cfg, "general", name, start=start)
    return n_w, est, hull_test(imu.gyro[:n_w], est.quat, est.rest, d.hull_rate_limit, d.hull_tilt_limit), start


def _splice(head: MekfEstimate, hull: MekfEstimate, n_w: int, test: HullTest) -> MekfEstimate:
    """The general model's estimate (``head``, at least ``n_w`` samples) before sample ``n_w``
    and the hull model's from it on; the fields only one model has (the displacement, the
    innovations, whose units differ) are the hull model's from ``n_w`` on and NaN before.
    Written into ``hull``'s own arrays, which nothing else holds, so that a long record's
    covariances are not copied again."""
    for field in ("euler", "gyro_bias", "error_cov", "quat", "velocity", "rest", "mag_used"):
        part = getattr(hull, field)
        if part is not None:
            part[:n_w] = getattr(head, field)[:n_w]
    for field in ("innovation", "innovation_cov", "displacement"):
        getattr(hull, field)[:n_w] = np.nan
    return replace(hull, profile="hull", switch_index=n_w, hull_test=test)


def _initial_attitude(imu: ImuData, cfg: MekfConfig):
    """Quaternion from the first accelerometer sample (and magnetometer heading), and the
    reference field magnitude."""
    f = imu.accel[0]
    roll = math.atan2(f[1], f[2])
    pitch = math.atan2(-f[0], math.hypot(f[1], f[2]))
    yaw, m_ref = 0.0, 1.0
    if imu.mag is not None:
        yaw = float(tilt_compensated_yaw(imu.mag[0], roll, pitch, cfg.mag_declination))
        n_ref = int(np.searchsorted(imu.t, imu.t[0] + cfg.design.mag_reference_s)) + 1
        m_ref = float(np.median(np.linalg.norm(imu.mag[:n_ref], axis=1)))
        if not m_ref > 0.0:
            raise ValueError("imu.mag is zero over the reference seconds; no heading can be taken from it")
    return quat_from_euler(np.array([roll, pitch, yaw])), m_ref


def _kernel_inputs(cfg: MekfConfig, model: str, fs: float, m_ref: float):
    """``P0``, ``q_white``, ``par`` and ``rest_par`` of :func:`shipekf.filters.mekf.kernel.run_kernel`
    for ``model`` ("general" or "hull") at the sample rate ``fs`` (Hz)."""
    d = cfg.design
    hull = model == "hull"
    extra_p0 = np.zeros(0)
    if hull:                                      # displacement; x, u per horizontal axis at the start period
        extra_p0 = np.r_[np.full(3, d.displacement_std**2),
                         np.tile([1.0, (2.0 * math.pi / d.period_start) ** 2], 2) * d.displacement_std**2]
    P0 = np.diag(np.r_[d.tilt_std**2, d.tilt_std**2, d.yaw_std**2, np.full(3, cfg.gyro_bias_std**2),
                       np.full(3, d.initial_velocity_std**2), extra_p0])
    q_white = np.r_[np.full(3, cfg.gyro_noise_density**2), np.full(3, cfg.gyro_bias_walk**2),
                    np.full(3, cfg.accel_noise_density**2), np.zeros(extra_p0.size)]
    rate = min(d.velocity_rate, fs)
    level_std = d.displacement_std if hull else d.velocity_std
    values = {
        "leak": d.velocity_leak, "rv": 2.0 * level_std**2 * d.velocity_time * rate, "vel_dt": 1.0 / rate,
        "mag_var": cfg.mag_std**2, "decl": cfg.mag_declination, "mag_tol": d.mag_norm_tol, "m_ref": m_ref,
        "mag_tilt_var": d.mag_tilt_std**2, "mag_gate": d.mag_gate, "adapt": float(d.velocity_adapt),
        "gain": d.displacement_gain if hull else cfg.velocity_gain, "adapt_time": d.adapt_time,
        "ms0": level_std**2, "prior_n": d.adapt_prior_s * rate, "scale_q": cfg.gyro_scale_noise**2,
        "knee": d.hull_gyro_scale_knee if hull else 0.0, "leak_p": d.displacement_leak, "zeta": d.wave_damping,
        "res_gain": cfg.wave_residual_gain, "tau_hp": d.stat_highpass,
        "upright": float(d.hull_bias_columns == "upright"), "tp0": d.period_start, "tp_min": d.period_min,
        "tp_max": d.period_max}
    par = np.array([values[k] for k in PAR])
    rest_par = np.array([float(d.rest_detect), d.rest_filter_tau, d.rest_gyro_th, d.rest_accel_th, d.rest_time,
                         d.zupt_std**2, cfg.gyro_noise_density**2 * rate])
    return P0, q_white, par, rest_par


def _run_model(imu: ImuData, cfg: MekfConfig, model: str, name: str, start=None) -> MekfEstimate:
    """One model ("general" or "hull") over the whole of ``imu``; ``start`` = (q0, the
    reference field, the sample rate) of a longer record ``imu`` begins, so that a run over its
    first samples is that record's run over them.  ``P`` is left None (:func:`shipekf.run_mekf` maps
    the error covariance once, at the end)."""
    q0, m_ref = _initial_attitude(imu, cfg) if start is None else start[:2]
    fs = imu.fs if start is None else start[2]
    use_mag = imu.mag is not None
    P0, q_white, par, rest_par = _kernel_inputs(cfg, model, fs, m_ref)
    mag = imu.mag if use_mag else np.zeros((1, 3))
    c = np.ascontiguousarray
    qs, bs, vs, ps, Ps, ys, Ss, used, rests = run_kernel(
        c(imu.t), c(imu.gyro), c(imu.accel), c(mag), use_mag, np.asarray(cfg.lever_arm, dtype=float), q0, P0,
        q_white, par, rest_par)
    # a NaN never leaves the state again (every step multiplies it in), so the last sample
    # tells; the full scan runs only to name the first bad sample
    if not (np.isfinite(qs[-1]).all() and np.isfinite(Ps[-1]).all()):
        bad = ~(np.isfinite(qs).all(axis=1) & np.isfinite(Ps).all(axis=(1, 2)))
        raise ValueError(f"run_mekf: the filter state became non-finite at sample {int(np.flatnonzero(bad)[0])}")
    return MekfEstimate(t=imu.t, euler=euler_rows(qs), gyro_bias=bs, error_cov=Ps, innovation=ys,
                        innovation_cov=Ss, name=name, quat=qs, velocity=vs,
                        displacement=ps[:, :3] if model == "hull" else None,
                        mag_used=used if use_mag else None, rest=rests, profile=model)
