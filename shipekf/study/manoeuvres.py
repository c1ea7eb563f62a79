r"""The study of the chapter *A ship that manoeuvres*: turns and speed changes, aided and unaided.

Cases
-----
:data:`CASES` holds four realistic hulls (the RAO model, the rigid-body specific force at the
lever arm :data:`LEVER_ARM`, 100 Hz, :data:`RUN_DURATION` s) at Beaufort 4-8 and 5-10 m/s,
each sailing straight until :data:`MANOEUVRE_START` s and then turning or changing speed
(:class:`shipekf.Turn`, :class:`shipekf.SpeedChange`).  Each carries a GNSS receiver
(:data:`GNSS_RATE` Hz, :data:`GNSS_STD` m/s, antenna at :data:`ANTENNA`); the unaided filters
never see it.

The rule
--------
Every filter has one free parameter and a grid (:func:`filters`).  :func:`tune` runs each grid
on the training runs (:data:`TRAIN_SEEDS`, one per case) and keeps the value with the lowest
mean score, the worst of the roll and pitch RMSE after the first :data:`SCORE_AFTER` s; that
value is then scored on the test runs.  The test seeds are the sealed ones of
:mod:`shipekf.study.sealed` (``SEALED["manoeuvres"]``), scored once, after the design was
frozen on development runs (seeds 3301-3306 of the hull study's cases, with turns and speed
changes added).  smsfusion steps in Python, about 40-70 times the MEKF's cost per sample: it runs
on the first :data:`PEER_SEEDS` sealed seeds of each case, and its comparison with the MEKF is
paired on those.

Only what a filter on a ship has goes in: the IMU samples, the datasheet (each filter's
defaults), the lever arms and, for the aided filters, the GNSS velocity.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
import pandas as pd

from shipekf.core.conventions import wrap_angle
from shipekf.filters import peers
from shipekf.filters.mekf import MekfConfig, run_mekf
from shipekf.sea.manoeuvre import SpeedChange, Turn
from shipekf.sensors.datasheet import si
from shipekf.sensors.gnss_data import GnssData
from shipekf.sensors.imu_data import ImuData
from shipekf.study.metrics import mean_ci, proportion_ci
from shipekf.study.realmotion import case_seed, hull_scenario, HullCase
from shipekf.study.scenario import Scenario
from shipekf.study.sealed import SEALED
from shipekf.study.simulation import simulate

__all__ = ["ManoeuvreCase", "ManoeuvreRun", "CASES", "TRAIN_SEEDS", "TEST_SEEDS", "PEER_SEEDS", "RUN_DURATION",
           "MANOEUVRE_START", "SCORE_AFTER", "LEVER_ARM", "ANTENNA", "GNSS_RATE", "GNSS_STD", "BIG_ERROR",
           "TARGET_AIDED", "TARGET_AIDED_WINDOW", "TARGET_BACK", "TARGET_FLAGGED", "TARGET_STRAIGHT_VALID",
           "scenario", "make_run", "runs", "filters", "tune", "score_run", "score", "summary", "windows", "paired",
           "flags"]

RUN_DURATION = 360.0
"""Seconds of each run (100 Hz)."""
MANOEUVRE_START = 180.0
"""Every manoeuvre starts here (s), after the MEKF's manoeuvre test has learnt the sea (it is
armed once the tilt's std is within ``manoeuvre_arm_std`` or has stopped shrinking, then learns
for two ``manoeuvre_window``)."""
SCORE_AFTER = 60.0
"""The scores leave out the first seconds, the switch-on (the next issue's subject)."""
LEVER_ARM = (5.0, 2.0, -10.0)
"""The IMU's position from the centre of rotation, body frame (m), given to every filter that takes it."""
ANTENNA = (-10.0, 0.0, 12.0)
"""The GNSS antenna's position from the centre of rotation, body frame (m), aft on a mast."""
GNSS_RATE = 5.0
"""The receiver's fixes per second (Hz)."""
GNSS_STD = 0.05
"""The receiver's velocity noise per component (m/s)."""
BIG_ERROR = math.radians(0.3)
"""An error beyond which a sample counts as wrong (rad), three times the stated accuracy."""
TARGET_AIDED = math.radians(0.06)
"""With GNSS, the worst-axis RMSE after the first minute (rad)."""
TARGET_AIDED_WINDOW = math.radians(0.15)
"""With GNSS, the largest worst-axis RMSE of a 10-s window after the first minute (rad)."""
TARGET_BACK = math.radians(0.08)
"""Without GNSS, the worst-axis RMSE from 60 s after the manoeuvre's end (rad)."""
TARGET_FLAGGED = 0.90
"""Without GNSS, the least share of wrong samples flagged not valid."""
TARGET_STRAIGHT_VALID = 0.95
"""Without GNSS, the least share of straight running flagged valid."""

TRAIN_SEEDS = (61,)
"""One training run per case; no other study uses seed 61 for these cases (:func:`shipekf.study.realmotion.case_seed` mixes the case in)."""
TEST_SEEDS = SEALED["manoeuvres"]
"""The sealed test seeds, every one scored once."""
PEER_SEEDS = 6
"""smsfusion runs on the first this many of :data:`TEST_SEEDS` in every case."""


@dataclass(frozen=True)
class ManoeuvreCase:
    """One sea, wave heading (deg, at the start), ship speed (m/s) and manoeuvre of the study."""

    beaufort: int
    heading_deg: float
    speed: float
    manoeuvre: Turn | SpeedChange

    @property
    def end(self) -> float:
        """The manoeuvre's end (s), for a turn ``ramp`` s after its duration (its rate back at zero)."""
        m = self.manoeuvre
        return m.start + m.duration + (m.ramp if isinstance(m, Turn) else 0.0)

    @property
    def label(self) -> str:
        m = self.manoeuvre
        what = (f"turn {m.rate_deg_s:g} deg/s for {m.duration:g} s" if isinstance(m, Turn)
                else f"to {m.speed:g} m/s in {m.duration:g} s")
        return f"B{self.beaufort}, {self.heading_deg:.0f} deg, {self.speed:g} m/s, {what}"


CASES = (
    ManoeuvreCase(4, 150.0, 8.0, Turn(MANOEUVRE_START, 60.0, 3.0)),
    ManoeuvreCase(6, 135.0, 8.0, Turn(MANOEUVRE_START, 60.0, 1.0)),
    ManoeuvreCase(6, 90.0, 6.0, SpeedChange(MANOEUVRE_START, 60.0, 10.0)),
    ManoeuvreCase(8, 180.0, 5.0, Turn(MANOEUVRE_START, 60.0, 3.0)),
)
"""The four cases, turns of 1-3 deg/s and a speed change, Beaufort 4-8, 5-10 m/s."""


@dataclass(frozen=True, eq=False)
class ManoeuvreRun:
    """What the filters and the scores need of one simulated run."""

    case: ManoeuvreCase
    seed: int
    imu: ImuData
    gnss: GnssData
    euler: np.ndarray


def scenario(case: ManoeuvreCase, duration: float = RUN_DURATION) -> Scenario:
    """The hull study's scenario (:func:`shipekf.study.realmotion.hull_scenario`) for ``case``,
    with its manoeuvre and the GNSS receiver."""
    base = hull_scenario(HullCase(case.beaufort, case.heading_deg, case.speed, LEVER_ARM), duration)
    return base.replace(**{"ship.manoeuvres": (case.manoeuvre,), "sensor.gnss_rate": GNSS_RATE,
                           "sensor.gnss_velocity_std": GNSS_STD, "sensor.gnss_lever_arm": ANTENNA})


def _seed(case: ManoeuvreCase, seed: int) -> int:
    m = case.manoeuvre
    tag = 1 if isinstance(m, Turn) else 2
    return case_seed(HullCase(case.beaufort, case.heading_deg, case.speed, LEVER_ARM), int(seed) * 8 + tag)


def make_run(case: ManoeuvreCase, seed: int) -> ManoeuvreRun:
    """The run of ``case`` and study seed ``seed`` (the simulation seed mixes in the case)."""
    sim = simulate(scenario(case), _seed(case, seed))
    return ManoeuvreRun(case=case, seed=int(seed), imu=sim.imu, gnss=sim.gnss, euler=sim.euler)


def runs(cases: Sequence[ManoeuvreCase] = CASES, seeds: Sequence[int] = TRAIN_SEEDS) -> list:
    """One :class:`ManoeuvreRun` per case and seed, case-major."""
    return [make_run(c, s) for c in cases for s in seeds]


@dataclass(frozen=True)
class _Filter:
    label: str
    aided: bool
    estimate: Callable          # estimate(run, value) -> Estimate
    grid: tuple
    describe: Callable
    peer: bool = False


def filters() -> dict:
    """The compared filters, label -> (aided?, estimate, grid, description).

    The MEKF without the GNSS velocity (free: ``wave_residual_gain``, the hull model's c_e) and
    with it (free: ``velocity_gain``, the level rule's c, which its unaided start and outages read), VQF (``tauAcc``, s; rest detection off), smsfusion's
    ``VRU`` (its zero-velocity pseudo-measurement std, m/s) and ``AidedINS`` with the same GNSS
    velocity (its accelerometer noise density as a multiple of the datasheet's, which weighs the
    specific force, lever-arm terms and waves' model errors included, against the aiding).  The MEKF and smsfusion are given both lever arms."""
    def mekf(run, v):
        return run_mekf(run.imu, MekfConfig(lever_arm=LEVER_ARM, wave_residual_gain=v))

    def mekf_gnss(run, v):
        return run_mekf(run.imu, MekfConfig(lever_arm=LEVER_ARM, gnss_lever_arm=ANTENNA, velocity_gain=v),
                        gnss=run.gnss)

    def vqf(run, v):
        return peers.run_vqf(run.imu, tauAcc=v, restBiasEstEnabled=False)

    def vru(run, v):
        return peers.run_smsfusion_vru(run.imu, lever_arm=LEVER_ARM, velocity_std=v)

    def ins(run, v):
        err_acc = {"N": v * si("accel_noise_density"), "B": si("accel_bias"), "tau_cb": peers.SMS_TAU_CB}
        return peers.run_smsfusion_ins(run.imu, run.gnss, lever_arm=LEVER_ARM, gnss_lever_arm=ANTENNA,
                                       err_acc=err_acc)

    gains = (0.5, 1.0, 2.0)
    return {
        "MEKF": _Filter("MEKF", False, mekf, (0.25, 0.5, 1.0), lambda v: f"wave_residual_gain = {v:g}"),
        "MEKF + GNSS": _Filter("MEKF + GNSS", True, mekf_gnss, gains, lambda v: f"velocity_gain = {v:g}"),
        "VQF": _Filter("VQF", False, vqf, (1.0, 3.0, 10.0, 30.0, 100.0), lambda v: f"tauAcc = {v:g} s"),
        "smsfusion VRU": _Filter("smsfusion VRU", False, vru, (2.0, 10.0, 50.0), lambda v: f"velocity std = {v:g} m/s",
                                 peer=True),
        "smsfusion AidedINS": _Filter("smsfusion AidedINS", True, ins, (1.0, 3.0, 10.0),
                                      lambda v: f"accel noise = {v:g} x the datasheet's", peer=True),
    }


def _err(est_euler, truth) -> np.ndarray:
    return np.abs(wrap_angle(np.asarray(est_euler)[:, :2] - truth[:, :2]))


def windows(run: ManoeuvreRun, est_euler) -> dict:
    """Worst-axis roll/pitch RMSE (rad) of one estimate: ``all`` after :data:`SCORE_AFTER`,
    ``before`` the manoeuvre, ``during`` it, ``next`` its next 60 s, ``back`` from 60 s after its
    end, and ``worst10`` the largest over the 10-s windows after :data:`SCORE_AFTER`."""
    t = run.imu.t
    e = _err(est_euler, run.euler)
    end = run.case.end

    def w(a, b):
        m = (t >= a) & (t < b)
        return float(np.sqrt((e[m] ** 2).mean(axis=0)).max())

    edges = np.arange(SCORE_AFTER, t[-1] - 10.0 + 1e-9, 10.0)
    return {"all": w(SCORE_AFTER, np.inf), "before": w(SCORE_AFTER, run.case.manoeuvre.start),
            "during": w(run.case.manoeuvre.start, end), "next": w(end, end + 60.0), "back": w(end + 60.0, np.inf),
            "worst10": max(w(a, a + 10.0) for a in edges)}


def tune(training: Sequence[ManoeuvreRun], chosen: dict | None = None) -> tuple[dict, pd.DataFrame]:
    """Each filter's grid value with the lowest mean ``all`` score over ``training``.

    Returns ``(picks, table)``: label -> value, and one row per (filter, value) with the mean
    score (deg)."""
    chosen = filters() if chosen is None else chosen
    rows, picks = [], {}
    for label, f in chosen.items():
        best = None
        for v in f.grid:
            s = float(np.mean([windows(r, f.estimate(r, v).euler)["all"] for r in training]))
            rows.append({"filter": label, "value": f.describe(v), "score_deg": math.degrees(s)})
            if best is None or s < best[0]:
                best = (s, v)
        picks[label] = best[1]
    return picks, pd.DataFrame(rows)


def score_run(run: ManoeuvreRun, label: str, est) -> dict:
    """One row of :func:`score`: the windows (deg) and, for an estimate with ``valid`` and
    ``std``, what the flag and the std caught."""
    row = {"case": run.case.label, "seed": run.seed, "filter": label}
    row.update({k: math.degrees(v) for k, v in windows(run, est.euler).items()})
    valid = getattr(est, "valid", None)
    if valid is not None:
        t = run.imu.t
        late = t >= SCORE_AFTER
        e = _err(est.euler, run.euler)
        big = late & (e.max(axis=1) > BIG_ERROR)
        straight = late & (t < run.case.manoeuvre.start)
        inside = (e <= 2.0 * est.std[:, :2]) & late[:, None]
        row.update({"n_big": int(big.sum()), "n_big_flagged": int((big & ~valid).sum()),
                    "n_straight": int(straight.sum()), "n_straight_valid": int((straight & valid).sum()),
                    "n_late": int(late.sum()), "n_inside2": int(inside.all(axis=1).sum()),
                    "detected": bool(est.manoeuvre[(t >= run.case.manoeuvre.start) & (t < run.case.end + 30.0)].any())
                    if getattr(est, "manoeuvre", None) is not None else None})
    return row


def _score_one(task) -> list:
    case, seed, picks, peers_too = task
    run = make_run(case, seed)
    return [score_run(run, label, f.estimate(run, picks[label])) for label, f in filters().items()
            if peers_too or not f.peer]


def score(picks: dict, cases: Sequence[ManoeuvreCase] = CASES, seeds: Sequence[int] = TEST_SEEDS,
          peer_seeds: Sequence[int] | None = None, workers: int = 1) -> pd.DataFrame:
    """Every filter at its tuned value (``picks``, from :func:`tune`) on each case's runs of
    ``seeds``; smsfusion only on the seeds in ``peer_seeds`` (default: the first
    :data:`PEER_SEEDS` of ``seeds``).  ``workers`` processes (the rows do not depend on it).
    One row per run and filter (:func:`score_run`)."""
    from shipekf.study.sweep import map_local

    seeds = tuple(int(s) for s in seeds)
    peer_seeds = set(seeds[:PEER_SEEDS] if peer_seeds is None else peer_seeds)
    tasks = [(c, s, dict(picks), s in peer_seeds) for c in cases for s in seeds]
    return pd.DataFrame([row for rows in map_local(_score_one, tasks, workers) for row in rows])


def summary(scores: pd.DataFrame, column: str = "all") -> pd.DataFrame:
    """Per case and filter: the mean of ``column`` (deg) over the seeds, its 95 % interval and n."""
    out = []
    for (case, label), sub in scores.groupby(["case", "filter"], sort=False):
        m, lo, hi = mean_ci(sub[column]) if len(sub) > 1 else (float(sub[column].mean()), math.nan, math.nan)
        out.append({"case": case, "filter": label, "mean": m, "lo": lo, "hi": hi, "n": len(sub)})
    return pd.DataFrame(out)


def paired(scores: pd.DataFrame, a: str, b: str, column: str = "all") -> pd.DataFrame:
    """Per case: the mean difference ``a - b`` of ``column`` (deg) over the seeds both ran,
    its 95 % interval and n."""
    out = []
    for case, sub in scores.groupby("case", sort=False):
        x = sub[sub["filter"] == a].set_index("seed")[column]
        y = sub[sub["filter"] == b].set_index("seed")[column]
        both = x.index.intersection(y.index)
        d = (x[both] - y[both]).to_numpy()
        m, lo, hi = mean_ci(d) if d.size > 1 else (float(d.mean()), math.nan, math.nan)
        out.append({"case": case, "mean": m, "lo": lo, "hi": hi, "n": len(both)})
    return pd.DataFrame(out)


def flags(scores: pd.DataFrame, label: str) -> pd.DataFrame:
    """Per case, for ``label``'s rows: the share of wrong samples flagged not valid, of straight
    running valid, and of samples within two stated standard deviations on both axes, each with
    its Wilson 95 % interval, pooled over the seeds."""
    out = []
    for case, sub in scores[scores["filter"] == label].groupby("case", sort=False):
        row = {"case": case, "runs": len(sub), "detected": int(sub["detected"].sum())}
        for name, k, n in (("flagged", "n_big_flagged", "n_big"), ("straight valid", "n_straight_valid", "n_straight"),
                           ("within 2 std", "n_inside2", "n_late")):
            kk, nn = int(sub[k].sum()), int(sub[n].sum())
            row[name] = proportion_ci(kk, nn) if nn else (math.nan, math.nan, math.nan)
            row[f"{name} n"] = nn
        out.append(row)
    return pd.DataFrame(out)
