"""The fair-comparison machinery of the chapter "A filter for real motion"."""

import numpy as np
import pytest

from shipekf.core.conventions import quat_from_euler, quat_mult
from shipekf.filters.mekf import MekfEstimate, quat_exp
from shipekf.logs.broad import shipped_broad
from shipekf.study import realmotion as rm


def test_pick_keeps_the_grid_value_with_the_lowest_mean_training_score():
    grid = rm.FILTERS["vqf"].grid
    scores = np.ones((len(grid), 4))
    scores[2] = [0.5, 0.6, 2.0, 0.1]            # lowest mean, though not lowest on every run
    scores[3] = [0.4, 0.4, 0.4, 4.0]
    value, means = rm.pick("vqf", scores)
    assert value == grid[2] and means.idxmin() == grid[2]
    with pytest.raises(ValueError, match="not one of"):
        rm.pick("kalman", scores)


def test_evaluate_equals_run_filter_and_training_and_test_seeds_are_disjoint():
    assert not set(rm.TRAIN_SEEDS) & set(rm.TEST_SEEDS)
    runs = rm.hull_runs(rm.HULL_CASES[2:3], (5,), duration=120.0, after=30.0)
    ev = rm.evaluate(runs, {"vqf": (1.0, 3.0), "mekf": (1.0,)})
    assert ev["vqf"].shape == (2, 1) and ev["mekf"].shape == (1, 1)
    assert ev["vqf"][1, 0] == rm.run_filter("vqf", runs, 3.0)[0]
    assert ev["vqf"][0, 0] != ev["vqf"][1, 0]


def test_leave_one_out_never_tunes_on_the_scored_trial():
    trials = shipped_broad()
    loo = rm.broad_loo("vqf", trials)
    grid = rm.FILTERS["vqf"].grid
    for name in trials:
        others = [o for o in trials if o != name]
        table = {v: np.mean([rm._broad_run("vqf", trials[o], v) for o in others]) for v in grid}
        assert loo.loc[name, "loo_value"] == min(table, key=table.get)
    assert (loo["default"] > 0).all()


def _estimate(q_est, P):
    n = q_est.shape[0]
    return MekfEstimate(t=np.arange(n) * 0.01, euler=np.zeros((n, 3)), gyro_bias=np.zeros((n, 3)),
                        error_cov=P, quat=q_est)


def test_tilt_nees_is_the_quadratic_form_of_the_earth_frame_tilt_error():
    truth = np.radians([[10.0, -5.0, 40.0], [0.0, 0.0, 0.0]])
    qt = quat_from_euler(truth)
    dth = np.array([[0.01, -0.02, 0.3], [0.0, 0.0, 0.0]])         # earth-frame error, yaw part large
    # R_true = Exp(dth) R_est  =>  q_est = Exp(-dth) (x) q_true
    q_est = np.array([quat_mult(quat_exp(-d), q) for d, q in zip(dth, qt)])
    P = np.tile(np.diag([1e-4, 4e-4, 1.0, 1e-8, 1e-8, 1e-8]), (2, 1, 1))
    nees = rm.tilt_nees(_estimate(q_est, P), truth)
    assert nees[1] == pytest.approx(0.0, abs=1e-20)
    assert nees[0] == pytest.approx(0.01**2 / 1e-4 + 0.02**2 / 4e-4, rel=1e-6)


def test_tilt_nees_runs_runs_each_config_on_each_run():
    from shipekf.filters.mekf import MekfConfig, run_mekf

    runs = rm.hull_runs(rm.HULL_CASES[2:3], (5, 6), duration=60.0, after=10.0)
    cfg = lambda r: MekfConfig(model="hull", lever_arm=r.case.lever_arm)  # noqa: E731
    nees = rm.tilt_nees_runs(runs, cfg)
    assert nees.shape == (2, runs[0].imu.t.size)
    np.testing.assert_array_equal(nees[1], rm.tilt_nees(run_mekf(runs[1].imu, cfg(runs[1])), runs[1].euler))
    assert not np.array_equal(nees[0], nees[1])


def test_every_case_and_seed_draws_its_own_simulation_seed():
    seeds = [rm.case_seed(c, s) for c in rm.HULL_CASES for s in rm.TRAIN_SEEDS + rm.TEST_SEEDS]
    assert len(set(seeds)) == len(seeds)
    assert rm.case_seed(rm.HULL_CASES[0], 201) == rm.case_seed(rm.HULL_CASES[0], 201)
    a, b = rm.hull_runs(rm.HULL_CASES[:2], (5,), duration=20.0, after=5.0)
    assert a.seed == b.seed == 5
    # same study seed, different cases: independent sensor noise (not the same draw rescaled)
    na, nb = np.diff(a.imu.gyro[:, 2], 2), np.diff(b.imu.gyro[:, 2], 2)
    assert abs(np.corrcoef(na, nb)[0, 1]) < 0.1


def test_the_tanker_cases_run_on_the_table_hull_with_their_own_seeds():
    from shipekf.study.scenario import TANKER_SCENARIO, Scenario

    assert not set(rm.TANKER_SEEDS) & (set(rm.TRAIN_SEEDS) | set(rm.TEST_SEEDS))
    tanker = Scenario.load(TANKER_SCENARIO).ship
    case = rm.TANKER_CASES[0]
    sc = rm.hull_scenario(case, duration=30.0, ship=tanker)
    assert sc.ship.model == "table" and sc.ship.rao_file == tanker.rao_file
    assert (sc.ship.heading_deg, sc.ship.speed, sc.sensor.lever_arm) == (case.heading_deg, case.speed, case.lever_arm)
    assert sc.sensor.accel_model == "rigid-body" and rm.hull_scenario(case).ship.model == "rao"
    (run,) = rm.hull_runs([case], (5,), duration=30.0, after=5.0, ship=tanker)
    rao_run = rm.hull_runs([case], (5,), duration=30.0, after=5.0)[0]
    assert run.euler.shape == rao_run.euler.shape and not np.allclose(run.euler, rao_run.euler)


def test_the_wave_model_entry_runs_the_wave_model_with_its_gain_and_the_lever_arm():
    from shipekf.filters.mekf import MekfConfig, run_mekf

    spec = rm.FILTERS["mekf-wave"]
    assert spec.default in spec.grid and min(spec.grid) == 0.5
    run = rm.hull_runs(rm.HULL_CASES[1:2], (5,), duration=60.0, fs=50.0, after=10.0)[0]
    want = run_mekf(run.imu, MekfConfig(model="hull", lever_arm=run.case.lever_arm, wave_residual_gain=2.0)).euler
    np.testing.assert_array_equal(spec.run(run.imu, 2.0, run.case.lever_arm), want)
    assert not np.array_equal(spec.run(run.imu, 0.5, run.case.lever_arm), want)


def test_development_training_and_test_seeds_are_disjoint():
    assert not set(rm.DEV_SEEDS) & (set(rm.TRAIN_SEEDS) | set(rm.TEST_SEEDS) | set(rm.TANKER_SEEDS))
    # retired test seeds are never used again, for anything
    retired = set(rm.RETIRED_TEST_SEEDS) | set(rm.RETIRED_TANKER_SEEDS) | set(rm.RETIRED_PAPER_SEEDS)
    used = (set(rm.DEV_SEEDS) | set(rm.TRAIN_SEEDS) | set(rm.TEST_SEEDS) | set(rm.TANKER_SEEDS) | set(rm.PAPER_SEEDS)
            | set(rm.PAPER_DEV_SEEDS) | set(rm.TANKER_DEV_SEEDS))
    assert not retired & used
    # the development seeds of each study are not its test seeds
    assert not set(rm.PAPER_DEV_SEEDS) & set(rm.PAPER_SEEDS)
    assert not set(rm.TANKER_DEV_SEEDS) & set(rm.TANKER_SEEDS)
