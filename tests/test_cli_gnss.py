"""``shipekf filter --gnss``: the NMEA log reaches run_mekf on the IMU's clock, the estimated clock
offset is reported, the valid/gnss_aided columns, and bad GNSS input (exit 2, one line, nothing
written).

Two kinds of test: those that replace ``run_mekf`` and ``MekfConfig`` by recording fakes (they
check the command's wiring and run whatever ``run_mekf`` takes), and those marked ``needs_gnss_mekf``
that run the real GNSS-aided ``run_mekf`` (skipped until it takes ``gnss``)."""
from __future__ import annotations

import inspect
import re

import numpy as np
import pandas as pd
import pytest
from test_nmea import nmea, nmea_lines, turning_record

import shipekf
from shipekf.cli import main
from shipekf.logs.broad import Recording, save_broad
from shipekf.sensors.gnss_data import GnssData, HeadingData

OFFSET = 12.34
"""The IMU clock's time of the synthetic log's first fix (s)."""


needs_gnss_mekf = pytest.mark.skipif("gnss" not in inspect.signature(shipekf.run_mekf).parameters,
                                     reason="run_mekf does not take gnss= yet (shipekf/filters/mekf/)")


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    """An IMU record with two turns (BROAD .npz, 400 s at 25 Hz) and NMEA logs: ``turn`` (RMC +
    THS of it, first fix at IMU time OFFSET), ``straight`` (a record without a turn), ``bad``
    (a bad checksum on line 3)."""
    root = tmp_path_factory.mktemp("gnss_logs")
    turns = ((100.0, 40.0, 3.0), (250.0, 40.0, -2.0))
    imu, gnss, heading, tg = turning_record(OFFSET, 21, turns=turns, duration=400.0, fs=25.0, gnss_span=340.0)
    n = len(imu)
    save_broad(Recording(imu=imu, quat_ref=np.full((n, 4), np.nan), movement=np.ones(n, bool), fs=25.0,
                         name="turn"), root / "imu.npz")
    lines = nmea_lines(gnss, heading)
    (root / "turn.nmea").write_text("\r\n".join(lines) + "\r\n")
    _, g2, h2, _ = turning_record(OFFSET, 22, turns=(), duration=400.0, fs=25.0, gnss_span=340.0)
    (root / "straight.nmea").write_text("\n".join(nmea_lines(g2, h2)) + "\n")
    bad = lines[:2] + [lines[2][:-2] + ("00" if not lines[2].endswith("00") else "01")] + lines[3:10]
    (root / "bad.nmea").write_text("\n".join(bad) + "\n")
    return {"root": root, "imu": imu, "tg": tg, "IMU": str(root / "imu.npz"), "TURN": str(root / "turn.nmea"),
            "STRAIGHT": str(root / "straight.nmea"), "BAD": str(root / "bad.nmea")}


def run(args, capsys):
    code = main(args)
    out = capsys.readouterr()
    return code, out.out, out.err


class _Flagged:
    """An estimate with the ``valid`` and ``aided`` flags a GNSS-aided MEKF will have."""

    def __init__(self, est, valid, aided):
        self._est, self.valid, self.aided = est, valid, aided

    def __getattr__(self, name):
        return getattr(self._est, name)


@pytest.fixture
def fake_mekf(monkeypatch):
    """Replace ``run_mekf`` and ``MekfConfig`` (where the command imports them from) by fakes that
    record their arguments and run the real, unaided filter; the estimate is valid after the
    first quarter of the samples and GNSS-aided on every other sample."""
    import shipekf.filters.mekf as mekf

    real_run, real_config = mekf.run_mekf, mekf.MekfConfig
    calls = []

    def config(**kw):
        return dict(kw)

    def run_mekf(imu, config=None, name="mekf", gnss=None, heading=None):
        calls.append({"config": config, "name": name, "gnss": gnss, "heading": heading})
        est = real_run(imu, real_config(**{k: v for k, v in config.items() if k != "gnss_lever_arm"}), name=name)
        n = len(imu)
        return _Flagged(est, np.arange(n) >= n // 4, np.arange(n) % 2 == 0)

    monkeypatch.setattr(mekf, "run_mekf", run_mekf)
    monkeypatch.setattr(mekf, "MekfConfig", config)
    return calls


def test_help_lists_the_gnss_flags(capsys):
    code, out, _ = run(["filter", "--help"], capsys)
    assert code == 0
    for flag in ("--gnss NMEA", "--gnss-std S", "--gnss-time-offset S", "--gnss-lever-arm X Y Z"):
        assert flag in out


def test_the_log_reaches_run_mekf_on_the_imu_clock_with_the_estimated_offset(logs, fake_mekf, tmp_path, capsys):
    out = tmp_path / "est.csv"
    code, stdout, err = run(["filter", logs["IMU"], "-o", str(out), "--gnss", logs["TURN"], "--gnss-std", "0.07",
                             "--gnss-lever-arm", "1", "-2", "3"], capsys)
    assert code == 0, err
    (call,) = fake_mekf
    assert call["name"] == "mekf, GNSS-aided"
    assert call["config"] == {"lever_arm": (0.0, 0.0, 0.0), "gnss_lever_arm": (1.0, -2.0, 3.0)}
    gnss, heading = call["gnss"], call["heading"]
    assert isinstance(gnss, GnssData) and isinstance(heading, HeadingData)
    np.testing.assert_array_equal(gnss.velocity_std[:, :2], 0.07)
    np.testing.assert_allclose(gnss.t, logs["tg"], atol=0.1)          # the estimated offset applied
    np.testing.assert_array_equal(heading.t, gnss.t)
    lines = err.strip().splitlines()
    assert len(lines) == 2 and all(x.startswith("shipekf: gnss: ") for x in lines), err
    assert "velocity fixes" in lines[0] and "samples within the IMU record" in lines[0]
    m = re.search(r"GNSS time offset ([+-][0-9.]+) s estimated from the heading rate", lines[1])
    assert m and abs(float(m.group(1)) - OFFSET) < 0.1, lines[1]
    df = pd.read_csv(out)
    n = len(logs["imu"])
    np.testing.assert_array_equal(df["valid"], (np.arange(n) >= n // 4).astype(int))
    np.testing.assert_array_equal(df["gnss_aided"], (np.arange(n) % 2 == 0).astype(int))
    assert list(df.columns[-2:]) == ["valid", "gnss_aided"]
    assert re.search(r"^valid: 75\.0 % of 10000 samples", stdout, re.M), stdout


def test_a_given_offset_is_used_as_given_and_nothing_is_estimated(logs, fake_mekf, tmp_path, capsys):
    out = tmp_path / "est.npz"
    code, _, err = run(["filter", logs["IMU"], "-o", str(out), "--filter", "mekf-wave", "--gnss", logs["TURN"],
                        "--gnss-time-offset", str(OFFSET)], capsys)
    assert code == 0, err
    (call,) = fake_mekf
    assert call["name"] == "mekf, hull model, GNSS-aided"
    assert call["config"] == {"lever_arm": (0.0, 0.0, 0.0), "model": "hull", "gnss_lever_arm": (0.0, 0.0, 0.0)}
    np.testing.assert_allclose(call["gnss"].t, logs["tg"], atol=1e-9)
    np.testing.assert_array_equal(call["gnss"].velocity_std[:, :2], 0.05)       # the default
    assert len(err.strip().splitlines()) == 1 and "estimated" not in err
    got = np.load(out)
    assert got["valid"].dtype.kind == "i" and set(np.unique(got["gnss_aided"])) == {0, 1}


def test_without_gnss_the_filter_call_is_the_unaided_one(logs, fake_mekf, tmp_path, capsys):
    code, _, err = run(["filter", logs["IMU"], "-o", str(tmp_path / "e.csv"), "--filter", "mekf-general"], capsys)
    assert code == 0 and err == ""
    (call,) = fake_mekf
    assert call == {"config": {"lever_arm": (0.0, 0.0, 0.0), "model": "general"}, "name": "mekf, general model",
                    "gnss": None, "heading": None}


BAD = [
    (["--gnss", "TURN", "--filter", "vqf"], r"--gnss aids --filter mekf, mekf-wave or mekf-general only, not 'vqf'"),
    (["--gnss", "TURN", "--filter", "paper-ekf"], "not 'paper-ekf'"),
    (["--gnss-std", "0.1"], "--gnss-std needs --gnss NMEA"),
    (["--gnss-time-offset", "3"], "--gnss-time-offset needs --gnss NMEA"),
    (["--gnss-lever-arm", "1", "2", "3"], "--gnss-lever-arm needs --gnss NMEA"),
    (["--gnss", "TURN", "--gnss-std", "0"], "must be positive"),
    (["--gnss", "TURN", "--gnss-std", "20"], r"--gnss-std \(m/s\) = 20.0 is out of range; allowed: \(0, 10\]"),
    (["--gnss", "TURN", "--gnss-time-offset", "nan"], r"--gnss-time-offset \(s\) = nan is out of range"),
    (["--gnss", "TURN", "--gnss-lever-arm", "300", "0", "0"], r"--gnss-lever-arm\[0\] = 300.0 is out of range"),
    (["--gnss", "BAD"], r"bad\.nmea, line 3: bad checksum"),
    (["--gnss", "STRAIGHT"], r"no manoeuvre to correlate on.*--gnss-time-offset"),
    (["--gnss", "TURN", "--gnss-time-offset", "5000"], r"no fix falls within the IMU record .*--gnss-time-offset"),
    (["--gnss", "MISSING.nmea"], "cannot read"),
]


@pytest.mark.parametrize("extra, message", BAD)
def test_bad_gnss_input_exits_2_with_one_line_and_writes_nothing(logs, tmp_path, capsys, extra, message):
    extra = [logs.get(a, a).replace("MISSING.nmea", str(tmp_path / "missing.nmea")) for a in extra]
    before = sorted(logs["root"].iterdir())
    code, out, err = run(["filter", logs["IMU"], "-o", str(tmp_path / "est.csv"), "--plot", str(tmp_path / "p.png"),
                          *extra], capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("shipekf: error:"), err
    assert re.search(message, lines[0]), lines[0]
    assert "Traceback" not in err and out == ""
    assert list(tmp_path.iterdir()) == [] and sorted(logs["root"].iterdir()) == before


@needs_gnss_mekf
def test_filter_with_gnss_writes_what_the_api_gives(logs, tmp_path, capsys):
    """The real GNSS-aided run_mekf: the CSV is the API's estimate for the log shifted by the offset
    the command estimated (and reported)."""
    from shipekf.filters.mekf import MekfConfig, run_mekf
    from shipekf.logs.nmea import estimate_time_offset, read_nmea

    out = tmp_path / "est.csv"
    code, stdout, err = run(["filter", logs["IMU"], "-o", str(out), "--gnss", logs["TURN"],
                             "--gnss-lever-arm", "0", "0", "2"], capsys)
    assert code == 0, err
    log = read_nmea(logs["TURN"])
    found = estimate_time_offset(logs["imu"], log, lever_arm=(0.0, 0.0, 2.0))
    assert abs(found.offset - OFFSET) < 0.1 and f"{found.offset:+.3f} s" in err
    log = log.shifted(found.offset)
    ref = run_mekf(logs["imu"], MekfConfig(lever_arm=(0.0, 0.0, 0.0), gnss_lever_arm=(0.0, 0.0, 2.0)),
                   name="mekf, GNSS-aided", gnss=log.gnss, heading=log.heading)
    df = pd.read_csv(out)
    np.testing.assert_allclose(df["roll_rad"], ref.euler[:, 0], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(df["yaw_rad"], ref.euler[:, 2], rtol=1e-9, atol=1e-12)
    assert "valid" in df.columns and set(np.unique(df["valid"])) <= {0, 1}
    np.testing.assert_array_equal(df["valid"], np.asarray(ref.valid).astype(int))
    assert f"valid: {100.0 * np.mean(ref.valid):.1f} %" in stdout
    if getattr(ref, "hull_test", None) is None:
        assert "mekf: general model throughout, aided by the GNSS velocity" in stdout
    if getattr(ref, "aided", None) is not None:
        np.testing.assert_array_equal(df["gnss_aided"], np.asarray(ref.aided).astype(int))
    else:
        assert "gnss_aided" not in df.columns


@needs_gnss_mekf
def test_filter_with_gnss_and_a_given_offset_runs_each_mekf(logs, tmp_path, capsys):
    """mekf and mekf-general are aided; run_mekf's hull model takes no GNSS velocity, so
    mekf-wave with a log that has velocity is a one-line error, nothing written."""
    for kind in ("mekf", "mekf-general", "mekf-wave"):
        out = tmp_path / f"{kind}.npz"
        code, _, err = run(["filter", logs["IMU"], "-o", str(out), "--filter", kind, "--gnss", logs["TURN"],
                            "--gnss-time-offset", str(OFFSET)], capsys)
        if kind == "mekf-wave":
            assert code == 2 and len(err.strip().splitlines()) == 1 and "hull" in err and not out.exists(), err
            continue
        assert code == 0, err
        got = np.load(out)
        assert got["t_s"].size == len(logs["imu"]) and np.isfinite(got["roll_rad"]).all()
        assert got["gnss_aided"].any() and got["valid"].dtype.kind == "i"


def test_filter_with_gnss_and_heave_aids_run_mrus_attitude(logs, tmp_path, capsys):
    """--heave with --gnss: run_mru's attitude filter (the general model) is aided."""
    out = tmp_path / "heave.npz"
    code, _, err = run(["filter", logs["IMU"], "-o", str(out), "--heave", "--gnss", logs["TURN"],
                        "--gnss-time-offset", str(OFFSET)], capsys)
    if code == 2 and "no longer than" in err:        # a record too short for the heave's delay
        pytest.skip(err)
    assert code == 0, err
    got = np.load(out)
    assert got["gnss_aided"].any() and np.isfinite(got["heave_m"]).all()


def test_a_log_line_with_a_wrong_checksum_is_what_the_bad_log_has(logs):
    """The fixture's bad log really differs from the good one by its checksum on line 3 only."""
    good = open(logs["TURN"]).read().splitlines()
    bad = open(logs["BAD"]).read().splitlines()
    assert bad[:2] == good[:2] and bad[3:] == good[3:10]
    assert bad[2].split("*")[0] == good[2].split("*")[0] and bad[2] != good[2]
    assert good[2] == nmea(good[2][1:].split("*")[0])
