"""Roll damping of an RAO table: WAMIT's .1 and .hst read line by line, the re-solve, the ship option."""
import math
from pathlib import Path

import numpy as np
import pytest

from shipekf.core.conventions import G
from shipekf.sea import roll_damping as rd
from shipekf.sea.rao_table import read_wamit_rao
from shipekf.sea.ship import ShipResponse, transfer
from shipekf.study.scenario import TANKER_SCENARIO, Scenario

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "data" / "rao" / "mss-tanker"
SHARED_OUT = REPO.parent / "shared" / "data" / "rao" / "mss-tanker" / "tanker.out"
RHO = rd.SEA_WATER_DENSITY


@pytest.fixture(scope="module")
def tanker():
    ship = Scenario.load(TANKER_SCENARIO).ship
    hydro = rd.read_wamit_hydro(DATA / "tanker.1")
    M = rd.rigid_body_mass(ship.rao_mass, ship.rao_cog, ship.rao_gyradius)
    return ship, hydro, M, read_wamit_rao(DATA / "tanker.4"), np.diag(ship.rao_external_damping)


def test_every_line_of_the_coefficient_files_is_read():
    hydro = rd.read_wamit_hydro(DATA / "tanker.1")
    index = {p: n for n, p in enumerate(hydro.period)}
    n_damped = 0
    for line in (DATA / "tanker.1").read_text().splitlines():
        f = line.split()
        per, i, j = float(f[0]), int(f[1]) - 1, int(f[2]) - 1
        if per <= 0:                                        # zero and infinite periods: no damping
            assert len(f) == 4
            continue
        k = 3 + (i >= 3) + (j >= 3)
        n = index[per]
        assert hydro.added_mass[n, i, j] == RHO * float(f[3]) * 1.0**k
        assert hydro.damping[n, i, j] == pytest.approx(RHO * 2 * math.pi / per * float(f[4]), rel=1e-15)
        n_damped += 1
    assert n_damped > 0 and np.all(np.diff(hydro.period) > 0)
    for line in (DATA / "tanker.hst").read_text().splitlines():
        i, j, c = line.split()
        assert hydro.restoring[int(i) - 1, int(j) - 1] == pytest.approx(RHO * G * float(c), rel=1e-15)


def test_ulen_scales_by_the_power_of_each_block():
    a = rd.read_wamit_hydro(DATA / "tanker.1")
    b = rd.read_wamit_hydro(DATA / "tanker.1", ulen=2.0)
    for i, j, k in ((0, 0, 3), (1, 3, 4), (3, 3, 5)):
        np.testing.assert_allclose(b.added_mass[:, i, j], a.added_mass[:, i, j] * 2.0**k)
        assert b.restoring[i, j] == pytest.approx(a.restoring[i, j] * 2.0 ** (k - 1))


@pytest.mark.parametrize("text, match", [
    ("  1.0 4 4 abc 2.0\n", r"bad\.1:1: column 4 \(Abar\) = 'abc' is not a number"),
    ("  1.0 4 7 1.0 2.0\n", r"bad\.1:1: column 3 \(J\) = '7' is not a mode"),
    ("  1.0 4 4 1.0 2.0 3.0\n", r"bad\.1:1: 6 columns, expected 4 or 5"),
    ("  1.0 4 4 1.0 2.0\n\n  1.0 4 4 1.0 2.0\n", r"bad\.1:3: period 1 s, pair \(4, 4\) given twice"),
    ("  0.0 4 4 1.0\n", r"no added-mass and damping rows at a finite period"),
])
def test_malformed_coefficient_files_name_the_line_and_column(tmp_path, text, match):
    (tmp_path / "bad.1").write_text(text)
    (tmp_path / "bad.hst").write_text("4 4 1.0\n")
    with pytest.raises(ValueError, match=match):
        rd.read_wamit_hydro(tmp_path / "bad.1")


def test_a_missing_or_malformed_restoring_file(tmp_path):
    (tmp_path / "x.1").write_text("  1.0 4 4 1.0 2.0\n")
    with pytest.raises(ValueError, match=r"x\.hst' does not exist"):
        rd.read_wamit_hydro(tmp_path / "x.1")
    (tmp_path / "x.hst").write_text("4 4\n")
    with pytest.raises(ValueError, match=r"x\.hst:1: 2 columns, expected 3"):
        rd.read_wamit_hydro(tmp_path / "x.1")


def test_rigid_body_mass_matches_the_runs_mass_matrix(tanker):
    ship, _, M, _, _ = tanker
    m = ship.rao_mass
    np.testing.assert_allclose(M, M.T)
    # the WAMIT run's own 6x6 mass matrix (MSS tanker.frc), entry by entry where it is non-zero
    frc = {(0, 0): m, (0, 4): 236550525.00, (1, 3): -236550525.00, (2, 4): -371857425.30,
           (3, 3): 27409620280.88, (4, 4): 387080076077.14, (5, 5): 417428070207.44}
    for (i, j), v in frc.items():
        assert M[i, j] == pytest.approx(v, rel=2e-5) and M[j, i] == pytest.approx(v, rel=2e-5)
    with pytest.raises(ValueError, match="mass"):
        rd.rigid_body_mass(0.0, (0, 0, 0), (1, 1, 1))
    with pytest.raises(ValueError, match=r"gyradius\[1\]"):
        rd.rigid_body_mass(1.0, (0, 0, 0), (1, -1, 1))


def test_the_roll_resonance_solves_its_equation(tanker):
    ship, hydro, M, _, _ = tanker
    r = rd.roll_resonance(hydro, M, ship.rao_external_damping[3])
    A, B = hydro.at(r.omega)
    assert hydro.restoring[3, 3] == pytest.approx(r.omega**2 * (M[3, 3] + A[3, 3]), rel=1e-3)
    assert r.critical == pytest.approx(2 * r.omega * (M[3, 3] + A[3, 3]))
    assert 0.01 < r.zeta_radiation < r.zeta_total < 0.2 and 8.0 < r.period < 20.0
    assert r.external_for(r.zeta_total) == pytest.approx(ship.rao_external_damping[3], rel=1e-12)
    with pytest.raises(ValueError, match=r"below the radiation damping's own ratio"):
        r.external_for(0.5 * r.zeta_radiation)


def test_no_change_gives_the_table_and_a_change_undoes(tanker):
    _, hydro, M, table, Be = tanker
    same = rd.with_roll_damping(table, hydro, M, 0.0, external=Be)
    np.testing.assert_allclose(same.rao, table.rao, rtol=1e-9, atol=1e-15)
    less = rd.with_roll_damping(table, hydro, M, -Be[3, 3], external=Be)
    zero_ext = Be.copy()
    zero_ext[3, 3] = 0.0
    back = rd.with_roll_damping(less, hydro, M, Be[3, 3], external=zero_ext)
    np.testing.assert_allclose(back.rao, table.rao, rtol=1e-8, atol=1e-14)
    with pytest.raises(ValueError, match=r"delta_b44 = .* would make the external roll damping negative"):
        rd.with_roll_damping(table, hydro, M, -2 * Be[3, 3], external=Be)


def test_more_damping_lowers_the_roll_peak_and_leaves_head_sea_heave(tanker):
    _, hydro, M, table, Be = tanker
    j90, j180 = list(table.heading_deg).index(90.0), list(table.heading_deg).index(180.0)
    peaks = []
    for delta in (-Be[3, 3], 0.0, 2 * Be[3, 3]):
        t = rd.with_roll_damping(table, hydro, M, delta, external=Be)
        peaks.append(np.abs(t.rao[:, j90, 3]).max())
        np.testing.assert_allclose(t.rao[:, j180, 2], table.rao[:, j180, 2], rtol=1e-9, atol=1e-12)
    assert peaks[0] > 2 * peaks[1] > 2 * peaks[2]


def _out_excitation(path: Path, heading: float) -> dict:
    """Diffraction exciting forces {period: (6,) complex, N and N m per metre of wave} of WAMIT's report."""
    lines = path.read_text().splitlines()
    out, per = {}, None
    for n, line in enumerate(lines):
        s = line.strip()
        if s.startswith("Wave period (sec) ="):
            per = float(s.split("=")[1].split()[0])
        elif s.startswith("Wave Heading (deg) :") and s.split(":")[1].split() == [f"{heading:g}"] \
                and per is not None:                # one heading: not a drift-force pair
            x = np.zeros(6, complex)
            k = n + 4
            while lines[k].strip():
                i, mod, pha = lines[k].split()
                x[int(i) - 1] = RHO * G * float(mod) * np.exp(1j * math.radians(float(pha)))
                k += 1
            out.setdefault(per, x)           # the diffraction block comes first in each period
    return out


@pytest.mark.skipif(not SHARED_OUT.is_file(), reason="WAMIT's tanker.out report is not beside the repo")
def test_the_table_was_solved_with_the_external_roll_damping(tanker):
    """Z X = xi with the report's exciting forces: the .4 roll RAO is the solution *with* the
    run's external damping, and removing it here gives the solution without."""
    _, hydro, M, table, Be = tanker
    exc = _out_excitation(SHARED_OUT, 90.0)
    less = rd.with_roll_damping(table, hydro, M, -Be[3, 3], external=Be)
    j = list(table.heading_deg).index(90.0)
    checked = 0
    for n, per in enumerate(table.period):
        if not 10.0 < per < 16.0:
            continue
        w = 2 * math.pi / per
        A, B = hydro.at(w)
        for ext, expected in ((Be, table.rao[n, j, 3]), (np.diag(np.diag(Be) * [1, 1, 1, 0, 1, 1]),
                                                          less.rao[n, j, 3])):
            xi = np.linalg.solve(-w**2 * (M + A) + 1j * w * (B + ext) + hydro.restoring, exc[per])
            assert abs(xi[3]) == pytest.approx(abs(expected), rel=0.02)
        checked += 1
    assert checked >= 4
    near = np.argmin(np.abs(table.period - 12.64))
    assert abs(less.rao[near, j, 3]) > 3 * abs(table.rao[near, j, 3])    # the damping matters


def test_the_ship_option_sets_the_total_ratio(tanker):
    ship, hydro, M, table, Be = tanker
    r = rd.roll_resonance(hydro, M, Be[3, 3])
    beam = ship.replace(heading_deg=90.0, speed=0.0)
    f = 1.0 / table.period[(table.period > 5) & (table.period < 30)]
    as_solved = transfer(beam, f)
    np.testing.assert_allclose(transfer(beam.replace(rao_roll_zeta=r.zeta_total), f), as_solved,
                               rtol=1e-8, atol=1e-14)
    more = transfer(beam.replace(rao_roll_zeta=0.10), f)
    assert np.abs(more[0]).max() < np.abs(as_solved[0]).max()
    with pytest.raises(ValueError, match=r"ship\.rao_roll_zeta = 0\.01 is below"):
        beam.replace(rao_roll_zeta=0.01)
    with pytest.raises(ValueError, match=r"ship\.rao_roll_zeta = 0\.1 needs ship\.rao_hydro_file"):
        ShipResponse(model="table", rao_file=ship.rao_file, rao_mass=1e8, rao_gyradius=(1, 1, 1),
                     rao_roll_zeta=0.1)
    with pytest.raises(ValueError, match=r"ship\.rao_roll_zeta = 1\.5 is out of range"):
        beam.replace(rao_roll_zeta=1.5)
    with pytest.raises(ValueError, match=r"ship\.rao_external_damping\[3\]"):
        beam.replace(rao_external_damping=(0, 0, 0, -1, 0, 0))
    with pytest.raises(ValueError, match=r"ship\.rao_hydro_file = '/nonexistent\.1' does not exist"):
        beam.replace(rao_hydro_file="/nonexistent.1", rao_roll_zeta=0.1)


def test_the_scenario_reads_the_hydro_file_relative_to_itself(tmp_path):
    sc = Scenario.load(TANKER_SCENARIO)
    assert Path(sc.ship.rao_hydro_file).samefile(DATA / "tanker.1")
    sc.save(tmp_path / "t.toml")
    again = Scenario.load(tmp_path / "t.toml")
    assert again.ship == sc.ship and again.ship.rao_roll_zeta is None


def test_the_command_line_runs_a_damped_tanker_and_rejects_a_bad_ratio(tmp_path, capsys):
    from shipekf.cli import main

    text = TANKER_SCENARIO.read_text().replace("../data", str(DATA.parents[1]))
    good = tmp_path / "damped.toml"
    good.write_text(text.replace("# rao_roll_zeta = 0.10", "rao_roll_zeta = 0.10"))
    out = tmp_path / "run.csv"
    assert main(["simulate", "--scenario", str(good), "--duration", "5", "-o", str(out)]) == 0
    assert out.is_file()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("# rao_roll_zeta = 0.10", "rao_roll_zeta = 0.001"))
    capsys.readouterr()
    assert main(["simulate", "--scenario", str(bad), "--duration", "5", "-o", str(tmp_path / "x.csv")]) == 2
    err = capsys.readouterr().err
    assert "ship.rao_roll_zeta = 0.001 is below" in err and "Traceback" not in err
    assert not (tmp_path / "x.csv").exists()
