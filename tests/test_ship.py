import numpy as np
import pytest

from shipekf.sea import ship as shipmod
from shipekf.sea import waves
from shipekf.sea.ship import ShipResponse
from shipekf.sea.waves import SeaState


def _sig_amp_deg(ship, sea):
    f = np.linspace(sea.fp * 0.05, sea.fp * 40, 40001)
    H = shipmod.transfer(ship, f)[:3]
    return np.degrees(2 * np.sqrt(np.trapezoid(np.abs(H) ** 2 * waves.spectrum(sea, f), f, axis=-1)))


@pytest.mark.parametrize("model", ["eq38", "rao"])
def test_gains_calibrated_on_paper_sea(model):
    ship = ShipResponse(model=model)
    np.testing.assert_allclose(_sig_amp_deg(ship, SeaState()), [8.0, 5.0, 2.0], rtol=1e-3)


@pytest.mark.parametrize("model", ["eq38", "rao"])
def test_gains_fixed_so_rougher_sea_moves_ship_more(model):
    ship = ShipResponse(model=model)
    calm = _sig_amp_deg(ship, SeaState().at_beaufort(4))
    rough = _sig_amp_deg(ship, SeaState().at_beaufort(8))
    assert np.all(rough > calm)
    assert np.all(rough > np.array([8.0, 5.0, 2.0]))


def test_eq38_gain_is_amplitude_over_half_hs():
    k = shipmod.angle_gains(ShipResponse())
    np.testing.assert_allclose(k, np.radians([8.0, 5.0, 2.0]) / (SeaState().Hs / 2), rtol=1e-3)


def test_rao_limits():
    ship = ShipResponse(model="rao", heading_deg=90.0)
    f = np.array([1e-4, 1.0 / ship.roll_period, 2.0])
    H = shipmod.unit_transfer(ship, f)
    # heave follows the surface at low frequency; roll resonates at its natural period
    assert abs(H[5, 0]) == pytest.approx(1.0, abs=1e-6)
    k = (2 * np.pi * f[1]) ** 2 / 9.80665
    assert abs(H[0, 1]) == pytest.approx(k * np.exp(-k * ship.draught) / (2 * ship.roll_damping), rel=1e-9)
    assert abs(H[0, 2]) < abs(H[0, 1])
    # beam seas: no pitch, no surge
    assert abs(H[1]).max() < 1e-12 and abs(H[3]).max() < 1e-12


def test_encounter_frequency():
    f = np.array([0.1])
    assert shipmod.encounter_frequency(f, 0.0, 180.0)[0] == pytest.approx(0.1)
    w = 2 * np.pi * 0.1
    head = shipmod.encounter_frequency(f, 5.0, 180.0)[0]
    assert head == pytest.approx((w + w**2 * 5.0 / 9.80665) / (2 * np.pi))
    assert shipmod.encounter_frequency(f, 5.0, 0.0)[0] < 0.1


@pytest.mark.parametrize("kw, field", [
    ({"model": "strip"}, "ship.model"), ({"amplitudes_deg": (8, 5)}, "ship.amplitudes_deg"),
    ({"amplitudes_deg": (8, 5, -1)}, r"ship.amplitudes_deg\[2\]"), ({"speed": -1}, "ship.speed"),
    ({"heading_deg": 360}, "ship.heading_deg"), ({"roll_period": 0.5}, "ship.roll_period"),
    ({"roll_damping": 0.0}, "ship.roll_damping"),
])
def test_bad_ship_values(kw, field):
    with pytest.raises(ValueError, match=field):
        ShipResponse(**kw)


def test_surface_follower_feels_no_tilt():
    """A hull that follows the surface (long waves, no Smith factor, unit gains) feels the
    specific force normal to the surface, so its accelerometer tilt is zero to first order:
    f_x = a_x - g theta = 0 and f_y = a_y + g phi = 0.  This checks the RAO phases."""
    for beta in (0.0, 30.0, 90.0, 135.0, 200.0):
        ship = ShipResponse(model="rao", heading_deg=beta, draught=0.0)
        f = np.array([1e-5])  # far below every natural frequency: D ~ 1
        H = shipmod.unit_transfer(ship, f)[:, 0]
        w2 = (2 * np.pi * f[0]) ** 2
        g = 9.80665
        scale = w2 * max(abs(H[3]), abs(H[4]))
        assert abs(-w2 * H[3] - g * H[1]) < 1e-3 * scale
        assert abs(-w2 * H[4] + g * H[0]) < 1e-3 * scale
        assert abs(H[5]) == pytest.approx(1.0, abs=1e-4)
