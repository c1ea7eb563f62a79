r"""Tuning on training seeds: the complementary filter's tau and the consistent EKF's R scale.

Every free parameter the book tunes is tuned here, on seeds kept apart from the ones it is
scored on (:data:`CALIBRATION_SEEDS`; the comparisons use seeds 0-19).

**One rule for every compared filter** (chapters *Comparison* and *Sea states*): each filter
is set up once, for the scenario's own sea (the *design sea*, the paper's Beaufort 6 by
default), and keeps those settings in every other sea.  Each filter's free parameter (the
complementary filter's tau, the EKF's roll/pitch R, which the paper does not give) is the
value of a grid with the lowest mean roll + pitch RMSE on the training seeds
(:func:`tuned_cf_tau`, :func:`tune_ekf_r`; :func:`design_scenario` does both).  Neither is
given the sea it is run in: :func:`shipekf.study.sweep.run_sweep` holds the settings fixed
across seas.

* :func:`tune_cf_tau`: the complementary filter's time constant, by grid search.
* :func:`tune_and_compare`: the same rule for any set of filters (:class:`Tunable`, e.g.
  :func:`simulated_filters`: the EKF with and without adaptive R, the CF, VQF, Madgwick,
  Mahony), tuned on training seeds and scored on test seeds.
* :func:`proposed_ekf_config`: the tuning proposed for consistency (the paper's filter
  with four settings changed, :mod:`shipekf.study.consistency` says why), and
  :func:`calibrate_r_scale`, the factor on its R that makes the roll/pitch NEES average
  its degrees of freedom.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterable, Sequence

import numpy as np
import pandas as pd

from shipekf.core.conventions import wrap_angle
from shipekf.core.validate import check_range
from shipekf.filters.complementary import complementary_angles
from shipekf.filters.measurements import accel_angles
from shipekf.study.simulation import simulate_batch


def tune_cf_tau(scenario, seeds, taus) -> pd.DataFrame:
    """Roll and pitch RMSE of the complementary filter over a grid of time constants.

    Parameters
    ----------
    scenario : shipekf.Scenario
        Simulated with :func:`shipekf.simulate`; its ``cf`` low-pass settings are used.
    seeds : iterable of int
        Simulation seeds (use seeds not used for the comparison).
    taus : array_like, shape (T,)
        Time constants (s), each in (0, 1e4].

    Returns
    -------
    pandas.DataFrame
        One row per (seed, tau): ``seed``, ``tau_s``, ``rmse_roll_rad``,
        ``rmse_pitch_rad``, ``rmse_sum_rad`` (roll + pitch).  The tuned tau minimises
        the mean of ``rmse_sum_rad`` over seeds:
        ``grid.groupby("tau_s").rmse_sum_rad.mean().idxmin()``.
    """
    from shipekf.study.simulation import simulate

    taus = np.array([check_range("tau", t, 0.0, 1e4, lo_open=True)
                     for t in np.atleast_1d(taus).tolist()])
    cf = scenario.cf
    rows = []
    for seed in seeds:
        sim = simulate(scenario, seed)
        acc = accel_angles(sim.imu.accel, sim.imu.fs, cf.lowpass_hz, cf.lowpass_order)
        euler = complementary_angles(sim.imu.gyro, acc, sim.imu.dt, taus)
        err = wrap_angle(euler[:, :, :2] - sim.euler[:, None, :2])
        rmse = np.sqrt(np.mean(err**2, axis=0))  # (T, 2)
        for tau, (r, p) in zip(taus, rmse):
            rows.append({"seed": int(seed), "tau_s": float(tau), "rmse_roll_rad": r,
                         "rmse_pitch_rad": p, "rmse_sum_rad": r + p})
    return pd.DataFrame(rows)


CF_TAUS = (0.3, 0.5, 0.7, 1.0, 1.5, 2.0, 3.0, 5.0, 7.0, 10.0, 15.0, 20.0, 30.0, 50.0, 100.0)
"""Grid (s) of the complementary filter's time constant for :func:`tuned_cf_tau`."""

R_GRID_DEG = (0.3, 0.5, 1.0, 1.5, 2.0, 3.0, 5.0, 7.0, 10.0, 15.0, 20.0, 30.0, 50.0, 70.0)
"""Grid (deg) of the EKF's roll/pitch measurement std for :func:`tune_ekf_r`."""


def tuned_cf_tau(scenario, seeds=None, taus=CF_TAUS) -> tuple[pd.DataFrame, float]:
    """The complementary filter's time constant by the book's rule, and its grid.

    Parameters
    ----------
    scenario : shipekf.Scenario
        The design sea's scenario.
    seeds : iterable of int, optional
        Training seeds (default :data:`CALIBRATION_SEEDS`).
    taus : array_like, shape (T,)
        Grid of time constants (s).

    Returns
    -------
    grid : pandas.DataFrame
        :func:`tune_cf_tau`'s table.
    tau : float
        The grid value with the lowest mean (over seeds) of roll + pitch RMSE, s.
    """
    grid = tune_cf_tau(scenario, CALIBRATION_SEEDS if seeds is None else seeds, taus)
    return grid, float(grid.groupby("tau_s").rmse_sum_rad.mean().idxmin())


def design_scenario(scenario, seeds=None, taus=CF_TAUS, r_grid_deg=R_GRID_DEG):
    """``scenario`` with every compared filter tuned by the one rule for its own sea.

    On the training ``seeds`` (default :data:`CALIBRATION_SEEDS`) of ``scenario``: the
    complementary filter's tau by :func:`tuned_cf_tau`, the EKF's roll/pitch R by
    :func:`tune_ekf_r` (the grid value with the lowest mean roll + pitch RMSE; yaw's R, P0
    and Q stay).  R is then set by hand, so :meth:`shipekf.Scenario.at_beaufort` keeps it.

    Returns
    -------
    scenario : shipekf.Scenario
        With ``cf.tau`` and ``ekf.r_std`` tuned.
    cf_grid : pandas.DataFrame
        :func:`tune_cf_tau`'s table.
    r_grid : pandas.DataFrame
        :func:`tune_ekf_r`'s table.
    """
    seeds = CALIBRATION_SEEDS if seeds is None else tuple(seeds)
    cf_grid, tau = tuned_cf_tau(scenario, seeds, taus)
    r_grid = tune_ekf_r(scenario, seeds, r_grid_deg)
    r = float(np.radians(r_grid.loc[r_grid["rmse_sum_deg"].idxmin(), "r_deg"]))
    tuned = scenario.replace(**{"cf.tau": tau, "ekf.r_std": (r, r, scenario.ekf.r_std[2])})
    return tuned, cf_grid, r_grid


def tune_ekf_r(scenario, seeds=None, r_grid_deg=R_GRID_DEG, data=None) -> pd.DataFrame:
    """Roll and pitch RMSE of ``scenario.ekf`` over a grid of roll/pitch measurement stds.

    The complementary filter's rule (:func:`tuned_cf_tau`) applied to the EKF: one value r
    for the roll and pitch entries of R (yaw kept), the mean roll + pitch RMSE over the
    training ``seeds`` (default :data:`CALIBRATION_SEEDS`) for each.

    Parameters
    ----------
    r_grid_deg : array_like, shape (G,)
        Measurement stds, deg, each in (0, 90].
    data : tuple, optional
        ``(imus, truth_euler, truth_bias)`` of :func:`shipekf.study.simulation.simulate_batch`
        on the same seeds.

    Returns
    -------
    pandas.DataFrame
        One row per grid value: ``r_deg``, ``rmse_roll_deg``, ``rmse_pitch_deg`` (means
        over seeds) and ``rmse_sum_deg``.
    """
    seeds = CALIBRATION_SEEDS if seeds is None else seeds
    grid = [check_range("r", r, 0.0, 90.0, lo_open=True) for r in np.atleast_1d(r_grid_deg).tolist()]
    data = simulate_batch(scenario, seeds) if data is None else data
    rows = []
    for r in grid:
        cfg = scenario.ekf.replace(r_std=(np.radians(r), np.radians(r), scenario.ekf.r_std[2]))
        rmse = np.degrees(batch_metrics(scenario, seeds, cfg, data=data).rmse).mean(axis=0)
        rows.append({"r_deg": float(r), "rmse_roll_deg": float(rmse[0]),
                     "rmse_pitch_deg": float(rmse[1]), "rmse_sum_deg": float(rmse[0] + rmse[1])})
    return pd.DataFrame(rows)


PROPOSED_R_SCALE = 0.41
"""Default ``r_scale`` of :func:`proposed_ekf_config`, the result of :func:`calibrate_r_scale` on
the paper scenario (Beaufort 6), seeds 1000-1019, rounded to two decimals; the chapter *Sea
states* (notebooks/07-sea-states) runs that calibration."""


CALIBRATION_SEEDS = tuple(range(1000, 1020))
"""Seeds used to calibrate ``r_scale`` (the comparison uses 0-19)."""


def proposed_ekf_config(scenario, r_scale: float = PROPOSED_R_SCALE):
    """The tuning proposed for consistency (module docstring), for ``scenario``.

    Parameters
    ----------
    scenario : shipekf.Scenario
        Its sensor gives the angle random walk and the turn-on bias; its sea, ship, rate and
        EKF low-pass give the equivalent-white R (:func:`shipekf.study.noise_model.accel_angle_r_std`).
    r_scale : float
        Factor on that R's standard deviations, in (0, 10].

    Returns
    -------
    EkfConfig
        ``scenario.ekf`` with Q's angle intensities = N_g², P0's biases = the turn-on bias
        (at least 1e-6 rad/s), R = r_scale x equivalent-white, and ``yaw_source="none"``.
    """
    from shipekf.study.noise_model import accel_angle_r_std

    r_scale = check_range("r_scale", r_scale, 0.0, 10.0, lo_open=True)
    ekf, sensor = scenario.ekf, scenario.sensor
    arw2 = sensor.gyro_noise_density**2
    q = (arw2,) * 3 + tuple(ekf.q_psd[3:])
    b0 = max(sensor.gyro_turn_on_bias, 1e-6)
    p0 = tuple(ekf.p0_std[:3]) + (b0,) * 3
    r = r_scale * accel_angle_r_std(scenario)
    return ekf.replace(q_psd=q, p0_std=p0, r_std=(float(r[0]), float(r[1]), ekf.r_std[2]),
                       yaw_source="none")


def batch_metrics(scenario, seeds: Iterable[int], config=None, data=None):
    """:func:`shipekf.filters.batch.ekf_batch_metrics` of ``scenario`` on ``seeds``.

    ``config`` defaults to ``scenario.ekf``; ``data`` = ``(imus, truth_euler, truth_bias)``
    from an earlier call of :func:`shipekf.study.simulation.simulate_batch` avoids simulating again.
    """
    from shipekf.filters.batch import ekf_batch_metrics

    imus, te, tb = simulate_batch(scenario, seeds) if data is None else data
    return ekf_batch_metrics(imus, te, tb, scenario.ekf if config is None else config)


def calibrate_r_scale(scenario, seeds: Sequence[int] = CALIBRATION_SEEDS,
                      scales: Sequence[float] = (0.3, 0.4, 0.5, 0.7, 1.0)) -> tuple[float, pd.DataFrame]:
    """The ``r_scale`` at which the roll/pitch NEES of :func:`proposed_ekf_config` averages 2.

    Runs the proposed filter on ``seeds`` for each of ``scales`` (increasing), and
    interpolates log(mean NEES) linearly in log(scale) to the value 2 (the roll/pitch
    degrees of freedom).

    Returns
    -------
    r_scale : float
        The interpolated scale (NaN when 2 is not bracketed by the grid).
    grid : pandas.DataFrame
        One row per scale: ``r_scale``, ``nees_att`` (mean over runs and steps),
        ``rmse_roll_deg``, ``rmse_pitch_deg`` (means over runs).
    """
    scales = np.array([check_range("scale", s, 0.0, 10.0, lo_open=True) for s in scales], dtype=float)
    if scales.size < 2 or np.any(np.diff(scales) <= 0):
        raise ValueError("scales must be at least 2 increasing values")
    data = simulate_batch(scenario, seeds)
    rows = []
    for s in scales:
        bm = batch_metrics(scenario, seeds, proposed_ekf_config(scenario, s), data=data)
        rmse = np.degrees(bm.rmse).mean(axis=0)
        rows.append({"r_scale": float(s), "nees_att": float(bm.nees_att.mean()),
                     "rmse_roll_deg": float(rmse[0]), "rmse_pitch_deg": float(rmse[1])})
    grid = pd.DataFrame(rows)
    x, y = np.log(grid["r_scale"].to_numpy()), np.log(grid["nees_att"].to_numpy())
    target = np.log(2.0)
    scale = float("nan")
    for i in range(len(x) - 1):
        if (y[i] - target) * (y[i + 1] - target) <= 0 and y[i] != y[i + 1]:
            scale = float(np.exp(x[i] + (target - y[i]) * (x[i + 1] - x[i]) / (y[i + 1] - y[i])))
            break
    return scale, grid


# ---------------------------------------------------------------- the rule for any set of filters
@dataclass(frozen=True)
class Tunable:
    """A compared filter and the grid of its free parameter(s).

    Attributes
    ----------
    label : str
        Its name in tables and figures.
    estimate : callable
        ``estimate(imu, value) -> Estimate``: one record, the free parameter(s) at ``value``.
    grid : tuple
        The values tried (numbers, or tuples for several parameters).
    describe : callable
        ``describe(value) -> str``, the value with its names and units (for tables).
    batch : callable, optional
        ``batch(imus, value) -> ndarray (B, N, 3)``: Euler angles (rad) of B records of equal
        length at once; by default ``estimate`` on each.
    """

    label: str
    estimate: Callable
    grid: tuple
    describe: Callable
    batch: Callable | None = None

    def run(self, imus, value) -> np.ndarray:
        """Euler angles (rad), shape (B, N, 3), of the filter on each of ``imus``."""
        if self.batch is not None:
            return self.batch(imus, value)
        return np.stack([self.estimate(imu, value).euler for imu in imus])


def simulated_filters(scenario) -> dict:
    """The compared filters of the simulated chapters, each with its grid (:class:`Tunable`).

    The EKF (paper's P0 and Q; free: the roll/pitch R std ``r``, rad), the EKF with adaptive
    R (free: ``r``, the gain c and the smoothing time constant, s), the complementary
    filter (tau, s), VQF with rest detection off (``tauAcc``, s), Madgwick (beta, rad/s) and
    Mahony (Kp, rad/s; Ki, rad/s^2).  ``scenario.ekf`` and ``scenario.cf`` give the rest of
    their settings.  BROAD's hand-motion gains (:mod:`shipekf.filters.peers`) lie inside the grids.
    """
    from shipekf.filters import peers
    from shipekf.filters.batch import run_ekf_batch
    from shipekf.filters.complementary import run_complementary
    from shipekf.filters.ekf import run_ekf

    ekf = scenario.ekf

    def cfg(value):
        r, c, tau = value if isinstance(value, tuple) else (value, 0.0, ekf.adaptive_r_tau)
        return ekf.replace(r_std=(float(r), float(r), ekf.r_std[2]), adaptive_r=float(c), adaptive_r_tau=float(tau))

    def ekf_batch(imus, value):
        return run_ekf_batch(imus, cfg(value), store="none").euler

    def ekf_one(imu, value):
        return run_ekf(imu, cfg(value))

    d = np.degrees
    return {
        "EKF": Tunable("EKF", ekf_one, tuple(float(np.radians(r)) for r in R_GRID_DEG),
                       lambda v: f"r = {d(v):.3g} deg", ekf_batch),
        "EKF, adaptive R": Tunable(
            "EKF, adaptive R", ekf_one,
            tuple((float(np.radians(r)), c, tau) for r in (1.0, 3.0, 10.0, 30.0) for c in (1e2, 1e3, 1e4, 1e5)
                  for tau in (0.0, 5.0)),
            lambda v: f"r = {d(v[0]):.3g} deg, c = {v[1]:.0e}, tau = {v[2]:g} s", ekf_batch),
        "CF": Tunable("CF", lambda imu, tau: run_complementary(imu, scenario.cf.replace(tau=tau)),
                      CF_TAUS, lambda v: f"tau = {v:g} s"),
        "VQF": Tunable("VQF", lambda imu, v: peers.run_vqf(imu, tauAcc=v, restBiasEstEnabled=False),
                       (0.03, 0.1, 0.3, 1.0, 3.0, 10.0, 30.0, 100.0), lambda v: f"tauAcc = {v:g} s"),
        "Madgwick": Tunable("Madgwick", lambda imu, b: peers.run_madgwick(imu, beta=b, engine="numba"),
                            (0.0003, 0.001, 0.003, 0.01, 0.03, 0.1, 0.3), lambda v: f"beta = {v:g} rad/s"),
        "Mahony": Tunable("Mahony", lambda imu, v: peers.run_mahony(imu, kp=v[0], ki=v[1], engine="numba"),
                          tuple((kp, ki) for kp in (0.01, 0.03, 0.1, 0.3, 1.0, 3.0)
                                for ki in (0.0, 0.001, 0.01, 0.1, 0.3, 1.0)),
                          lambda v: f"Kp = {v[0]:g} rad/s, Ki = {v[1]:g} rad/s²"),
    }


SMSFUSION_VRU_VELOCITY_STDS = (1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0)
"""Grid (m/s) of the smsfusion VRU's zero-velocity pseudo-measurement std (its default 10 m/s inside)."""


def smsfusion_filters(lever_arm=None) -> dict:
    """smsfusion's VRU as a compared filter (:class:`Tunable`), kept out of :func:`simulated_filters`:
    it steps in Python, 150-250 times VQF's cost per sample (4-6 s for 600 s at 100 Hz).

    Free: the zero-velocity pseudo-measurement's std ``velocity_std`` (m/s, applied at every
    sample, :data:`SMSFUSION_VRU_VELOCITY_STDS`); the rest at the adapter's defaults
    (:func:`shipekf.filters.peers.run_smsfusion_vru`), with ``lever_arm`` (m, body frame) when
    given.  Merge it with the others: ``{**simulated_filters(sc), **smsfusion_filters()}``.

    Parameters
    ----------
    lever_arm : 3 floats, optional
        The sensor's position relative to the centre of rotation, body frame (m).

    Returns
    -------
    dict
        ``{"smsfusion VRU": Tunable}``.
    """
    from shipekf.filters import peers

    return {"smsfusion VRU": Tunable(
        "smsfusion VRU", lambda imu, v: peers.run_smsfusion_vru(imu, lever_arm=lever_arm, velocity_std=v),
        SMSFUSION_VRU_VELOCITY_STDS, lambda v: f"velocity std = {v:g} m/s")}


@dataclass(frozen=True)
class Comparison:
    """Result of :func:`tune_and_compare`.

    Attributes
    ----------
    picks : dict
        Filter label -> the tuned value.
    training : pandas.DataFrame
        One row per (filter, grid value): ``filter``, ``value``, mean ``roll_deg``,
        ``pitch_deg`` and ``sum_deg`` over the training seeds.
    test : pandas.DataFrame
        One row per (test seed, filter): ``seed``, ``estimator``, ``roll``, ``pitch``, ``yaw``
        RMSE in deg, with the tuned values.
    train_seeds, test_seeds : tuple of int
    """

    picks: dict
    training: pd.DataFrame
    test: pd.DataFrame
    train_seeds: tuple
    test_seeds: tuple

    def at_edge(self, filters: dict) -> list:
        """Labels of the filters whose tuned value lies on the edge of their grid (for a
        grid of tuples: any parameter at its smallest or largest value; parameters with
        fewer than three values, such as an on/off choice, are not counted)."""
        out = []
        for label, f in filters.items():
            pick = np.atleast_1d(np.asarray(self.picks[label], dtype=float))
            grid = np.asarray(f.grid, dtype=float).reshape(len(f.grid), -1)
            wide = np.array([np.unique(grid[:, j]).size >= 3 for j in range(grid.shape[1])])
            edge = (pick <= grid.min(axis=0)) | (pick >= grid.max(axis=0))
            if np.any(edge & wide):
                out.append(label)
        return out

    def table(self, filters: dict, digits: int = 3) -> pd.DataFrame:
        """For display: per filter its tuned value (``filters``' ``describe``), and the roll and
        pitch RMSE (deg) over the test seeds as "mean [lo, hi]" (95 % Student-t interval)."""
        sm = self.summary()
        out = {}
        for label, row in sm.iterrows():
            out[label] = {"tuned on the training seeds": filters[label].describe(self.picks[label])}
            for a in ("roll", "pitch"):
                out[label][f"{a} RMSE (deg)"] = (f"{row[f'{a}_deg']:.{digits}f} "
                                                 f"[{row[f'{a}_lo']:.{digits}f}, {row[f'{a}_hi']:.{digits}f}]")
        return pd.DataFrame.from_dict(out, orient="index")

    def summary(self) -> pd.DataFrame:
        """Per filter: mean roll and pitch RMSE (deg) over the test seeds, their 95 %
        Student-t intervals and n."""
        from shipekf.study.metrics import mean_ci

        rows = {}
        for label, sub in self.test.groupby("estimator", sort=False):
            row = {}
            for a in ("roll", "pitch"):
                m, lo, hi = mean_ci(sub[a])
                row.update({f"{a}_deg": m, f"{a}_lo": lo, f"{a}_hi": hi})
            row["n"] = len(sub)
            rows[label] = row
        return pd.DataFrame.from_dict(rows, orient="index")


def tune_and_compare(scenario, filters: dict, train_seeds: Sequence[int], test_seeds: Sequence[int]) -> Comparison:
    """The book's one rule on any set of filters: tune on ``train_seeds``, score on ``test_seeds``.

    Each filter's value is the grid value with the lowest mean (over the training seeds)
    roll + pitch RMSE; every filter is then scored with it on the test seeds, the same
    simulated records for all.  Nothing of the test seeds is seen by the tuning.

    Parameters
    ----------
    scenario : shipekf.Scenario
    filters : dict of str -> Tunable
        E.g. (a subset of) :func:`simulated_filters`.
    train_seeds, test_seeds : sequence of int
        Disjoint.

    Returns
    -------
    Comparison
    """
    from shipekf.study.metrics import rmse

    train_seeds, test_seeds = tuple(int(s) for s in train_seeds), tuple(int(s) for s in test_seeds)
    if not train_seeds or not test_seeds:
        raise ValueError("train_seeds and test_seeds must both be non-empty")
    shared = sorted(set(train_seeds) & set(test_seeds))
    if shared:
        raise ValueError(f"train_seeds and test_seeds share {shared}; they must be disjoint")
    imus, truth, _ = simulate_batch(scenario, train_seeds)
    rows, picks = [], {}
    for label, f in filters.items():
        best, best_sum = None, np.inf
        for value in f.grid:
            eul = f.run(imus, value)
            r = np.degrees([rmse(eul[i], truth[i]) for i in range(len(imus))]).mean(axis=0)
            rows.append({"filter": label, "value": value, "roll_deg": float(r[0]), "pitch_deg": float(r[1]),
                         "sum_deg": float(r[0] + r[1])})
            if r[0] + r[1] < best_sum:
                best, best_sum = value, r[0] + r[1]
        picks[label] = best
    imus, truth, _ = simulate_batch(scenario, test_seeds)
    test = []
    for label, f in filters.items():
        eul = f.run(imus, picks[label])
        for i, s in enumerate(test_seeds):
            r = np.degrees(rmse(eul[i], truth[i]))
            test.append({"seed": s, "estimator": label, "roll": r[0], "pitch": r[1], "yaw": r[2]})
    return Comparison(picks, pd.DataFrame(rows), pd.DataFrame(test), train_seeds, test_seeds)
