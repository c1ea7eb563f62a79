"""One hour in a Beaufort 9 sea: the EKF stays finite, consistent in form and bounded.

``Scenario.paper().at_beaufort(9).replace(duration=3600, fs=100)``, seed 0: 360 000 steps of the
paper's EKF (:func:`shipekf.run_ekf`, filterpy's Joseph-form update) with P stored at every
step.  Checked at every step: the state is finite and P is symmetric (to 1e-12 of its
largest entry) and positive definite (smallest eigenvalue > 0).  Bounds, and why:

* roll/pitch error: the sea is stationary, so after convergence (the first 60 s) the error
  of every later 10-minute window ([600, 1200) s, ..., [3000, 3600) s) may not exceed twice
  the largest error of the first one ([60, 660) s), nor its RMS 1.5 times that window's RMS;
* gyro biases: every estimate stays within the prior's 1 sigma (P0: 1 deg/s); b_p and b_q,
  observable through roll and pitch, stay within 0.02 deg/s (a fifth of the 0.1 deg/s
  turn-on sigma) of the truth after 60 s.  b_r is not bounded against the truth: the paper's
  yaw "measurement" integrates the same raw gyro, so b_r is unobservable and the yaw drifts
  (notebook 05).

The batched EKF (:func:`shipekf.filters.batch.run_ekf_batch`, store="full") gets the same checks on
the same sea at 50 Hz, in a second process at the same time (2 cores: the wall time stays
about that of ``run_ekf``).  Its covariance update is ``P - W W^T`` through the Cholesky
factor of S (:mod:`shipekf.filters.batch_kernel`), equal to the Joseph form in exact arithmetic; an
earlier form expanded as ``P - KC - (KC)^T + KSK^T`` cancelled to a non-positive yaw, then
pitch, variance after ~40 minutes of this sea and the state diverged, which this test caught.
"""
from __future__ import annotations

import concurrent.futures
import multiprocessing
import warnings

import numpy as np
import pytest

pytestmark = pytest.mark.slow

BEAUFORT = 9
DURATION = 3600.0
SEED = 0
SETTLE_S = 60.0
WINDOW_S = 600.0
MAX_RATIO = 2.0
RMS_RATIO = 1.5
BIAS_PRIOR_DEG_S = 1.0
BIAS_PQ_TOL_DEG_S = 0.02


def _summarise(fs: float, batched: bool) -> dict:
    """Simulate, run the filter, and reduce the hour to the numbers the tests check.

    Runs in a worker process; returns plain Python values (no 100 MB arrays)."""
    from shipekf import Scenario, run_ekf, simulate
    from shipekf.core.conventions import wrap_angle
    from shipekf.filters.batch import run_ekf_batch

    sc = Scenario.paper().at_beaufort(BEAUFORT).replace(duration=DURATION, fs=fs)
    sim = simulate(sc, SEED)
    out = {"fs": fs, "batched": batched, "n": len(sim.t)}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            est = run_ekf_batch([sim.imu], store="full")[0] if batched else run_ekf(sim.imu)
    except ValueError as exc:  # the package's own "state became non-finite" check
        out["error"] = str(exc)
        return out
    x = np.concatenate([est.euler, est.gyro_bias], axis=1)
    finite = np.isfinite(x).all(axis=1) & np.isfinite(est.P).all(axis=(1, 2))
    out["first_non_finite"] = int(np.flatnonzero(~finite)[0]) if not finite.all() else None
    if not finite.all():
        return out
    P = est.P
    scale = np.abs(P).max(axis=(1, 2))
    asym = np.abs(P - np.swapaxes(P, 1, 2)).max(axis=(1, 2)) / scale
    out["max_asymmetry"] = float(asym.max())
    eig = np.linalg.eigvalsh(0.5 * (P + np.swapaxes(P, 1, 2)))[:, 0]
    out["min_eigenvalue"] = float(eig.min())
    out["min_eigenvalue_at_s"] = float(est.t[eig.argmin()])
    out["non_pd_steps"] = int((eig <= 0.0).sum())

    err = np.degrees(np.abs(wrap_angle(est.euler[:, :2] - sim.euler[:, :2])))
    windows = []
    # [60, 660) s, then [600, 1200), [1200, 1800), ..., [3000, 3600): the last 10 minutes
    for start in [SETTLE_S] + list(np.arange(WINDOW_S, DURATION - WINDOW_S + 1e-9, WINDOW_S)):
        sel = (est.t >= start) & (est.t < start + WINDOW_S)
        windows.append({"start_s": float(start), "max": err[sel].max(axis=0).tolist(),
                        "rms": np.sqrt((err[sel] ** 2).mean(axis=0)).tolist()})
    out["windows"] = windows
    bias_deg = np.degrees(est.gyro_bias)
    out["max_abs_bias_deg_s"] = np.abs(bias_deg).max(axis=0).tolist()
    settled = est.t >= SETTLE_S
    out["max_pq_bias_error_deg_s"] = np.abs(bias_deg[settled, :2]
                                            - np.degrees(sim.gyro_bias[settled, :2])).max(axis=0).tolist()
    return out


@pytest.fixture(scope="module")
def runs() -> dict:
    """Both filters at once, each in its own process."""
    ctx = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(max_workers=2, mp_context=ctx) as pool:
        ekf = pool.submit(_summarise, 100.0, False)
        batch = pool.submit(_summarise, 50.0, True)
        return {"ekf": ekf.result(), "batch": batch.result()}


def _check(r: dict) -> None:
    label = f"{'run_ekf_batch' if r['batched'] else 'run_ekf'} at {r['fs']:g} Hz"
    assert "error" not in r, f"{label}: {r.get('error')}"
    assert r["n"] == int(DURATION * r["fs"])
    assert r["first_non_finite"] is None, f"{label}: non-finite state or P at sample {r['first_non_finite']}"
    assert r["max_asymmetry"] <= 1e-12, f"{label}: P asymmetric by {r['max_asymmetry']:.2e} of its largest entry"
    assert r["non_pd_steps"] == 0 and r["min_eigenvalue"] > 0.0, (
        f"{label}: P not positive definite at {r['non_pd_steps']} steps; smallest eigenvalue "
        f"{r['min_eigenvalue']:.3e} at t = {r['min_eigenvalue_at_s']:.2f} s")
    first, later = r["windows"][0], r["windows"][1:]
    assert len(later) == 5
    for w in later:
        for i, angle in enumerate(("roll", "pitch")):
            assert w["max"][i] <= MAX_RATIO * first["max"][i], (
                f"{label}: {angle} error {w['max'][i]:.3f} deg in [{w['start_s']:g}, "
                f"{w['start_s'] + WINDOW_S:g}) s exceeds {MAX_RATIO}x the first window's {first['max'][i]:.3f} deg")
            assert w["rms"][i] <= RMS_RATIO * first["rms"][i], (
                f"{label}: {angle} RMS error {w['rms'][i]:.3f} deg in [{w['start_s']:g}, "
                f"{w['start_s'] + WINDOW_S:g}) s exceeds {RMS_RATIO}x the first window's {first['rms'][i]:.3f} deg")
    assert max(r["max_abs_bias_deg_s"]) <= BIAS_PRIOR_DEG_S, f"{label}: bias estimates {r['max_abs_bias_deg_s']}"
    assert max(r["max_pq_bias_error_deg_s"]) <= BIAS_PQ_TOL_DEG_S, (
        f"{label}: b_p/b_q errors {r['max_pq_bias_error_deg_s']} deg/s after {SETTLE_S:g} s")


def test_ekf_one_hour_beaufort_9_at_100_hz(runs):
    _check(runs["ekf"])


def test_batched_ekf_one_hour_beaufort_9_at_50_hz(runs):
    _check(runs["batch"])
