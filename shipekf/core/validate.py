"""Small helpers that turn bad values into one-line ``ValueError`` messages."""
from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, Iterable

import numpy as np


def check_range(name: str, value: Any, lo: float | None = None, hi: float | None = None,
                *, lo_open: bool = False, hi_open: bool = False) -> float:
    """Return ``float(value)`` or raise ``ValueError`` naming the field, value and range."""
    rng = _describe(lo, hi, lo_open, hi_open)
    if isinstance(value, (bool, str, bytes)):  # "50" from a TOML file is a string, not a number
        raise ValueError(f"{name} = {value!r} is not a number; allowed: {rng}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {value!r} is not a number; allowed: {rng}") from None
    bad = not math.isfinite(v)
    if lo is not None:
        bad |= v <= lo if lo_open else v < lo
    if hi is not None:
        bad |= v >= hi if hi_open else v > hi
    if bad:
        raise ValueError(f"{name} = {value!r} is out of range; allowed: {rng}")
    return v


def check_choice(name: str, value: Any, choices: Iterable[str]) -> str:
    choices = tuple(choices)
    if value not in choices:
        raise ValueError(f"{name} = {value!r} is not allowed; choose one of {', '.join(map(repr, choices))}")
    return value


def check_vector(name: str, value: Any, length: int, lo: float | None = None,
                 hi: float | None = None, *, lo_open: bool = False) -> tuple[float, ...]:
    if isinstance(value, (str, bytes, Mapping)):  # "123" or a table is not 3 numbers
        raise ValueError(f"{name} = {value!r} must be a sequence of {length} numbers")
    try:
        items = tuple(value)
    except TypeError:
        raise ValueError(f"{name} = {value!r} must be a sequence of {length} numbers") from None
    if len(items) != length:
        raise ValueError(f"{name} = {value!r} must have {length} elements, not {len(items)}")
    return tuple(check_range(f"{name}[{i}]", v, lo, hi, lo_open=lo_open) for i, v in enumerate(items))


def real_array(name: str, value: Any) -> np.ndarray:
    """``value`` as a float array, or a one-line ``ValueError`` naming ``name``."""
    if value is None or isinstance(value, (str, bytes)):
        raise ValueError(f"{name} must be an array of real numbers, got {type(value).__name__}")
    try:
        a = np.asarray(value)
        if np.iscomplexobj(a):
            raise ValueError(f"it has complex dtype {a.dtype}")
        return a.astype(float, copy=False)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be an array of real numbers: "
                         f"{str(exc).splitlines()[0] if str(exc) else type(exc).__name__}") from None


def finite_array(name: str, value: Any, width: int | None = None, what: str = "") -> np.ndarray:
    """``value`` as a float array of finite numbers, or a one-line ``ValueError``.

    Parameters
    ----------
    name : str
        The name the messages use.
    value : array_like
        Real numbers (:func:`real_array`).
    width : int, optional
        The length the last axis must have.
    what : str
        Appended to the shape message (what the last axis holds).

    Returns
    -------
    ndarray
        ``value`` as floats.  The first non-finite element is named with its index.
    """
    a = real_array(name, value)
    if width is not None and (a.ndim == 0 or a.shape[-1] != width):
        raise ValueError(f"{name} must have shape (..., {width}){what}, got shape {a.shape}")
    bad = np.flatnonzero(~np.isfinite(a))
    if bad.size:
        idx = np.unravel_index(int(bad[0]), a.shape)
        at = f"[{', '.join(map(str, idx))}]" if idx else ""
        raise ValueError(f"{name}{at} = {float(a[idx])!r} is not finite")
    return a


def _describe(lo, hi, lo_open, hi_open) -> str:
    if lo is None and hi is None:
        return "any finite number"
    if hi is None:
        return f"{'>' if lo_open else '>='} {lo:g}"
    if lo is None:
        return f"{'<' if hi_open else '<='} {hi:g}"
    return f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
