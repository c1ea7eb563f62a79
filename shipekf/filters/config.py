r"""Filter settings: `EkfConfig`, `CfConfig`, and the paper's P0 and Q converted to SI.

The paper states P0 and Q in degrees (Section 3):

.. math:: P_0 &= \operatorname{diag}(5^2, 5^2, 10^2, 1^2, 1^2, 1^2)\ \mathrm{deg^2,\ (deg/s)^2},\\
          Q &= T_s \operatorname{diag}(0.05^2, 0.05^2, 0.5^2, \sigma_b^2, \sigma_b^2, \sigma_b^2).

We read Q as ``T_s`` times a continuous-time intensity ``q`` (deg^2/s for the angles,
(deg/s)^2/s for the biases), so each step uses ``Q_k = q * dt_k`` with its own ``dt_k``, and
take :math:`\sigma_b` to be the sensor's bias random-walk intensity
(:attr:`shipekf.SensorSpec.gyro_bias_walk`).  The conversion from degrees happens here
and nowhere else.

R is not given in the paper; the defaults of :class:`EkfConfig` are the values that
:mod:`shipekf.study.noise_model` derives for the paper scenario.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

from shipekf.core.validate import check_choice, check_range, check_vector
from shipekf.sensors.datasheet import si

DEG = math.pi / 180.0

PAPER_P0_STD_DEG = (5.0, 5.0, 10.0, 1.0, 1.0, 1.0)
"""Paper's P0 standard deviations of roll, pitch, yaw (deg) and of the biases (deg/s)."""
PAPER_Q_STD_DEG = (0.05, 0.05, 0.5)
"""Paper's Q angle intensities' square roots (deg/sqrt(s)); the bias entries are sigma_b."""
PAPER_LOWPASS_HZ = 5.0
PAPER_LOWPASS_ORDER = 4

YAW_SOURCES = ("gyro-integrated", "none", "magnetometer")

MTI600_GYRO_BIAS_WALK = si("gyro_bias_stability") / math.sqrt(3600.0)
"""sigma_b of the paper's Q, the MTi-600 bias random walk K_g = B / sqrt(3600 s) (rad/s/sqrt(s)),
the same as ``SensorSpec().gyro_bias_walk``."""
PAPER_ACCEL_R_STD_DEG = (3.44, 2.15)
"""Roll and pitch measurement std (deg), :func:`shipekf.study.noise_model.accel_angle_r_std` of the
paper scenario, rounded."""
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
        filter's predicted roll and pitch (:mod:`shipekf.sensors.magnetometer`; needs ``ImuData.mag``).
        ``r_std[2]`` is then its standard deviation
        (:func:`shipekf.study.noise_model.ekf_config_for` derives it from the magnetometer noise).
    mag_declination : float
        Local declination (rad), in [-pi, pi], subtracted from the magnetometer yaw; default 0.
    adaptive_r : float
        Gain c >= 0 (at most 1e8) of the adaptive accelerometer noise (not in the paper; 0, the
        default, turns it off): the roll and pitch variances of step k are multiplied by
        :math:`1 + c\\,s_k`, with :math:`s_k` the squared relative departure
        :math:`((|\\mathbf f_k| - g)/g)^2` of the low-passed specific force the angles are taken
        from, smoothed over ``adaptive_r_tau`` (:func:`shipekf.filters.ekf_rules.adaptive_r_scale`).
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
        accelerometer below.  Default 1.0 s, tuned with :func:`shipekf.study.tuning.tune_cf_tau`
        on the paper scenario: the time constant that minimises the mean (over seeds
        1000-1019, not the comparison seeds 0-19) of roll + pitch RMSE.  The chapter *EKF,
        complementary filter and accelerometer* (notebooks/06-comparison) runs that tuning
        and reports the tuned value and its RMSE.  It is short because the filter does not
        estimate the gyro bias: a turn-on bias b costs about b tau (the same chapter tunes
        tau again without a turn-on bias).
    lowpass_hz : float
        Cut-off of the accelerometer low-pass (Hz), as in `EkfConfig` (the same measurements
        feed both filters).
    lowpass_order : int
        Its order, as in `EkfConfig`.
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


