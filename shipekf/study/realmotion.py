r"""The study of the chapter *A filter for real motion*: filters on realistic hulls and on BROAD,
each tuned by one procedure on training data and scored on disjoint data.

Hull cases
----------
:data:`HULL_CASES` spans Beaufort 4-9, wave headings 90-180 deg, ship speeds 0-8 m/s and lever
arms up to 40 m; each is 600 s at 100 Hz of the frequency-dependent RAO hull
(``ship.model="rao"``) with the rigid-body specific force at the sensor.  The score of a run
is the worst of the roll and pitch RMSE over the samples after :data:`SCORE_AFTER` s.

Fair comparison
---------------
Every filter has one free parameter (:data:`FILTERS`: its name, its default and a log-spaced
grid around it).  :func:`tune` runs the grid on the *training* runs and keeps the value with
the lowest mean score; that value is then scored on the *test* runs, whose seeds
(:data:`TEST_SEEDS`) no tuning sees.  Each case draws its runs with its own seeds
(:func:`case_seed`), so the runs are independent.  On BROAD's four shipped trials the same rule is applied
leave-one-trial-out (:func:`broad_loo`): each trial is scored with the value the other three
chose.  Only what a filter on a ship has goes in: the IMU samples, the datasheet (each
filter's defaults) and, for the lever-arm variant of the MEKF, the mounting.  The MEKF's other
settings were chosen on development seeds (:data:`DEV_SEEDS` and the ones it names) of the same
cases, so the test runs bring new waves and sensor noise, not new cases; the tanker
(:data:`TANKER_CASES`) is the new hull.  Test seeds that were read while that work went on were
retired (:data:`RETIRED_TEST_SEEDS`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
import pandas as pd

from shipekf.core.conventions import quat_from_euler
from shipekf.filters.batch import run_ekf_batch
from shipekf.filters.complementary import complementary_angles, run_complementary
from shipekf.filters.config import CfConfig, EkfConfig
from shipekf.filters.measurements import accel_angles
from shipekf.filters.mekf import DESIGN, MekfConfig, run_mekf
from shipekf.filters.mekf.switch import tilt_agreement
from shipekf.filters import peers
from shipekf.sensors.datasheet import MARINE_MRU
from shipekf.sensors.imu_data import ImuData
from shipekf.study.metrics import mean_ci, rmse
from shipekf.study.scenario import Scenario
from shipekf.study.scores import broad_scores
from shipekf.study.simulation import simulate

__all__ = ["HullCase", "HullRun", "FilterSpec", "HULL_CASES", "TRAIN_SEEDS", "TEST_SEEDS", "DEV_SEEDS", "PAPER_SEEDS", "SCORE_AFTER", "FILTERS",
           "TANKER_CASES", "TANKER_SEEDS", "RETIRED_TEST_SEEDS", "RETIRED_START_SEEDS", "RETIRED_DESIGN_SEEDS", "RETIRED_SWITCH_SEEDS", "RETIRED_TANKER_SEEDS",
           "RETIRED_TANKER_DESIGN_SEEDS", "RETIRED_TANKER_SWITCH_SEEDS", "RETIRED_TANKER_REST_SEEDS",
           "RETIRED_PAPER_SEEDS", "HULL_FILTERS", "PAPER_DEV_SEEDS", "TANKER_DEV_SEEDS", "tanker_runs", "RUN_DURATION", "RUN_FS",
           "TARGET_WORST_LEVER", "TARGET_WORST_NOLEVER", "TARGET_BROAD_RATIO", "TARGET_NEES_INSIDE",
           "hull_scenario", "case_seed", "hull_runs", "training_runs", "test_runs", "evaluate", "pick", "worst_axis_rmse",
           "run_filter", "tune", "score", "summary", "broad_loo", "broad_heading", "tilt_nees", "tilt_nees_runs", "ablation",
           "ABLATION", "deg"]

PAPER_SEEDS = tuple(range(621, 641))
"""Twenty seeds for the comparison on the paper's own scenario, 90 s each.  One 90 s record
says little; two test seeds put the MEKF ahead on one set of seeds and behind on another.  They
first ran on the MEKF with its hull switch (:data:`RETIRED_PAPER_SEEDS`)."""
RETIRED_PAPER_SEEDS = tuple(range(601, 621))
"""The paper scenario's former seeds, read after each change of the MEKF up to its hull switch,
which was designed on :data:`PAPER_DEV_SEEDS` instead."""
PAPER_DEV_SEEDS = tuple(range(3501, 3521))
"""Development seeds of the paper's scenario, on which the hull switch's window was chosen."""
SCORE_AFTER = 200.0
"""Seconds at the start of each hull run left out of its score (the filters' start-up)."""
RUN_DURATION = 600.0
"""Length of every hull run of the study, training, test and tanker (s)."""
RUN_FS = 100.0
"""Sample rate of every hull run of the study (Hz)."""
TARGET_WORST_LEVER = MARINE_MRU["MRU 3"]["si"]
"""Target for the worst test run's worst-axis RMSE with the lever arm given, in rad; it is a
Kongsberg Seatex MRU 3's roll and pitch accuracy (:data:`shipekf.sensors.datasheet.MARINE_MRU`)."""
TARGET_WORST_NOLEVER = math.radians(0.15)
"""Target for the worst test run's worst-axis RMSE without the lever arm, in rad."""
TARGET_BROAD_RATIO = 1.2
"""Target for the default MEKF's inclination RMSE on each BROAD trial, as a ratio to VQF's."""
TARGET_NEES_INSIDE = 0.9
"""The tilt NEES target, as the fraction of samples (after :data:`SCORE_AFTER`) at which the
run average lies inside its 95 % chi-square band."""
TRAIN_SEEDS = (11,)
"""Seeds of the training runs (one per case, 600 s each, like the test runs)."""
DEV_SEEDS = tuple(range(3301, 3313))
"""Development seeds the hull model's design (``MekfConfig(model="hull")``) was chosen
on, looking at accuracy and NEES; neither training nor test seeds (seeds 3401-3406 then
confirmed it once, blind).  3101-3108 were used the same way before."""
TEST_SEEDS = (505, 506)
"""Seeds of the test runs (600 s each); no tuning sees them, and no design choice was made on
them (:data:`RETIRED_TEST_SEEDS` says which seeds were retired, and why)."""
RETIRED_START_SEEDS = (201, 202, 203, 204, 401, 402)
"""Former test seeds, looked at while the MEKF's start values (``MekfDesign.tilt_std``,
``initial_velocity_std``) were chosen (:data:`RETIRED_TEST_SEEDS`)."""
RETIRED_DESIGN_SEEDS = (501, 502)
"""Former test seeds, read after each later design change (:data:`RETIRED_TEST_SEEDS`)."""
RETIRED_SWITCH_SEEDS = (503, 504)
"""Former test seeds, scored before the hull switch (``MekfConfig.model = "auto"``) was designed
and read while it was (:data:`RETIRED_TEST_SEEDS`)."""
RETIRED_TEST_SEEDS = RETIRED_START_SEEDS + RETIRED_DESIGN_SEEDS + RETIRED_SWITCH_SEEDS
"""Former test seeds, not used again.  Seeds 201-204 and 401-402 were looked at while the
MEKF's start values (``MekfDesign.tilt_std``, ``initial_velocity_std``) were chosen.  Seeds 501 and 502
were scored, and their scores read, after each later change of the MEKF and its wave model
while the chapter *A filter for real motion* was written (each change was chosen on the
development seeds, :data:`DEV_SEEDS`, but a test that is read after every change stops being
blind), so they were retired once the design was frozen, and :data:`TEST_SEEDS` first ran on
that design.  Seeds 503 and 504 then showed the default missing its target on a hull where
the wave model met it; the hull switch that followed was designed on the development seeds,
but the default it changed had been read on them, so they were retired too."""


@dataclass(frozen=True)
class HullCase:
    """One sea, heading, speed and mounting of the hull study."""

    beaufort: int
    heading_deg: float
    speed: float
    lever_arm: tuple

    @property
    def label(self) -> str:
        x, y, z = self.lever_arm
        return (f"B{self.beaufort}, {self.heading_deg:.0f} deg, {self.speed:g} m/s, "
                f"r=({x:g}, {y:g}, {z:g}) m")


HULL_CASES = (
    HullCase(4, 150.0, 8.0, (10.0, 0.0, 0.0)),
    HullCase(5, 120.0, 3.0, (20.0, -5.0, -8.0)),
    HullCase(6, 135.0, 0.0, (5.0, 2.0, -10.0)),
    HullCase(7, 165.0, 6.0, (40.0, 0.0, -12.0)),
    HullCase(8, 180.0, 5.0, (30.0, 5.0, -15.0)),
    HullCase(9, 90.0, 0.0, (0.0, 0.0, -5.0)),
)
"""The six hull cases (Beaufort number, wave heading, ship speed, lever arm) of the study."""


def hull_scenario(case: HullCase, duration: float = RUN_DURATION, fs: float = RUN_FS, ship=None) -> Scenario:
    """The paper's scenario at ``case``'s Beaufort number, with the RAO hull (or ``ship``, a
    :class:`shipekf.ShipResponse` such as the tanker's table hull), the case's heading and speed,
    and the rigid-body specific force at the lever arm."""
    base = Scenario.paper().at_beaufort(case.beaufort)
    if ship is not None:
        base = base.replace(ship=ship)
    else:
        base = base.replace(**{"ship.model": "rao"})
    return base.replace(
        fs=fs, duration=duration, **{"ship.heading_deg": case.heading_deg,
                                     "ship.speed": case.speed, "sensor.accel_model": "rigid-body",
                                     "sensor.lever_arm": case.lever_arm})


def case_seed(case: HullCase, seed: int) -> int:
    """The simulation seed of ``case``'s run ``seed``: a different one for every case, so that
    no two runs of the study share their wave phases or sensor noise (the runs of one seed
    would otherwise be correlated across the cases, which intervals over runs do not allow for)."""
    x, y, z = case.lever_arm
    key = [int(seed), int(case.beaufort)] + [int(round(100 * v)) + 2**20 for v in
                                             (case.heading_deg, case.speed, x, y, z)]
    return int(np.random.SeedSequence(key).generate_state(1)[0])


@dataclass(frozen=True, eq=False)
class HullRun:
    """What the filters and the scores need of one simulated run: ``seed`` is the study's
    seed, drawn as :func:`case_seed` of the case."""

    case: HullCase
    seed: int
    imu: ImuData
    euler: np.ndarray
    after: float = SCORE_AFTER


def hull_runs(cases: Sequence[HullCase], seeds: Sequence[int], duration: float = RUN_DURATION,
              fs: float = RUN_FS, after: float = SCORE_AFTER, ship=None) -> list:
    """One :class:`HullRun` per case and seed (case-major), scored after ``after`` s; ``ship``
    as in :func:`hull_scenario`."""
    out = []
    for case in cases:
        sc = hull_scenario(case, duration, fs, ship=ship)
        for seed in seeds:
            sim = simulate(sc, case_seed(case, seed))
            out.append(HullRun(case=case, seed=int(seed), imu=sim.imu, euler=sim.euler, after=after))
    return out


def training_runs(cases: Sequence[HullCase] = HULL_CASES) -> list:
    """The training runs: :data:`TRAIN_SEEDS`, :data:`RUN_DURATION` s each, scored after :data:`SCORE_AFTER` s."""
    return hull_runs(cases, TRAIN_SEEDS, RUN_DURATION, after=SCORE_AFTER)


def test_runs(cases: Sequence[HullCase] = HULL_CASES) -> list:
    """The test runs: :data:`TEST_SEEDS`, :data:`RUN_DURATION` s each, scored after :data:`SCORE_AFTER` s."""
    return hull_runs(cases, TEST_SEEDS, RUN_DURATION, after=SCORE_AFTER)


TANKER_CASES = (
    HullCase(5, 120.0, 3.0, (50.0, -5.0, -10.0)),
    HullCase(6, 135.0, 5.0, (20.0, 0.0, -15.0)),
    HullCase(7, 165.0, 6.0, (100.0, 0.0, -20.0)),
    HullCase(8, 90.0, 0.0, (5.0, 10.0, -12.0)),
)
"""The tanker's cases, in bow-quartering, head and beam seas, with sensors from amidships to near the bow."""

TANKER_DEV_SEEDS = tuple(range(3411, 3422))
"""Development seeds of the tanker, on which the rest test's stretch (``MekfDesign.rest_time``)
was chosen."""
TANKER_SEEDS = (710, 711, 712)
"""The tanker's test seeds (drawn through :func:`case_seed`); no tuning has seen them, and
they first ran on the frozen design (:data:`RETIRED_TANKER_SEEDS`)."""
RETIRED_TANKER_DESIGN_SEEDS = (701, 702, 703)
"""The tanker's former test seeds, retired with :data:`RETIRED_DESIGN_SEEDS`."""
RETIRED_TANKER_SWITCH_SEEDS = (704, 705, 706)
"""The tanker's former test seeds, retired with :data:`RETIRED_SWITCH_SEEDS`."""
RETIRED_TANKER_REST_SEEDS = (707, 708, 709)
"""The tanker's former test seeds that showed the rest test firing on a moving tanker.  On seed
708 the rest updates of a few seconds left the general model, with no lever arm given, 0.285 deg
off (0.030 with the rest test off), and kept the hull switch from choosing the hull model; the
longer rest stretch that followed (``MekfDesign.rest_time``, 2 s to 5 s) was chosen on
development runs of the tanker, which showed the same, but these seeds had been read."""
RETIRED_TANKER_SEEDS = RETIRED_TANKER_DESIGN_SEEDS + RETIRED_TANKER_SWITCH_SEEDS + RETIRED_TANKER_REST_SEEDS
"""The tanker's former test seeds, retired for the reasons :data:`RETIRED_TEST_SEEDS` and
:data:`RETIRED_TANKER_REST_SEEDS` give."""


def tanker_runs(cases: Sequence[HullCase] = TANKER_CASES, seeds: Sequence[int] = TANKER_SEEDS) -> list:
    """Test runs on the tanker of ``scenarios/tanker.toml`` (its WAMIT table hull), 600 s each."""
    from shipekf.study.scenario import TANKER_SCENARIO

    return hull_runs(cases, seeds, RUN_DURATION, after=SCORE_AFTER, ship=Scenario.load(TANKER_SCENARIO).ship)


def worst_axis_rmse(euler, truth, t, after: float = SCORE_AFTER) -> float:
    """Worst of the roll and pitch RMSE (rad, :func:`shipekf.study.metrics.rmse`) over
    ``t >= t[0] + after``."""
    m = np.asarray(t) >= t[0] + after
    return float(rmse(np.asarray(euler)[m], np.asarray(truth)[m])[:2].max())


# ------------------------------------------------------------------------------ the filters
def _mekf(lever: bool):
    def run(imu, value, lever_arm):
        r = lever_arm if lever else (0.0, 0.0, 0.0)
        return run_mekf(imu, MekfConfig(lever_arm=r, wave_residual_gain=value)).euler
    return run


def _mekf_general(imu, value, lever_arm):
    return run_mekf(imu, MekfConfig(lever_arm=lever_arm, velocity_gain=value, model="general")).euler


def _mekf_wave(imu, value, lever_arm):
    return run_mekf(imu, MekfConfig(model="hull", lever_arm=lever_arm, wave_residual_gain=value)).euler


def _vqf(imu, value, lever_arm):
    return peers.run_vqf(imu, tauAcc=value).euler


def _madgwick(imu, value, lever_arm):
    return peers.run_madgwick(imu, beta=value, engine="numba").euler


def _cf(imu, value, lever_arm):
    return run_complementary(imu, CfConfig(tau=value)).euler


def _cf_multi(imu, values, lever_arm):
    """The complementary filter for several time constants in one pass."""
    cfg = CfConfig()
    acc = accel_angles(imu.accel, imu.fs, cfg.lowpass_hz, cfg.lowpass_order)
    out = complementary_angles(imu.gyro, acc, imu.dt, np.asarray(values, dtype=float))
    return [out[:, i] for i in range(len(values))]


def _ekf_adaptive(imus, value):
    return run_ekf_batch(imus, EkfConfig(adaptive_r=value), store="none").euler


@dataclass(frozen=True)
class FilterSpec:
    """A compared filter: its free parameter, default and tuning grid; ``run(imu, value,
    lever_arm)`` gives Euler angles (N, 3), or ``batch(imus, value)`` (B, N, 3) for all runs
    at once."""

    label: str
    parameter: str
    default: float
    grid: tuple
    run: Callable | None = None
    batch: Callable | None = None
    multi: Callable | None = None


FILTERS = {
    "ekf-adaptive": FilterSpec("paper's EKF + adaptive R", "adaptive_r", 1e4,
                               (1e3, 1e4, 1e5, 1e6), batch=_ekf_adaptive),
    "cf": FilterSpec("complementary", "tau (s)", 1.0, (1.0, 3.0, 10.0, 30.0, 100.0), run=_cf,
                     multi=_cf_multi),
    "madgwick": FilterSpec("Madgwick", "beta (rad/s)", peers.BROAD_MADGWICK_BETA,
                           (0.003, 0.01, 0.03, 0.12), run=_madgwick),
    "vqf": FilterSpec("VQF", "tauAcc (s)", 3.0, (1.0, 3.0, 10.0, 30.0, 100.0), run=_vqf),
    "mekf-nolever": FilterSpec("MEKF, lever arm not given", "wave_residual_gain", 0.5, (0.5, 1.0, 2.0),
                               run=_mekf(False)),
    "mekf": FilterSpec("MEKF, lever arm given", "wave_residual_gain", 0.5, (0.5, 1.0, 2.0), run=_mekf(True)),
    "mekf-general": FilterSpec("MEKF's general model, lever arm given", "velocity_gain", 1.0,
                               (0.1, 0.3, 1.0, 3.0, 10.0), run=_mekf_general),
    "mekf-wave": FilterSpec("MEKF's hull model", "wave_residual_gain", 0.5, (0.5, 1.0, 2.0), run=_mekf_wave),
}
"""The compared filters, by key.  ``"mekf"`` and ``"mekf-nolever"`` are the default, with its
hull switch (``MekfConfig.model = "auto"``): on a hull its output after its switch (at the end of the
first 20 s, or once the two models agree) is the hull model's, so their free parameter is that model's ``wave_residual_gain``.  ``"mekf-general"`` is
the general model throughout (the default before the switch existed, with ``velocity_gain``),
``"mekf-wave"`` the hull model throughout (``MekfConfig(model="hull")``), scored on
BROAD only (:data:`HULL_FILTERS`).  The hull model's grid starts at 0.5: below it, on the
development seeds its design was chosen on (:data:`DEV_SEEDS`), the Beaufort 4 runs became
over-confident, which one training run per case does not show."""
HULL_FILTERS = tuple(k for k in FILTERS if k != "mekf-wave")
"""The filters of the hull comparison, all but ``"mekf-wave"``, since on a hull the default's
output is the hull model's and that row would repeat it."""


def _spec(key) -> FilterSpec:
    if key not in FILTERS:
        raise ValueError(f"filter {key!r} is not one of {sorted(FILTERS)}")
    return FILTERS[key]


def run_filter(key: str, runs: Sequence[HullRun], value: float) -> np.ndarray:
    """Scores (rad), one per run, of filter ``key`` with its free parameter at ``value``."""
    return _grid_scores(key, runs, (value,))[0]


def _grid_scores(key, runs, values) -> np.ndarray:
    """Scores (V, R) of ``key`` at each of ``values`` on each run."""
    spec = _spec(key)
    out = np.empty((len(values), len(runs)))
    if spec.batch is not None:
        by_len = {}
        for j, r in enumerate(runs):                  # the batch kernel wants equal lengths
            by_len.setdefault(r.imu.t.size, []).append(j)
        for i, v in enumerate(values):
            for idx in by_len.values():
                eul = spec.batch([runs[j].imu for j in idx], v)
                for b, j in enumerate(idx):
                    out[i, j] = worst_axis_rmse(eul[b], runs[j].euler, runs[j].imu.t, runs[j].after)
        return out
    for j, r in enumerate(runs):
        if spec.multi is not None:
            euls = spec.multi(r.imu, values, r.case.lever_arm)
        else:
            euls = [spec.run(r.imu, v, r.case.lever_arm) for v in values]
        for i, eul in enumerate(euls):
            out[i, j] = worst_axis_rmse(eul, r.euler, r.imu.t, r.after)
    return out


def evaluate(runs: Sequence[HullRun], plan: dict) -> dict:
    """Scores of several filters and parameter values on the same runs.

    Parameters
    ----------
    runs : sequence of HullRun
    plan : dict
        ``{filter key: sequence of parameter values}``.

    Returns
    -------
    dict
        ``{filter key: ndarray (V, R)}``: the score (rad) of each value on each run.
    """
    return {key: _grid_scores(key, runs, tuple(values)) for key, values in plan.items()}


def pick(key: str, train_scores: np.ndarray) -> tuple[float, pd.Series]:
    """The tuning rule: the grid value with the lowest mean training score; and the mean
    training score (rad) of every grid value."""
    spec = _spec(key)
    means = pd.Series(np.asarray(train_scores).mean(axis=1), index=list(spec.grid), name=key)
    return float(means.idxmin()), means


def tune(key: str, train: Sequence[HullRun]) -> tuple[float, pd.Series]:
    """The grid value of ``key``'s parameter with the lowest mean training score, and the
    mean training score (rad) of every grid value."""
    return pick(key, _grid_scores(key, train, _spec(key).grid))


def score(key: str, test: Sequence[HullRun], value: float) -> np.ndarray:
    """Test scores (rad) of ``key`` at ``value``: :func:`run_filter` on runs no tuning saw."""
    return run_filter(key, test, value)


def summary(scores_rad: dict, runs: Sequence[HullRun]) -> pd.DataFrame:
    """One row per filter: mean worst-axis RMSE (deg) over the test runs with its 95 %
    t-interval, the worst run, and n."""
    rows = {}
    for key, s in scores_rad.items():
        d = np.degrees(np.asarray(s))
        m, lo, hi = mean_ci(d)
        rows[key] = {"mean_deg": m, "ci_lo_deg": lo, "ci_hi_deg": hi, "max_deg": float(d.max()),
                     "n": int(d.size)}
    return pd.DataFrame.from_dict(rows, orient="index")


# ------------------------------------------------------------------------------ BROAD
def _broad_run(key, rec, value):
    spec = _spec(key)
    imu6 = rec.imu.without_mag()
    if spec.batch is not None:
        eul = spec.batch([imu6], value)[0]
    else:
        eul = spec.run(imu6, value, (0.0, 0.0, 0.0))
    return broad_scores(eul, rec)["inclination"]


ABLATION = {
    "default: switching to the hull model": {"model": "auto"},
    "full": {},
    "lever arm not given": {"lever_arm": (0.0, 0.0, 0.0)},
    "accelerometer average (leak 3 s) instead of zero-mean velocity": {"design": DESIGN.replace(velocity_leak=3.0)},
    "fixed velocity level (no adaptation)": {"design": DESIGN.replace(velocity_adapt=False)},
    "no rate-proportional gyro error": {"gyro_scale_noise": 0.0},
    "no rest detection": {"design": DESIGN.replace(rest_detect=False)},
    "no bias states (bias frozen at 0)": {"gyro_bias_std": 1e-12, "gyro_bias_walk": 0.0},
}
"""The MEKF variants of the ablation, each of which changes one thing of the general model
(``"full"``: ``model="general"``, the default's model off a hull; with the lever arm given,
unless the change is to drop it), a setting of :class:`~shipekf.MekfConfig` or a constant of
its design (``design``); the first row switches the hull switch back on, which is the
default."""


def ablation(runs: Sequence[HullRun], trials: dict, variants: dict = ABLATION) -> pd.DataFrame:
    """Mean hull score (deg) with 95 % interval over ``runs`` and BROAD inclination RMSE (deg)
    per trial of each MEKF variant."""
    rows = {}
    for label, change in variants.items():
        s = []
        for r in runs:
            kw = {"lever_arm": r.case.lever_arm, "model": "general", **change}
            s.append(worst_axis_rmse(run_mekf(r.imu, MekfConfig(**kw)).euler, r.euler, r.imu.t, r.after))
        m, lo, hi = mean_ci(np.degrees(s))
        row = {"hull_mean_deg": m, "hull_lo_deg": lo, "hull_hi_deg": hi, "hull_max_deg": float(np.degrees(max(s)))}
        bchange = {"model": "general", **{k: v for k, v in change.items() if k != "lever_arm"}}
        for name, rec in trials.items():
            imu6 = rec.imu.without_mag()
            row[name[:2]] = deg(broad_scores(run_mekf(imu6, MekfConfig(**bchange)), rec)["inclination"])
        rows[label] = row
    return pd.DataFrame.from_dict(rows, orient="index")


def broad_loo(key: str, trials: dict) -> pd.DataFrame:
    """Inclination RMSE (rad) of ``key`` on each BROAD trial: at its default, and at the grid
    value that the other trials chose (leave-one-trial-out)."""
    spec = _spec(key)
    names = sorted(trials)
    if spec.multi is not None:
        cols = {}
        for n in names:
            rec = trials[n]
            imu6 = rec.imu.without_mag()
            cols[n] = [broad_scores(e, rec)["inclination"] for e in spec.multi(imu6, spec.grid, (0.0, 0.0, 0.0))]
        table = {v: {n: cols[n][i] for n in names} for i, v in enumerate(spec.grid)}
    else:
        table = {v: {n: _broad_run(key, trials[n], v) for n in names} for v in spec.grid}
    default = {n: (table[spec.default][n] if spec.default in table
                   else _broad_run(key, trials[n], spec.default)) for n in names}
    rows = []
    for n in names:
        others = [o for o in names if o != n]
        chosen = min(spec.grid, key=lambda v: np.mean([table[v][o] for o in others]))
        rows.append({"trial": n, "default": default[n], "loo_value": chosen, "loo": table[chosen][n]})
    return pd.DataFrame(rows).set_index("trial")


def broad_heading(trials: dict) -> pd.DataFrame:
    """With and without the magnetometer on BROAD's trials, at the defaults: the MEKF's
    inclination without it and with it, its heading with it, and VQF's 9D inclination and
    heading (deg, BROAD's error angles over the movement samples), one row per trial."""
    rows = {}
    for name, rec in trials.items():
        m6 = broad_scores(run_mekf(rec.imu.without_mag()), rec)
        m9 = broad_scores(run_mekf(rec.imu), rec)
        v9 = broad_scores(peers.run_vqf(rec.imu, mag=True), rec)
        rows[name] = {"mekf_incl_6d_deg": deg(m6["inclination"]), "mekf_incl_deg": deg(m9["inclination"]),
                      "mekf_heading_deg": deg(m9["heading"]), "vqf_incl_deg": deg(v9["inclination"]),
                      "vqf_heading_deg": deg(v9["heading"])}
    return pd.DataFrame(rows).T


# ------------------------------------------------------------------------------ consistency
def tilt_nees_runs(runs: Sequence[HullRun], config: Callable) -> np.ndarray:
    """Tilt NEES (:func:`tilt_nees`), shape (R, N), of :func:`shipekf.run_mekf` on each run
    with ``config(run)`` (a :class:`~shipekf.MekfConfig`)."""
    return np.array([tilt_nees(run_mekf(r.imu, config(r)), r.euler) for r in runs])


def tilt_nees(est, truth_euler) -> np.ndarray:
    """Tilt NEES per sample, shape (N,), of an MEKF estimate: the earth-frame attitude error
    :math:`\\delta\\boldsymbol\\theta = \\operatorname{Log}(R R̂^T)` (the filter's own error
    definition), its horizontal part against the 2x2 block of ``est.error_cov``; chi-square with 2
    degrees of freedom for a consistent filter.  Yaw is left out: without a heading sensor its
    variance only grows, and its NEES says nothing."""
    # the truth's agreement with the estimate, in its covariance (per degree of freedom)
    return 2.0 * tilt_agreement(quat_from_euler(np.asarray(truth_euler)), est.quat, est.error_cov[:, :2, :2])


def deg(x) -> float:
    """Radians to degrees, as a plain float (for tables and glue)."""
    return float(math.degrees(float(x)))
