r"""Recorded logs: the ``shipekf filter`` command, and BROAD's error measures.

:func:`filter_log` reads a BROAD trial (``.mat`` or the book's ``.npz``) or an Xsens MT
Manager text export (:mod:`shipekf.io`), runs :func:`shipekf.run_ekf` on it with **no**
configuration (so the defaults follow the data, :func:`shipekf.ekf.default_config`: the
accelerometer low-pass at min(5 Hz, 0.4 fs); BROAD is sampled at 285.7 Hz) and writes the
estimate as CSV.

Error measures of the BROAD benchmark
-------------------------------------
With estimate and reference quaternions :math:`q, q_{ref}` (``[w, x, y, z]``, body to ENU),
the error quaternion in earth coordinates is :math:`q_e = q \otimes q_{ref}^*`.  Its rotation
splits into a rotation about the vertical (heading) and one about a horizontal axis
(inclination):

.. math:: e_{incl} = 2\arccos\sqrt{w_e^2 + z_e^2},\qquad e_{head} = 2\arctan|z_e/w_e|,
          \qquad e_{total} = 2\arccos|w_e| .

A constant heading offset :math:`q = q_z(\delta)\,q_{ref}` gives :math:`q_e = q_z(\delta)` and no
inclination error, which is why gyro-and-accelerometer (6D) filters, whose yaw is not
aligned with the reference heading, are scored by inclination.  Each is reported as an RMSE
over the samples marked ``movement``, skipping those without reference (NaN).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .conventions import quat_from_euler
from .estimate import Estimate

PLOT_FORMATS = (".png", ".pdf", ".svg")


# ---------------------------------------------------------------------------- error measures
def quat_mult(p, q) -> np.ndarray:
    """Hamilton product ``p (x) q`` of ``[w, x, y, z]`` quaternions, shapes (..., 4)."""
    p = np.asarray(p, dtype=float)
    q = np.asarray(q, dtype=float)
    pw, px, py, pz = (p[..., i] for i in range(4))
    qw, qx, qy, qz = (q[..., i] for i in range(4))
    return np.stack([pw * qw - px * qx - py * qy - pz * qz,
                     pw * qx + px * qw + py * qz - pz * qy,
                     pw * qy - px * qz + py * qw + pz * qx,
                     pw * qz + px * qy - py * qx + pz * qw], axis=-1)


def quat_conj(q) -> np.ndarray:
    """Conjugate (inverse of a unit quaternion), shape (..., 4)."""
    q = np.array(q, dtype=float)
    q[..., 1:] *= -1.0
    return q


def estimate_quat(est) -> np.ndarray:
    """Quaternions (N, 4) of an estimate: its own ``quat`` when it has one (the peers), else
    :func:`shipekf.conventions.quat_from_euler` of its Euler angles.  An array is taken as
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


def run_ekf_records(imus, config=None, name: str = "ekf") -> list:
    """:func:`shipekf.run_ekf` on several records of different lengths, batched.

    The records are padded to the longest by repeating their last sample (the filter is
    causal, so the padding cannot change the samples before it), run together with
    :func:`shipekf.batch.run_ekf_batch` (``store="std"``), and cut back.  Each result equals
    ``run_ekf(imu, config)`` to rounding error; ``config`` defaults to
    :func:`shipekf.ekf.default_config` of the first record, so give records of one rate.

    Returns
    -------
    list of Estimate
        One per record, with ``std_`` (no full P), innovations and ``singular``.
    """
    from .batch import run_ekf_batch
    from .imu_data import ImuData

    imus = list(imus)
    n = max(len(i) for i in imus)
    padded = []
    for imu in imus:
        k = n - len(imu)
        if k == 0:
            padded.append(imu)
            continue
        step = float(np.median(imu.dt))
        t = np.concatenate([imu.t, imu.t[-1] + step * np.arange(1, k + 1)])
        rep = lambda a: None if a is None else np.vstack([a, np.repeat(a[-1:], k, axis=0)])  # noqa: E731
        padded.append(ImuData(t, rep(imu.gyro), rep(imu.accel), rep(imu.mag)))
    b = run_ekf_batch(padded, config, store="std", name=name)
    out = []
    for i, imu in enumerate(imus):
        m = len(imu)
        out.append(Estimate(t=imu.t, euler=b.euler[i, :m], gyro_bias=b.gyro_bias[i, :m], std_=b.std_[i, :m],
                            innovation=b.innovation[i, :m], innovation_cov=b.innovation_cov[i, :m],
                            singular=b.singular[i, :m], name=name))
    return out


# ------------------------------------------------------------------------------ shipekf filter
def read_log(log):
    """Read ``log`` by extension and content: ``(ImuData, kind)`` with kind ``"broad"`` or
    ``"xsens"``."""
    from . import io

    path = Path(log)
    if not path.is_file():
        raise ValueError(f"log {str(path)!r} does not exist or is not a file")
    try:
        with open(path, "rb") as fh:
            head = fh.read(8)
    except OSError as exc:
        raise ValueError(f"cannot read {str(path)!r}: {exc.strerror or exc}") from None
    suffix = path.suffix.lower()
    if suffix in (".mat", ".npz") or head.startswith((b"MATLAB", b"PK")):
        return io.read_broad(path).imu, "broad"
    if suffix in (".hdf5", ".h5"):
        raise ValueError(f"{str(path)!r}: HDF5 is not read; use the trial's .mat file "
                         "(BROAD ships both with the same data)")
    return io.read_xsens(path), "xsens"


def filter_log(log, output, plot=None) -> Estimate:
    """``shipekf filter LOG -o OUT.csv [--plot OUT.png]``: the EKF on a recorded log.

    Parameters
    ----------
    log : path
        A BROAD trial (``.mat``, ``.npz``) or an Xsens MT Manager export (text).
    output : path
        CSV written atomically: ``t_s``, ``roll_rad``, ``pitch_rad``, ``yaw_rad``,
        ``bias_p_rad_s``.., the standard deviations ``roll_std_rad``..
        ``bias_r_std_rad_s`` and ``singular`` (1 where pitch was near +-90 deg).
    plot : path, optional
        Also save :func:`shipekf.plots.recorded_estimate_figure` (``.png``, ``.pdf`` or
        ``.svg``), atomically.

    Returns
    -------
    Estimate

    Raises
    ------
    ValueError
        For a missing or malformed log, or a bad output path (before any work is done).
    """
    from .ekf import run_ekf
    from .io_utils import atomic_path, check_output

    output = check_output(output)
    if plot is not None:
        plot = Path(plot)
        if plot.suffix.lower() not in PLOT_FORMATS:
            raise ValueError(f"--plot {str(plot)!r}: allowed formats {', '.join(PLOT_FORMATS)}")
        if not plot.parent.is_dir():
            raise ValueError(f"plot folder {str(plot.parent)!r} does not exist")
    imu, _ = read_log(log)
    est = run_ekf(imu)
    df = est.to_frame()
    df["singular"] = est.singular.astype(int)
    with atomic_path(output) as tmp:
        df.to_csv(tmp, index=False, float_format="%.10g")
    if plot is not None:
        from . import plots

        fig = plots.recorded_estimate_figure(est, title=Path(log).name)
        with atomic_path(plot) as tmp:
            fig.savefig(tmp, format=plot.suffix.lower().lstrip("."))
        plots.close_all()
    return est
