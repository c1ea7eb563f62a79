"""shipekf.study.scores: BROAD's error measures and `shipekf filter` on recorded logs."""
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from shipekf import run_ekf
from shipekf.cli import filter_log, main
from shipekf.core.conventions import quat_conj, quat_from_euler, quat_mult
from shipekf.logs.broad import Recording, read_broad, save_broad
from shipekf.study.scores import broad_scores, error_angles, inclination_error, rmse_over

REPO = Path(__file__).resolve().parent.parent
TRIAL_10 = REPO / "data" / "broad" / "10_undisturbed_slow_translation_A.npz"
DEG = math.pi / 180


def _xsens(path, n=400, fs=100.0, tilt_deg=(10.0, -5.0)):
    """A synthetic MT Manager export of a sensor at rest with a fixed tilt."""
    rng = np.random.default_rng(3)
    r, p = np.radians(tilt_deg)
    g = 9.81 * np.array([-math.sin(p), math.cos(p) * math.sin(r), math.cos(p) * math.cos(r)])
    lines = ["// Start Time: Unknown", "// Coordinate system: ENU",
             "PacketCounter\tSampleTimeFine\tAcc_X\tAcc_Y\tAcc_Z\tGyr_X\tGyr_Y\tGyr_Z"]
    for k in range(n):
        a = g + rng.normal(0, 0.005, 3)
        w = rng.normal(0, 5e-4, 3)
        lines.append("\t".join([str(k), str(5000 + int(k * 1e6 / fs))] + [f"{v:.8f}" for v in (*a, *w)]))
    Path(path).write_text("\n".join(lines) + "\n")
    return path


# ------------------------------------------------------------------------------ error measures
def test_quaternion_product_and_conjugate():
    q = quat_from_euler(np.array([0.3, -0.2, 1.0]))
    np.testing.assert_allclose(quat_mult(q, quat_conj(q)), [1, 0, 0, 0], atol=1e-15)
    a, b = quat_from_euler(np.array([0.1, 0, 0])), quat_from_euler(np.array([0.2, 0, 0]))
    np.testing.assert_allclose(quat_mult(a, b), quat_from_euler(np.array([0.3, 0, 0])), atol=1e-15)


def test_inclination_ignores_heading_and_measures_tilt():
    rng = np.random.default_rng(0)
    ref = quat_from_euler(rng.uniform(-1, 1, (50, 3)))
    q_yaw = quat_from_euler(np.array([0.0, 0.0, 0.7]))          # a heading offset in the earth frame
    est = quat_mult(np.broadcast_to(q_yaw, ref.shape), ref)
    e = error_angles(est, ref)
    np.testing.assert_allclose(e["inclination"], 0.0, atol=1e-7)
    np.testing.assert_allclose(e["heading"], 0.7, atol=1e-12)
    np.testing.assert_allclose(e["total"], 0.7, atol=1e-12)
    q_tilt = quat_from_euler(np.array([0.05, 0.0, 0.0]))         # 0.05 rad about an earth-horizontal axis
    est = quat_mult(np.broadcast_to(q_tilt, ref.shape), ref)
    np.testing.assert_allclose(inclination_error(est, ref), 0.05, atol=1e-9)


def test_rmse_skips_nan_and_uses_the_mask():
    err = np.array([1.0, np.nan, 3.0, 100.0])
    assert rmse_over(err, [True, True, True, False]) == pytest.approx(math.sqrt(5.0))
    assert math.isnan(rmse_over(err, [False, True, False, False]))
    ref = quat_from_euler(np.zeros((3, 3)))
    ref[1] = np.nan
    assert np.isnan(inclination_error(ref, ref)[1])


def test_broad_scores_of_the_reference_itself_are_zero():
    rec = read_broad(TRIAL_10)
    rec = Recording(imu=rec.imu.slice(0, 2000), quat_ref=rec.quat_ref[:2000], movement=np.ones(2000, bool),
                    fs=rec.fs)
    s = broad_scores(np.where(np.isnan(rec.quat_ref), 1.0, rec.quat_ref), rec)   # Euler-free: quaternions
    assert s["inclination"] < 1e-6 and s["total"] < 1e-6


# ------------------------------------------------------------------------------ shipekf filter
def test_filter_log_on_an_xsens_export_writes_the_ekf_estimate(tmp_path):
    log = _xsens(tmp_path / "rest.txt")
    out, png = tmp_path / "est.csv", tmp_path / "est.png"
    est = filter_log(log, out, plot=png, kind="paper-ekf")
    df = pd.read_csv(out)
    assert list(df.columns[:7]) == ["t_s", "roll_rad", "pitch_rad", "yaw_rad", "bias_p_rad_s",
                                    "bias_q_rad_s", "bias_r_rad_s"]
    assert "roll_std_rad" in df and "bias_r_std_rad_s" in df and "singular" in df
    assert len(df) == 400 and np.isfinite(df.to_numpy()).all() and df["singular"].sum() == 0
    assert df["roll_rad"].iloc[-1] == pytest.approx(10 * DEG, abs=0.2 * DEG)
    assert df["pitch_rad"].iloc[-1] == pytest.approx(-5 * DEG, abs=0.2 * DEG)
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"
    from shipekf.logs.xsens import read_xsens
    imu = read_xsens(log)
    np.testing.assert_array_equal(est.euler, run_ekf(imu, engine="compiled").euler)  # no config: defaults from the data
    np.testing.assert_allclose(est.euler, run_ekf(imu).euler, rtol=0, atol=1e-9)     # = the filterpy loop
    assert sorted(p.name for p in tmp_path.iterdir()) == ["est.csv", "est.png", "rest.txt"]


def test_filter_log_runs_the_mekf_by_default_with_quaternion_columns(tmp_path):
    from shipekf.filters.mekf import MekfConfig, run_mekf
    from shipekf.logs.xsens import read_xsens

    log = _xsens(tmp_path / "rest.txt")
    est = filter_log(log, tmp_path / "m.csv", lever_arm=(1.0, 0.0, -2.0))
    df = pd.read_csv(tmp_path / "m.csv")
    assert est.name == "mekf" and "singular" not in df and {"q_w", "q_z", "roll_std_rad"} <= set(df)
    np.testing.assert_array_equal(est.quat, run_mekf(read_xsens(log), MekfConfig(lever_arm=(1.0, 0.0, -2.0))).quat)
    assert df["roll_rad"].iloc[-1] == pytest.approx(10 * DEG, abs=0.2 * DEG)


@pytest.mark.parametrize("kind", ["vqf", "madgwick", "cf"])
def test_filter_log_runs_the_peer_filters(tmp_path, kind):
    log = _xsens(tmp_path / "rest.txt", n=100)
    est = filter_log(log, tmp_path / "p.csv", kind=kind)
    df = pd.read_csv(tmp_path / "p.csv")
    assert len(df) == 100 and np.isfinite(df["roll_rad"]).all() and "roll_std_rad" not in df
    assert df["roll_rad"].iloc[-1] == pytest.approx(10 * DEG, abs=1.0 * DEG), est.name


def test_cli_filter_rejects_a_lever_arm_for_another_filter_and_a_bad_one(tmp_path, capsys):
    log = _xsens(tmp_path / "rest.txt", n=20)
    out = tmp_path / "o.csv"
    assert main(["filter", str(log), "-o", str(out), "--filter", "vqf", "--lever-arm", "1", "0", "0"]) == 2
    assert "mekf, mekf-wave or mekf-general only" in capsys.readouterr().err
    assert main(["filter", str(log), "-o", str(out), "--lever-arm", "1", "0", "900"]) == 2
    err = capsys.readouterr().err
    assert "--lever-arm[2] = 900" in err and err.count("\n") == 1
    assert main(["filter", str(log), "-o", str(out), "--filter", "kalman"]) == 2
    assert "invalid choice" in capsys.readouterr().err
    assert not out.exists()


def test_filter_log_on_a_broad_file(tmp_path):
    rec = read_broad(TRIAL_10)
    short = Recording(imu=rec.imu.slice(0, 3000), quat_ref=rec.quat_ref[:3000], movement=np.ones(3000, bool),
                      fs=rec.fs, name="short")
    log = save_broad(short, tmp_path / "short.npz")
    est = filter_log(log, tmp_path / "e.csv", kind="paper-ekf")
    df = pd.read_csv(tmp_path / "e.csv")
    assert len(df) == 3000 and df["t_s"].iloc[1] == pytest.approx(1 / rec.fs)
    assert broad_scores(est, short)["inclination"] < 1 * DEG     # at rest: the accelerometer tilt


def test_filter_log_rejects_bad_plot_and_output_before_work(tmp_path):
    log = _xsens(tmp_path / "rest.txt", n=20)
    with pytest.raises(ValueError, match="allowed formats"):
        filter_log(log, tmp_path / "e.csv", plot=tmp_path / "p.jpg")
    with pytest.raises(ValueError, match="does not exist"):
        filter_log(log, tmp_path / "missing" / "e.csv")
    with pytest.raises(ValueError, match="HDF5"):
        (tmp_path / "t.hdf5").write_bytes(b"\x89HDF\r\n")
        filter_log(tmp_path / "t.hdf5", tmp_path / "e.csv")
    assert not (tmp_path / "e.csv").exists()


@pytest.mark.parametrize("content, match", [
    (None, "does not exist"),
    ("just some text\n", "header is not tab-separated"),
    ("PacketCounter\tSampleTimeFine\tAcc_X\n1\t2\t3\n", "missing column"),
])
def test_cli_filter_bad_logs_exit_2_with_one_line(tmp_path, capsys, content, match):
    log = tmp_path / "log.txt"
    if content is not None:
        log.write_text(content)
    code = main(["filter", str(log), "-o", str(tmp_path / "out.csv")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and match in err and err.startswith("shipekf: error:")
    assert not (tmp_path / "out.csv").exists()


def test_cli_filter_good_log(tmp_path, capsys):
    log = _xsens(tmp_path / "rest.txt", n=50)
    code = main(["filter", str(log), "-o", str(tmp_path / "out.csv")])
    assert code == 0 and "wrote estimates" in capsys.readouterr().out
    assert len(pd.read_csv(tmp_path / "out.csv")) == 50


def test_batched_records_of_different_lengths_equal_single_runs():
    from shipekf.filters.batch import run_ekf_records
    from shipekf.logs.broad import shipped_broad
    recs = shipped_broad()
    assert list(recs) == sorted(recs) and len(recs) == 4
    imus = [recs[name].imu.slice(1000, 1000 + n) for name, n in zip(sorted(recs)[:3], (1500, 900, 1200))]
    outs = run_ekf_records(imus)
    for imu, est in zip(imus, outs):
        ref = run_ekf(imu)
        assert len(est) == len(imu)
        np.testing.assert_allclose(est.euler, ref.euler, atol=1e-10)
        np.testing.assert_allclose(est.std, ref.std, atol=1e-12)
        np.testing.assert_array_equal(est.singular, ref.singular)


def test_filter_log_to_npz_holds_the_csv_columns(tmp_path):
    log = _xsens(tmp_path / "rest.txt")
    filter_log(log, tmp_path / "e.csv")
    filter_log(log, tmp_path / "e.npz")
    df = pd.read_csv(tmp_path / "e.csv")
    with np.load(tmp_path / "e.npz") as z:
        assert list(z.files) == list(df.columns)
        for c in df.columns:
            np.testing.assert_allclose(z[c], df[c].to_numpy(), rtol=1e-9, atol=1e-15, err_msg=c)
