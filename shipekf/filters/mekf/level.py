r"""The running level and period of the MEKF's zero-mean error, compiled.

The general model's pseudo-measurement :math:`\mathbf 0 = \mathbf v_c + \mathbf e` is given
the level :math:`L = c\,\overline{v_h^2}\,T_p^2/(1\ \mathrm s)` (m^2 s), :math:`R_v = L f_u` at
an update rate :math:`f_u`: running averages of the mean square :math:`\overline{v_h^2}` of the
horizontal innovation and of its period :math:`T_p`, twice the mean interval between the zero
crossings of its projection on the principal axis of its running 2 x 2 second moment (so that
the period does not depend on the heading of the earth frame, which the filter may not know).
:func:`period_step` advances the period; the mean square is a running mean in the kernel.  The
hull model takes both from its high-passed displacement and velocity instead
(:mod:`shipekf.filters.mekf.kernel`).
"""
from __future__ import annotations

import math

import numpy as np

from shipekf.core.jit import njit

__all__ = ["period_step", "period_state"]


@njit(error_model="numpy")
def period_step(z0, z1, tk, a, zc, tp, tp_min, tp_max):
    """One step of the running period estimate (s) from the horizontal vector ``(z0, z1)`` at
    time ``tk`` (s), with the running mean's weight ``a``; the period ``tp`` (s) moves only at
    a zero crossing, towards twice the time since the last one clamped to
    ``[tp_min, tp_max]``.  Returns the new period.

    ``zc`` (7,) is the state (:func:`period_state`): the running 2 x 2 second moment
    ``zc[0:3]``, its principal axis ``zc[3:5]`` (kept from turning its sign between steps), and
    the last sign and crossing time ``zc[5:7]``."""
    zc[0] += a * (z0 * z0 - zc[0])
    zc[1] += a * (z1 * z1 - zc[1])
    zc[2] += a * (z0 * z1 - zc[2])
    th = 0.5 * math.atan2(2.0 * zc[2], zc[0] - zc[1])
    ex, ey = math.cos(th), math.sin(th)
    if ex * zc[3] + ey * zc[4] < 0.0:
        ex, ey = -ex, -ey
    zc[3], zc[4] = ex, ey
    sgn = 1.0 if ex * z0 + ey * z1 >= 0.0 else -1.0
    if zc[5] != 0.0 and sgn != zc[5]:
        if not math.isnan(zc[6]):
            tp += a * (min(tp_max, max(tp_min, 2.0 * (tk - zc[6]))) - tp)
        zc[6] = tk
    zc[5] = sgn
    return tp


@njit(error_model="numpy")
def period_state(ms0):
    """The state ``zc`` (7,) of :func:`period_step` at the start: second moment ``ms0`` per
    axis, axis east, no sign and no crossing yet."""
    return np.array([ms0, ms0, 0.0, 1.0, 0.0, 0.0, np.nan])
