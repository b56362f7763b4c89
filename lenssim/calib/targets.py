"""Calibration targets: checkerboard, symmetric/asymmetric circle grids, ChArUco.

Target frame (OpenCV's board convention): x along the columns, y along the rows (down the
printed page), z = x × y, pointing *into* the board, away from the printed side; metres. The
printed face is at z = f(x, y) (0 for a flat board) and faces −z.

- checkerboard: ``cols × rows`` inner corners, square ``s``; corner (i, j) at (i·s, j·s, 0);
  square (0, 0) (top-left, spanning x, y ∈ [−s, 0]) is black.
- circles: ``cols × rows`` black disks, centre (i·s, j·s).
- acircles (OpenCV's asymmetric grid, patternSize = (cols, rows)): centre ((2i + j mod 2)·s, j·s).
- charuco: ``cols × rows`` *squares* (OpenCV CharucoBoard), corners numbered as OpenCV numbers
  them, at ((k mod (cols−1)) + 1)·s, (k div (cols−1) + 1)·s): the origin is the outer top-left
  corner of the squares, as ``board.getChessboardCorners()`` gives.

Edges are exact: the printed pattern is a nearest-filtered bitmap texture whose texels are whole
squares (checkerboard) or whole ArUco bits (charuco), on a mesh whose UVs map texel edges to the
exact square edges; circles are Mitsuba ``disk`` shapes (analytic circles) 0.05 mm in front of the
white board. Reflectances are printed-paper values (black 0.04, white 0.85 by default).

Non-flat boards: ``bend_m`` (a parabolic bow along x: the centre line stands ``bend_m`` towards
the camera, the left/right edges at 0) and ``wave_m`` (a sinusoidal waviness of period
``wave_period_m``). The mesh's vertices include every corner, so the recorded object points (the
displaced corners) lie exactly on the rendered surface; between vertices the surface is
piecewise planar (``subdiv`` quads per square).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from lenssim.base import exr
from lenssim.base.atomic import write_text
from lenssim.base.errors import ConfigError
from lenssim.base.schema import unknown_key_error
from lenssim.scene.calib_table import TARGET_FIELDS

KINDS = ("checkerboard", "circles", "acircles", "charuco")
DISK_OFFSET_M = 5e-5  # disks stand this far in front of the white board (towards −z)


@dataclasses.dataclass(frozen=True)
class Target:
    """A calibration board. Lengths in metres.

    kind: one of :data:`KINDS`.
    cols, rows: inner corners (checkerboard), circles (circle grids), squares (charuco).
    square_m: square size / circle spacing (> 0).
    border: white margin around the pattern, in squares (an integer for bitmap targets).
    marker_bits: charuco only: the marker's side in texels (ArUco bits + 2 border bits, e.g. 6
        for DICT_4X4); ``bits_per_square`` texels per square: marker side = marker_bits /
        bits_per_square squares.
    radius_m: circle radius (default 0.25·square for circles, 0.3·square·... see below).
    black, white: printed reflectances (0..1).
    bend_m, wave_m, wave_period_m: non-flatness (see the module docstring); 0 = flat.
    subdiv: mesh quads per square side for non-flat boards.
    """

    kind: str = "checkerboard"
    cols: int = 9
    rows: int = 6
    square_m: float = 0.03
    border: int = 1
    dictionary: str = "DICT_4X4_50"
    bits_per_square: int = 8
    radius_m: float | None = None
    black: float = 0.04
    white: float = 0.85
    bend_m: float = 0.0
    wave_m: float = 0.0
    wave_period_m: float = 0.1
    subdiv: int = 4

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ConfigError(None, "target.kind", f"must be one of {', '.join(KINDS)} (got {self.kind!r})")
        lo = 3 if self.kind == "charuco" else 2
        if self.cols < lo or self.rows < lo:
            raise ConfigError(None, "target.cols", f"need at least {lo}×{lo} (got {self.cols}×{self.rows})")
        if not self.square_m > 0:
            raise ConfigError(None, "target.square_mm", f"must be > 0 (got {self.square_m * 1e3:g})")
        if self.border < 1:
            raise ConfigError(None, "target.border", "detectors need a white border of at least 1 square")
        if not (0 <= self.black < self.white <= 1):
            raise ConfigError(None, "target.black", "need 0 <= black < white <= 1")
        if self.radius_m is not None and not (0 < self.radius_m < 0.5 * self.spacing_min):
            raise ConfigError(None, "target.radius_mm", "must be > 0 and less than half the circle spacing")

    # -- geometry ------------------------------------------------------------------------
    @property
    def is_flat(self) -> bool:
        return self.bend_m == 0 and self.wave_m == 0

    @property
    def spacing_min(self) -> float:
        return self.square_m * (math.sqrt(2) if self.kind == "acircles" else 1.0)

    @property
    def radius(self) -> float:
        if self.radius_m is not None:
            return self.radius_m
        return (0.3 if self.kind == "acircles" else 0.25) * self.square_m

    @property
    def pattern_size(self) -> tuple[int, int]:
        """OpenCV's patternSize for the detector: inner corners / circles (cols, rows)."""
        if self.kind == "charuco":
            return self.cols - 1, self.rows - 1
        return self.cols, self.rows

    def extent(self) -> tuple[float, float, float, float]:
        """(x0, y0, x1, y1): the printed sheet (pattern + border), target frame, metres."""
        s, b = self.square_m, self.border
        if self.kind == "checkerboard":
            return -(1 + b) * s, -(1 + b) * s, (self.cols + b) * s, (self.rows + b) * s
        if self.kind == "charuco":
            return -b * s, -b * s, (self.cols + b) * s, (self.rows + b) * s
        r = self.radius
        xs = self.flat_points()[:, 0]
        ys = self.flat_points()[:, 1]
        return xs.min() - r - b * s, ys.min() - r - b * s, xs.max() + r + b * s, ys.max() + r + b * s

    def flat_points(self) -> np.ndarray:
        """(N, 2) corner / centre positions in the board plane (before any bend), metres."""
        s = self.square_m
        if self.kind == "checkerboard" or self.kind == "circles":
            j, i = np.mgrid[0 : self.rows, 0 : self.cols]
            return np.stack([i.ravel() * s, j.ravel() * s], axis=1).astype(np.float64)
        if self.kind == "acircles":
            pts = [((2 * i + j % 2) * s, j * s) for j in range(self.rows) for i in range(self.cols)]
            return np.asarray(pts, np.float64)
        n = self.cols - 1
        k = np.arange(n * (self.rows - 1))
        return np.stack([(k % n + 1) * s, (k // n + 1) * s], axis=1).astype(np.float64)

    def surface_z(self, x, y) -> np.ndarray:
        """z of the printed surface at (x, y) (metres; negative = towards the viewer)."""
        x = np.asarray(x, np.float64)
        y = np.asarray(y, np.float64)
        z = np.zeros(np.broadcast(x, y).shape)
        if self.bend_m:
            x0, _, x1, _ = self.extent()
            xc, half = 0.5 * (x0 + x1), 0.5 * (x1 - x0)
            z = z - self.bend_m * (1.0 - ((x - xc) / half) ** 2)
        if self.wave_m:
            x0, y0, _, _ = self.extent()
            k = 2 * math.pi / self.wave_period_m
            z = z + self.wave_m * np.sin(k * (x - x0)) * np.cos(k * (y - y0))
        return z

    def surface_normal(self, x, y) -> np.ndarray:
        """Unit normal of the printed surface pointing towards the viewer (−z side)."""
        h = 1e-6
        dzdx = (self.surface_z(x + h, y) - self.surface_z(x - h, y)) / (2 * h)
        dzdy = (self.surface_z(x, y + h) - self.surface_z(x, y - h)) / (2 * h)
        n = np.stack(np.broadcast_arrays(dzdx, dzdy, -np.ones_like(dzdx)), axis=-1)
        return n / np.linalg.norm(n, axis=-1, keepdims=True)

    def object_points(self) -> np.ndarray:
        """(N, 3) true 3D corners / circle centres in the target frame, metres, in the
        detector's order (OpenCV's objectPoints order for this board)."""
        p = self.flat_points()
        z = self.surface_z(p[:, 0], p[:, 1])
        pts = np.column_stack([p, z])
        if self.kind in ("circles", "acircles"):
            pts = pts + DISK_OFFSET_M * self.surface_normal(p[:, 0], p[:, 1])
        return pts

    def outline_points(self, per_side: int = 16) -> np.ndarray:
        """(M, 3) points along the sheet's edge (target frame): what must be inside the image
        for the white border to be whole."""
        x0, y0, x1, y1 = self.extent()
        a = np.linspace(0.0, 1.0, per_side, endpoint=False)
        xs = np.concatenate([x0 + a * (x1 - x0), np.full(per_side, x1), x1 - a * (x1 - x0), np.full(per_side, x0)])
        ys = np.concatenate([np.full(per_side, y0), y0 + a * (y1 - y0), np.full(per_side, y1), y1 - a * (y1 - y0)])
        return np.column_stack([xs, ys, self.surface_z(xs, ys)])

    def ids(self) -> np.ndarray:
        return np.arange(len(self.flat_points()))

    # -- the printed pattern -------------------------------------------------------------
    def texture(self) -> np.ndarray | None:
        """(H, W) float32 reflectance; one texel = one square (checkerboard) or one ArUco bit
        (charuco). Row 0 is the top (y = y0) of the sheet. None for circle grids (plain white)."""
        b = self.border
        if self.kind == "checkerboard":
            nx, ny = self.cols + 1, self.rows + 1
            j, i = np.mgrid[0:ny, 0:nx]
            sq = np.where((i + j) % 2 == 0, self.black, self.white)
            tex = np.full((ny + 2 * b, nx + 2 * b), self.white, np.float32)
            tex[b : b + ny, b : b + nx] = sq
            return tex
        if self.kind == "charuco":
            ppsq = self.bits_per_square
            img = self.charuco_board().generateImage((self.cols * ppsq, self.rows * ppsq), marginSize=0, borderBits=1)
            pattern = np.where(img > 127, self.white, self.black).astype(np.float32)
            tex = np.full(((self.rows + 2 * b) * ppsq, (self.cols + 2 * b) * ppsq), self.white, np.float32)
            tex[b * ppsq : (b + self.rows) * ppsq, b * ppsq : (b + self.cols) * ppsq] = pattern
            return tex
        return None

    def charuco_board(self):
        """The matching ``cv2.aruco.CharucoBoard`` (needs opencv-contrib's aruco, in opencv 4.7+)."""
        cv2 = _cv2()
        d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        marker_bits = d.markerSize + 2
        marker_len = self.square_m * marker_bits / self.bits_per_square
        board = cv2.aruco.CharucoBoard((self.cols, self.rows), self.square_m, marker_len, d)
        return board

    # -- the scene objects ---------------------------------------------------------------
    def write_assets(self, folder: Path) -> list[dict]:
        """Write the board mesh (and texture) into ``folder``; return scene ``[[objects]]``
        tables (target frame = world frame)."""

        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        mesh_path = folder / "target.obj"
        write_board_obj(mesh_path, self)
        tex = self.texture()
        if tex is not None:
            tex_path = folder / "target.exr"
            exr.write_exr(tex_path, {"RGB": np.repeat(tex[..., None], 3, axis=2)})
            refl: dict[str, object] | float = {
                "type": "bitmap",
                "file": str(tex_path),
                "filter_type": "nearest",
                "raw": True,
            }
        else:
            refl = self.white
        objs = [
            {
                "type": "mesh",
                "file": str(mesh_path),
                "name": "target",
                "face_normals": True,
                "material": {"type": "diffuse", "reflectance": refl},
            }
        ]
        if self.kind in ("circles", "acircles"):
            flat = self.flat_points()
            centres = self.object_points()
            normals = self.surface_normal(flat[:, 0], flat[:, 1])
            for c, n in zip(centres, normals, strict=True):
                objs.append(
                    {
                        "type": "disk",
                        "position": [float(v) for v in c],
                        "scale": float(self.radius),
                        "rotation_deg": [float(a) for a in _euler_for_normal(n)],
                        "material": {"type": "diffuse", "reflectance": self.black},
                    }
                )
        return objs

    def to_truth(self) -> dict:
        """The target block of ``dataset.json``."""
        x0, y0, x1, y1 = self.extent()
        out = {
            "type": self.kind,
            "pattern_size": list(self.pattern_size),
            "grid": {
                "cols": self.cols,
                "rows": self.rows,
                "meaning": {
                    "checkerboard": "inner corners",
                    "circles": "circles",
                    "acircles": "circles (OpenCV asymmetric grid)",
                    "charuco": "squares (OpenCV CharucoBoard size)",
                }[self.kind],
            },
            "square_size_m": self.square_m,
            "border_squares": self.border,
            "sheet_extent_m": [x0, y0, x1, y1],
            "reflectance": {"black": self.black, "white": self.white},
            "flat": self.is_flat,
            "bend_m": self.bend_m,
            "wave_m": self.wave_m,
            "wave_period_m": self.wave_period_m,
            "frame": "x along columns, y along rows (down the page), z into the board; metres",
            "object_points": self.object_points().tolist(),
            "point_ids": self.ids().tolist(),
        }
        if self.kind in ("circles", "acircles"):
            out["circle_radius_m"] = self.radius
            out["disk_offset_m"] = DISK_OFFSET_M
        if self.kind == "charuco":
            d = self.charuco_board().getDictionary()
            out["aruco_dictionary"] = self.dictionary
            out["marker_size_m"] = self.square_m * (d.markerSize + 2) / self.bits_per_square
        return out


def target_from_dict(d: dict) -> Target:
    """A Target from a ``[calib.target]`` table / flags dict (file units: mm)."""

    for k in d:
        if k not in TARGET_FIELDS:
            raise unknown_key_error(None, "calib.target.", k, TARGET_FIELDS)
    d = {**{k: f.default for k, f in TARGET_FIELDS.items()}, **d}  # the defaults: calib.config.TARGET_FIELDS
    mm = 1e-3
    kw = dict(
        kind=d["type"],
        cols=int(d["cols"]),
        rows=int(d["rows"]),
        square_m=float(d["square_mm"]) * mm,
        border=int(d["border"]),
        dictionary=str(d["dictionary"]),
        bits_per_square=int(d["bits_per_square"]),
        radius_m=float(d["radius_mm"]) * mm if d["radius_mm"] is not None else None,
        black=float(d["black"]),
        white=float(d["white"]),
        bend_m=float(d["bend_mm"]) * mm,
        wave_m=float(d["wave_mm"]) * mm,
        wave_period_m=float(d["wave_period_mm"]) * mm,
        subdiv=int(d["subdiv"]),
    )
    return Target(**kw)


def target_from_truth(d: dict) -> Target:
    """The Target of a dataset.json ``target`` block (:meth:`Target.to_truth`; metres): its
    geometry (kind, grid, square, border, radius, bend, wave) and reflectances."""
    grid = d.get("grid") or {}
    cols, rows = grid.get("cols"), grid.get("rows")
    if cols is None or rows is None:
        size = d["pattern_size"]
        cols, rows = (size[0] + 1, size[1] + 1) if d["type"] == "charuco" else (size[0], size[1])
    refl = d.get("reflectance") or {}
    return Target(
        kind=d["type"],
        cols=int(cols),
        rows=int(rows),
        square_m=float(d["square_size_m"]),
        border=int(d.get("border_squares", 1)),
        dictionary=str(d.get("aruco_dictionary", "DICT_4X4_50")),
        radius_m=d.get("circle_radius_m"),
        black=float(refl.get("black", 0.04)),
        white=float(refl.get("white", 0.85)),
        bend_m=float(d.get("bend_m", 0.0)),
        wave_m=float(d.get("wave_m", 0.0)),
        wave_period_m=float(d.get("wave_period_m", 0.1)),
    )


def write_board_obj(path: Path, target: Target) -> None:
    """The printed sheet as an OBJ with UVs: u = 0 at x0 .. 1 at x1; v = 0 at y0 .. 1 at y1.

    Checked by rendering a ChArUco board and decoding its markers: through trimesh and
    Mitsuba's bitmap texture, v = 0 is the texture's *top* row (a mirrored board decodes no
    marker)."""

    x0, y0, x1, y1 = target.extent()
    s = target.square_m
    if target.is_flat:
        xs, ys = np.array([x0, x1]), np.array([y0, y1])
    else:
        # vertices at every 1/subdiv of a square, aligned to the square grid (so corners are
        # vertices); the sheet's edges are on the grid for bitmap boards
        def axis(a0, a1):
            step = s / target.subdiv
            k0, k1 = math.ceil(a0 / step - 1e-9), math.floor(a1 / step + 1e-9)
            inner = np.arange(k0, k1 + 1) * step
            return np.unique(np.concatenate([[a0], inner[(inner > a0) & (inner < a1)], [a1]]))

        xs, ys = axis(x0, x1), axis(y0, y1)
    X, Y = np.meshgrid(xs, ys)
    Z = target.surface_z(X, Y)
    U = (X - x0) / (x1 - x0)
    V = (Y - y0) / (y1 - y0)
    lines = ["# lenssim calibration target (target frame, metres)"]
    lines += [
        f"v {float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in zip(X.ravel(), Y.ravel(), Z.ravel(), strict=True)
    ]
    lines += [f"vt {float(u)!r} {float(v)!r}" for u, v in zip(U.ravel(), V.ravel(), strict=True)]
    nx = len(xs)
    for j in range(len(ys) - 1):
        for i in range(nx - 1):
            a = j * nx + i + 1
            b, c, d = a + 1, a + nx, a + nx + 1
            lines.append(f"f {a}/{a} {c}/{c} {d}/{d}")
            lines.append(f"f {a}/{a} {d}/{d} {b}/{b}")
    write_text(path, "\n".join(lines) + "\n")


def _euler_for_normal(n) -> np.ndarray:
    """x-y-z Euler angles (deg, scene convention R = Rz·Ry·Rx) turning local +z into −n
    (the disk's plane then is the tangent plane; its orientation does not matter: two-sided)."""
    z = -np.asarray(n, np.float64)
    z /= np.linalg.norm(z)
    ref = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(ref, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    m = np.column_stack([x, y, z])
    ay = np.arcsin(np.clip(-m[2, 0], -1, 1))
    ax = np.arctan2(m[2, 1], m[2, 2])
    az = np.arctan2(m[1, 0], m[0, 0])
    return np.degrees([ax, ay, az])


def _cv2():
    try:
        import cv2
    except ImportError:  # pragma: no cover
        raise ConfigError(
            None, "target", "ChArUco targets and verification need OpenCV: pip install opencv-python-headless"
        ) from None
    return cv2
