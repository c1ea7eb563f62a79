r"""Scores of an estimate against a recorded reference: the BROAD benchmark's error measures.

With estimate and reference quaternions :math:`q, q_{ref}` (``[w, x, y, z]``, body to ENU),
the error quaternion in earth coordinates is :math:`q_e = q \otimes q_{ref}^*`.  Its rotation
splits into a rotation about the vertical (heading) and one about a horizontal axis
(inclination):

.. math:: e_{incl} = 2\arccos\sqrt{w_e^2 + z_e^2},\qquad e_{head} = 2\arctan|z_e/w_e|,\\
          e_{total} = 2\arccos|w_e| .

A constant heading offset :math:`q = q_z(\delta)\,q_{ref}` gives :math:`q_e = q_z(\delta)` and no
inclination error, which is why gyro-and-accelerometer (6D) filters, whose yaw is not
aligned with the reference heading, are scored by inclination.  Each is reported as an RMSE
over the samples marked ``movement``, skipping those without reference (NaN).
"""
from __future__ import annotations

import numpy as np

from shipekf.core.conventions import quat_conj, quat_from_euler, quat_mult


def estimate_quat(est) -> np.ndarray:
    """Quaternions (N, 4) of an estimate: its own ``quat`` when it has one (the peers), else
    :func:`shipekf.core.conventions.quat_from_euler` of its Euler angles.  An array is taken as
    quaternions (N, 4) or Euler angles (N, 3) by its last dimension."""
    q = getattr(est, "quat", None)
    if q is not None:
        return np.asarray(q, dtype=float)
    if hasattr(est, "euler"):
        return quat_from_euler(est.euler)
    a = np.asarray(est, dtype=float)
    if a.ndim == 2 and a.shape[1] == 4:
        return a
    if a.ndim == 2 and a.shape[1] == 3:
        return quat_from_euler(a)
    raise ValueError(f"an estimate must be an Estimate, quaternions (N, 4) or Euler angles (N, 3); got {a.shape}")


def error_angles(q_est, q_ref) -> dict:
    """BROAD's inclination, heading and total errors (rad), each shape (N,) (module docstring).

    Rows with a NaN in either quaternion give NaN.
    """
    qe = np.asarray(q_est, dtype=float)
    qr = np.asarray(q_ref, dtype=float)
    if qe.shape != qr.shape or qe.shape[-1] != 4:
        raise ValueError(f"quaternions must have the same shape (N, 4); got {qe.shape} and {qr.shape}")
    qe = qe / np.linalg.norm(qe, axis=-1, keepdims=True)
    qr = qr / np.linalg.norm(qr, axis=-1, keepdims=True)
    d = quat_mult(qe, quat_conj(qr))
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    w, z = d[..., 0], d[..., 3]
    with np.errstate(invalid="ignore", divide="ignore"):
        return {"inclination": 2.0 * np.arccos(np.clip(np.sqrt(w**2 + z**2), 0.0, 1.0)),
                "heading": 2.0 * np.arctan(np.abs(z / w)),
                "total": 2.0 * np.arccos(np.clip(np.abs(w), 0.0, 1.0))}


def inclination_error(q_est, q_ref) -> np.ndarray:
    """Inclination error (rad), shape (N,): :math:`2\\arccos\\sqrt{w^2+z^2}` of
    :math:`q_{est} \\otimes q_{ref}^*`."""
    return error_angles(q_est, q_ref)["inclination"]


def rmse_over(err, mask) -> float:
    """RMSE of ``err`` over ``mask``, skipping NaN (BROAD's ``nanmean`` rule)."""
    e = np.asarray(err, dtype=float)[np.asarray(mask, dtype=bool)]
    if not np.isfinite(e).any():
        return float("nan")
    return float(np.sqrt(np.nanmean(e**2)))


def broad_scores(est, rec) -> dict:
    """Inclination, heading and total RMSE (rad) of ``est`` on a BROAD `Recording`
    over its movement samples."""
    errs = error_angles(estimate_quat(est), rec.quat_ref)
    return {k: rmse_over(v, rec.movement) for k, v in errs.items()}


# ------------------------------------------------------------------------------ shipekf filter


