r"""Reading GNSS velocity and true heading from NMEA 0183 text logs, and aligning their clock.

:func:`~shipekf.read_nmea` reads a text log of NMEA 0183 sentences (one a line, as a logger
writes the receiver's serial output) with `pynmeagps <https://github.com/semuadmin/pynmeagps>`_
and returns an :class:`NmeaLog`: the antenna's velocity over ground as
:class:`~shipekf.sensors.gnss_data.GnssData` and the true heading as
:class:`~shipekf.sensors.gnss_data.HeadingData`, both on the IMU's clock.
:func:`shipekf.logs.nmea.estimate_time_offset` finds that clock's offset from the data when it is not known.

Sentences
---------
``RMC``
    UTC time and date, status (``A`` valid, ``V`` void), speed over ground (knots) and course
    over ground (deg true), and from NMEA 2.3 a mode indicator.
``VTG``
    Course over ground (deg true) and speed over ground (knots, else km/h), and from NMEA 2.3 a
    mode indicator; no time.  (The old 4-field form without the unit letters is a field-count
    error.)
``HDT``
    True heading (deg); no time and no status.
``THS``
    True heading (deg) and a mode indicator; no time.
``GGA``, ``ZDA``
    Read for their UTC time only (ZDA also for its date).

Every other sentence (``GSV``, ``GSA``, ``GLL``, proprietary ``$P...``, ``!AIVDM``...) is counted in
:attr:`NmeaLog.read` by its type (``"GSV"``, ``"PASHR"``, ``"VDM"``) and otherwise ignored, after
its checksum is checked.  The talker
(``GP``, ``GN``, ``HE``, ``IN``...) is not looked at.  Blank lines are ignored.

Speed and course become the East-North-Up velocity :math:`v_E = U\sin\chi`,
:math:`v_N = U\cos\chi` (:math:`U` in m/s, one knot being 1852/3600 m/s exactly; course
:math:`\chi` clockwise from true North), vertical NaN (neither sentence has it).  A speed of 0
with an empty course (receivers leave it empty at rest) is the velocity 0.  Headings are kept as
the sentences give them, in rad clockwise from true North (``HeadingData``).

Rules
-----
Epochs
    A receiver sends its sentences in bursts, one per fix (epoch).  A timed sentence (``RMC``,
    ``GGA``, ``ZDA``) whose time of day differs from the current epoch's starts a new epoch;
    one with the same time joins it.  The untimed ``VTG``, ``HDT`` and ``THS`` belong to the
    epoch of the latest timed sentence before them in the file, and take its time.  This
    assumes the receiver sends a timed sentence first in each burst (u-blox, for one, sends
    RMC, VTG, GGA, ...; SiRF GGA ... RMC, VTG); a VTG/HDT/THS before any timed sentence, or
    after a timed sentence without a valid time, is skipped (counted ``"<type> no valid
    time"``).  An epoch's time is valid when a ``RMC`` with status ``A``, a ``GGA`` with a fix
    quality above 0 or a ``ZDA`` gives it.
One sentence per epoch
    Two RMC, two VTG, two HDT or two THS in one epoch with a time are an error: VTG, HDT and THS
    have no time of their own, so a second one (a gyrocompass at 10 Hz logged beside a 1 Hz
    receiver) could not be timed.  (In a stretch without any time they are all skipped.)  Where an epoch has both RMC and VTG, the RMC is used (it carries its own time
    and status) and the VTG is not, whether the RMC is usable or not (a void RMC makes its VTG
    suspect too); likewise THS is used rather than HDT (THS has a mode).  The one not used is
    counted ``"VTG with RMC"`` / ``"HDT with THS"``.
Validity
    RMC status ``V`` (void) is skipped (``"RMC status V"``).  RMC and VTG mode ``A``
    (autonomous), ``D`` (differential), ``F`` (RTK float), ``R`` (RTK fixed), ``P`` (precise) or
    no mode field (before NMEA 2.3) are used; ``E`` (estimated, dead reckoning: u-blox sends it
    with RMC status ``A``), ``M`` (manual), ``S`` (simulator) and ``N`` (no fix) are skipped.
    THS mode ``A`` (autonomous) only is used; ``E`` (estimated: a dual-antenna receiver or a
    gyrocompass propagating its heading on its own sensors, not measuring it), ``M``, ``S`` and
    ``V`` (not valid) are skipped: a dead-reckoned heading is the receiver's own prediction,
    not a measurement, and a filter would count it as new information.  HDT has no status and is
    used as given.  An empty speed or heading field is skipped (``"RMC no speed"``...).
Dates and midnight
    RMC (status ``A``) and ZDA give the date.  An epoch whose sentences have no date (GGA and
    VTG only) takes the date of the epoch before it, plus one day when its time of day is more
    than 12 h earlier than that epoch's (so a log crossing midnight works); epochs before the
    first dated one take the date of the epoch after them, less one day when more than 12 h
    later.  A log with no date at all is an error.
Times
    The epochs' UTC times (date and time, microseconds) must increase strictly.  The first
    epoch that gives a velocity or a heading is :attr:`NmeaLog.utc_start`, and every time on
    the IMU's clock is

    .. math:: t = (\mathrm{UTC} - \mathrm{utc\_start}) + \mathrm{time\_offset} \quad (s),

    that is, ``time_offset`` is the reading of the IMU's clock (its ``ImuData.t``, s) at the
    instant ``utc_start``, the first fix: positive when that fix came after the IMU's clock
    read 0 (for a log read with :func:`~shipekf.read_log`, after the IMU record's first
    sample).  A fix's time is the receiver's measurement epoch, not the time its sentence
    was sent, so the receiver's output latency does not enter.

Errors
------
Every problem raises a one-line ``ValueError`` naming the file and the line (1-based): a line
that is not an NMEA sentence, a bad or missing checksum, a wrong number of fields for its type, a
field the library cannot read or a value out of range (status, mode, unit letters, a speed
below 0, a course or heading outside [0, 360] deg, an invalid time or date), a second sentence of
a type in one epoch, a time that does not increase; and a file with no usable RMC, VTG, HDT or
THS sentence, or no date.
"""
from __future__ import annotations

import datetime as _dt
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import MappingProxyType
from typing import Mapping

import numpy as np

from shipekf.core.files import read_bytes
from shipekf.sensors.gnss_data import GnssData, HeadingData
from shipekf.sensors.imu_data import ImuData

__all__ = ["NmeaLog", "TimeOffset", "read_nmea", "estimate_time_offset", "KNOT", "VELOCITY_STD"]

KNOT = 1852.0 / 3600.0
"""One knot in m/s, exactly one nautical mile (1852 m) an hour."""


VELOCITY_STD = 0.05
"""Default standard deviation of each horizontal velocity component (m/s), the velocity accuracy
in the u-blox ZED-F9P's specification, 0.05 m/s, the figure a good receiver gives (u-blox states
velocity accuracy as a 50 % value, so as a 1-sigma per component it is, if anything, cautious).
The speed field's resolution adds to it: 0.1 knot is 0.05 m/s, so for a receiver that writes one
decimal of a knot give about 0.06 m/s."""


_FIELDS = {"RMC": (11, 13), "VTG": (8, 9), "HDT": (2, 2), "THS": (2, 2), "GGA": (14, 14), "ZDA": (6, 6)}
"""Number of fields (after the address) each read sentence may have: RMC 11, 12 from NMEA 2.3
(mode), 13 from 4.1 (navigational status); VTG 8, 9 from 2.3 (mode)."""
_VELOCITY_MODES = "ADEFMNPRS"
_VELOCITY_USED = "ADFPR"
_THS_MODES = "AEMSV"
_THS_USED = "A"
_HALF_DAY = _dt.timedelta(hours=12)
_ONE_DAY = _dt.timedelta(days=1)


@dataclass(frozen=True, eq=False)
class NmeaLog:
    """What :func:`shipekf.read_nmea` found in a log.

    Attributes
    ----------
    gnss : GnssData or None
        Velocity of the antenna over ground, ENU (m/s, vertical NaN), on the IMU's clock (s);
        None when the log has no usable RMC or VTG.
    heading : HeadingData or None
        True heading (rad, clockwise from North) on the IMU's clock; None without usable HDT/THS.
    utc_start : datetime.datetime
        UTC (timezone-aware) of the first epoch that gave a velocity or a heading.
    time_offset : float
        The IMU clock's reading at ``utc_start`` (s): ``t = (utc - utc_start).total_seconds()
        + time_offset`` (module docstring).
    source : str
        The file read.
    lines : int
        Lines in the file.
    read : Mapping[str, int]
        Sentences by type (``"RMC"``, ``"GSV"``, ``"PASHR"``...), every sentence of the file.
    used : Mapping[str, int]
        RMC, VTG, HDT and THS sentences that gave a sample.
    skipped : Mapping[str, int]
        RMC, VTG, HDT and THS sentences not used, by reason (``"RMC status V"``, ``"THS mode E"``,
        ``"VTG with RMC"``, ``"HDT no valid time"``...).
    """

    gnss: GnssData | None
    heading: HeadingData | None
    utc_start: _dt.datetime
    time_offset: float = 0.0
    source: str = ""
    lines: int = 0
    read: Mapping[str, int] = field(default_factory=dict)
    used: Mapping[str, int] = field(default_factory=dict)
    skipped: Mapping[str, int] = field(default_factory=dict)

    def shifted(self, offset: float) -> "NmeaLog":
        """The same log with ``offset`` (s) added to every time and to ``time_offset``."""
        offset = float(offset)
        return replace(self, gnss=None if self.gnss is None else self.gnss.shifted(offset),
                       heading=None if self.heading is None else self.heading.shifted(offset),
                       time_offset=self.time_offset + offset)

    def summary(self) -> str:
        """One line: what was read and used."""
        parts = []
        if self.gnss is not None:
            parts.append(f"{len(self.gnss)} velocity fixes")
        if self.heading is not None:
            parts.append(f"{len(self.heading)} headings")
        skipped = sum(self.skipped.values())
        return (f"{', '.join(parts)} from {Path(self.source).name or self.source} (first fix "
                f"{self.utc_start:%Y-%m-%d %H:%M:%S.%f} UTC at t = {self.time_offset:.3f} s"
                + (f"; {skipped} sentences skipped" if skipped else "") + ")")


# ------------------------------------------------------------------------------- reading
@dataclass
class _Epoch:
    """One burst of sentences sharing a time of day (or none)."""

    tod: _dt.time | None
    line: int                                    # line of its first timed sentence (0: none)
    valid: bool = False                          # a valid timed sentence gave the time
    date: _dt.date | None = None
    found: dict = field(default_factory=dict)    # type -> (line, value or None, skip reason)
    utc: _dt.datetime | None = None


def _parse_error(kind: str, payload: list, exc: Exception) -> str:
    """pynmeagps's message, with the field it names and its text when it names one."""
    import re

    import pynmeagps

    text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    m = re.search(r"attribute (\w+)", text)
    names = list(pynmeagps.NMEA_PAYLOADS_GET.get(kind, {}))
    if m and m.group(1) in names:
        i = names.index(m.group(1))
        if i < len(payload):
            return f"{kind} field {i + 1} ({m.group(1)}) = {payload[i]!r} is not a valid value ({text})"
    return f"{kind}: {text}"


class _Reader:
    """The state of one pass over a log's lines."""

    def __init__(self, where: str):
        self.where = where
        self.epochs: list[_Epoch] = []
        self.current = _Epoch(None, 0)
        self.read: dict[str, int] = {}
        self.untimed: dict[str, int] = {}            # extra VTG/HDT/THS of an epoch without a time

    def fail(self, lineno: int, what: str):
        raise ValueError(f"{self.where}, line {lineno}: {what}")

    # -- one line
    def line(self, lineno: int, raw: bytes) -> None:
        import pynmeagps

        try:
            s = raw.decode("ascii").strip()
        except UnicodeDecodeError as exc:
            self.fail(lineno, f"byte {exc.start} is not ASCII; not an NMEA 0183 sentence")
        if not s:
            return
        if s[0] not in "$!":
            self.fail(lineno, f"not an NMEA 0183 sentence (it does not start with '$' or '!'): {s[:40]!r}")
        if "*" not in s:
            self.fail(lineno, f"no checksum ('*hh' at the end): {s[:40]!r}")
        try:
            content, talker, msgid, payload, checksum = pynmeagps.get_parts("$" + s[1:])
        except pynmeagps.NMEAMessageError as exc:
            self.fail(lineno, f"malformed sentence: {exc}")
        expected = pynmeagps.calc_checksum(content)
        if checksum.upper() != expected:
            self.fail(lineno, f"bad checksum *{checksum} for {content[:12]!r}...; computed *{expected}")
        kind = talker + msgid if talker == "P" else msgid
        self.read[kind] = self.read.get(kind, 0) + 1
        if kind not in _FIELDS:
            return
        lo, hi = _FIELDS[kind]
        if not lo <= len(payload) <= hi:
            self.fail(lineno, f"{kind} has {len(payload)} fields; allowed: {lo}" + (f"-{hi}" if hi > lo else ""))
        try:
            msg = pynmeagps.NMEAReader.parse(s.encode("ascii"), validate=pynmeagps.VALCKSUM)
        except (pynmeagps.NMEAParseError, pynmeagps.NMEATypeError, pynmeagps.NMEAMessageError) as exc:
            self.fail(lineno, _parse_error(kind, payload, exc))
        getattr(self, f"_{kind.lower()}")(lineno, msg, payload)

    # -- helpers
    def _time(self, lineno, kind, value, raw) -> _dt.time | None:
        if raw == "":
            return None
        if not isinstance(value, _dt.time):
            self.fail(lineno, f"{kind} time {raw!r} is not a UTC time hhmmss[.ss]")
        return value

    def _number(self, lineno, kind, name, value, lo, hi, unit) -> float | None:
        if value == "":
            return None
        v = float(value)
        if not (math.isfinite(v) and lo <= v <= hi):
            rng = f">= {lo:g}" if hi == math.inf else f"[{lo:g}, {hi:g}]"
            self.fail(lineno, f"{kind} {name} = {value!r} {unit} is out of range; allowed: {rng}")
        return v

    def _letter(self, lineno, kind, name, value, allowed) -> str:
        value = "" if value is None else str(value)
        if value and (len(value) != 1 or value not in allowed):
            self.fail(lineno, f"{kind} {name} = {value!r} is not allowed; one of {', '.join(allowed)} or empty")
        return value

    def _velocity(self, lineno, kind, speed_ms, course_deg, mode) -> tuple:
        if mode and mode not in _VELOCITY_USED:
            return None, f"{kind} mode {mode}"
        if speed_ms is None:
            return None, f"{kind} no speed"
        if course_deg is None:
            if speed_ms != 0.0:
                return None, f"{kind} no course"
            course_deg = 0.0
        c = math.radians(course_deg)
        return (speed_ms * math.sin(c), speed_ms * math.cos(c)), None

    # -- timed sentences
    def _timed(self, lineno: int, tod: _dt.time | None, valid: bool, date: _dt.date | None) -> _Epoch:
        e = self.current
        if tod is None or tod != e.tod:
            self.epochs.append(e)
            e = self.current = _Epoch(tod, lineno)
        if tod is not None and valid:
            e.valid = True
            if date is not None and e.date is None:
                e.date = date
        return e

    def _found(self, e: _Epoch, kind: str, lineno: int, value, skip: str | None) -> None:
        if kind in e.found and e.tod is None:         # untimed anyway: skipped, whatever their number
            reason = f"{kind} no valid time"
            self.untimed[reason] = self.untimed.get(reason, 0) + 1
            return
        if kind in e.found:
            first = e.found[kind][0]
            if kind == "RMC":
                self.fail(lineno, f"RMC time {e.tod} UTC repeats the RMC's on line {first}; times must "
                                  f"increase strictly")
            self.fail(lineno, f"a second {kind} in the epoch of {e.tod or 'no time'} UTC, after the one on line "
                              f"{first}; allowed: one ({kind} has no time of its own)")
        e.found[kind] = (lineno, value, skip)

    def _rmc(self, lineno, msg, payload):
        status = self._letter(lineno, "RMC", "status", msg.status, "AV")
        if not status:
            self.fail(lineno, "RMC status is empty; allowed: A or V")
        mode = self._letter(lineno, "RMC", "mode", getattr(msg, "posMode", ""), _VELOCITY_MODES)
        tod = self._time(lineno, "RMC", msg.time, payload[0])
        date = None
        if payload[8] != "":
            if not isinstance(msg.date, _dt.date):
                self.fail(lineno, f"RMC date {payload[8]!r} is not a date ddmmyy")
            date = msg.date
        if status == "A" and (tod is None or date is None):
            self.fail(lineno, f"RMC status A has no {'time' if tod is None else 'date'}")
        speed = self._number(lineno, "RMC", "speed", msg.spd, 0.0, math.inf, "knots")
        course = self._number(lineno, "RMC", "course", msg.cog, 0.0, 360.0, "deg")
        e = self._timed(lineno, tod, status == "A", date)
        if status == "V":
            value, skip = None, "RMC status V"
        else:
            value, skip = self._velocity(lineno, "RMC", None if speed is None else speed * KNOT, course, mode)
        self._found(e, "RMC", lineno, value, skip)

    def _gga(self, lineno, msg, payload):
        tod = self._time(lineno, "GGA", msg.time, payload[0])
        quality = msg.quality
        if quality != "" and not 0 <= quality <= 9:
            self.fail(lineno, f"GGA fix quality = {quality!r} is out of range; allowed: 0-9")
        self._timed(lineno, tod, quality not in ("", 0), None)

    def _zda(self, lineno, msg, payload):
        tod = self._time(lineno, "ZDA", msg.time, payload[0])
        date = None
        if any(payload[1:4]):
            try:
                date = _dt.date(int(msg.year), int(msg.month), int(msg.day))
            except (TypeError, ValueError):
                self.fail(lineno, f"ZDA date {'/'.join(payload[1:4])!r} (day/month/year) is not a date")
        self._timed(lineno, tod, date is not None, date)

    # -- untimed sentences
    def _vtg(self, lineno, msg, payload):
        self._letter(lineno, "VTG", "course unit", msg.cogtUnit, "T")
        self._letter(lineno, "VTG", "speed unit", msg.sognUnit, "N")
        self._letter(lineno, "VTG", "speed unit", msg.sogkUnit, "K")
        mode = self._letter(lineno, "VTG", "mode", getattr(msg, "posMode", ""), _VELOCITY_MODES)
        course = self._number(lineno, "VTG", "course", msg.cogt, 0.0, 360.0, "deg")
        knots = self._number(lineno, "VTG", "speed", msg.sogn, 0.0, math.inf, "knots")
        kmh = self._number(lineno, "VTG", "speed", msg.sogk, 0.0, math.inf, "km/h")
        speed = knots * KNOT if knots is not None else None if kmh is None else kmh / 3.6
        self._found(self.current, "VTG", lineno, *self._velocity(lineno, "VTG", speed, course, mode))

    def _heading(self, lineno, kind, value, skip):
        self._found(self.current, kind, lineno, None if skip else math.radians(value), skip)

    def _hdt(self, lineno, msg, payload):
        self._letter(lineno, "HDT", "unit", msg.headingTu, "T")
        h = self._number(lineno, "HDT", "heading", msg.headingT, 0.0, 360.0, "deg")
        self._heading(lineno, "HDT", h, "HDT no heading" if h is None else None)

    def _ths(self, lineno, msg, payload):
        mode = self._letter(lineno, "THS", "mode", msg.mi, _THS_MODES)
        if not mode:
            self.fail(lineno, f"THS mode is empty; allowed: {', '.join(_THS_MODES)}")
        h = self._number(lineno, "THS", "heading", msg.headt, 0.0, 360.0, "deg")
        skip = f"THS mode {mode}" if mode not in _THS_USED else "THS no heading" if h is None else None
        self._heading(lineno, "THS", h, skip)

    def finish(self) -> list[_Epoch]:
        self.epochs.append(self.current)
        return [e for e in self.epochs if e.found or e.tod is not None]


def _resolve_dates(epochs: list[_Epoch], where: str) -> None:
    """Set ``utc`` of every valid epoch (module docstring, *Dates and midnight*)."""
    timed = [e for e in epochs if e.valid]
    dated = [i for i, e in enumerate(timed) if e.date is not None]
    if not dated:
        if timed:
            raise ValueError(f"{where}: no RMC with status A and no ZDA gives the date; the times "
                             f"(from line {timed[0].line}) cannot be placed")
        return
    utc = _dt.timezone.utc
    first = dated[0]
    for i in range(first, len(timed)):
        e = timed[i]
        if e.date is not None:
            e.utc = _dt.datetime.combine(e.date, e.tod, utc)
        else:
            prev = timed[i - 1].utc
            e.utc = _dt.datetime.combine(prev.date(), e.tod, utc)
            if e.utc < prev - _HALF_DAY:
                e.utc += _ONE_DAY
    for i in range(first - 1, -1, -1):
        e, nxt = timed[i], timed[i + 1].utc
        e.utc = _dt.datetime.combine(nxt.date(), e.tod, utc)
        if e.utc > nxt + _HALF_DAY:
            e.utc -= _ONE_DAY
    for a, b in zip(timed, timed[1:]):
        if b.utc <= a.utc:
            raise ValueError(f"{where}, line {b.line}: time {b.utc:%Y-%m-%d %H:%M:%S.%f} UTC is not after "
                             f"{a.utc:%Y-%m-%d %H:%M:%S.%f} on line {a.line}; times must increase strictly")


def _choose(e: _Epoch, first: str, second: str, used: dict, skipped: dict):
    """The epoch's value from ``first`` if it has one, else from ``second``; counts the rest."""
    value = None
    for kind in (first, second):
        if kind not in e.found:
            continue
        _, v, skip = e.found[kind]
        if kind == second and first in e.found:
            skip = f"{second} with {first}"
        elif e.utc is None and skip is None:
            skip = f"{kind} no valid time"
        if skip is None:
            value = v
            used[kind] = used.get(kind, 0) + 1
        else:
            skipped[skip] = skipped.get(skip, 0) + 1
    return value


def read_nmea(path, velocity_std: float = VELOCITY_STD, time_offset: float = 0.0,
              heading_std: float = float(np.radians(0.5))) -> NmeaLog:
    """Read a text NMEA 0183 log: GNSS velocity (RMC, VTG) and true heading (HDT, THS).

    The rules (epochs, VTG/HDT/THS times, which sentence of an epoch is used, status and modes,
    midnight) and the errors are the module docstring's.

    Parameters
    ----------
    path : str or Path
        A text file of NMEA 0183 sentences, one a line (``\\n`` or ``\\r\\n``).
    velocity_std : float
        Standard deviation of each horizontal velocity component (m/s), in (0, 10]; default
        :data:`shipekf.logs.nmea.VELOCITY_STD`, 0.05 m/s.
    time_offset : float
        The IMU clock's reading (s) at the first fix, ``utc_start``: every time is
        ``(utc - utc_start).total_seconds() + time_offset``.  Finite; default 0
        (:func:`shipekf.logs.nmea.estimate_time_offset` estimates it).
    heading_std : float
        Standard deviation of the heading (rad), in (0, pi/2]; default 0.5 deg.

    Returns
    -------
    NmeaLog
        ``gnss`` (M, ENU velocity, vertical NaN) and ``heading`` (K,), each None when the log has
        none, ``utc_start``, ``time_offset``, and the counts ``read``, ``used``, ``skipped``.

    Raises
    ------
    ValueError
        One line naming the file and the line: see the module docstring.
    """
    from shipekf.core.validate import check_range

    velocity_std = check_range("velocity_std (m/s)", velocity_std, 0.0, 10.0, lo_open=True)
    time_offset = check_range("time_offset (s)", time_offset)
    heading_std = check_range("heading_std (rad)", heading_std, 0.0, math.pi / 2, lo_open=True)
    path = Path(path)
    raw, where = read_bytes(path)
    reader = _Reader(where)
    lines = raw.split(b"\n")
    if lines and lines[-1] == b"":
        lines.pop()
    for i, line in enumerate(lines):
        reader.line(i + 1, line)
    epochs = reader.finish()
    _resolve_dates(epochs, where)
    used: dict[str, int] = {}
    skipped: dict[str, int] = dict(reader.untimed)
    vel, head = [], []
    for e in epochs:
        v = _choose(e, "RMC", "VTG", used, skipped)
        h = _choose(e, "THS", "HDT", used, skipped)
        if v is not None:
            vel.append((e.utc, v))
        if h is not None:
            head.append((e.utc, h))
    if not vel and not head:
        why = ", ".join(f"{k}: {n}" for k, n in sorted(skipped.items())) or "none in the file"
        hint = ("; VTG, HDT and THS have no time: they take the time of the RMC, GGA or ZDA before them"
                if any(k.endswith("no valid time") for k in skipped) else "")
        raise ValueError(f"{where}: no usable RMC, VTG, HDT or THS sentence in {len(lines)} lines "
                         f"(skipped: {why}){hint}")
    start = min(s[0][0] for s in (vel, head) if s)

    def times(samples):
        return np.array([(u - start).total_seconds() for u, _ in samples]) + time_offset

    gnss = heading = None
    if vel:
        v = np.array([x for _, x in vel], dtype=float)
        gnss = GnssData(times(vel), np.column_stack([v, np.full(len(v), np.nan)]), velocity_std)
    if head:
        heading = HeadingData(times(head), np.array([x for _, x in head]), heading_std)
    return NmeaLog(gnss=gnss, heading=heading, utc_start=start, time_offset=time_offset, source=where,
                   lines=len(lines), read=MappingProxyType(dict(sorted(reader.read.items()))),
                   used=MappingProxyType(dict(sorted(used.items()))),
                   skipped=MappingProxyType(dict(sorted(skipped.items()))))


# -------------------------------------------------------------------- clock offset estimation
@dataclass(frozen=True)
class TimeOffset:
    """What :func:`shipekf.logs.nmea.estimate_time_offset` found.

    Attributes
    ----------
    offset : float
        The shift (s) to add to the given GNSS times to put them on the IMU's clock (for a log
        read with ``time_offset=0``, the value of :func:`shipekf.read_nmea`'s ``time_offset``).
    peak : float
        Correlation coefficient (Pearson) of the two yaw rates at ``offset``, in [-1, 1].
    width : float
        Full width of the correlation's peak at half its height (s): the smaller, the sharper.
    ambiguity : float
        The highest correlation outside that peak over ``peak`` (0 when there is none).
    source : str
        ``"heading"`` (the rate of HDT/THS) or ``"course"`` (the rate of the course over ground).
    overlap : float
        Duration (s) of GNSS rate samples that overlapped the IMU record at ``offset``.
    search : tuple of float
        The offsets searched, (lo, hi) s.
    """

    offset: float
    peak: float
    width: float
    ambiguity: float
    source: str
    overlap: float
    search: tuple

    def summary(self) -> str:
        """One line for a log or the command line."""
        return (f"GNSS time offset {self.offset:+.3f} s estimated from the {self.source} rate (correlation "
                f"{self.peak:.3f}, peak width {self.width:.1f} s, next peak {self.ambiguity:.2f} of it, "
                f"{self.overlap:.0f} s overlap, searched {self.search[0]:+.1f}..{self.search[1]:+.1f} s)")


_TILT_TAU = 10.0
"""Time constant (s) of :func:`_up`'s complementary filter: long against a wave's period over
2 pi, short enough that a gyro bias of 0.1 deg/s tilts it by 1 deg only (which scales the rate
of turn by its cosine)."""


_ASK = "give the offset (--gnss-time-offset, read_nmea(time_offset=...))"


def _lowpass(x: np.ndarray, cutoff: float, step: float) -> np.ndarray:
    from scipy.signal import butter, sosfiltfilt

    sos = butter(2, cutoff, fs=1.0 / step, output="sos")
    return sosfiltfilt(sos, x, axis=0)


def _box_average(t: np.ndarray, x: np.ndarray, grid: np.ndarray, step: float) -> np.ndarray:
    """Means of ``x`` (shape (N, k)) over the bins ``grid +- step/2``, from its running integral
    (an anti-alias filter for any input rate)."""
    integral = np.concatenate([np.zeros((1, x.shape[1])),
                               np.cumsum(0.5 * (x[1:] + x[:-1]) * np.diff(t)[:, None], axis=0)])
    lo = np.column_stack([np.interp(grid - step / 2, t, c) for c in integral.T])
    hi = np.column_stack([np.interp(grid + step / 2, t, c) for c in integral.T])
    return (hi - lo) / step


def _up(gyro: np.ndarray, accel: np.ndarray, step: float, tau: float) -> np.ndarray:
    """The up direction in the body frame, shape (N, 3), by a complementary filter: the
    gyro's rotation, pulled towards the accelerometer's direction with time constant ``tau``
    (s), so the hull's roll and pitch in waves come from the gyro."""
    a = accel / np.linalg.norm(accel, axis=1, keepdims=True)
    k = step / tau
    out = np.empty_like(a)
    ux, uy, uz = a[0]
    for i, ((p, q, r), (ax, ay, az)) in enumerate(zip(gyro.tolist(), a.tolist())):
        # du/dt = u x omega (a fixed earth vector seen from the body), plus the pull
        ux, uy, uz = (ux + step * (uy * r - uz * q) + k * (ax - ux),
                      uy + step * (uz * p - ux * r) + k * (ay - uy),
                      uz + step * (ux * q - uy * p) + k * (az - uz))
        n = math.sqrt(ux * ux + uy * uy + uz * uz)
        ux, uy, uz = ux / n, uy / n, uz / n
        out[i] = ux, uy, uz
    return out


def _imu_rate(imu: ImuData, step: float, cutoff: float, lever_x: float, speed: float):
    r"""Low-passed rate of the yaw (rad/s) on a uniform grid of the IMU's clock.

    The Euler yaw rate :math:`\dot\psi = \omega\cdot u + \dot\phi\,\sin\theta` with
    :math:`u` the up direction in the body frame (:func:`_up`), :math:`\sin\theta = -u_x`
    and :math:`\phi = \operatorname{atan2}(u_y, u_z)`: the heading a compass or a course
    follows, where the gyro's vertical component alone differs by :math:`\dot\phi\sin\theta`,
    whose roll-pitch beat in waves falls into the low-pass band.  With ``lever_x`` (m), the course
    rate an antenna that far forward sees at ``speed`` (m/s): r + (x / U) dr/dt."""
    t = imu.t
    grid = np.arange(t[0] + step / 2, t[-1] - step / 2, step)
    if grid.size < 8:
        raise ValueError(f"the IMU record ({t[-1] - t[0]:.1f} s) is too short to estimate a time offset")
    gyro = _box_average(t, imu.gyro, grid, step)
    u = _up(gyro, _box_average(t, imu.accel, grid, step), step, _TILT_TAU)
    roll = np.unwrap(np.arctan2(u[:, 1], u[:, 2]))
    rate = np.einsum("ij,ij->i", gyro, u) - np.gradient(roll, step) * u[:, 0]
    r = _lowpass(rate, cutoff, step)
    if lever_x and speed > 0:
        r = r + (lever_x / speed) * np.gradient(r, step)
    return grid, r


def _gnss_rate(t: np.ndarray, east: np.ndarray, north: np.ndarray, step: float, cutoff: float,
               min_speed: float, max_gap: float):
    """Low-passed rate (rad/s, counter-clockwise) of the direction of (east, north) on a uniform
    grid of the GNSS times, and the mask of its usable samples (speed above ``min_speed``, no
    gap longer than ``max_gap`` s within one over ``cutoff`` of it)."""
    grid = np.arange(t[0], t[-1], step)
    e = _lowpass(np.interp(grid, t, east), cutoff, step)
    n = _lowpass(np.interp(grid, t, north), cutoff, step)
    speed2 = e * e + n * n
    rate = (e * np.gradient(n, step) - n * np.gradient(e, step)) / np.maximum(speed2, 1e-12)
    ok = speed2 > min_speed ** 2
    margin = 1.0 / cutoff
    for i in np.flatnonzero(np.diff(t) > max_gap):
        ok &= (grid < t[i] - margin) | (grid > t[i + 1] + margin)
    return grid, rate, ok


def _edges(n: int, step: float, cutoff: float) -> np.ndarray:
    """False within one over ``cutoff`` of either end (the low-pass's start and end)."""
    k = int(round(1.0 / (cutoff * step)))
    m = np.ones(n, bool)
    m[:k] = False
    m[max(n - k, 0):] = False
    return m


def _masked_pearson(f, mf, g, mg):
    """Pearson correlation of ``f[m]`` with ``g[n]`` over the pairs both masks keep, for every lag
    ``k = m - n``, by FFT; returns (lags, correlation, pairs)."""
    from scipy.signal import correlate, correlation_lags

    f = np.where(mf, f - f[mf].mean(), 0.0)
    g = np.where(mg, g - g[mg].mean(), 0.0)
    mf = mf.astype(float)
    mg = mg.astype(float)

    def c(a, b):
        return correlate(a, b, mode="full", method="fft")

    w = np.rint(c(mf, mg))
    sf, sg, sff, sgg, sfg = c(f, mg), c(mf, g), c(f * f, mg), c(mf, g * g), c(f, g)
    with np.errstate(invalid="ignore", divide="ignore"):
        wn = np.maximum(w, 1.0)
        cov = sfg - sf * sg / wn
        var = np.clip(sff - sf * sf / wn, 0.0, None) * np.clip(sgg - sg * sg / wn, 0.0, None)
        rho = np.where(var > 0, cov / np.sqrt(var), 0.0)
    return correlation_lags(f.size, g.size, mode="full"), rho, w


def _lobe(rho: np.ndarray, k: int) -> tuple[int, int]:
    """Indices of the first samples left and right of ``k`` below half the peak ``rho[k]``."""
    half = 0.5 * rho[k]
    below = np.flatnonzero(rho[:k] < half)
    left = int(below[-1]) if below.size else 0
    below = np.flatnonzero(rho[k + 1:] < half)
    right = k + 1 + int(below[0]) if below.size else rho.size - 1
    return left, right


def _second_peak(rho: np.ndarray, left: int, right: int) -> tuple[int, float]:
    """The highest local maximum of ``rho`` outside ``left..right`` (index, value; 0 when none
    is above 0).  The ends count as maxima when ``rho`` rises towards them."""
    pad = np.concatenate([[-np.inf], rho, [-np.inf]])
    is_max = (rho >= pad[:-2]) & (rho >= pad[2:]) & (rho > 0.0)
    is_max[left + 1:right] = False
    if not is_max.any():
        return -1, 0.0
    j = int(np.argmax(np.where(is_max, rho, -np.inf)))
    return j, float(rho[j])


def estimate_time_offset(imu: ImuData, gnss, search: tuple | None = None, *, lever_arm=(0.0, 0.0, 0.0),
                         use: str = "auto", cutoff: float = 0.05, step: float = 0.1, min_speed: float = 1.0,
                         max_gap: float = 5.0, min_turn_rate: float = float(np.radians(0.5)),
                         min_peak: float = 0.5, max_ambiguity: float = 0.8) -> TimeOffset:
    r"""Estimate the offset between the GNSS times and the IMU's clock from a manoeuvre.

    Method: the rate of turn is measured twice, by the IMU and by the GNSS.  The IMU's is the
    Euler yaw rate :math:`\dot\psi = \omega\cdot u + \dot\phi\sin\theta`, with :math:`u` the up
    direction in the body frame from a complementary filter (the gyro's rotation pulled
    towards the accelerometer's direction with a 10 s time constant), so the roll and pitch in
    waves come from the gyro.  The GNSS's is the rate of the true heading (HDT/THS) or of the
    direction of the velocity over ground (counter-clockwise, like the book's yaw).  Both are
    averaged onto grids of ``step`` s and low-passed alike (Butterworth, 2nd order, forwards and
    backwards, ``cutoff`` Hz: below the wave band, so the hull's yaw, roll and sway in waves
    drop out and only manoeuvres remain).  Their correlation coefficient (Pearson, over the
    overlapping samples, computed for every shift at once by FFT) is highest at the offset; a
    parabola through the three best shifts places it between grid points.  A constant gyro
    bias drops out of the correlation.

    Accuracy, measured on the synthetic records of ``tests/test_nmea.py`` (``turning_record``:
    600 s, IMU at 50 Hz with gyro noise 2e-3 rad/s and a 0.1 deg/s bias, waves of 4 deg roll,
    2 deg pitch and 1 deg yaw, two turns of 3 and 2 deg/s at 8 m/s, no drift angle; GNSS at 5 Hz
    with 0.05 m/s and 0.1 deg noise), 48 records at offsets drawn in -40..+40 s: from the course,
    error RMS 0.017 s, worst 0.041 s; from the heading, RMS 0.011 s, worst 0.029 s; the tests
    assert 0.1 s.  (With the gyro's vertical component alone instead of the Euler yaw rate, the
    roll-pitch beat made the errors up to 0.13 s.)  About 0.1 s of computing for such a record.

    Limits.  On a real hull the course lags the heading in a turn while the drift angle builds
    up, by about the drift angle over the rate of turn (some 1-2 s for 5 deg at 3 deg/s: an
    estimate, not measured here), and the estimate from the course takes that lag for clock
    offset: ``use="auto"`` therefore prefers the heading when the log has one.  An antenna
    ``lever_arm`` forward of the centre of rotation makes the course lead by about x / U; the
    IMU's rate is given that lead, r + (x/U) dr/dt with U the median speed, to first order: on
    the same records with the antenna 20 m forward (and 5 m up) the error is 2.35-2.39 s
    without the lever arm and 0.08-0.11 s with it (12 records).

    Parameters
    ----------
    imu : ImuData
        Gyro (rad/s) and accelerometer (m/s^2) samples on the IMU's clock (s).
    gnss : NmeaLog, GnssData or HeadingData
        The GNSS samples, with their times as read (for an `NmeaLog` read with any
        ``time_offset``: the result is the shift to add to them).
    search : tuple of float, optional
        Offsets to search (s), lo < hi.  Default: every offset at which at least half as many
        GNSS rate samples overlap the IMU record as at the best-placed one.
    lever_arm : 3 floats
        The antenna's position from the centre of rotation, body frame (m); only its forward
        part is used, for the course.
    use : {"auto", "heading", "course"}
        The GNSS rate to use: ``"auto"`` the heading when given, else the course.
    cutoff : float
        Low-pass cutoff (Hz), in (0, 0.5/step); below the wave band (waves: 0.05-0.3 Hz).
    step : float
        Grid step (s), in (0, 1].
    min_speed : float
        The course is used only where the low-passed speed exceeds it (m/s), >= 0.
    max_gap : float
        GNSS intervals longer than this (s) are gaps; the rate near them is not used.
    min_turn_rate : float
        The record must hold a GNSS rate of turn (low-passed) at least this far from its median
        (rad/s), > 0; default 0.5 deg/s.
    min_peak : float
        Smallest acceptable correlation, in (0, 1].
    max_ambiguity : float
        Largest acceptable ratio of the best correlation outside the peak to the peak, in (0, 1].

    Returns
    -------
    TimeOffset
        ``offset`` (s) and its quality: ``peak``, ``width``, ``ambiguity``.

    Raises
    ------
    ValueError
        One line asking for the offset to be given when the record has no manoeuvre (no rate of
        turn above ``min_turn_rate``), the GNSS and IMU records overlap too little, the
        correlation's peak is below ``min_peak``, another peak reaches ``max_ambiguity`` of it,
        or the best offset is at the edge of ``search``; or for a bad parameter.
    """
    from shipekf.core.validate import check_choice, check_range, check_vector

    check_choice("use", use, ("auto", "heading", "course"))
    step = check_range("step (s)", step, 0.0, 1.0, lo_open=True)
    cutoff = check_range("cutoff (Hz)", cutoff, 0.0, 0.5 / step, lo_open=True, hi_open=True)
    min_speed = check_range("min_speed (m/s)", min_speed, 0.0)
    max_gap = check_range("max_gap (s)", max_gap, 0.0, lo_open=True)
    min_turn_rate = check_range("min_turn_rate (rad/s)", min_turn_rate, 0.0, lo_open=True)
    min_peak = check_range("min_peak", min_peak, 0.0, 1.0, lo_open=True)
    max_ambiguity = check_range("max_ambiguity", max_ambiguity, 0.0, 1.0, lo_open=True)
    lever = check_vector("lever_arm (m)", lever_arm, 3, -200.0, 200.0)
    if search is not None:
        lo, hi = check_vector("search (s)", search, 2)
        if not lo < hi:
            raise ValueError(f"search = {tuple(search)!r} s must have lo < hi")
    if not isinstance(imu, ImuData):
        raise ValueError(f"imu must be an ImuData, got {type(imu).__name__}")
    velocity, heading = _gnss_parts(gnss)
    source = ("heading" if heading is not None else "course") if use == "auto" else use
    if source == "heading" and heading is None:
        raise ValueError("use = 'heading' but the GNSS data have no heading (HDT/THS)")
    if source == "course" and velocity is None:
        raise ValueError("use = 'course' but the GNSS data have no velocity (RMC/VTG)")
    if source == "heading":
        t, chi = heading.t, heading.heading
        grid_g, g, mg = _gnss_rate(t, np.sin(chi), np.cos(chi), step, cutoff, 0.0, max_gap)
        speed = 0.0
    else:
        t, v = velocity.t, velocity.velocity
        grid_g, g, mg = _gnss_rate(t, v[:, 0], v[:, 1], step, cutoff, min_speed, max_gap)
        speed = float(np.median(np.hypot(v[:, 0], v[:, 1])))
    if grid_g.size < 8:
        raise ValueError(f"the GNSS record ({t[-1] - t[0]:.1f} s) is too short to estimate a time offset; {_ASK}")
    mg &= _edges(grid_g.size, step, cutoff)
    if not mg.any():
        raise ValueError(f"no GNSS {source} rate is usable (speed below {min_speed:g} m/s throughout, or too "
                         f"short a record); {_ASK}")
    turn = float(np.max(np.abs(g[mg] - np.median(g[mg]))))
    if turn < min_turn_rate:
        raise ValueError(f"no manoeuvre to correlate on: the {source} rate of turn stays within "
                         f"{np.degrees(turn):.2f} deg/s of its median (needs {np.degrees(min_turn_rate):.2f}); {_ASK}")
    grid_i, f = _imu_rate(imu, step, cutoff, lever[0] if source == "course" else 0.0, speed)
    mf = _edges(grid_i.size, step, cutoff)
    lags, rho, pairs = _masked_pearson(f, mf, g, mg)
    shifts = grid_i[0] - grid_g[0] + lags * step
    keep = pairs >= max(0.5 * pairs.max(), 8)
    if search is not None:
        keep &= (shifts >= lo) & (shifts <= hi)
    if keep.sum() < 3:
        raise ValueError(f"the GNSS and IMU records overlap too little to estimate the time offset"
                         + (f" within search = ({lo:g}, {hi:g}) s" if search is not None else "") + f"; {_ASK}")
    idx = np.flatnonzero(keep)
    i0, i1 = idx[0], idx[-1]
    rho_s = np.where(keep, rho, -1.0)
    k = int(np.argmax(rho_s))
    span = (float(shifts[i0]), float(shifts[i1]))
    peak = float(rho[k])
    if peak < min_peak:
        raise ValueError(f"the gyro's and the GNSS {source} rates do not correlate (best {peak:.2f} at "
                         f"{shifts[k]:+.1f} s; needs {min_peak:g}); {_ASK}")
    if k in (i0, i1) or not keep[k - 1] or not keep[k + 1]:
        raise ValueError(f"the best time offset is at the edge of the search range {span[0]:+.1f}..{span[1]:+.1f} s "
                         f"(correlation {peak:.2f}); {_ASK}")
    left, right = _lobe(rho_s, k)
    j, second = _second_peak(rho_s, left, right)
    ambiguity = second / peak
    if ambiguity > max_ambiguity:
        raise ValueError(f"the time offset is ambiguous: correlation {peak:.2f} at {shifts[k]:+.1f} s and "
                         f"{second:.2f} at {shifts[j]:+.1f} s (allowed ratio {max_ambiguity:g}); {_ASK}")
    a, b, c = rho[k - 1], rho[k], rho[k + 1]
    den = a - 2 * b + c
    frac = 0.5 * (a - c) / den if den < 0 else 0.0
    return TimeOffset(offset=float(shifts[k] + frac * step), peak=peak, width=float((right - left) * step),
                      ambiguity=float(ambiguity), source=source, overlap=float(pairs[k] * step), search=span)


def _gnss_parts(gnss):
    """(GnssData or None, HeadingData or None) of an NmeaLog, a GnssData or a HeadingData."""
    if isinstance(gnss, NmeaLog):
        return gnss.gnss, gnss.heading
    if isinstance(gnss, GnssData):
        return gnss, None
    if isinstance(gnss, HeadingData):
        return None, gnss
    raise ValueError(f"gnss must be an NmeaLog, GnssData or HeadingData, got {type(gnss).__name__}")
