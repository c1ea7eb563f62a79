"""`GnssData` and `HeadingData`: the aiding a filter on a real ship may have besides its IMU.

Both are time-stamped on the IMU's clock (s): a reader of a receiver's log (UTC) shifts its
times by the offset between the two clocks before it builds them
(:func:`shipekf.read_nmea`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shipekf.core.validate import real_array

__all__ = ["GnssData", "HeadingData"]


def _times(cls: str, t) -> np.ndarray:
    t = real_array(f"{cls}.t", t)
    if t.ndim != 1 or t.size < 1:
        raise ValueError(f"{cls}.t must be 1-D with at least 1 sample, got shape {t.shape}")
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        raise ValueError(f"{cls}.t has a non-finite value at sample {int(bad[0])}")
    dt = np.diff(t)
    if (dt <= 0).any():
        i = int(np.flatnonzero(dt <= 0)[0])
        raise ValueError(f"{cls}.t must increase strictly; t[{i + 1}] = {float(t[i + 1])!r} <= t[{i}] = {float(t[i])!r}")
    return t


@dataclass(frozen=True, eq=False)
class GnssData:
    """Velocity of a GNSS antenna over ground, earth frame ENU (x East, y North, z Up).

    Parameters
    ----------
    t : array_like, shape (M,)
        Fix times on the IMU's clock (s), strictly increasing; any rate (a receiver gives 1-20 Hz).
    velocity : array_like, shape (M, 3)
        East, North, Up velocity of the antenna (m/s).  The vertical may be NaN throughout (a
        receiver's RMC or VTG sentences give speed and course over ground only); the horizontal
        must be finite.
    velocity_std : float or array_like, shape (3,) or (M, 3)
        Standard deviation of each component (m/s), > 0 and finite where the component is.
    """

    t: np.ndarray
    velocity: np.ndarray
    velocity_std: np.ndarray

    def __post_init__(self):
        t = _times("GnssData", self.t)
        m = t.size
        v = real_array("GnssData.velocity", self.velocity)
        if v.shape != (m, 3):
            raise ValueError(f"GnssData.velocity must have shape ({m}, 3), got {v.shape}")
        bad = np.flatnonzero(~np.isfinite(v[:, :2]).all(axis=1))
        if bad.size:
            raise ValueError(f"GnssData.velocity has a non-finite horizontal value at sample {int(bad[0])}")
        up = np.isfinite(v[:, 2])
        if up.any() and not up.all():
            raise ValueError(f"GnssData.velocity's vertical must be finite throughout or NaN throughout; "
                             f"sample {int(np.flatnonzero(~up)[0])} is not finite")
        s = real_array("GnssData.velocity_std", self.velocity_std)
        try:
            s = np.array(np.broadcast_to(s, (m, 3)), dtype=float)
        except ValueError:
            raise ValueError(f"GnssData.velocity_std must be a number or have shape (3,) or ({m}, 3), "
                             f"got shape {s.shape}") from None
        need = np.isfinite(v)
        bad = np.flatnonzero((need & ~(np.isfinite(s) & (s > 0))).any(axis=1))
        if bad.size:
            i = int(bad[0])
            raise ValueError(f"GnssData.velocity_std at sample {i} = {s[i].tolist()!r} m/s; allowed: > 0 and "
                             f"finite for every finite velocity component")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "velocity", v)
        object.__setattr__(self, "velocity_std", s)

    def __len__(self) -> int:
        return self.t.size

    @property
    def has_vertical(self) -> bool:
        """True when the vertical velocity is given."""
        return bool(np.isfinite(self.velocity[0, 2]))

    def shifted(self, offset: float) -> "GnssData":
        """The same fixes with ``offset`` (s) added to every time."""
        return GnssData(self.t + float(offset), self.velocity, self.velocity_std)

    def slice(self, start: int | None = None, stop: int | None = None) -> "GnssData":
        """Fixes ``start:stop`` as a new `GnssData`."""
        s = slice(start, stop)
        return GnssData(self.t[s], self.velocity[s], self.velocity_std[s])


@dataclass(frozen=True, eq=False)
class HeadingData:
    """True heading from a gyrocompass or a dual-antenna receiver (NMEA HDT, THS).

    Parameters
    ----------
    t : array_like, shape (M,)
        Times on the IMU's clock (s), strictly increasing.
    heading : array_like, shape (M,)
        Heading of the bow (rad), clockwise from true North, as the sentences give it (any
        finite value; the filter uses the book's yaw
        :func:`shipekf.core.conventions.yaw_from_compass_heading`).
    heading_std : float
        Its standard deviation (rad), in (0, pi/2]; default 0.5 deg, a gyrocompass's or a
        dual-antenna receiver's class (IMO A.424 allows 0.75 deg for a gyrocompass).
    """

    t: np.ndarray
    heading: np.ndarray
    heading_std: float = float(np.radians(0.5))

    def __post_init__(self):
        t = _times("HeadingData", self.t)
        h = real_array("HeadingData.heading", self.heading)
        if h.shape != t.shape:
            raise ValueError(f"HeadingData.heading must have shape {t.shape}, got {h.shape}")
        bad = np.flatnonzero(~np.isfinite(h))
        if bad.size:
            raise ValueError(f"HeadingData.heading has a non-finite value at sample {int(bad[0])}")
        std = self.heading_std
        if isinstance(std, bool) or not isinstance(std, (int, float, np.floating, np.integer)) or not (
                np.isfinite(std) and 0.0 < std <= np.pi / 2):
            raise ValueError(f"HeadingData.heading_std = {std!r} rad is out of range; allowed: (0, {np.pi / 2:g}]")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "heading", h)
        object.__setattr__(self, "heading_std", float(std))

    def __len__(self) -> int:
        return self.t.size

    def shifted(self, offset: float) -> "HeadingData":
        """The same headings with ``offset`` (s) added to every time."""
        return HeadingData(self.t + float(offset), self.heading, self.heading_std)
