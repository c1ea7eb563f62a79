r"""Reading recorded IMU logs: BROAD trials and Xsens MT Manager text exports.

BROAD
-----
The Berlin Robust Orientation Estimation Assessment Dataset (Laidig et al., *Data* 6(7):72,
2021) stores each trial as MATLAB v5 (``.mat``) with ``imu_gyr`` (N,3) rad/s, ``imu_acc``
(N,3) m/s^2 (z up: a resting sensor reads +9.81 on z), ``imu_mag`` (N,3) uT, ``opt_quat``
(N,4) ``[w, x, y, z]`` of the IMU relative to an East-North-Up frame (NaN where the optical
markers were hidden), ``movement`` (N,1) and ``sampling_rate``.  :func:`read_broad` reads
that, or the compressed ``.npz`` form the book ships in ``data/broad/`` (same arrays,
:func:`save_broad`).  Samples are uniform: ``t = arange(N) / sampling_rate``.

Xsens MT Manager export
-----------------------
A text file of ``//`` comment lines, then a tab-separated header row and tab-separated data
rows.  :func:`read_xsens` needs the columns ``PacketCounter``, ``SampleTimeFine`` (ticks of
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

from .imu_data import ImuData

WRAP = 2**32
"""Range of the 32-bit SampleTimeFine counter (ticks)."""
TICK = 1e-6
"""Default SampleTimeFine tick (s): 1 MHz."""
GAP_FACTOR = 1.5
"""An interval longer than this times the median interval is reported as a gap."""
BROAD_FIELDS = ("imu_gyr", "imu_acc", "opt_quat", "movement", "sampling_rate")
"""Fields every BROAD trial must have (``imu_mag`` and ``info`` are optional)."""
XSENS_REQUIRED = ("PacketCounter", "SampleTimeFine", "Acc_X", "Acc_Y", "Acc_Z",
                  "Gyr_X", "Gyr_Y", "Gyr_Z")
XSENS_MAG = ("Mag_X", "Mag_Y", "Mag_Z")
DATA_DIR = Path(__file__).resolve().parent.parent / "data" / "broad"
"""The BROAD trials shipped with the book (``data/broad`` of the repository)."""


@dataclass(frozen=True, eq=False)
class Recording:
    """A recorded trial with its optical reference.

    Attributes
    ----------
    imu : ImuData
        Gyro (rad/s), accelerometer (m/s^2), magnetometer (uT, or None) and times (s).
    quat_ref : ndarray, shape (N, 4)
        Reference orientation ``[w, x, y, z]`` (body to ENU earth); rows of NaN where the
        reference is missing.
    movement : ndarray of bool, shape (N,)
        Samples to score (the benchmark's movement phases).
    fs : float
        Sampling rate (Hz) as stored in the file (285.714 Hz = 2000/7 for BROAD).
    name : str
        The trial's name (file stem).
    info : str
        The file's description text ("" if none).
    """

    imu: ImuData
    quat_ref: np.ndarray
    movement: np.ndarray
    fs: float
    name: str = ""
    info: str = ""

    def __len__(self) -> int:
        return len(self.imu)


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

    Attributes (beyond `ImuData`'s)
    -------------------------------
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


# ----------------------------------------------------------------------------------- BROAD
def _broad_arrays(path: Path) -> dict:
    suffix = path.suffix.lower()
    try:
        with open(path, "rb") as fh:
            head = fh.read(8)
    except OSError as exc:
        raise ValueError(f"cannot read {str(path)!r}: {exc.strerror or exc}") from None
    if suffix == ".npz" or head.startswith(b"PK"):
        try:
            with np.load(path, allow_pickle=False) as z:
                return {k: z[k] for k in z.files}
        except Exception as exc:  # zipfile, pickle or format errors: one message
            raise ValueError(f"{str(path)!r} is not a readable .npz file: {exc}") from None
    if suffix == ".mat" or head.startswith(b"MATLAB"):
        from scipy import io as sio
        try:
            d = sio.loadmat(path)
        except Exception as exc:
            raise ValueError(f"{str(path)!r} is not a readable MATLAB file: {exc}") from None
        return {k: v for k, v in d.items() if not k.startswith("__")}
    raise ValueError(f"{str(path)!r}: unknown BROAD format {suffix or '(no extension)'!r}; "
                     "allowed: .mat (the dataset's) or .npz (shipekf.io.save_broad)")


def _as_text(v) -> str:
    a = np.asarray(v)
    if a.size == 0:
        return ""
    return str(a.ravel()[0]) if a.dtype.kind in "US" else ""


def read_broad(path) -> Recording:
    """Read a BROAD trial from its ``.mat`` file or the book's ``.npz`` copy.

    Raises
    ------
    ValueError
        Naming the file and the field that is missing, has the wrong shape or holds
        non-finite IMU samples.
    """
    path = Path(path)
    d = _broad_arrays(path)
    where = str(path)
    missing = [k for k in BROAD_FIELDS if k not in d]
    if missing:
        raise ValueError(f"{where}: missing BROAD field(s) {', '.join(map(repr, missing))}")
    fs = np.asarray(d["sampling_rate"], dtype=float).ravel()
    if fs.size != 1 or not np.isfinite(fs[0]) or fs[0] <= 0:
        raise ValueError(f"{where}: sampling_rate must be one positive number, got {d['sampling_rate']!r}")
    arrays = {}
    for key, width in (("imu_gyr", 3), ("imu_acc", 3), ("imu_mag", 3), ("opt_quat", 4)):
        if key not in d:
            continue
        a = np.ascontiguousarray(d[key], dtype=float)
        if a.ndim != 2 or a.shape[1] != width:
            raise ValueError(f"{where}: field {key!r} must have shape (N, {width}), got {a.shape}")
        arrays[key] = a
    n = arrays["imu_gyr"].shape[0]
    for key, a in arrays.items():
        if a.shape[0] != n:
            raise ValueError(f"{where}: field {key!r} has {a.shape[0]} rows, imu_gyr has {n}")
        if key != "opt_quat":
            bad = np.flatnonzero(~np.isfinite(a).all(axis=1))
            if bad.size:
                raise ValueError(f"{where}: field {key!r} has non-finite values at sample {int(bad[0])}")
    mv = np.asarray(d["movement"]).reshape(-1)
    if mv.shape != (n,):
        raise ValueError(f"{where}: field 'movement' must have {n} elements, got {np.asarray(d['movement']).shape}")
    t = np.arange(n) / fs[0]
    imu = ImuData(t, arrays["imu_gyr"], arrays["imu_acc"], arrays.get("imu_mag"))
    return Recording(imu=imu, quat_ref=arrays["opt_quat"], movement=mv.astype(bool),
                     fs=float(fs[0]), name=path.stem, info=_as_text(d.get("info", "")))


def shipped_broad(folder=None) -> dict:
    """The book's BROAD trials: ``{name: Recording}``, sorted by name, from ``folder``
    (default :data:`DATA_DIR`)."""
    folder = DATA_DIR if folder is None else Path(folder)
    files = sorted(folder.glob("*.npz"))
    if not files:
        raise ValueError(f"no BROAD trials (.npz) in {str(folder)!r}")
    return {p.stem: read_broad(p) for p in files}


def save_broad(rec: Recording, path) -> Path:
    """Write a `Recording` as the compressed ``.npz`` that :func:`read_broad` reads back
    exactly (float64 arrays, ``movement`` as uint8)."""
    from .io_utils import atomic_path

    path = Path(path)
    arrays = {"imu_gyr": rec.imu.gyro, "imu_acc": rec.imu.accel, "opt_quat": rec.quat_ref,
              "movement": rec.movement.astype(np.uint8), "sampling_rate": np.array(rec.fs),
              "info": np.array(rec.info)}
    if rec.imu.mag is not None:
        arrays["imu_mag"] = rec.imu.mag
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **arrays)
    return path


# ----------------------------------------------------------------------------------- Xsens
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
    from ._validate import check_range

    tick = check_range("tick", tick, 0.0, 1.0, lo_open=True)
    path = Path(path)
    where = str(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ValueError(f"cannot read {where!r}: {exc.strerror or exc}") from None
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
