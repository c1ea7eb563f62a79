r"""IMU model of the Xsens MTi-600 class.

Gyro (rad/s):

.. math:: \tilde{\boldsymbol\omega}_k = \operatorname{sat}\big(\boldsymbol\omega_k + \mathbf b_k
          + \mathbf n_k\big),\quad \mathbf n_k \sim \mathcal N(0, N_g^2 f_s I),\quad
          \mathbf b_{k+1} = \mathbf b_k + \mathcal N(0, K_g^2 \Delta t\, I),

with noise density :math:`N_g` (rad/s/sqrt(Hz); discrete standard deviation
:math:`N_g\sqrt{f_s}`, the angle-random-walk convention), a turn-on bias
:math:`\mathbf b_0\sim\mathcal N(0,\sigma_{b0}^2 I)` and a random-walk bias whose intensity
:math:`K_g` is chosen so that its 1-sigma drift after one hour equals the datasheet's in-run
bias stability :math:`B`: :math:`K_g = B/\sqrt{3600\,\mathrm s}`.

Accelerometer (m/s^2): specific force in the sensor frame plus a constant bias
:math:`\mathcal N(0, b_a^2)` per axis and white noise of density :math:`N_a`, saturated at the
range.  ``accel_model="gravity"`` (the paper) measures gravity alone,
:math:`\mathbf f^b = (R^n_b)^T[0,0,g]^T`; ``"rigid-body"`` adds the hull's translational
acceleration and the lever-arm terms at the sensor position :math:`\mathbf r^b`:

.. math:: \mathbf f^b = (R^n_b)^T(\mathbf a^n + [0,0,g]^T)
          + \dot{\boldsymbol\omega}\times\mathbf r^b
          + \boldsymbol\omega\times(\boldsymbol\omega\times\mathbf r^b).

Magnetometer (not in the paper; uT): ``mag_model="none"`` (the default) gives no readings,
``"earth"`` a local Earth field plus a hard-iron offset and white noise, drawn from the
simulation's ``"mag"`` stream; see :mod:`shipekf.sensors.magnetometer`.

GNSS velocity (not in the paper; m/s): ``gnss_rate = 0`` (the default) gives none; otherwise
fixes at ``gnss_rate`` Hz of the ENU velocity of the antenna, at ``gnss_lever_arm`` from the centre
of rotation, plus white noise of ``gnss_velocity_std`` per component, drawn from the simulation's
``"gnss"`` stream (:func:`shipekf.simulate`).  A good receiver gives about 0.05 m/s 1-sigma at
5-10 Hz.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from shipekf.core.validate import check_choice, check_range, check_vector
from shipekf.sensors.datasheet import DEG, si
from shipekf.sensors.magnetometer import (
    DEFAULT_FIELD_UT,
    DEFAULT_INCLINATION,
    MAG_MODELS,
    MTI300_MAG_NOISE_UT,
)

ACCEL_MODELS = ("gravity", "rigid-body")


@dataclass(frozen=True)
class SensorSpec:
    """Error figures of the simulated IMU, SI units.

    Parameters
    ----------
    gyro_noise_density : float
        rad/s/sqrt(Hz), in [0, 0.1].
    gyro_bias_stability : float
        In-run bias stability B (rad/s), in [0, 0.1]; sets the bias random walk.
    gyro_turn_on_bias : float
        Standard deviation of the constant bias drawn at start (rad/s), in [0, 0.2].
        Not in the datasheet; our choice (0.1 deg/s), see the sensor chapter.
    accel_noise_density : float
        m/s^2/sqrt(Hz), in [0, 0.1].
    accel_bias : float
        Standard deviation of the constant accelerometer bias (m/s^2), in [0, 1].
    gyro_range, accel_range : float
        Saturation limits (rad/s, m/s^2), > 0.
    accel_model : {"gravity", "rigid-body"}
    lever_arm : (float, float, float)
        Sensor position relative to the centre of rotation, body frame (m), each in [-200, 200].
    mag_model : {"none", "earth"}
        No magnetometer (the paper), or one in a local Earth field (:mod:`shipekf.sensors.magnetometer`).
    mag_field_ut : float
        Total field strength B (uT), in (0, 1000]; default 50.
    mag_declination : float
        Declination D (rad), in [-pi, pi]; default 0.
    mag_inclination : float
        Inclination I (rad, positive: field pointing down), in [-pi/2, pi/2]; default 60 deg.
    mag_noise_ut : float
        White noise RMS per axis and sample (uT), in [0, 100]; default 0.05 uT = 0.5 mG, the
        MTi-300's datasheet figure (none was found for the MTi-600).
    mag_hard_iron_ut : (float, float, float)
        Constant hard-iron offset, body frame (uT), each in [-1000, 1000]; default zero.
    gnss_rate : float
        Rate of the GNSS velocity fixes (Hz), in [0, 100]; 0 (the default): no GNSS.
    gnss_velocity_std : float
        Standard deviation of the white noise on each velocity component (m/s), in [0, 10];
        default 0.05.
    gnss_lever_arm : (float, float, float)
        Antenna position relative to the centre of rotation, body frame (m), each in
        [-200, 200]; default zero.
    """

    gyro_noise_density: float = si("gyro_noise_density")
    gyro_bias_stability: float = si("gyro_bias_stability")
    gyro_turn_on_bias: float = 0.1 * DEG
    accel_noise_density: float = si("accel_noise_density")
    accel_bias: float = si("accel_bias")
    gyro_range: float = si("gyro_range")
    accel_range: float = si("accel_range")
    accel_model: str = "gravity"
    lever_arm: tuple = (0.0, 0.0, 0.0)
    mag_model: str = "none"
    mag_field_ut: float = DEFAULT_FIELD_UT
    mag_declination: float = 0.0
    mag_inclination: float = DEFAULT_INCLINATION
    mag_noise_ut: float = MTI300_MAG_NOISE_UT
    mag_hard_iron_ut: tuple = (0.0, 0.0, 0.0)
    gnss_rate: float = 0.0
    gnss_velocity_std: float = 0.05
    gnss_lever_arm: tuple = (0.0, 0.0, 0.0)

    def __post_init__(self):
        lim = {"gyro_noise_density": 0.1, "gyro_bias_stability": 0.1, "gyro_turn_on_bias": 0.2,
               "accel_noise_density": 0.1, "accel_bias": 1.0}
        for name, hi in lim.items():
            object.__setattr__(self, name, check_range(f"sensor.{name}", getattr(self, name), 0.0, hi))
        for name in ("gyro_range", "accel_range"):
            object.__setattr__(self, name, check_range(f"sensor.{name}", getattr(self, name), 0.0, 1e4,
                                                       lo_open=True))
        check_choice("sensor.accel_model", self.accel_model, ACCEL_MODELS)
        object.__setattr__(self, "lever_arm", check_vector("sensor.lever_arm", self.lever_arm, 3, -200.0, 200.0))
        check_choice("sensor.mag_model", self.mag_model, MAG_MODELS)
        for name, lo, hi, lo_open in (("mag_field_ut", 0.0, 1000.0, True), ("mag_declination", -math.pi, math.pi, False),
                                      ("mag_inclination", -math.pi / 2, math.pi / 2, False),
                                      ("mag_noise_ut", 0.0, 100.0, False)):
            object.__setattr__(self, name, check_range(f"sensor.{name}", getattr(self, name), lo, hi, lo_open=lo_open))
        object.__setattr__(self, "mag_hard_iron_ut",
                           check_vector("sensor.mag_hard_iron_ut", self.mag_hard_iron_ut, 3, -1000.0, 1000.0))
        object.__setattr__(self, "gnss_rate", check_range("sensor.gnss_rate", self.gnss_rate, 0.0, 100.0))
        object.__setattr__(self, "gnss_velocity_std",
                           check_range("sensor.gnss_velocity_std", self.gnss_velocity_std, 0.0, 10.0))
        object.__setattr__(self, "gnss_lever_arm",
                           check_vector("sensor.gnss_lever_arm", self.gnss_lever_arm, 3, -200.0, 200.0))

    @property
    def gyro_bias_walk(self) -> float:
        """Random-walk intensity K_g of the gyro bias (rad/s/sqrt(s)) = B / sqrt(3600 s)."""
        return self.gyro_bias_stability / math.sqrt(3600.0)

    def replace(self, **changes) -> "SensorSpec":
        return replace(self, **changes)


@dataclass(frozen=True, eq=False)
class SensorErrors:
    """The errors drawn for one run: gyro bias (N,3) rad/s, accel bias (3,) m/s^2."""

    gyro_bias: np.ndarray
    accel_bias: np.ndarray


def draw_gyro_bias(spec: SensorSpec, n: int, fs: float, rng: np.random.Generator) -> np.ndarray:
    """Turn-on plus random-walk gyro bias, shape (n, 3), rad/s."""
    b0 = rng.normal(0.0, spec.gyro_turn_on_bias, size=3)
    steps = rng.normal(0.0, spec.gyro_bias_walk * math.sqrt(1.0 / fs), size=(n, 3))
    steps[0] = 0.0
    return b0 + np.cumsum(steps, axis=0)


def measure(spec: SensorSpec, omega: np.ndarray, force: np.ndarray, fs: float,
            gyro_rng: np.random.Generator, accel_rng: np.random.Generator):
    """Simulated gyro and accelerometer readings.

    Parameters
    ----------
    omega : ndarray, shape (N, 3)
        True body rates (rad/s).
    force : ndarray, shape (N, 3)
        True specific force at the sensor (m/s^2).
    fs : float
        Sampling rate (Hz).
    gyro_rng, accel_rng : numpy.random.Generator
        Independent streams, so a change to one sensor leaves the other's draws alone.

    Returns
    -------
    gyro : ndarray (N, 3), rad/s
    accel : ndarray (N, 3), m/s^2
    errors : SensorErrors
    """
    n = omega.shape[0]
    bias = draw_gyro_bias(spec, n, fs, gyro_rng)
    gyro = omega + bias + gyro_rng.normal(0.0, spec.gyro_noise_density * math.sqrt(fs), size=(n, 3))
    b_a = accel_rng.normal(0.0, spec.accel_bias, size=3)
    accel = force + b_a + accel_rng.normal(0.0, spec.accel_noise_density * math.sqrt(fs), size=(n, 3))
    gyro = np.clip(gyro, -spec.gyro_range, spec.gyro_range)
    accel = np.clip(accel, -spec.accel_range, spec.accel_range)
    return gyro, accel, SensorErrors(gyro_bias=bias, accel_bias=b_a)
