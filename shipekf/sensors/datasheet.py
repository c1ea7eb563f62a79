"""Sensor datasheet figures, in one place, as data (SI units).

Each entry keeps the figure as printed (with its unit) next to its SI value, and its source,
so the book can quote both.  Sources are summarised in ``shared/notes/domain-facts.md``.
"""
from __future__ import annotations

import math

from shipekf.core.conventions import G

DEG = math.pi / 180.0
UG = 1e-6 * G  # one micro-g in m/s^2

#: Xsens MTi-600 series (MTi-630 figures; ranges from the MTi-610R distributor page).
MTI_600 = {
    "gyro_noise_density": {
        "printed": "0.007 deg/s/sqrt(Hz)", "si": 0.007 * DEG, "unit": "rad/s/sqrt(Hz)",
        "source": "MTi-630 figures via JorgeDFR/3d_lidar_slam_benchmark_at_iilab sensor page"},
    "gyro_bias_stability": {
        "printed": "8 deg/h", "si": 8.0 * DEG / 3600.0, "unit": "rad/s",
        "source": "MTi-630 in-run bias stability, same page"},
    "accel_noise_density": {
        "printed": "60 ug/sqrt(Hz)", "si": 60.0 * UG, "unit": "m/s^2/sqrt(Hz)",
        "source": "MTi-630, same page"},
    "accel_bias": {
        "printed": "10-15 ug", "si": 15.0 * UG, "unit": "m/s^2",
        "source": "MTi-630 accelerometer in-run bias stability, same page (upper end used)"},
    "gyro_range": {
        "printed": "+-2000 deg/s", "si": 2000.0 * DEG, "unit": "rad/s",
        "source": "MTi-610R distributor page (MTi-600 series)"},
    "accel_range": {
        "printed": "+-10 g", "si": 10.0 * G, "unit": "m/s^2",
        "source": "MTi-610R distributor page (MTi-600 series)"},
    "roll_pitch_accuracy": {
        "printed": "0.2 deg RMS", "si": 0.2 * DEG, "unit": "rad",
        "source": "MTi-630 dynamic roll/pitch, same page"},
}


#: Marine motion reference units' roll and pitch accuracy, the anchors of the real-motion
#: filter's targets (chapter 9).
MARINE_MRU = {
    "MRU 3": {"printed": "0.08 deg", "si": 0.08 * DEG, "unit": "rad",
              "source": "Kongsberg Seatex MRU 3 roll/pitch accuracy (shared/notes/domain-facts.md)"},
}


def si(name: str) -> float:
    """SI value of an MTi-600 datasheet figure, e.g. ``si("gyro_noise_density")``."""
    return float(MTI_600[name]["si"])
