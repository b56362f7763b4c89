"""The pupil-function PSF of a traced lens system (``[lens.diffraction] model = "pupil"``).

For one field point and wavelength (Goodman, *Introduction to Fourier Optics*, 3rd ed., §6.4,
"aberrations and their effects on frequency response"; Born & Wolf, *Principles of Optics*,
7th ed., §9.1–9.2, the diffraction theory of aberrations; Hopkins, "Calculation of the
aberrations and image assessment for a general optical system", Opt. Acta 28 (1981) 667):

1. the object point: the point at the focus distance (or the direction at infinity) whose
   chief ray meets the sensor at the requested sensor point (:func:`object_for_sensor_point`;
   the chief ray of :mod:`lenssim.lenssystem.chief`);
2. the exit pupil's centre E: where the real chief ray in image space crosses the axis (on the
   axis: the paraxial exit pupil, :func:`lenssim.lenssystem.paraxial.pupils`); the image point
   Q: the chief ray's hit on the sensor plane; the reference sphere: centre Q, radius R = |Q − E|
   (through E);
3. a square grid of ``n × n`` rays on the entrance-pupil plane over the box of the rays that pass
   (found by a coarse 17 × 17 grid, as in :mod:`lenssim.lenssystem.spot`), traced with the
   semi-diameters and the stopped-down stop (its blades); each ray's optical path from the
   object point (a point source: n₀·|o − S|; at infinity from the plane wave through the
   entrance pupil's centre) through every surface to its intersection with the reference
   sphere; W = OPL − OPL_chief (mm; in waves W/λ);
4. a grid cell the pupil's edge crosses is traced again with 4 × 4 rays: its amplitude is the
   fraction that pass (the vignetted and stopped-down pupil, with grey edges), its W their mean;
5. the pupil function P = A·exp(i·2π·W/λ) on the grid; the field at the sensor point Q + x′ is
   ∑ P·exp(−i·2π·x′·u/λ), u = (sphere point − Q)/R the ray's transverse direction on the
   sphere (Fraunhofer from the reference sphere). u is fitted as an affine map of the grid
   indices (a 2 × 2 matrix G: the anamorphic, rotated pupil of an off-axis point), so the FFT of
   the zero-padded grid gives the PSF at x′ = λ·G⁻ᵀ·k/N: on the axis a spacing λ·R/(N·Δ) with Δ
   the exit-pupil sample spacing;
6. the PSF is resampled (cubic spline, periodic) onto sub-pixel points and box-integrated over
   each pixel of the kernel (:func:`subpixels`: ~16 points per λN, 2…8 per pixel side), out to
   20 λN (:data:`KERNEL_RADIUS_LAMBDA_N`; the Airy pattern has 1 % of its energy beyond, which
   the normalisation to sum 1 puts back inside): what a point records on a pixel;
7. the kernel the image stage applies to a *rendered* image (which Mitsuba's box filter has
   integrated over each pixel already) is the band-limited PSF instead, whose DFT is the OTF —
   the pupil's autocorrelation — at the pixel grid's frequencies (:func:`band_limited_kernel`):
   box-integrating it again would blur by a second pixel box.

The image stage convolves with the *diffraction* PSF of this pupil — A, the real pupil's
shape and vignetting at that field point, without W — because lenssim's real-ray render of
``camera.model = "lens"`` already carries the lens's aberrations (its geometric spot): the
render ⊗ this kernel is the product of the geometric and the diffraction MTFs, the
approximation of Hopkins (1957) that is exact in both limits (a diffraction-limited pupil: the
geometric spot is a point; a large aberration: diffraction is negligible beside it).
Convolving with |FFT(P)|² would count the aberrations twice. :func:`pupil_psf` with
``aberrations=True`` gives the whole wave PSF, from which the truth's FWHM, Strehl ratio and
RMS wavefront error come.

Units: the lens frame and millimetres of :mod:`lenssim.lenssystem` inside (mm, nm), SI at the
public edges that say so (``_m``, ``_um``). Arrays: axis 0 is y (rows), axis 1 is x (columns).
Amplitude apodisation across the pupil (the cos factors of the radiometry) is not modelled:
A is 1 where rays pass.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from lenssim.lenssystem import paraxial
from lenssim.lenssystem.chief import chief_rays, object_rays, start_z_mm
from lenssim.lenssystem.trace import trace_numpy

#: Rays per side of the coarse grid that finds the pupil's box; its half-width in entrance-pupil radii.
COARSE = 17
HALF_WIDTH_EP = 1.5
#: Default rays per side of the pupil grid; sub-rays per side in a cell the pupil's edge crosses.
PUPIL_GRID = 64
REFINE = 4
#: Zero padding of the FFT: the PSF is sampled PAD/2 times finer than its Nyquist interval (its
#: spectrum, the autocorrelation of P, spans twice the pupil), enough for the cubic spline (the
#: Airy test agrees with PAD = 8 to 5e-4 of the peak).
PAD = 4
#: Sub-pixel points per side of the box integration: about SUBPIXELS_PER_LAMBDA_N per λ·N, from
#: 2 to SUBPIXELS_MAX (the intensity's band limit is 1/(λN), so the sum over the samples of a
#: pixel is its integral up to the pixel's edges).
SUBPIXELS_PER_LAMBDA_N = 16.0
SUBPIXELS_MAX = 8
#: The kernel reaches this many λ·N (working) from its centre (the Airy pattern keeps 1.0 % of
#: its energy beyond 20 λN; the kernel's sum is normalised to 1).
KERNEL_RADIUS_LAMBDA_N = 20.0


@dataclasses.dataclass(frozen=True)
class Wavefront:
    """The pupil of one field point at one wavelength (lens frame, mm).

    wavelength_nm: λ. amplitude: (n, n) fill fraction of each grid cell (0 vignetted … 1).
    opd_mm: (n, n) W = OPL − OPL_chief to the reference sphere (NaN where amplitude is 0).
    u: (n, n, 2) transverse direction (x, y) on the reference sphere, (point − Q)/R (NaN where
        no ray passes). grid_to_u: (2, 2) G of the fitted affine map u ≈ u₀ + G·(i_x, i_y) (grid
        index i_x along axis 1, i_y along axis 0). image_mm: (3,) Q, the chief ray's sensor hit.
    exit_pupil_mm: (3,) E. radius_mm: R = |Q − E|. aim_mm: (n, n, 2) the grid on the
        entrance-pupil plane. object_point_mm: (3,) the source (None at infinity);
        object_direction: (3,) the light's direction at infinity (None for a point).
    """

    wavelength_nm: float
    amplitude: np.ndarray
    opd_mm: np.ndarray
    u: np.ndarray
    grid_to_u: np.ndarray
    image_mm: np.ndarray
    exit_pupil_mm: np.ndarray
    radius_mm: float
    aim_mm: np.ndarray
    object_point_mm: np.ndarray | None
    object_direction: np.ndarray | None

    @property
    def wavelength_mm(self) -> float:
        return self.wavelength_nm * 1e-6

    @property
    def opd_waves(self) -> np.ndarray:
        return self.opd_mm / self.wavelength_mm

    @property
    def sin_aperture(self) -> float:
        """sin U′ of the disk of the pupil's area in u (Σ A·|det G|): the image-space half-angle
        of a round pupil; an equivalent one for a vignetted or polygonal pupil."""
        area = float(self.amplitude.sum()) * abs(float(np.linalg.det(self.grid_to_u)))
        return math.sqrt(area / math.pi)

    @property
    def u_chief(self) -> np.ndarray:
        return (self.exit_pupil_mm[:2] - self.image_mm[:2]) / self.radius_mm

    @property
    def working_f_number(self) -> float:
        """1 / (2·sin U′) of this field point's pupil (:attr:`sin_aperture`; n′ = 1)."""
        return 1.0 / (2.0 * self.sin_aperture)


# ----------------------------------------------------------------------------- field points
def object_for_sensor_point(lens, wavelength_nm: float, sensor_xy_mm, iterations: int = 8):
    """(points (N, 3) or None, directions (N, 3) or None): the object points at the focus
    distance (lens.focus_distance_mm, a camera-frame depth; directions at infinity, +z towards
    the lens) whose chief rays at ``wavelength_nm`` meet the sensor at ``sensor_xy_mm`` (N, 2),
    by fixed-point iteration on the field (the image height scaled by target / landed), which
    converges for any monotonic distortion; NaN rows where no chief ray lands."""
    target = np.asarray(sensor_xy_mm, np.float64).reshape(-1, 2)
    infinite = math.isinf(lens.focus_distance_mm)
    depth = 1.0 if infinite else lens.focus_distance_mm
    f_sensor = paraxial.chief_ray_scale_mm(
        lens.prescription, lens.prescription.indices(wavelength_nm), lens.sensor_z_mm
    )
    # camera-frame tangent (X/Z, Y/Z); the image is inverted: sensor x = −f·X/Z
    tangent = -target / f_sensor

    def make(t):
        if infinite:
            return None, np.column_stack([-t[:, 0], -t[:, 1], np.ones(len(t))])
        return np.column_stack(
            [t[:, 0] * depth, t[:, 1] * depth, np.full(len(t), lens.entrance_pupil_z_mm - depth)]
        ), None

    for _ in range(iterations):
        points, directions = make(tangent)
        landed = chief_rays(lens, wavelength_nm, points, directions).sensor_mm
        r_target = np.hypot(target[:, 0], target[:, 1])
        r_landed = np.hypot(landed[:, 0], landed[:, 1])
        with np.errstate(invalid="ignore", divide="ignore"):
            scale = np.where(r_target > 0, r_target / r_landed, 1.0)
        tangent = tangent * scale[:, None]
        if np.all(np.abs(scale - 1.0) < 1e-13) or not np.all(np.isfinite(scale)):
            break
    return make(tangent)


# ----------------------------------------------------------------------------- optical paths
def _optical_paths(
    lens, wavelength_nm, origins, directions, source, plane_direction, centre, radius
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(OPL (M,) to the reference sphere, sphere points (M, 3), alive (M,)) of object-space rays
    (origins on the plane in front of the lens, unit directions) from ``source`` (a point) or a
    plane wave along ``plane_direction`` (phase zero on the plane through the entrance pupil's
    centre), through the lens to the sphere of ``radius`` about ``centre``."""
    p = lens.prescription
    n = p.indices(wavelength_nm)
    path: list = []
    end, d_end, alive = trace_numpy(
        p,
        wavelength_nm,
        origins,
        directions,
        stop_radius=lens.stop_radius_mm,
        blades=lens.blades,
        rotation_rad=lens.rotation_rad,
        path=path,
    )
    if source is not None:
        opl = n[0] * np.linalg.norm(origins - source, axis=1)
    else:
        ep = np.array([0.0, 0.0, lens.entrance_pupil_z_mm])
        opl = n[0] * ((origins - ep) @ plane_direction)
    previous = origins
    for i, hit in enumerate(path):
        hit = np.column_stack(hit)
        opl = opl + n[i] * np.linalg.norm(hit - previous, axis=1)
        previous = hit
    # the sphere: |end + t·d − centre|² = R², the root on the side of the pupil (t may be < 0)
    rel = end - centre
    b = np.einsum("ij,ij->i", d_end, rel)
    c = np.einsum("ij,ij->i", rel, rel) - radius * radius
    with np.errstate(invalid="ignore"):
        t = -b - np.sqrt(b * b - c)
    alive = alive & np.isfinite(t)
    opl = opl + n[-1] * t
    return opl, end + t[:, None] * d_end, alive


def _reference(lens, wavelength_nm, chief):
    """(Q, E, R, OPL_chief) of a traced chief ray (module docstring, step 2)."""
    o, d = chief.origin_mm[0], chief.direction[0]
    end, d_end, ok = trace_numpy(
        lens.prescription,
        wavelength_nm,
        [o],
        [d],
        stop_radius=lens.stop_radius_mm,
        blades=lens.blades,
        rotation_rad=lens.rotation_rad,
    )
    end, d_end = end[0], d_end[0]
    q = end + d_end * (lens.sensor_z_mm - end[2]) / d_end[2]
    lateral = d_end[0] ** 2 + d_end[1] ** 2
    if lateral > 1e-24 and np.hypot(end[0], end[1]) > 1e-9:
        t = -(end[0] * d_end[0] + end[1] * d_end[1]) / lateral
        e = end + t * d_end
    else:
        z = paraxial.pupils(lens.prescription, lens.prescription.indices(wavelength_nm))[1].position_z_mm
        e = end + d_end * (z - end[2]) / d_end[2]
    return q, e, float(np.linalg.norm(q - e))


def _unit_grid(n: int) -> np.ndarray:
    """(n, n, 2) cell centres of an n × n grid over [−1, 1]² ([..., 0] along axis 1)."""
    c = -1.0 + (2.0 * np.arange(n) + 1.0) / n
    gx, gy = np.meshgrid(c, c, indexing="xy")
    return np.stack([gx, gy], axis=-1)


def _boundary(alive):
    padded = np.pad(alive, 1, constant_values=False)
    centre = padded[1:-1, 1:-1]
    return (
        (centre != padded[:-2, 1:-1])
        | (centre != padded[2:, 1:-1])
        | (centre != padded[1:-1, :-2])
        | (centre != padded[1:-1, 2:])
    )


@dataclasses.dataclass(frozen=True)
class FieldReference:
    """One field point's chief ray and reference sphere (module docstring, steps 1–2): source
    ``point_mm`` (3,) or plane-wave ``direction`` (3,), the chief ray's entrance-pupil aim (2,),
    Q ``image_mm``, E ``exit_pupil_mm``, R ``radius_mm``, the chief ray's ``opl_chief_mm`` and its
    object-space ``chief_ray`` (origins (1, 3), directions (1, 3))."""

    lens: object
    wavelength_nm: float
    point_mm: np.ndarray | None
    direction: np.ndarray | None
    aim_mm: np.ndarray
    image_mm: np.ndarray
    exit_pupil_mm: np.ndarray
    radius_mm: float
    opl_chief_mm: float
    chief_ray: tuple = ()

    def with_exit_pupil(self, exit_pupil_mm) -> FieldReference:
        """The same field with the reference sphere through another pupil centre E (3,) (mm)."""
        e = np.asarray(exit_pupil_mm, np.float64)
        ref = dataclasses.replace(
            self, exit_pupil_mm=e, radius_mm=float(np.linalg.norm(self.image_mm - e)), opl_chief_mm=0.0
        )
        return dataclasses.replace(ref, opl_chief_mm=float(ref.opd_of_rays(*self.chief_ray)[0][0]))

    def opd_of_rays(self, origins, directions):
        """(W (M,) mm, sphere points (M, 3), alive (M,)) of object-space rays (origins (M, 3)
        on their line anywhere in front of the lens, directions (M, 3))."""
        o = np.asarray(origins, np.float64).reshape(-1, 3)
        d = np.asarray(directions, np.float64).reshape(-1, 3)
        d = d / np.linalg.norm(d, axis=1, keepdims=True)
        opl, sphere, alive = _optical_paths(
            self.lens, self.wavelength_nm, o, d, self.point_mm, self.direction, self.image_mm, self.radius_mm
        )
        return opl - self.opl_chief_mm, sphere, alive

    def opd_of_aims(self, aim):
        """:meth:`opd_of_rays` of the rays towards ``aim`` (…, 2) on the entrance-pupil plane,
        shaped like ``aim``."""
        lens = self.lens
        flat = np.asarray(aim, np.float64).reshape(-1, 2)
        rows = np.zeros(len(flat), int)
        o, d = object_rays(
            flat,
            lens.entrance_pupil_z_mm,
            None if self.point_mm is None else self.point_mm[None][rows],
            None if self.direction is None else self.direction[None][rows],
            start_z_mm(lens.prescription),
        )
        w, sphere, alive = self.opd_of_rays(o, d)
        shape = np.shape(aim)[:-1]
        return w.reshape(shape), sphere.reshape(shape + (3,)), alive.reshape(shape)


def field_reference(lens, wavelength_nm: float, sensor_xy_mm=None, *, point_mm=None, direction=None) -> FieldReference:
    """The :class:`FieldReference` of the sensor point ``sensor_xy_mm`` (x, y) (mm, lens frame;
    its object at the focus distance), or of the object ``point_mm`` (3,), or of the direction
    at infinity ``direction`` (3,; +z towards the lens). Raises ValueError without a chief ray."""
    wl = float(wavelength_nm)
    if sensor_xy_mm is not None:
        pts, dirs = object_for_sensor_point(lens, wl, [sensor_xy_mm])
    else:
        pts = None if point_mm is None else np.asarray(point_mm, np.float64).reshape(1, 3)
        dirs = None if direction is None else np.asarray(direction, np.float64).reshape(1, 3)
    chief = chief_rays(lens, wl, pts, dirs)
    if not chief.valid[0]:
        raise ValueError("the field point has no chief ray reaching the sensor")
    q, e, radius = _reference(lens, wl, chief)
    point = None if pts is None else pts[0]
    plane_dir = None if dirs is None else dirs[0] / np.linalg.norm(dirs[0])
    ray = (chief.origin_mm[:1], chief.direction[:1])
    ref = FieldReference(lens, wl, point, plane_dir, chief.aim_mm[0], q, e, radius, 0.0, ray)
    opl_chief = float(ref.opd_of_rays(*ray)[0][0])
    return dataclasses.replace(ref, opl_chief_mm=opl_chief)


def wavefront(
    lens, wavelength_nm: float, sensor_xy_mm=None, *, point_mm=None, direction=None, n: int = PUPIL_GRID
) -> Wavefront:
    """The :class:`Wavefront` of one field point (as in :func:`field_reference`) on an ``n`` × ``n``
    pupil grid. ``lens``: a :class:`lenssim.lenssystem.camera.LensState`. Raises ValueError when
    the field point has no chief ray or no ray passes."""
    ref = field_reference(lens, wavelength_nm, sensor_xy_mm, point_mm=point_mm, direction=direction)
    wl, q, radius = ref.wavelength_nm, ref.image_mm, ref.radius_mm
    trace_aims = ref.opd_of_aims
    centre = ref.aim_mm
    ep_radius = lens.efl_mm / (2.0 * lens.f_number)
    half = np.full(2, HALF_WIDTH_EP * ep_radius)
    coarse = _unit_grid(COARSE)
    for _ in range(4):
        alive = trace_aims(centre + half * coarse)[2]
        border = alive[0].any() or alive[-1].any() or alive[:, 0].any() or alive[:, -1].any()
        if not border:
            break
        half = half * 2.0
    if not alive.any():
        raise ValueError("no ray of the field point passes the lens")
    cell = 2.0 * half / COARSE
    pos = (centre + half * coarse)[alive]
    lo, hi = pos.min(axis=0) - cell, pos.max(axis=0) + cell
    box_c, box_h = 0.5 * (lo + hi), 0.5 * (hi - lo)
    grid = _unit_grid(int(n))
    aim = box_c + box_h * grid
    opl, sphere, alive = trace_aims(aim)
    amplitude = alive.astype(np.float64)
    opd = np.where(alive, opl, np.nan)
    edge = _boundary(alive)
    if edge.any():
        sub = _unit_grid(REFINE).reshape(-1, 2) / n  # in units of the box half-width
        rows, cols = np.nonzero(edge)
        sub_aim = aim[rows, cols][:, None, :] + box_h * sub[None, :, :]
        s_opl, _, s_alive = trace_aims(sub_aim)
        count = s_alive.sum(axis=1)
        amplitude[rows, cols] = count / len(sub)
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = np.where(s_alive, s_opl, 0.0).sum(axis=1) / count
        opd[rows, cols] = np.where(count > 0, mean, np.nan)
    u = np.where(alive[..., None], (sphere[..., :2] - q[:2]) / radius, np.nan)
    g = _fit_grid_to_u(u, alive)
    # a cell with amplitude but a blocked centre ray has no u of its own: only G and A enter the PSF
    return Wavefront(
        wl,
        amplitude,
        np.where(amplitude > 0, opd, np.nan),
        u,
        g,
        q,
        ref.exit_pupil_mm,
        radius,
        aim,
        ref.point_mm,
        ref.direction,
    )


def _fit_grid_to_u(u, alive) -> np.ndarray:
    """G (2, 2): least squares u ≈ u₀ + G·(i_x, i_y) over the cells whose centre ray passes."""
    iy, ix = np.nonzero(alive)
    design = np.column_stack([np.ones(len(ix)), ix, iy]).astype(np.float64)
    coef, *_ = np.linalg.lstsq(design, u[iy, ix], rcond=None)
    return coef[1:].T  # [[dux/dix, dux/diy], [duy/dix, duy/diy]]


# ----------------------------------------------------------------------------- figures
def _tilt_removed(wf: Wavefront) -> tuple[np.ndarray, np.ndarray]:
    """(W − best-fit piston and tilt (waves), weights), weighted by amplitude, over the cells
    that pass."""
    w = wf.amplitude
    valid = w > 0
    iy, ix = np.nonzero(valid)
    design = np.column_stack([np.ones(len(ix)), ix, iy]).astype(np.float64)
    sw = np.sqrt(w[valid])
    waves = wf.opd_waves[valid]
    coef, *_ = np.linalg.lstsq(design * sw[:, None], waves * sw, rcond=None)
    return waves - design @ coef, w[valid]


def rms_wavefront_waves(wf: Wavefront) -> float:
    """RMS of W with piston and tilt removed (waves), amplitude-weighted over the pupil."""
    residual, weight = _tilt_removed(wf)
    return float(np.sqrt(np.sum(weight * residual**2) / np.sum(weight)))


def strehl_ratio(wf: Wavefront) -> float:
    """|Σ A·exp(i2πW′)|² / (Σ A)² with W′ the tilt-removed W: the PSF's value at the centre of
    the best-fit reference sphere over that of the same pupil without aberration (Born & Wolf
    §9.1; for small aberrations ≈ exp(−(2πσ)²), Maréchal)."""
    residual, weight = _tilt_removed(wf)
    return float(np.abs(np.sum(weight * np.exp(2j * np.pi * residual))) ** 2 / np.sum(weight) ** 2)


def pupil_function(wf: Wavefront, aberrations: bool = True) -> np.ndarray:
    """P = A·exp(i2πW/λ) (n, n) complex; ``aberrations=False``: A alone."""
    if not aberrations:
        return wf.amplitude.astype(np.complex128)
    return np.where(wf.amplitude > 0, wf.amplitude * np.exp(2j * np.pi * np.nan_to_num(wf.opd_waves)), 0.0)


#: Samples of margin around a cropped region's spline prefilter (its influence falls as 0.268^k:
#: 14 samples, < 1e-8).
SPLINE_MARGIN = 14


@dataclasses.dataclass(frozen=True)
class PSFGrid:
    """|FFT(P zero-padded to N × N)|² of a :class:`Wavefront` (unnormalised); :meth:`at` samples
    it at image offsets by cubic-spline interpolation, periodic, prefiltered only over the region
    asked for (plus :data:`SPLINE_MARGIN`). Make it once per pupil function (:func:`psf_grid`)."""

    wavefront: Wavefront
    intensity: np.ndarray
    size: int

    def coordinates(self, xy_mm):
        """FFT-grid (row, column) of image offsets x′ (…, 2) (mm, from Q): k = N·Gᵀ·x′/λ."""
        k = np.einsum("ji,...j->...i", self.wavefront.grid_to_u, xy_mm) * (self.size / self.wavefront.wavelength_mm)
        return k[..., 1], k[..., 0]

    def at(self, xy_mm) -> np.ndarray:
        """The PSF (unnormalised) at image offsets ``xy_mm`` (…, 2) from Q."""
        from scipy.ndimage import map_coordinates, spline_filter

        rows, cols = self.coordinates(np.asarray(xy_mm, np.float64))
        r0 = int(np.floor(rows.min())) - SPLINE_MARGIN
        c0 = int(np.floor(cols.min())) - SPLINE_MARGIN
        r1 = int(np.ceil(rows.max())) + SPLINE_MARGIN + 1
        c1 = int(np.ceil(cols.max())) + SPLINE_MARGIN + 1
        crop = self.intensity[np.ix_(np.arange(r0, r1) % self.size, np.arange(c0, c1) % self.size)]
        coeff = spline_filter(crop, order=3, mode="mirror")
        out = map_coordinates(coeff, [rows.ravel() - r0, cols.ravel() - c0], order=3, mode="mirror", prefilter=False)
        return np.maximum(out.reshape(rows.shape), 0.0)

    @property
    def index_to_mm(self) -> np.ndarray:
        """(2, 2): image offset (mm) per FFT index (x along axis 1, y along axis 0): λ·G⁻ᵀ/N."""
        return np.linalg.inv(self.wavefront.grid_to_u).T * (self.wavefront.wavelength_mm / self.size)


def psf_grid(wf: Wavefront, aberrations: bool = True, pad: int = PAD) -> PSFGrid:
    """The :class:`PSFGrid` of ``wf``: with W (the wave PSF) or A alone (its diffraction pattern)."""
    from scipy import fft

    p = pupil_function(wf, aberrations).astype(np.complex64)
    size = int(pad) * p.shape[0]
    field = fft.fft2(p, s=(size, size), workers=-1)
    return PSFGrid(wf, field.real.astype(np.float64) ** 2 + field.imag.astype(np.float64) ** 2, size)


def kernel_radius_px(wf: Wavefront, pitch_mm) -> int:
    """Half-size (pixels) of the kernel: KERNEL_RADIUS_LAMBDA_N·λ·N_w, at most the FFT field's
    half-width (the pupil grid's sampling), at least 1."""
    reach = KERNEL_RADIUS_LAMBDA_N * wf.wavelength_mm * wf.working_f_number
    field = 0.5 * wf.wavelength_mm / np.max(np.abs(wf.grid_to_u))
    return max(1, int(math.ceil(min(reach, field) / min(pitch_mm))))


def subpixels(wf: Wavefront, pitch_mm) -> int:
    """Sub-pixel points per side for the box integration (:data:`SUBPIXELS_PER_LAMBDA_N`)."""
    per = SUBPIXELS_PER_LAMBDA_N * max(pitch_mm) / (wf.wavelength_mm * wf.working_f_number)
    return int(min(SUBPIXELS_MAX, max(2, math.ceil(per))))


def pupil_psf(
    wf: Wavefront,
    pitch_mm,
    radius_px: int | None = None,
    aberrations: bool = False,
    centre_mm=None,
    subpixel_count: int | None = None,
    pad: int = PAD,
    grid: PSFGrid | None = None,
) -> np.ndarray:
    """The kernel (2r+1, 2r+1), sum 1, rows y: the PSF box-integrated over each pixel of
    ``pitch_mm`` (x, y), pixel offset (dv, du) from the source pixel. The image is inverted
    (:mod:`lenssim.lenssystem.camera`): a pixel offset +du lies at sensor x′ = −du·pitch_x.
    ``aberrations``: with W (the whole wave PSF about the chief ray's image point) or without
    it (the pupil's diffraction pattern; what the image stage applies, module docstring).
    ``centre_mm``: the sensor offset (from Q) the kernel is centred on (default Q); ``grid``: the
    :func:`psf_grid` already made for ``aberrations``."""
    r = kernel_radius_px(wf, pitch_mm) if radius_px is None else int(radius_px)
    s = subpixels(wf, pitch_mm) if subpixel_count is None else int(subpixel_count)
    frac = (np.arange(s) + 0.5) / s - 0.5
    offsets = np.arange(-r, r + 1)
    ax = (offsets[:, None] + frac[None, :]).ravel()  # (2r+1)·s sub-pixel positions along u
    du, dv = np.meshgrid(ax, ax, indexing="xy")
    xy = np.stack([-du * pitch_mm[0], -dv * pitch_mm[1]], axis=-1)
    if centre_mm is not None:
        xy = xy + np.asarray(centre_mm, np.float64)
    values = (grid or psf_grid(wf, aberrations, pad)).at(xy)
    size = 2 * r + 1
    kernel = values.reshape(size, s, size, s).sum(axis=(1, 3))
    return kernel / kernel.sum()


def otf_samples(wf: Wavefront, nu_mm, aberrations: bool = False, grid: PSFGrid | None = None) -> np.ndarray:
    """The OTF H(ν) (complex, H(0) = 1) at sensor frequencies ``nu_mm`` (…, 2) (x, y; cycles/mm):
    the normalised autocorrelation c of the pupil function, c[d] = Σ P[k + d]·P*[k] (the inverse
    FFT of the :class:`PSFGrid`'s |FFT P|²; exact, the zero padding PAD ≥ 2 leaves no wrap), at the
    lag d = λ·G⁻¹·ν (grid cells; the PSF is Σ_d c[d]·exp(−i2π x′·G·d/λ), so H(ν) = c(−d)/c(0)),
    linear between the integer lags (a disk's c is sampled ~n times across its cut-off: ~1e-4)
    and 0 beyond the pupil's autocorrelation support."""
    from scipy import fft
    from scipy.ndimage import map_coordinates

    g = grid or psf_grid(wf, aberrations)
    c = np.fft.fftshift(fft.ifft2(g.intensity, workers=-1))
    # lag 0: the pupil's area Σ A, not Σ A² (a grey edge cell's coverage A is its share of rays; the
    # autocorrelation of the true sharp-edged pupil at zero shift is its area, and Σ A² falls short by
    # the edge cells' A(1 − A): 1.1 % on a 64² grid, which raised the whole normalised OTF)
    c[g.size // 2, g.size // 2] = float(wf.amplitude.sum())
    nu = np.asarray(nu_mm, np.float64)
    d = np.einsum("ij,...j->...i", np.linalg.inv(wf.grid_to_u), nu) * wf.wavelength_mm
    at = [g.size // 2 - d[..., 1].ravel(), g.size // 2 - d[..., 0].ravel()]
    value = map_coordinates(c.real, at, order=1, mode="constant", cval=0.0) + 1j * map_coordinates(
        c.imag, at, order=1, mode="constant", cval=0.0
    )
    return value.reshape(nu.shape[:-1]) / c[g.size // 2, g.size // 2].real


def band_limited_kernel(
    wf: Wavefront, pitch_mm, radius_px: int | None = None, aberrations: bool = False, grid: PSFGrid | None = None
) -> np.ndarray:
    """The kernel (2r+1, 2r+1) float64, sum 1, rows y, that the image stage applies to a *rendered*
    image: the band-limited PSF, whose DFT is the OTF itself at the kernel grid's frequencies
    f = m/(2r+1) cycles/px (|f| < ½, no pixel sinc and no folded aliases; the render's box filter
    has integrated each pixel already, :func:`lenssim.diffraction.psf.image_transfer`). Where the
    cut-off 1/(λN) lies within Nyquist (λN ≥ 2 px) it is the PSF at the pixel centres. A pixel
    offset (dv, du) lies at sensor x′ = (−du·p_x, −dv·p_y) (the inverted image), so the DFT at
    (f_u, f_v) is H(−f_u/p_x, −f_v/p_y) (:func:`otf_samples`). The inverse DFT on the kernel's own
    (2r+1)² grid sums the PSF's tail beyond r periodically into the kernel (the sum stays
    H(0) = 1 exactly; an Airy pattern's 1 % beyond 20 λN lands as a floor of 1e-2/(2r+1)² per
    pixel instead of scaling the peak by 1/0.99)."""
    from scipy import fft

    r = kernel_radius_px(wf, pitch_mm) if radius_px is None else int(radius_px)
    f = np.fft.fftfreq(2 * r + 1)
    fu, fv = np.meshgrid(f, f, indexing="xy")
    nu = np.stack([-fu / pitch_mm[0], -fv / pitch_mm[1]], axis=-1)
    kernel = np.fft.fftshift(fft.ifft2(otf_samples(wf, nu, aberrations, grid)).real)
    return kernel / kernel.sum()


def fwhm_m(
    wf: Wavefront, aberrations: bool = True, pad: int = PAD, samples: int = 161, grid: PSFGrid | None = None
) -> float:
    """The PSF's full width at half maximum (m) as the diameter of the disk of the area where
    it exceeds half its peak (an Airy pattern: 1.029 λN), on a ``samples``² grid of cubic-spline
    samples of |FFT(P)|² around its peak (``grid``: the :func:`psf_grid` already made)."""
    g = grid or psf_grid(wf, aberrations, pad)
    peak = np.unravel_index(np.argmax(g.intensity), g.intensity.shape)
    index = np.array([peak[1], peak[0]], np.float64)
    index = np.where(index > g.size / 2, index - g.size, index)
    centre = g.index_to_mm @ index
    half = 4.0 * wf.wavelength_mm * wf.working_f_number
    # first the central half of that window at the same spacing (a quarter of the samples: the
    # half-maximum region of a PSF near the diffraction limit, radius ~0.5 λN, lies well inside);
    # then, as before, the whole window and wider ones. Same samples as the whole window's where
    # its half-maximum region lies inside the central half (unless a detached lobe above half the
    # peak lies between 2 λN and 4 λN)
    tries = ([(0.5 * half, (samples - 1) // 2 + 1)] if samples % 4 == 1 else []) + [
        (half * 2.0**k, samples) for k in range(6)
    ]
    for half, n in tries:  # widen the window until the half-maximum region lies inside it
        c = np.linspace(-half, half, n)
        gx, gy = np.meshgrid(c, c, indexing="xy")
        values = g.at(np.stack([gx, gy], axis=-1) + centre)
        above = values >= 0.5 * values.max()
        if not (above[0].any() or above[-1].any() or above[:, 0].any() or above[:, -1].any()):
            break
    cell = (c[1] - c[0]) ** 2
    return float(2.0 * math.sqrt(above.sum() * cell / math.pi)) * 1e-3
