"""An output folder the system refuses (read-only file system, `-o` under a regular file): every
command that writes says so in one line naming the folder, exit status 1, before it renders or
simulates anything, and leaves nothing behind. Bad input still comes first (exit 2)."""

from pathlib import Path

import pytest
from faults_helpers import assert_one_line_error, mounted_tmpfs, write_inputs

from lenssim.cli import main

SCENES = Path(__file__).resolve().parents[2] / "scenes"


def command_args(name, inputs, out):
    scene, sweep = inputs
    return {
        "render": ["render", scene, "-o", out],
        "batch": ["batch", sweep, "-o", out, "--progress", "none"],
        "calib": ["calib", "make", SCENES / "calib_checkerboard.toml", "--views", "2", "-o", out, "--quiet"],
        "dof": [
            "dof",
            SCENES / "dof_targets.toml",
            "--f-number",
            "2,4",
            "--focus-m",
            "1",
            "-o",
            out,
            "--progress",
            "none",
            "--quiet",
        ],
        "dolly": ["dolly", SCENES / "dolly.toml", "--frames", "2", "-o", out, "--progress", "none", "--quiet"],
        "sensor ptc": ["sensor", "ptc", "sony_icx285al", "--levels", "50", "--size", "8x8", "-o", out],
        "sensor flat": ["sensor", "flat", "sony_icx285al", "--size", "8x8", "-o", out],
        "sequence": [
            "sequence",
            SCENES / "sequence_pan.toml",
            "--fps",
            "10",
            "--duration",
            "0.2",
            "--format",
            "none",
            "-o",
            out,
            "--progress",
            "none",
            "--quiet",
        ],
    }[name]


COMMANDS = ["render", "batch", "calib", "dof", "dolly", "sensor ptc", "sensor flat", "sequence"]


@pytest.fixture
def nothing_runs(monkeypatch):
    """Fail the test if anything renders or simulates (the folder must be refused first)."""
    import lenssim.rendering.renderer
    import lenssim.sensor.frame_stage
    import lenssim.sensor.ptc  # noqa: F401  imported before patching: their `from pipeline import simulate`
    # would otherwise bind the stand-in, and undoing the patch would restore the stand-in

    def boom(*args, **kwargs):
        raise AssertionError("rendered or simulated before the output folder was checked")

    monkeypatch.setattr("lenssim.rendering.renderer.Renderer.__init__", boom)
    monkeypatch.setattr("lenssim.sensor.pipeline.simulate", boom)
    monkeypatch.setattr("lenssim.sensor.ptc.simulate", boom)
    monkeypatch.setattr("lenssim.sensor.frame_stage.simulate", boom)


@pytest.fixture(scope="module")
def read_only_fs(tmp_path_factory):
    """A read-only tmpfs holding one empty folder, ``existing``."""
    with mounted_tmpfs(tmp_path_factory.mktemp("ro").resolve() / "mnt", "64k") as fs:
        (fs.path / "existing").mkdir()
        fs.read_only()
        yield fs


def files_under(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


@pytest.mark.parametrize("command", COMMANDS)
@pytest.mark.parametrize("target", ["new", "existing"])
def test_read_only_file_system(tmp_path, capsys, read_only_fs, nothing_runs, command, target):
    inputs = write_inputs(tmp_path / "in")
    out = read_only_fs.path / target
    rc = main([str(a) for a in command_args(command, inputs, out)])
    line = assert_one_line_error(rc, capsys.readouterr().err)
    assert line == f"lenssim: error: {out}: Read-only file system"
    assert files_under(read_only_fs.path) == ["existing"]


@pytest.mark.parametrize("command", COMMANDS)
def test_output_under_a_regular_file(tmp_path, capsys, nothing_runs, command):
    tmp_path = tmp_path.resolve()
    inputs = write_inputs(tmp_path / "in")
    (tmp_path / "file.txt").write_text("not a folder\n")
    before = files_under(tmp_path)
    out = tmp_path / "file.txt" / "out"
    rc = main([str(a) for a in command_args(command, inputs, out)])
    line = assert_one_line_error(rc, capsys.readouterr().err)
    assert line == f"lenssim: error: {out}: Not a directory"
    assert files_under(tmp_path) == before


def test_output_that_is_a_regular_file_is_bad_input(tmp_path, capsys):
    scene, _ = write_inputs(tmp_path / "in")
    (tmp_path / "file.txt").write_text("x")
    rc = main(["render", str(scene), "-o", str(tmp_path / "file.txt")])
    assert assert_one_line_error(rc, capsys.readouterr().err, rc=2).endswith("exists and is not a folder")


def test_bad_input_comes_before_the_folder_check(tmp_path, capsys):
    scene, _ = write_inputs(tmp_path / "in")
    scene.write_text(scene.read_text().replace("spp = 1", "spp = 0"))
    (tmp_path / "file.txt").write_text("x")
    rc = main(["render", str(scene), "-o", str(tmp_path / "file.txt" / "out")])
    assert "render.spp" in assert_one_line_error(rc, capsys.readouterr().err, rc=2)


ORTHO_WITH_LENS = """
[render]
spp = 1
[camera]
model = "orthographic"
resolution = [32, 24]
view_width_m = 1.6
position = [0, 0, -2]
look_at = [0, 0, 0]
[lens]
distortion = { model = "opencv", k1 = -0.1 }
[[objects]]
type = "sphere"
radius = 0.5
[[lights]]
type = "constant"
"""


def test_bad_input_found_while_rendering_leaves_no_folder(tmp_path, capsys):
    """The folder is created (and probed) before the render; bad input the render finds then
    (a lens on an orthographic camera) removes the folders it made: nothing is left."""
    scene = tmp_path / "o.toml"
    scene.write_text(ORTHO_WITH_LENS)
    rc = main(["render", str(scene), "-o", str(tmp_path / "new" / "deeper")])
    line = assert_one_line_error(rc, capsys.readouterr().err, rc=2)
    assert "lens effects need a perspective camera" in line
    assert files_under(tmp_path) == ["o.toml"]


#: The folder each command writes without -o: renders/ and a name taken from its input (the scene's
#: name, the sweep or calibration file's stem, the sensor's name) and what it makes.
DEFAULT_OUTPUT = {
    "render": "renders/s",
    "batch": "renders/sw",
    "calib": "renders/calib_checkerboard",
    "dof": "renders/dof_targets_dof",
    "dolly": "renders/dolly_dolly",
    "sensor ptc": "renders/sony_icx285al_ptc",
    "sensor flat": "renders/sony_icx285al_flat",
    "sequence": "renders/sequence_pan_seq",
}


def without_output(argv: list) -> list[str]:
    i = argv.index("-o")
    return [str(a) for a in argv[:i] + argv[i + 2 :]]


@pytest.mark.parametrize("command", COMMANDS)
def test_default_output_folder_is_named_by_the_input(tmp_path, capsys, monkeypatch, nothing_runs, command):
    """Without -o every writing command writes into renders/<input name>[_<what>] (found here
    by making renders/ a regular file: the refusal names the folder the command chose)."""
    inputs = write_inputs(tmp_path / "in")
    monkeypatch.chdir(tmp_path)
    (tmp_path / "renders").write_text("not a folder\n")
    rc = main(without_output(command_args(command, inputs, "unused")))
    line = assert_one_line_error(rc, capsys.readouterr().err)
    assert line.replace(f"{tmp_path.resolve()}/", "") == f"lenssim: error: {DEFAULT_OUTPUT[command]}: Not a directory"


@pytest.mark.parametrize(
    "command, name, folder", [("dof", "study1", "renders/study1_dof"), ("dolly", "zoom1", "renders/zoom1_dolly")]
)
def test_default_output_folder_uses_the_validated_scene_name(
    tmp_path, capsys, monkeypatch, nothing_runs, command, name, folder
):
    """The scene's name as loaded with --set (not the file's stem) names the study's folder."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "renders").write_text("not a folder\n")
    argv = without_output(command_args(command, write_inputs(tmp_path / "in"), "unused"))
    rc = main(argv + ["--set", f"name={name}"])
    line = assert_one_line_error(rc, capsys.readouterr().err)
    assert line.replace(f"{tmp_path.resolve()}/", "") == f"lenssim: error: {folder}: Not a directory"
