r"""Roll damping of an RAO table: read a seakeeping code's hydrodynamic coefficients, change the roll damping.

A hull's roll is lightly damped.  Potential flow gives only the wave-radiation part
:math:`B_{44}(\omega)`; the viscous part (friction, eddies at the bilges, bilge keels) is
added to a potential-flow solution as a linear external damping :math:`B_{44}^{v}`, usually
stated as a fraction of critical at the roll resonance.  This module moves an RAO table from
one external roll damping to another *without the wave excitation*, which the motion file does
not hold.

*The equations.*  At each frequency the table's six motions :math:`\xi` (one column per
heading) solve :math:`Z\xi = X` with

.. math::
    Z(\omega) = -\omega^2\,(M + A(\omega)) + i\omega\,(B(\omega) + B^{e}) + C,

:math:`M` the rigid-body mass matrix, :math:`A, B` the added mass and radiation damping,
:math:`B^{e}` the external damping of the run and :math:`C` the restoring matrix (the time
factor :math:`e^{i\omega t}` of :mod:`shipekf.sea.rao_table`).  Adding
:math:`\Delta B_{44}` to the roll damping changes :math:`Z` to
:math:`Z' = Z + i\omega\,\Delta B_{44}\,e_4 e_4^T` and the motions to

.. math::
    \xi' = Z'^{-1} X = Z'^{-1} Z\,\xi ,

all six of them, coupled (roll drags sway and yaw along): a 6x6 solve per frequency that needs
:math:`M, A, B, C` but not :math:`X`.

*Fraction of critical.*  The uncoupled roll resonance :math:`\omega_4` solves
:math:`C_{44} = \omega_4^2\,(M_{44} + A_{44}(\omega_4))`; there the critical damping is
:math:`B_{c} = 2\,\omega_4\,(M_{44} + A_{44}(\omega_4))` and the damping ratio of a roll
damping :math:`B` is :math:`\zeta = B / B_c`.  :func:`shipekf.sea.roll_damping.roll_resonance` gives
:math:`\omega_4` and the ratios of the radiation and the external damping there (the same
one-degree-of-freedom reading as Fossen's MSS, ``viscous.m``, which states 0.05-0.10 as the
typical total and raises a total below 0.05 to 0.05).

*WAMIT's non-dimensional coefficients* (user manual, "definitions of the output
quantities"), with length scale :math:`L` (``ULEN``), density :math:`\rho` and
:math:`k = 3` for two translations, 4 for one translation and one rotation, 5 for two
rotations:

.. math::
    A_{ij} = \rho L^{k}\,\bar A_{ij},\qquad B_{ij} = \rho\,\omega L^{k}\,\bar B_{ij},\qquad
    C_{ij} = \rho g L^{k-1}\,\bar C_{ij}.

The ``.1`` file has one line ``PER I J Abar [Bbar]`` per period and pair (no damping at the
zero and infinite periods), the ``.hst`` file one line ``I J Cbar`` per pair.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

from shipekf.core.conventions import G
from shipekf.core.validate import check_range, check_vector
from shipekf.sea.rao_table import RaoTable, wamit_number, wamit_rows

__all__ = ["HydroCoefficients", "RollResonance", "read_wamit_hydro", "rigid_body_mass",
           "roll_resonance", "with_roll_damping"]

SEA_WATER_DENSITY = 1025.0
"""Sea-water density (kg/m^3) of the shipped tanker run and the default of :func:`read_wamit_hydro`."""


@dataclass(frozen=True, eq=False)
class HydroCoefficients:
    """A hull's hydrodynamic coefficients in SI (body axes of the run).

    Attributes
    ----------
    period : ndarray, shape (P,)
        Wave periods (s), ascending and finite, > 0 (the zero and infinite periods carry no
        damping and are left out).
    added_mass : ndarray, shape (P, 6, 6)
        :math:`A(\\omega)`: kg, kg m, kg m^2 by block.
    damping : ndarray, shape (P, 6, 6)
        Radiation damping :math:`B(\\omega)`: kg/s, kg m/s, kg m^2/s by block.
    restoring : ndarray, shape (6, 6)
        :math:`C`: N/m, N, N m per unit motion by block.
    source : str
    """

    period: np.ndarray
    added_mass: np.ndarray
    damping: np.ndarray
    restoring: np.ndarray
    source: str = ""

    @property
    def omega(self) -> np.ndarray:
        """:math:`2\\pi/T` (rad/s), shape (P,), descending."""
        return 2.0 * np.pi / self.period

    def at(self, omega: float) -> tuple[np.ndarray, np.ndarray]:
        """Added mass and damping (6, 6) at ``omega`` (rad/s), interpolated linearly in frequency.

        Outside the tabulated frequencies the nearest one is used.
        """
        w = self.omega[::-1]
        A = np.empty((6, 6))
        B = np.empty((6, 6))
        for i in range(6):
            for j in range(6):
                A[i, j] = np.interp(omega, w, self.added_mass[::-1, i, j])
                B[i, j] = np.interp(omega, w, self.damping[::-1, i, j])
        return A, B


@dataclass(frozen=True)
class RollResonance:
    """The uncoupled roll resonance of a hull and its damping ratios there.

    Attributes
    ----------
    omega : float
        :math:`\\omega_4` (rad/s).
    critical : float
        Critical roll damping :math:`2\\omega_4(M_{44} + A_{44}(\\omega_4))` (N m s/rad).
    radiation : float
        Radiation damping :math:`B_{44}(\\omega_4)` (N m s/rad).
    external : float
        The external (viscous) roll damping given (N m s/rad).
    """

    omega: float
    critical: float
    radiation: float
    external: float

    @property
    def period(self) -> float:
        """Natural roll period :math:`2\\pi/\\omega_4` (s)."""
        return 2.0 * math.pi / self.omega

    @property
    def zeta_radiation(self) -> float:
        """Damping ratio of the radiation damping alone."""
        return self.radiation / self.critical

    @property
    def zeta_external(self) -> float:
        """Damping ratio of the external damping."""
        return self.external / self.critical

    @property
    def zeta_total(self) -> float:
        """Total damping ratio, radiation + external."""
        return (self.radiation + self.external) / self.critical

    def external_for(self, zeta_total: float, name: str = "zeta_total") -> float:
        """The external roll damping (N m s/rad) that makes the total ratio ``zeta_total``, in
        [0, 1]; raises ``ValueError`` (naming ``name``) when radiation alone exceeds it."""
        zeta_total = check_range(name, zeta_total, 0.0, 1.0)
        b = zeta_total * self.critical - self.radiation
        if -1e-12 * self.critical < b < 0.0:                  # the radiation ratio itself, rounded
            b = 0.0
        if b < 0.0:
            raise ValueError(f"{name} = {zeta_total!r} is below the radiation damping's own "
                             f"ratio {self.zeta_radiation:.4f}; allowed: [{self.zeta_radiation:.4f}, 1]")
        return b


def _index(text: str, where: str, col: int, name: str) -> int:
    v = wamit_number(text, where, col, name)
    if not (v.is_integer() and 1 <= v <= 6):
        raise ValueError(f"{where}: column {col} ({name}) = {text!r} is not a mode; allowed: 1-6")
    return int(v) - 1


def _power(i: int, j: int) -> int:
    return 3 + (i >= 3) + (j >= 3)


def read_wamit_hydro(path, hst_path=None, ulen: float = 1.0, rho: float = SEA_WATER_DENSITY) -> HydroCoefficients:
    """Read WAMIT's added mass and damping (``.1``) and restoring (``.hst``) into SI units.

    Parameters
    ----------
    path : str or Path
        The ``.1`` file.
    hst_path : str or Path, optional
        The ``.hst`` file; by default the ``.1`` file's name with the suffix ``.hst``.
    ulen : float
        WAMIT's length scale ``ULEN`` (m), > 0.
    rho : float
        Water density of the run (kg/m^3), in [900, 1100].

    Returns
    -------
    HydroCoefficients
        The finite periods that carry damping, ascending; pairs the file leaves out are 0.

    Raises
    ------
    ValueError
        A missing file; a line with the wrong number of columns, a value that is not a
        number, a mode outside 1-6, a pair given twice: one line naming the file, the line
        and the column.
    """
    ulen = check_range("ulen", ulen, 0.0, None, lo_open=True)
    rho = check_range("rho", rho, 900.0, 1100.0)
    path = Path(path)
    hst = path.with_suffix(".hst") if hst_path is None else Path(hst_path)
    for p in (path, hst):
        if not p.is_file():
            raise ValueError(f"WAMIT file {str(p)!r} does not exist")
    A: dict = {}
    B: dict = {}
    for where, fields in wamit_rows(path, (4, 5), "PER I J Abar [Bbar]"):
        per = wamit_number(fields[0], where, 1, "PER")
        i, j = _index(fields[1], where, 2, "I"), _index(fields[2], where, 3, "J")
        a = wamit_number(fields[3], where, 4, "Abar")
        if per <= 0.0 or len(fields) == 4:           # the zero and infinite periods: no damping
            continue
        if (per, i, j) in A:
            raise ValueError(f"{where}: period {per:g} s, pair ({i + 1}, {j + 1}) given twice")
        scale = rho * ulen ** _power(i, j)
        A[(per, i, j)] = scale * a
        B[(per, i, j)] = scale * (2.0 * math.pi / per) * wamit_number(fields[4], where, 5, "Bbar")
    if not A:
        raise ValueError(f"{path}: no added-mass and damping rows at a finite period")
    periods = np.array(sorted({k[0] for k in A}))
    index = {p: n for n, p in enumerate(periods)}
    added = np.zeros((periods.size, 6, 6))
    damping = np.zeros((periods.size, 6, 6))
    for (p, i, j), v in A.items():
        added[index[p], i, j] = v
        damping[index[p], i, j] = B[(p, i, j)]
    C = np.zeros((6, 6))
    seen = set()
    for where, fields in wamit_rows(hst, (3,), "I J Cbar"):
        i, j = _index(fields[0], where, 1, "I"), _index(fields[1], where, 2, "J")
        if (i, j) in seen:
            raise ValueError(f"{where}: pair ({i + 1}, {j + 1}) given twice")
        seen.add((i, j))
        C[i, j] = rho * G * ulen ** (_power(i, j) - 1) * wamit_number(fields[2], where, 3, "Cbar")
    for a in (periods, added, damping, C):
        a.setflags(write=False)
    return HydroCoefficients(periods, added, damping, C, f"{path} + {hst.name}")


def rigid_body_mass(mass: float, cog, gyradius) -> np.ndarray:
    """The rigid-body mass matrix (6, 6) in body axes about their origin.

    Parameters
    ----------
    mass : float
        Mass m (kg), > 0 (:math:`\\rho` times the displaced volume for a floating hull).
    cog : (float, float, float)
        Centre of gravity :math:`r_g` in the body axes (m), each within 1 km.
    gyradius : (float, float, float)
        Radii of gyration about the body axes through the origin (m), each in [0, 1000]:
        the inertias are :math:`m r^2`, the convention of MSS's tanker set-up.

    Returns
    -------
    ndarray, shape (6, 6)
        :math:`\\begin{bmatrix} m I & -m S(r_g) \\\\ m S(r_g) & \\operatorname{diag}(m r^2)\\end{bmatrix}`,
        :math:`S` the cross-product matrix.
    """
    m = check_range("mass", mass, 0.0, None, lo_open=True)
    x, y, z = check_vector("cog", cog, 3, -1000.0, 1000.0)
    r = np.array(check_vector("gyradius", gyradius, 3, 0.0, 1000.0))
    S = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    M = np.zeros((6, 6))
    M[:3, :3] = m * np.eye(3)
    M[:3, 3:] = -m * S
    M[3:, :3] = m * S
    M[3:, 3:] = np.diag(m * r**2)
    return M


def roll_resonance(hydro: HydroCoefficients, mass_matrix, external: float = 0.0) -> RollResonance:
    """The uncoupled roll resonance: :math:`C_{44} = \\omega^2 (M_{44} + A_{44}(\\omega))`.

    The lowest root, with :math:`A_{44}` interpolated linearly in frequency between the
    tabulated periods (:meth:`HydroCoefficients.at`), found by :func:`scipy.optimize.brentq`.

    Parameters
    ----------
    hydro : HydroCoefficients
    mass_matrix : array_like, shape (6, 6)
        :func:`rigid_body_mass`.
    external : float
        External roll damping (N m s/rad), >= 0.

    Returns
    -------
    RollResonance
    """
    M44 = float(np.asarray(mass_matrix, dtype=float)[3, 3])
    external = check_range("external", external, 0.0, None)
    C44 = float(hydro.restoring[3, 3])
    if C44 <= 0.0 or M44 <= 0.0:
        raise ValueError(f"roll restoring C44 = {C44!r} and inertia M44 = {M44!r} must both be > 0")
    w = hydro.omega[::-1]
    residual = C44 - w**2 * (M44 + hydro.added_mass[::-1, 3, 3])
    change = np.flatnonzero(np.diff(np.sign(residual)) != 0)
    if change.size == 0:
        raise ValueError(f"{hydro.source}: no roll resonance within the tabulated periods "
                         f"{hydro.period[0]:g}-{hydro.period[-1]:g} s")
    k = int(change[0])
    a44 = hydro.added_mass[::-1, 3, 3]
    omega = float(brentq(lambda x: C44 - x**2 * (M44 + np.interp(x, w, a44)), w[k], w[k + 1],
                         xtol=1e-12, rtol=1e-12))
    A, B = hydro.at(omega)
    return RollResonance(omega, 2.0 * omega * (M44 + A[3, 3]), float(B[3, 3]), external)


def with_roll_damping(table: RaoTable, hydro: HydroCoefficients, mass_matrix, delta_b44: float,
                      external=None) -> RaoTable:
    """The table's motions with the roll damping changed by ``delta_b44`` (module docstring).

    Parameters
    ----------
    table : RaoTable
        Motions solved with ``hydro`` and ``mass_matrix`` (the same run).
    hydro : HydroCoefficients
    mass_matrix : array_like, shape (6, 6)
    delta_b44 : float
        Change of the linear roll damping (N m s/rad); negative removes damping, down to the
        run's own external damping.
    external : array_like, shape (6, 6), optional
        The run's external damping matrix :math:`B^e` (N, m, s units by block); default none.

    Returns
    -------
    RaoTable
        Same periods and headings; every finite, non-zero period re-solved, the zero and
        infinite periods (no frequency, or no response) kept.
    """
    delta = check_range("delta_b44", delta_b44, None, None)
    M = np.asarray(mass_matrix, dtype=float)
    Be = np.zeros((6, 6)) if external is None else np.asarray(external, dtype=float)
    if M.shape != (6, 6) or Be.shape != (6, 6) or not (np.all(np.isfinite(M)) and np.all(np.isfinite(Be))):
        raise ValueError("mass_matrix and external must be finite (6, 6) arrays")
    if delta < -Be[3, 3]:
        raise ValueError(f"delta_b44 = {delta!r} would make the external roll damping negative; "
                         f"allowed: >= {-Be[3, 3]!r}")
    lo, hi = hydro.period[0], hydro.period[-1]
    rao = np.array(table.rao)
    for n, per in enumerate(table.period):
        if not (0.0 < per < math.inf):
            continue
        if not (lo * (1 - 1e-9) <= per <= hi * (1 + 1e-9)):
            raise ValueError(f"table period {per:g} s lies outside the coefficients' periods "
                             f"{lo:g}-{hi:g} s ({hydro.source})")
        w = 2.0 * math.pi / per
        A, B = hydro.at(w)
        Z = -w**2 * (M + A) + 1j * w * (B + Be) + hydro.restoring
        Z2 = Z.copy()
        Z2[3, 3] += 1j * w * delta
        rao[n] = np.linalg.solve(Z2, Z @ rao[n].T).T
    return RaoTable(table.period, table.heading_deg, rao, f"{table.source} (roll damping {delta:+.4g} N m s/rad)")
