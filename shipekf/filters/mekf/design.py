"""The MEKF's design constants, in one place: what the book chose, not settings a user tunes.

:class:`MekfDesign` holds every number of :func:`shipekf.run_mekf` that is not a property of the
sensor, its mounting or the record: the start, the zero-mean velocity of the general model, the
rest test, the heading update's gates, the hull model and the hull switch.  :data:`DESIGN` is
the design; the book's chapter *The MEKF's design* says how each value was chosen and what
the alternatives cost.  A study of the design (an ablation, the book's re-runs with an earlier
value) passes another one as ``MekfConfig(design=DESIGN.replace(...))``; a filter run with it is
another filter, not the recommended one tuned.

SI units and radians throughout.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

from shipekf.core.validate import check_range
from shipekf.sensors.datasheet import DEG

__all__ = ["MekfDesign", "DESIGN", "BIAS_COLUMNS", "PARTS", "UNITS"]

BIAS_COLUMNS = ("upright", "current")
"""The choices of ``MekfDesign.hull_bias_columns``."""


@dataclass(frozen=True, repr=False)
class MekfDesign:
    """The design constants of :func:`shipekf.run_mekf` (module docstring).

    Attributes
    ----------
    tilt_std : float
        Standard deviation of the first tilt, about the first accelerometer sample's (rad); on
        a hull the first sample's tilt is off by the platform's acceleration.
    yaw_std : float
        Standard deviation of the first yaw (rad), uninformative: about 0, or about the first
        sample's magnetometer heading.
    initial_velocity_std : float
        Standard deviation of the first velocity (m/s), which the filter sets to 0.
    velocity_std : float
        The general model's zero-mean velocity: the RMS velocity of the centre of rotation (m/s)
        its adapted level starts from (the fixed level without ``velocity_adapt``).
    velocity_time : float
        Its correlation time (s): the fixed level is the equivalent white
        :math:`2\\sigma_v^2 T_v f_u`.
    velocity_leak : float
        Time constant (s) of the leak on the integrated velocity, both models.
    velocity_rate : float
        Rate of the zero-mean update (Hz), capped at the record's sample rate.
    velocity_adapt : bool
        Take the general model's level from the data (:mod:`shipekf.filters.mekf.level`); the
        hull model and the hull switch need it.
    adapt_time : float
        Time constant (s) of the running averages of the level and the period.
    adapt_prior_s : float
        Seconds of data the averages' start values count for.
    period_start, period_min, period_max : float
        The period the running estimate starts from, and its clamp (s).
    rest_detect : bool
        Detect rest and then use the zero-velocity and zero-rate updates; the hull switch needs it.
    rest_filter_tau : float
        Time constant (s) of the low-pass of gyro and accelerometer the rest test reads.
    rest_gyro_th, rest_accel_th : float
        Largest change of the low-passed gyro (rad/s) and accelerometer (m/s^2), per axis, over
        a quiet stretch.
    rest_time : float
        Seconds a stretch must stay quiet to count as rest.
    zupt_std : float
        Standard deviation of the zero-velocity measurement at rest (m/s).
    mag_reference_s : float
        Seconds at the start whose median field magnitude is the magnetometer's reference.
    mag_norm_tol : float
        Relative departure of the field magnitude from the reference beyond which a sample is skipped.
    mag_tilt_std : float
        Tilt standard deviation (rad) below which the heading updates begin.
    mag_gate : float
        Chi-square gate (1 degree of freedom) on the heading innovation.
    displacement_std : float
        The hull model: RMS displacement of the centre of rotation (m), the first displacement's
        standard deviation, the start of the adapted level and the scale of the resonators'
        first covariance.
    displacement_leak : float
        Time constant (s) of the leak on the integrated displacement.
    displacement_gain : float
        c of the vertical displacement's level :math:`c\\,\\overline{x_h^2}\\,T_p` (m^2 s).
    wave_damping : float
        Damping ratio zeta of the two wave resonators.
    stat_highpass : float
        Time constant (s) of the two first-order high-passes through which the displacement and
        the centre velocity go before their running statistics are taken, > 0.
    hull_gyro_scale_knee : float
        Rate (rad/s) below which the hull model's (and the GNSS-aided model's: a ship's)
        rate-proportional gyro error is zero (the unaided general model has none).
    hull_bias_columns : {"upright", "current"}
        The attitude in the hull model's gyro-bias columns of F: the hull upright at its current
        heading, or the current attitude (the book's consistency section compares them).
    hull_window : float
        Seconds at the start the hull test reads (:mod:`shipekf.filters.mekf.switch`).
    hull_settle : float or None
        Seconds for which the two models' tilts must have agreed before the output switches;
        None switches at the end of the window.
    hull_settle_level : float
        The agreement per degree of freedom at or below which they agree.
    hull_rate_limit : float
        99th percentile of the gyro's magnitude (rad/s) below which the window may be a hull's.
    hull_tilt_limit : float
        Largest tilt (rad) of the general model's estimate over the window's second half below
        which it may be a hull's.
    gnss_timeout : float
        Seconds without a GNSS fix after which the filter is unaided again (an outage).
    align_time : float
        Seconds of fixes at speed over which the course over ground, against the filter's
        yaw, ties the earth frame to North (without a heading sensor).
    align_speed : float
        The speed over ground (m/s) at and above which a fix's course counts.
    align_yaw_std : float
        Standard deviation of the yaw so tied (rad): the hull's drift angle and the waves'
        sway in the course.
    track_time : float
        Time constant (s) of the aided centre velocity's running mean, which an outage
        subtracts before the zero-mean model takes over again.
    manoeuvre_time : float
        Time constant (s) of each of the two first-order low-passes through which the
        manoeuvre test reads the yaw rate and the horizontal specific force.
    manoeuvre_rate : float
        The low-passed yaw rate about the vertical (rad/s) above which the ship turns.
    manoeuvre_accel : float
        The least threshold (m/s^2) of the low-passed horizontal specific force, less its
        baseline, above which the ship accelerates.
    manoeuvre_accel_k : float
        The threshold is also at least this multiple of that quantity's running RMS over
        straight running (the waves' share, which grows with the sea).
    manoeuvre_tilt : float
        The least threshold (rad) of the leaky sum of the zero-mean model's tilt corrections
        (a slow acceleration, which the tilt takes in before the specific force shows it); its
        threshold is also at least ``manoeuvre_accel_k`` times its running RMS.
    manoeuvre_window : float
        That leaky sum's time constant (s).
    manoeuvre_learn : float
        Time constant (s) of the running RMS of both tests over straight running (after a
        cumulative mean over the first ``manoeuvre_baseline`` seconds), long against a
        manoeuvre, so that a slow one does not raise its own threshold.
    manoeuvre_max : float
        The longest manoeuvre (s): after it the zero-mean model starts again whatever the test
        reads (a test that stays over for longer reads the sea, not a manoeuvre).
    manoeuvre_baseline : float
        Time constant (s) of the low-passed horizontal specific force's baseline, which the
        test subtracts (the estimate's own tilt error, held through a manoeuvre).
    manoeuvre_hold : float
        Seconds both must have stayed below their thresholds before the manoeuvre ends.
    manoeuvre_arm_std : float
        Tilt standard deviation (rad) below which the manoeuvre test starts (before, the
        estimate's own tilt error fills the horizontal specific force).
    """

    tilt_std: float = 20.0 * DEG
    yaw_std: float = math.pi
    initial_velocity_std: float = 3.0
    velocity_std: float = 1.0
    velocity_time: float = 2.0
    velocity_leak: float = 60.0
    velocity_rate: float = 10.0
    velocity_adapt: bool = True
    adapt_time: float = 60.0
    adapt_prior_s: float = 1.0
    period_start: float = 5.0
    period_min: float = 0.2
    period_max: float = 60.0
    rest_detect: bool = True
    rest_filter_tau: float = 0.5
    rest_gyro_th: float = 0.1 * DEG
    rest_accel_th: float = 0.02
    rest_time: float = 5.0
    zupt_std: float = 0.001
    mag_reference_s: float = 5.0
    mag_norm_tol: float = 0.1
    mag_tilt_std: float = 1.0 * DEG
    mag_gate: float = 16.0
    displacement_std: float = 3.0
    displacement_leak: float = 40.0
    displacement_gain: float = 3.0
    wave_damping: float = 0.1
    stat_highpass: float = 5.0
    hull_gyro_scale_knee: float = 0.2
    hull_bias_columns: str = "upright"
    hull_window: float = 20.0
    hull_settle: float | None = 5.0
    hull_settle_level: float = 2.0
    hull_rate_limit: float = 30.0 * DEG
    hull_tilt_limit: float = 30.0 * DEG
    gnss_timeout: float = 2.0
    align_time: float = 20.0
    align_speed: float = 1.0
    align_yaw_std: float = 5.0 * DEG
    track_time: float = 30.0
    manoeuvre_time: float = 10.0
    manoeuvre_rate: float = 0.5 * DEG
    manoeuvre_accel: float = 0.25
    manoeuvre_accel_k: float = 4.0
    manoeuvre_max: float = 240.0
    manoeuvre_tilt: float = 0.1 * DEG
    manoeuvre_window: float = 30.0
    manoeuvre_learn: float = 300.0
    manoeuvre_baseline: float = 60.0
    manoeuvre_hold: float = 10.0
    manoeuvre_arm_std: float = 0.1 * DEG

    def __post_init__(self):
        ranges = {"tilt_std": (0.0, math.pi), "yaw_std": (0.0, math.pi), "initial_velocity_std": (0.0, 100.0),
                  "velocity_std": (0.0, 100.0), "velocity_time": (0.0, 1e4), "velocity_leak": (0.0, 1e6),
                  "velocity_rate": (0.0, 1e4), "adapt_time": (0.0, 1e5), "adapt_prior_s": (0.0, 1e5),
                  "period_start": (0.0, 1e3), "period_min": (0.0, 1e3), "period_max": (0.0, 1e4),
                  "rest_filter_tau": (0.0, 100.0), "rest_gyro_th": (0.0, 1.0), "rest_accel_th": (0.0, 10.0),
                  "rest_time": (0.0, 100.0), "zupt_std": (0.0, 10.0), "mag_reference_s": (0.0, 1e4),
                  "mag_norm_tol": (0.0, 10.0), "mag_tilt_std": (0.0, math.pi), "mag_gate": (0.0, 1e6),
                  "displacement_std": (0.0, 1e3), "displacement_leak": (0.0, 1e6), "displacement_gain": (0.0, 1e3),
                  "wave_damping": (0.0, 2.0), "stat_highpass": (0.0, 1e3), "hull_window": (0.0, 1e4),
                  "hull_settle_level": (0.0, 1e3), "hull_rate_limit": (0.0, 10.0),
                  "hull_tilt_limit": (0.0, 0.5 * math.pi), "gnss_timeout": (0.0, 1e4), "align_time": (0.0, 1e4),
                  "align_speed": (0.0, 100.0), "align_yaw_std": (0.0, math.pi), "track_time": (0.0, 1e5),
                  "manoeuvre_time": (0.0, 1e3), "manoeuvre_rate": (0.0, 1.0), "manoeuvre_accel": (0.0, 10.0), "manoeuvre_baseline": (0.0, 1e4),
                  "manoeuvre_accel_k": (0.0, 1e3), "manoeuvre_max": (0.0, 1e5),
                  "manoeuvre_tilt": (0.0, math.pi), "manoeuvre_window": (0.0, 1e4), "manoeuvre_learn": (0.0, 1e5),
                  "manoeuvre_hold": (0.0, 1e4), "manoeuvre_arm_std": (0.0, math.pi)}
        for name, (lo, hi) in ranges.items():
            object.__setattr__(self, name, check_range(f"mekf.design.{name}", getattr(self, name), lo, hi,
                                                       lo_open=True))
        object.__setattr__(self, "hull_gyro_scale_knee",
                           check_range("mekf.design.hull_gyro_scale_knee", self.hull_gyro_scale_knee, 0.0, 10.0))
        for flag in ("velocity_adapt", "rest_detect"):
            if not isinstance(getattr(self, flag), (bool, np.bool_)):
                raise ValueError(f"mekf.design.{flag} = {getattr(self, flag)!r} must be True or False")
        if self.hull_bias_columns not in BIAS_COLUMNS:
            raise ValueError(f"mekf.design.hull_bias_columns = {self.hull_bias_columns!r} must be one of "
                             f"{', '.join(BIAS_COLUMNS)}")
        if not self.period_min <= self.period_start <= self.period_max:
            raise ValueError(f"mekf.design.period_start = {self.period_start!r} s must lie in [period_min, "
                             f"period_max] = [{self.period_min!r}, {self.period_max!r}] s")
        if self.hull_settle is not None:
            try:
                object.__setattr__(self, "hull_settle", check_range("mekf.design.hull_settle", self.hull_settle,
                                                                    0.0, 1e4))
            except ValueError as err:
                raise ValueError(f"{err} or None (switch at the end of the window)") from None

    def __repr__(self) -> str:
        """The constants that differ from the class's defaults: ``MekfDesign()`` for the design."""
        changed = [f"{f.name}={getattr(self, f.name)!r}" for f in fields(self)
                   if getattr(self, f.name) != f.default]
        return f"MekfDesign({', '.join(changed)})"

    def replace(self, **changes) -> "MekfDesign":
        """This design with ``changes`` (a study of the design: module docstring)."""
        unknown = sorted(set(changes) - {f.name for f in fields(self)})
        if unknown:
            raise ValueError(f"MekfDesign has no constant {', '.join(unknown)}; its constants: "
                             f"{', '.join(f.name for f in fields(self))}")
        return replace(self, **changes)


DESIGN = MekfDesign()
"""The design of :func:`shipekf.run_mekf`, its constants as the book chose them."""

PARTS = {
    "start": ("tilt_std", "yaw_std", "initial_velocity_std"),
    "zero-mean velocity (general model)": ("velocity_std", "velocity_time", "velocity_leak", "velocity_rate",
                                           "velocity_adapt", "adapt_time", "adapt_prior_s", "period_start",
                                           "period_min", "period_max"),
    "rest": ("rest_detect", "rest_filter_tau", "rest_gyro_th", "rest_accel_th", "rest_time", "zupt_std"),
    "heading": ("mag_reference_s", "mag_norm_tol", "mag_tilt_std", "mag_gate"),
    "hull model": ("displacement_std", "displacement_leak", "displacement_gain", "wave_damping", "stat_highpass",
                   "hull_gyro_scale_knee", "hull_bias_columns"),
    "hull switch": ("hull_window", "hull_settle", "hull_settle_level", "hull_rate_limit", "hull_tilt_limit"),
    "GNSS aiding": ("gnss_timeout", "align_time", "align_speed", "align_yaw_std", "track_time"),
    "manoeuvres": ("manoeuvre_time", "manoeuvre_rate", "manoeuvre_accel", "manoeuvre_accel_k", "manoeuvre_baseline",
                   "manoeuvre_hold", "manoeuvre_max", "manoeuvre_tilt", "manoeuvre_window",
                   "manoeuvre_learn",
                   "manoeuvre_arm_std"),
}
"""The constants of :class:`MekfDesign` by the part of the filter they belong to (every one once)."""
UNITS = {"tilt_std": "rad", "yaw_std": "rad", "initial_velocity_std": "m/s", "velocity_std": "m/s",
         "velocity_time": "s", "velocity_leak": "s", "velocity_rate": "Hz", "velocity_adapt": "",
         "adapt_time": "s", "adapt_prior_s": "s", "period_start": "s", "period_min": "s", "period_max": "s",
         "rest_detect": "", "rest_filter_tau": "s", "rest_gyro_th": "rad/s", "rest_accel_th": "m/s^2",
         "rest_time": "s", "zupt_std": "m/s", "mag_reference_s": "s", "mag_norm_tol": "", "mag_tilt_std": "rad",
         "mag_gate": "", "displacement_std": "m", "displacement_leak": "s", "displacement_gain": "",
         "wave_damping": "", "stat_highpass": "s", "hull_gyro_scale_knee": "rad/s", "hull_bias_columns": "",
         "hull_window": "s", "hull_settle": "s", "hull_settle_level": "", "hull_rate_limit": "rad/s",
         "hull_tilt_limit": "rad", "gnss_timeout": "s", "align_time": "s", "align_speed": "m/s",
         "align_yaw_std": "rad", "track_time": "s", "manoeuvre_time": "s", "manoeuvre_rate": "rad/s",
         "manoeuvre_accel": "m/s^2", "manoeuvre_baseline": "s", "manoeuvre_accel_k": "",
         "manoeuvre_max": "s", "manoeuvre_tilt": "rad", "manoeuvre_window": "s", "manoeuvre_learn": "s", "manoeuvre_hold": "s", "manoeuvre_arm_std": "rad"}
"""The unit of each constant of :class:`MekfDesign` ("" for a number without one, a switch or a choice)."""
