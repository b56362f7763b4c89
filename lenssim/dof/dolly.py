"""Dolly zoom: move the camera along its axis while zooming so the subject keeps its image size.

Geometry (thin lens focused on the subject, or pinhole): a subject of height h at distance d
(camera z) is imaged with height h·z'/d, z' the sensor distance. A thin lens focused at d has
z' = f·d/(d − f), so the image height is h·f/(d − f); keeping it constant ties the focal
length to the distance:  f(d) = m·d / (1 + m),  m = f₀/(d₀ − f₀)  (pinhole: f = m·d, m = f₀/d₀).
Everything at another distance changes size: a background plane Δ behind the subject is
imaged at scale z'/(d + Δ) = m·d/(d + Δ), so moving back (d up) while zooming in makes the
background grow by  [d₁/(d₁ + Δ)] / [d₀/(d₀ + Δ)]  while the subject stays put — the
"Vertigo effect" (field of view against focal length; docs/dof.md).

The scene names its markers: small emissive spheres ``subject_*`` (at least two, e.g. top and
bottom, at one depth) and ``background_*`` (two, far behind). The subject's distance d₀ is
the camera z of the subject markers' mean; the camera moves along its optical axis, keeps its
orientation, and focuses on the subject in every frame. The frames render through the batch
engine (one ``zip`` axis over camera.position, look_at, focal length and focus distance).

Measurement: each marker's intensity-weighted centroid (background-subtracted) in the image;
the subject's projected height is the distance between its two outermost markers, the
background scale the distance between the background markers. Centroids are unchanged by a
symmetric defocus blur, so the blurred background still measures its magnification exactly.
"""

from __future__ import annotations

import csv
import dataclasses
import io as _io
import math
from pathlib import Path

import numpy as np

from lenssim import scene as scene_mod
from lenssim.base import exr, jsonfile
from lenssim.base.animation import write_animation
from lenssim.base.atomic import write_text
from lenssim.base.errors import ConfigError, UserError
from lenssim.base.outdir import preflight
from lenssim.batch import engine, manifest
from lenssim.batch import sweep as sweep_mod
from lenssim.camera import thinlens
from lenssim.camera.model import camera_from_truth

SWEEP_FILE = "dolly_sweep.toml"
CSV_FILE = "dolly.csv"


@dataclasses.dataclass(frozen=True)
class Marker:
    name: str
    centre_world: np.ndarray
    radius_m: float


def markers(scene, prefix: str) -> list[Marker]:
    """Emissive spheres whose name starts with ``prefix`` (in file order)."""
    out = []
    for o in scene.objects:
        name = str(o.get("name") or "")
        if o.get("type") == "sphere" and o.get("emitter") and name.startswith(prefix):
            c = o.get("center") if o.get("center") is not None else o.get("position") or [0.0, 0.0, 0.0]
            out.append(Marker(name, np.asarray(c, np.float64), float(o.get("radius") or 1.0)))
    return out


@dataclasses.dataclass
class DollyPlan:
    distances_m: np.ndarray  # camera → subject-marker plane (camera z), per frame
    focal_lengths_m: np.ndarray
    positions: np.ndarray  # (n, 3) camera centres, world
    look_at: np.ndarray  # the subject centre (world)
    magnification: float  # z'/d, constant
    thin_lens: bool

    def params(self) -> list[dict]:
        out = []
        for d, f, c in zip(self.distances_m, self.focal_lengths_m, self.positions, strict=True):
            p = {
                "camera.position": [float(v) for v in c],
                "camera.look_at": [float(v) for v in self.look_at],
                "camera.focal_length_mm": float(f * 1e3),
            }
            if self.thin_lens:
                p["camera.focus_distance_m"] = float(d)
            out.append(p)
        return out


def plan(scene, frames: int, end_distance_m: float | None = None, subject: str = "subject") -> DollyPlan:
    """Camera positions and focal lengths of an ``frames``-frame dolly zoom of ``scene``.

    Starts at the scene's camera; ends at ``end_distance_m`` from the subject (default 2.5×
    the start distance), linearly in distance. Raises UserError on bad input.
    """
    cam = scene.camera
    if cam.model not in ("thinlens", "pinhole"):
        raise UserError(
            f"{scene.source}: camera.model: the dolly zoom needs a thinlens or pinhole camera (got {cam.model!r})"
        )
    if cam.focal_length_m is None:
        raise UserError(f"{scene.source}: camera.focal_length_mm: the dolly zoom needs a focal length")
    if frames < 2:
        raise UserError(f"--frames: must be >= 2 (got {frames})")
    subj = markers(scene, subject)
    if len(subj) < 2:
        raise UserError(
            f'{scene.source}: needs two emissive spheres named "{subject}…" (subject markers); found {len(subj)}'
        )
    centre = np.mean([m.centre_world for m in subj], axis=0)
    d0 = float(cam.to_camera(centre[None])[0, 2])
    if not d0 > cam.focal_length_m * 1.5:
        raise UserError(f"{scene.source}: the subject must lie in front of the camera (camera z = {d0:g} m)")
    d1 = float(end_distance_m) if end_distance_m is not None else 2.5 * d0
    if not (math.isfinite(d1) and d1 > 0):
        raise UserError(f"--end-distance-m: must be a positive distance in m (got {end_distance_m})")
    f0 = cam.focal_length_m
    thin = cam.model == "thinlens"
    m = f0 / (d0 - f0) if thin else f0 / d0
    dist = np.linspace(d0, d1, frames)
    focal = m * dist / (1.0 + m) if thin else m * dist
    if (dist <= 1.5 * focal).any():
        raise UserError(f"--end-distance-m: {d1:g} m is too close for this magnification")
    forward = cam.rotation[2]
    # the camera centre sits on the line through the subject's marker plane point on its axis
    axis_point = cam.centre + d0 * forward
    positions = axis_point[None] - dist[:, None] * forward[None]
    return DollyPlan(dist, focal, positions, axis_point, m, thin)


def sweep_document(scene_path, dplan: DollyPlan, fixed: dict) -> dict:
    """The sweep (lenssim batch syntax, as a dict) of the dolly's frames: one zip axis."""
    params = dplan.params()
    doc: dict[str, object] = {"scene": str(Path(scene_path).resolve()), "name": "dolly_{index:04d}", "seeds": "fixed"}
    if fixed:
        doc["set"] = dict(fixed)
    doc["axes"] = [{"kind": "zip", "values": {k: [p[k] for p in params] for k in params[0]}}]
    return doc


def centroid(image, guess, half_window: float) -> np.ndarray:
    """Background-subtracted intensity centroid (u, v) of a bright spot near ``guess``."""
    img = image.mean(axis=2) if image.ndim == 3 else image
    h, w = img.shape
    u0, v0 = int(round(guess[0])), int(round(guess[1]))
    r = int(math.ceil(half_window))
    ys, xs = slice(max(v0 - r, 0), min(v0 + r + 1, h)), slice(max(u0 - r, 0), min(u0 + r + 1, w))
    patch = img[ys, xs].astype(np.float64)
    if patch.size == 0:
        return np.array([np.nan, np.nan])
    border = np.concatenate([patch[0], patch[-1], patch[:, 0], patch[:, -1]])
    wgt = np.clip(patch - np.median(border), 0.0, None)
    wgt[wgt < 0.1 * wgt.max()] = 0.0
    vv, uu = np.mgrid[ys, xs]
    tot = wgt.sum()
    if tot <= 0:
        return np.array([np.nan, np.nan])
    return np.array([(wgt * uu).sum() / tot, (wgt * vv).sum() / tot])


def _extent(points: np.ndarray) -> float:
    """Largest distance between any two of the points (pixels)."""
    d = np.linalg.norm(points[:, None] - points[None], axis=-1)
    return float(d.max())


def measure_frame(image, camera, subject: list[Marker], background: list[Marker]) -> dict:
    """Measured and predicted subject height and background separation (pixels) in one frame."""

    out = {}
    for label, ms in (("subject", subject), ("background", background)):
        if len(ms) < 2:
            continue
        proj = camera.project(np.array([m.centre_world for m in ms]))
        found = []
        for m, p in zip(ms, proj, strict=True):
            z = float(camera.to_camera(m.centre_world[None])[0, 2])
            rad = m.radius_m * camera.fx / z
            blur = 0.0
            if camera.model == "thinlens":
                blur = (
                    thinlens.circle_of_confusion(z, camera.focal_length_m, camera.f_number, camera.focus_distance_m)
                    / camera.pixel_pitch_m[0]
                )
            found.append(centroid(image, p, rad + 0.5 * blur + 4.0))
        out[f"{label}_measured_px"] = _extent(np.array(found))
        out[f"{label}_predicted_px"] = _extent(proj)
    return out


def default_output(scene_name: str) -> Path:
    """The dolly zoom's folder when ``-o`` is not given: ``renders/<scene name>_dolly``."""
    return Path("renders") / f"{scene_name}_dolly"


def render(
    scene_path,
    frames: int,
    out_dir=None,
    *,
    end_distance_m: float | None = None,
    fixed: dict | None = None,
    subject: str = "subject",
    background: str = "background",
    fps: float = 24.0,
    fmt: str = "gif",
    workers: int = 1,
    progress: str = "auto",
    stream=None,
) -> dict:
    """Plan, render (batch engine), measure and animate a dolly zoom into ``out_dir`` (None:
    ``renders/<scene name>_dolly``, the name as validated with ``fixed``); returns files and rows."""
    import hashlib
    import json

    fixed = {**(fixed or {}), "render.outputs": ["exr", "png"]}  # measured from the EXR, animated from the PNG
    if fmt not in ("gif", "mp4", "none"):
        raise UserError(f"--format: must be gif, mp4 or none (got {fmt!r})")
    if not (math.isfinite(fps) and fps > 0):
        raise UserError(f"--fps: must be > 0 (got {fps})")
    if fmt == "mp4":
        try:
            import imageio  # noqa: F401
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            raise UserError(
                "--format mp4 needs imageio-ffmpeg: pip install 'lenssim[video]' (or use --format gif)"
            ) from None
    scene = scene_mod.load(scene_path, values=fixed)
    dplan = plan(scene, frames, end_distance_m, subject)
    subj, bg = markers(scene, subject), markers(scene, background)
    doc = sweep_document(scene_path, dplan, fixed)
    text = jsonfile.toml_text(doc, "written by `lenssim dolly`: the frames of a dolly zoom (lenssim batch syntax)")
    try:
        the_plan = engine.plan(sweep_mod.from_dict(doc, source="dolly"))
    except ConfigError as exc:
        raise UserError(str(exc)) from None
    bad = [f for f in the_plan.frames if f.error]
    if bad:
        raise UserError(f"dolly frame {bad[0].index}: {bad[0].error}")
    out_dir = Path(out_dir) if out_dir is not None else default_output(scene.name)
    if out_dir.exists() and not out_dir.is_dir():
        raise UserError(f"{out_dir}: exists and is not a folder")

    preflight(out_dir)  # created and written once before anything renders (a refusal: OutputError, exit 1)
    sweep_path = out_dir / SWEEP_FILE
    has_batch = (out_dir / manifest.MANIFEST).exists()
    if has_batch and (not sweep_path.exists() or sweep_path.read_text() != text):
        raise UserError(f"{out_dir}: holds another batch; choose another -o")
    if not sweep_path.exists():
        write_text(sweep_path, text)
    sweep = sweep_mod.from_dict(
        doc, source=str(sweep_path), base_dir=out_dir, sha256=hashlib.sha256(text.encode()).hexdigest()
    )  # as the file's own
    res = engine.run_batch(sweep, out_dir, workers=workers, resume=has_batch, progress=progress, stream=stream)
    records = manifest.read(out_dir / manifest.MANIFEST)
    if res.failed:
        bad_records = [r for r in records.values() if r.get("status") != "ok"]
        raise UserError(f"dolly: {res.failed} frame(s) failed: {bad_records[0].get('error') if bad_records else ''}")
    rows = []
    pngs = []
    for i, rec in sorted(records.items()):
        name = rec["name"]
        truth = json.loads((out_dir / f"{name}.json").read_text())
        cam = camera_from_truth(truth)
        image = exr.read_exr(out_dir / f"{name}.exr")[0]["RGB"]
        row = {
            "frame": name,
            "distance_m": float(dplan.distances_m[i]),
            "focal_length_mm": float(dplan.focal_lengths_m[i] * 1e3),
            "fov_deg": math.degrees(cam.fov_rad[0]),
        }
        row.update(measure_frame(image, cam, subj, bg))
        rows.append(row)
        pngs.append(out_dir / f"{name}.png")
    for key in ("subject", "background"):
        if f"{key}_measured_px" in rows[0]:
            m0, p0 = rows[0][f"{key}_measured_px"], rows[0][f"{key}_predicted_px"]
            for r in rows:
                r[f"{key}_measured_ratio"] = r[f"{key}_measured_px"] / m0
                r[f"{key}_predicted_ratio"] = r[f"{key}_predicted_px"] / p0
    files = {"csv": out_dir / CSV_FILE}
    buf = _io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    write_text(files["csv"], buf.getvalue())
    if fmt != "none":
        files["animation"] = write_animation(pngs, out_dir / f"dolly.{fmt}", fps)
    return {"files": files, "rows": rows, "plan": dplan}


def constancy(rows: list[dict]) -> dict:
    """Summary numbers: the subject's height spread and the background ratio error (%)."""
    subj = np.array([r["subject_measured_px"] for r in rows])
    out = {
        "subject_height_px_mean": float(subj.mean()),
        "subject_height_max_dev_pct": float(100 * np.abs(subj / subj.mean() - 1).max()),
    }
    if "background_measured_ratio" in rows[0]:
        meas = np.array([r["background_measured_ratio"] for r in rows])
        pred = np.array([r["background_predicted_ratio"] for r in rows])
        out["background_ratio_end"] = float(meas[-1])
        out["background_ratio_predicted_end"] = float(pred[-1])
        out["background_ratio_max_err_pct"] = float(100 * np.abs(meas / pred - 1).max())
    return out
