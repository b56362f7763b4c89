"""The pinhole study: a finite pinhole's blur measured on slanted edges, next to its geometric
shadow, its Airy disk and Rayleigh's optimum, and the metric in which the optimum is found.

``lenssim dof --grid camera.pinhole_diameter_mm=…`` on a pinhole scene (``scenes/pinhole_study.toml``)
measures each frame's targets (:func:`measure_frame`): the geometric blur d·(1 + z′/z)
(:func:`lenssim.diffraction.optics.pinhole_geometric_blur`) is ``predicted_px``, the working
f-number N = z′/d, the Airy diameter 2.44·λN (``airy_px``), Rayleigh's d = 1.9·√(z′λ)
(``rayleigh_mm``), the disk-equivalent diameter of the plain edge fit (``measured_px``), and the
**10–90 % edge rise** (``edge_rise_px``).

Why the 10–90 % rise: it is the edge-profile sharpness figure of ISO 12233 (the slanted-edge
method's ESF; the "rise distance" of Imatest and of Young, Appl. Opt. 10 (1971) 2763, who judged
pinholes by their edge response), it is defined for any PSF (the disk fit assumes a disk), and its
minimum over d is the sharpest pinhole by that criterion. The criterion matters: the exact
Fresnel PSF is sharpest at 1.72·√(fλ) by peak irradiance per flux, near 2.1 by FWHM and lower
by edge widths (:mod:`lenssim.diffraction.fresnel`); Rayleigh's 1.9·√(fλ) is one of them, not a
law. ``model_edge_rise_px`` is the same figure computed, without rendering, from the PSF the
frame's truth records (fresnel: the Fresnel OTF; airy: the geometric disk's OTF × the Airy OTF;
none: the disk), box-integrated over the pixel across the edge: the measurement is held to it,
and its minimum is the metric's own optimum.

**The definition of a point's image** (Rayleigh's own criterion: "On pin-hole photography",
Phil. Mag. 31 (1891) 87–99, judged the opening by the brightness at the centre of a point's
image for a given flux, i.e. the definition / Strehl-like figure): a point target (an emissive
object named ``point…``, :func:`lenssim.dof.targets.point_targets`, whose image falls inside one
pixel, in a frame of its own on a black background) gives the **peak irradiance per unit flux**
(``peak_per_flux_mm2``, :func:`measure_point`: the mean irradiance over the pixel the point's
image is centred in, divided by the point's flux in the frame, the frame's sum: the light the PSF spreads beyond the
frame leaves it, as on a sensor) and its **disk-equivalent diameter** D_eq = 2/√(π·peak) (``d_eq_um``: the
diameter of a uniform disk with the same peak per flux, :func:`lenssim.dof.measurement.disk_equivalent_diameter_m`: the
PSF's equivalent area flux/peak, Bracewell's equivalent width ∫f/f(0) in two dimensions, as a disk's
diameter; Bracewell, *The Fourier Transform and Its Applications*, ch. 8), next to the
exact Fresnel PSF's, box-integrated over the same pixel at the same offset (``model_…``,
:func:`model_point_peak`). Its optimum (:func:`optimum` on D_eq with ``log_d``) is
d = 1.7228·√(λ z_eff) (:data:`lenssim.diffraction.fresnel.PEAK_OPTIMUM_FACTOR`, tan x = 2x), 9.3 %
below Rayleigh's rounded 1.9 for a distant point (1/z_eff = 1/z′ + 1/z: −10.1 % against
1.9·√(z′λ) at 3 m with z′ = 50 mm: 1.708·√(z′λ)); pixels ≤ 10 µm keep the pixel integration's
shift of it to 0.1 % (40 µm: −1.5 %). A point inside one pixel is rendered into that pixel and
the stage gives it the PSF's value at the pixel's centre, not its mean over the pixel (the stage
takes the render's box filter as the pixel integration): the measured peak lies 0.2–0.7 % above the
model's at 10 µm (scenes/pinhole_definition.toml).
"""

from __future__ import annotations

import math

import numpy as np

from lenssim.base.atomic import atomic_path
from lenssim.diffraction import fresnel, optics
from lenssim.diffraction.psf import ChannelSpectrum
from lenssim.dof import measure
from lenssim.dof import targets as tg
from lenssim.dof.measurement import TargetMeasurement, disk_equivalent_diameter_m
from lenssim.dof.table import acceptable_coc_for

#: ESF level crossings of the rise distance.
RISE_LEVELS = (0.1, 0.9)
#: Model ESF grid step (px) and period (px) of its FFT.
MODEL_STEP_PX = 0.01
MODEL_PERIOD_PX = 1024.0


def frame_otf(truth: dict, camera, depth_m: float):
    """The radial OTF (callable on |ν| in cycles/m) of the frame's blur of a point at ``depth_m``:
    the green channel's as its truth's ``diffraction`` entry applied it ("fresnel": Fresnel PSF,
    rays from the centre; "airy": the rays' disk d·(1 + z′/z) × the Airy OTF; none: the disk)."""

    d, zp = camera.pinhole_diameter_m, camera.sensor_distance_m
    entry = truth.get("diffraction") or {}
    model = entry.get("model", "none")
    if model in ("fresnel", "airy") and entry.get("channels"):
        ch = entry["channels"][len(entry["channels"]) // 2]
        lam = float(ch["wavelength_m"])
        spec = ChannelSpectrum((lam,), (1.0,))
    if model == "fresnel":
        z = entry.get("object_distance_m")
        otf = fresnel.FresnelOTF(spec, d, zp, math.inf if z is None else float(z))
        return lambda nu: otf(nu, 0.0), model
    blur = float(optics.pinhole_geometric_blur(d, zp, depth_m))

    def disk(nu):
        from scipy.special import j1

        x = np.pi * blur * np.abs(nu)
        return np.where(x < 1e-12, 1.0, 2.0 * j1(np.maximum(x, 1e-12)) / np.maximum(x, 1e-12))

    if model == "airy":
        n = zp / d
        return lambda nu: disk(nu) * optics.circular_mtf(nu, lam, n), model
    return disk, "none"


def model_esf(otf_radial, pitch_m: float, normal, half_width_px: float):
    """(x px, ESF) across an edge with unit normal ``normal`` (pixel frame) of a PSF with radial OTF
    ``otf_radial`` (cycles/m), box-integrated over square pixels of ``pitch_m``: the LSF's spectrum
    is OTF(ν)·sinc(n_x ν)·sinc(n_y ν) (ν in cycles/px); ESF = its integral, 0 → 1."""
    h = MODEL_STEP_PX
    n = int(MODEL_PERIOD_PX / h)
    nu = np.fft.rfftfreq(n, h)  # cycles/px
    spec = otf_radial(nu / pitch_m) * np.sinc(abs(normal[0]) * nu) * np.sinc(abs(normal[1]) * nu)
    lsf = np.fft.fftshift(np.fft.irfft(spec, n)) / h
    x = (np.arange(n) - n // 2) * h
    esf = np.cumsum(lsf) * h
    keep = np.abs(x) <= half_width_px
    return x[keep], esf[keep]


def rise_distance(x, esf, lo=None, hi=None, levels=RISE_LEVELS) -> float:
    """The distance (units of x) between the ESF's first crossings of the two ``levels`` of the
    way from ``lo`` to ``hi`` (default: the mean of its first and last 2 % of samples)."""
    x, esf = np.asarray(x, np.float64), np.asarray(esf, np.float64)
    k = max(1, len(x) // 50)
    lo = float(np.mean(esf[:k])) if lo is None else lo
    hi = float(np.mean(esf[-k:])) if hi is None else hi
    e = (esf - lo) / (hi - lo)
    out = []
    for level in levels:
        i = int(np.argmax(e >= level))
        if i == 0:
            return math.nan
        out.append(x[i - 1] + (level - e[i - 1]) / (e[i] - e[i - 1]) * (x[i] - x[i - 1]))
    return float(out[1] - out[0])


def measured_esf(image, fit, a, b, half_width_px: float, bin_px: float = 0.1):
    """The super-sampled ESF of one edge (ISO 12233): pixel values binned by their signed distance
    across the fitted edge (``fit``: its :class:`lenssim.dof.measure.EdgeFit`), in the middle half
    of the edge's length. Returns (bin centres px, mean values)."""
    img = np.asarray(image, np.float64)
    if img.ndim == 3:
        img = img.mean(axis=2)
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    length = float(np.linalg.norm(b - a))
    t = (b - a) / length
    nn = np.asarray(fit.normal, np.float64)
    mid = a + 0.5 * (b - a)
    h, w = img.shape
    vv, uu = np.mgrid[0:h, 0:w]
    p = np.stack([uu.ravel(), vv.ravel()], 1).astype(np.float64)
    rel = p - mid
    across = rel @ nn - fit.offset_px
    along = rel @ t
    keep = (np.abs(along) <= 0.25 * length) & (np.abs(across) <= half_width_px)
    xs, vals = across[keep], img.ravel()[keep]
    edges = np.arange(-half_width_px, half_width_px + bin_px / 2, bin_px)
    idx = np.digitize(xs, edges) - 1
    nb = len(edges) - 1
    sums = np.bincount(idx, vals, minlength=nb)[:nb]
    counts = np.bincount(idx, minlength=nb)[:nb]
    ok = counts > 0
    centres = 0.5 * (edges[:-1] + edges[1:])
    return centres[ok], sums[ok] / counts[ok]


def _mean_or_nan(values) -> float:
    """The mean of ``values`` (NaNs left out), or NaN when there are none."""
    return float(np.nanmean(values)) if values else math.nan


def measure_frame(
    image,
    camera,
    targets,
    truth: dict,
    frame: str = "",
    params: dict | None = None,
    coc_m: float | None = None,
    points=(),
) -> list:
    """The study's rows (:class:`lenssim.dof.measurement.TargetMeasurement`) of one pinhole frame: its
    slanted edges ``targets``, then its point targets ``points`` (:func:`measure_points`)."""

    d, zp = float(camera.pinhole_diameter_m or 0.0), camera.sensor_distance_m
    pitch = tuple(camera.pixel_pitch_m)
    entry = truth.get("diffraction") or {}
    chans = entry.get("channels") or []
    lam = float(chans[len(chans) // 2]["wavelength_m"]) if chans else 550e-9
    n = zp / d if d > 0 else math.inf
    airy_m = float(optics.airy_diameter(lam, n)) if (chans and d > 0) else math.nan
    acc = acceptable_coc_for(camera, coc_m)
    out = []
    for t in targets:
        v = tg.view(t, camera)
        if not v.depth_m > 0 or not v.inside_image(camera.width, camera.height):
            continue
        c = float(optics.pinhole_geometric_blur(d, zp, v.depth_m))
        otf, _ = frame_otf(truth, camera, v.depth_m) if d > 0 else (None, None)
        meas, pred, airy, rise, model_rise = [], [], [], [], []
        for a, b in v.edges():
            fit = measure.fit_edge(image, a, b, v.centre_px)
            if not fit.ok:
                continue
            meas.append(fit.diameter_px)
            pred.append(2.0 * measure.predicted_radius_px(c, fit.normal, pitch))
            airy.append(2.0 * measure.predicted_radius_px(airy_m, fit.normal, pitch))
            half = 0.5 * max(fit.diameter_px, 1.0) + 6.0
            xm, em = measured_esf(image, fit, a, b, half)
            rise.append(rise_distance(xm, em))
            if otf is not None:
                xs, es = model_esf(otf, pitch[0], fit.normal, half)
                model_rise.append(rise_distance(xs, es))
        out.append(
            TargetMeasurement(
                frame=frame,
                params=dict(params or {}),
                target=t.name,
                depth_m=v.depth_m,
                tilt_deg=v.tilt_deg,
                focal_length_m=zp,
                f_number=n,
                focus_m=math.nan,
                pixel_pitch_m=pitch,
                predicted_px=_mean_or_nan(pred) if pred else c / pitch[0],
                measured_px=_mean_or_nan(meas),
                edge_std_px=float(np.std(meas)) if meas else math.nan,
                edges=len(meas),
                coc_m=c,
                acceptable_coc_m=acc,
                near_m=math.nan,
                far_m=math.nan,
                thin_lens_px=math.nan,
                wavelength_m=lam if chans else math.nan,
                working_f_number=n if chans else math.nan,
                airy_px=_mean_or_nan(airy) if chans else math.nan,
                airy_m=airy_m,
                pinhole_diameter_m=d,
                rayleigh_m=float(optics.rayleigh_pinhole_diameter(zp, lam)),
                edge_rise_px=_mean_or_nan(rise),
                model_edge_rise_px=_mean_or_nan(model_rise),
            )
        )
    return out + measure_points(image, camera, points, truth, frame, params, acc)


def measure_point(image, camera, target, channel: int = 1):
    """(peak per flux m⁻², offset px (dx, dy) of the pixel's centre from the point's image, depth m)
    of a point target (:class:`lenssim.dof.targets.PointTarget`) in a frame holding only its light:
    the value of the pixel nearest the point's chief-ray image divided by the frame's sum (the
    point's flux) and by the pixel area. ``channel``: the (H, W, C) image's channel (the green)."""
    img = np.asarray(image, np.float64)
    if img.ndim == 3:
        img = img[..., min(channel, img.shape[2] - 1)]
    depth = float(camera.to_camera(target.centre_world[None])[0][2])
    u, v = (float(c) for c in camera.project(target.centre_world[None])[0])
    i, j = int(round(v)), int(round(u))
    h, w = img.shape
    flux = float(img.sum())
    if not (depth > 0 and 0 <= i < h and 0 <= j < w and flux > 0):
        return math.nan, (math.nan, math.nan), depth
    px, py = (float(p) for p in camera.pixel_pitch_m)
    return float(img[i, j]) / (flux * px * py), (j - u, i - v), depth


def model_point_peak(truth: dict, camera, offset_px, subsamples: int = 16, image_point_px=None) -> float:
    """The exact Fresnel PSF (the frame's green channel, its truth's ``object_distance_m``) per unit
    flux, box-integrated over the pixel whose centre lies ``offset_px`` (dx, dy) from the point's
    image (midpoint rule, ``subsamples``² nodes), in m⁻²; with ``image_point_px`` (u, v), per unit
    flux in the frame (:func:`frame_energy_fraction`), as :func:`measure_point` measures it. NaN
    unless the frame's model is "fresnel"."""

    entry = truth.get("diffraction") or {}
    chans = entry.get("channels") or []
    d = float(camera.pinhole_diameter_m or 0.0)
    if entry.get("model") != "fresnel" or not chans or d <= 0 or not all(map(math.isfinite, offset_px)):
        return math.nan
    lam = float(chans[len(chans) // 2]["wavelength_m"])
    z = entry.get("object_distance_m")
    z = math.inf if z is None else float(z)
    px, py = (float(p) for p in camera.pixel_pitch_m)
    o = (np.arange(subsamples) + 0.5) / subsamples - 0.5
    xx, yy = np.meshgrid((o + offset_px[0]) * px, (o + offset_px[1]) * py)
    r = np.hypot(xx, yy)
    peak = float(np.mean(fresnel.irradiance_per_flux(r, lam, d, camera.sensor_distance_m, z)))
    return peak / frame_energy_fraction(
        camera, image_point_px, lambda r_m: fresnel.irradiance_per_flux(r_m, lam, d, camera.sensor_distance_m, z)
    )


def frame_energy_fraction(camera, image_point_px, psf_per_flux, subsamples: int = 2) -> float:
    """The share of a PSF's energy that lands in the frame: ``psf_per_flux`` (radius m → m⁻², a
    circular PSF integrating to 1) centred on ``image_point_px`` (u, v) px, integrated over the
    camera's width × height pixels (midpoint rule, ``subsamples``² nodes per pixel). A frame's
    sum is this share of the point's flux (the light spread beyond the frame leaves it)."""
    if image_point_px is None:
        return 1.0
    px, py = (float(p) for p in camera.pixel_pitch_m)
    o = (np.arange(subsamples) + 0.5) / subsamples - 0.5
    xs = ((np.arange(camera.width)[:, None] + o[None]).ravel() - image_point_px[0]) * px
    ys = ((np.arange(camera.height)[:, None] + o[None]).ravel() - image_point_px[1]) * py
    r = np.hypot(xs[None, :], ys[:, None])
    return float(np.sum(psf_per_flux(r)) * px * py / subsamples**2)


def measure_points(image, camera, points, truth: dict, frame: str, params: dict | None, acc: float) -> list:
    """The study's rows of the point targets of one pinhole frame (the definition: peak per flux)."""

    d, zp = float(camera.pinhole_diameter_m or 0.0), camera.sensor_distance_m
    pitch = tuple(camera.pixel_pitch_m)
    chans = (truth.get("diffraction") or {}).get("channels") or []
    lam = float(chans[len(chans) // 2]["wavelength_m"]) if chans else 550e-9
    n = zp / d if d > 0 else math.inf
    out = []
    for t in points:
        peak, offset, depth = measure_point(image, camera, t, len(chans) // 2 if chans else 1)
        if not depth > 0:
            continue
        c = float(optics.pinhole_geometric_blur(d, zp, depth))
        out.append(
            TargetMeasurement(
                frame=frame,
                params=dict(params or {}),
                target=t.name,
                depth_m=depth,
                tilt_deg=0.0,
                focal_length_m=zp,
                f_number=n,
                focus_m=math.nan,
                pixel_pitch_m=pitch,
                predicted_px=c / pitch[0],
                measured_px=math.nan,
                edge_std_px=math.nan,
                edges=0,
                coc_m=c,
                acceptable_coc_m=acc,
                near_m=math.nan,
                far_m=math.nan,
                wavelength_m=lam if chans else math.nan,
                working_f_number=n if chans else math.nan,
                airy_px=float(optics.airy_diameter(lam, n)) / pitch[0] if (chans and d > 0) else math.nan,
                airy_m=float(optics.airy_diameter(lam, n)) if (chans and d > 0) else math.nan,
                pinhole_diameter_m=d,
                rayleigh_m=float(optics.rayleigh_pinhole_diameter(zp, lam)),
                peak_per_flux_m2=peak,
                model_peak_per_flux_m2=model_point_peak(
                    truth, camera, offset, image_point_px=camera.project(t.centre_world[None])[0]
                ),
            )
        )
    return out


def optimum(diameters_m, values, log_d: bool = False) -> float:
    """The diameter (m) minimising ``values`` over a grid: the vertex of the parabola through the
    smallest value and its two neighbours (the grid's end point if the minimum lies there), in d
    or, with ``log_d``, in ln d (for a figure like D_eq that rises steeply on the large side)."""
    if log_d:
        return float(np.exp(optimum(np.log(np.asarray(diameters_m, np.float64)), values)))
    d = np.asarray(diameters_m, np.float64)
    y = np.asarray(values, np.float64)
    order = np.argsort(d)
    d, y = d[order], y[order]
    i = int(np.nanargmin(y))
    if i == 0 or i == len(d) - 1:
        return float(d[i])
    x0, x1, x2 = d[i - 1 : i + 2]
    y0, y1, y2 = y[i - 1 : i + 2]
    den = (x0 - x1) * (x0 - x2) * (x1 - x2)
    aa = (x2 * (y1 - y0) + x1 * (y0 - y2) + x0 * (y2 - y1)) / den
    bb = (x2 * x2 * (y0 - y1) + x1 * x1 * (y2 - y0) + x0 * x0 * (y1 - y2)) / den
    return float(-bb / (2 * aa)) if aa > 0 else float(x1)


def optimum_summary(rows) -> str:
    """One line per target: the measured and the model's optimum diameter vs Rayleigh's (an edge:
    by the 10–90 % rise; a point: by the definition, D_eq minimised in ln d)."""
    by_target: dict = {}
    for r in rows:
        if math.isfinite(getattr(r, "pinhole_diameter_m", math.nan)) and r.pinhole_diameter_m > 0:
            by_target.setdefault(r.target, []).append(r)
    lines = []
    for name, rs in by_target.items():
        if len(rs) < 3:
            continue
        d = [r.pinhole_diameter_m for r in rs]
        ray = rs[0].rayleigh_m
        root = ray / 1.9
        if any(math.isfinite(r.peak_per_flux_m2) for r in rs):  # a point target: the definition
            best = optimum(d, disk_equivalent_diameter_m([r.peak_per_flux_m2 for r in rs]), log_d=True)
            best_model = optimum(d, disk_equivalent_diameter_m([r.model_peak_per_flux_m2 for r in rs]), log_d=True)
            lines.append(
                f"{name}: sharpest pinhole by the definition (peak irradiance per flux of a point's image, "
                f"D_eq = 2/√(π·peak)) {best * 1e3:.4g} mm ({best / root:.3g}·√(fλ)), model "
                f"{best_model * 1e3:.4g} mm; Rayleigh 1.9·√(fλ) = {ray * 1e3:.4g} mm "
                f"(measured / Rayleigh {best / ray:.3f})"
            )
            continue
        best = optimum(d, [r.edge_rise_px for r in rs])
        best_model = optimum(d, [r.model_edge_rise_px for r in rs])
        lines.append(
            f"{name}: sharpest pinhole by the 10-90 % edge rise {best * 1e3:.4g} mm "
            f"({best / root:.3g}·√(fλ)), model {best_model * 1e3:.4g} mm; Rayleigh 1.9·√(fλ) = "
            f"{ray * 1e3:.4g} mm (measured / Rayleigh {best / ray:.3f})"
        )
    return "\n".join(lines)


def plot_optimum(rows, path) -> None:
    """``dof.png`` of a pinhole study: per target the measured 10–90 % edge rise (a point: D_eq)
    and the model's against d, the geometric blur d·(1 + z′/z), the Airy diameter 2.44·λN and Rayleigh's d."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    by_target: dict = {}
    for r in rows:
        if math.isfinite(r.pinhole_diameter_m) and r.pinhole_diameter_m > 0:
            by_target.setdefault(r.target, []).append(r)
    for name, rs in by_target.items():
        rs = sorted(rs, key=lambda r: r.pinhole_diameter_m)
        d = np.array([r.pinhole_diameter_m for r in rs]) * 1e3
        if any(math.isfinite(r.peak_per_flux_m2) for r in rs):  # a point target: D_eq in px
            p = rs[0].pixel_pitch_m[0]
            ax.plot(
                d,
                disk_equivalent_diameter_m([r.peak_per_flux_m2 for r in rs]) / p,
                "s",
                label=f"{name}: measured D_eq = 2/√(π·peak per flux)",
            )
            ax.plot(
                d,
                disk_equivalent_diameter_m([r.model_peak_per_flux_m2 for r in rs]) / p,
                "-",
                label=f"{name}: D_eq of the exact PSF ⊗ pixel",
            )
        else:
            ax.plot(d, [r.edge_rise_px for r in rs], "o", label=f"{name}: measured 10–90 % edge rise")
            ax.plot(d, [r.model_edge_rise_px for r in rs], "-", label=f"{name}: exact PSF ⊗ pixel")
        ax.plot(d, [r.predicted_px for r in rs], ":", label="geometric d(1 + z′/z)")
        ax.plot(d, [r.airy_px for r in rs], "--", label="Airy 2.44 λN")
    if rows:
        ax.axvline(rows[0].rayleigh_m * 1e3, color="grey", lw=1, label="Rayleigh 1.9 √(fλ)")
    ax.set_xlabel("pinhole diameter d (mm)")
    ax.set_ylabel("blur (px)")
    ax.set_title("pinhole study: blur against the opening")
    ax.legend(fontsize=7)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
