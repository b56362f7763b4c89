"""The measurement of one target of a depth-of-field study and its row of ``dof.csv``.

:func:`lenssim.dof.study.measure_frame` (thin-lens and lens-system frames) and
:func:`lenssim.dof.pinhole.measure_frame` (pinhole frames) fill :class:`TargetMeasurement`;
:func:`lenssim.dof.study.write_csv` writes their rows. :func:`disk_equivalent_diameter_m` is the
D_eq of a point target's cells (``d_eq_um``; :mod:`lenssim.dof.pinhole`).
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

import numpy as np

from lenssim.diffraction.optics import combined_blur

if TYPE_CHECKING:
    from lenssim.dof.thick import LensOptics

#: The columns of ``dof.csv``, in order.
CSV_COLUMNS = [
    "frame",
    "focal_length_mm",
    "f_number",
    "focus_m",
    "params",
    "target",
    "depth_m",
    "tilt_deg",
    "predicted_px",
    "measured_px",
    "error_pct",
    "edge_std_px",
    "edges",
    "predicted_coc_mm",
    "acceptable_coc_mm",
    "acceptable_coc_px",
    "near_limit_m",
    "far_limit_m",
    "in_dof",
    "thin_lens_px",
    "pupil_magnification",
    "efl_mm",
    "working_f_number",
    "wavelength_nm",
    "airy_px",
    "airy_mm",
    "combined_px",
    "measured_geometric_px",
    "geometric_error_pct",
    "total_vs_combined_pct",
    "model_total_px",
    "total_vs_model_pct",
    "pinhole_diameter_mm",
    "rayleigh_mm",
    "edge_rise_px",
    "model_edge_rise_px",
    "peak_per_flux_mm2",
    "model_peak_per_flux_mm2",
    "d_eq_um",
    "model_d_eq_um",
]
#: The columns a frame with a diffraction stage fills (blank otherwise); see :class:`TargetMeasurement`.
DIFFRACTION_COLUMNS = CSV_COLUMNS[CSV_COLUMNS.index("working_f_number") : CSV_COLUMNS.index("pinhole_diameter_mm")]
#: The columns of a pinhole frame (lenssim.dof.pinhole; blank otherwise).
PINHOLE_COLUMNS = CSV_COLUMNS[CSV_COLUMNS.index("pinhole_diameter_mm") :]


def disk_equivalent_diameter_m(peak_per_flux_m2):
    """D_eq (m) = 2/√(π·peak): the diameter of a uniform disk whose irradiance per unit flux,
    4/(π D²), equals ``peak_per_flux_m2`` (m⁻², > 0)."""
    return 2.0 / np.sqrt(np.pi * np.asarray(peak_per_flux_m2, np.float64))


@dataclasses.dataclass
class TargetMeasurement:
    """One target of one frame of a DOF study: its blur measured and predicted, and its
    ``dof.csv`` row (:meth:`csv_row`, the columns :data:`CSV_COLUMNS`). Lengths in m, blur
    across the target's edges in px; the fields that a frame without diffraction or a
    non-pinhole frame does not fill are NaN (blank cells)."""

    frame: str
    params: dict
    target: str
    depth_m: float
    tilt_deg: float
    focal_length_m: float
    f_number: float
    focus_m: float
    pixel_pitch_m: tuple[float, float]
    predicted_px: float
    measured_px: float
    edge_std_px: float
    edges: int
    coc_m: float
    acceptable_coc_m: float
    near_m: float
    far_m: float
    thin_lens_px: float = math.nan
    lens_optics: LensOptics | None = None  # of a lens-system frame
    # With a diffraction stage (else NaN): the green channel's wavelength (m), the working f-number
    # z′/D, its Airy diameter 2.44·λN (m; in px across the edges, averaged as predicted_px) and the
    # disk ⊗ Airy fit's geometric diameter (px). measured_px stays the plain disk fit: the total
    # blur's disk-equivalent diameter.
    wavelength_m: float = math.nan
    working_f_number: float = math.nan
    airy_px: float = math.nan
    airy_m: float = math.nan
    measured_geometric_px: float = math.nan
    # the plain disk fit's reading on an exact c ⊗ Airy ⊗ pixel edge (measure.disk_equivalent_diameter_px)
    model_total_px: float = math.nan
    # a pinhole frame (lenssim.dof.pinhole): the opening d (m), Rayleigh's 1.9·√(z′λ) (m), the
    # measured 10–90 % edge rise (px) and the same figure of the frame's exact PSF (px)
    pinhole_diameter_m: float = math.nan
    rayleigh_m: float = math.nan
    edge_rise_px: float = math.nan
    model_edge_rise_px: float = math.nan
    # a point target of a pinhole frame: the measured peak irradiance per unit flux of its image
    # (m⁻², the pixel's mean) and the exact Fresnel PSF's, box-integrated over the same pixel
    # (lenssim.dof.pinhole.measure_point); CSV: per mm² and D_eq = 2/√(π·peak) in µm
    peak_per_flux_m2: float = math.nan
    model_peak_per_flux_m2: float = math.nan

    @property
    def has_diffraction(self) -> bool:
        return math.isfinite(self.airy_px)

    @property
    def combined_px(self) -> float:
        """√(c² + a²) of the geometric prediction and the Airy diameter (px); c alone without diffraction."""

        return float(combined_blur(self.predicted_px, self.airy_px if self.has_diffraction else 0.0))

    @property
    def geometric_error_pct(self) -> float:
        if not self.predicted_px > 0 or not math.isfinite(self.measured_geometric_px):
            return math.nan
        return 100.0 * (self.measured_geometric_px / self.predicted_px - 1.0)

    @property
    def total_vs_combined_pct(self) -> float:
        if not self.has_diffraction or not math.isfinite(self.measured_px):
            return math.nan
        return 100.0 * (self.measured_px / self.combined_px - 1.0)

    @property
    def total_vs_model_pct(self) -> float:
        if not (self.model_total_px > 0) or not math.isfinite(self.measured_px):
            return math.nan
        return 100.0 * (self.measured_px / self.model_total_px - 1.0)

    @property
    def error_pct(self) -> float:
        if not self.predicted_px > 0 or not math.isfinite(self.measured_px):
            return math.nan
        return 100.0 * (self.measured_px / self.predicted_px - 1.0)

    @property
    def acceptable_coc_px(self) -> float:
        return self.acceptable_coc_m / math.sqrt(self.pixel_pitch_m[0] * self.pixel_pitch_m[1])

    @property
    def in_dof(self) -> bool:
        return self.near_m <= self.depth_m <= self.far_m

    def csv_row(self) -> dict:
        import json

        return {
            "frame": self.frame,
            "focal_length_mm": f"{self.focal_length_m * 1e3:.6g}",
            "f_number": f"{self.f_number:.6g}",
            "focus_m": f"{self.focus_m:.6g}",
            "params": json.dumps(self.params, sort_keys=True, separators=(",", ":")),
            "target": self.target,
            "depth_m": f"{self.depth_m:.6g}",
            "tilt_deg": f"{self.tilt_deg:.3g}",
            "predicted_px": f"{self.predicted_px:.4f}",
            "measured_px": f"{self.measured_px:.4f}",
            "error_pct": "" if math.isnan(self.error_pct) else f"{self.error_pct:+.3f}",
            "edge_std_px": f"{self.edge_std_px:.4f}",
            "edges": self.edges,
            "predicted_coc_mm": f"{self.coc_m * 1e3:.5f}",
            "acceptable_coc_mm": f"{self.acceptable_coc_m * 1e3:.5f}",
            "acceptable_coc_px": f"{self.acceptable_coc_px:.4f}",
            "near_limit_m": f"{self.near_m:.6g}",
            "far_limit_m": f"{self.far_m:.6g}",
            "in_dof": "yes" if self.in_dof else "no",
            "thin_lens_px": f"{self.thin_lens_px:.4f}",
            "pupil_magnification": ("" if self.lens_optics is None else f"{self.lens_optics.pupil_magnification:.6g}"),
            "efl_mm": "" if self.lens_optics is None else f"{self.lens_optics.efl_m * 1e3:.6g}",
            **self._diffraction_cells(),
            **self._pinhole_cells(),
        }

    def _pinhole_cells(self) -> dict:
        if math.isnan(self.pinhole_diameter_m):
            return dict.fromkeys(PINHOLE_COLUMNS, "")
        cell = lambda v, fmt: "" if math.isnan(v) else format(v, fmt)  # noqa: E731
        return {
            "pinhole_diameter_mm": f"{self.pinhole_diameter_m * 1e3:.6g}",
            "rayleigh_mm": f"{self.rayleigh_m * 1e3:.6g}",
            "edge_rise_px": cell(self.edge_rise_px, ".4f"),
            "model_edge_rise_px": cell(self.model_edge_rise_px, ".4f"),
            **self._point_cells(cell),
        }

    def _point_cells(self, cell) -> dict:
        deq = lambda peak: disk_equivalent_diameter_m(peak) * 1e6 if peak > 0 else math.nan  # noqa: E731
        return {
            "peak_per_flux_mm2": cell(self.peak_per_flux_m2 * 1e-6, ".6g"),
            "model_peak_per_flux_mm2": cell(self.model_peak_per_flux_m2 * 1e-6, ".6g"),
            "d_eq_um": cell(deq(self.peak_per_flux_m2), ".5g"),
            "model_d_eq_um": cell(deq(self.model_peak_per_flux_m2), ".5g"),
        }

    def _diffraction_cells(self) -> dict:
        if not self.has_diffraction:
            return dict.fromkeys(DIFFRACTION_COLUMNS, "")
        pct = lambda v: "" if math.isnan(v) else f"{v:+.3f}"  # noqa: E731
        return {
            "working_f_number": f"{self.working_f_number:.6g}",
            "wavelength_nm": f"{self.wavelength_m * 1e9:.6g}",
            "airy_px": f"{self.airy_px:.4f}",
            "airy_mm": f"{self.airy_m * 1e3:.6g}",
            "combined_px": f"{self.combined_px:.4f}",
            "measured_geometric_px": (
                "" if math.isnan(self.measured_geometric_px) else f"{self.measured_geometric_px:.4f}"
            ),
            "geometric_error_pct": pct(self.geometric_error_pct),
            "total_vs_combined_pct": pct(self.total_vs_combined_pct),
            "model_total_px": "" if math.isnan(self.model_total_px) else f"{self.model_total_px:.4f}",
            "total_vs_model_pct": pct(self.total_vs_model_pct),
        }
