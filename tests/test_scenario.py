import dataclasses

import pytest

import shipekf
from shipekf import Scenario
from shipekf.study import noise_model


def test_paper_settings():
    s = Scenario.paper()
    assert s.fs == 50.0 and s.duration == 90.0 and s.n_samples == 4500
    assert s.sea.u10 == 13.8 and s.sea.gamma == 3.3
    assert s.ship.model == "eq38" and s.ship.amplitudes_deg == (8.0, 5.0, 2.0)
    assert s.sensor.accel_model == "gravity"
    assert s.ekf.lowpass_hz == 5.0 and s.ekf.lowpass_order == 4
    assert Scenario.paper().at_beaufort(6).sea == s.sea


def test_from_beaufort_wind_speed_and_rest_as_paper():
    s = Scenario.paper().at_beaufort(8)
    assert s.sea.u10 == 20.7
    p = Scenario.paper()
    assert dataclasses.replace(s, sea=p.sea, name="paper", ekf=p.ekf) == p
    assert s.ekf.replace(r_std=p.ekf.r_std) == p.ekf  # only R differs: derived for the rougher sea
    assert s.ekf.r_std[0] > p.ekf.r_std[0]


def test_r_follows_the_scenario_unless_set():
    p = Scenario.paper()
    assert p.r_is_derived
    # the rounded default in filters/config.py is the derived value of the paper scenario
    assert shipekf.EkfConfig().r_std[:2] == pytest.approx(noise_model.accel_angle_r_std(p), rel=2e-3)
    rough = p.replace(**{"sea.u10": 20.7})
    assert rough.ekf.r_std == noise_model.ekf_config_for(rough).r_std != p.ekf.r_std
    fixed = p.replace(**{"ekf.r_std": (0.01, 0.01, 0.02)}).replace(**{"sea.u10": 20.7})
    assert fixed.ekf.r_std == (0.01, 0.01, 0.02)


def test_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        Scenario.paper().fs = 100.0


def test_replace_top_and_nested():
    s = Scenario.paper().replace(fs=100.0, **{"sea.u10": 20.0}, ship__model="rao")
    assert s.fs == 100.0 and s.sea.u10 == 20.0 and s.ship.model == "rao"
    assert Scenario.paper().fs == 50.0


@pytest.mark.parametrize("changes, match", [
    ({"fs": 0.0}, "fs"), ({"fs": -5}, "fs"), ({"duration": 0}, "duration"),
    ({"duration": float("inf")}, "duration"), ({"sea.u10": -1}, r"sea\.u10"),
    ({"bogus": 1}, "bogus"), ({"sea.bogus": 1}, r"sea\.bogus"), ({"ekf.r_std": (1, 2)}, r"ekf\.r_std"),
    ({"cf.tau": 0.0}, r"cf\.tau"), ({"name": ""}, "name"), ({"fs": "fast"}, "fs"),
    ({"duration": 0.01}, "fewer than 2 samples"), ({"fs": 8.0}, r"ekf\.lowpass_hz = 5 must be below fs/2 = 4"),
])
def test_bad_values_raise_naming_the_field(changes, match):
    with pytest.raises(ValueError, match=match):
        Scenario.paper().replace(**changes)


def test_toml_round_trip(tmp_path):
    s = Scenario.paper().at_beaufort(3).replace(duration=30.0, **{"ship.model": "rao", "sensor.lever_arm": (1.0, 0.0, 5.0)})
    p = s.save(tmp_path / "s.toml")
    assert Scenario.load(p) == s
    assert list(tmp_path.iterdir()) == [p]  # no temporary file left behind


def test_partial_toml_fills_defaults(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text('duration = 30.0\n[sea]\nu10 = 20.7\n')
    s = Scenario.load(p)
    assert s.duration == 30.0 and s.sea.u10 == 20.7 and s.ship == Scenario.paper().ship


@pytest.mark.parametrize("text, match", [
    ("fs = -1\n", "fs"), ("[sea]\nu10 = 'x'\n", r"sea\.u10"), ("speed = 3\n", "speed"),
    ("[sea\n", "not valid TOML"), ("sea = 3\n", r"scenario\.sea must be a table"),
    ("[ship]\nwings = 2\n", r"ship\.wings"), ("", "is empty"), ("# only a comment\n", "is empty"),
])
def test_bad_toml(tmp_path, text, match):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    if match is None:
        assert Scenario.load(p) == Scenario.paper()
        return
    with pytest.raises(ValueError, match=match):
        Scenario.load(p)


def test_missing_file(tmp_path):
    with pytest.raises(ValueError, match="cannot read scenario file"):
        Scenario.load(tmp_path / "nope.toml")


def test_public_api_names():
    for name in ("Scenario", "ImuData", "simulate", "Simulation", "SeaState", "EkfConfig", "CfConfig"):
        assert hasattr(shipekf, name)


def test_derived_r_for_a_still_ship_and_a_perfect_sensor():
    still = Scenario.paper().replace(**{"ship.amplitudes_deg": (0.0, 0.0, 0.0)})
    assert all(r > 0 for r in still.ekf.r_std)
    perfect = still.replace(**{"sensor.accel_noise_density": 0.0})
    assert all(r > 0 for r in perfect.ekf.r_std)


def test_at_beaufort_changes_only_the_wind():
    from shipekf.sea.beaufort import BEAUFORT_U10

    base = shipekf.Scenario(sea=shipekf.SeaState(gamma=2.0, alpha=0.01), name="mine",
                            ship=shipekf.ShipResponse(model="rao"))
    s = base.at_beaufort(8)
    assert s.sea == shipekf.SeaState(u10=BEAUFORT_U10[8], gamma=2.0, alpha=0.01)
    assert s.ship == base.ship and s.sensor == base.sensor and s.fs == base.fs and s.duration == base.duration
    assert s.name == "mine-beaufort8" and s.at_beaufort(3).name == "mine-beaufort3"
    assert shipekf.Scenario.paper().at_beaufort(8).name == "beaufort8"
    assert s.ekf.r_std == noise_model.ekf_config_for(s).r_std != base.ekf.r_std   # derived R follows
    hand = base.replace(**{"ekf.r_std": (0.01, 0.02, 0.03)}).at_beaufort(8)
    assert hand.ekf.r_std == (0.01, 0.02, 0.03)                                   # a hand-set R stays


def test_at_beaufort_drops_an_explicit_dnv_height_and_period():
    dnv = shipekf.SeaState(form="dnv", hs=2.0, tp=9.0).at_beaufort(9)
    assert (dnv.form, dnv.hs, dnv.tp) == ("dnv", None, None)
    assert dnv.Hs > 2.0


@pytest.mark.parametrize("value, message", [(13, "out of range"), (-1, "out of range"), (6.0, "not an integer"),
                                            (True, "not an integer"), ("6", "not an integer")])
def test_one_beaufort_validator(value, message):
    from shipekf.sea.beaufort import check_beaufort

    with pytest.raises(ValueError, match=rf"beaufort = .* {message}; allowed: integers 0 to 12"):
        check_beaufort(value)
    assert check_beaufort(" 7 ", from_text=True) == 7
    with pytest.raises(ValueError, match="not an integer"):
        check_beaufort("7.5", from_text=True)


def test_beaufort_of_wind_inverts_at_beaufort():
    from shipekf.sea.beaufort import BEAUFORT_U10_LOW, beaufort_of_wind
    for n in range(13):
        assert beaufort_of_wind(Scenario.paper().at_beaufort(n).sea.u10) == n
        assert beaufort_of_wind(BEAUFORT_U10_LOW[n] + 0.01) == n
    for bad in (-0.1, float("nan")):
        with pytest.raises(ValueError, match="u10"):
            beaufort_of_wind(bad)
