"""Malformed input to ``lenssim sensor ptc|analyze|flat|show|list``: missing or binary sensor
files, bad curve files (named with the sensor file), values that cannot simulate finitely, and
bad flags. Exit 2, one line naming the file and key or the flag, nothing written."""

import json

import pytest
from cmd_helpers import BINARY, SENSOR, assert_refused, case, replaced


def sensor(old, new):
    return {"sensor.toml": replaced(SENSOR, old, new)}


P = "sensor ptc p/sensor.toml -o out"
F = "sensor flat p/sensor.toml -o out --size 8x8"
CASES = [
    case("no-subcommand", "sensor", "lenssim sensor", "SUBCOMMAND"),
    case("unknown-subcommand", "sensor bogus", "lenssim sensor", "bogus"),
    case("list-extra-argument", "sensor list extra", "extra"),
    # show: the sensor file itself
    case("show-missing-file", "sensor show p/none.toml", "none.toml", "not found"),
    case("show-binary-file", "sensor show p/binary.toml", "binary.toml", "UTF-8"),
    case(
        "show-malformed-toml",
        "sensor show p/sensor.toml",
        "sensor.toml",
        "TOML",
        files={"sensor.toml": SENSOR + "gain = [\n"},
    ),
    case(
        "show-unknown-key",
        "sensor show p/sensor.toml",
        "sensor.toml",
        "sensor.gain",
        files={"sensor.toml": SENSOR + "gain = 1\n"},
    ),
    case(
        "show-qe-binary",
        "sensor show p/sensor.toml",
        "sensor.toml",
        "sensor.qe_curve",
        "qe.bin",
        files=sensor('"qe.csv"', '"qe.bin"'),
    ),
    case(
        "show-qe-missing",
        "sensor show p/sensor.toml",
        "sensor.toml",
        "sensor.qe_curve",
        "nothere.csv",
        files=sensor('"qe.csv"', '"nothere.csv"'),
    ),
    case(
        "show-qe-not-increasing",
        "sensor show p/sensor.toml",
        "sensor.toml",
        "sensor.qe_curve",
        "qe.csv",
        files={"qe.csv": "500,0.5\n400,0.5\n"},
    ),
    case(
        "show-qe-above-one",
        "sensor show p/sensor.toml",
        "sensor.toml",
        "sensor.qe_curve",
        "qe.csv",
        files={"qe.csv": "400,0.5\n500,1.5\n"},
    ),
    case(
        "show-qe-nul-bytes",
        "sensor show p/sensor.toml",
        "sensor.toml",
        "sensor.qe_curve",
        "qe.csv",
        files={"qe.csv": b"400,0.5\n\x00\x00\n500,0.5\n"},
    ),
    case(
        "show-full-well-1e300",
        "sensor show p/sensor.toml",
        "sensor.toml",
        "sensor.full_well_e",
        files=sensor("full_well_e = 20000.0", "full_well_e = 1e300"),
    ),
    case(
        "show-gain-1e300",
        "sensor show p/sensor.toml",
        "sensor.toml",
        "sensor.gain_dn_per_e",
        files=sensor("gain_dn_per_e = 0.2", "gain_dn_per_e = 1e300"),
    ),
    case(
        "show-read-noise-1e300",
        "sensor show p/sensor.toml",
        "sensor.toml",
        "sensor.read_noise_e",
        files=sensor("read_noise_e = 3.0", "read_noise_e = 1e300"),
    ),
    case(
        "show-dark-current-1e300",
        "sensor show p/sensor.toml",
        "sensor.toml",
        "sensor.dark_current_e_per_s",
        files={"sensor.toml": SENSOR + "dark_current_e_per_s = 1e300\n"},
    ),
    case(
        "show-exposure-1e300",
        "sensor show p/sensor.toml",
        "sensor.toml",
        "sensor.exposure_ms",
        files={"sensor.toml": SENSOR + "exposure_ms = 1e300\n"},
    ),
    case(
        "show-pitch-1e300",
        "sensor show p/sensor.toml",
        "sensor.toml",
        "sensor.pixel_pitch_um",
        files=sensor("pixel_pitch_um = 5.0", "pixel_pitch_um = 1e300"),
    ),
    case(
        "show-temperature-doubling-overflow",
        "sensor show p/sensor.toml",
        "sensor.toml",
        "sensor.temperature_c",
        files={"sensor.toml": SENSOR + "dark_current_e_per_s = 1.0\ndark_doubling_c = 1e-300\ntemperature_c = 60.0\n"},
    ),
    case(
        "show-included-file-binary",
        "sensor show p/outer.toml",
        "outer.toml",
        "sensor.file",
        "binary.toml",
        files={"outer.toml": 'file = "binary.toml"\n'},
    ),
    case(
        "show-preset-unknown",
        "sensor show p/outer.toml",
        "outer.toml",
        "sensor.preset",
        files={"outer.toml": 'preset = "nikon_d5101"\n'},
    ),
    # ptc
    case(
        "ptc-default-output-name-not-a-stem",
        "sensor ptc p/sensor.toml",
        "sensor.toml",
        "sensor.name",
        "renders/<name>_ptc",
        files=sensor('name = "test"', 'name = "my sensor"'),
    ),
    case("ptc-missing-file", "sensor ptc p/none.toml -o out", "none.toml"),
    case("ptc-levels-two", P + " --levels 2", "--levels"),
    case("ptc-levels-huge", P + " --levels 1000000", "--levels"),
    case("ptc-size-1x1", P + " --size 1x1", "--size"),
    case("ptc-size-not-wxh", P + " --size big", "--size"),
    case("ptc-size-huge", P + " --size 100000x2", "--size"),
    case("ptc-wavelength-negative", P + " --wavelength-nm -1", "--wavelength-nm"),
    case("ptc-wavelength-inf", P + " --wavelength-nm inf", "--wavelength-nm"),
    case("ptc-wavelength-no-qe", P + " --wavelength-nm 2000", "--wavelength-nm", "no QE"),
    case("ptc-max-exposure-zero", P + " --max-exposure-ms 0", "--max-exposure-ms"),
    case("ptc-max-exposure-huge", P + " --max-exposure-ms 1e300", "--max-exposure-ms"),
    case("ptc-spatial-frames-one", P + " --spatial-frames 1", "--spatial-frames"),
    case("ptc-seed-negative", P + " --seed -1", "--seed"),
    case("ptc-format-choice", P + " --format jpg", "--format"),
    case(
        "ptc-bad-sensor-value",
        P,
        "sensor.toml",
        "sensor.full_well_e",
        files=sensor("full_well_e = 20000.0", "full_well_e = -1.0"),
    ),
    # flat
    case(
        "flat-default-output-name-not-a-stem",
        "sensor flat p/sensor.toml",
        "sensor.toml",
        "sensor.name",
        "renders/<name>_flat",
        files=sensor('name = "test"', 'name = "../up"'),
    ),
    case("flat-radiance-nan", F + " --radiance-w-m2-sr nan", "--radiance-w-m2-sr"),
    case("flat-radiance-negative", F + " --radiance-w-m2-sr -1", "--radiance-w-m2-sr"),
    case("flat-radiance-huge", F + " --radiance-w-m2-sr 1e300", "--radiance-w-m2-sr"),
    case("flat-old-radiance-flag", F + " --radiance 1", "unrecognized arguments: --radiance 1"),
    case("flat-f-number-zero", F + " --f-number 0", "--f-number"),
    case("flat-f-number-huge", F + " --f-number 1e300", "--f-number"),
    case("flat-exposure-inf", F + " --exposure-ms inf", "--exposure-ms"),
    case("flat-size-1x1", "sensor flat p/sensor.toml -o out --size 1x1", "--size"),
    case("flat-seed-negative", F + " --seed -3", "--seed"),
    case(
        "flat-gain-1e300",
        F,
        "sensor.toml",
        "sensor.gain_dn_per_e",
        files=sensor("gain_dn_per_e = 0.2", "gain_dn_per_e = 1e300"),
    ),
    # analyze
    case("analyze-missing-folder", "sensor analyze p/nodir", "nodir", "ptc.json"),
    case("analyze-no-index", "sensor analyze p", "ptc.json"),
    case("analyze-index-binary", "sensor analyze p/ptc", "ptc.json", files={"ptc/ptc.json": BINARY}),
    case("analyze-index-not-json", "sensor analyze p/ptc", "ptc.json", files={"ptc/ptc.json": "{levels: 3"}),
    case(
        "analyze-index-no-levels",
        "sensor analyze p/ptc",
        "ptc.json",
        "levels",
        files={"ptc/ptc.json": json.dumps({"width": 8, "height": 8})},
    ),
    case("analyze-channel-choice", "sensor analyze p/ptc --channel X", "--channel"),
    case("analyze-old-json-flag", "sensor analyze p/ptc --json r.json", "unrecognized arguments: --json"),
]


@pytest.mark.parametrize("c", CASES, ids=str)
def test_sensor_refuses(tmp_path, capsys, monkeypatch, c):
    assert_refused(tmp_path, capsys, monkeypatch, c)
