"""The scene file's ``[lens.diffraction]`` table -> a validated :class:`DiffractionConfig` (SI).

::

    [lens.diffraction]
    model = "airy"                # "none" | "airy" (Fraunhofer pattern of the aperture: the
                                  # circle, or the camera.aperture_blades polygon)
    wavelengths_nm = [610, 550, 465]   # optional: one wavelength per channel, no band integration
    band_integrate = true         # with a [sensor]: integrate over each channel's band
    write_psf = false             # write <stem>_psf.exr next to the frame
    margin_energy = 1e-4          # every model: the PSF energy the rendered margin may leave out
    max_render_area = 4.0         # every model: frame + margin at most this multiple of the frame

The table is a key of ``[lens]`` (:data:`lenssim.lens.config.LENS_FIELDS`), but a ``[lens]``
that holds only ``diffraction`` is no lens effect: :func:`lenssim.scene.loader.from_dict` then leaves
``scene.lens`` None and puts the parsed table on ``scene.diffraction`` (also for the lens-system
camera, whose other lens effects come from its prescription). With other ``[lens]`` keys,
``scene.lens`` is their :class:`~lenssim.lens.config.LensConfig` and ``scene.diffraction`` this.

The wavelengths a stage uses (:func:`lenssim.diffraction.stage.channel_spectra`):
``wavelengths_nm`` given: exactly those (monochromatic, ``band_integrate`` has no effect);
absent: with a [sensor], each channel's band weighted by the sensor's response (QE · filter ·
photon count per joule, ∝ λ) — integrated (``band_integrate = true``) or its weighted mean
wavelength (false); without a sensor [610, 550, 465] nm (a one-channel image: 550 nm).

The margin (:mod:`lenssim.diffraction.margin`): the frame is rendered with a margin around it,
convolved, and cropped, so light spreads out of the frame and comes in from beyond it as it
does on a real sensor. The margin is the distance beyond which a straight edge holds
``margin_energy`` of the PSF's energy; the Airy pattern's tail falls only as 2λN/(π³d), so
1e-4 asks for 645 λN. ``max_render_area`` caps the cost: where the margin would make the
rendered area larger than that multiple of the frame's, it is cut to fit, and the truth's
``diffraction.margin`` gives the energy it leaves out.

Other helpers add models to :data:`DIFFRACTION` ("pupil", "fresnel"); keys of their variants
that :class:`DiffractionConfig` has no field for travel in ``options``.
"""

from __future__ import annotations

import dataclasses

from lenssim.base.schema import Field, Variants, check_table, check_value

F = Field

#: Default R, G, B wavelengths (m) without a sensor curve.
DEFAULT_WAVELENGTHS_M = (610e-9, 550e-9, 465e-9)

#: The overscan margin (every model; :mod:`lenssim.diffraction.margin`, :mod:`lenssim.diffraction.stage`).
MARGIN_FIELDS = {
    "margin_energy": F(
        "float",
        1e-4,
        "the PSF energy the rendered margin may leave out: the frame is rendered with a "
        "margin as wide as the distance beyond which a straight edge holds this fraction "
        "of the PSF's energy, convolved, then cropped",
        min=1e-6,
        max=0.5,
    ),
    "max_render_area": F(
        "float",
        4.0,
        "the rendered area (the frame and its margin) at most this multiple of the "
        "frame's: a margin it cuts leaves out more than margin_energy (the truth's "
        "diffraction.margin says how much)",
        min=1.0,
        max=1e4,
    ),
}
AIRY_FIELDS = {
    **MARGIN_FIELDS,
    "wavelengths_nm": F(
        "vec3",
        None,
        "the R, G, B channels' wavelengths (given: one wavelength per channel, no band "
        "integration; default: from the [sensor]'s response, else 610, 550, 465)",
        "nm",
        min=0.0,
        min_exclusive=True,
        max=1e5,
    ),
    "band_integrate": F(
        "bool",
        True,
        "with a [sensor] and no wavelengths_nm: integrate the PSF over each channel's "
        "band weighted by QE·filter·photon count (false: its mean wavelength)",
    ),
    "write_psf": F("bool", False, "write the applied PSF as <stem>_psf.exr next to the frame"),
}
#: model = "pupil" (camera.model = "lens"; lenssim.diffraction.pupil_stage): the field-varying
#: pupil-function PSF of the traced lens, one per tile and channel.
PUPIL_FIELDS = {
    **MARGIN_FIELDS,
    "wavelengths_nm": AIRY_FIELDS["wavelengths_nm"],
    "tiles": F(
        "ivec2",
        [4, 3],
        "tiles across and down the frame: one PSF per tile and channel, blended bilinearly between tile centres",
        min=1,
        max=16,
    ),
    "pupil_grid": F("int", 64, "rays per side of each tile's pupil grid", min=16, max=256),
}
#: model = "fresnel" (camera.model = "pinhole" with pinhole_diameter_mm > 0;
#: lenssim.diffraction.fresnel_stage): the exact scalar Fresnel PSF of the opening.
FRESNEL_FIELDS = {
    **AIRY_FIELDS,
    "object_distance_m": F(
        "float",
        None,
        "depth z of the imaged points (camera z): the Fresnel phase of their "
        "spherical wave, 1/z_eff = 1/z' + 1/z (default: infinity, a plane wave)",
        "m",
        min=0.0,
        min_exclusive=True,
        max=1e12,
    ),
}
#: ``[lens.diffraction]``'s keys by ``model`` (other models are added by their modules).
DIFFRACTION_FIELDS = {"none": {}, "airy": AIRY_FIELDS, "pupil": PUPIL_FIELDS, "fresnel": FRESNEL_FIELDS}
DIFFRACTION = Variants(
    "model",
    DIFFRACTION_FIELDS,
    default="airy",
    doc="none | airy (Fraunhofer pattern of the aperture: circle or aperture_blades polygon) | "
    "pupil (the traced lens's pupil function per tile; camera.model = 'lens') | "
    "fresnel (the exact near-field PSF of a finite pinhole; camera.pinhole_diameter_mm > 0)",
)
#: Fields of DiffractionConfig filled from the table (the other keys go to ``options``).
_CONFIG_KEYS = ("wavelengths_nm", "band_integrate", "write_psf")


@dataclasses.dataclass(frozen=True)
class DiffractionConfig:
    """A validated ``[lens.diffraction]`` table.

    model: "none", "airy" (or a model another module registered); wavelengths_m: one per
    channel (m, > 0), or None (from the sensor, else :data:`DEFAULT_WAVELENGTHS_M`);
    band_integrate: integrate over a sensor channel's band; write_psf: write ``<stem>_psf.exr``;
    options: the model's other keys as sorted (key, value) pairs (:meth:`option`).
    """

    model: str = "airy"
    wavelengths_m: tuple | None = None
    band_integrate: bool = True
    write_psf: bool = False
    options: tuple = ()

    @property
    def is_identity(self) -> bool:
        return self.model == "none"

    def option(self, key: str, default=None):
        return dict(self.options).get(key, default)

    @property
    def margin_energy(self) -> float:
        """The PSF energy the rendered margin may leave out (:data:`MARGIN_FIELDS`)."""
        return float(self.option("margin_energy", MARGIN_FIELDS["margin_energy"].default))

    @property
    def max_render_area(self) -> float:
        """The rendered area's cap, a multiple of the frame's (:data:`MARGIN_FIELDS`)."""
        return float(self.option("max_render_area", MARGIN_FIELDS["max_render_area"].default))

    def to_truth(self) -> dict:
        return {
            "model": self.model,
            "wavelengths_m": None if self.wavelengths_m is None else list(self.wavelengths_m),
            "band_integrate": self.band_integrate,
            "write_psf": self.write_psf,
            **{k: v for k, v in self.options},
        }


def diffraction_from_dict(table: dict | None, source: str | None = None) -> DiffractionConfig | None:
    """Validate ``[lens.diffraction]`` (a dict as tomllib gives it; None: absent -> None).
    Errors name ``lens.diffraction.<key>`` (unknown keys suggest the nearest valid one)."""
    if table is None:
        return None
    key = "lens.diffraction"
    check_value(source, key, table, Field("table"))
    model = check_value(
        source, f"{key}.model", table.get("model", DIFFRACTION.default), Field("str", choices=tuple(DIFFRACTION.tables))
    )
    t = check_table(source, f"{key}.", table, DIFFRACTION.fields_for(model))
    wl = t.get("wavelengths_nm")
    options = tuple(sorted((k, v) for k, v in t.items() if k != "model" and k not in _CONFIG_KEYS))
    return DiffractionConfig(
        model=model,
        wavelengths_m=None if wl is None else tuple(float(w) * 1e-9 for w in wl),
        band_integrate=bool(t.get("band_integrate", True)),
        write_psf=bool(t.get("write_psf", False)),
        options=options,
    )
