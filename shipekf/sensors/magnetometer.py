r"""Magnetometer: a local Earth field, its simulated reading, and tilt-compensated yaw.

Not in the paper, whose filter has no heading sensor (its "yaw measurement" integrates the
gyro, see :mod:`shipekf.filters.measurements`).

Earth field
-----------
In the ENU earth frame of :mod:`shipekf.core.conventions` (x East, y North, z up) a field of
total strength :math:`B`, declination :math:`D` (magnetic north east of true north
positive) and inclination :math:`I` (dip below the horizontal, positive downwards as in
the northern hemisphere) is

.. math:: \mathbf m^n = B\,[\cos I\sin D,\ \cos I\cos D,\ -\sin I]^T .

Reading
-------
.. math:: \tilde{\mathbf m}_k = (R^n_b)_k^T\,\mathbf m^n + \mathbf h + \mathbf n_k,
          \qquad \mathbf n_k\sim\mathcal N(0, \sigma_m^2 I),

with a constant hard-iron offset :math:`\mathbf h` (body frame) and white noise of RMS
:math:`\sigma_m` per axis and sample.  Units are microtesla throughout.  The default
:math:`\sigma_m` = 0.05 uT (0.5 mG) is the **MTi-300's** datasheet figure: no magnetometer
noise figure of the MTi-600 series was found (``shared/notes/domain-facts.md``, section 1).

Tilt-compensated yaw
--------------------
De-rotating the reading by roll and pitch gives the field in the yawed level frame,
:math:`\mathbf h_\ell = R_y(\theta)R_x(\phi)\tilde{\mathbf m} = R_z(\psi)^T\mathbf m^n`, whose
horizontal components are :math:`B\cos I\,[\sin(\psi + D), \cos(\psi + D)]`, hence

.. math:: \psi_{mag} = \operatorname{atan2}(h_{\ell,x}, h_{\ell,y}) - D .

(Yaw is measured from East, counter-clockwise seen from above, as everywhere in
:mod:`shipekf`.)  Noise perpendicular to the horizontal field turns this angle by
:math:`\delta m_\perp/(B\cos I)`, so its standard deviation is

.. math:: \sigma_{\psi,mag} = \frac{\sigma_m}{B\cos I}

(:func:`mag_yaw_r_std`; 0.115 deg for the defaults).  Errors of the roll and pitch used
for the de-rotation add to it; they are not counted there.
"""
from __future__ import annotations

import math

import numpy as np

from shipekf.core.conventions import rotation_matrix

MAG_MODELS = ("none", "earth")
MTI300_MAG_NOISE_UT = 0.05
"""Magnetometer noise of the Xsens MTi-300 datasheet, 0.5 mG RMS, in microtesla (1 mG = 0.1 uT).
Used for the simulated MTi-600, whose own figure was not found."""
DEFAULT_FIELD_UT = 50.0
"""Default total field strength (uT), a mid-latitude value."""
DEFAULT_INCLINATION = math.radians(60.0)
"""Default inclination (rad), 60 deg, field pointing downwards (northern mid-latitudes)."""


def earth_field(strength: float, declination: float, inclination: float) -> np.ndarray:
    """The field vector :math:`\\mathbf m^n` in ENU (same unit as ``strength``), shape (3,).

    ``declination`` and ``inclination`` in rad (module docstring for the signs).
    """
    ci = math.cos(inclination)
    return strength * np.array([ci * math.sin(declination), ci * math.cos(declination),
                                -math.sin(inclination)])


def measure_mag(spec, euler: np.ndarray, rng: np.random.Generator) -> np.ndarray | None:
    """Simulated magnetometer readings (uT), shape (N, 3), or ``None`` when
    ``spec.mag_model == "none"``.

    Parameters
    ----------
    spec : shipekf.SensorSpec
        Its ``mag_*`` fields.
    euler : ndarray, shape (N, 3)
        True roll, pitch, yaw (rad).
    rng : numpy.random.Generator
        The simulation's ``"mag"`` stream (not drawn from when there is no magnetometer).
    """
    if spec.mag_model == "none":
        return None
    m_n = earth_field(spec.mag_field_ut, spec.mag_declination, spec.mag_inclination)
    R = rotation_matrix(euler)
    m_b = np.einsum("nji,j->ni", R, m_n)                      # R^T m^n
    noise = rng.normal(0.0, spec.mag_noise_ut, size=m_b.shape)
    return m_b + np.asarray(spec.mag_hard_iron_ut, dtype=float) + noise


def tilt_compensated_yaw(mag, roll, pitch, declination: float = 0.0) -> np.ndarray:
    """Yaw (rad) from magnetometer readings and roll and pitch (module docstring).

    ``atan2(h_x, h_y) - declination``, not wrapped.

    Parameters
    ----------
    mag : array_like, shape (..., 3)
        Readings in the sensor frame (any unit).
    roll, pitch : array_like, shape (...)
        Roll and pitch (rad) used for the de-rotation.
    declination : float
        Local declination D (rad); 0 gives the magnetic heading.
    """
    m = np.asarray(mag, dtype=float)
    sr, cr = np.sin(roll), np.cos(roll)
    sp, cp = np.sin(pitch), np.cos(pitch)
    mx, my, mz = m[..., 0], m[..., 1], m[..., 2]
    # R_y(theta) R_x(phi) m, first two components
    hx = cp * mx + sp * (sr * my + cr * mz)
    hy = cr * my - sr * mz
    return np.arctan2(hx, hy) - declination


def mag_yaw_r_std(spec) -> float:
    """Standard deviation of the tilt-compensated yaw from magnetometer noise alone (rad):
    :math:`\\sigma_m / (B\\cos I)` of ``spec`` (a :class:`shipekf.SensorSpec`)."""
    horizontal = spec.mag_field_ut * math.cos(spec.mag_inclination)
    if horizontal <= 0.0:
        raise ValueError(f"sensor.mag_inclination = {spec.mag_inclination!r} leaves no horizontal field; "
                         "the magnetometer gives no yaw")
    return spec.mag_noise_ut / horizontal
