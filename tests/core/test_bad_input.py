"""Bad input: one line naming the file and key, exit status 2, no traceback, no output files."""

import pytest
from scene_toml import SPHERE_SCENE

from lenssim.cli import main

GOOD = "\n" + SPHERE_SCENE  # the camera's model on line 5


def run_bad(tmp_path, capsys, text=None, args=(), name="bad.toml"):
    scene = tmp_path / name
    scene.write_text(GOOD if text is None else text)
    out = tmp_path / "out"
    rc = main(["render", str(scene), "-o", str(out), *args])
    err = capsys.readouterr().err
    assert rc == 2, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    assert not out.exists() or not any(out.iterdir()), "partial output written"
    return lines[0]


def replace(old, new):
    assert old in GOOD
    return GOOD.replace(old, new)


def test_malformed_toml_reports_file_line_col(tmp_path, capsys):
    line = run_bad(tmp_path, capsys, replace('model = "pinhole"', 'model = "pinhole'))
    assert "bad.toml:5:" in line and "malformed TOML" in line


def test_unknown_key_is_named_with_suggestion(tmp_path, capsys):
    line = run_bad(tmp_path, capsys, replace("focal_length_mm", "focal_lenght_mm"))
    assert "camera.focal_lenght_mm" in line and "did you mean 'focal_length_mm'" in line


def test_wrong_type(tmp_path, capsys):
    line = run_bad(tmp_path, capsys, replace("focal_length_mm = 35.0", 'focal_length_mm = "35"'))
    assert "camera.focal_length_mm" in line and "number" in line


@pytest.mark.parametrize(
    "old,new,key",
    [
        ("focal_length_mm = 35.0", "focal_length_mm = -35.0", "camera.focal_length_mm"),
        ("resolution = [32, 24]", "resolution = [0, 24]", "camera.resolution[0]"),
        ("focal_length_mm = 35.0", "focal_length_mm = nan", "camera.focal_length_mm"),
        ("focal_length_mm = 35.0", "focal_length_mm = inf", "camera.focal_length_mm"),
        ("spp = 1", "spp = 0", "render.spp"),
        ('type = "sphere"', 'type = "spere"', "objects[0].type"),
    ],
)
def test_out_of_range_or_non_finite(tmp_path, capsys, old, new, key):
    line = run_bad(tmp_path, capsys, replace(old, new))
    assert key in line


def test_f_number_must_be_positive(tmp_path, capsys):
    text = replace('model = "pinhole"', 'model = "thinlens"\nf_number = 0.0\nfocus_distance_m = 2.0')
    assert "camera.f_number" in run_bad(tmp_path, capsys, text)


def test_focus_inside_focal_length(tmp_path, capsys):
    text = replace('model = "pinhole"', 'model = "thinlens"\nf_number = 2.0\nfocus_distance_m = 0.03')
    line = run_bad(tmp_path, capsys, text)
    assert "camera.focus_distance_m" in line and "focal length" in line


def test_missing_mesh_file(tmp_path, capsys):
    text = replace('type = "sphere"\nradius = 0.5', 'type = "mesh"\nfile = "nothere.obj"')
    line = run_bad(tmp_path, capsys, text)
    assert "objects[0].file" in line and "not found" in line


def test_unsupported_mesh_format(tmp_path, capsys):
    (tmp_path / "m.xyz").write_text("0 0 0\n")
    text = replace('type = "sphere"\nradius = 0.5', 'type = "mesh"\nfile = "m.xyz"')
    line = run_bad(tmp_path, capsys, text)
    assert "objects[0].file" in line and "unsupported" in line


def test_unreadable_mesh_contents(tmp_path, capsys):
    (tmp_path / "broken.ply").write_text("this is not a ply file\n")
    text = replace('type = "sphere"\nradius = 0.5', 'type = "mesh"\nfile = "broken.ply"')
    line = run_bad(tmp_path, capsys, text)
    assert "objects[0].file" in line and "broken.ply" in line


def test_missing_texture(tmp_path, capsys):
    text = replace(
        "radius = 0.5",
        'radius = 0.5\nmaterial = { type = "diffuse", reflectance = { type = "bitmap", file = "no.png" } }',
    )
    line = run_bad(tmp_path, capsys, text)
    assert "objects[0].material.reflectance.file" in line


def test_memory_that_would_not_fit(tmp_path, capsys):
    line = run_bad(tmp_path, capsys, replace("resolution = [32, 24]", "resolution = [65536, 65536]"))
    assert "camera.resolution" in line and "GiB" in line


def test_bad_override(tmp_path, capsys):
    assert "camera.f_numbr" in run_bad(tmp_path, capsys, args=["--set", "camera.f_numbr=2"])
    assert "render.spp" in run_bad(tmp_path, capsys, args=["--set", "render.spp=many"])
    assert "render.spp" in run_bad(tmp_path, capsys, args=["--spp", "0"])


def test_missing_scene_file(tmp_path, capsys):
    rc = main(["render", str(tmp_path / "none.toml")])
    err = capsys.readouterr().err
    assert rc == 2 and "none.toml" in err and "not found" in err and "Traceback" not in err


def test_pose_missing(tmp_path, capsys):
    text = replace("position = [0, 0, -2]\nlook_at = [0, 0, 0]\n", "")
    assert "camera.position" in run_bad(tmp_path, capsys, text)


def test_variant_not_available(tmp_path, capsys):
    line = run_bad(tmp_path, capsys, args=["--variant", "cuda_ad_rgb_nope"])
    assert "render.variant" in line


def test_mechanical_vignetting_needs_a_thin_lens(tmp_path, capsys):
    text = GOOD + "\n[lens.vignetting]\nmechanical = { stop_diameter_mm = 20.0, stop_distance_mm = 10.0 }\n"
    line = run_bad(tmp_path, capsys, text)
    assert "lens.vignetting.mechanical" in line and "thinlens" in line


def test_bad_output_format_lists_the_allowed(tmp_path, capsys):
    line = run_bad(tmp_path, capsys, args=["--set", "render.outputs=[exr,jpg]"])
    assert "render.outputs" in line and "'exr', 'png'" in line and "'jpg'" in line


def test_lossy_or_unknown_exr_codec_is_refused(tmp_path, capsys):
    line = run_bad(tmp_path, capsys, replace("spp = 1", 'spp = 1\nexr_compression = "dwaa"'))
    assert "render.exr_compression" in line and "'zip'" in line and "'dwaa'" in line


def test_depth_map_needs_the_exr(tmp_path, capsys):
    line = run_bad(tmp_path, capsys, replace("spp = 1", 'spp = 1\ndepth_map = true\noutputs = ["png"]'))
    assert "render.outputs" in line and "exr" in line
