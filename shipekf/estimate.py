"""`Estimate`: what every estimator returns (attitude, gyro bias, and optionally covariances)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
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
    """

    t: np.ndarray
    euler: np.ndarray
    gyro_bias: np.ndarray
    P: np.ndarray | None = None
    innovation: np.ndarray | None = None
    innovation_cov: np.ndarray | None = None
    name: str = "estimate"

    def __post_init__(self):
        t = np.asarray(self.t, dtype=float)
        if t.ndim != 1:
            raise ValueError(f"Estimate.t must be 1-D, got shape {t.shape}")
        n = t.size
        object.__setattr__(self, "t", t)
        shapes = {"euler": (n, 3), "gyro_bias": (n, 3), "P": (n, 6, 6)}
        for key, shape in shapes.items():
            v = getattr(self, key)
            if v is None:
                continue
            v = np.asarray(v, dtype=float)
            if v.shape != shape:
                raise ValueError(f"Estimate.{key} must have shape {shape}, got {v.shape}")
            object.__setattr__(self, key, v)
        for key, nd in (("innovation", 2), ("innovation_cov", 3)):
            v = getattr(self, key)
            if v is not None:
                v = np.asarray(v, dtype=float)
                if v.ndim != nd or v.shape[0] != n:
                    raise ValueError(f"Estimate.{key} must have {nd} dimensions and {n} rows, got {v.shape}")
                object.__setattr__(self, key, v)

    def __len__(self) -> int:
        return self.t.size

    @property
    def std(self) -> np.ndarray | None:
        """Posterior standard deviations sqrt(diag P), shape (N, 6) (rad, rad/s); None without P."""
        if self.P is None:
            return None
        return np.sqrt(np.clip(np.diagonal(self.P, axis1=1, axis2=2), 0.0, None))

    def to_frame(self) -> pd.DataFrame:
        """The estimate as a DataFrame: ``t_s``, ``roll_rad``.., ``bias_p_rad_s``.., and
        ``roll_std_rad``.. ``bias_r_std_rad_s`` when P is known."""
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
        return pd.DataFrame(cols)
