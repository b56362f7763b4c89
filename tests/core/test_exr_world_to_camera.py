"""The EXR header's ``worldToCamera`` is OpenEXR's standard attribute as OpenEXR defines it
(ImfStandardAttributes.h): a left-handed camera space, x right, y up, +z the viewing
direction, in Imath's row-vector layout (p' = p·M). Read from the file's own bytes, the way
Imath reads it, not through the Python binding that wrote it."""

import struct

import numpy as np
from scipy.spatial.transform import Rotation

from lenssim.base import exr
from lenssim.camera import frames


def raw_attribute(path, name: str) -> tuple[str, bytes]:
    """(type name, value bytes) of one header attribute, parsed from the OpenEXR file layout:
    magic, version, then attributes as name\\0 type\\0 int32 size, value; an empty name ends."""
    data = path.read_bytes()
    assert data[:4] == b"\x76\x2f\x31\x01"
    pos = 8
    while data[pos] != 0:
        end = data.index(b"\0", pos)
        attr = data[pos:end].decode()
        tend = data.index(b"\0", end + 1)
        kind = data[end + 1 : tend].decode()
        (size,) = struct.unpack_from("<i", data, tend + 1)
        value = data[tend + 5 : tend + 5 + size]
        if attr == name:
            return kind, value
        pos = tend + 5 + size
    raise KeyError(name)


def imath_m44f(value: bytes) -> np.ndarray:
    """An M44f as Imath holds it: x[i][j], 16 little-endian floats, row by row."""
    return np.array(struct.unpack("<16f", value), np.float64).reshape(4, 4)


def test_world_point_maps_as_openexr_defines(tmp_path):
    R = Rotation.from_euler("xyz", [12, -35, 170], degrees=True).as_matrix()
    t = np.array([0.3, -0.2, 2.5])
    path = tmp_path / "x.exr"
    exr.write_exr(
        path, {"Y": np.zeros((2, 2), np.float32)}, {"worldToCamera": exr.openexr_world_to_camera(R, t)}, "none"
    )
    kind, value = raw_attribute(path, "worldToCamera")
    assert kind == "m44f"
    M = imath_m44f(value)
    assert np.allclose(M[:, 3], [0, 0, 0, 1])  # row-vector layout: the last column is (0, 0, 0, 1)
    for X in ([0.1, 0.2, 0.3], [-1.0, 0.5, 4.0]):
        p = np.append(X, 1.0) @ M  # Imath: p' = p·M
        cv = R @ X + t  # OpenCV camera frame: x right, y down, z forward
        assert np.allclose(p[:3], [cv[0], -cv[1], cv[2]], atol=1e-6)  # float32 storage
    # a point straight ahead of the camera has +z, one above the centre has +y
    C = frames.camera_centre(R, t)
    ahead = C + R.T @ [0, 0, 1.0]
    above = C + R.T @ [0, -0.1, 1.0]  # OpenCV y down: −y is up in the image
    assert (np.append(ahead, 1) @ M)[2] > 0 and (np.append(above, 1) @ M)[1] > 0


def test_rendered_exr_carries_it(tmp_path):
    import json

    from lenssim.cli import main

    scene = tmp_path / "w2c.toml"
    scene.write_text(
        "[render]\nspp = 1\n[camera]\nresolution = [16, 12]\nfx_px = 20.0\n"
        'position = [0.4, 1.0, -2.0]\nlook_at = [0, 0, 0]\n[[lights]]\ntype = "constant"\n'
    )
    assert main(["render", str(scene), "-o", str(tmp_path / "out"), "--quiet"]) == 0
    truth = json.loads((tmp_path / "out" / "w2c.json").read_text())
    R, t = np.asarray(truth["camera"]["R"]), np.asarray(truth["camera"]["t"])
    M = imath_m44f(raw_attribute(tmp_path / "out" / "w2c.exr", "worldToCamera")[1])
    X = np.array([0.3, -0.1, 0.5])
    cv = R @ X + t
    assert np.allclose((np.append(X, 1) @ M)[:3], [cv[0], -cv[1], cv[2]], atol=1e-6)
