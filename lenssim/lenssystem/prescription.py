"""The validated lens prescription: surfaces from the object side to the sensor.

Every reader (lenssim TOML, pbrt-v4 ``.dat``, Zemax ``.zmx``) builds these objects, and every
other module (paraxial data, the real-ray trace, the truth) reads only these.

Units: millimetres and nanometres; frames and signs as in :mod:`lenssim.lenssystem`.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from lenssim.lenssystem import dispersion


@dataclasses.dataclass(frozen=True)
class Medium:
    """The medium after a surface.

    kind: ``"air"`` (n = 1 at every wavelength; lenssim traces in air-relative indices, as
        lens-design programs do), ``"catalog"`` (a glass of a maker's catalog: ``name`` and
        ``catalog``, with its dispersion ``formula`` and ``coefficients``) or ``"model"``
        (``n_d``, ``V_d`` only: the two-term Cauchy fit of :mod:`lenssim.lens.chromatic`).
    formula: the dispersion formula's name (see :mod:`lenssim.lenssystem.dispersion`), "" for air.
    coefficients: that formula's coefficients, in the units the formula states.
    n_d, V_d: the index at 587.56 nm and the Abbe number (catalog values for a catalog glass).
    """

    kind: str
    name: str = "air"
    catalog: str = ""
    formula: str = ""
    coefficients: tuple[float, ...] = ()
    n_d: float = 1.0
    V_d: float = math.inf

    def index(self, wavelength_nm, xp=None):
        """n(λ) at ``wavelength_nm`` (nm, 300–2500; array ok). ``xp`` is an array namespace
        (:mod:`lenssim.lens.xp`; numpy when None) so the same formula runs in a Dr.Jit kernel."""
        return dispersion.refractive_index(self, wavelength_nm, xp)

    def truth(self) -> dict[str, Any]:
        out: dict[str, Any] = {"kind": self.kind, "name": self.name}
        if self.kind != "air":
            out.update(
                catalog=self.catalog or None,
                formula=self.formula,
                coefficients=list(self.coefficients),
                n_d=self.n_d,
                V_d=self.V_d,
            )
        return out

    @classmethod
    def from_truth(cls, d: dict) -> Medium:
        """The inverse of :meth:`truth` (a truth JSON's medium; inf may be written "inf" or null)."""
        if d.get("kind", "air") == "air":
            return AIR
        return cls(
            d["kind"],
            name=d.get("name", ""),
            catalog=d.get("catalog") or "",
            formula=d.get("formula", ""),
            coefficients=tuple(float(c) for c in d.get("coefficients", ())),
            n_d=_number(d.get("n_d"), 1.0),
            V_d=_number(d.get("V_d"), math.inf),
        )


def _number(value, default: float) -> float:
    """A float from a truth JSON value: None → ``default``; "inf"/"-inf" strings as floats."""
    return default if value is None else float(value)


AIR = Medium("air")


@dataclasses.dataclass(frozen=True)
class Surface:
    """One refracting surface (or the aperture stop).

    radius_mm: signed radius of curvature; 0 = flat. Sag z(r) = c·r²/(1 + √(1 − (1+k)·c²·r²))
        + Σ A_{2i}·r^{2i}, c = 1/radius.
    thickness_mm: axial distance to the next surface (the last surface's: to the sensor, as
        read; the focus solve replaces it). May be negative only where the file says so.
    medium: the medium after this surface.
    semi_diameter_mm: clear semi-diameter (> 0): rays farther from the axis are blocked.
    conic: conic constant k (0 sphere, −1 paraboloid).
    aspheric: even aspheric coefficients (A4, A6, …, A16), A_{2i} in mm^(1−2i); trailing zeros
        may be omitted.
    is_stop: the aperture stop (exactly one surface of a prescription). A stop is usually a
        flat surface in air, but may be any surface.
    where: where it was read, the key of its messages: "line 7" (pbrt), "line 22 (SURF 1)"
        (Zemax), "surfaces[3]" (lenssim TOML); see :mod:`lenssim.lenssystem.readers`.
    """

    radius_mm: float
    thickness_mm: float
    medium: Medium
    semi_diameter_mm: float
    conic: float = 0.0
    aspheric: tuple[float, ...] = ()
    is_stop: bool = False
    where: str = ""

    @property
    def curvature_per_mm(self) -> float:
        return 0.0 if self.radius_mm == 0 else 1.0 / self.radius_mm

    @property
    def is_aspheric(self) -> bool:
        return any(a != 0 for a in self.aspheric)

    def truth(self) -> dict[str, Any]:
        return {
            "radius_mm": self.radius_mm,
            "thickness_mm": self.thickness_mm,
            "medium": self.medium.truth(),
            "semi_diameter_mm": self.semi_diameter_mm,
            "conic": self.conic,
            "aspheric": list(self.aspheric),
            "is_stop": self.is_stop,
        }

    @classmethod
    def from_truth(cls, d: dict, where: str = "") -> Surface:
        """The inverse of :meth:`truth`."""
        return cls(
            float(d["radius_mm"]),
            float(d["thickness_mm"]),
            Medium.from_truth(d["medium"]),
            float(d["semi_diameter_mm"]),
            float(d.get("conic", 0.0)),
            tuple(float(a) for a in d.get("aspheric", ())),
            bool(d.get("is_stop", False)),
            where,
        )


@dataclasses.dataclass(frozen=True)
class Prescription:
    """A lens: its surfaces, object side first, and where it came from.

    name: a short name (a TOML file's ``[lens].name``, else the file's stem). source: the file as
        the scene names it (relative).
    citation: where the design comes from (a patent, a book), as the file states it.
    object_medium: the medium in front of the first surface (air).
    """

    name: str
    surfaces: tuple[Surface, ...]
    source: str = ""
    citation: str = ""
    object_medium: Medium = AIR

    @property
    def stop_index(self) -> int:
        return next(i for i, s in enumerate(self.surfaces) if s.is_stop)

    def vertex_z_mm(self) -> list[float]:
        """z of each surface's vertex (lens frame, first vertex at 0)."""
        z, out = 0.0, []
        for s in self.surfaces:
            out.append(z)
            z += s.thickness_mm
        return out

    def media(self) -> list[Medium]:
        """The medium before surface 0, then after each surface (len(surfaces) + 1)."""
        return [self.object_medium] + [s.medium for s in self.surfaces]

    def indices(self, wavelength_nm: float) -> list[float]:
        """n before surface 0, then after each surface, at ``wavelength_nm``."""
        return [float(m.index(wavelength_nm)) for m in self.media()]

    def truth(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "source": self.source,
            "citation": self.citation,
            "object_medium": self.object_medium.truth(),
            "surfaces": [s.truth() for s in self.surfaces],
        }

    @classmethod
    def from_truth(cls, d: dict) -> Prescription:
        """The inverse of :meth:`truth` (a truth JSON's ``lens.system.prescription``)."""
        surfaces = tuple(Surface.from_truth(s) for s in d["surfaces"])
        return cls(
            d.get("name", ""),
            surfaces,
            d.get("source", ""),
            d.get("citation", ""),
            Medium.from_truth(d.get("object_medium") or {"kind": "air"}),
        )
