r"""The measurement noise R the paper does not give, modelled from the scenario (an oracle).

These functions read the scenario's *true* sea and ship (:func:`angle_rate_spectrum`), which no
filter on a real ship knows; the book uses them to reproduce the paper, and says so.

*Accelerometer roll and pitch.*  In the paper's gravity-only accelerometer model the angle
error has three parts (roll shown; pitch alike):

* white noise: :math:`\delta\phi \approx \delta f_y/g`, so after the low-pass
  :math:`\sigma_n^2 = (N_a/g)^2 \int_{-f_s/2}^{f_s/2}|H(f)|^2 df` (0.011 deg for
  60 ug/sqrt(Hz), 5 Hz, 4th order);
* the constant bias :math:`b_a/g` (0.0009 deg for 15 ug; negligible, and a constant
  cannot be averaged away, so it is left out of R);
* the low-pass lag, :math:`e(t) \approx \tau_g\dot\phi(t)` with the DC group delay
  :math:`\tau_g` (0.080 s): :math:`\sigma_{lag} = \tau_g\sigma_{\dot\phi}` (0.25 deg roll,
  0.16 deg pitch at Beaufort 6), with :math:`\sigma_{\dot\phi}` from the wave spectrum and
  the ship's transfer functions (:func:`angle_rate_spectrum`).

:func:`accel_angle_sigma` is the per-sample error
:math:`\sqrt{\sigma_n^2 + (b_a/g)^2 + \sigma_{lag}^2}` (the chapter *The extended Kalman
filter*, notebooks/05-ekf, computes each part and compares it with the RMSE of simulated
accelerometer angles).  But the lag term is not white: it is the wave-band signal
:math:`\tau_g\dot\phi`, correlated over seconds, whereas the EKF assumes each of the
:math:`f_s` samples per second brings independent information.  Used as R, the per-sample
variance makes the filter over-trust the accelerometer.  We therefore use the *equivalent white* variance:
a stationary error of variance :math:`\sigma^2` and statistical bandwidth
:math:`B_s = (\int S\,df)^2 / \int S^2 df` (one-sided; Bendat & Piersol) carries
:math:`2B_sT` independent values in a time :math:`T`, not :math:`f_sT`, so

.. math:: \sigma_R^2 = \sigma_n^2 + \sigma_{lag}^2\,\frac{f_s}{2B_s},

i.e. white noise of the same spectral level as the lag error in its band
(:func:`accel_angle_r_std`).  At Beaufort 6 (:math:`B_s = 0.13` Hz) this gives
:math:`\sigma_R = 3.4` deg roll and 2.2 deg pitch, the defaults of
:class:`shipekf.EkfConfig`.  This R is derived from the models, not tuned for the lowest
RMSE.  It is used with the paper's Q, whose angle intensity, 0.05 deg/sqrt(s), is 7 times the
gyro's angle random walk of 0.007 deg/sqrt(s), so the filter trusts its prediction less than
the gyro would justify; the chapter *Sea states* (notebooks/07-sea-states) measures what a
tuning for consistency (:mod:`shipekf.study.consistency`) changes.

*Gyro-integrated yaw.*  It is not an independent measurement: it integrates the same raw
gyro the prediction uses, so its error is the integrated bias, :math:`b_r t`.  Nothing in
the sensor sets its R; we take :math:`\sigma_\psi` = 1 deg, the MTi-600's dynamic heading
accuracy figure.  With the paper's large yaw Q (0.5 deg/sqrt(s)) the yaw estimate follows
this measurement closely whatever R is, and its drift is not corrected.
"""
from __future__ import annotations

import math

import numpy as np

from shipekf.core.conventions import G
from shipekf.filters.config import DEG, YAW_R_STD_DEG, EkfConfig

MIN_R_STD = 1e-6
"""Floor of a derived R standard deviation (rad), for noise-free sensors on a still ship."""


def angle_rate_spectrum(sea, ship, fs: float, n_freq: int = 40001, bins_per_fp: int = 100):
    """One-sided spectra of the roll, pitch and yaw rates of a ship in a sea.

    Each wave component of frequency f gives an Euler-angle rate of amplitude
    :math:`2\\pi f_e |H(f)| A` at the encounter frequency :math:`f_e`, so the rate variance
    per component is :math:`(2\\pi f_e)^2|H(f)|^2 S(f)\\,df`.  These are summed into bins of
    :math:`|f_e|` (so folded following-sea frequencies add up) of width ``fp/bins_per_fp``.

    Parameters
    ----------
    sea : SeaState
    ship : ShipResponse
    fs : float
        Sampling rate (Hz); components above fs/2 are left out, as in the simulation.
    n_freq, bins_per_fp : int
        Wave-frequency grid size (0.2 fp to 40 fp) and bins per fp of the output.

    Returns
    -------
    f : ndarray, shape (F,)
        Bin centres (Hz).
    S : ndarray, shape (3, F)
        Rate spectra ((rad/s)^2/Hz); ``S.sum(axis=1) * (f[1] - f[0])`` are the variances.
    """
    from shipekf.sea import ship as shipmod
    from shipekf.sea import waves

    fp = sea.fp
    f = np.linspace(0.2 * fp, min(40.0 * fp, fs / 2.0), n_freq)
    df = f[1] - f[0]
    H = shipmod.transfer(ship, f)[:3]
    fe = np.abs(shipmod.encounter_frequency(f, ship.speed, ship.heading_deg))
    var = np.abs(H) ** 2 * (2.0 * np.pi * fe) ** 2 * waves.spectrum(sea, f) * df
    width = fp / bins_per_fp
    idx = np.floor(fe / width).astype(int)
    keep = fe < fs / 2.0
    nb = idx[keep].max() + 1
    S = np.stack([np.bincount(idx[keep], weights=v[keep], minlength=nb) for v in var]) / width
    return (np.arange(nb) + 0.5) * width, S


def statistical_bandwidth(f, S) -> np.ndarray:
    """Statistical bandwidth :math:`B_s = (\\int S df)^2 / \\int S^2 df` (Hz) of uniformly
    spaced one-sided spectra ``S`` (shape (..., F)) at frequencies ``f`` (shape (F,))."""
    df = f[1] - f[0]
    S = np.asarray(S, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        return (S.sum(axis=-1) * df) ** 2 / ((S**2).sum(axis=-1) * df)


def _accel_angle_parts(scenario):
    """(sigma_n, sigma_bias, sigma_lag (2,), B_s (2,)) of the accelerometer angles, rad and Hz."""
    from scipy import signal

    from shipekf.filters.measurements import butter_sos, lowpass_delay

    fs, sensor, ekf = scenario.fs, scenario.sensor, scenario.ekf
    if ekf.lowpass_hz > 0.0:
        sos = butter_sos(fs, ekf.lowpass_hz, ekf.lowpass_order)
        _, h = signal.sosfreqz(sos, worN=16384, fs=fs)
        gain2 = np.mean(np.abs(h) ** 2)  # (1/pi) int_0^pi |H|^2 dw, the variance gain
    else:
        gain2 = 1.0
    sigma_n = sensor.accel_noise_density / G * math.sqrt(fs * gain2)
    sigma_b = sensor.accel_bias / G
    tau_g = lowpass_delay(fs, ekf.lowpass_hz, ekf.lowpass_order)
    f, S = angle_rate_spectrum(scenario.sea, scenario.ship, fs)
    rate_rms = np.sqrt(S[:2].sum(axis=1) * (f[1] - f[0]))
    return sigma_n, sigma_b, tau_g * rate_rms, statistical_bandwidth(f, S[:2])


def accel_angle_sigma(scenario) -> np.ndarray:
    """Per-sample RMS error of the low-passed accelerometer roll and pitch (rad), shape (2,).

    :math:`\\sqrt{\\sigma_n^2 + (b_a/g)^2 + (\\tau_g\\sigma_{\\dot\\phi})^2}` (module
    docstring), for ``scenario``'s sea, ship, sensor, rate and ``ekf`` low-pass.  Valid for
    ``sensor.accel_model == "gravity"``; the rigid-body model adds acceleration errors not
    counted here.
    """
    sigma_n, sigma_b, lag, _ = _accel_angle_parts(scenario)
    return np.sqrt(sigma_n**2 + sigma_b**2 + lag**2)


def accel_angle_r_std(scenario) -> np.ndarray:
    """Equivalent-white measurement std of accelerometer roll and pitch (rad), shape (2,).

    :math:`\\sqrt{\\sigma_n^2 + \\sigma_{lag}^2 f_s / (2 B_s)}` (module docstring).
    """
    sigma_n, _, lag, bs = _accel_angle_parts(scenario)
    with np.errstate(invalid="ignore", divide="ignore"):
        lag_term = np.where(lag > 0.0, lag**2 * scenario.fs / (2.0 * bs), 0.0)  # no motion: no lag error
    return np.maximum(np.sqrt(sigma_n**2 + lag_term), MIN_R_STD)


def ekf_config_for(scenario) -> EkfConfig:
    """``scenario.ekf`` with R from :func:`accel_angle_r_std` of the scenario and the 1 deg yaw.

    With ``ekf.yaw_source == "magnetometer"`` and a simulated magnetometer
    (``sensor.mag_model == "earth"``) the yaw entry is instead
    :func:`shipekf.sensors.magnetometer.mag_yaw_r_std` of the sensor, and the filter is given the
    sensor's declination.
    """
    r = accel_angle_r_std(scenario)
    cfg, yaw_std = scenario.ekf, YAW_R_STD_DEG * DEG
    if cfg.yaw_source == "magnetometer" and scenario.sensor.mag_model == "earth":
        from shipekf.sensors.magnetometer import mag_yaw_r_std

        yaw_std = max(mag_yaw_r_std(scenario.sensor), MIN_R_STD)
        cfg = cfg.replace(mag_declination=scenario.sensor.mag_declination)
    return cfg.replace(r_std=(float(r[0]), float(r[1]), yaw_std))
