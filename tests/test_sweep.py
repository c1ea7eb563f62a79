"""The Monte Carlo sweep: table shape, determinism across workers and Dask, CLI, bench."""
import re

import numpy as np
import pandas as pd
import pytest

from shipekf import Scenario, run_complementary, simulate
from shipekf.cli import main
from shipekf.filters.measurements import accel_angles, gyro_integrated_yaw
from shipekf.study import sweep as sw
from shipekf.study.metrics import rmse

BASE = Scenario.paper().replace(duration=8.0)


@pytest.fixture(scope="module")
def local_table():
    return sw.run_sweep(BASE, [3, 7], n_seeds=3, first_seed=5, workers=1, progress=False, chunk_size=2)


def test_table_rows_and_columns(local_table):
    t = local_table
    assert list(t.columns) == list(sw.COLUMNS)
    assert len(t) == 2 * 3 * 3
    assert list(t["beaufort"].unique()) == [3, 7]
    assert sorted(t["seed"].unique()) == [5, 6, 7]
    assert list(t["estimator"][:3]) == ["ekf", "cf", "accel"]
    assert t.groupby(["beaufort", "seed"]).size().eq(3).all()
    ekf = t["estimator"] == "ekf"
    assert t.loc[ekf, ["nees", "nees_att", "nis"]].notna().all().all()
    assert t.loc[~ekf, ["nees", "nees_att", "nis"]].isna().all().all()
    assert (t["duration_s"] == 8.0).all() and (t["fs"] == 50.0).all()
    assert t.loc[t["beaufort"] == 7, "hs"].iloc[0] == pytest.approx(Scenario.paper().at_beaufort(7).sea.Hs)
    assert t.loc[t["beaufort"] == 3, "u10"].iloc[0] == pytest.approx(Scenario.paper().at_beaufort(3).sea.u10)


def test_every_sea_keeps_the_design_settings_unless_per_sea_r():
    base = BASE.replace(**{"cf.tau": 2.5})
    fixed = sw.make_chunks(base, [3, 7], n_seeds=2)
    assert {c.scenario.ekf for c in fixed} == {base.ekf}
    assert {c.scenario.cf.tau for c in fixed} == {2.5}
    assert fixed[1].scenario.sea == base.at_beaufort(7).sea
    oracle = sw.make_chunks(base, [3, 7], n_seeds=2, per_sea_r=True)
    assert [c.scenario.ekf.r_std for c in oracle] == [base.at_beaufort(n).ekf.r_std for n in (3, 7)]
    assert oracle[1].scenario.ekf.r_std != base.ekf.r_std
    calls = []
    sw.make_chunks(base, [3, 7], n_seeds=2, ekf_config=lambda sc: calls.append(sc.sea.u10) or sc.ekf)
    assert calls == [base.sea.u10]                 # the design sea's config, once
    with pytest.raises(ValueError, match="per_sea_r"):
        sw.make_chunks(base, [3], per_sea_r="yes")


def test_rows_equal_the_single_run_estimators(local_table):
    sc = BASE.at_beaufort(7).replace(ekf=BASE.ekf)
    sim = simulate(sc, 6)
    row = local_table.set_index(["beaufort", "seed", "estimator"]).loc[(7, 6)]
    cf = np.degrees(rmse(run_complementary(sim.imu, sc.cf).euler, sim.euler))
    np.testing.assert_allclose(row.loc["cf", ["rmse_roll_deg", "rmse_pitch_deg", "rmse_yaw_deg"]], cf, rtol=1e-12)
    rp = accel_angles(sim.imu.accel, sim.imu.fs, sc.ekf.lowpass_hz, sc.ekf.lowpass_order)
    acc = np.degrees(rmse(np.column_stack([rp, gyro_integrated_yaw(sim.imu, rp)]), sim.euler))
    np.testing.assert_allclose(row.loc["accel", ["rmse_roll_deg", "rmse_pitch_deg", "rmse_yaw_deg"]], acc, rtol=1e-12)


def test_workers_1_and_2_give_identical_tables(local_table):
    two = sw.run_sweep(BASE, [3, 7], n_seeds=3, first_seed=5, workers=2, progress=False, chunk_size=2)
    pd.testing.assert_frame_equal(local_table, two, check_exact=True)


def test_dask_local_cluster_equals_local(local_table):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        t = sw.run_sweep(BASE, [3, 7], n_seeds=3, first_seed=5, dask_address=cluster.scheduler_address,
                         progress=False, chunk_size=2)
    pd.testing.assert_frame_equal(local_table, t, check_exact=True)


def test_unreachable_dask_scheduler_is_a_value_error(monkeypatch):
    monkeypatch.setattr(sw, "DASK_CONNECT_TIMEOUT_S", 1.0)
    with pytest.raises(ValueError, match="cannot reach the Dask scheduler"):
        sw.run_sweep(BASE, [3], n_seeds=1, dask_address="tcp://127.0.0.1:9", progress=False)


@pytest.mark.parametrize("kw, match", [
    ({"beauforts": []}, "empty"),
    ({"beauforts": [13]}, "out of range"),
    ({"n_seeds": 0}, "n_seeds"),
    ({"first_seed": -1}, "first_seed"),
    ({"workers": 0}, "workers"),
    ({"chunk_size": 0}, "chunk_size"),
    ({"estimators": ("kf",)}, "estimators"),
])
def test_bad_arguments(kw, match):
    args = {"beauforts": [3], "n_seeds": 1, "progress": False, **kw}
    with pytest.raises(ValueError, match=match):
        sw.run_sweep(BASE, **args)


def test_estimator_subset_and_ekf_config():
    from shipekf.study.tuning import proposed_ekf_config
    t = sw.run_sweep(BASE, [4], n_seeds=2, workers=1, progress=False, estimators=("ekf",),
                     ekf_config=proposed_ekf_config)
    assert list(t["estimator"]) == ["ekf", "ekf"]
    ref = sw.run_sweep(BASE, [4], n_seeds=2, workers=1, progress=False, estimators=("ekf",))
    assert not np.allclose(t["nees_att"], ref["nees_att"])


def test_cli_sweep_writes_the_table(tmp_path, capsys):
    out = tmp_path / "out.csv"
    code = main(["sweep", "--beaufort", "2-3", "--seeds", "2", "--duration", "10", "-o", str(out),
                 "--quiet"])
    cap = capsys.readouterr()
    assert code == 0, cap.err
    t = pd.read_csv(out)
    assert len(t) == 2 * 2 * 3
    assert list(t.columns) == list(sw.COLUMNS)
    assert sorted(t["beaufort"].unique()) == [2, 3] and sorted(t["seed"].unique()) == [0, 1]
    assert (t["duration_s"] == 10.0).all()
    assert "wrote 12 rows" in cap.out
    oracle = tmp_path / "oracle.csv"
    assert main(["sweep", "--beaufort", "2-3", "--seeds", "2", "--duration", "10", "-o", str(oracle),
                 "--quiet", "--per-sea-r"]) == 0
    o = pd.read_csv(oracle)
    ekf = t["estimator"] == "ekf"
    pd.testing.assert_frame_equal(t[~ekf], o[~ekf])             # only the EKF's R changes
    assert not np.allclose(t.loc[ekf, "rmse_roll_deg"], o.loc[ekf, "rmse_roll_deg"])


def test_cli_unreachable_dask_exits_2_with_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(sw, "DASK_CONNECT_TIMEOUT_S", 1.0)
    out = tmp_path / "out.csv"
    code = main(["sweep", "--beaufort", "2", "--seeds", "1", "--duration", "5", "-o", str(out),
                 "--quiet", "--dask", "tcp://127.0.0.1:9"])
    err = capsys.readouterr().err
    assert code == 2
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Dask scheduler" in lines[0], err
    assert not out.exists()
    assert not list(tmp_path.iterdir())


def test_bench_quick_prints_a_ratio(capsys):
    from shipekf import bench
    assert bench.main(["--quick", "--no-book", "--no-cold", "--batch", "16"]) == 0
    out = capsys.readouterr().out
    ratio = [ln for ln in out.splitlines() if ln.startswith("ratio batched / filterpy loop per filter-step:")]
    assert len(ratio) == 1 and re.search(r"\d+x", ratio[0])
    assert "us/filter-step" in out and "us/sample" in out
    vqf_rows = [ln for ln in out.splitlines() if ln.strip().startswith("VQF (C++)")]
    assert vqf_rows and "1.00x VQF" in vqf_rows[0]


def test_several_tunings_on_one_set_of_runs_equal_separate_sweeps():
    """run_sweep_tunings simulates each (sea, seed) once and gives, value for value, the tables
    of separate run_sweep calls: the paper's tuning with every estimator, another EKF tuning,
    and that tuning's R derived per sea."""
    from shipekf.study import tuning
    from shipekf.study.sweep import run_sweep, run_sweep_tunings

    base = Scenario.paper().replace(duration=20.0)
    args = dict(n_seeds=3, chunk_size=2, progress=False)
    spec = {"paper": {},
            "proposed": {"estimators": ("ekf",), "ekf_config": tuning.proposed_ekf_config},
            "oracle": {"estimators": ("ekf", "accel"), "ekf_config": tuning.proposed_ekf_config,
                       "per_sea_r": True}}
    for workers in (1, 2):
        together = run_sweep_tunings(base, [3, 6], spec, workers=workers, **args)
        assert list(together) == ["paper", "proposed", "oracle"]
        for name, kwargs in spec.items():
            alone = run_sweep(base, [3, 6], workers=1, **args, **kwargs)
            pd.testing.assert_frame_equal(together[name], alone, check_exact=True)
    assert not together["proposed"]["nees"].equals(together["oracle"]["nees"])   # the tunings differ
    with pytest.raises(ValueError, match="non-empty dict"):
        run_sweep_tunings(base, [3], {}, **args)
    with pytest.raises(ValueError, match="keys among"):
        run_sweep_tunings(base, [3], {"a": {"tau": 3.0}}, **args)


def test_bench_reads_each_notebook_time_from_a_build_log_sphinx_wrote_into():
    from shipekf.bench import notebook_times

    log = ("Running Sphinx v7.4.7\nloading translations [en]... executed book/status.ipynb in 1.5 s\ndone\n"
           "executed notebooks/10-heave.ipynb in 28.3 s\nreading sources... [ 50%] notebooks/01\n"
           "11 notebooks executed in 73.0 s with 2 jobs\n")
    assert notebook_times(log) == {"book/status.ipynb": 1.5, "notebooks/10-heave.ipynb": 28.3, "_jobs": 2.0}
    assert notebook_times("") == {"_jobs": 0.0}
