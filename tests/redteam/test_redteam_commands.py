"""Red-team corpus, command lines: every command's flags given bad, empty, huge, non-finite,
repeated or conflicting values, ``--set`` expressions, and the input path itself (missing, a
folder, a device, a fifo, an undecodable name). Each must be refused: exit 2 (1 where the
system refused an output), one stderr line naming the flag or the file, nothing written."""

from __future__ import annotations

import os

from rt_helpers import Case, cam, check_case, params, scene, write

R = ["render", "{P}/scene.toml", "-o", "{O}"]
B = ["batch", "{P}/sweep.toml", "-o", "{O}"]
CAL = ["calib", "make", "{P}/calib.toml", "-o", "{O}"]
DOF = ["dof", "{P}/scene.toml", "-o", "{O}", "--f-number", "2.8"]
DOLLY = ["dolly", "{P}/scene.toml", "-o", "{O}"]
PTC = ["sensor", "ptc", "{P}/sensor.toml", "-o", "{O}"]
FLAT = ["sensor", "flat", "{P}/sensor.toml", "-o", "{O}"]
TABLE = ["dof", "--table", "--focal-length-mm", "50"]
LONG = "x" * 5000


def fifo(rel):
    return lambda p, r: os.mkfifo(p / rel)


def folder(rel):
    return lambda p, r: (p / rel).mkdir()


CASES = [
    # -- the command line itself ------------------------------------------------------------------
    Case("cli-empty-command", [""], "lenssim"),
    Case("cli-unknown-flag", ["--frobnicate"], "COMMAND"),
    Case("render-extra-argument", [*R, "other.toml"], "other.toml"),
    # -- render: the scene path ------------------------------------------------------------------
    Case("render-scene-folder", ["render", "{P}", "-o", "{O}"], "{P}"),
    Case("render-scene-empty-path", ["render", "", "-o", "{O}"], "folder"),
    Case("render-scene-long-name", ["render", "{P}/" + LONG + ".toml", "-o", "{O}"], "toml"),
    Case("render-scene-undecodable-name", ["render", "{P}/\udcff\udcfe.toml", "-o", "{O}"], ".toml"),
    Case(
        "render-scene-fifo",
        ["render", "{P}/pipe.toml", "-o", "{O}"],
        "{P}/pipe.toml",
        fifo("pipe.toml"),
        process=True,
        timeout=30,
    ),
    Case("render-scene-dev-null", ["render", "/dev/null", "-o", "{O}"], "/dev/null"),
    Case(
        "render-scene-dev-zero-link",
        ["render", "{P}/zero.toml", "-o", "{O}"],
        "{P}/zero.toml",
        lambda p, r: (p / "zero.toml").symlink_to("/dev/zero"),
        process=True,
        timeout=30,
    ),
    Case(
        "render-scene-50mb",
        ["render", "{P}/big.toml", "-o", "{O}"],
        "{P}/big.toml",
        write("big.toml", ("#" * 1023 + "\n") * (50 * 1024)),
        process=True,
        timeout=60,
    ),
    # -- render: flags -----------------------------------------------------------------------------
    Case("render-spp-negative", [*R, "--spp", "-5"], "--spp"),
    Case("render-spp-huge", [*R, "--spp", "9" * 30], "--spp"),
    Case("render-spp-empty", [*R, "--spp", ""], "--spp"),
    Case("render-spp-nan", [*R, "--spp", "nan"], "--spp"),
    Case("render-seed-fraction", [*R, "--seed", "1.5"], "--seed"),
    Case("render-seed-huge", [*R, "--seed", str(2**64)], "--seed"),
    Case("render-variant-empty", [*R, "--variant", ""], "render.variant"),
    Case("render-variant-unknown", [*R, "--variant", "evil_rgb"], "evil_rgb"),
    Case("render-variant-path", [*R, "--variant", "/tmp/evil"], "/tmp/evil"),
    Case("render-output-empty", ["render", "{P}/scene.toml", "-o", ""], "-o"),
    Case("render-output-is-file", ["render", "{P}/scene.toml", "-o", "{P}/scene.toml"], "{P}/scene.toml"),
    Case("render-output-dev-null", ["render", "{P}/scene.toml", "-o", "/dev/null"], "/dev/null"),
    Case(
        "render-output-under-file", ["render", "{P}/scene.toml", "-o", "{P}/scene.toml/out"], "{P}/scene.toml", code=1
    ),
    Case("render-output-name-too-long", ["render", "{P}/scene.toml", "-o", "{C}/" + "o" * 300], "o" * 300, code=1),
    Case(
        "render-output-in-proc",
        ["render", "{P}/scene.toml", "-o", "/proc/lenssim-redteam"],
        "/proc/lenssim-redteam",
        code=1,
    ),
    Case("render-output-fifo", ["render", "{P}/scene.toml", "-o", "{P}/pipe"], "{P}/pipe", fifo("pipe")),
    # -- render: --set -----------------------------------------------------------------------------
    Case("set-empty", [*R, "--set", ""], "--set"),
    Case("set-dots-only", [*R, "--set", "...=1"], "--set"),
    Case("set-inf", [*R, "--set", "camera.fx_px=inf"], "camera.fx_px"),
    Case("set-overflow", [*R, "--set", "render.spp=1e400"], "render.spp"),
    Case(
        "set-python-expression",
        [*R, "--set", "camera.position=__import__('os').system('touch pwned')"],
        "camera.position",
    ),
    Case("set-dunder-key", [*R, "--set", "__class__=1"], "__class__"),
    Case("set-dunder-nested", [*R, "--set", "camera.__dict__=1"], "camera.__dict__"),
    Case("set-object-index-word", [*R, "--set", "objects.first.radius=1.0"], "objects.first"),
    Case("set-object-negative-index", [*R, "--set", "objects.-1.radius=1.0"], "objects.-1"),
    Case("set-object-huge-index", [*R, "--set", "objects.99999999999999999999.radius=1.0"], "objects.9999"),
    Case("set-name-escape", [*R, "--set", "name=../../x"], "name"),
    Case("set-lens-unknown", [*R, "--set", "lens.distortion.k9=0.1"], "lens.distortion.k9"),
    Case("set-sensor-unknown", [*R, "--set", "sensor.preset=nope"], "sensor.preset"),
    Case("set-deep-list", [*R, "--set", "lens.distortion.k1=" + "[" * 3000 + "]" * 3000], "lens.distortion.k1"),
    Case("set-newline-key", [*R, "--set", "camera.f\nx_px=1"], "camera.f\\nx_px"),
    Case("set-resolution-zero", [*R, "--set", "camera.resolution=0,0"], "camera.resolution"),
    Case("set-spp-via-flag-and-set", [*R, "--set", "render.spp=0", "--spp", "0"], "--spp"),
    # -- doctor --------------------------------------------------------------------------------------
    Case("doctor-extra-argument", ["doctor", "now"], "now"),
    Case("doctor-variant-empty", ["doctor", "--variant", ""], "--variant"),
    # -- batch ---------------------------------------------------------------------------------------
    Case("batch-sweep-folder", ["batch", "{P}", "-o", "{O}"], "{P}"),
    Case(
        "batch-sweep-fifo",
        ["batch", "{P}/pipe.toml", "-o", "{O}"],
        "{P}/pipe.toml",
        fifo("pipe.toml"),
        process=True,
        timeout=30,
    ),
    Case("batch-log-interval-inf", [*B, "--log-interval-s", "inf"], "--log-interval-s"),
    Case("batch-set-varied-key", [*B, "--set", "render.seed=3"], "render.seed"),
    Case("batch-set-bad-value", [*B, "--set", "render.spp=0"], "render.spp"),
    Case("batch-output-empty", ["batch", "{P}/sweep.toml", "-o", ""], "-o"),
    Case("batch-output-is-file", ["batch", "{P}/sweep.toml", "-o", "{P}/scene.toml"], "{P}/scene.toml"),
    Case("batch-output-under-file", ["batch", "{P}/sweep.toml", "-o", "{P}/scene.toml/x"], "{P}/scene.toml", code=1),
    # -- calib ---------------------------------------------------------------------------------------
    Case("calib-file-folder", ["calib", "make", "{P}", "-o", "{O}"], "{P}"),
    Case("calib-views-negative", [*CAL, "--views", "-3"], "--views"),
    Case("calib-views-huge", [*CAL, "--views", "1000000000"], "--views"),
    Case("calib-pattern-size-tiny", [*CAL, "--pattern-size", "1,1"], "--pattern-size"),
    Case("calib-pattern-size-huge", [*CAL, "--pattern-size", "100000,100000"], "--pattern-size"),
    Case("calib-pattern-size-nan", [*CAL, "--pattern-size", "nan,6"], "--pattern-size"),
    Case("calib-square-inf", [*CAL, "--square-mm", "inf"], "--square-mm"),
    Case("calib-distance-nan", [*CAL, "--distance-m", "nan,1"], "--distance-m"),
    Case("calib-distance-negative", [*CAL, "--distance-m", "-1,1"], "--distance-m"),
    Case("calib-set-bad", [*CAL, "--set", "camera.fx_px=-1"], "camera.fx_px"),
    Case("calib-output-empty", ["calib", "make", "{P}/calib.toml", "-o", ""], "-o"),
    Case("calib-output-is-file", ["calib", "make", "{P}/calib.toml", "-o", "{P}/scene.toml"], "{P}/scene.toml"),
    Case("calib-verify-with-output", ["calib", "verify", "{P}", "-o", "{O}"], "-o"),
    Case("calib-verify-file", ["calib", "verify", "{P}/scene.toml"], "{P}/scene.toml"),
    Case("calib-verify-dist-model", ["calib", "verify", "{P}", "--dist-model", "kb8"], "--dist-model"),
    # -- dof -----------------------------------------------------------------------------------------
    Case("dof-no-scene", ["dof", "--f-number", "2.8"], "dof"),
    Case("dof-scene-long-name", ["dof", "{P}/" + LONG + ".toml", "--f-number", "2.8"], ".toml"),
    Case("dof-f-number-empty", ["dof", "{P}/scene.toml", "--f-number", ""], "--f-number"),
    Case("dof-f-number-words", ["dof", "{P}/scene.toml", "--f-number", "a,b"], "--f-number"),
    Case("dof-f-number-negative", ["dof", "{P}/scene.toml", "--f-number", "-2"], "--f-number"),
    Case("dof-f-number-nan", ["dof", "{P}/scene.toml", "--f-number", "nan"], "--f-number"),
    Case("dof-focus-inf", ["dof", "{P}/scene.toml", "--focus-m", "inf"], "--focus-m"),
    Case("dof-grid-twice", [*DOF, "--grid", "render.seed=1,2", "--grid", "render.seed=3"], "--grid"),
    Case("dof-focal-length-sweep-nan", [*DOF, "--focal-length-mm", "50,nan"], "--focal-length-mm"),
    Case("dof-csv-without-table", [*DOF, "--csv"], "--csv"),
    Case("dof-table-focal-zero", ["dof", "--table", "--focal-length-mm", "0"], "--focal-length-mm"),
    Case("dof-table-focal-nan", ["dof", "--table", "--focal-length-mm", "nan"], "--focal-length-mm"),
    Case("dof-table-coc-inf", [*TABLE, "--coc-mm", "inf"], "--coc-mm"),
    Case("dof-table-sensor-nan", [*TABLE, "--sensor-mm", "nanx24"], "--sensor-mm"),
    Case("dof-table-sensor-inf", [*TABLE, "--sensor-mm", "infx24"], "--sensor-mm"),
    Case("dof-table-f-number-zero", [*TABLE, "--f-number", "0"], "--f-number"),
    Case("dof-table-f-number-huge", [*TABLE, "--f-number", "1e300"], "--f-number"),
    Case("dof-table-focus-huge", [*TABLE, "--focus-m", "1e300"], "--focus-m"),
    Case(
        "dof-table-bad-scene",
        ["dof", "--table", "{P}/scene.toml"],
        ("{P}/scene.toml", "camera.fx_px"),
        scene(camera=cam(fx_px="-1.0")),
    ),
    # -- dolly ---------------------------------------------------------------------------------------
    Case("dolly-frames-word", [*DOLLY, "--frames", "ten"], "--frames"),
    Case("dolly-fps-huge", [*DOLLY, "--fps", "1e9"], "--fps"),
    Case("dolly-subject-is-background", [*DOLLY, "--subject", "x", "--background", "x"], "--background"),
    Case("dolly-no-markers", DOLLY, "{P}/scene.toml"),
    # -- sensor --------------------------------------------------------------------------------------
    Case("sensor-show-folder", ["sensor", "show", "{P}"], "{P}"),
    Case("sensor-show-fifo", ["sensor", "show", "{P}/pipe.toml"], "{P}/pipe.toml", fifo("pipe.toml")),
    Case("sensor-show-empty-name", ["sensor", "show", ""], "sensor"),
    Case("sensor-show-malformed", ["sensor", "show", "{P}/bad.toml"], "{P}/bad.toml", write("bad.toml", "x = [\n")),
    Case(
        "sensor-show-deep",
        ["sensor", "show", "{P}/deep.toml"],
        "{P}/deep.toml",
        write("deep.toml", "x = " + "[" * 3000 + "]" * 3000 + "\n"),
    ),
    Case(
        "sensor-show-bad-key",
        ["sensor", "show", "{P}/s2.toml"],
        ("{P}/s2.toml", "sensor.full_well_e"),
        write("s2.toml", "pixel_pitch_um = 5.0\nfull_well_e = -1.0\ngain_dn_per_e = 0.1\nqe = 0.5\n"),
    ),
    Case(
        "sensor-show-sensor-table-not-table",
        ["sensor", "show", "{P}/s3.toml"],
        "{P}/s3.toml",
        write("s3.toml", "sensor = 5\n"),
    ),
    Case("ptc-size-three", [*PTC, "--size", "8x8x8"], "--size"),
    Case("ptc-size-negative", [*PTC, "--size", "-8x8"], "--size"),
    Case("ptc-wavelength-zero", [*PTC, "--wavelength-nm", "0"], "--wavelength-nm"),
    Case("ptc-wavelength-nan", [*PTC, "--wavelength-nm", "nan"], "--wavelength-nm"),
    Case("ptc-wavelength-low", [*PTC, "--wavelength-nm", "50"], "--wavelength-nm"),
    Case("ptc-wavelength-word", [*PTC, "--wavelength-nm", "green"], "--wavelength-nm"),
    Case("ptc-exposure-inf", [*PTC, "--max-exposure-ms", "inf"], "--max-exposure-ms"),
    Case("ptc-seed-huge", [*PTC, "--seed", str(2**70)], "--seed"),
    Case("ptc-output-is-file", ["sensor", "ptc", "{P}/sensor.toml", "-o", "{P}/scene.toml"], "{P}/scene.toml"),
    Case("ptc-output-empty", ["sensor", "ptc", "{P}/sensor.toml", "-o", ""], "-o"),
    Case("flat-radiance-inf", [*FLAT, "--radiance-w-m2-sr", "inf"], "--radiance-w-m2-sr"),
    Case("flat-exposure-zero", [*FLAT, "--exposure-ms", "0"], "--exposure-ms"),
    Case("flat-exposure-huge", [*FLAT, "--exposure-ms", "1e12"], "--exposure-ms"),
    Case("flat-size-one", [*FLAT, "--size", "1x8"], "--size"),
    Case("flat-seed-negative", [*FLAT, "--seed", "-2"], "--seed"),
    Case("flat-output-empty", ["sensor", "flat", "{P}/sensor.toml", "-o", ""], "-o"),
]


@params(CASES)
def test_command_refused(case, tmp_path, capfd, monkeypatch):
    check_case(case, tmp_path, capfd, monkeypatch)
