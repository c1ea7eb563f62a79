r"""Filter settings: `EkfConfig`, `CfConfig`, and the paper's tuning converted to SI.

The paper states P0 and Q in degrees (Section 3):

.. math:: P_0 = \operatorname{diag}(5^2, 5^2, 10^2, 1^2, 1^2, 1^2)\ \mathrm{deg^2,\ (deg/s)^2},\qquad
          Q = T_s \operatorname{diag}(0.05^2, 0.05^2, 0.5^2, \sigma_b^2, \sigma_b^2, \sigma_b^2).

We read Q as ``T_s`` times a continuous-time intensity ``q`` (deg^2/s for the angles,
(deg/s)^2/s for the biases), so each step uses ``Q_k = q * dt_k`` with its own ``dt_k``, and
take :math:`\sigma_b` to be the sensor's bias random-walk intensity
(:attr:`shipekf.sensor.SensorSpec.gyro_bias_walk`).  The conversion from degrees happens here
and nowhere else.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

from ._validate import check_choice, check_range, check_vector

DEG = math.pi / 180.0

PAPER_P0_STD_DEG = (5.0, 5.0, 10.0, 1.0, 1.0, 1.0)
"""Paper's P0 standard deviations: roll, pitch, yaw (deg), biases (deg/s)."""
PAPER_Q_STD_DEG = (0.05, 0.05, 0.5)
"""Paper's Q angle intensities' square roots (deg/sqrt(s)); the bias entries are sigma_b."""
PAPER_LOWPASS_HZ = 5.0
PAPER_LOWPASS_ORDER = 4

YAW_SOURCES = ("gyro-integrated", "none")


@dataclass(frozen=True)
class EkfConfig:
    """Settings of the attitude EKF (SI units, radians).

    Parameters
    ----------
    p0_std : 6 floats
        Initial standard deviations of [roll, pitch, yaw] (rad) and [b_p, b_q, b_r] (rad/s), > 0.
    q_psd : 6 floats
        Process-noise intensities: angles rad^2/s, biases (rad/s)^2/s; Q_k = diag(q_psd) dt_k.
    r_std : 3 floats
        Measurement standard deviations of roll, pitch (accelerometer) and yaw (rad), > 0.
    lowpass_hz : float
        Cut-off of the causal Butterworth low-pass on the accelerometer (Hz); 0 disables it.
    lowpass_order : int
        Its order, 1-8.
    yaw_source : {"gyro-integrated", "none"}
        The paper's gyro-integrated yaw "measurement", or no yaw measurement at all.
    """

    p0_std: tuple = tuple(v * DEG for v in PAPER_P0_STD_DEG)
    q_psd: tuple = ((0.05 * DEG) ** 2, (0.05 * DEG) ** 2, (0.5 * DEG) ** 2, 0.0, 0.0, 0.0)
    r_std: tuple = (0.5 * DEG, 0.5 * DEG, 1.0 * DEG)
    lowpass_hz: float = PAPER_LOWPASS_HZ
    lowpass_order: int = PAPER_LOWPASS_ORDER
    yaw_source: str = "gyro-integrated"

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
        accelerometer below.
    lowpass_hz, lowpass_order : float, int
        The accelerometer low-pass, as in `EkfConfig` (the same measurements feed both filters).
    """

    tau: float = 5.0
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
