r"""Filter settings: `EkfConfig`, `CfConfig`, and the paper's tuning converted to SI.

The paper states P0 and Q in degrees (Section 3):

.. math:: P_0 = \operatorname{diag}(5^2, 5^2, 10^2, 1^2, 1^2, 1^2)\ \mathrm{deg^2,\ (deg/s)^2},\qquad
          Q = T_s \operatorname{diag}(0.05^2, 0.05^2, 0.5^2, \sigma_b^2, \sigma_b^2, \sigma_b^2).

We read Q as ``T_s`` times a continuous-time intensity ``q`` (deg^2/s for the angles,
(deg/s)^2/s for the biases), so each step uses ``Q_k = q * dt_k`` with its own ``dt_k``, and
take :math:`\sigma_b` to be the sensor's bias random-walk intensity
(:attr:`shipekf.sensor.SensorSpec.gyro_bias_walk`).  The conversion from degrees happens here
and nowhere else.

Measurement noise R (not given in the paper)
--------------------------------------------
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
:math:`\sqrt{\sigma_n^2 + (b_a/g)^2 + \sigma_{lag}^2}`; the simulated accelerometer
angles show exactly this RMSE.  But the lag term is not white: it is the wave-band signal
:math:`\tau_g\dot\phi`, correlated over seconds, whereas the EKF assumes each of the
:math:`f_s` samples per second brings independent information.  Used as R, the per-sample
variance makes the filter over-trust the accelerometer (its roll RMSE is then no better
than a tuned complementary filter's).  We therefore use the *equivalent white* variance:
a stationary error of variance :math:`\sigma^2` and statistical bandwidth
:math:`B_s = (\int S\,df)^2 / \int S^2 df` (one-sided; Bendat & Piersol) carries
:math:`2B_sT` independent values in a time :math:`T`, not :math:`f_sT`, so

.. math:: \sigma_R^2 = \sigma_n^2 + \sigma_{lag}^2\,\frac{f_s}{2B_s},

i.e. white noise of the same spectral level as the lag error in its band
(:func:`accel_angle_r_std`).  At Beaufort 6 (:math:`B_s = 0.13` Hz) this gives
:math:`\sigma_R = 3.4` deg roll and 2.2 deg pitch, the defaults below.  (With the paper's
Q, an R grid on seeds 1000-1019 has its flat optimum about 4 times higher still; the derived
value's roll and pitch RMSE are 13-17 % above the optimum's.  The paper's Q angle intensity,
0.05 deg/sqrt(s), is 7 times the gyro's 0.007 deg/sqrt(s), which explains most of the gap.)

*Gyro-integrated yaw.*  It is not an independent measurement: it integrates the same raw
gyro the prediction uses, so its error is the integrated bias, :math:`b_r t`.  Nothing in
the sensor sets its R; we take :math:`\sigma_\psi` = 1 deg, the MTi-600's dynamic heading
accuracy figure.  With the paper's large yaw Q (0.5 deg/sqrt(s)) the yaw estimate follows
this measurement closely whatever R is, and its drift is not corrected.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ._validate import check_choice, check_range, check_vector
from .conventions import G
from .datasheet import si

DEG = math.pi / 180.0

PAPER_P0_STD_DEG = (5.0, 5.0, 10.0, 1.0, 1.0, 1.0)
"""Paper's P0 standard deviations: roll, pitch, yaw (deg), biases (deg/s)."""
PAPER_Q_STD_DEG = (0.05, 0.05, 0.5)
"""Paper's Q angle intensities' square roots (deg/sqrt(s)); the bias entries are sigma_b."""
PAPER_LOWPASS_HZ = 5.0
PAPER_LOWPASS_ORDER = 4

YAW_SOURCES = ("gyro-integrated", "none", "magnetometer")

MTI600_GYRO_BIAS_WALK = si("gyro_bias_stability") / math.sqrt(3600.0)
"""sigma_b of the paper's Q: the MTi-600 bias random walk K_g = B / sqrt(3600 s) (rad/s/sqrt(s)),
the same as ``SensorSpec().gyro_bias_walk``."""
PAPER_ACCEL_R_STD_DEG = (3.44, 2.15)
"""Roll, pitch measurement std (deg): :func:`accel_angle_r_std` of the paper scenario, rounded."""
MIN_R_STD = 1e-6
"""Floor of a derived R standard deviation (rad), for noise-free sensors on a still ship."""
YAW_R_STD_DEG = 1.0
"""Gyro-integrated yaw measurement std (deg); see the module docstring."""


@dataclass(frozen=True)
class EkfConfig:
    """Settings of the attitude EKF (SI units, radians).

    Parameters
    ----------
    p0_std : 6 floats
        Initial standard deviations of [roll, pitch, yaw] (rad) and [b_p, b_q, b_r] (rad/s), > 0.
    q_psd : 6 floats
        Process-noise intensities: angles rad^2/s, biases (rad/s)^2/s; Q_k = diag(q_psd) dt_k.
        Default: the paper's Q with sigma_b of the MTi-600.
    r_std : 3 floats
        Measurement standard deviations of roll, pitch (accelerometer) and yaw (rad), > 0.
        Default: the equivalent-white values of the paper scenario (module docstring).
    lowpass_hz : float
        Cut-off of the causal Butterworth low-pass on the accelerometer (Hz); 0 disables it.
    lowpass_order : int
        Its order, 1-8.
    yaw_source : {"gyro-integrated", "none", "magnetometer"}
        The paper's gyro-integrated yaw "measurement", no yaw measurement at all, or (not in
        the paper) the tilt-compensated magnetometer yaw, computed at each step with the
        filter's predicted roll and pitch (:mod:`shipekf.magnetometer`; needs ``ImuData.mag``).
        ``r_std[2]`` is then its standard deviation (:func:`ekf_config_for` derives it from
        the magnetometer noise).
    mag_declination : float
        Local declination (rad), in [-pi, pi], subtracted from the magnetometer yaw; default 0.
    adaptive_r : float
        Gain c >= 0 (at most 1e8) of the adaptive accelerometer noise (not in the paper; 0, the
        default, turns it off): the roll and pitch variances of step k are multiplied by
        :math:`1 + c\\,s_k`, with :math:`s_k` the squared relative departure
        :math:`((|\\mathbf f_k| - g)/g)^2` of the low-passed specific force the angles are taken
        from, smoothed over ``adaptive_r_tau`` (:func:`shipekf.ekf.adaptive_r_scale`).
    adaptive_r_tau : float
        Time constant (s) of that smoothing, in [0, 1e4]; 0 uses each sample's own departure.
        Default 5 s, about a wave period: sample by sample, the rule down-weights the
        accelerometer at the phase of largest heave acceleration rather than in rough motion
        (the "Beyond the paper" chapter, notebooks/08-real-data, shows that this hurts).
    """

    p0_std: tuple = tuple(v * DEG for v in PAPER_P0_STD_DEG)
    q_psd: tuple = tuple((v * DEG) ** 2 for v in PAPER_Q_STD_DEG) + (MTI600_GYRO_BIAS_WALK**2,) * 3
    r_std: tuple = tuple(v * DEG for v in PAPER_ACCEL_R_STD_DEG + (YAW_R_STD_DEG,))
    lowpass_hz: float = PAPER_LOWPASS_HZ
    lowpass_order: int = PAPER_LOWPASS_ORDER
    yaw_source: str = "gyro-integrated"
    mag_declination: float = 0.0
    adaptive_r: float = 0.0
    adaptive_r_tau: float = 5.0

    def __post_init__(self):
        object.__setattr__(self, "p0_std", check_vector("ekf.p0_std", self.p0_std, 6, 0.0, 10.0, lo_open=True))
        object.__setattr__(self, "q_psd", check_vector("ekf.q_psd", self.q_psd, 6, 0.0, 10.0))
        object.__setattr__(self, "r_std", check_vector("ekf.r_std", self.r_std, 3, 0.0, 10.0, lo_open=True))
        object.__setattr__(self, "lowpass_hz", check_range("ekf.lowpass_hz", self.lowpass_hz, 0.0, 1e4))
        order = check_range("ekf.lowpass_order", self.lowpass_order, 1, 8)
        if order != int(order):
            raise ValueError(f"ekf.lowpass_order = {self.lowpass_order!r} must be an integer in [1, 8]")
        object.__setattr__(self, "lowpass_order", int(order))
        check_choice("ekf.yaw_source", self.yaw_source, YAW_SOURCES)
        object.__setattr__(self, "mag_declination",
                           check_range("ekf.mag_declination", self.mag_declination, -math.pi, math.pi))
        object.__setattr__(self, "adaptive_r", check_range("ekf.adaptive_r", self.adaptive_r, 0.0, 1e8))
        object.__setattr__(self, "adaptive_r_tau", check_range("ekf.adaptive_r_tau", self.adaptive_r_tau, 0.0, 1e4))

    @classmethod
    def paper(cls, gyro_bias_walk: float) -> "EkfConfig":
        """The paper's P0 and Q in SI, with sigma_b = ``gyro_bias_walk`` (rad/s/sqrt(s))."""
        qa = tuple((v * DEG) ** 2 for v in PAPER_Q_STD_DEG)
        return cls(q_psd=qa + (gyro_bias_walk**2,) * 3)

    def replace(self, **changes) -> "EkfConfig":
        return replace(self, **changes)


@dataclass(frozen=True)
class CfConfig:
    """Settings of the complementary filter.

    Parameters
    ----------
    tau : float
        Time constant (s), in (0, 1e4]: the gyro is trusted above 1/(2 pi tau) Hz, the
        accelerometer below.  Default 1.0 s: the minimiser of the mean (over seeds
        1000-1019, not the comparison seeds 0-19) of roll + pitch RMSE on the paper
        scenario, over the grid 0.5-20 s of :func:`shipekf.complementary.tune_cf_tau`
        (0.206 deg roll, 0.146 deg pitch).  It is short because the filter does not estimate
        the gyro bias: a 0.1 deg/s turn-on bias costs b tau; without turn-on bias the
        optimum moves beyond 10 s.
    lowpass_hz, lowpass_order : float, int
        The accelerometer low-pass, as in `EkfConfig` (the same measurements feed both filters).
    """

    tau: float = 1.0
    lowpass_hz: float = PAPER_LOWPASS_HZ
    lowpass_order: int = PAPER_LOWPASS_ORDER

    def __post_init__(self):
        object.__setattr__(self, "tau", check_range("cf.tau", self.tau, 0.0, 1e4, lo_open=True))
        object.__setattr__(self, "lowpass_hz", check_range("cf.lowpass_hz", self.lowpass_hz, 0.0, 1e4))
        order = check_range("cf.lowpass_order", self.lowpass_order, 1, 8)
        if order != int(order):
            raise ValueError(f"cf.lowpass_order = {self.lowpass_order!r} must be an integer in [1, 8]")
        object.__setattr__(self, "lowpass_order", int(order))

    def replace(self, **changes) -> "CfConfig":
        return replace(self, **changes)


# ---------------------------------------------------------------------------- R from the models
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
    from . import ship as shipmod
    from . import waves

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

    from .measurements import butter_sos, lowpass_delay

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
    :func:`shipekf.magnetometer.mag_yaw_r_std` of the sensor, and the filter is given the
    sensor's declination.
    """
    r = accel_angle_r_std(scenario)
    cfg, yaw_std = scenario.ekf, YAW_R_STD_DEG * DEG
    if cfg.yaw_source == "magnetometer" and scenario.sensor.mag_model == "earth":
        from .magnetometer import mag_yaw_r_std

        yaw_std = max(mag_yaw_r_std(scenario.sensor), MIN_R_STD)
        cfg = cfg.replace(mag_declination=scenario.sensor.mag_declination)
    return cfg.replace(r_std=(float(r[0]), float(r[1]), yaw_std))
