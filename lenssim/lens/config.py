"""The scene file's ``[lens]`` table -> a validated, typed :class:`LensConfig` (units converted here).

::

    [lens]
    mode = "warp"                 # "warp" (render ideal, then resample) | "rays" (distort sensor rays)
    supersample = 2               # warp: ideal image resolution factor (1..4)

    [lens.distortion]
    model = "opencv"              # "none" | "opencv" | "fisheye" | "poly3" | "ptlens"
    k1 = -0.2                     # opencv: k1..k6, p1, p2, s1..s4 (missing = 0)
                                  # fisheye: k1..k4, field_deg (full field to check, default 180)
                                  # poly3: k1;  ptlens: a, b, c

    [lens.chromatic]
    model = "tca_poly3"           # Lensfun TCA: vr, cr, br (red), vb, cb, bb (blue); green = reference
    # model = "axial"             # n_d, V_d, wavelengths_nm = [610, 550, 465], focus_channel = "G"

    [lens.vignetting]
    natural = true                # cos⁴ of the chief-ray angle
    optical = { k1 = -0.3, k2 = 0.0, k3 = 0.0 }              # Lensfun pa
    mechanical = { stop_diameter_mm = 20, stop_distance_mm = 15 }

Unknown keys are errors that name the key and suggest the nearest valid one.
"""

from __future__ import annotations

import dataclasses
import difflib
import math

import numpy as np

from lenssim.errors import ConfigError, UnknownKeyError
from lenssim.lens.chromatic import CHANNELS, DEFAULT_WAVELENGTHS, TCA, tca_radius_derivative
from lenssim.lens.distortion import MODELS, Distortion, check_finite, check_monotonic, lensfun_radius_px
from lenssim.lens.vignetting import pa_factor

LENS_KEYS = ("mode", "supersample", "distortion", "chromatic", "vignetting")
MODES = ("warp", "rays")
CHROMATIC_MODELS = ("none", "tca_poly3", "axial")
TCA_KEYS = ("vr", "cr", "br", "vb", "cb", "bb")
AXIAL_KEYS = ("n_d", "V_d", "wavelengths_nm", "focus_channel")
VIGNETTING_KEYS = ("natural", "optical", "mechanical")
OPTICAL_KEYS = ("k1", "k2", "k3")
MECHANICAL_KEYS = ("stop_diameter_mm", "stop_distance_mm")


@dataclasses.dataclass(frozen=True)
class Axial:
    """Axial CA from a singlet's glass: n_d, Abbe V_d, channel wavelengths (m), focus channel index."""

    n_d: float = 1.5168
    V_d: float = 64.17
    wavelengths: tuple = DEFAULT_WAVELENGTHS
    focus_channel: int = 1


@dataclasses.dataclass(frozen=True)
class Mechanical:
    """A circular stop in front of the thin lens: diameter and distance, metres."""

    stop_diameter: float
    stop_distance: float


@dataclasses.dataclass(frozen=True)
class LensConfig:
    """Validated lens effects. Units: SI; coefficients as their models define them."""

    mode: str = "warp"
    supersample: int = 2
    distortion: Distortion = Distortion()
    field_deg: float | None = None          # fisheye: full field the fold check covers
    tca: TCA | None = None
    axial: Axial | None = None
    natural: bool = False
    optical: tuple | None = None            # (k1, k2, k3) Lensfun pa
    mechanical: Mechanical | None = None

    @property
    def is_identity(self) -> bool:
        """True when the lens changes nothing in the image (no post-pass is needed)."""
        return (self.distortion.is_identity and (self.tca is None or self.tca.is_identity)
                and self.axial is None and not self.natural and self.optical is None
                and self.mechanical is None)

    @property
    def is_geometric_identity(self) -> bool:
        return self.distortion.is_identity and (self.tca is None or self.tca.is_identity)

    @property
    def dist_coeffs(self) -> list:
        """OpenCV-order coefficients [k1,k2,p1,p2,k3,k4,k5,k6,s1,s2,s3,s4] ("opencv"/"none"),
        the 4 fisheye D coefficients for "fisheye", or [] for Lensfun models."""
        if self.distortion.model == "none":
            return [0.0] * 12
        if self.distortion.model in ("opencv", "fisheye"):
            return list(self.distortion.coeffs)
        return []

    def validate_for_camera(self, K, size, source=None):
        """Checks that need the camera: no fold inside the image (every channel), raising
        ConfigError naming the key. K: (3, 3) px; size: (W, H)."""
        check_monotonic(self.distortion, K, size, source=source, key="lens.distortion",
                        field_deg=self.field_deg if self.distortion.model == "fisheye" else None)
        if self.tca is not None:
            # the TCA radius polynomial must be monotonic out to the corner
            R = lensfun_radius_px(size)
            W, H = size
            K = np.asarray(K, dtype=np.float64)
            rc = max(math.hypot(x - K[0, 2], y - K[1, 2]) for x in (-0.5, W - 0.5) for y in (-0.5, H - 0.5)) / R
            r = np.linspace(0, 1.5 * rc, 2000)
            for i, name in ((0, "r"), (2, "b")):
                v, c, b = self.tca.channel(i)
                if not np.all(tca_radius_derivative(r, v, c, b) > 0):
                    raise ConfigError(source, f"lens.chromatic.v{name}",
                                      f"the {CHANNELS[i]} TCA polynomial folds inside the image "
                                      "(r·(v + c·r + b·r²) is not increasing out to the corner)")

    def to_truth(self) -> dict:
        """JSON-serialisable record for the ``.json`` truth (OpenCV conventions and order)."""
        d = self.distortion
        out = {
            "mode": self.mode,
            "supersample": self.supersample,
            "distortion": {
                "model": d.model,
                "coefficients": dict(zip(MODELS[d.model], d.coeffs)),
                "dist_coeffs": self.dist_coeffs,
                "dist_coeffs_order": list(MODELS["opencv"] if d.model in ("opencv", "none") else MODELS[d.model]),
                "normalisation": {
                    "opencv": "x = X/Z, y = Y/Z; u = fx*x'' + s*y'' + cx (cv2.projectPoints; equal for s = 0)",
                    "none": "pinhole",
                    "fisheye": "cv2.fisheye: theta = atan2(sqrt(X^2+Y^2), Z), alpha = s/fx",
                    "poly3": "Lensfun; r = 1 at half the shorter image side, centred on (cx, cy)",
                    "ptlens": "Lensfun; r = 1 at half the shorter image side, centred on (cx, cy)",
                }[d.model],
            },
            "chromatic": None,
            "vignetting": {
                "natural": self.natural,
                "optical": None if self.optical is None else dict(zip(OPTICAL_KEYS, self.optical),
                                                                    normalisation="r = 1 at the image corner"),
                "mechanical": None if self.mechanical is None else {
                    "stop_diameter_m": self.mechanical.stop_diameter,
                    "stop_distance_m": self.mechanical.stop_distance},
            },
        }
        if d.model == "fisheye":
            out["distortion"]["field_deg"] = self.field_deg
        if self.tca is not None:
            t = self.tca
            out["chromatic"] = {"model": "tca_poly3", "channels": {
                CHANNELS[i]: dict(zip("vcb", t.channel(i))) for i in range(3)},
                "normalisation": "r = 1 at half the shorter image side, centred on (cx, cy); "
                                 "r_c = r*(v + c*r + b*r^2) applied after distortion"}
        if self.axial is not None:
            a = self.axial
            out["chromatic"] = {"model": "axial", "n_d": a.n_d, "V_d": a.V_d,
                                "wavelengths_m": list(a.wavelengths),
                                "focus_channel": CHANNELS[a.focus_channel]}
        return out


# ----------------------------------------------------------------------------- parsing
def _nearest(word, choices, cutoff=0.5):
    """The most similar choice (difflib ratio; ties go to the earlier choice), or []."""
    scored = [(difflib.SequenceMatcher(None, str(word).lower(), c.lower()).ratio(), -i, c)
              for i, c in enumerate(choices)]
    best = max(scored, default=None)
    return [best[2]] if best and best[0] >= cutoff else []


def _unknown(table, allowed, source, prefix):
    for k in table:
        if k not in allowed:
            near = _nearest(k, allowed)
            hint = f"; did you mean {near[0]!r}?" if near else f" (valid: {', '.join(allowed)})"
            raise UnknownKeyError(source, f"{prefix}.{k}", f"unknown key{hint}", valid=allowed)


def _table(v, source, key):
    if v is None:
        return {}
    if not isinstance(v, dict):
        raise ConfigError(source, key, f"must be a table (got {type(v).__name__})")
    return v


def _num(t, k, source, prefix, default=0.0, lo=None, hi=None, lo_open=False):
    v = t.get(k, default)
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ConfigError(source, f"{prefix}.{k}", f"must be a number (got {v!r})")
    check_finite([v], source, f"{prefix}.{k}")
    v = float(v)
    if lo is not None and (v <= lo if lo_open else v < lo):
        raise ConfigError(source, f"{prefix}.{k}", f"must be {'>' if lo_open else '>='} {lo} (got {v:g})")
    if hi is not None and v > hi:
        raise ConfigError(source, f"{prefix}.{k}", f"must be <= {hi} (got {v:g})")
    return v


def _off(v) -> bool:
    """An effect table left out or set to false (only these: 0 or "" are errors, not "off")."""
    return v is None or v is False


def _choice(v, choices, source, key):
    if v not in choices:
        near = _nearest(v, choices)
        hint = f"; did you mean {near[0]!r}?" if near else ""
        raise ConfigError(source, key, f"must be one of {', '.join(map(repr, choices))} (got {v!r}){hint}")
    return v


def lens_from_dict(table: dict | None, source: str | None = None) -> LensConfig:
    """Validate the scene file's ``[lens]`` table (a dict, as tomllib gives it) into a LensConfig.

    ``source`` names the file for error messages. Raises ConfigError(source, "lens.<key>", why).
    An empty or missing table is the ideal lens (``is_identity``).
    """
    t = _table(table, source, "lens")
    _unknown(t, LENS_KEYS, source, "lens")
    mode = _choice(t.get("mode", "warp"), MODES, source, "lens.mode")
    ss = t.get("supersample", 2)
    if isinstance(ss, bool) or not isinstance(ss, int) or not 1 <= ss <= 4:
        raise ConfigError(source, "lens.supersample", f"must be an integer 1..4 (got {ss!r})")

    # distortion
    dt = _table(t.get("distortion"), source, "lens.distortion")
    model = _choice(dt.get("model", "none" if not dt else "opencv"), tuple(MODELS), source,
                    "lens.distortion.model")
    allowed = ("model",) + MODELS[model] + (("field_deg",) if model == "fisheye" else ())
    _unknown(dt, allowed, source, "lens.distortion")
    coeffs = tuple(_num(dt, k, source, "lens.distortion") for k in MODELS[model])
    field = None
    if model == "fisheye":
        field = _num(dt, "field_deg", source, "lens.distortion", default=180.0, lo=0.0, hi=360.0, lo_open=True)
    distortion = Distortion(model, coeffs)

    # chromatic
    ct = _table(t.get("chromatic"), source, "lens.chromatic")
    cmodel = _choice(ct.get("model", "none" if not ct else "tca_poly3"), CHROMATIC_MODELS, source,
                     "lens.chromatic.model")
    tca = axial = None
    if cmodel == "tca_poly3":
        _unknown(ct, ("model",) + TCA_KEYS, source, "lens.chromatic")
        p = {k: _num(ct, k, source, "lens.chromatic", default=1.0 if k[0] == "v" else 0.0) for k in TCA_KEYS}
        for k in ("vr", "vb"):
            if p[k] <= 0:
                raise ConfigError(source, f"lens.chromatic.{k}", f"must be > 0 (got {p[k]:g})")
        tca = TCA(v=(p["vr"], 1.0, p["vb"]), c=(p["cr"], 0.0, p["cb"]), b=(p["br"], 0.0, p["bb"]))
    elif cmodel == "axial":
        _unknown(ct, ("model",) + AXIAL_KEYS, source, "lens.chromatic")
        n_d = _num(ct, "n_d", source, "lens.chromatic", default=1.5168, lo=1.0, hi=3.0, lo_open=True)
        V_d = _num(ct, "V_d", source, "lens.chromatic", default=64.17, lo=5.0, hi=150.0)
        wl = ct.get("wavelengths_nm", [w * 1e9 for w in DEFAULT_WAVELENGTHS])
        if not isinstance(wl, (list, tuple)) or len(wl) != 3:
            raise ConfigError(source, "lens.chromatic.wavelengths_nm", f"must be 3 numbers [R, G, B] (got {wl!r})")
        check_finite(wl, source, "lens.chromatic.wavelengths_nm")
        if any(isinstance(w, bool) or not 300 <= float(w) <= 1100 for w in wl):
            raise ConfigError(source, "lens.chromatic.wavelengths_nm", f"must lie in 300..1100 nm (got {wl!r})")
        fc = _choice(ct.get("focus_channel", "G"), CHANNELS, source, "lens.chromatic.focus_channel")
        axial = Axial(n_d, V_d, tuple(float(w) * 1e-9 for w in wl), CHANNELS.index(fc))

    # vignetting
    vt = _table(t.get("vignetting"), source, "lens.vignetting")
    _unknown(vt, VIGNETTING_KEYS, source, "lens.vignetting")
    natural = vt.get("natural", False)
    if not isinstance(natural, bool):
        raise ConfigError(source, "lens.vignetting.natural", f"must be true or false (got {natural!r})")
    optical = mechanical = None
    if not _off(vt.get("optical")):
        ot = _table(vt["optical"], source, "lens.vignetting.optical")
        _unknown(ot, OPTICAL_KEYS, source, "lens.vignetting.optical")
        optical = tuple(_num(ot, k, source, "lens.vignetting.optical") for k in OPTICAL_KEYS)
        r = np.linspace(0, 1, 1001)
        if not np.all(pa_factor(r, *optical) > 0):
            raise ConfigError(source, "lens.vignetting.optical",
                              "the pa polynomial 1 + k1 r² + k2 r⁴ + k3 r⁶ must stay > 0 out to the corner")
    if not _off(vt.get("mechanical")):
        mt = _table(vt["mechanical"], source, "lens.vignetting.mechanical")
        _unknown(mt, MECHANICAL_KEYS, source, "lens.vignetting.mechanical")
        for k in MECHANICAL_KEYS:
            if k not in mt:
                raise ConfigError(source, f"lens.vignetting.mechanical.{k}", "missing (millimetres)")
        mechanical = Mechanical(
            _num(mt, "stop_diameter_mm", source, "lens.vignetting.mechanical", lo=0.0, lo_open=True) * 1e-3,
            _num(mt, "stop_distance_mm", source, "lens.vignetting.mechanical", lo=0.0) * 1e-3)

    return LensConfig(mode=mode, supersample=ss, distortion=distortion, field_deg=field, tca=tca,
                      axial=axial, natural=natural, optical=optical, mechanical=mechanical)


def lens_from_truth(truth: dict | None) -> LensConfig:
    """Rebuild the LensConfig recorded by :meth:`LensConfig.to_truth` (the ``.json``'s "lens" entry),
    e.g. for ``lenssim.project(points, truth)``. None or {} gives the ideal lens."""
    if not truth:
        return LensConfig()
    d = truth.get("distortion") or {"model": "none", "coefficients": {}}
    model = d.get("model", "none")
    coeffs = tuple(float(d.get("coefficients", {}).get(k, 0.0)) for k in MODELS[model])
    tca = axial = None
    ch = truth.get("chromatic")
    if ch and ch.get("model") == "tca_poly3":
        c = ch["channels"]
        tca = TCA(v=tuple(float(c[n]["v"]) for n in CHANNELS), c=tuple(float(c[n]["c"]) for n in CHANNELS),
                  b=tuple(float(c[n]["b"]) for n in CHANNELS))
    elif ch and ch.get("model") == "axial":
        axial = Axial(float(ch["n_d"]), float(ch["V_d"]), tuple(float(w) for w in ch["wavelengths_m"]),
                      CHANNELS.index(ch.get("focus_channel", "G")))
    v = truth.get("vignetting") or {}
    opt = v.get("optical")
    mech = v.get("mechanical")
    return LensConfig(
        mode=truth.get("mode", "warp"), supersample=int(truth.get("supersample", 2)),
        distortion=Distortion(model, coeffs), field_deg=d.get("field_deg"), tca=tca, axial=axial,
        natural=bool(v.get("natural", False)),
        optical=None if not opt else tuple(float(opt.get(k, 0.0)) for k in OPTICAL_KEYS),
        mechanical=None if not mech else Mechanical(float(mech["stop_diameter_m"]), float(mech["stop_distance_m"])))
