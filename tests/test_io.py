"""shipekf.logs.broad: Xsens MT Manager exports (synthetic fixtures) and BROAD trials."""
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import io as sio

from shipekf import ImuData
from shipekf.logs.broad import Recording, read_broad, save_broad
from shipekf.logs.xsens import WRAP, XsensImu, read_xsens

REPO = Path(__file__).resolve().parent.parent
DATA = REPO / "data" / "broad"
SHARED = REPO.parent / "shared" / "data" / "broad"
TRIALS = ["02_undisturbed_slow_rotation_B", "10_undisturbed_slow_translation_A",
          "11_undisturbed_slow_translation_B", "15_undisturbed_fast_translation_A"]

HEADER = ["PacketCounter", "SampleTimeFine", "Acc_X", "Acc_Y", "Acc_Z", "Gyr_X", "Gyr_Y", "Gyr_Z"]


def xsens_text(n=50, fs=100.0, start_tick=1000, mag=False, extra=False, ticks=None, newline="\n",
               trailing_tab=False, seed=0):
    """A small MT Manager-style export: `//` comments, tab-separated header and rows."""
    rng = np.random.default_rng(seed)
    if ticks is None:
        ticks = start_tick + np.round(np.arange(n) * 1e6 / fs).astype(np.int64)
    n = len(ticks)
    acc = np.column_stack([rng.normal(0, 0.01, n), rng.normal(0, 0.01, n), 9.81 + rng.normal(0, 0.01, n)])
    gyr = rng.normal(0, 1e-3, (n, 3))
    cols = list(HEADER) + (["Mag_X", "Mag_Y", "Mag_Z"] if mag else []) + (["Roll", "Pitch", "Yaw"] if extra else [])
    lines = ["// General information:", "//  MT Manager version: 2022.0.0", "//  Sample rate: 100.0Hz",
             "// Coordinate system: ENU", "\t".join(cols) + ("\t" if trailing_tab else "")]
    for k in range(n):
        row = [str((k + 1) % 65536), str(int(ticks[k]) % WRAP)] + [f"{v:.9f}" for v in acc[k]] + \
              [f"{v:.9f}" for v in gyr[k]]
        if mag:
            row += ["0.1", "0.4", "-0.9"]
        if extra:
            row += ["0.5", "-0.2", "12.0"]
        lines.append("\t".join(row) + ("\t" if trailing_tab else ""))
    return newline.join(lines) + newline, acc, gyr


def write(tmp_path, text, name="log.txt"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8", newline="")
    return p


# ----------------------------------------------------------------------------------- Xsens
def test_xsens_reads_columns_units_and_time(tmp_path):
    text, acc, gyr = xsens_text(n=40, fs=100.0, mag=True, extra=True)
    imu = read_xsens(write(tmp_path, text))
    assert isinstance(imu, XsensImu) and isinstance(imu, ImuData)
    assert len(imu) == 40 and imu.t[0] == 0.0
    np.testing.assert_allclose(imu.t, np.arange(40) / 100.0, atol=1e-9)
    np.testing.assert_allclose(imu.accel, acc, atol=1e-9)
    np.testing.assert_allclose(imu.gyro, gyr, atol=1e-9)
    np.testing.assert_allclose(imu.mag[0], [0.1, 0.4, -0.9])
    assert imu.gaps == () and imu.fs == pytest.approx(100.0)
    assert imu.packet_counter[0] == 1


def test_xsens_without_mag_crlf_and_trailing_tabs(tmp_path):
    text, acc, _ = xsens_text(n=10, newline="\r\n", trailing_tab=True)
    imu = read_xsens(write(tmp_path, text))
    assert imu.mag is None and len(imu) == 10
    np.testing.assert_allclose(imu.accel, acc, atol=1e-9)


def test_xsens_sample_time_fine_wrap_is_unwrapped(tmp_path):
    ticks = WRAP - 25_000 + np.arange(8) * 10_000       # crosses 2^32 after the third sample
    imu = read_xsens(write(tmp_path, xsens_text(ticks=ticks)[0]))
    np.testing.assert_allclose(np.diff(imu.t), 0.01, atol=1e-12)
    assert imu.t[-1] == pytest.approx(0.07)


def test_xsens_tick_parameter(tmp_path):
    imu = read_xsens(write(tmp_path, xsens_text(n=5, fs=100.0)[0]), tick=1e-4)
    assert imu.t[1] == pytest.approx(1.0)   # 10 000 ticks of 100 us


def test_xsens_gaps_are_reported_not_bridged(tmp_path):
    ticks = 1000 + np.round(np.arange(30) * 1e4).astype(np.int64)
    ticks[20:] += 50_000                                  # 60 ms instead of 10 ms before row 20
    with pytest.warns(UserWarning, match=r"1 gap\(s\).*line 26"):
        imu = read_xsens(write(tmp_path, xsens_text(ticks=ticks)[0]))
    assert len(imu.gaps) == 1
    g = imu.gaps[0]
    assert g.sample == 20 and g.line == 26 and g.dt == pytest.approx(0.06)
    assert imu.t[20] - imu.t[19] == pytest.approx(0.06)   # the interval is kept, not filled in
    assert len(imu) == 30


def _replace_line(text, lineno, func):
    lines = text.split("\n")
    lines[lineno - 1] = func(lines[lineno - 1])
    return "\n".join(lines)


def _set_field(text, lineno, col, value):
    def f(line):
        parts = line.split("\t")
        parts[col] = value
        return "\t".join(parts)
    return _replace_line(text, lineno, f)


BASE, _, _ = xsens_text(n=12)
# data row k is on line 6 + k (4 comment lines, then the header); its tick is 1000 + 10000 k
BAD_XSENS = [
    (BASE.replace("\tGyr_Z", ""), r"missing column\(s\) 'Gyr_Z'"),
    (BASE.replace("SampleTimeFine", "SampleTime"), r"missing column\(s\) 'SampleTimeFine'"),
    (BASE.replace("Gyr_Z", "Gyr_Z\tMag_X"), r"line 5: missing column\(s\) 'Mag_Y', 'Mag_Z'"),
    (BASE.replace("Acc_Y", "Acc_X"), r"duplicated column\(s\) 'Acc_X'"),
    (_set_field(BASE, 9, 2, "abc"), r"line 9: column 'Acc_X' = 'abc' is not a number"),
    (_set_field(BASE, 8, 6, "nan"), r"line 8: column 'Gyr_Y' = 'nan' is not finite"),
    (_set_field(BASE, 7, 4, ""), r"line 7: column 'Acc_Z' is empty"),
    (_replace_line(BASE, 10, lambda s: "\t".join(s.split("\t")[:5])), r"line 10: 5 fields, the header has 8"),
    (_replace_line(BASE, 10, lambda s: s + "\t1.0\t2.0"), r"line 10: 10 fields"),
    (_set_field(BASE, 11, 1, "41000"), r"line 11: time stamp SampleTimeFine = 41000 repeats 41000 on line 10"),
    (_set_field(BASE, 11, 1, "1000"), r"line 11: time stamp SampleTimeFine = 1000 goes back from"),
    (_set_field(BASE, 8, 1, "12.5"), r"line 8: column 'SampleTimeFine' = 12.5 is not a 32-bit tick count"),
    ("// only comments\n\n// nothing else\n", "no header row"),
    ("PacketCounter SampleTimeFine Acc_X\n1 2 3\n", "line 1: header is not tab-separated"),
    ("\t".join(HEADER) + "\n" + "\t".join(["1"] * 8) + "\n", r"1 data row\(s\)"),
]


@pytest.mark.parametrize("text, match", BAD_XSENS)
def test_xsens_bad_files_name_the_line_or_column(tmp_path, text, match):
    p = write(tmp_path, text)
    with pytest.raises(ValueError, match=match) as exc:
        read_xsens(p)
    assert str(p) in str(exc.value)


def test_xsens_binary_and_missing_files(tmp_path):
    p = tmp_path / "bin.txt"
    p.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(ValueError, match="not a text file"):
        read_xsens(p)
    with pytest.raises(ValueError, match="cannot read"):
        read_xsens(tmp_path / "absent.txt")


# ----------------------------------------------------------------------------------- BROAD
def _broad_fields(n=300, fs=2000 / 7, seed=1):
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[5] = np.nan                                        # hidden markers
    return {"imu_gyr": np.asfortranarray(rng.normal(0, 0.1, (n, 3))),
            "imu_acc": np.asfortranarray(rng.normal(0, 0.1, (n, 3)) + [0, 0, 9.81]),
            "imu_mag": rng.normal(0, 20, (n, 3)), "opt_quat": q,
            "opt_pos": rng.normal(size=(n, 3)),
            "movement": (np.arange(n) > 50).astype(np.uint8).reshape(-1, 1),
            "sampling_rate": np.array([[fs]]), "info": np.array(["a test trial"])}


def test_broad_mat_reads_and_npz_round_trips_exactly(tmp_path):
    d = _broad_fields()
    sio.savemat(tmp_path / "trial.mat", d)
    rec = read_broad(tmp_path / "trial.mat")
    assert isinstance(rec, Recording) and rec.name == "trial" and rec.info == "a test trial"
    assert rec.fs == 2000 / 7 and len(rec) == 300
    np.testing.assert_array_equal(rec.imu.gyro, d["imu_gyr"])
    np.testing.assert_array_equal(rec.imu.t, np.arange(300) / (2000 / 7))
    assert rec.imu.gyro.flags["C_CONTIGUOUS"]
    assert rec.movement.dtype == bool and rec.movement.shape == (300,) and rec.movement.sum() == 249
    assert np.isnan(rec.quat_ref[5]).all()
    out = save_broad(rec, tmp_path / "trial.npz")
    back = read_broad(out)
    for a, b in ((rec.imu.accel, back.imu.accel), (rec.imu.mag, back.imu.mag), (rec.imu.t, back.imu.t),
                 (rec.movement, back.movement)):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(rec.quat_ref, back.quat_ref)
    assert back.fs == rec.fs and back.info == rec.info


@pytest.mark.parametrize("change, match", [
    (lambda d: d.pop("opt_quat"), r"missing BROAD field\(s\) 'opt_quat'"),
    (lambda d: d.update(imu_acc=np.zeros((300, 2))), r"field 'imu_acc' must have shape \(N, 3\)"),
    (lambda d: d.update(imu_mag=np.zeros((299, 3))), r"field 'imu_mag' has 299 rows"),
    (lambda d: d["imu_acc"].__setitem__((17, 1), np.nan), r"field 'imu_acc' has non-finite values at sample 17"),
    (lambda d: d.update(sampling_rate=np.array([[0.0]])), "sampling_rate must be one positive number"),
    (lambda d: d.update(movement=np.ones(10)), "field 'movement' must have 300 elements"),
])
def test_broad_bad_fields_name_the_field(tmp_path, change, match):
    d = _broad_fields()
    change(d)
    sio.savemat(tmp_path / "bad.mat", d)
    with pytest.raises(ValueError, match=match):
        read_broad(tmp_path / "bad.mat")


def test_broad_unknown_or_corrupt_files(tmp_path):
    (tmp_path / "x.csv").write_text("1,2,3\n")
    with pytest.raises(ValueError, match="unknown BROAD format"):
        read_broad(tmp_path / "x.csv")
    (tmp_path / "x.mat").write_bytes(b"not a mat file at all" * 10)
    with pytest.raises(ValueError, match="not a readable MATLAB file"):
        read_broad(tmp_path / "x.mat")
    with pytest.raises(ValueError, match="cannot read"):
        read_broad(tmp_path / "absent.npz")


# ---------------------------------------------------------------------------- shipped data
def test_shipped_broad_data_is_complete_and_small():
    assert (DATA / "LICENSE").is_file() and "Attribution 4.0" in (DATA / "LICENSE").read_text()
    readme = (DATA / "README.md").read_text()
    assert "doi:10.3390/data6070072" in readme and "CC-BY-4.0" in readme
    total = sum(p.stat().st_size for p in DATA.iterdir())
    assert total < 15e6
    for name in TRIALS:
        assert (DATA / f"{name}.npz").is_file()


@pytest.mark.parametrize("name", TRIALS)
def test_shipped_trials_read(name):
    rec = read_broad(DATA / f"{name}.npz")
    assert rec.fs == pytest.approx(285.714, rel=1e-5) and 45_000 < len(rec) < 65_000
    assert 0.5 < rec.movement.mean() < 0.7
    at_rest = rec.imu.accel[:200]
    assert np.linalg.norm(at_rest.mean(0)) == pytest.approx(9.81, abs=0.1)
    assert rec.imu.mag is not None and name in rec.info


@pytest.mark.skipif(not SHARED.is_dir(), reason="the original BROAD .mat files are not beside the repo")
def test_shipped_npz_equals_the_original_mat():
    name = TRIALS[1]
    a, b = read_broad(SHARED / f"{name}.mat"), read_broad(DATA / f"{name}.npz")
    for x, y in ((a.imu.gyro, b.imu.gyro), (a.imu.accel, b.imu.accel), (a.imu.mag, b.imu.mag),
                 (a.quat_ref, b.quat_ref), (a.movement, b.movement), (a.imu.t, b.imu.t)):
        np.testing.assert_array_equal(x, y)
    assert a.fs == b.fs and a.info == b.info and math.isclose(a.fs, 2000 / 7)
