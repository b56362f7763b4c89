"""A depth-of-field study: sweep a scene over grid axes, measure the blur, pair it with theory.

:func:`run_study` is ``lenssim dof SCENE``: it writes a sweep file (``dof_sweep.toml``, the
batch renderer's syntax: one ``grid`` axis over dotted scene keys) into the output folder,
renders it through :func:`lenssim.batch.run_batch` (manifest, resume, local/Dask executors:
frames sharing one geometry render on one loaded scene), then measures every frame:
for each slanted-edge target (:mod:`lenssim.dof.targets`) the blur-disk diameter across its
four edges (:mod:`lenssim.dof.measure`) next to the thin-lens prediction
c = (f/N)·f·|z − z_f| / (z·(z_f − f)) / pitch, and writes ``dof.csv``, the contact sheet
``contact_sheet.png`` (:mod:`lenssim.dof.sheet`) and ``dof.png`` (:mod:`lenssim.dof.plot`).

A lens-system scene (``camera.model = "lens"``) is measured the same way; its
``predicted_px`` is then the paraxial thick-lens blur c = A·f·|z − z_f| / (z·(z_f − f/m_p))
(:mod:`lenssim.dof.thick`: EFL f, entrance pupil A, pupil magnification m_p, depths from the
entrance pupil, from the frame truth's ``lens.system``), its near/far limits those of that
blur, and ``thin_lens_px`` the thin lens of the same EFL and f-number, so the CSV shows where
thin-lens theory departs from the lens; ``pupil_magnification`` and ``efl_mm`` are filled for
lens frames only. For a thin-lens frame ``thin_lens_px`` equals ``predicted_px``.

With a diffraction stage (``[lens.diffraction] model = "airy"``, circular aperture; the frame
truth's ``diffraction`` entry gives each channel's wavelength and the working f-number
N = z′/D) every edge is fitted twice (:mod:`lenssim.dof.measure`): ``measured_px`` stays the
plain disk fit, now the total blur's disk-equivalent diameter, and ``measured_geometric_px``
is the geometric disk of a disk ⊗ Airy ⊗ pixel fit. The columns after ``efl_mm`` hold the
working f-number, the green (middle) channel's wavelength, its Airy diameter 2.44·λ·N (px and
mm), the quadrature combination √(c² + a²) of it with the geometric prediction, the geometric
part's error, measured total / combination − 1, and ``model_total_px``: what the plain disk fit
reads on an exact, noise-free c ⊗ Airy ⊗ pixel edge
(:func:`lenssim.dof.measure.disk_equivalent_diameter_px`), with measured / model − 1 (the
quadrature rule is a rule of thumb; this is the prediction of the total to hold the
measurement to). They are blank without diffraction (and for
a polygonal aperture, whose pattern is not the Airy pattern the fit models).

The acceptable CoC of the CSV and the plot is the sensor diagonal / 1500 unless given.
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
from lenssim.base.atomic import write_text
from lenssim.base.errors import ConfigError, UserError
from lenssim.base.outdir import preflight
from lenssim.base.schema import parse_literal
from lenssim.batch import engine, manifest, worker
from lenssim.batch import sweep as sweep_mod
from lenssim.camera.model import camera_from_truth
from lenssim.diffraction.optics import airy_diameter
from lenssim.dof import measure, pinhole, table, thick
from lenssim.dof import targets as tg
from lenssim.dof.measure import Diffraction
from lenssim.dof.measurement import CSV_COLUMNS, TargetMeasurement
from lenssim.dof.pinhole import optimum_summary, plot_optimum
from lenssim.dof.plot import plot_blur
from lenssim.dof.sheet import contact_sheet
from lenssim.dof.table import acceptable_coc_for

SWEEP_FILE = "dof_sweep.toml"
CSV_FILE = "dof.csv"
SHEET_FILE = "contact_sheet.png"
PLOT_FILE = "dof.png"
#: Blur below this many pixels is reported but not held to the 1 % agreement (the fit of a
#: nearly sharp edge is dominated by the pixel box).
MIN_TESTED_BLUR_PX = 2.0

#: The camera models the study measures.
DOF_MODELS = ("thinlens", "lens", "pinhole")


@dataclasses.dataclass
class FrameSpec:
    index: int
    name: str
    params: dict


def sweep_document(scene_path: Path, axes: dict, fixed: dict) -> dict:
    """The sweep (lenssim batch syntax, as a dict) for ``axes`` (key → list of values, first slowest)."""
    doc: dict[str, object] = {"scene": str(Path(scene_path).resolve()), "name": "dof_{index:03d}", "seeds": "fixed"}
    if fixed:
        doc["set"] = dict(fixed)
    if axes:
        doc["axes"] = [{"kind": "grid", "values": {k: list(v) for k, v in axes.items()}}]
    return doc


def render_frames(
    scene_path,
    axes: dict,
    fixed: dict,
    out_dir,
    *,
    workers: int = 1,
    scheduler: str | None = None,
    progress: str = "auto",
    stream=None,
) -> list[FrameSpec]:
    """Render the grid ``axes`` of ``scene_path`` into ``out_dir`` through the batch engine.

    A folder that already holds this same sweep is resumed (frames whose files match the
    manifest are kept); one that holds another sweep is refused. Returns the frames (in
    sweep order) that rendered; raises :class:`UserError` when none did.
    """
    import hashlib

    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise UserError(f"{out_dir}: exists and is not a folder")
    doc = sweep_document(Path(scene_path), axes, fixed)
    validate_sweep(doc)
    text = jsonfile.toml_text(doc, "written by `lenssim dof`: the frames of this DOF study (lenssim batch syntax)")

    preflight(out_dir)  # created and written once before anything renders (a refusal: OutputError, exit 1)
    sweep_path = out_dir / SWEEP_FILE
    has_batch = (out_dir / manifest.MANIFEST).exists()
    if has_batch and sweep_path.exists() and sweep_path.read_text() != text:
        raise UserError(f"{out_dir}: holds another DOF sweep ({SWEEP_FILE} differs); choose another -o")
    if has_batch and not sweep_path.exists():
        raise UserError(f"{out_dir}: holds a batch that is not a DOF study; choose another -o")
    if not sweep_path.exists() or sweep_path.read_text() != text:
        write_text(sweep_path, text)
    sweep = sweep_mod.from_dict(
        doc, source=str(sweep_path), base_dir=out_dir, sha256=hashlib.sha256(text.encode()).hexdigest()
    )  # as the file's own
    res = engine.run_batch(
        sweep, out_dir, workers=workers, scheduler=scheduler, resume=has_batch, progress=progress, stream=stream
    )
    records = manifest.read(out_dir / manifest.MANIFEST)
    frames = [FrameSpec(i, r["name"], r["params"]) for i, r in sorted(records.items()) if r.get("status") == "ok"]
    if res.failed:
        bad = [r for r in records.values() if r.get("status") != "ok"]
        msg = bad[0].get("error") if bad else "see manifest.jsonl"
        if not frames:
            raise UserError(f"no frame of the sweep rendered: {msg}")
        print(f"dof: {res.failed} frame(s) failed ({msg}); measuring the {len(frames)} that rendered", file=stream)
    return frames


def validate_sweep(doc: dict) -> None:
    """Check every frame of a sweep document before anything is rendered or written: a bad
    key or value raises :class:`UserError` naming it (exit 2), like ``lenssim render --set``."""

    try:
        sw = sweep_mod.from_dict(doc, source="--grid")
        sw.set_from_cli = tuple(sw.fixed)  # dof --set
        the_plan = engine.plan(sw)
    except ConfigError as exc:
        key = exc.key or ""
        if key.startswith("axes: "):  # a swept key that does not exist
            raise UserError(f"--grid {key[len('axes: ') :]}: {exc.message}") from None
        raise UserError(str(exc)) from None
    for f in the_plan.frames:
        if f.error:
            raise UserError(
                f"frame {f.index} "
                f"({', '.join(f'{k}={v}' for k, v in f.params.items() if k != 'render.seed')}): "
                f"{f.error}"
            )


@dataclasses.dataclass(frozen=True)
class FrameDiffraction:
    """A frame's Airy blur, as its truth records it: the wavelength (m) of every image channel and
    the working f-number N = z′/D the stage used (:mod:`lenssim.diffraction`)."""

    wavelengths_m: tuple
    working_f_number: float

    @property
    def green_wavelength_m(self) -> float:
        """The reported channel's wavelength: the middle one (G of R, G, B; the only one of one)."""
        return float(self.wavelengths_m[len(self.wavelengths_m) // 2])

    def model(self, pixel_pitch_m):
        """The :class:`lenssim.dof.measure.Diffraction` the ESF fit convolves with."""

        return Diffraction(tuple(float(w) * self.working_f_number for w in self.wavelengths_m), tuple(pixel_pitch_m))


def frame_diffraction(truth: dict) -> FrameDiffraction | None:
    """The :class:`FrameDiffraction` of a frame's truth JSON: its ``diffraction`` entry's working
    f-number and each channel's (mean) wavelength; None without the entry, with model "none",
    or a model whose blur is not the aperture's Airy pattern (only "airy" is measured so).
    A band-integrated channel is modelled at its mean wavelength."""
    entry = truth.get("diffraction") if isinstance(truth, dict) else None
    if not isinstance(entry, dict) or entry.get("model") != "airy" or not entry.get("channels"):
        return None
    shape = (entry.get("aperture") or {}).get("shape", "circle")
    if shape != "circle":
        return None  # a polygon's pattern is not the circular Airy pattern the fit models
    return FrameDiffraction(
        tuple(float(c["wavelength_m"]) for c in entry["channels"]), float(entry["working_f_number"])
    )


def measure_frame(
    image,
    camera,
    targets,
    frame: str = "",
    params: dict | None = None,
    coc_m: float | None = None,
    lens_optics=None,
    diffraction: FrameDiffraction | None = None,
) -> list[TargetMeasurement]:
    """Measure the blur of every target in one rendered frame of a thin-lens or lens-system camera.

    image: (H, W, C) linear radiance. camera: the frame's :class:`~lenssim.camera.model.Camera`
    (e.g. from its truth JSON). targets: :func:`lenssim.dof.targets.edge_targets` of its scene.
    lens_optics: for ``camera.model == "lens"``, its :class:`lenssim.dof.thick.LensOptics`
    (e.g. :func:`lenssim.dof.thick.from_truth`); default: from ``camera.lens_system``.
    The measured diameter is the mean over the target's edges that fit; the prediction is the
    thin-lens CoC (a lens system: the paraxial thick-lens CoC, :mod:`lenssim.dof.thick`) in
    pixels across each edge, averaged the same way; ``thin_lens_px`` likewise.
    diffraction: the frame's Airy blur (:func:`frame_diffraction` of its truth), or None. With it,
    each edge is fitted twice: the plain disk model gives ``measured_px`` (the total blur's
    disk-equivalent diameter), disk ⊗ Airy gives ``measured_geometric_px``; ``airy_px`` is the
    green channel's 2.44·λN across the edges.
    """

    if camera.model not in DOF_MODELS or camera.model == "pinhole":
        raise UserError(
            f"frame {frame}: this measures a thin-lens or lens-system frame (got {camera.model!r}; "
            "a pinhole frame: lenssim.dof.pinhole.measure_frame)"
        )
    f, n, s = camera.focal_length_m, camera.f_number, camera.focus_distance_m
    acc = acceptable_coc_for(camera, coc_m)
    optics = None
    if camera.model == "lens":
        optics = lens_optics
        if optics is None and camera.lens_system is not None:
            optics = thick.from_lens(camera.lens_system)
        if optics is None:
            raise UserError(f"frame {frame}: a lens-system frame needs its lens (the truth's lens.system)")
        f = optics.efl_m
    airy_m = math.nan
    if diffraction is not None:
        airy_model = diffraction.model(camera.pixel_pitch_m)
        airy_m = float(airy_diameter(diffraction.green_wavelength_m, diffraction.working_f_number))

    def diffraction_fields(geo, airy, model):
        if diffraction is None:
            return {}
        return {
            "model_total_px": float(np.mean(model)) if model else math.nan,
            "wavelength_m": diffraction.green_wavelength_m,
            "working_f_number": diffraction.working_f_number,
            "airy_m": airy_m,
            "airy_px": float(np.mean(airy)) if airy else airy_m / camera.pixel_pitch_m[0],
            "measured_geometric_px": float(np.mean(geo)) if geo else math.nan,
        }

    out = []
    for t in targets:
        v = tg.view(t, camera)
        if not v.depth_m > 0 or not v.inside_image(camera.width, camera.height):
            continue
        c_thin = float(thick.thin_lens_blur_m(v.depth_m, f, n, s))
        c = c_thin if optics is None else float(optics.blur_m(v.depth_m, s))
        meas, pred, pred_thin, geo, airy, model = [], [], [], [], [], []
        for a, b in v.edges():
            fit = measure.fit_edge(image, a, b, v.centre_px)
            if fit.ok:
                meas.append(fit.diameter_px)
                pred.append(2.0 * measure.predicted_radius_px(c, fit.normal, camera.pixel_pitch_m))
                pred_thin.append(2.0 * measure.predicted_radius_px(c_thin, fit.normal, camera.pixel_pitch_m))
                if diffraction is not None:
                    airy.append(2.0 * measure.predicted_radius_px(airy_m, fit.normal, camera.pixel_pitch_m))
                    gfit = measure.fit_edge(image, a, b, v.centre_px, diffraction=airy_model)
                    if gfit.ok:
                        geo.append(gfit.diameter_px)
                    model.append(
                        measure.disk_equivalent_diameter_px(
                            0.5 * pred[-1], fit.normal, airy_model, float(np.linalg.norm(np.subtract(b, a)))
                        )
                    )
        if optics is None:
            near, far = table.near_limit(s, f, n, acc), table.far_limit(s, f, n, acc)
        else:
            near, far = optics.near_limit_m(s, acc), optics.far_limit_m(s, acc)
        out.append(
            TargetMeasurement(
                frame=frame,
                params=dict(params or {}),
                target=t.name,
                depth_m=v.depth_m,
                tilt_deg=v.tilt_deg,
                focal_length_m=f,
                f_number=n,
                focus_m=s,
                pixel_pitch_m=tuple(camera.pixel_pitch_m),
                predicted_px=float(np.mean(pred)) if pred else c / camera.pixel_pitch_m[0],
                measured_px=float(np.mean(meas)) if meas else math.nan,
                edge_std_px=float(np.std(meas)) if meas else math.nan,
                edges=len(meas),
                coc_m=c,
                acceptable_coc_m=acc,
                near_m=near,
                far_m=far,
                thin_lens_px=float(np.mean(pred_thin)) if pred_thin else c_thin / camera.pixel_pitch_m[0],
                lens_optics=optics,
                **diffraction_fields(geo, airy, model),
            )
        )
    return out


def measure_outputs(
    out_dir, frames: list[FrameSpec], scene_path, fixed: dict, coc_m: float | None = None
) -> list[TargetMeasurement]:
    """Measure the rendered frames in ``out_dir`` (their EXR and truth JSON)."""
    import json

    base = worker.base_scene(str(Path(scene_path).resolve()), fixed)
    rows = []
    for fr in frames:
        truth = json.loads((Path(out_dir) / f"{fr.name}.json").read_text())
        channels, _ = exr.read_exr(Path(out_dir) / f"{fr.name}.exr")
        image = channels.get("RGB")
        if image is None:
            image = next(iter(channels.values()))
        scene = worker.frame_scene(base, {"index": fr.index, "name": fr.name, "params": fr.params})
        targets = tg.edge_targets(scene)
        points = tg.point_targets(scene) if scene.camera.model == "pinhole" else []
        if not targets and not points:
            raise UserError(f'{scene_path}: no slanted-edge targets (emissive rectangles named "edge…")')
        params = {k: v for k, v in fr.params.items() if k != "render.seed"}
        camera = camera_from_truth(truth)
        if camera.model == "pinhole":  # the pinhole study (lenssim.dof.pinhole)
            rows += pinhole.measure_frame(image, camera, targets, truth, fr.name, params, coc_m, points)
            continue
        optics = None
        if camera.model == "lens":
            optics = thick.from_truth(truth.get("lens", {}).get("system", {}), f"{fr.name}.json")
        rows += measure_frame(image, camera, targets, fr.name, params, coc_m, optics, frame_diffraction(truth))
    return rows


def write_csv(path, rows: list[TargetMeasurement]) -> None:

    buf = _io.StringIO()
    w = csv.DictWriter(buf, fieldnames=CSV_COLUMNS, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow(r.csv_row())
    write_text(path, buf.getvalue())


def read_csv(path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def summary(rows: list[TargetMeasurement], min_blur_px: float = MIN_TESTED_BLUR_PX) -> str:
    if any(math.isfinite(r.pinhole_diameter_m) for r in rows):
        return optimum_summary(rows) or (
            f"{len(rows)} pinhole target measurements (3 diameters or more find the optimum)"
        )
    tested = [r for r in rows if r.predicted_px > min_blur_px and math.isfinite(r.measured_px)]
    if not tested:
        return f"no target blurred more than {min_blur_px:g} px"
    if any(r.has_diffraction for r in rows):
        return diffraction_summary(rows, min_blur_px)
    errs = np.array([abs(r.error_pct) for r in tested])
    return (
        f"{len(tested)} target measurements with blur > {min_blur_px:g} px: |measured/predicted − 1| "
        f"mean {errs.mean():.2f} %, max {errs.max():.2f} %"
    )


def diffraction_summary(rows: list[TargetMeasurement], min_blur_px: float = MIN_TESTED_BLUR_PX) -> str:
    """With diffraction: the geometric part (disk ⊗ Airy fit) vs the geometric prediction, over the
    targets whose geometric blur exceeds ``min_blur_px``, and the measured total (the plain disk
    fit) / √(c² + a²) over all."""
    geo = [
        abs(r.geometric_error_pct)
        for r in rows
        if r.predicted_px > min_blur_px and math.isfinite(r.geometric_error_pct)
    ]
    ratio = [r.measured_px / r.combined_px for r in rows if r.has_diffraction and math.isfinite(r.measured_px)]
    parts = []
    if geo:
        parts.append(
            f"geometric part of {len(geo)} target measurements with c > {min_blur_px:g} px: "
            f"|measured/predicted − 1| mean {np.mean(geo):.2f} %, max {np.max(geo):.2f} %"
        )
    if ratio:
        parts.append(f"measured total / √(c² + (2.44λN)²) {np.min(ratio):.3f}–{np.max(ratio):.3f} over {len(ratio)}")
    return "; ".join(parts) or "no target measured"


def run_study(
    scene_path,
    axes: dict,
    fixed: dict,
    out_dir=None,
    *,
    coc_m: float | None = None,
    plot: bool = True,
    sheet: bool = True,
    workers: int = 1,
    scheduler: str | None = None,
    progress: str = "auto",
    stream=None,
) -> dict:
    """Render, measure and write ``dof.csv`` (+ contact sheet, + plot) into ``out_dir`` (None:
    ``renders/<scene name>_dof``, the name as validated with the fixed overrides). Returns the
    paths and rows."""
    fixed = {**fixed, "render.outputs": ["exr", "png"]}  # measured from the EXR, the contact sheet from the PNG
    scene = check_scene(scene_path, fixed, axes)
    out_dir = Path(out_dir) if out_dir is not None else default_output(scene.name)
    frames = render_frames(
        scene_path, axes, fixed, out_dir, workers=workers, scheduler=scheduler, progress=progress, stream=stream
    )
    rows = measure_outputs(out_dir, frames, scene_path, fixed, coc_m)
    files = {"csv": out_dir / CSV_FILE}
    write_csv(files["csv"], rows)
    if sheet:
        files["sheet"] = out_dir / SHEET_FILE
        contact_sheet(
            [out_dir / f"{f.name}.png" for f in frames],
            [f.params for f in frames],
            list(axes),
            files["sheet"],
            title=f"{Path(scene_path).name}: depth of field",
        )
    if plot:
        files["plot"] = out_dir / PLOT_FILE
        if any(math.isfinite(r.pinhole_diameter_m) for r in rows):
            plot_optimum(rows, files["plot"])
        else:
            plot_blur(rows, files["plot"])
    return {"files": files, "rows": rows, "frames": frames}


def default_output(scene_name: str) -> Path:
    """The study's folder when ``-o`` is not given: ``renders/<scene name>_dof``."""
    return Path("renders") / f"{scene_name}_dof"


def check_scene(scene_path, fixed: dict, axes: dict):
    """Before anything renders: the scene loads with the fixed overrides (an error names
    ``--set``), has a thin-lens or lens-system camera (unless an axis sweeps ``camera.model``)
    and slanted-edge targets to measure. Returns the loaded scene."""

    scene = scene_mod.load(scene_path, values=fixed)
    if scene.camera.model not in DOF_MODELS and "camera.model" not in axes:
        raise UserError(
            f'{scene_path}: camera.model: the DOF study needs "thinlens", "lens" or "pinhole" '
            f"(got {scene.camera.model!r})"
        )
    if (
        scene.camera.model == "pinhole"
        and not scene.camera.pinhole_diameter_m
        and "camera.pinhole_diameter_mm" not in axes
        and "camera.model" not in axes
    ):
        raise UserError(
            f"{scene_path}: camera.model: an ideal pinhole (camera.pinhole_diameter_mm = 0) has no blur to "
            'measure: the DOF study needs "thinlens" or "lens", or a finite pinhole'
        )
    if scene.camera.model == "pinhole" and tg.point_targets(scene) and tg.edge_targets(scene):
        raise UserError(
            f"{scene_path}: objects: point targets need a scene without slanted edges (the point's flux "
            "is the frame's sum: put edges and points in different scenes)"
        )
    if not tg.edge_targets(scene) and not (scene.camera.model == "pinhole" and tg.point_targets(scene)):
        raise UserError(
            f'{scene_path}: objects: no slanted-edge targets to measure (emissive rectangles, named "edge…")'
        )
    return scene


def parse_floats(text: str, flag: str, positive: bool = True, maximum: float = math.inf) -> list[float]:
    """``"1.4,2.8"`` → [1.4, 2.8]; a bad item (not a finite number, not > 0 when ``positive``, above
    ``maximum``, listed twice) raises UserError naming ``flag``."""
    out = []
    for item in str(text).split(","):
        item = item.strip()
        try:
            v = float(item)
        except ValueError:
            raise UserError(
                f"{flag}: {item!r} is not a number (expected a comma-separated list, e.g. 1.4,2.8)"
            ) from None
        if not math.isfinite(v) or (positive and v <= 0):
            raise UserError(f"{flag}: values must be positive numbers (got {item})")
        if v > maximum:
            raise UserError(f"{flag}: values must be <= {maximum:g} (got {item})")
        if v in out:
            raise UserError(f"{flag}: {item} is listed twice (each value renders once)")
        out.append(v)
    if not out:
        raise UserError(f"{flag}: needs at least one value")
    return out


def parse_grid(items: list[str]) -> dict:
    """``["camera.aperture_blades=0,5,7"]`` → {key: [typed values]} (TOML literals, ``,``-split)."""

    out: dict = {}
    for item in items or []:
        if "=" not in item:
            raise UserError(f"--grid: expected KEY=v1,v2,... (got {item!r})")
        key, text = item.split("=", 1)
        key = key.strip()
        if not key:
            raise UserError(f"--grid: empty key in {item!r}")
        lit = parse_literal(text, "--grid", key) if text.strip().startswith("[") else None
        if isinstance(lit, list):
            values = lit
        else:
            values = []
            for part in text.split(","):
                part = part.strip()
                if not part:
                    raise UserError(f"--grid {key}: empty value in {text!r}")
                v = parse_literal(part, "--grid", key)
                values.append(part if v is None else v)
        if key in out:
            raise UserError(f"--grid {key}: given twice")
        seen = []
        for v in values:
            if v in seen:
                raise UserError(f"--grid {key}: {v!r} is listed twice (each value renders once)")
            seen.append(v)
        out[key] = values
    return out


def check_plot_available() -> None:
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        raise UserError(
            "dof.png needs matplotlib, which is not installed: pip install matplotlib "
            "(or pip install 'lenssim[plot]'); or pass --no-plot"
        ) from None
