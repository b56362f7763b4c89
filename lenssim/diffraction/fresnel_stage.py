"""``[lens.diffraction] model = "fresnel"``: a finite pinhole's exact scalar Fresnel PSF
(:mod:`lenssim.diffraction.fresnel`) convolved with the image, in place of its rays' spread.

::

    [camera]
    model = "pinhole"
    focal_length_mm = 50          # z', the pinhole-to-sensor distance
    pinhole_diameter_mm = 0.3     # d > 0

    [lens.diffraction]
    model = "fresnel"
    object_distance_m = 3.0       # optional: depth z of the scene (default: infinity, a plane wave)
    wavelengths_nm = [610, 550, 465]   # optional, as for "airy"

The Fresnel pattern already holds the opening's geometric shadow (radius a·(1 + z'/z)), so the
rays are rendered from the pinhole's centre (:meth:`FresnelStage.plan` renders the camera with
``pinhole_diameter_m = 0``): the frame's camera and its truth keep the real opening, and the
geometric blur is not counted twice. One ``object_distance_m`` serves the whole frame: the
pattern of a point at another depth z₂ has the phase of 1/z₂ (it matters when z is within a
few z' of the pinhole, or N_F·z'/z is not small). The PSF is applied exactly through its OTF
(the defocused-pupil autocorrelation, compact support) to the rendered image, whose pixels the
render box-integrated already (no second pixel sinc), like the Airy model (:mod:`lenssim.diffraction.stage`).

Sources: Born & Wolf, *Principles of Optics*, 7th ed., §8.8; Rayleigh, Phil. Mag. 31 (1891) 87;
Young, Appl. Opt. 10 (1971) 2763; Hopkins, Proc. R. Soc. A 231 (1955) 91.
"""

from __future__ import annotations

import dataclasses
import math

from lenssim.base.errors import ConfigError
from lenssim.base.memory import check_fits
from lenssim.diffraction import fresnel, optics
from lenssim.diffraction.psf import psf_array
from lenssim.diffraction.stage import PSF_ARRAY_RINGS, DiffractionStage, aperture_of, channel_count, channel_spectra

KEY = "lens.diffraction"
METHOD = (
    "scalar Fresnel PSF of the circular opening (paraxial Fresnel-Kirchhoff; spherical wave from "
    "object_distance_m) applied exactly through its OTF, the autocorrelation of the pupil with the quadratic "
    "phase pi rho^2/(lambda z_eff) (no truncation) to the rendered image, whose pixels the render "
    "box-integrated already (no second pixel sinc); rays rendered from the pinhole's centre "
    "(the PSF holds the geometric shadow)"
)


def build(scene, cfg):
    """The stage of a ``model = "fresnel"`` table, or a ConfigError naming the key."""
    camera = scene.camera
    if camera.model != "pinhole":
        raise ConfigError(
            scene.source,
            f"{KEY}.model",
            "fresnel is the diffraction of a finite pinhole: it needs "
            f'camera.model = "pinhole" (model is {camera.model!r}; '
            'a lens: model = "airy")',
        )
    geometry = aperture_of(scene)  # refuses the ideal pinhole and a K without z'
    spectra = channel_spectra(scene, cfg, channel_count(scene))
    z = cfg.option("object_distance_m")
    z = math.inf if z is None else float(z)
    check_otf_memory(geometry, spectra, z, scene.source)
    return FresnelStage(cfg, geometry, spectra, scene.source, z)


def check_otf_memory(geometry, spectra, object_distance_m: float, source=None) -> None:
    """Refuse an opening whose Fresnel OTF tables (:func:`lenssim.diffraction.fresnel.otf_memory_bytes`
    at the largest Fresnel number, the shortest wavelength's) would not fit in the memory
    available, before any is made (as :func:`lenssim.rendering.renderer.check_memory` refuses a film)."""

    lam = min(min(s.wavelengths_m) for s in spectra)
    n_f = float(fresnel.fresnel_number(geometry.diameter_m, lam, geometry.sensor_distance_m, object_distance_m))
    check_fits(
        fresnel.otf_memory_bytes(n_f),
        source,
        "camera.pinhole_diameter_mm",
        f"the OTF of the Fresnel PSF of a {geometry.diameter_m * 1e3:.4g} mm opening (Fresnel number "
        f"{n_f:.3g} at {lam * 1e9:.0f} nm)",
        'a smaller pinhole_diameter_mm, or lens.diffraction.model = "airy" (its far field)',
    )


class FresnelStage(DiffractionStage):
    """The Fresnel PSF of the pinhole, one OTF per channel (see the module docstring)."""

    def __init__(self, cfg, geometry, spectra, source=None, object_distance_m: float = math.inf):
        super().__init__(cfg, geometry, spectra, source)
        self.object_distance_m = float(object_distance_m)

    def plan(self, request, ctx):
        super().plan(request, ctx)  # the margin
        # the PSF holds the opening's shadow: the rays leave the opening's centre
        request.camera = dataclasses.replace(request.camera, pinhole_diameter_m=0.0)

    def margin_reach_m(self) -> float:
        """The geometric shadow's radius a·(1 + z'/z): the pattern's extent before its far tail."""
        return float(
            fresnel.shadow_radius(self.geometry.diameter_m, self.geometry.sensor_distance_m, self.object_distance_m)
        )

    def make_otf(self, spectrum):
        return fresnel.FresnelOTF(
            spectrum,
            self.geometry.diameter_m,
            self.geometry.sensor_distance_m,
            self.object_distance_m,
            self.geometry.aperture,
        )

    def psf_radius_px(self, pitch_m: float) -> int:
        """The written PSF array's radius: the geometric shadow plus PSF_ARRAY_RINGS Airy rings."""
        assert self.applied is not None  # the PSF apply() applied: apply has run
        otfs, _, spectra = self.applied
        lam = max(s.max_wavelength_m for s in spectra)
        extent = fresnel.shadow_radius(
            self.geometry.diameter_m, self.geometry.sensor_distance_m, self.object_distance_m
        ) + PSF_ARRAY_RINGS * float(optics.airy_first_zero_radius(lam, self.geometry.f_number))
        return max(4, int(math.ceil(extent / pitch_m)))

    def psf(self, channel: int):

        assert self.applied is not None  # the PSF apply() applied: apply has run
        otfs, pitch, _ = self.applied
        return psf_array(otfs[channel], pitch, self.psf_radius_px(min(pitch)))

    def truth(self, ctx):
        out = super().truth(ctx)
        entry = out["diffraction"]
        g = self.geometry
        z = self.object_distance_m
        entry["method"] = METHOD
        entry["object_distance_m"] = None if math.isinf(z) else z
        entry["effective_distance_m"] = float(fresnel.effective_distance(g.sensor_distance_m, z))
        entry["geometric_shadow_diameter_m"] = float(
            optics.pinhole_geometric_blur(g.diameter_m, g.sensor_distance_m, z)
        )
        entry["rays"] = (
            "rendered from the pinhole's centre (pinhole_diameter_m 0 for the renderer): the Fresnel PSF "
            "holds the opening's geometric shadow"
        )
        for ch in entry.get("channels", []):
            lam = ch["wavelength_m"]
            ch["fresnel_number"] = float(fresnel.fresnel_number(g.diameter_m, lam, g.sensor_distance_m, z))
            ch["rayleigh_diameter_m"] = float(optics.rayleigh_pinhole_diameter(g.sensor_distance_m, lam))
            ch["peak_optimum_diameter_m"] = fresnel.PEAK_OPTIMUM_FACTOR * math.sqrt(
                lam * float(fresnel.effective_distance(g.sensor_distance_m, z))
            )
        return out
