r"""Reading Xsens MT Manager text exports.

A text file of ``//`` comment lines, then a tab-separated header row and tab-separated data
rows.  :func:`~shipekf.read_xsens` needs the columns ``PacketCounter``, ``SampleTimeFine`` (ticks of
:data:`TICK` = 1 us by default, as the Xsens DOT manual gives them, wrapping at
:math:`2^{32}`; some sources give 10 kHz ticks for the MTi family, so the tick is a
parameter), ``Acc_X``..``Acc_Z`` (m/s^2) and ``Gyr_X``..``Gyr_Z``
(rad/s); ``Mag_X``..``Mag_Z`` (normalised to the field at Xsens) are read when all three are
present.  Other columns are ignored.

``SampleTimeFine`` is unwrapped: a step back is taken as a wrap of the 32-bit counter only
when it is shorter than half the counter's range forwards (:data:`WRAP`/2 ticks, 35.8 min);
any other step that is not strictly forwards is an error.  Every problem raises
``ValueError`` naming the file and the line (1-based) or column: a missing header or column,
a row with a wrong number of fields, a value that is not a finite number, a time stamp that
repeats or goes back.  Gaps (an interval longer than :data:`GAP_FACTOR` times the median)
are never bridged silently: they give a :class:`UserWarning` and are listed in
``XsensImu.gaps``; the filters integrate across them with the gap's own interval.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np

from shipekf.core.files import read_bytes
from shipekf.sensors.imu_data import ImuData

WRAP = 2**32
"""Range of the 32-bit SampleTimeFine counter (ticks)."""


TICK = 1e-6
"""Default SampleTimeFine tick (s), 1 MHz."""


GAP_FACTOR = 1.5
"""An interval longer than this times the median interval is reported as a gap."""


XSENS_REQUIRED = ("PacketCounter", "SampleTimeFine", "Acc_X", "Acc_Y", "Acc_Z",
                  "Gyr_X", "Gyr_Y", "Gyr_Z")


XSENS_MAG = ("Mag_X", "Mag_Y", "Mag_Z")


class Gap(NamedTuple):
    """One gap in a log's time stamps."""

    sample: int
    """Index of the first sample after the gap."""
    line: int
    """Its line in the file (1-based)."""
    t: float
    """Time of the sample before the gap (s from the first sample)."""
    dt: float
    """Length of the interval (s)."""


@dataclass(frozen=True, eq=False)
class XsensImu(ImuData):
    """`ImuData` read from an Xsens export, with what the reader found.

    It has the attributes of `ImuData`, and these:

    Attributes
    ----------
    gaps : tuple of Gap
        Intervals longer than ``GAP_FACTOR`` times the median (empty when there are none).
    packet_counter : ndarray (N,) or None
        The ``PacketCounter`` column as read.
    source : str
        The file it was read from.
    """

    gaps: tuple = ()
    packet_counter: np.ndarray | None = field(default=None, repr=False)
    source: str = ""


def _parse_float(text: str, where: str, lineno: int, col: str) -> float:
    s = text.strip()
    if not s:
        raise ValueError(f"{where}, line {lineno}: column {col!r} is empty")
    try:
        v = float(s)
    except ValueError:
        raise ValueError(f"{where}, line {lineno}: column {col!r} = {s!r} is not a number") from None
    if not np.isfinite(v):
        raise ValueError(f"{where}, line {lineno}: column {col!r} = {s!r} is not finite")
    return v


def read_xsens(path, tick: float = TICK) -> XsensImu:
    """Read an Xsens MT Manager text export (module docstring).

    Parameters
    ----------
    path : str or Path
    tick : float
        Length of one SampleTimeFine tick (s), > 0; default 1e-6.

    Returns
    -------
    XsensImu
        An `ImuData` (t from 0 s, gyro rad/s, accel m/s^2, mag when present) with ``gaps``,
        ``packet_counter`` and ``source``.

    Raises
    ------
    ValueError
        Naming the file and the offending line or column.
    """
    from shipekf.core.validate import check_range

    tick = check_range("tick", tick, 0.0, 1.0, lo_open=True)
    path = Path(path)
    raw, where = read_bytes(path)
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ValueError(f"{where}: not a text file (byte {exc.start} is not UTF-8)") from None
    lines = text.splitlines()
    header_at = None
    for i, line in enumerate(lines):
        s = line.strip()
        if not s or s.startswith("//"):
            continue
        header_at = i
        break
    if header_at is None:
        raise ValueError(f"{where}: no header row (only comment or blank lines)")
    names = [c.strip() for c in lines[header_at].rstrip("\r\n").split("\t")]
    while names and not names[-1]:
        names.pop()
    if len(names) < 2:
        raise ValueError(f"{where}, line {header_at + 1}: header is not tab-separated: {lines[header_at][:60]!r}")
    dup = sorted({c for c in names if names.count(c) > 1 and c})
    if dup:
        raise ValueError(f"{where}, line {header_at + 1}: duplicated column(s) {', '.join(map(repr, dup))}")
    missing = [c for c in XSENS_REQUIRED if c not in names]
    if missing:
        raise ValueError(f"{where}, line {header_at + 1}: missing column(s) {', '.join(map(repr, missing))}")
    mag_present = [c for c in XSENS_MAG if c in names]
    if mag_present and len(mag_present) != 3:
        absent = [c for c in XSENS_MAG if c not in names]
        raise ValueError(f"{where}, line {header_at + 1}: missing column(s) {', '.join(map(repr, absent))} "
                         f"(the other magnetometer columns are present)")
    wanted = list(XSENS_REQUIRED) + (list(XSENS_MAG) if mag_present else [])
    idx = [names.index(c) for c in wanted]
    rows, linenos = [], []
    for i in range(header_at + 1, len(lines)):
        line = lines[i]
        s = line.strip()
        if not s or s.startswith("//"):
            continue
        fields = line.rstrip("\r\n").split("\t")
        if len(fields) > len(names) and any(f.strip() for f in fields[len(names):]):
            raise ValueError(f"{where}, line {i + 1}: {len(fields)} fields, the header has {len(names)}")
        if len(fields) < max(idx) + 1:
            raise ValueError(f"{where}, line {i + 1}: {len(fields)} fields, the header has {len(names)}")
        rows.append([_parse_float(fields[j], where, i + 1, c) for j, c in zip(idx, wanted)])
        linenos.append(i + 1)
    if len(rows) < 2:
        raise ValueError(f"{where}: {len(rows)} data row(s); at least 2 are needed")
    data = np.array(rows)
    linenos = np.array(linenos)
    ticks = data[:, 1]
    bad = np.flatnonzero((ticks < 0) | (ticks >= WRAP) | (ticks != np.round(ticks)))
    if bad.size:
        k = int(bad[0])
        raise ValueError(f"{where}, line {linenos[k]}: column 'SampleTimeFine' = {ticks[k]:.17g} is not a "
                         f"32-bit tick count")
    step = np.diff(ticks)
    wrapped = (step < 0) & (step + WRAP < WRAP // 2)
    step = np.where(wrapped, step + WRAP, step)
    back = np.flatnonzero(step <= 0)
    if back.size:
        k = int(back[0]) + 1
        what = "repeats" if step[k - 1] == 0 else "goes back from"
        raise ValueError(f"{where}, line {linenos[k]}: time stamp SampleTimeFine = {int(ticks[k])} {what} "
                         f"{int(ticks[k - 1])} on line {linenos[k - 1]}")
    t = np.concatenate([[0.0], np.cumsum(step)]) * tick
    dt = np.diff(t)
    med = float(np.median(dt))
    gap_at = np.flatnonzero(dt > GAP_FACTOR * med)
    gaps = tuple(Gap(sample=int(k + 1), line=int(linenos[k + 1]), t=float(t[k]), dt=float(dt[k]))
                 for k in gap_at)
    if gaps:
        first = gaps[0]
        warnings.warn(f"{where}: {len(gaps)} gap(s) in the time stamps (interval > {GAP_FACTOR:g} x the "
                      f"median {med * 1e3:.4g} ms), first before line {first.line} (t = {first.t:.4f} s, "
                      f"{first.dt * 1e3:.4g} ms); not bridged: listed in .gaps", UserWarning, stacklevel=2)
    mag = data[:, 8:11] if mag_present else None
    return XsensImu(t=t, gyro=data[:, 5:8], accel=data[:, 2:5], mag=mag, gaps=gaps,
                    packet_counter=data[:, 0].copy(), source=where)
