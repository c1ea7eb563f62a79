"""`Estimate`: what every estimator returns (attitude, gyro bias, and optionally covariances)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import pandas as pd

ANGLES = ("roll", "pitch", "yaw")
BIASES = ("p", "q", "r")


@dataclass(frozen=True, eq=False)
class Estimate:
    """Time series of an attitude estimate.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Time (s).
    euler : ndarray, shape (N, 3)
        Estimated roll, pitch, yaw (rad).
    gyro_bias : ndarray, shape (N, 3)
        Estimated gyro biases b_p, b_q, b_r (rad/s); zeros for estimators that do not
        estimate them.
    P : ndarray, shape (N, 6, 6), or None
        Posterior covariance of [roll, pitch, yaw, b_p, b_q, b_r] (rad^2, rad^2/s, (rad/s)^2).
    innovation : ndarray, shape (N, m), or None
        Measurement innovations y_k (rad); row 0 is NaN when no update was made at t_0.
    innovation_cov : ndarray, shape (N, m, m), or None
        Their covariances S_k (rad^2).
    name : str
        Label of the estimator ("ekf", "cf", "accel", ...).
    std_ : ndarray, shape (N, 6), or None
        Posterior standard deviations, kept instead of P when the full covariance is not
        stored (batched runs with ``store="std"``).
    singular : ndarray of bool, shape (N,), or None
        Samples whose pitch was near +-90 deg, where the Euler-angle filter is singular
        (:mod:`shipekf.filters.ekf`); None for estimators that do not report it.

    Notes
    -----
    A batch of B runs (:func:`shipekf.run_ekf_batch`) has the same attributes with a leading
    axis of length B (``euler`` (B, N, 3), ...) and a shared ``t``; ``est[i]`` is run i.
    """

    t: np.ndarray
    euler: np.ndarray
    gyro_bias: np.ndarray
    P: np.ndarray | None = None
    innovation: np.ndarray | None = None
    innovation_cov: np.ndarray | None = None
    name: str = "estimate"
    std_: np.ndarray | None = None
    singular: np.ndarray | None = None

    def __post_init__(self):
        if not isinstance(self.name, str):
            raise ValueError(f"Estimate.name = {self.name!r} must be a str")
        t = np.asarray(self.t, dtype=float)
        if t.ndim != 1:
            raise ValueError(f"Estimate.t must be 1-D, got shape {t.shape}")
        n = t.size
        object.__setattr__(self, "t", t)
        euler = np.asarray(self.euler, dtype=float)
        if euler.ndim not in (2, 3) or euler.shape[-2:] != (n, 3):
            raise ValueError(f"Estimate.euler must have shape ({n}, 3) or (B, {n}, 3), got {euler.shape}")
        lead = euler.shape[:-2]  # () for one run, (B,) for a batch
        object.__setattr__(self, "euler", euler)
        shapes = {"gyro_bias": (n, 3), "P": (n, 6, 6), "std_": (n, 6)}
        for key, shape in shapes.items():
            v = getattr(self, key)
            if v is None:
                continue
            v = np.asarray(v, dtype=float)
            if v.shape != lead + shape:
                raise ValueError(f"Estimate.{key} must have shape {lead + shape}, got {v.shape}")
            object.__setattr__(self, key, v)
        for key, nd in (("innovation", 2), ("innovation_cov", 3)):
            v = getattr(self, key)
            if v is not None:
                v = np.asarray(v, dtype=float)
                if v.ndim != nd + len(lead) or v.shape[:len(lead) + 1] != lead + (n,):
                    raise ValueError(f"Estimate.{key} must have {nd + len(lead)} dimensions with leading "
                                     f"shape {lead + (n,)}, got {v.shape}")
                object.__setattr__(self, key, v)
        if self.singular is not None:
            v = np.asarray(self.singular, dtype=bool)
            if v.shape != lead + (n,):
                raise ValueError(f"Estimate.singular must have shape {lead + (n,)}, got {v.shape}")
            object.__setattr__(self, "singular", v)

    @property
    def batch_shape(self) -> tuple:
        """``()`` for one run, ``(B,)`` for a batch from :func:`shipekf.run_ekf_batch`."""
        return self.euler.shape[:-2]

    def __getitem__(self, i: int) -> "Estimate":
        """Run ``i`` of a batch, as a single-run `Estimate`."""
        if not self.batch_shape:
            raise TypeError("a single-run Estimate cannot be indexed; it has no batch axis")
        pick = lambda v: None if v is None else v[i]  # noqa: E731
        return Estimate(t=self.t, euler=self.euler[i], gyro_bias=self.gyro_bias[i], P=pick(self.P),
                        innovation=pick(self.innovation), innovation_cov=pick(self.innovation_cov),
                        std_=pick(self.std_), name=self.name, singular=pick(self.singular))

    def __len__(self) -> int:
        return self.t.size

    @property
    def std(self) -> np.ndarray | None:
        """Posterior standard deviations sqrt(diag P), shape (..., N, 6) (rad, rad/s); None
        without P."""
        if self.std_ is not None:
            return self.std_
        if self.P is None:
            return None
        return np.sqrt(np.clip(np.diagonal(self.P, axis1=-2, axis2=-1), 0.0, None))

    def columns(self) -> dict:
        """The estimate's columns, in order: ``t_s``, ``roll_rad``.., ``bias_p_rad_s``.., and
        ``roll_std_rad``.. ``bias_r_std_rad_s`` when P is known; each an array of shape (N,),
        a view of the estimate's own arrays (:meth:`to_frame` copies them into a DataFrame)."""
        if self.batch_shape:
            raise TypeError("columns() and to_frame() are for one run; use est[i]")
        cols = {"t_s": self.t}
        for i, a in enumerate(ANGLES):
            cols[f"{a}_rad"] = self.euler[:, i]
        for i, a in enumerate(BIASES):
            cols[f"bias_{a}_rad_s"] = self.gyro_bias[:, i]
        std = self.std
        if std is not None:
            for i, a in enumerate(ANGLES):
                cols[f"{a}_std_rad"] = std[:, i]
            for i, a in enumerate(BIASES):
                cols[f"bias_{a}_std_rad_s"] = std[:, 3 + i]
        return cols

    def to_frame(self) -> pd.DataFrame:
        """The estimate as a DataFrame of :meth:`columns`."""
        import pandas as pd   # here, not at the top: the command line's filters never need it

        return pd.DataFrame(self.columns())
