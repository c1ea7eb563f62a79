"""RAO tables: WAMIT's .4 read line by line, the CSV form, special periods, malformed files."""
from pathlib import Path

import numpy as np
import pytest

from shipekf.sea.rao_table import MODES, RaoTable, read_rao_csv, read_wamit_rao

TANKER = Path(__file__).resolve().parents[1] / "data" / "rao" / "mss-tanker" / "tanker.4"


@pytest.fixture(scope="module")
def tanker():
    return read_wamit_rao(TANKER)


def test_every_line_of_the_tanker_file_is_in_the_table(tanker):
    lines = [ln.split() for ln in TANKER.read_text().splitlines() if ln.strip()]
    assert tanker.rao.shape == (58, 19, 6) and len(lines) == 58 * 19 * 6
    p = {v: i for i, v in enumerate(tanker.period)}
    h = {v: i for i, v in enumerate(tanker.heading_deg)}
    for f in lines:
        per, beta, mode, amp, phase, re, im = map(float, f)
        x = tanker.rao[p[per], h[beta], int(mode) - 1]
        assert x == complex(re, im)                             # exactly the file's Re and Im
        assert abs(abs(x) - amp) <= 1e-5 * max(amp, 1e-12)
    assert np.all(np.diff(tanker.period) > 0) and tanker.period[0] == 1.05
    np.testing.assert_array_equal(tanker.heading_deg, np.arange(0.0, 181.0, 10.0))
    np.testing.assert_allclose(tanker.omega, 2 * np.pi / tanker.period)


def test_rotations_are_divided_by_ulen(tanker):
    scaled = read_wamit_rao(TANKER, ulen=2.0)
    np.testing.assert_array_equal(scaled.rao[..., :3], tanker.rao[..., :3])
    np.testing.assert_array_equal(scaled.rao[..., 3:], tanker.rao[..., 3:] / 2.0)
    with pytest.raises(ValueError, match="ulen"):
        read_wamit_rao(TANKER, ulen=0.0)


def test_long_waves_heave_like_the_surface_and_the_modes_by_name(tanker):
    # at the longest period the hull follows the wave: heave |Xi_3| -> 1 m/m in every heading
    np.testing.assert_allclose(np.abs(tanker.mode("heave")[-1]), 1.0, atol=0.02)
    np.testing.assert_array_equal(tanker.mode(4), tanker.mode("roll"))
    with pytest.raises(ValueError, match="not a mode"):
        tanker.mode("heel")


def _write(path, rows):
    path.write_text("\n".join(" ".join(f"{v:.6E}" if isinstance(v, float) else str(v) for v in r)
                              for r in rows) + "\n")
    return path


def _row(per, beta, mode, re, im):
    return [per, beta, mode, float(np.hypot(re, im)), float(np.degrees(np.arctan2(im, re))), re, im]


def _grid(periods, betas=(0.0, 90.0)):
    return [_row(p, b, m, 0.1 * m, -0.01 * m) for p in periods for b in betas for m in range(1, 7)]


def test_special_periods_are_the_infinite_and_the_zero_period(tmp_path):
    t = read_wamit_rao(_write(tmp_path / "s.4", _grid([-1.0, 0.0, 10.0])))
    np.testing.assert_array_equal(t.period, [0.0, 10.0, np.inf])       # PER < 0: zero period; 0: infinite
    assert t.omega[0] == np.inf and t.omega[-1] == 0.0


@pytest.mark.parametrize("edit, match", [
    (lambda r: r[:3] + [r[3] + ["9.9"]] + r[4:], r"s\.4:4: 8 columns, expected 7"),
    (lambda r: r[:2] + [["1.0", "0.0", "3", "x", "0", "0", "0"]] + r[3:], r"s\.4:3: column 4 \(\|Xi\|\) = 'x' is not a number"),
    (lambda r: r[:1] + [["10.0", "0.0", "7", "0", "0", "0", "0"]] + r[2:], r"s\.4:2: column 3 \(I\) = '7' is not a mode"),
    (lambda r: r + [r[0]], r"given twice"),
    (lambda r: r[:-1], r"no row for period 20 s, heading 90 deg, mode 6 \(yaw\)"),
    (lambda r: r[:1] + [["10.0", "0.0", "2", "5.0", "0", "0.2", "0"]] + r[2:], r"s\.4:2: column 4 \(\|Xi\|\) = 5.0 does not match"),
    (lambda r: [], r"no RAO rows"),
    (lambda r: r[:1] + [["10.0", "0.0", "2", "0.2", "45", "0.2", "0"]] + r[2:], r"s\.4:2: column 5 \(phase\) = 45.0 deg"),
])
def test_malformed_wamit_files_name_the_line_and_column(tmp_path, edit, match):
    rows = [[f"{v:.6E}" if isinstance(v, float) else str(v) for v in r] for r in _grid([10.0, 20.0])]
    path = tmp_path / "s.4"
    path.write_text("\n".join(" ".join(r) for r in edit(rows)) + "\n")
    with pytest.raises(ValueError, match=match):
        read_wamit_rao(path)
    with pytest.raises(ValueError, match="does not exist"):
        read_wamit_rao(tmp_path / "missing.4")


def test_csv_round_trip_and_mode_names(tanker, tmp_path):
    out = tanker.to_csv(tmp_path / "tanker.csv")
    back = read_rao_csv(out)
    np.testing.assert_array_equal(back.period, tanker.period)
    np.testing.assert_array_equal(back.heading_deg, tanker.heading_deg)
    np.testing.assert_allclose(back.rao, tanker.rao, rtol=1e-13, atol=1e-300)
    named = tmp_path / "named.csv"
    named.write_text("heading_deg,period_s,mode,amplitude,phase_deg,comment\n"
                     + "".join(f"0,inf,{m},1.0,90,x\n" for m in MODES))
    t = read_rao_csv(named)
    assert t.period.tolist() == [np.inf] and np.allclose(t.rao[0, 0], 1j)


@pytest.mark.parametrize("text, match", [
    ("period_s,heading_deg,mode,amplitude\n", r"missing column\(s\) phase_deg"),
    ("period_s,heading_deg,mode,amplitude,phase_deg\n10,0,tilt,1,0\n", r"x.csv:2: column 3 \(mode\) = 'tilt' is not a mode"),
    ("period_s,heading_deg,mode,amplitude,phase_deg\n10,0,1,-1,0\n", r"x.csv:2: column 4 \(amplitude\) = -1.0; allowed: >= 0"),
    ("period_s,heading_deg,mode,amplitude,phase_deg\n-3,0,1,1,0\n", r"x.csv:2: column 1 \(period_s\) = -3.0"),
    ("period_s,heading_deg,mode,amplitude,phase_deg\n10,north,1,1,0\n", r"column 2 \(heading_deg\) = 'north' is not a number"),
    ("period_s,heading_deg,mode,amplitude,phase_deg\n10,0,1,1,0\n", r"no row for period 10 s, heading 0 deg, mode 2"),
    ("", r"empty file"),
])
def test_malformed_csv_tables(tmp_path, text, match):
    path = tmp_path / "x.csv"
    path.write_text(text)
    with pytest.raises(ValueError, match=match):
        read_rao_csv(path)


def test_the_table_checks_its_own_shape():
    with pytest.raises(ValueError, match="shape"):
        RaoTable(np.array([1.0, 2.0]), np.array([0.0]), np.zeros((2, 2, 6), complex))
    with pytest.raises(ValueError, match="ascending"):
        RaoTable(np.array([2.0, 1.0]), np.array([0.0]), np.zeros((2, 1, 6), complex))


def test_wamit_beta_and_phase_are_the_books_on_the_tankers_long_waves(tanker):
    """At the longest period the tanker follows the waves; its RAOs must then be the book's
    surface follower (shipekf.sea.ship.unit_transfer), sign and phase included: this is what
    says WAMIT's heading and phase conventions are the book's."""
    from shipekf.sea.rao_table import table_transfer
    from shipekf.sea.ship import ShipResponse, unit_transfer

    f = np.array([1.0 / tanker.period[-1]])
    for beta, rows in ((90.0, (0, 4, 5)), (180.0, (1, 3, 5))):        # roll, sway, heave / pitch, surge, heave
        H = table_transfer(tanker, f, beta)[:, 0]
        book = unit_transfer(ShipResponse(model="rao", heading_deg=beta, draught=0.0), f)[:, 0]
        for r in rows:
            # a convention error would be 90 or 180 deg; surge is 8 deg off (its own long-wave dynamics)
            assert abs(np.angle(H[r] / book[r], deg=True)) < 15.0, (beta, r, H[r], book[r])
            assert abs(abs(H[r]) / abs(book[r]) - 1.0) < 0.03, (beta, r, H[r], book[r])


def test_table_transfer_interpolates_mirrors_and_extrapolates(tanker):
    from shipekf.sea.rao_table import table_transfer
    rows = [3, 4, 5, 0, 1, 2]
    i, j = 20, 7                                               # a tabulated period and heading
    H = table_transfer(tanker, [1.0 / tanker.period[i]], tanker.heading_deg[j])[:, 0]
    np.testing.assert_allclose(H, tanker.rao[i, j, rows], rtol=1e-12)
    mid = table_transfer(tanker, [1.0 / tanker.period[i]], 0.5 * (tanker.heading_deg[j] + tanker.heading_deg[j + 1]))
    np.testing.assert_allclose(mid[:, 0], 0.5 * (tanker.rao[i, j, rows] + tanker.rao[i, j + 1, rows]), rtol=1e-12)
    f = np.array([0.001, 0.05, 0.2, 2.0])
    a, b = table_transfer(tanker, f, 120.0), table_transfer(tanker, f, 240.0)
    np.testing.assert_allclose(b, a * np.array([-1, 1, -1, 1, -1, 1])[:, None])     # mirrored about the bow
    assert np.all(a[:, -1] == 0.0)                              # above the highest frequency
    low = table_transfer(tanker, [0.5 / tanker.period[-1]], 90.0)[:, 0]
    edge = table_transfer(tanker, [1.0 / tanker.period[-1]], 90.0)[:, 0]
    np.testing.assert_allclose(low[:3], edge[:3] / 4.0)         # rotations follow the slope, k ~ f^2
    np.testing.assert_allclose(low[3:], edge[3:])
    # following seas at speed: a negative encounter frequency gives the conjugate
    from shipekf.sea.ship import encounter_frequency
    fw = np.array([0.3])
    fe = encounter_frequency(fw, 10.0, 0.0)
    assert fe[0] < 0
    np.testing.assert_allclose(table_transfer(tanker, fw, 0.0, speed=10.0),
                               np.conj(table_transfer(tanker, np.abs(fe), 0.0)))
    with pytest.raises(ValueError, match="heading_deg"):
        table_transfer(tanker, f, 360.0)


SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "tanker.toml"


@pytest.mark.parametrize("beta", [180.0, 135.0])
def test_a_one_hour_tanker_run_has_the_spectral_heave_and_pitch(beta):
    """The simulated heave and pitch standard deviations of a one-hour run equal
    sqrt(integral |RAO|^2 S df) of the table to 5 % (head and bow-quartering seas)."""
    import shipekf
    from shipekf.sea import ship as shipmod
    from shipekf.sea.waves import spectrum

    sc = shipekf.Scenario.load(SCENARIO).replace(**{"ship.heading_deg": beta, "ship.speed": 0.0},
                                                 duration=3600.0, fs=20.0)
    sim = shipekf.simulate(sc, 1)
    f = np.linspace(1e-4, 2.0, 100001)
    sd = np.sqrt(np.trapezoid(np.abs(shipmod.transfer(sc.ship, f)) ** 2 * spectrum(sc.sea, f), f, axis=-1))
    assert np.std(sim.position[:, 2]) == pytest.approx(sd[5], rel=0.05)
    assert np.std(sim.euler[:, 1]) == pytest.approx(sd[1], rel=0.05)


def test_the_tanker_scenario_file_and_the_table_model():
    import shipekf
    from shipekf import ShipResponse

    sc = shipekf.Scenario.load(SCENARIO)
    assert sc.ship.model == "table" and Path(sc.ship.rao_file).is_absolute()
    assert Path(sc.ship.rao_file).samefile(TANKER)                  # relative to the scenario file
    sim = shipekf.simulate(sc.replace(duration=60.0), 0)             # at speed: the encounter path
    assert np.all(np.isfinite(sim.euler)) and np.std(sim.euler[:, 0]) > 0
    with pytest.raises(ValueError, match="needs ship.rao_file"):
        ShipResponse(model="table")
    with pytest.raises(ValueError, match="does not exist"):
        ShipResponse(model="table", rao_file="/nonexistent/ship.4")
    other = ShipResponse(model="rao", rao_file=str(TANKER))           # ignored by the other models
    np.testing.assert_array_equal(shipekf.sea.ship.transfer(other, [0.1]),
                                  shipekf.sea.ship.transfer(ShipResponse(model="rao"), [0.1]))
    with pytest.raises(ValueError, match="rao_ulen"):
        ShipResponse(model="table", rao_file=str(TANKER), rao_ulen=0.0)


def test_a_table_scenario_saves_and_loads_back(tmp_path):
    import shipekf

    sc = shipekf.Scenario.load(SCENARIO)
    folder = tmp_path / "elsewhere"
    folder.mkdir()
    back = shipekf.Scenario.load(sc.save(folder / "t.toml"))
    assert back.ship == sc.ship                                   # the saved path is absolute
