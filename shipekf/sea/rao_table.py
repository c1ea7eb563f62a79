r"""RAO tables from seakeeping codes: WAMIT's motion output (``.4``) and a plain CSV form.

A response amplitude operator (RAO) table gives, per wave period :math:`T`, wave heading
:math:`\beta` and mode :math:`i` (1-6: surge, sway, heave, roll, pitch, yaw), the complex
response :math:`\Xi_i` to a regular wave of unit amplitude :math:`A`; the motion is
:math:`\operatorname{Re}\{A\,\Xi_i\,e^{i\omega t}\}`, phase relative to the incident wave at the
origin of the body axes.  :class:`shipekf.RaoTable` holds it in SI: translations in m/m, rotations in
rad/m.

*WAMIT's* ``.4`` file (WAMIT user manual, chapter 4, "motions of the body") has one line per
(period, heading, mode), ``PER BETA I |Xi| phase Re(Xi) Im(Xi)``, with the phase in degrees and
the values non-dimensional: :math:`\bar\Xi_i = \Xi_i/A` for the translations (i = 1-3) and
:math:`\bar\Xi_i = \Xi_i/(A/L)` for the rotations (i = 4-6), :math:`L` being the length scale
``ULEN`` of the run.  So the rotations in rad/m are :math:`\bar\Xi_i / L`.  Two periods are
special: ``PER = 0`` is the infinite period (zero frequency) and a negative ``PER`` the zero
period (infinite frequency); :attr:`shipekf.RaoTable.period` holds them as ``inf`` and ``0``.
:func:`shipekf.read_wamit_rao` keeps the file's real and imaginary parts exactly (the ``|Xi|`` and
phase columns only check them).

The *CSV form* (:func:`shipekf.read_rao_csv`, :meth:`shipekf.RaoTable.to_csv`) has the columns
``period_s, heading_deg, mode, amplitude, phase_deg``, one row per (period, heading, mode),
``mode`` 1-6 or its name, ``amplitude`` in m/m or rad/m: a table any other code (Nemoh,
Capytaine, OrcaWave, ...) can be exported to.  The conventions (axes, heading, phase sign) are
the file's; the table does not change them.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from shipekf.core.files import atomic_path
from shipekf.core.validate import check_range
from shipekf.sea.waves import encounter_frequency

__all__ = ["TANKER_RAO", "MODES", "PHASE_CHECK_MIN", "RaoTable", "read_wamit_rao", "read_rao_csv", "table_transfer"]

TANKER_RAO = Path(__file__).resolve().parents[2] / "data" / "rao" / "mss-tanker" / "tanker.4"
"""The shipped WAMIT RAO file of a 246 m tanker (Fossen's MSS, MIT licence; its README is beside it)."""

MODES = ("surge", "sway", "heave", "roll", "pitch", "yaw")
"""The six modes, in WAMIT's order (index + 1 is its mode number)."""

_CSV_COLUMNS = ("period_s", "heading_deg", "mode", "amplitude", "phase_deg")


@dataclass(frozen=True, eq=False)
class RaoTable:
    """A motion RAO table in SI units.

    Attributes
    ----------
    period : ndarray, shape (P,)
        Wave periods (s), ascending; ``0`` is the zero period (infinite frequency) and
        ``inf`` the infinite period (zero frequency), where a file has them.
    heading_deg : ndarray, shape (H,)
        Wave headings (deg), ascending, in the file's convention.
    rao : ndarray, shape (P, H, 6), complex
        :math:`\\Xi_i` per unit wave amplitude: surge, sway, heave in m/m; roll, pitch, yaw
        in rad/m.
    source : str
        Where the table was read from.
    """

    period: np.ndarray
    heading_deg: np.ndarray
    rao: np.ndarray
    source: str = ""

    def __post_init__(self):
        p = np.asarray(self.period, dtype=float)
        h = np.asarray(self.heading_deg, dtype=float)
        r = np.asarray(self.rao, dtype=complex)
        if p.ndim != 1 or h.ndim != 1 or r.shape != (p.size, h.size, 6):
            raise ValueError(f"rao must have shape (len(period), len(heading_deg), 6) = "
                             f"({p.size}, {h.size}, 6), got {r.shape}")
        if p.size < 1 or np.any(np.isnan(p)) or np.any(p < 0) or np.any(np.diff(p) <= 0):
            raise ValueError("period must be non-empty, >= 0 and strictly ascending (s)")
        if h.size < 1 or not np.all(np.isfinite(h)) or np.any(np.diff(h) <= 0):
            raise ValueError("heading_deg must be non-empty, finite and strictly ascending")
        if not np.all(np.isfinite(r)):
            raise ValueError("rao holds a non-finite value")
        for name, value in (("period", p), ("heading_deg", h), ("rao", r)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @property
    def omega(self) -> np.ndarray:
        """Wave frequencies :math:`2\\pi/T` (rad/s), shape (P,), descending (``inf`` for the
        zero period, 0 for the infinite one)."""
        with np.errstate(divide="ignore"):
            return np.where(self.period == 0.0, np.inf, 2.0 * np.pi / self.period)

    def mode(self, name) -> np.ndarray:
        """The (P, H) complex RAO of one mode, by name (``"roll"``) or WAMIT number (1-6)."""
        return self.rao[:, :, _mode_index(name, "mode")]

    def to_csv(self, path) -> Path:
        """Write the table in the CSV form (module docstring); nothing half-written on failure.

        Amplitudes and phases are written with 17 significant digits, so :func:`read_rao_csv`
        gives back the same complex values to rounding (about 1e-15 relative).
        """
        path = Path(path)
        with atomic_path(path) as tmp:
            with open(tmp, "w", newline="", encoding="utf-8") as f:
                w = csv.writer(f)
                w.writerow(_CSV_COLUMNS)
                for i, per in enumerate(self.period):
                    for j, beta in enumerate(self.heading_deg):
                        for k in range(6):
                            x = self.rao[i, j, k]
                            w.writerow([repr(float(per)), repr(float(beta)), k + 1,
                                        f"{abs(x):.17g}", f"{math.degrees(np.angle(x)):.17g}"])
        return path


def _mode_index(value, where: str) -> int:
    text = str(value).strip().lower()
    if text in MODES:
        return MODES.index(text)
    try:
        number = float(text)
    except ValueError:
        number = math.nan
    if number.is_integer() and 1 <= number <= 6:
        return int(number) - 1
    raise ValueError(f"{where} = {value!r} is not a mode; allowed: 1-6 or one of {', '.join(MODES)}")


def _assemble(entries: dict, source: str, what: str) -> RaoTable:
    """A RaoTable from ``{(period, heading, mode index): complex}``; every combination must be there."""
    if not entries:
        raise ValueError(f"{source}: no {what} rows")
    periods = sorted({k[0] for k in entries})
    headings = sorted({k[1] for k in entries})
    rao = np.full((len(periods), len(headings), 6), np.nan, dtype=complex)
    pi = {p: n for n, p in enumerate(periods)}
    hi = {h: n for n, h in enumerate(headings)}
    for (p, h, k), x in entries.items():
        rao[pi[p], hi[h], k] = x
    missing = np.argwhere(np.isnan(rao.real))
    if missing.size:
        i, j, k = missing[0]
        raise ValueError(f"{source}: no row for period {periods[i]:g} s, heading {headings[j]:g} deg, "
                         f"mode {k + 1} ({MODES[k]}); {len(missing)} (period, heading, mode) "
                         f"combinations are missing")
    return RaoTable(np.array(periods), np.array(headings), rao, source)


def read_wamit_rao(path, ulen: float = 1.0) -> RaoTable:
    """Read WAMIT's motion RAO file (``.4``) into a :class:`RaoTable` (module docstring).

    Parameters
    ----------
    path : str or Path
        The ``.4`` file.
    ulen : float
        WAMIT's length scale ``ULEN`` of the run (m), > 0: the rotations are divided by it.

    Returns
    -------
    RaoTable
        Periods ascending (``PER = 0`` as ``inf``, ``PER < 0`` as 0), headings ascending,
        values :math:`\\operatorname{Re} + i\\operatorname{Im}` of the file, rotations / ``ulen``.

    Raises
    ------
    ValueError
        A missing file; a line that does not hold 7 numbers, a mode outside 1-6, a
        (period, heading, mode) given twice, ``|Xi|`` or the phase inconsistent with the real
        and imaginary parts, or an incomplete grid: one line naming the file, the line and
        the column.
    """
    ulen = check_range("ulen", ulen, 0.0, None, lo_open=True)
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"WAMIT file {str(path)!r} does not exist")
    names = ("PER", "BETA", "I", "|Xi|", "phase", "Re(Xi)", "Im(Xi)")
    entries: dict = {}
    for where, fields in wamit_rows(path, (7,), " ".join(names)):
        per, beta, mode, amp, phase, re, im = (wamit_number(text, where, col, name) for col, (text, name)
                                                in enumerate(zip(fields, names), start=1))
        if not (mode.is_integer() and 1 <= mode <= 6):
            raise ValueError(f"{where}: column 3 (I) = {fields[2]!r} is not a mode; allowed: 1-6")
        _check_polar(where, amp, phase, re, im)
        period = math.inf if per == 0.0 else (0.0 if per < 0.0 else per)
        k = int(mode) - 1
        key = (period, beta, k)
        if key in entries:
            raise ValueError(f"{where}: period {per:g} s, heading {beta:g} deg, mode {k + 1} given twice")
        scale = 1.0 if k < 3 else 1.0 / ulen
        entries[key] = complex(re, im) * scale
    return _assemble(entries, str(path), "RAO")


def wamit_rows(path: Path, columns: tuple, header: str):
    """Yield ``(where, fields)`` for each non-blank line of a WAMIT numeric file.

    ``where`` is ``"name:line"``; a line whose number of fields is not in ``columns`` raises
    ``ValueError`` naming it and the expected ``header``.
    """
    with open(path, encoding="utf-8", errors="replace") as f:
        for lineno, line in enumerate(f, start=1):
            fields = line.split()
            if not fields:
                continue
            where = f"{path.name}:{lineno}"
            if len(fields) not in columns:
                expected = " or ".join(str(c) for c in columns)
                raise ValueError(f"{where}: {len(fields)} columns, expected {expected} ({header})")
            yield where, fields


def wamit_number(text: str, where: str, col: int, name: str) -> float:
    """One field of a WAMIT file as a finite float (Fortran ``D`` exponents too), or a
    ``ValueError`` naming the line, the column and its name."""
    try:
        v = float(text.replace("D", "E").replace("d", "e"))
    except ValueError:
        raise ValueError(f"{where}: column {col} ({name}) = {text!r} is not a number") from None
    if not math.isfinite(v):
        raise ValueError(f"{where}: column {col} ({name}) = {text!r} is not finite")
    return v


PHASE_CHECK_MIN = 1e-9
"""Below this ``|Xi|`` (non-dimensional) a line's printed phase is not checked: such values are
numerical zeros (roll and sway in head or following seas, say), whose phase WAMIT prints
arbitrarily."""


def _check_polar(where: str, amp: float, phase_deg: float, re: float, im: float) -> None:
    """|Xi| and the phase must match Re and Im to the precision the file prints (7 digits)."""
    mag = math.hypot(re, im)
    if abs(mag - amp) > 2e-5 * max(amp, mag) + 1e-30:
        raise ValueError(f"{where}: column 4 (|Xi|) = {amp!r} does not match |Re + i Im| = {mag!r}")
    if amp >= PHASE_CHECK_MIN:
        d = (math.degrees(math.atan2(im, re)) - phase_deg + 180.0) % 360.0 - 180.0
        if abs(d) > 0.01:
            raise ValueError(f"{where}: column 5 (phase) = {phase_deg!r} deg does not match "
                             f"atan2(Im, Re) = {math.degrees(math.atan2(im, re))!r} deg")


def read_rao_csv(path) -> RaoTable:
    """Read the CSV form (module docstring) into a :class:`RaoTable`.

    Parameters
    ----------
    path : str or Path
        A CSV file with the header ``period_s, heading_deg, mode, amplitude, phase_deg``
        (any column order, extra columns ignored); ``period_s`` ``inf`` for the infinite
        period, 0 for the zero period.

    Returns
    -------
    RaoTable

    Raises
    ------
    ValueError
        A missing file or column; a value that is not a number, a negative period or
        amplitude, an unknown mode, a row given twice or an incomplete grid: one line naming
        the file, the line and the column.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"RAO table {str(path)!r} does not exist")
    entries: dict = {}
    with open(path, newline="", encoding="utf-8") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if header is None:
            raise ValueError(f"{path.name}: empty file; expected the header {', '.join(_CSV_COLUMNS)}")
        header = [h.strip() for h in header]
        missing = [c for c in _CSV_COLUMNS if c not in header]
        if missing:
            raise ValueError(f"{path.name}:1: missing column(s) {', '.join(missing)}; "
                             f"expected {', '.join(_CSV_COLUMNS)}")
        col = {c: header.index(c) for c in _CSV_COLUMNS}
        for lineno, row in enumerate(reader, start=2):
            if not row or all(not x.strip() for x in row):
                continue
            where = f"{path.name}:{lineno}"
            if len(row) < len(header):
                raise ValueError(f"{where}: {len(row)} columns, expected {len(header)}")
            values = {}
            for name in ("period_s", "heading_deg", "amplitude", "phase_deg"):
                text = row[col[name]].strip()
                try:
                    values[name] = float(text)
                except ValueError:
                    raise ValueError(f"{where}: column {col[name] + 1} ({name}) = {text!r} is not a number") from None
            per, beta, amp, phase = (values[n] for n in ("period_s", "heading_deg", "amplitude", "phase_deg"))
            if math.isnan(per) or per < 0.0:
                raise ValueError(f"{where}: column {col['period_s'] + 1} (period_s) = {per!r}; allowed: >= 0 or inf")
            for name, v in (("heading_deg", beta), ("amplitude", amp), ("phase_deg", phase)):
                if not math.isfinite(v):
                    raise ValueError(f"{where}: column {col[name] + 1} ({name}) = {v!r} is not finite")
            if amp < 0.0:
                raise ValueError(f"{where}: column {col['amplitude'] + 1} (amplitude) = {amp!r}; allowed: >= 0")
            k = _mode_index(row[col["mode"]], f"{where}: column {col['mode'] + 1} (mode)")
            key = (per, beta, k)
            if key in entries:
                raise ValueError(f"{where}: period {per:g} s, heading {beta:g} deg, mode {k + 1} given twice")
            entries[key] = amp * complex(math.cos(math.radians(phase)), math.sin(math.radians(phase)))
    return _assemble(entries, str(path), "RAO")


_BOOK_ROWS = (3, 4, 5, 0, 1, 2)
"""Table mode index of each row of the book's transfer functions (roll, pitch, yaw, x, y, z)."""
_MIRROR_SIGN = np.array([-1.0, 1.0, -1.0, 1.0, -1.0, 1.0])
"""Sign of each book row when the heading is mirrored about the bow (port-starboard symmetry):
roll, yaw and sway change sign."""


def table_transfer(table: RaoTable, f, heading_deg: float, speed: float = 0.0) -> np.ndarray:
    """The ship's transfer functions from an RAO table, in the book's rows, shape (6, K).

    Rows: roll, pitch, yaw (rad/m), surge x, sway y, heave z (m/m), as
    :func:`shipekf.sea.ship.transfer` returns them, for deep-water waves of frequency ``f``.

    * *Heading.*  The table's headings are the book's beta (direction the waves travel,
      relative to the bow; 0 following, 180 head seas), as WAMIT's are.  The complex values
      are interpolated linearly between the two nearest tabulated headings.  A heading
      above 180 deg is mirrored, beta' = 360 - beta, with roll, yaw and sway changing sign:
      this assumes a hull symmetric about its centre plane, and needs the table to span 0-180
      deg.
    * *Frequency.*  Each value is taken at the encounter frequency
      :math:`\\omega_e = \\omega - \\omega^2 U\\cos\\beta/g`
      (:func:`shipekf.sea.waves.encounter_frequency`), interpolated linearly in frequency on
      the complex values; a negative :math:`\\omega_e` gives the complex conjugate of the value
      at :math:`|\\omega_e|`.  Above the table's highest frequency the response is zero; below
      its lowest (when the table has no infinite period) it is the long-wave limit, the lowest
      frequency's translations and its rotations scaled by :math:`(\\omega_e/\\omega_{min})^2`,
      since a hull that follows long waves turns with their slope :math:`k = \\omega^2/g`.

    Parameters
    ----------
    table : RaoTable
    f : array_like, shape (K,)
        Wave frequencies (Hz), >= 0.
    heading_deg : float
        Wave heading beta (deg), in [0, 360).
    speed : float
        Ship speed U (m/s), >= 0.

    Returns
    -------
    ndarray, shape (6, K), complex
    """
    beta = check_range("heading_deg", heading_deg, 0.0, 360.0, hi_open=True)
    speed = check_range("speed", speed, 0.0, None)
    f = np.asarray(f, dtype=float)
    if f.ndim != 1 or np.any(~np.isfinite(f)) or np.any(f < 0):
        raise ValueError("f must be a one-dimensional array of finite frequencies >= 0 (Hz)")
    sign = np.ones(6)
    if beta > 180.0:
        beta, sign = 360.0 - beta, _MIRROR_SIGN
    h = table.heading_deg
    if not (h[0] <= beta <= h[-1]):
        raise ValueError(f"heading_deg = {heading_deg!r} lies outside the table's headings "
                         f"{h[0]:g}-{h[-1]:g} deg (mirrored above 180 deg)")
    j = min(int(np.searchsorted(h, beta, side="right")) - 1, h.size - 2) if h.size > 1 else 0
    if h.size > 1:
        t = (beta - h[j]) / (h[j + 1] - h[j])
        at_heading = (1.0 - t) * table.rao[:, j] + t * table.rao[:, j + 1]      # (P, 6)
    else:
        at_heading = table.rao[:, 0]
    at_heading = at_heading[:, list(_BOOK_ROWS)]                              # book's rows
    w_tab = table.omega[::-1]                                                 # ascending
    rows = at_heading[::-1]
    finite = np.isfinite(w_tab)
    w_tab, rows = w_tab[finite], rows[finite]                                 # zero period: no use
    we = 2.0 * np.pi * encounter_frequency(f, speed, beta)
    wa = np.abs(we)
    H = np.zeros((6, f.size), dtype=complex)
    for r in range(6):
        H[r] = np.interp(wa, w_tab, rows[:, r].real, right=0.0) + 1j * np.interp(
            wa, w_tab, rows[:, r].imag, right=0.0)
    low = wa < w_tab[0]
    if np.any(low) and w_tab[0] > 0.0:
        scale = (wa[low] / w_tab[0]) ** 2
        H[:3, low] = rows[0, :3, None] * scale
        H[3:, low] = rows[0, 3:, None]
    H[:, we < 0] = np.conj(H[:, we < 0])
    return H * sign[:, None]
