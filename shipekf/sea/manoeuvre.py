r"""Manoeuvres: turns and speed changes, the ship's track, and the heel in a turn.

A ship that is not on a straight course at constant speed follows a *track*: its heading
:math:`\psi_{tr}(t)` (rad, the book's yaw, counter-clockwise from East) and its speed
:math:`U(t)` (m/s) through the water, the waves' mean motion excluded.  The centre of rotation
moves in the earth frame (ENU) with

.. math::
    \mathbf v(t) = U\,\mathbf e(\psi_{tr}), \qquad
    \mathbf a(t) = \dot U\,\mathbf e(\psi_{tr}) + U r\,\mathbf e_\perp(\psi_{tr}),\\
    \mathbf e(\psi) = (\cos\psi, \sin\psi, 0), \qquad \mathbf e_\perp(\psi) = (-\sin\psi, \cos\psi, 0),

with yaw rate :math:`r = \dot\psi_{tr}`: a tangential acceleration :math:`\dot U` and the
centripetal :math:`U r`, towards the centre of the turn (to port for :math:`r > 0`).  The ship
crabs neither way (no drift angle): the track's course is the heading.

:class:`Turn`
    A constant yaw rate ``rate_deg_s`` (deg/s, positive: bow to port, the yaw increasing,
    counter-clockwise seen from above) for ``duration`` s from ``start``.  A rate step would
    give the hull an infinite yaw acceleration (an impulse of tangential acceleration at a
    lever arm, which no sampled record can hold), and a real hull takes seconds to build its
    rate (the rudder's travel and the yaw's time constant), so the rate rises over ``ramp`` s
    from ``start``, :math:`r = r_0\,s((t - t_0)/\tau)` with :math:`s(u) = (1 - \cos\pi u)/2`,
    and falls alike over ``ramp`` s from ``start + duration``.  The heading change is therefore
    exactly ``rate_deg_s * duration``, reached at ``start + duration + ramp``; the plateau rate
    holds over [start + ramp, start + duration].  ``ramp = 0`` gives the step.
:class:`SpeedChange`
    The speed goes linearly, over ``duration`` s from ``start``, from whatever it was to
    ``speed`` (a constant along-track acceleration).

Manoeuvres of one kind may not overlap (their [start, start + duration) intervals); a turn and a
speed change may.  Turns add, so one turn may begin where the last ended (their ramps overlap and
blend one rate into the other).

Heel in a turn (:func:`steady_heel`, :func:`heel_response`)
    A displacement hull heels *outward* in a steady turn, the centrifugal force at the centre of
    gravity against the hydrodynamic side force near half the draught:

    .. math:: \tan\phi_{ss} = \frac{U r\,(KG - d/2)}{g\,GM}

    (:math:`U^2 (KG - d/2)/(g R\,GM)` with the turn's radius :math:`R = U/r`), with :math:`KG`
    the height of the centre of gravity above the keel, :math:`d` the draught and
    :math:`GM` the metacentric height: a first estimate, the form behind the 2008 IMO Intact
    Stability Code's criterion for passenger ships (MSC.267(85), Part A: the angle of heel on
    account of turning should not exceed 10 deg, with the heeling moment
    :math:`0.2\,(V_0^2/L)\,\Delta\,(KG - d/2)`, i.e. a turning radius tied to the length; see
    Szozda 2014, *TransNav* 8(3), doi:10.12716/1001.08.03.10, for its history and limits).
    In the book's conventions a turn to port (:math:`r > 0`) heels the ship to starboard, which is
    a *positive* roll (port side up).  The heel does not appear at once: it is the steady heel
    passed through the roll's second-order dynamics,

    .. math:: \ddot\phi_h + 2\zeta\omega_n\dot\phi_h + \omega_n^2\phi_h = \omega_n^2\phi_{ss}(t),
              \qquad \omega_n = 2\pi/T_\phi,

    integrated exactly for an input linear between samples (first-order hold), starting at rest
    at the steady heel of the first sample.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import MISSING, dataclass, fields
from typing import ClassVar

import numpy as np
from scipy.linalg import expm

from shipekf.core.conventions import G
from shipekf.core.validate import check_range

__all__ = ["Turn", "SpeedChange", "Track", "TURN_RAMP_S", "check_manoeuvres", "manoeuvre_from_dict",
           "manoeuvre_to_dict", "heading_change", "speed_profile", "ship_track", "steady_heel",
           "heel_response"]

TURN_RAMP_S = 4.0
"""Default time (s) over which a turn's yaw rate rises from zero to its plateau (and falls back),
a few seconds, the order of a rudder's travel; our choice, not a sourced figure."""

MAX_DURATION_S = 3600.0
MAX_START_S = 86400.0
MAX_RATE_DEG_S = 10.0
MAX_SPEED = 20.0
MAX_RAMP_S = 60.0


@dataclass(frozen=True)
class Turn:
    """A turn at a constant yaw rate.

    Parameters
    ----------
    start : float
        When the rate begins to rise (s from the record's start), in [0, 86400].
    duration : float
        How long the turn lasts (s), in (0, 3600]: the heading changes by
        ``rate_deg_s * duration`` deg.
    rate_deg_s : float
        Plateau yaw rate (deg/s), in [-10, 10]; positive turns the bow to port (the yaw grows,
        counter-clockwise seen from above).
    ramp : float
        Rise and fall time of the rate (s), in [0, 60]; default :data:`shipekf.sea.manoeuvre.TURN_RAMP_S`, 0 a step
        (module docstring).
    """

    start: float
    duration: float
    rate_deg_s: float
    ramp: float = TURN_RAMP_S
    kind: ClassVar[str] = "turn"

    def __post_init__(self):
        _check(self, "start", 0.0, MAX_START_S)
        _check(self, "duration", 0.0, MAX_DURATION_S, lo_open=True)
        _check(self, "rate_deg_s", -MAX_RATE_DEG_S, MAX_RATE_DEG_S)
        _check(self, "ramp", 0.0, MAX_RAMP_S)

    @property
    def end(self) -> float:
        """``start + duration`` (s)."""
        return self.start + self.duration


@dataclass(frozen=True)
class SpeedChange:
    """A linear change of speed.

    Parameters
    ----------
    start : float
        When the change begins (s from the record's start), in [0, 86400].
    duration : float
        Time to reach ``speed`` (s), in (0, 3600].
    speed : float
        The speed reached (m/s), in [0, 20], from whatever the speed was at ``start``.
    """

    start: float
    duration: float
    speed: float
    kind: ClassVar[str] = "speed"

    def __post_init__(self):
        _check(self, "start", 0.0, MAX_START_S)
        _check(self, "duration", 0.0, MAX_DURATION_S, lo_open=True)
        _check(self, "speed", 0.0, MAX_SPEED)

    @property
    def end(self) -> float:
        """``start + duration`` (s)."""
        return self.start + self.duration


_KINDS = {cls.kind: cls for cls in (Turn, SpeedChange)}


def _check(obj, name: str, lo: float, hi: float, lo_open: bool = False) -> None:
    value = check_range(f"{type(obj).__name__}.{name}", getattr(obj, name), lo, hi, lo_open=lo_open)
    object.__setattr__(obj, name, value)


def _describe(m) -> str:
    args = ", ".join(f"{f.name}={getattr(m, f.name):g}" for f in fields(m))
    return f"{type(m).__name__}({args})"


def manoeuvre_from_dict(data: Mapping, name: str = "manoeuvre"):
    """A :class:`Turn` or :class:`SpeedChange` from a table ``{"kind": "turn" | "speed", ...}``.

    Parameters
    ----------
    data : mapping
        ``kind`` and the fields of the class (a scenario file's ``[[ship.manoeuvres]]`` table).
    name : str
        How the messages name the table (e.g. ``"ship.manoeuvres[0]"``).

    Raises
    ------
    ValueError
        One line naming the table and the bad field (unknown kind, unknown or missing field, a
        value out of range).
    """
    kind = data.get("kind")
    if kind not in _KINDS:
        raise ValueError(f"{name}.kind = {kind!r} is not allowed; choose one of "
                         f"{', '.join(map(repr, _KINDS))}")
    cls = _KINDS[kind]
    known = [f.name for f in fields(cls)]
    unknown = sorted(set(data) - set(known) - {"kind"})
    if unknown:
        raise ValueError(f"unknown field {name}.{unknown[0]} of kind {kind!r}; known: {', '.join(known)}")
    try:
        return cls(**{k: v for k, v in data.items() if k != "kind"})
    except TypeError:
        missing = [f.name for f in fields(cls) if f.name not in data and f.default is MISSING]
        raise ValueError(f"{name} (kind {kind!r}) needs {', '.join(missing)}") from None
    except ValueError as exc:
        raise ValueError(f"{name}: {exc}") from None


def manoeuvre_to_dict(m) -> dict:
    """The table of :func:`manoeuvre_from_dict`: ``{"kind": ..., <fields>}`` (TOML-ready)."""
    return {"kind": m.kind, **{f.name: getattr(m, f.name) for f in fields(m)}}


def check_manoeuvres(manoeuvres, name: str = "ship.manoeuvres") -> tuple:
    """``manoeuvres`` as a tuple of :class:`Turn` / :class:`SpeedChange`, checked.

    Parameters
    ----------
    manoeuvres : sequence
        Turns and speed changes (or their tables, :func:`manoeuvre_from_dict`), in any order.
    name : str
        How the messages name the sequence.

    Raises
    ------
    ValueError
        If it is not a sequence of manoeuvres, or two turns (or two speed changes) overlap in
        time; the message names both.
    """
    if isinstance(manoeuvres, (str, bytes, Mapping)) or not hasattr(manoeuvres, "__iter__"):
        raise ValueError(f"{name} = {manoeuvres!r} must be a sequence of Turn and SpeedChange")
    out = []
    for i, m in enumerate(manoeuvres):
        if isinstance(m, Mapping):
            m = manoeuvre_from_dict(m, f"{name}[{i}]")
        elif not isinstance(m, (Turn, SpeedChange)):
            raise ValueError(f"{name}[{i}] = {m!r} is not a Turn or a SpeedChange")
        out.append(m)
    for cls in (Turn, SpeedChange):
        same = sorted((m for m in out if isinstance(m, cls)), key=lambda m: (m.start, m.end))
        for a, b in zip(same, same[1:]):
            if b.start < a.end:
                raise ValueError(f"{name}: {_describe(a)} overlaps {_describe(b)} "
                                 f"([{a.start:g}, {a.end:g}) s and [{b.start:g}, {b.end:g}) s)")
    return tuple(out)


# ------------------------------------------------------------------------------- profiles
def _ramp(u: np.ndarray):
    """Raised-cosine step s(u), its integral S(u) and its derivative, for u in units of the ramp."""
    c = np.clip(u, 0.0, 1.0)
    s = 0.5 - 0.5 * np.cos(np.pi * c)
    integral = np.where(u > 1.0, u - 0.5, 0.5 * c - np.sin(np.pi * c) / (2.0 * np.pi))
    ds = np.where((u > 0.0) & (u < 1.0), 0.5 * np.pi * np.sin(np.pi * c), 0.0)
    return s, integral, ds


def _turn_profile(turn: Turn, t: np.ndarray):
    """Heading change (rad), rate (rad/s) and rate derivative (rad/s^2) of one turn."""
    r0 = math.radians(turn.rate_deg_s)
    if turn.ramp == 0.0:
        on = (t >= turn.start) & (t < turn.end)
        dpsi = r0 * np.clip(t - turn.start, 0.0, turn.duration)
        return dpsi, np.where(on, r0, 0.0), np.zeros_like(t)
    tau = turn.ramp
    s1, i1, d1 = _ramp((t - turn.start) / tau)
    s2, i2, d2 = _ramp((t - turn.end) / tau)
    dpsi = r0 * tau * (i1 - i2)
    done = t >= turn.end + tau
    dpsi = np.where(done, r0 * turn.duration, dpsi)   # exactly the turn's heading change after it
    return dpsi, r0 * (s1 - s2), r0 * (d1 - d2) / tau


def heading_change(manoeuvres, t):
    """Heading change of the turns, its rate and the rate's derivative.

    Parameters
    ----------
    manoeuvres : sequence of shipekf.Turn or shipekf.SpeedChange
        Only the turns count here.
    t : array_like, shape (N,)
        Times (s).

    Returns
    -------
    dpsi : ndarray, shape (N,)
        Heading change since the record's start (rad), positive to port.
    rate : ndarray, shape (N,)
        Yaw rate r (rad/s).
    rate_dot : ndarray, shape (N,)
        Its derivative (rad/s^2).
    """
    t = np.asarray(t, dtype=float)
    dpsi, rate, rate_dot = np.zeros_like(t), np.zeros_like(t), np.zeros_like(t)
    for m in manoeuvres:
        if isinstance(m, Turn):
            a, b, c = _turn_profile(m, t)
            dpsi, rate, rate_dot = dpsi + a, rate + b, rate_dot + c
    return dpsi, rate, rate_dot


def speed_profile(base_speed: float, manoeuvres, t):
    """Speed through the water and its derivative.

    Parameters
    ----------
    base_speed : float
        Speed before the first speed change (m/s).
    manoeuvres : sequence of shipekf.Turn or shipekf.SpeedChange
        Only the speed changes count here; they must not overlap (:func:`check_manoeuvres`).
    t : array_like, shape (N,)
        Times (s).

    Returns
    -------
    speed : ndarray, shape (N,)
        U (m/s), piecewise linear in time.
    speed_dot : ndarray, shape (N,)
        dU/dt (m/s^2), piecewise constant (the value inside a change; 0 at its ends).
    """
    t = np.asarray(t, dtype=float)
    speed = np.full_like(t, float(base_speed))
    speed_dot = np.zeros_like(t)
    before = float(base_speed)
    for m in sorted((m for m in manoeuvres if isinstance(m, SpeedChange)), key=lambda m: m.start):
        slope = (m.speed - before) / m.duration
        inside = (t > m.start) & (t < m.end)
        speed = np.where(inside, before + slope * (t - m.start), speed)
        speed = np.where(t >= m.end, m.speed, speed)
        speed_dot = np.where(inside, slope, speed_dot)
        before = m.speed
    return speed, speed_dot


@dataclass(frozen=True, eq=False)
class Track:
    """The ship's track: the motion of its centre of rotation without the waves.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Times (s).
    heading : ndarray, shape (N,)
        Track heading :math:`\\psi_{tr}` (rad, the book's yaw: counter-clockwise from East),
        the mean yaw plus the turns' heading change; not wrapped.
    rate, rate_dot : ndarray, shape (N,)
        Yaw rate r (rad/s) and its derivative (rad/s^2).
    speed, speed_dot : ndarray, shape (N,)
        Speed U (m/s) and dU/dt (m/s^2).
    position : ndarray, shape (N, 3)
        ENU position of the centre of rotation (m), zero at ``t[0]``.
    velocity : ndarray, shape (N, 3)
        Its ENU velocity :math:`U\\mathbf e(\\psi_{tr})` (m/s).
    acceleration : ndarray, shape (N, 3)
        Its ENU acceleration :math:`\\dot U\\mathbf e + U r\\,\\mathbf e_\\perp` (m/s^2).
    """

    t: np.ndarray
    heading: np.ndarray
    rate: np.ndarray
    rate_dot: np.ndarray
    speed: np.ndarray
    speed_dot: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


def _velocity(base_speed, mean_yaw, manoeuvres, t):
    dpsi, _, _ = heading_change(manoeuvres, t)
    speed, _ = speed_profile(base_speed, manoeuvres, t)
    psi = mean_yaw + dpsi
    return np.stack([speed * np.cos(psi), speed * np.sin(psi), np.zeros_like(t)], axis=-1)


def ship_track(base_speed: float, mean_yaw: float, manoeuvres, t) -> Track:
    """The track of a ship that starts at ``base_speed`` on ``mean_yaw`` and manoeuvres.

    Heading, rate, speed, velocity and acceleration are analytic.  The position is the
    velocity integrated by Simpson's rule on each interval of ``t`` (the velocity at its
    midpoint evaluated analytically), cumulated: its error is :math:`O(h^4)` on smooth stretches
    and :math:`O(h^3)` over an interval holding a corner of the speed or a ramp-free turn's
    step; measured against adaptive quadrature, below 1e-9 m after 600 s at 100 Hz through a
    3 deg/s turn at 8 m/s, with or without a ramp and a speed change (rounding included).

    Parameters
    ----------
    base_speed : float
        Speed at the record's start (m/s), in [0, 20].
    mean_yaw : float
        Heading at the record's start (rad), the book's yaw.
    manoeuvres : sequence of shipekf.Turn or shipekf.SpeedChange
        Checked by :func:`check_manoeuvres`.
    t : array_like, shape (N,)
        Strictly increasing times (s), N >= 1.

    Returns
    -------
    Track
    """
    base_speed = check_range("base_speed", base_speed, 0.0, MAX_SPEED)
    mean_yaw = check_range("mean_yaw", mean_yaw)
    manoeuvres = check_manoeuvres(manoeuvres, "manoeuvres")
    t = np.asarray(t, dtype=float)
    dpsi, rate, rate_dot = heading_change(manoeuvres, t)
    speed, speed_dot = speed_profile(base_speed, manoeuvres, t)
    psi = mean_yaw + dpsi
    e = np.stack([np.cos(psi), np.sin(psi), np.zeros_like(t)], axis=-1)
    e_perp = np.stack([-np.sin(psi), np.cos(psi), np.zeros_like(t)], axis=-1)
    velocity = speed[:, None] * e
    acceleration = speed_dot[:, None] * e + (speed * rate)[:, None] * e_perp
    mid = _velocity(base_speed, mean_yaw, manoeuvres, 0.5 * (t[1:] + t[:-1]))
    steps = (np.diff(t) / 6.0)[:, None] * (velocity[:-1] + 4.0 * mid + velocity[1:])
    position = np.concatenate([np.zeros((1, 3)), np.cumsum(steps, axis=0)])
    return Track(t=t, heading=psi, rate=rate, rate_dot=rate_dot, speed=speed, speed_dot=speed_dot,
                 position=position, velocity=velocity, acceleration=acceleration)


# ------------------------------------------------------------------------------------ heel
def steady_heel(speed, rate, kg: float, gm: float, draught: float):
    """Steady heel in a turn (rad), :math:`\\arctan(U r (KG - d/2) / (g\\,GM))`.

    Parameters
    ----------
    speed : float or ndarray
        U (m/s).
    rate : float or ndarray
        Yaw rate r (rad/s); positive (to port) gives a positive heel (to starboard, port up)
        when KG > d/2.
    kg : float
        Centre of gravity above the keel (m).
    gm : float
        Metacentric height (m), > 0.
    draught : float
        d (m).

    Returns
    -------
    float or ndarray
        Roll angle (rad), the shape of ``speed * rate``.
    """
    return np.arctan(np.asarray(speed) * np.asarray(rate) * (kg - 0.5 * draught) / (G * gm))


def _foh_matrices(period: float, damping: float, h: float):
    wn = 2.0 * math.pi / period
    a = np.array([[0.0, 1.0], [-wn * wn, -2.0 * damping * wn]])
    b = np.array([0.0, wn * wn])
    m = np.zeros((4, 4))
    m[:2, :2], m[:2, 2], m[2, 3] = a * h, b * h, 1.0
    e = expm(m)
    return e[:2, :2], e[:2, 2], e[:2, 3]          # Phi, Gamma1 (u_k), Gamma2 (u_{k+1} - u_k)


def heel_response(t, phi_ss, period: float, damping: float):
    """The heel through the roll's second-order dynamics (module docstring).

    Exact for an input linear between samples; at rest at ``phi_ss[0]`` at ``t[0]``.

    Parameters
    ----------
    t : array_like, shape (N,)
        Uniformly spaced times (s).
    phi_ss : array_like, shape (N,)
        Steady heel at each time (rad), :func:`steady_heel`.
    period : float
        Roll natural period (s), > 0.
    damping : float
        Roll damping ratio, > 0.

    Returns
    -------
    phi, phi_dot, phi_ddot : ndarray, shape (N,)
        Heel (rad), its rate (rad/s) and acceleration (rad/s^2).
    """
    t = np.asarray(t, dtype=float)
    u = np.asarray(phi_ss, dtype=float)
    n = t.size
    phi, rate = np.empty(n), np.empty(n)
    phi[0], rate[0] = u[0], 0.0
    if n > 1:
        Phi, g1, g2 = _foh_matrices(period, damping, float(t[1] - t[0]))
        p00, p01, p10, p11 = (float(x) for x in Phi.ravel())
        a0, a1 = float(g1[0] - g2[0]), float(g1[1] - g2[1])
        b0, b1 = float(g2[0]), float(g2[1])
        x0, x1 = float(u[0]), 0.0
        ul = u.tolist()
        for k in range(n - 1):     # 2x2 recursion: plain floats are ten times faster than arrays here
            uk, un = ul[k], ul[k + 1]
            x0, x1 = p00 * x0 + p01 * x1 + a0 * uk + b0 * un, p10 * x0 + p11 * x1 + a1 * uk + b1 * un
            phi[k + 1], rate[k + 1] = x0, x1
    wn = 2.0 * math.pi / period
    acc = wn * wn * (u - phi) - 2.0 * damping * wn * rate
    return phi, rate, acc
