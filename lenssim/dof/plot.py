"""``dof.png``: measured blur diameters vs depth over the thin-lens prediction (matplotlib).

One colour per f-number; one line style per focus distance (and focal length); measured
points as markers over the predicted curve c(z)/pitch; the acceptable CoC as a horizontal
line; the near and far limits of acceptable sharpness of each curve as short vertical ticks
where the curve crosses that line (dotted vertical lines to the axis).
Lens-system frames (``camera.model = "lens"``) draw their paraxial thick-lens prediction
(:mod:`lenssim.dof.thick`) as the curve and the thin lens of the same EFL and f-number as a
thin, pale curve of the same colour and style, so the measured points sit against both.
With a diffraction stage (rows with ``airy_px``) a second panel plots blur against the
f-number, one colour per target: the measured total blur (the plain disk fit, circles) and
the measured geometric part (the disk ⊗ Airy fit, crosses) over the geometric prediction c,
the Airy diameter 2.44·λN (green channel), their combination √(c² + a²) and the disk-equivalent
diameter of the exact model c ⊗ Airy ⊗ pixel (``model_total_px``).
matplotlib is an optional dependency (``pip install matplotlib``).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from lenssim.base.atomic import atomic_path
from lenssim.camera import thinlens
from lenssim.dof.thick import thin_lens_blur_m


def plot_blur(rows, out_path, title: str | None = None) -> Path:
    """Plot :class:`lenssim.dof.measurement.TargetMeasurement` rows into ``out_path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curves: dict = {}
    for r in rows:
        key = (r.focal_length_m, r.f_number, r.focus_m, r.pixel_pitch_m, getattr(r, "lens_optics", None))
        curves.setdefault(key, []).append(r)
    any_lens = any(k[4] is not None for k in curves)
    f_numbers = sorted({k[1] for k in curves})
    cmap = plt.get_cmap("viridis")
    colours = {n: cmap(0.9 * i / max(1, len(f_numbers) - 1)) for i, n in enumerate(f_numbers)}
    styles = ["-", "--", "-.", ":"]
    focus_keys = sorted({(k[0], k[2]) for k in curves})
    depths = np.array([r.depth_m for r in rows]) if rows else np.array([1.0])
    zmin, zmax = max(1e-3, depths.min() * 0.8), depths.max() * 1.25
    diffraction_rows = [r for r in rows if getattr(r, "has_diffraction", False)]
    if diffraction_rows:
        fig, (ax, ax_n) = plt.subplots(1, 2, figsize=(16, 5.8), dpi=110, gridspec_kw={"width_ratios": [1.1, 1]})
    else:
        fig, ax = plt.subplots(figsize=(9, 5.5), dpi=110)
    acc_px = None
    for key, rs in sorted(curves.items(), key=lambda kv: kv[0][:4]):
        f, n, s, pitch, optics = key
        pitch_px = math.sqrt(pitch[0] * pitch[1])
        z = np.geomspace(max(zmin, f * 1.05), zmax, 400)
        ls = styles[focus_keys.index((f, s)) % len(styles)]
        lab = f"f/{n:g}, focus {s:g} m" + (f", {f * 1e3:g} mm" if len({k[0] for k in curves}) > 1 else "")
        if optics is None:
            pred = thinlens.circle_of_confusion(z, f, n, s) / pitch_px
        else:
            pred = optics.blur_m(z, s) / pitch_px
            ax.plot(z, thin_lens_blur_m(z, f, n, s) / pitch_px, ls, color=colours[n], lw=0.9, alpha=0.45)
        ax.plot(z, pred, ls, color=colours[n], lw=1.4, label=lab)
        zs = [r.depth_m for r in rs]
        ms = [r.measured_px for r in rs]
        ax.plot(zs, ms, "o", color=colours[n], mec="black", mew=0.6, ms=6)
        acc_px = rs[0].acceptable_coc_px
        for lim in (rs[0].near_m, rs[0].far_m):
            if math.isfinite(lim) and zmin <= lim <= zmax:
                ax.plot([lim, lim], [0, acc_px], ":", color=colours[n], lw=1.2)
                ax.plot([lim], [acc_px], "|", color=colours[n], ms=14, mew=2)
    if acc_px is not None:
        ax.axhline(
            acc_px,
            color="crimson",
            lw=1.0,
            ls="--",
            label=f"acceptable CoC {rows[0].acceptable_coc_m * 1e3:.4f} mm = {acc_px:.2f} px",
        )
    ax.plot([], [], "o", color="grey", mec="black", label="measured (slanted-edge ESF)")
    if any_lens:
        ax.plot([], [], "-", color="grey", label="paraxial thick-lens prediction (EFL, pupils)")
        ax.plot([], [], "-", color="grey", lw=0.9, alpha=0.45, label="thin lens of the same EFL and f-number")
    else:
        ax.plot([], [], "-", color="grey", label="thin-lens prediction")
    ax.plot([], [], "|", color="grey", ms=12, mew=2, label="near / far DOF limits")
    ax.set_xscale("log")
    from matplotlib.ticker import FuncFormatter

    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.xaxis.set_minor_formatter(FuncFormatter(lambda v, _: f"{v:g}" if f"{v:.2g}"[0] in "2357" else ""))
    ax.set_xlabel("depth z (m, camera axis)")
    ax.set_ylabel("blur-disk diameter (px)")
    ax.set_xlim(zmin, zmax)
    ax.set_ylim(bottom=0)
    ax.grid(True, which="both", alpha=0.25)
    ax.set_title(
        title
        or (
            "Defocus blur vs depth: measured vs paraxial and thin-lens theory"
            if any_lens
            else "Defocus blur vs depth: measured vs thin-lens theory"
        )
    )
    ax.legend(fontsize=8, loc="upper center", ncol=2)
    if diffraction_rows:
        plot_vs_f_number(ax_n, diffraction_rows)
    fig.tight_layout()
    out_path = Path(out_path)
    with atomic_path(out_path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
    return out_path


def plot_vs_f_number(ax, rows) -> None:
    """Blur (px) vs f-number on ``ax``: per target (and focal length / focus), measured total and
    geometric part over c, the Airy diameter and √(c² + a²)."""
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter

    groups: dict = {}
    for r in rows:
        groups.setdefault((r.target, r.focal_length_m, r.focus_m), []).append(r)
    cmap = plt.get_cmap("tab10")
    airy_done = False
    for i, (key, rs) in enumerate(sorted(groups.items(), key=lambda kv: (kv[0][0], kv[0][1], kv[0][2]))):
        rs = sorted(rs, key=lambda r: r.f_number)
        n = np.array([r.f_number for r in rs])
        col = cmap(i % 10)
        lab = f"{key[0]} ({rs[0].depth_m:g} m)"
        ax.plot(n, [r.predicted_px for r in rs], "--", color=col, lw=1.1)
        ax.plot(n, [r.combined_px for r in rs], "-", color=col, lw=1.6, label=lab)
        ax.plot(n, [getattr(r, "model_total_px", math.nan) for r in rs], "-.", color=col, lw=1.0, alpha=0.7)
        ax.plot(n, [r.measured_px for r in rs], "o", color=col, mec="black", mew=0.6, ms=6)
        ax.plot(n, [r.measured_geometric_px for r in rs], "x", color=col, ms=7, mew=1.6)
        if not airy_done:
            ax.plot(
                n,
                [r.airy_px for r in rs],
                ":",
                color="black",
                lw=1.6,
                zorder=4,
                label=f"Airy diameter 2.44·λN ({rs[0].wavelength_m * 1e9:g} nm, working N)",
            )
            airy_done = True
    ax.plot([], [], "-", color="grey", lw=1.6, label="combined √(c² + a²)")
    ax.plot([], [], "--", color="grey", lw=1.1, label="geometric prediction c")
    ax.plot([], [], "-.", color="grey", lw=1.0, label="exact model c ⊗ Airy ⊗ pixel (disk-equivalent)")
    ax.plot([], [], "o", color="grey", mec="black", label="measured total (disk-equivalent)")
    ax.plot([], [], "x", color="grey", mew=1.6, label="measured geometric part (disk ⊗ Airy fit)")
    ax.set_xscale("log")
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"f/{v:g}"))
    ax.xaxis.set_minor_formatter(FuncFormatter(lambda v, _: ""))
    ns = sorted({r.f_number for r in rows})
    ax.set_xticks(ns)
    ax.set_xlabel("f-number")
    ax.set_ylabel("blur diameter (px)")
    ax.set_ylim(bottom=0)
    ax.grid(True, which="both", alpha=0.25)
    ax.set_title("Defocus vs diffraction: measured blur vs c, 2.44·λN and √(c² + a²)")
    ax.legend(fontsize=8, loc="upper center", ncol=2)
