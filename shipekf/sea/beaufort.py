"""The Beaufort wind scale: its bands, the WMO probable wave heights, and one validator.

Every place that takes a Beaufort number (the API, ``make book BEAUFORT=N``, the notebooks'
``beaufort`` parameter, ``shipekf ... --beaufort``) checks it with :func:`check_beaufort`, and
:meth:`shipekf.Scenario.at_beaufort` is the one rule for what it does to a scenario.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["BEAUFORT_U10", "BEAUFORT_U10_LOW", "BEAUFORT_PROBABLE_HEIGHT", "BEAUFORT_MAX", "check_beaufort",
           "beaufort_of_wind"]

#: Upper limit of each Beaufort wind band (m/s at 10 m; WMO / Met Office table).  Beaufort
#: 12 has no upper limit; its lower limit, 32.7 m/s, is used.
BEAUFORT_U10 = (0.2, 1.5, 3.3, 5.4, 7.9, 10.7, 13.8, 17.1, 20.7, 24.4, 28.4, 32.6, 32.7)
#: Lower limit of each band (m/s), for tables.
BEAUFORT_U10_LOW = (0.0, 0.3, 1.6, 3.4, 5.5, 8.0, 10.8, 13.9, 17.2, 20.8, 24.5, 28.5, 32.7)
#: WMO "probable wave height" per Beaufort number (m); NaN where the table has none.
BEAUFORT_PROBABLE_HEIGHT = (math.nan, 0.1, 0.2, 0.6, 1.0, 2.0, 3.0, 4.0, 5.5, 7.0, 9.0, 11.5, 14.0)

BEAUFORT_MAX = len(BEAUFORT_U10) - 1
"""The highest Beaufort number (12)."""


def check_beaufort(value, *, from_text: bool = False) -> int:
    """``value`` as a Beaufort number, or a one-line ``ValueError`` naming it and the range.

    Parameters
    ----------
    value : int, or str with ``from_text``
        An integer 0-12.  Booleans and non-integral numbers are refused.
    from_text : bool
        Also accept the decimal text of such an integer (surrounding blanks ignored), as an
        environment variable, ``make book BEAUFORT=N`` or a command line gives it.

    Returns
    -------
    int
    """
    v = value
    if from_text and isinstance(value, str):
        v = int(value.strip()) if value.strip().isdigit() else None
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
        raise ValueError(f"beaufort = {value!r} is not an integer; allowed: integers 0 to {BEAUFORT_MAX}")
    if not 0 <= v <= BEAUFORT_MAX:
        raise ValueError(f"beaufort = {value!r} is out of range; allowed: integers 0 to {BEAUFORT_MAX}")
    return int(v)


def beaufort_of_wind(u10: float) -> int:
    """The Beaufort number of a wind speed: the band of the WMO table that holds ``u10``.

    Parameters
    ----------
    u10 : float
        Wind speed at 10 m, m/s, >= 0.  Band edges belong to the lower band (the book's seas
        sit at the top of their band, :meth:`shipekf.SeaState.at_beaufort`); speeds above
        32.6 m/s are Beaufort 12.

    Returns
    -------
    int

    Examples
    --------
    >>> beaufort_of_wind(13.8), beaufort_of_wind(13.85), beaufort_of_wind(40.0)
    (6, 7, 12)
    """
    u = float(u10)
    if not math.isfinite(u) or u < 0.0:
        raise ValueError(f"u10 = {u10!r} is out of range; allowed: a wind speed >= 0 m/s")
    for n, top in enumerate(BEAUFORT_U10[:-1]):
        if u <= top:
            return n
    return BEAUFORT_MAX
