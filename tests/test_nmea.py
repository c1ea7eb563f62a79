"""NMEA 0183 logs (shipekf.logs.nmea): velocity and heading, the epoch and time rules, every bad
input's line number, and the clock offset estimated from a turn."""
from __future__ import annotations

import datetime as dt
import math
from functools import reduce

import numpy as np
import pytest

from shipekf import ImuData
from shipekf.core.conventions import body_rates_from_euler_rates, compass_heading, rotation_matrix, specific_force
from shipekf.logs.nmea import KNOT, NmeaLog, estimate_time_offset, read_nmea
from shipekf.sensors.gnss_data import GnssData, HeadingData

UTC = dt.timezone.utc


def nmea(body: str, checksum: int | None = None) -> str:
    """``$body*hh`` with the XOR checksum of ``body`` (or the given, wrong, one)."""
    ck = reduce(lambda a, c: a ^ ord(c), body, 0) if checksum is None else checksum
    return f"${body}*{ck:02X}"


def rmc(time: str, speed="10.0", course="90.0", date="010324", status="A", mode="A") -> str:
    return nmea(f"GPRMC,{time},{status},5206.0000,N,00418.0000,E,{speed},{course},{date},,,{mode}")


def vtg(course="90.0", knots="10.0", kmh="", mode="A") -> str:
    return nmea(f"GPVTG,{course},T,,M,{knots},N,{kmh},K,{mode}")


def gga(time: str, quality=1) -> str:
    return nmea(f"GPGGA,{time},5206.0000,N,00418.0000,E,{quality},08,1.0,0.0,M,47.0,M,,")


def write(tmp_path, lines, name="log.nmea") -> str:
    path = tmp_path / name
    path.write_bytes(("\r\n".join(lines) + "\r\n").encode("latin-1"))
    return str(path)


# ----------------------------------------------------------------------------- good logs
def test_speed_in_knots_and_course_true_become_enu_velocity(tmp_path):
    log = read_nmea(write(tmp_path, [rmc("120000.00", "10.0", "90.0"), rmc("120001.00", "3.0", "0.0"),
                                     rmc("120002.00", "2.0", "225.0"), rmc("120003.00", "0.0", "")]))
    v = log.gnss.velocity
    assert KNOT == 1852.0 / 3600.0
    np.testing.assert_allclose(v[0, :2], [10.0 * KNOT, 0.0], atol=1e-12)            # course 90 deg = East
    np.testing.assert_allclose(v[1, :2], [0.0, 3.0 * KNOT], atol=1e-12)             # course 0 = North
    np.testing.assert_allclose(v[2, :2], -2.0 * KNOT * np.sqrt(0.5) * np.ones(2), atol=1e-12)
    np.testing.assert_array_equal(v[3, :2], [0.0, 0.0])                            # at rest, course empty
    assert np.isnan(v[:, 2]).all() and not log.gnss.has_vertical
    np.testing.assert_allclose(log.gnss.t, [0.0, 1.0, 2.0, 3.0])
    assert log.heading is None and dict(log.used) == {"RMC": 4}


def test_time_offset_is_the_imu_clock_at_the_first_fix(tmp_path):
    path = write(tmp_path, [rmc("120000.20"), rmc("120000.40")])
    log = read_nmea(path, velocity_std=0.2, time_offset=12.5)
    assert log.utc_start == dt.datetime(2024, 3, 1, 12, 0, 0, 200000, tzinfo=UTC)
    np.testing.assert_allclose(log.gnss.t, [12.5, 12.7])
    np.testing.assert_array_equal(log.gnss.velocity_std[:, :2], 0.2)
    moved = log.shifted(-2.5)
    assert moved.time_offset == 10.0 and moved.utc_start == log.utc_start
    np.testing.assert_allclose(moved.gnss.t, [10.0, 10.2])


def test_vtg_takes_the_time_of_the_latest_timed_sentence_and_rmc_wins_in_one_epoch(tmp_path):
    lines = [gga("120000.00"), rmc("120000.00", "10.0", "90.0"), vtg("0.0", "4.0"),     # epoch 0: RMC used
             gga("120001.00"), vtg("0.0", "4.0"),                                      # epoch 1: GGA's time
             nmea("GPZDA,120002.50,01,03,2024,,"), vtg("180.0", "", "3.6"),            # epoch 2: ZDA's, km/h
             rmc("120003.00", status="V", mode="N"), vtg("45.0", "1.0"),               # void RMC governs
             gga("120004.00", quality=0), vtg("45.0", "1.0")]                          # no fix: no valid time
    log = read_nmea(write(tmp_path, lines))
    np.testing.assert_allclose(log.gnss.t, [0.0, 1.0, 2.5])
    np.testing.assert_allclose(log.gnss.velocity[:, :2], [[10.0 * KNOT, 0.0], [0.0, 4.0 * KNOT], [0.0, -1.0]],
                               atol=1e-12)
    assert dict(log.used) == {"RMC": 1, "VTG": 2}
    assert dict(log.skipped) == {"VTG with RMC": 2, "RMC status V": 1, "VTG no valid time": 1}


def test_hdt_and_ths_headings_and_the_ths_modes(tmp_path):
    lines = [rmc("120000.00"), nmea("HEHDT,45.0,T"),
             rmc("120001.00"), nmea("GNTHS,350.5,A"), nmea("HEHDT,10.0,T"),   # THS wins over HDT
             rmc("120002.00"), nmea("GNTHS,351.0,E"),                         # estimated: skipped
             rmc("120003.00"), nmea("GNTHS,352.0,V"),                         # not valid: skipped
             rmc("120004.00"), nmea("GNTHS,360.0,A")]
    log = read_nmea(write(tmp_path, lines), heading_std=np.radians(0.2))
    assert isinstance(log.heading, HeadingData)
    np.testing.assert_allclose(log.heading.heading, np.radians([45.0, 350.5, 360.0]))   # clockwise from North
    np.testing.assert_allclose(log.heading.t, [0.0, 1.0, 4.0])
    assert log.heading.heading_std == pytest.approx(np.radians(0.2))
    assert dict(log.skipped) == {"HDT with THS": 1, "THS mode E": 1, "THS mode V": 1}
    assert log.used["THS"] == 2 and log.used["HDT"] == 1


def test_a_log_crossing_midnight(tmp_path):
    lines = [gga("235958.50"), vtg("90.0", "1.0"),                         # before the first date: backwards
             rmc("235959.50", date="311223"),
             gga("000000.00"), vtg("90.0", "2.0"),                         # no date: the day after 23:59:59.5
             rmc("000000.50", date="010124"), rmc("000001.50", date="010124")]
    log = read_nmea(write(tmp_path, lines))
    assert log.utc_start == dt.datetime(2023, 12, 31, 23, 59, 58, 500000, tzinfo=UTC)
    np.testing.assert_allclose(log.gnss.t, [0.0, 1.0, 1.5, 2.0, 3.0])
    np.testing.assert_allclose(log.gnss.velocity[3, 0], 10.0 * KNOT)


def test_void_and_dead_reckoned_fixes_are_skipped_and_counted(tmp_path):
    lines = [rmc("120000.00", status="V", mode="N", speed="", course=""), rmc("120001.00"),
             rmc("120002.00", mode="E"), rmc("120003.00", status="V", mode="N"), rmc("120004.00", mode="D"),
             rmc("120005.00", speed="")]
    log = read_nmea(write(tmp_path, lines))
    np.testing.assert_allclose(log.gnss.t, [0.0, 3.0])            # utc_start: the first *usable* fix
    assert log.utc_start == dt.datetime(2024, 3, 1, 12, 0, 1, tzinfo=UTC)
    assert dict(log.skipped) == {"RMC status V": 2, "RMC mode E": 1, "RMC no speed": 1}
    assert log.read["RMC"] == 6 and log.used["RMC"] == 2


def test_unknown_and_proprietary_sentences_and_blank_lines_are_ignored(tmp_path):
    lines = ["", nmea("GPGSV,3,1,11,01,02,003,04"), rmc("120000.00"), "   ",
             nmea("PASHR,120000.00,45.0,T,0.1,0.2,0.0,0.1,0.1,0.1,1,1"),
             "!" + nmea("AIVDM,1,1,,A,13aEOK?P00PD2wVMdLDRhgvL289?,0")[1:], rmc("120001.00")]
    log = read_nmea(write(tmp_path, lines))
    assert len(log.gnss) == 2 and log.lines == len(lines)
    assert dict(log.read) == {"GSV": 1, "PASHR": 1, "RMC": 2, "VDM": 1}   # by type, not talker
    assert "2 velocity fixes" in log.summary()


# ------------------------------------------------------------------------------ bad logs
GOOD = rmc("120000.00")
BAD = [
    ([GOOD, rmc("120001.00")[:-2] + "00"], 2, r"bad checksum \*00"),
    ([GOOD, rmc("120001.00").split("*")[0]], 2, "no checksum"),
    ([GOOD, "", nmea("GPRMC,120001.00,A,5206.0,N,00418.0,E,10.0,90.0")], 3, "RMC has 8 fields; allowed: 11-13"),
    ([GOOD, nmea("HEHDT,10.0,T,1")], 2, "HDT has 3 fields; allowed: 2"),
    ([GOOD, rmc("120001.00", speed="fast")], 2, r"field 7 \(spd\) = 'fast'"),
    ([GOOD, rmc("120001.00", speed="-1.0")], 2, r"speed = -1.0 knots is out of range; allowed: >= 0"),
    ([GOOD, rmc("120001.00", course="400.0")], 2, r"course = 400.0 deg is out of range; allowed: \[0, 360\]"),
    ([GOOD, rmc("250001.00")], 2, "time '250001.00' is not a UTC time"),
    ([GOOD, rmc("120001.00", date="320324")], 2, "date '320324' is not a date"),
    ([GOOD, rmc("120001.00", status="X")], 2, "status = 'X' is not allowed"),
    ([GOOD, rmc("120001.00", mode="Q")], 2, "mode = 'Q' is not allowed"),
    ([GOOD, rmc("120001.00", date="")], 2, "RMC status A has no date"),
    ([GOOD, nmea("HEHDT,10.0,M")], 2, "unit = 'M' is not allowed"),
    ([GOOD, nmea("GNTHS,10.0,")], 2, "THS mode is empty"),
    ([GOOD, nmea("GNTHS,-5.0,A")], 2, r"heading = -5.0 deg is out of range"),
    ([GOOD, nmea("GPZDA,120001.00,31,02,2024,,")], 2, "is not a date"),
    ([GOOD, rmc("120001.00"), rmc("115959.00")], 3, "is not after 2024-03-01 12:00:01.000000 on line 2"),
    ([GOOD, rmc("120000.00")], 2, "repeats the RMC's on line 1"),
    ([GOOD, vtg(), vtg()], 3, "a second VTG in the epoch of 12:00:00 UTC, after the one on line 2"),
    ([GOOD, nmea("HEHDT,10.0,T"), nmea("HEHDT,11.0,T")], 3, "a second HDT"),
    ([GOOD, "GPRMC,120001.00"], 2, r"does not start with '\$' or '!'"),
    ([GOOD, "$GPRMC,\xe9*00"], 2, "not ASCII"),
]


@pytest.mark.parametrize("lines, lineno, message", BAD)
def test_a_malformed_log_names_the_file_and_the_line(tmp_path, lines, lineno, message):
    path = write(tmp_path, lines, "bad.nmea")
    with pytest.raises(ValueError, match=message) as err:
        read_nmea(path)
    text = str(err.value)
    assert text.startswith(f"{path}, line {lineno}: "), text
    assert "\n" not in text


@pytest.mark.parametrize("lines, message", [
    ([nmea("GPGSV,1,1,00")], r"no usable RMC, VTG, HDT or THS sentence in 1 lines \(skipped: none in the file\)"),
    ([rmc("120000.00", status="V", mode="N")], r"skipped: RMC status V: 1"),
    ([nmea("HEHDT,10.0,T"), nmea("HEHDT,11.0,T")], r"skipped: HDT no valid time: 2\); VTG, HDT and THS have no time"),
    ([gga("120000.00"), vtg()], "no RMC with status A and no ZDA gives the date"),
])
def test_a_log_with_nothing_usable_says_why(tmp_path, lines, message):
    path = write(tmp_path, lines, "empty.nmea")
    with pytest.raises(ValueError, match=message) as err:
        read_nmea(path)
    assert str(err.value).startswith(path) and "\n" not in str(err.value)


def test_bad_parameters_and_a_missing_file(tmp_path):
    path = write(tmp_path, [GOOD])
    for kw, message in (({"velocity_std": 0.0}, r"velocity_std \(m/s\) = 0.0 is out of range; allowed: \(0, 10\]"),
                        ({"time_offset": math.nan}, r"time_offset \(s\) = nan is out of range"),
                        ({"heading_std": 2.0}, r"heading_std \(rad\) = 2.0 is out of range")):
        with pytest.raises(ValueError, match=message):
            read_nmea(path, **kw)
    with pytest.raises(ValueError, match="cannot read .*missing.nmea"):
        read_nmea(tmp_path / "missing.nmea")


# ------------------------------------------------------------------- the clock offset, synthetic
def _ramp(t, start, length):
    return 0.5 - 0.5 * np.cos(np.pi * np.clip((t - start) / length, 0.0, 1.0))


TURNS = ((100.0, 40.0, 3.0), (330.0, 60.0, -2.0))
"""(start s, hold s, rate deg/s): each turn ramps in and out over 10 s."""


def turning_record(offset: float, seed: int = 0, turns=TURNS, duration: float = 600.0, fs: float = 50.0,
                   gnss_fs: float = 5.0, gnss_span: float = 540.0, speed: float = 8.0, antenna=(0.0, 0.0, 0.0),
                   zigzag: float | None = None):
    """A hull at ``speed`` m/s through ``turns`` (or a sinusoidal zigzag of that period, s), in
    waves (4 deg roll at 8 s, 2 deg pitch at 7 s, 1 deg yaw at 9 s), no drift angle: the IMU
    record (50 Hz, gyro noise 2e-3 rad/s and a 0.1 deg/s bias, accelerometer noise 0.02 m/s^2,
    on its clock from 0 s) and the GNSS antenna's velocity (0.05 m/s noise) and heading (0.1 deg
    noise) at ``gnss_fs`` Hz, on the receiver's clock from 0 s, which is ``offset`` s behind the
    IMU's: fix k at receiver time k / gnss_fs is at IMU time k / gnss_fs + offset.

    Returns (imu, gnss, heading, t_imu_of_gnss)."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration, 1.0 / fs)
    r = np.zeros_like(t)
    if zigzag is not None:
        r += np.radians(3.0) * np.sin(2 * np.pi * t / zigzag)
    for start, hold, rate in turns if zigzag is None else ():
        r += np.radians(rate) * (_ramp(t, start, 10.0) - _ramp(t, start + 10.0 + hold, 10.0))
    course = np.concatenate([[0.0], np.cumsum(0.5 * (r[1:] + r[:-1]) * np.diff(t))]) + 0.7
    w = 2 * np.pi / np.array([8.0, 7.0, 9.0])
    amp, phase = np.radians([4.0, 2.0, 1.0]), rng.uniform(0, 2 * np.pi, 3)
    euler = amp * np.sin(w * t[:, None] + phase)
    euler_dot = amp * w * np.cos(w * t[:, None] + phase)
    euler[:, 2] += course
    euler_dot[:, 2] += r
    omega = body_rates_from_euler_rates(euler, euler_dot)
    accel_n = np.column_stack([-speed * r * np.sin(course), speed * r * np.cos(course), np.zeros_like(t)])
    imu = ImuData(t, omega + np.radians(0.1) * np.array([1.0, -0.5, 0.8]) + rng.normal(0, 2e-3, omega.shape),
                  specific_force(euler, accel_n) + rng.normal(0, 0.02, omega.shape))
    v_ant = (np.column_stack([speed * np.cos(course), speed * np.sin(course), np.zeros_like(t)])
             + np.einsum("nij,nj->ni", rotation_matrix(euler), np.cross(omega, np.asarray(antenna, float))))
    s = np.arange(0.0, gnss_span, 1.0 / gnss_fs)
    tg = s + offset
    v = np.column_stack([np.interp(tg, t, v_ant[:, i]) for i in range(2)]) + rng.normal(0, 0.05, (s.size, 2))
    gnss = GnssData(s, np.column_stack([v, np.full(s.size, np.nan)]), 0.05)
    yaw = np.interp(tg, t, euler[:, 2]) + rng.normal(0, np.radians(0.1), s.size)
    return imu, gnss, HeadingData(s, compass_heading(yaw)), tg


def nmea_lines(gnss: GnssData, heading: HeadingData, start=dt.datetime(2024, 3, 1, 23, 58, 0, tzinfo=UTC)):
    """The fixes as RMC (speed in knots to 3 decimals, course to 2) and THS lines, GNSS time 0 at
    ``start`` (two minutes before midnight: the record crosses it)."""
    lines = []
    for s, (e, n, _), h in zip(gnss.t, gnss.velocity, heading.heading):
        u = start + dt.timedelta(seconds=float(s))
        course = math.degrees(math.atan2(e, n)) % 360.0
        lines.append(rmc(f"{u:%H%M%S}.{u.microsecond // 10000:02d}", f"{math.hypot(e, n) / KNOT:.3f}",
                         f"{course:.2f}", f"{u:%d%m%y}"))
        lines.append(nmea(f"GNTHS,{math.degrees(h):.2f},A"))
    return lines


ACCURACY = 0.1
"""The accuracy (s) the docstring of estimate_time_offset states for these records."""


@pytest.mark.parametrize("offset, seed", [(-40.0, 1), (-3.7, 2), (7.3, 3), (25.05, 4)])
def test_the_offset_is_recovered_from_a_turn(offset, seed):
    imu, gnss, heading, _ = turning_record(offset, seed)
    for data, source in ((gnss, "course"), (heading, "heading")):
        found = estimate_time_offset(imu, data)
        assert found.source == source
        assert abs(found.offset - offset) < ACCURACY, (source, found)
        assert found.peak > 0.95 and found.ambiguity < 0.5 and 10.0 < found.width < 200.0


def test_the_offset_of_a_log_read_from_nmea_text(tmp_path):
    """End to end: the fixes written as NMEA (crossing midnight), read back, the offset estimated
    (from the THS heading, preferred) and applied."""
    offset = 12.34
    imu, gnss, heading, tg = turning_record(offset, 5)
    log = read_nmea(write(tmp_path, nmea_lines(gnss, heading)))
    assert log.utc_start.date() == dt.date(2024, 3, 1) and len(log.gnss) == len(gnss)
    found = estimate_time_offset(imu, log)
    assert found.source == "heading" and abs(found.offset - offset) < ACCURACY
    assert abs(estimate_time_offset(imu, log, use="course").offset - offset) < ACCURACY
    np.testing.assert_allclose(log.shifted(found.offset).gnss.t, tg, atol=ACCURACY)


def test_an_antenna_forward_of_the_centre_needs_its_lever_arm():
    """20 m forward at 8 m/s the course leads the yaw by x/U = 2.5 s; given the lever arm the
    estimate allows for it."""
    imu, gnss, _, _ = turning_record(5.0, 6, antenna=(20.0, 0.0, 5.0))
    assert abs(estimate_time_offset(imu, gnss).offset - 5.0) > 1.5
    assert abs(estimate_time_offset(imu, gnss, lever_arm=(20.0, 0.0, 5.0)).offset - 5.0) < 0.25


def test_a_straight_record_is_refused():
    imu, gnss, heading, _ = turning_record(5.0, 7, turns=())
    for data in (gnss, heading):
        with pytest.raises(ValueError, match="no manoeuvre to correlate on.*--gnss-time-offset"):
            estimate_time_offset(imu, data)


def test_a_periodic_zigzag_is_ambiguous():
    imu, gnss, _, _ = turning_record(5.0, 8, zigzag=100.0)
    with pytest.raises(ValueError, match=r"ambiguous: correlation .* at \+5\.0 s .*--gnss-time-offset"):
        estimate_time_offset(imu, gnss, search=(-200.0, 200.0))


def test_an_offset_outside_the_search_range_is_refused():
    imu, gnss, _, _ = turning_record(30.0, 9)
    with pytest.raises(ValueError, match="edge of the search range"):
        estimate_time_offset(imu, gnss, search=(-10.0, 10.0))
    assert abs(estimate_time_offset(imu, gnss, search=(20.0, 40.0)).offset - 30.0) < ACCURACY


def test_estimate_time_offset_checks_its_inputs():
    imu, gnss, _, _ = turning_record(0.0, 10, duration=200.0, gnss_span=150.0)
    with pytest.raises(ValueError, match="no heading"):
        estimate_time_offset(imu, gnss, use="heading")
    with pytest.raises(ValueError, match="must be an NmeaLog, GnssData or HeadingData"):
        estimate_time_offset(imu, gnss.velocity)
    with pytest.raises(ValueError, match=r"search = \(5.0, 1.0\) s must have lo < hi"):
        estimate_time_offset(imu, gnss, search=(5.0, 1.0))
    with pytest.raises(ValueError, match=r"cutoff \(Hz\) = 0 is out of range"):
        estimate_time_offset(imu, gnss, cutoff=0)
    assert isinstance(NmeaLog(gnss=gnss, heading=None, utc_start=dt.datetime(2024, 1, 1, tzinfo=UTC)).shifted(1.0),
                      NmeaLog)
