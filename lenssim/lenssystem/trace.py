"""Real rays through a prescription: exact intersection, Snell refraction, apertures.

One implementation, run on numpy (float64: focus, pupils, truth, analysis) and inside the Dr.Jit
ray kernel of lenssim's Mitsuba sensor (float32), through the array namespace ``xp``
(:mod:`lenssim.lens.xp`). Vectors are (x, y, z) tuples of arrays.

Frame and units: the lens frame of :mod:`lenssim.lenssystem` (mm, z along the axis towards the
sensor, first vertex at z = 0).

Surfaces (Welford, *Aberrations of Optical Systems*, §2.2; Kingslake & Johnson, *Lens Design
Fundamentals*, 2nd ed., ch. 2): with s = x² + y² and c = 1/R the sag is

    z(s) = c·s / (1 + √(1 − (1+k)·c²·s)) + Σ_i A_{2i}·s^i        (i = 2 … 8: A4 … A16)

- the conic part is met exactly: with the vertex at the origin the quadric is
  c·(x² + y² + (1+k)·z²) − 2z = 0, a quadratic in the ray parameter t whose root on the
  vertex's branch is t = −C / (b − sgn(d_z)·√(b² − A·C));
- an asphere is then met by Newton's method on f(t) = z(t) − sag(s(t)), started at the conic's
  root (a fixed number of steps, so the kernel has a fixed shape);
- the normal is ∇(z − sag(s)) = (−2x·sag′(s), −2y·sag′(s), 1), sag′ = d sag / d s;
- refraction is the vector form of Snell's law, n·sin θ = n′·sin θ′; a total internal
  reflection, a hit outside a clear semi-diameter or outside the stop ends the ray (alive = False).
"""

from __future__ import annotations

import dataclasses
import math

from lenssim.lens.xp import NP, dr_math
from lenssim.lenssystem.prescription import Prescription

#: Newton steps for an aspheric surface (the residual of the shipped aspheres is < 1e-12 mm after 4).
NEWTON_STEPS = 6


@dataclasses.dataclass(frozen=True)
class TraceSurface:
    """The geometry of one surface as the trace uses it (mm; c in 1/mm; see module docstring)."""

    z_mm: float
    c: float
    k: float
    aspheric: tuple[float, ...]
    semi_diameter_mm: float
    is_stop: bool

    @property
    def is_aspheric(self) -> bool:
        return any(a != 0 for a in self.aspheric)


def trace_surfaces(prescription: Prescription) -> list[TraceSurface]:
    """The prescription's surfaces at their vertex positions."""
    zs = prescription.vertex_z_mm()
    return [
        TraceSurface(z, s.curvature_per_mm, s.conic, tuple(s.aspheric), s.semi_diameter_mm, s.is_stop)
        for z, s in zip(zs, prescription.surfaces, strict=True)
    ]


# ----------------------------------------------------------------------------- surfaces
def sag(xp, s, surf: TraceSurface):
    """z(s) − z_vertex of the surface at s = x² + y² (mm²), mm."""
    c, k = surf.c, surf.k
    root = xp.sqrt(xp.maximum(1.0 - (1.0 + k) * c * c * s, 0.0))
    z = c * s / (1.0 + root)
    power = s * s
    for a in surf.aspheric:
        if a != 0:
            z = z + a * power
        power = power * s
    return z


def sag_slope(xp, s, surf: TraceSurface):
    """d sag / d s (1/mm): c / (2·√(1 − (1+k)c²s)) + Σ i·A_{2i}·s^(i−1)."""
    c, k = surf.c, surf.k
    root = xp.sqrt(xp.maximum(1.0 - (1.0 + k) * c * c * s, 1e-30))
    slope = 0.5 * c / root
    power = s
    for i, a in enumerate(surf.aspheric, start=2):
        if a != 0:
            slope = slope + i * a * power
        power = power * s
    return slope


def intersect(xp, surf: TraceSurface, origin, direction):
    """(t, hit): the ray parameter of the ray's hit on ``surf`` (direction a unit vector, so t in
    mm) and whether the ray meets the surface's vertex branch at all."""
    ox, oy, oz = origin[0], origin[1], origin[2] - surf.z_mm
    dx, dy, dz = direction
    c, k1 = surf.c, 1.0 + surf.k
    if c == 0 and not surf.is_aspheric:  # a plane: one division
        return -oz / xp.where(xp.abs(dz) > 1e-30, dz, 1e-30), xp.abs(dz) > 1e-30
    a = c * (dx * dx + dy * dy + k1 * dz * dz)
    b = c * (ox * dx + oy * dy + k1 * oz * dz) - dz
    cc = c * (ox * ox + oy * oy + k1 * oz * oz) - 2.0 * oz
    disc = b * b - a * cc
    hit = disc >= 0.0
    sign = xp.where(dz >= 0.0, 1.0, -1.0)
    root = xp.sqrt(xp.maximum(disc, 0.0))
    denom = b - sign * root
    denom = xp.where(xp.abs(denom) > 1e-30, denom, 1e-30)
    t = -cc / denom
    # the same root as (−b − sgn·√disc)/a; that form is the well-conditioned one where b has the
    # sign of d_z (then b − sgn·√disc cancels): a ray that starts on the far side of this
    # surface's own sphere, as inside a ball lens, whose hemispheres are one sphere (cc ≈ 0)
    far = (sign * b > 0.0) & (xp.abs(a) > 1e-30)
    t = xp.where(far, -(b + sign * root) / xp.where(far, a, 1.0), t)
    if surf.is_aspheric:
        for _ in range(NEWTON_STEPS):
            x, y = ox + t * dx, oy + t * dy
            s = x * x + y * y
            f = oz + t * dz - sag(xp, s, surf)
            fp = dz - sag_slope(xp, s, surf) * 2.0 * (x * dx + y * dy)
            fp = xp.where(xp.abs(fp) > 1e-30, fp, 1e-30)
            t = t - f / fp
    return t, hit


def normal(xp, surf: TraceSurface, point):
    """The unit surface normal at ``point`` (on the surface), pointing towards +z.

    A plane's is (0, 0, 1); a conic's is ∝ (−c·x, −c·y, 1 − (1+k)·c·z) (the gradient of its
    implicit form c·(x² + y² + (1+k)·z²) − 2z, a unit vector already for a sphere); an
    asphere's is the gradient of z − sag(s)."""
    x, y = point[0], point[1]
    if not surf.is_aspheric:
        if surf.c == 0:
            return 0.0 * x, 0.0 * x, 1.0 + 0.0 * x
        c = surf.c
        nx, ny, nz = -c * x, -c * y, 1.0 - (1.0 + surf.k) * c * (point[2] - surf.z_mm)
        if surf.k == 0:
            return nx, ny, nz
        inv = 1.0 / xp.sqrt(nx * nx + ny * ny + nz * nz)
        return nx * inv, ny * inv, nz * inv
    slope = sag_slope(xp, x * x + y * y, surf)
    nx, ny, nz = -2.0 * x * slope, -2.0 * y * slope, 1.0 + 0.0 * x
    inv = 1.0 / xp.sqrt(nx * nx + ny * ny + nz * nz)
    return nx * inv, ny * inv, nz * inv


def refract(xp, direction, surface_normal, n_from, n_to, eta=None):
    """(new direction, ok): Snell's law for a unit ``direction`` crossing a surface of unit
    normal ``surface_normal`` (either orientation) from index ``n_from`` into ``n_to`` (or their
    ratio ``eta`` = n_from/n_to, given instead); ok is False on total internal reflection."""
    dx, dy, dz = direction
    nx, ny, nz = surface_normal
    cos_i = -(nx * dx + ny * dy + nz * dz)
    flip = xp.where(cos_i < 0.0, -1.0, 1.0)
    nx, ny, nz, cos_i = nx * flip, ny * flip, nz * flip, cos_i * flip
    if eta is None:
        eta = n_from / n_to
    k = 1.0 - eta * eta * (1.0 - cos_i * cos_i)
    ok = k >= 0.0
    g = eta * cos_i - xp.sqrt(xp.maximum(k, 0.0))
    return (eta * dx + g * nx, eta * dy + g * ny, eta * dz + g * nz), ok


def inside_stop(xp, x, y, radius, blades: int = 0, rotation_rad: float = 0.0):
    """Whether (x, y) lies inside the stop: a disk of ``radius`` (mm), or for ``blades`` ≥ 3 the
    regular polygon of circumradius ``radius`` with a vertex at angle ``rotation_rad`` (from +x
    towards +y), the aperture of lenssim's thin lens."""
    if blades < 3:
        return x * x + y * y <= radius * radius
    sector = 2.0 * math.pi / blades
    phi = xp.atan2(y, x) - rotation_rad
    phi = phi - sector * xp.floor(phi / sector) - 0.5 * sector
    return xp.sqrt(x * x + y * y) * xp.cos(phi) <= radius * math.cos(math.pi / blades)


# ----------------------------------------------------------------------------- the trace
def trace(
    xp,
    surfaces,
    origin,
    direction,
    indices,
    backward: bool,
    stop_radius=None,
    blades: int = 0,
    rotation_rad: float = 0.0,
    alive=True,
    path=None,
    etas=None,
):
    """Trace rays through ``surfaces`` (:func:`trace_surfaces`).

    origin, direction: (x, y, z) tuples (mm; direction a unit vector), in the medium before the
        first surface met: object space for ``backward=False`` (surfaces in order), the space
        behind the last surface for ``backward=True`` (from the sensor, surfaces in reverse).
    indices: the index of each medium (len(surfaces) + 1: before surface 0, after each
        surface); floats or per-ray arrays (the ray's wavelength).
    stop_radius: the stop's radius (mm) when stopped down (None: its semi-diameter);
        blades, rotation_rad: its shape (:func:`inside_stop`).
    alive: rays already dead; path: a list that receives each hit point (for plots and tests).
    etas: optionally, each surface's index ratio n_from/n_to for this direction (a kernel
        precomputes it per channel), used instead of dividing ``indices``.

    Returns (origin, direction, alive): the last hit and the refracted direction there.
    """
    order = range(len(surfaces) - 1, -1, -1) if backward else range(len(surfaces))
    for i in order:
        surf = surfaces[i]
        t, hit = intersect(xp, surf, origin, direction)
        point = tuple(o + t * d for o, d in zip(origin, direction, strict=True))
        r2 = point[0] * point[0] + point[1] * point[1]
        alive = alive & hit & (t > -1e-9) & (r2 <= surf.semi_diameter_mm**2)
        if surf.is_stop:
            radius = surf.semi_diameter_mm if stop_radius is None else stop_radius
            alive = alive & inside_stop(xp, point[0], point[1], radius, blades, rotation_rad)
        n_from, n_to = (indices[i + 1], indices[i]) if backward else (indices[i], indices[i + 1])
        direction, ok = refract(xp, direction, normal(xp, surf, point), n_from, n_to, None if etas is None else etas[i])
        alive = alive & ok
        origin = point
        if path is not None:
            path.append(point)
    return origin, direction, alive


def unit(xp, vector):
    x, y, z = vector
    inv = 1.0 / xp.sqrt(x * x + y * y + z * z)
    return x * inv, y * inv, z * inv


def trace_numpy(
    prescription: Prescription,
    wavelength_nm: float,
    origins,
    directions,
    backward=False,
    stop_radius=None,
    blades=0,
    rotation_rad=0.0,
    path=None,
):
    """:func:`trace` in float64 numpy at one wavelength; origins, directions (N, 3) arrays
    (directions need not be unit). Returns (points (N, 3), directions (N, 3), alive (N,))."""
    import numpy as np

    o = np.asarray(origins, np.float64).reshape(-1, 3)
    d = np.asarray(directions, np.float64).reshape(-1, 3)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        d3 = unit(NP, (d[:, 0], d[:, 1], d[:, 2]))
        (px, py, pz), (dx, dy, dz), alive = trace(
            NP,
            trace_surfaces(prescription),
            (o[:, 0], o[:, 1], o[:, 2]),
            d3,
            prescription.indices(wavelength_nm),
            backward,
            stop_radius,
            blades,
            rotation_rad,
            np.ones(len(o), bool),
            path,
        )
    alive = alive & np.isfinite(px) & np.isfinite(dx)
    return np.stack([px, py, pz], 1), np.stack([dx, dy, dz], 1), alive


def _llvm_available() -> bool:
    try:
        import drjit as dr

        return bool(dr.has_backend(dr.JitBackend.LLVM))
    except Exception:  # no Dr.Jit LLVM backend: numpy does the work
        return False


def trace_bundle(
    prescription: Prescription,
    wavelength_nm: float,
    origins,
    directions,
    backward=False,
    stop_radius=None,
    blades=0,
    rotation_rad=0.0,
):
    """Whether each ray passes (N,) — :func:`trace` of a large bundle in float32 on Dr.Jit's LLVM
    backend (about 10× numpy on many rays; pupil bounds and radiometry), numpy where that backend
    is missing. origins, directions: (N, 3) arrays."""
    import numpy as np

    if not _llvm_available():
        return trace_numpy(
            prescription, wavelength_nm, origins, directions, backward, stop_radius, blades, rotation_rad
        )[2]
    import drjit as dr
    from drjit.llvm import Bool, Float

    xp = dr_math("llvm")
    o = np.asarray(origins, np.float32).reshape(-1, 3)
    d = np.asarray(directions, np.float32).reshape(-1, 3)
    origin = tuple(Float(o[:, i]) for i in range(3))
    direction = unit(xp, tuple(Float(d[:, i]) for i in range(3)))
    radius = None
    if stop_radius is not None:  # a kernel input, not a literal: stopping down compiles no new kernel
        radius = Float(float(stop_radius))
        dr.make_opaque(radius)
    (px, _, _), (dx, _, _), alive = trace(
        xp,
        trace_surfaces(prescription),
        origin,
        direction,
        prescription.indices(wavelength_nm),
        backward,
        radius,
        blades,
        rotation_rad,
        dr.full(Bool, True, len(o)),
    )
    alive = alive & dr.isfinite(px) & dr.isfinite(dx)
    return np.array(alive, dtype=bool)
