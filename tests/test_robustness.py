"""Bad input, table-driven, for every public entry point: one-line ``ValueError``s, nothing written.

Each case calls one entry point with one bad value and must raise ``ValueError`` whose
message is a single line naming the bad field or value (the regex of the case), with the
working folder (where the input files are) left exactly as it was.  The command line is
covered by tests/test_cli.py; the cases it lacks are at the end (exit status 2, one stderr
line, nothing written).
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from shipekf import (
    CfConfig,
    EkfConfig,
    ImuData,
    Scenario,
    SeaState,
    SensorSpec,
    ShipResponse,
    run_complementary,
    run_ekf,
    simulate,
)
from shipekf.cli import main
from shipekf.filters import measurements
from shipekf.filters.batch import run_ekf_batch

N = 200
FS = 50.0

# Input files, written before the snapshot of the folder is taken.
FILES = {
    "empty.toml": "",
    "comments.toml": "# only a comment\n",
    "malformed.toml": "[sea\nu10 = 3\n",
    "binary.toml": b"\xff\xfe\x00\x01",
    "fs_word.toml": 'fs = "fast"\n',
    "fs_numeral.toml": 'fs = "50"\n',
    "duration_bool.toml": "duration = true\n",
    "name_int.toml": "name = 3\n",
    "sea_int.toml": "sea = 3\n",
    "section_unknown.toml": "[wind]\nu10 = 3.0\n",
    "u10_list.toml": "[sea]\nu10 = [1.0, 2.0]\n",
    "form_unknown.toml": '[sea]\nform = "pm"\n',
    "amplitudes_short.toml": "[ship]\namplitudes_deg = [1.0, 2.0]\n",
    "lever_string.toml": '[sensor]\nlever_arm = "123"\n',
    "order_numeral.toml": '[ekf]\nlowpass_order = "4"\n',
    "r_std_table.toml": "[ekf.r_std]\nroll = 1.0\n",
    "tau_negative.toml": "[cf]\ntau = -1.0\n",
}
class Ctx:
    """Paths and valid objects the cases use (``d``: the working folder)."""

    def __init__(self, d: Path):
        self.d = d
        t = np.arange(N) / FS
        self.t = t
        self.gyro = np.zeros((N, 3))
        self.accel = np.tile([0.0, 0.0, 9.80665], (N, 1))
        self.imu = ImuData(t, self.gyro, self.accel)
        self.sc = Scenario.paper()

    def p(self, name: str) -> Path:
        return self.d / name

    def with_row(self, a, row: int, value):
        a = np.array(a, dtype=float)
        a[row] = value
        return a


def _case(id_, call, pattern, marks=()):
    return pytest.param(call, pattern, id=id_, marks=marks)


CASES = [
    # ---------------------------------------------------------------- Scenario fields
    _case("Scenario.fs-word", lambda c: Scenario(fs="fast"), r"fs = 'fast'"),
    _case("Scenario.fs-numeral", lambda c: Scenario(fs="50"), r"fs = '50'"),
    _case("Scenario.fs-zero", lambda c: Scenario(fs=0), r"fs = 0"),
    _case("Scenario.fs-nan", lambda c: Scenario(fs=float("nan")), r"fs = nan"),
    _case("Scenario.fs-none", lambda c: Scenario(fs=None), r"fs = None"),
    _case("Scenario.duration-list", lambda c: Scenario(duration=[1.0]), r"duration = \[1\.0\]"),
    _case("Scenario.duration-too-long", lambda c: Scenario(duration=1e6), r"duration = 1000000"),
    _case("Scenario.too-few-samples", lambda c: Scenario(duration=0.01, fs=50), r"fewer than 2 samples"),
    _case("Scenario.sea-dict", lambda c: Scenario(sea={"u10": 3.0}), r"scenario\.sea must be a SeaState, got dict"),
    _case("Scenario.sea-none", lambda c: Scenario(sea=None), r"scenario\.sea .*NoneType"),
    _case("Scenario.ship-str", lambda c: Scenario(ship="eq38"), r"scenario\.ship .*str"),
    _case("Scenario.sensor-int", lambda c: Scenario(sensor=1), r"scenario\.sensor .*int"),
    _case("Scenario.ekf-cf", lambda c: Scenario(ekf=CfConfig()), r"scenario\.ekf .*CfConfig"),
    _case("Scenario.cf-ekf", lambda c: Scenario(cf=EkfConfig()), r"scenario\.cf .*EkfConfig"),
    _case("Scenario.name-int", lambda c: Scenario(name=3), r"name = 3"),
    _case("Scenario.name-empty", lambda c: Scenario(name=""), r"name = ''"),
    _case("Scenario.name-slash", lambda c: Scenario(name="a/b"), r"name = 'a/b'"),
    _case("Scenario.lowpass-above-nyquist", lambda c: Scenario(fs=8.0, ekf=EkfConfig()), r"ekf\.lowpass_hz"),
    _case("Scenario.from_beaufort-13", lambda c: Scenario.paper().at_beaufort(13), r"beaufort = 13"),
    _case("Scenario.from_beaufort-str", lambda c: Scenario.paper().at_beaufort("6"), r"beaufort = '6'"),
    _case("Scenario.from_beaufort-float", lambda c: Scenario.paper().at_beaufort(6.5), r"beaufort = 6\.5"),
    _case("Scenario.from_dict-list", lambda c: Scenario.from_dict([1, 2]), r"table of fields"),
    _case("Scenario.from_dict-unknown", lambda c: Scenario.from_dict({"speed": 3}), r"'speed'"),
    # ---------------------------------------------------------------- Scenario.replace
    _case("replace.unknown", lambda c: c.sc.replace(foo=1), r"'foo'"),
    _case("replace.unknown-nested", lambda c: c.sc.replace(**{"sea.foo": 1}), r"sea\.foo"),
    _case("replace.too-deep", lambda c: c.sc.replace(**{"sea.u10.x": 1}), r"sea\.u10\.x"),
    _case("replace.unknown-section", lambda c: c.sc.replace(**{"wind.u10": 1}), r"wind\.u10"),
    _case("replace.u10-word", lambda c: c.sc.replace(**{"sea.u10": "x"}), r"sea\.u10 = 'x'"),
    _case("replace.u10-dunder", lambda c: c.sc.replace(sea__u10=-1.0), r"sea\.u10 = -1"),
    _case("replace.sea-int", lambda c: c.sc.replace(sea=3), r"scenario\.sea .*int"),
    _case("replace.sea-dict", lambda c: c.sc.replace(sea={"u10": 3.0}), r"scenario\.sea .*dict"),
    _case("replace.fs-word", lambda c: c.sc.replace(fs="fast"), r"fs = 'fast'"),
    _case("replace.r_std-short", lambda c: c.sc.replace(**{"ekf.r_std": (0.1,)}), r"ekf\.r_std"),
    _case("replace.cf-lowpass", lambda c: c.sc.replace(**{"cf.lowpass_hz": 30.0}), r"cf\.lowpass_hz = 30"),
    _case("replace.fs-below-lowpass", lambda c: c.sc.replace(fs=8.0), r"lowpass_hz = 5 .*fs/2 = 4"),
    # ---------------------------------------------------------------- Scenario.load / save
    _case("load.missing", lambda c: Scenario.load(c.p("missing.toml")), r"cannot read scenario file .*missing\.toml"),
    _case("load.directory", lambda c: Scenario.load(c.p("folder")), r"cannot read scenario file .*folder"),
    _case("load.none", lambda c: Scenario.load(None), r"path = None"),
    _case("load.int", lambda c: Scenario.load(3), r"path = 3"),
    _case("load.empty-string", lambda c: Scenario.load(""), r"path = ''"),
    _case("load.empty", lambda c: Scenario.load(c.p("empty.toml")), r"empty\.toml"),
    _case("load.comments-only", lambda c: Scenario.load(c.p("comments.toml")), r"comments\.toml"),
    _case("load.malformed", lambda c: Scenario.load(c.p("malformed.toml")), r"malformed\.toml.* not valid TOML"),
    _case("load.binary", lambda c: Scenario.load(c.p("binary.toml")), r"binary\.toml.* not valid TOML"),
    _case("load.fs-word", lambda c: Scenario.load(c.p("fs_word.toml")), r"fs = 'fast'"),
    _case("load.fs-numeral", lambda c: Scenario.load(c.p("fs_numeral.toml")), r"fs = '50'"),
    _case("load.duration-bool", lambda c: Scenario.load(c.p("duration_bool.toml")), r"duration = True"),
    _case("load.name-int", lambda c: Scenario.load(c.p("name_int.toml")), r"name = 3"),
    _case("load.sea-int", lambda c: Scenario.load(c.p("sea_int.toml")), r"scenario\.sea must be a table"),
    _case("load.unknown-section", lambda c: Scenario.load(c.p("section_unknown.toml")), r"'wind'"),
    _case("load.u10-list", lambda c: Scenario.load(c.p("u10_list.toml")), r"sea\.u10 = \(1\.0, 2\.0\)"),
    _case("load.form-unknown", lambda c: Scenario.load(c.p("form_unknown.toml")), r"sea\.form = 'pm'"),
    _case("load.amplitudes-short", lambda c: Scenario.load(c.p("amplitudes_short.toml")), r"ship\.amplitudes_deg"),
    _case("load.lever-string", lambda c: Scenario.load(c.p("lever_string.toml")), r"sensor\.lever_arm = '123'"),
    _case("load.order-numeral", lambda c: Scenario.load(c.p("order_numeral.toml")), r"ekf\.lowpass_order = '4'"),
    _case("load.r_std-table", lambda c: Scenario.load(c.p("r_std_table.toml")), r"ekf\.r_std"),
    _case("load.tau-negative", lambda c: Scenario.load(c.p("tau_negative.toml")), r"cf\.tau = -1"),
    _case("save.missing-folder", lambda c: c.sc.save(c.p("nowhere") / "s.toml"), r"nowhere"),
    _case("save.onto-folder", lambda c: c.sc.save(c.p("folder")), r"folder"),
    _case("save.none", lambda c: c.sc.save(None), r"path = None"),
    # ---------------------------------------------------------------- section dataclasses
    _case("SeaState.u10-zero", lambda c: SeaState(u10=0.0), r"sea\.u10 = 0"),
    _case("SeaState.u10-word", lambda c: SeaState(u10="calm"), r"sea\.u10 = 'calm'"),
    _case("SeaState.gamma-nan", lambda c: SeaState(gamma=float("nan")), r"sea\.gamma = nan"),
    _case("SeaState.form", lambda c: SeaState(form="pm"), r"sea\.form = 'pm'"),
    _case("SeaState.form-list", lambda c: SeaState(form=["eq37"]), r"sea\.form = \['eq37'\]"),
    _case("SeaState.alpha", lambda c: SeaState(alpha=0.5), r"sea\.alpha = 0\.5"),
    _case("SeaState.hs", lambda c: SeaState(hs=-1.0), r"sea\.hs = -1"),
    _case("SeaState.tp", lambda c: SeaState(tp="long"), r"sea\.tp = 'long'"),
    _case("SeaState.from_beaufort", lambda c: SeaState().at_beaufort(-1), r"beaufort = -1"),
    _case("ShipResponse.model", lambda c: ShipResponse(model="rigid"), r"ship\.model = 'rigid'"),
    _case("ShipResponse.amplitudes-short", lambda c: ShipResponse(amplitudes_deg=(8.0, 5.0)), r"ship\.amplitudes_deg"),
    _case("ShipResponse.amplitudes-none", lambda c: ShipResponse(amplitudes_deg=None), r"ship\.amplitudes_deg = None"),
    _case("ShipResponse.amplitudes-string", lambda c: ShipResponse(amplitudes_deg="852"), r"ship\.amplitudes_deg = '852'"),
    _case("ShipResponse.amplitudes-dict", lambda c: ShipResponse(amplitudes_deg={"r": 1, "p": 2, "y": 3}),
          r"ship\.amplitudes_deg = \{"),
    _case("ShipResponse.amplitude-large", lambda c: ShipResponse(amplitudes_deg=(8.0, 5.0, 90.0)),
          r"ship\.amplitudes_deg\[2\] = 90"),
    _case("ShipResponse.speed", lambda c: ShipResponse(speed=-1.0), r"ship\.speed = -1"),
    _case("ShipResponse.heading", lambda c: ShipResponse(heading_deg=360.0), r"ship\.heading_deg = 360"),
    _case("ShipResponse.damping", lambda c: ShipResponse(roll_damping=0.0), r"ship\.roll_damping = 0"),
    _case("ShipResponse.period", lambda c: ShipResponse(pitch_period="7"), r"ship\.pitch_period = '7'"),
    _case("SensorSpec.noise", lambda c: SensorSpec(gyro_noise_density=-1e-3), r"sensor\.gyro_noise_density"),
    _case("SensorSpec.range", lambda c: SensorSpec(accel_range=0.0), r"sensor\.accel_range = 0"),
    _case("SensorSpec.accel_model", lambda c: SensorSpec(accel_model="full"), r"sensor\.accel_model = 'full'"),
    _case("SensorSpec.lever-long", lambda c: SensorSpec(lever_arm=(1, 2, 3, 4)), r"sensor\.lever_arm"),
    _case("SensorSpec.lever-string", lambda c: SensorSpec(lever_arm="123"), r"sensor\.lever_arm = '123'"),
    _case("EkfConfig.p0-zero", lambda c: EkfConfig(p0_std=(0.0,) * 6), r"ekf\.p0_std\[0\] = 0"),
    _case("EkfConfig.q-short", lambda c: EkfConfig(q_psd=(1e-6,)), r"ekf\.q_psd"),
    _case("EkfConfig.r-none", lambda c: EkfConfig(r_std=None), r"ekf\.r_std = None"),
    _case("EkfConfig.r-word", lambda c: EkfConfig(r_std=("a", "b", "c")), r"ekf\.r_std\[0\] = 'a'"),
    _case("EkfConfig.lowpass-negative", lambda c: EkfConfig(lowpass_hz=-1.0), r"ekf\.lowpass_hz = -1"),
    _case("EkfConfig.order-fraction", lambda c: EkfConfig(lowpass_order=2.5), r"ekf\.lowpass_order = 2\.5"),
    _case("EkfConfig.order-numeral", lambda c: EkfConfig(lowpass_order="4"), r"ekf\.lowpass_order = '4'"),
    _case("EkfConfig.yaw_source", lambda c: EkfConfig(yaw_source="compass"), r"ekf\.yaw_source = 'compass'"),
    _case("CfConfig.tau-zero", lambda c: CfConfig(tau=0.0), r"cf\.tau = 0"),
    _case("CfConfig.tau-word", lambda c: CfConfig(tau="slow"), r"cf\.tau = 'slow'"),
    _case("CfConfig.order", lambda c: CfConfig(lowpass_order=9), r"cf\.lowpass_order = 9"),
    # ---------------------------------------------------------------- ImuData
    _case("ImuData.t-2d", lambda c: ImuData(c.t.reshape(-1, 2), c.gyro, c.accel), r"ImuData\.t .*\(100, 2\)"),
    _case("ImuData.one-sample", lambda c: ImuData(c.t[:1], c.gyro[:1], c.accel[:1]), r"ImuData\.t .*\(1,\)"),
    _case("ImuData.no-samples", lambda c: ImuData([], np.zeros((0, 3)), np.zeros((0, 3))), r"ImuData\.t .*\(0,\)"),
    _case("ImuData.gyro-2-columns", lambda c: ImuData(c.t, c.gyro[:, :2], c.accel), r"ImuData\.gyro .*\(200, 2\)"),
    _case("ImuData.accel-short", lambda c: ImuData(c.t, c.gyro, c.accel[:-1]), r"ImuData\.accel .*\(199, 3\)"),
    _case("ImuData.gyro-transposed", lambda c: ImuData(c.t, c.gyro.T, c.accel), r"ImuData\.gyro .*\(3, 200\)"),
    _case("ImuData.mag-shape", lambda c: ImuData(c.t, c.gyro, c.accel, mag=np.zeros((N, 2))), r"ImuData\.mag"),
    _case("ImuData.gyro-nan", lambda c: ImuData(c.t, c.with_row(c.gyro, 7, np.nan), c.accel),
          r"ImuData\.gyro .*sample 7"),
    _case("ImuData.accel-inf", lambda c: ImuData(c.t, c.gyro, c.with_row(c.accel, 9, np.inf)),
          r"ImuData\.accel .*sample 9"),
    _case("ImuData.mag-nan", lambda c: ImuData(c.t, c.gyro, c.accel, mag=c.with_row(np.ones((N, 3)), 4, np.nan)),
          r"ImuData\.mag .*sample 4"),
    _case("ImuData.t-nan", lambda c: ImuData(c.with_row(c.t, 3, np.nan), c.gyro, c.accel), r"ImuData\.t .*sample 3"),
    _case("ImuData.t-duplicate", lambda c: ImuData(c.with_row(c.t, 5, c.t[4]), c.gyro, c.accel),
          r"ImuData\.t must increase strictly; t\[5\] = 0\.08 <= t\[4\] = 0\.08"),
    _case("ImuData.t-decreasing", lambda c: ImuData(c.t[::-1], c.gyro, c.accel), r"ImuData\.t must increase"),
    _case("ImuData.t-backstep", lambda c: ImuData(c.with_row(c.t, 10, 0.1), c.gyro, c.accel), r"t\[10\] = 0\.1 <= t\[9\]"),
    _case("ImuData.t-words", lambda c: ImuData(["0"] * N, c.gyro, c.accel), r"ImuData\.t"),
    _case("ImuData.t-complex", lambda c: ImuData(c.t + 1j, c.gyro, c.accel), r"ImuData\.t .*complex"),
    _case("ImuData.t-ragged", lambda c: ImuData([[0.0, 0.1], [0.2]], c.gyro, c.accel), r"ImuData\.t"),
    _case("ImuData.gyro-none", lambda c: ImuData(c.t, None, c.accel), r"ImuData\.gyro .*NoneType"),
    _case("ImuData.gyro-string", lambda c: ImuData(c.t, "gyro.csv", c.accel), r"ImuData\.gyro .*str"),
    _case("ImuData.accel-objects", lambda c: ImuData(c.t, c.gyro, [[0, 0, "g"]] * N), r"ImuData\.accel"),
    # ---------------------------------------------------------------- simulate
    _case("simulate.seed-negative", lambda c: simulate(c.sc, -1), r"seed = -1"),
    _case("simulate.seed-float", lambda c: simulate(c.sc, 1.5), r"seed = 1\.5"),
    _case("simulate.seed-string", lambda c: simulate(c.sc, "1"), r"seed = '1'"),
    _case("simulate.seed-bool", lambda c: simulate(c.sc, True), r"seed = True"),
    _case("simulate.seed-none", lambda c: simulate(c.sc, None), r"seed = None"),
    _case("simulate.scenario-dict", lambda c: simulate(c.sc.to_dict(), 0), r"scenario .*dict"),
    _case("simulate.scenario-path", lambda c: simulate("paper.toml", 0), r"scenario .*str"),
    _case("simulate.scenario-none", lambda c: simulate(None, 0), r"scenario .*NoneType"),
    # ---------------------------------------------------------------- estimators
    _case("run_ekf.imu-none", lambda c: run_ekf(None), r"imu must be an ImuData, got NoneType"),
    _case("run_ekf.imu-array", lambda c: run_ekf(np.zeros((N, 6))), r"imu .*ndarray"),
    _case("run_ekf.config-str", lambda c: run_ekf(c.imu, "paper"), r"config must be an EkfConfig, got str"),
    _case("run_ekf.config-cf", lambda c: run_ekf(c.imu, CfConfig()), r"config .*CfConfig"),
    _case("run_ekf.jacobian", lambda c: run_ekf(c.imu, jacobian="corrected"), r"jacobian .*str"),
    _case("run_ekf.name", lambda c: run_ekf(c.imu, name=3), r"name = 3"),
    _case("run_ekf.lowpass-above-nyquist", lambda c: run_ekf(c.imu, EkfConfig(lowpass_hz=30.0)), r"cutoff_hz = 30"),
    _case("run_complementary.imu-none", lambda c: run_complementary(None), r"imu .*NoneType"),
    _case("run_complementary.imu-sim", lambda c: run_complementary(c.sc), r"imu .*Scenario"),
    _case("run_complementary.config-str", lambda c: run_complementary(c.imu, "tau=1"), r"config must be a CfConfig, got str"),
    _case("run_complementary.config-ekf", lambda c: run_complementary(c.imu, EkfConfig()), r"config .*EkfConfig"),
    _case("run_complementary.name", lambda c: run_complementary(c.imu, name=None), r"name = None"),
    _case("run_complementary.lowpass-above-nyquist",
          lambda c: run_complementary(c.imu, CfConfig(lowpass_hz=30.0)), r"cutoff_hz = 30"),
    _case("run_ekf_batch.empty", lambda c: run_ekf_batch([]), r"imus must be a non-empty sequence"),
    _case("run_ekf_batch.arrays", lambda c: run_ekf_batch([np.zeros((N, 6))]), r"imus .*ImuData"),
    _case("run_ekf_batch.mixed", lambda c: run_ekf_batch([c.imu, None]), r"imus .*ImuData"),
    _case("run_ekf_batch.none", lambda c: run_ekf_batch(None), r"imus"),
    _case("run_ekf_batch.int", lambda c: run_ekf_batch(3), r"imus"),
    _case("run_ekf_batch.single-imu", lambda c: run_ekf_batch(c.imu), r"imus"),
    _case("run_ekf_batch.unequal", lambda c: run_ekf_batch([c.imu, c.imu.slice(0, 100)]), r"lengths are \[100, 200\]"),
    _case("run_ekf_batch.store-word", lambda c: run_ekf_batch([c.imu], store="all"), r"store = 'all'"),
    _case("run_ekf_batch.store-none", lambda c: run_ekf_batch([c.imu], store=None), r"store = None"),
    _case("run_ekf_batch.store-list", lambda c: run_ekf_batch([c.imu], store=["full"]), r"store = \['full'\]"),
    _case("run_ekf_batch.config-str", lambda c: run_ekf_batch([c.imu], config="paper"), r"config .*str"),
    _case("run_ekf_batch.config-cf", lambda c: run_ekf_batch([c.imu], config=CfConfig()), r"config .*CfConfig"),
    _case("run_ekf_batch.lowpass-above-nyquist",
          lambda c: run_ekf_batch([c.imu], config=EkfConfig(lowpass_hz=30.0)), r"cutoff_hz = 30"),
    # ---------------------------------------------------------------- measurements
    _case("lowpass.fs-zero", lambda c: measurements.lowpass(c.accel, 0.0, 5.0), r"fs = 0"),
    _case("lowpass.fs-word", lambda c: measurements.lowpass(c.accel, "50", 5.0), r"fs = '50'"),
    _case("lowpass.cutoff-nyquist", lambda c: measurements.lowpass(c.accel, FS, 25.0), r"cutoff_hz = 25"),
    _case("lowpass.cutoff-negative", lambda c: measurements.lowpass(c.accel, FS, -1.0), r"cutoff_hz = -1"),
    _case("lowpass.order-zero", lambda c: measurements.lowpass(c.accel, FS, 5.0, 0), r"order = 0"),
    _case("lowpass.order-fraction", lambda c: measurements.lowpass(c.accel, FS, 5.0, 2.5), r"order = 2\.5"),
    _case("lowpass.order-large", lambda c: measurements.lowpass(c.accel, FS, 5.0, 9), r"order = 9"),
    _case("lowpass.x-empty", lambda c: measurements.lowpass(np.zeros(0), FS, 5.0), r"x has shape \(0,\)"),
    _case("lowpass.x-scalar", lambda c: measurements.lowpass(1.0, FS, 5.0), r"x has shape \(\)"),
    _case("lowpass.x-none", lambda c: measurements.lowpass(None, FS, 5.0), r"x .*NoneType"),
    _case("lowpass.x-string", lambda c: measurements.lowpass("signal", FS, 5.0), r"x .*str"),
    _case("lowpass.x-nan", lambda c: measurements.lowpass(c.with_row(c.accel, 3, np.nan), FS, 5.0),
          r"x has a non-finite value at index \(3, 0\)"),
    _case("lowpass.x-inf-unfiltered", lambda c: measurements.lowpass([0.0, np.inf], FS, 0.0),
          r"x has a non-finite value at index \(1,\)"),
    _case("accel_angles.shape", lambda c: measurements.accel_angles(c.accel[:, :2]), r"accel has shape \(200, 2\)"),
    _case("accel_angles.1d", lambda c: measurements.accel_angles(c.accel[0]), r"accel has shape \(3,\)"),
    _case("accel_angles.none", lambda c: measurements.accel_angles(None), r"accel .*NoneType"),
    _case("accel_angles.string", lambda c: measurements.accel_angles("accel.csv"), r"accel .*str"),
    _case("accel_angles.nan", lambda c: measurements.accel_angles(c.with_row(c.accel, 5, np.nan)),
          r"accel has a non-finite value at index \(5, 0\)"),
    _case("accel_angles.cutoff-without-fs", lambda c: measurements.accel_angles(c.accel, cutoff_hz=5.0),
          r"cutoff_hz = 5\.0 needs fs"),
    _case("accel_angles.fs-word", lambda c: measurements.accel_angles(c.accel, "fast", 5.0), r"fs = 'fast'"),
    _case("accel_angles.cutoff-word", lambda c: measurements.accel_angles(c.accel, FS, "low"), r"cutoff_hz = 'low'"),
    _case("accel_angles.cutoff-high", lambda c: measurements.accel_angles(c.accel, FS, 30.0), r"cutoff_hz = 30"),
    _case("accel_angles.order", lambda c: measurements.accel_angles(c.accel, FS, 5.0, 0), r"order = 0"),
]


def _snapshot(folder: Path) -> list:
    return sorted((str(p.relative_to(folder)), p.is_dir(), None if p.is_dir() else p.stat().st_size,
                   p.stat().st_mtime_ns) for p in folder.rglob("*"))


@pytest.fixture
def workdir(tmp_path, monkeypatch) -> Path:
    d = tmp_path / "work"
    d.mkdir()
    for name, text in FILES.items():
        (d / name).write_bytes(text if isinstance(text, bytes) else text.encode("utf-8"))
    (d / "folder").mkdir()
    monkeypatch.chdir(d)
    return d


@pytest.mark.parametrize("call, pattern", CASES)
def test_bad_input_raises_one_line_value_error(workdir, call, pattern):
    ctx = Ctx(workdir)
    before = _snapshot(workdir)
    with pytest.raises(ValueError) as info:
        call(ctx)
    message = str(info.value)
    assert message and "\n" not in message, f"not one line: {message!r}"
    assert re.search(pattern, message), f"{message!r} does not match {pattern!r}"
    assert _snapshot(workdir) == before, "the call wrote to the folder"


def test_every_case_has_a_unique_id():
    ids = [p.id for p in CASES]
    assert len(ids) == len(set(ids))


# -------------------------------------------------------------------- command line
CLI_CASES = [
    pytest.param(["simulate", "--scenario", "fs_word.toml"], r"fs = 'fast'", id="scenario-fs-word"),
    pytest.param(["simulate", "--scenario", "fs_numeral.toml"], r"fs = '50'", id="scenario-fs-numeral"),
    pytest.param(["simulate", "--scenario", "sea_int.toml"], r"scenario\.sea must be a table", id="scenario-sea-int"),
    pytest.param(["simulate", "--scenario", "section_unknown.toml"], r"'wind'", id="scenario-unknown-section"),
    pytest.param(["simulate", "--scenario", "lever_string.toml"], r"sensor\.lever_arm = '123'",
                 id="scenario-lever-string"),
    pytest.param(["simulate", "--scenario", "binary.toml"], r"binary\.toml.* not valid TOML", id="scenario-binary"),
    pytest.param(["simulate", "--scenario", "folder"], r"cannot read scenario file 'folder'", id="scenario-folder"),
    pytest.param(["simulate", "--scenario", "empty.toml"], r"empty\.toml", id="scenario-empty",
                 ),
    pytest.param(["simulate", "--scenario", ""], r"''", id="scenario-empty-path"),
    pytest.param(["sweep", "--scenario", "fs_word.toml", "--seeds", "1", "--quiet"], r"fs = 'fast'",
                 id="sweep-scenario-fs-word"),
    pytest.param(["simulate", "--duration", "5", "-o", "folder"], r"output 'folder' is a folder", id="output-is-a-folder"),
    pytest.param(["simulate", "--scenario", "fs_word.toml", "--duration", "5"], r"fs = 'fast'",
                 id="scenario-bad-despite-override"),
]


@pytest.mark.parametrize("args, pattern", CLI_CASES)
def test_cli_bad_input_exits_2_with_one_line(workdir, capsys, args, pattern):
    if args[0] == "simulate" and "-o" not in args:
        args = args + ["-o", "out.csv"]
    before = _snapshot(workdir)
    code = main(args)
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert code == 2, f"exit status {code}; stderr {err!r}"
    assert len(lines) == 1 and lines[0].startswith("shipekf: error: "), err
    assert re.search(pattern, lines[0]), f"{lines[0]!r} does not match {pattern!r}"
    assert _snapshot(workdir) == before, "the command wrote to the folder"
