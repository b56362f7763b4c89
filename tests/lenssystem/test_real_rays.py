"""lenssim.lenssystem.trace (real rays) against outside references:

- rayoptics 0.9.8 (a lens-design package; optional): the same rays traced through a double Gauss,
  a Cooke triplet and an aspheric singlet (conic, A4, A6) with catalog glasses (Schott, which
  rayoptics evaluates through opticalglass with the same coefficients), at three wavelengths,
  three fields and a fan plus skew rays of the pupil: every surface intercept, the transverse
  aberration at the image plane, and which rays the semi-diameters block;
- third-order theory: a plano-convex N-BK7 singlet's longitudinal spherical aberration vs
  −S_I/(2n'u'²), its h² growth, the fifth-order departure, and the ratio of its two orientations
  vs the thin-lens shape-factor formula (Welford 1986);
- the lensmaker's equation (thick and thin) with the Schott datasheet's Sellmeier n(λ), 450–700 nm;
- the surface equation itself (aspheric hits), the float32 Dr.Jit kernel vs float64 numpy,
  reversibility, and the ends of a ray: total internal reflection, semi-diameters, a polygonal stop.

Tolerances are a few times the measured errors (stated next to each).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from lenssim.lenssystem import camera, media, paraxial, seidel
from lenssim.lenssystem.prescription import AIR, Prescription, Surface
from lenssim.lenssystem.trace import trace, trace_numpy, trace_surfaces

#: F, d and C lines (nm); d is the primary (image plane, pupils).
WAVELENGTHS_NM = (486.1327, 587.5618, 656.2725)
PRIMARY_NM = WAVELENGTHS_NM[1]
#: The plane the test rays start from (mm before the first vertex); rayoptics' object surface.
START_GAP_MM = 10.0
SHIPPED = Path(__file__).resolve().parents[2] / "lenses"


# ----------------------------------------------------------------------------- test lenses
def _lens(name, rows, stop, aspheres=None):
    """rows: (radius, thickness, Schott glass or None for air, semi-diameter); ``stop``: the
    stop's row; aspheres: {row: (conic, (A4, A6, …))}."""
    aspheres = aspheres or {}
    surfaces = []
    for i, (r, t, g, sd) in enumerate(rows):
        medium = AIR if g is None else media.glass(g, "Schott")
        k, a = aspheres.get(i, (0.0, ()))
        surfaces.append(Surface(r, t, medium, sd, conic=k, aspheric=tuple(a), is_stop=(i == stop)))
    return Prescription(name, tuple(surfaces))


def dgauss():
    """pbrt-v4's dgauss.50mm.dat (US 2,673,491 after Smith, *Modern Lens Design*), each model
    index replaced by the Schott glass nearest in n_d (N-BAF10 1.670, N-SF15 1.699, F5 1.603,
    N-SSK5 1.658, N-SF1 1.717)."""
    rows = [
        (29.475, 3.76, "N-BAF10", 12.6),
        (84.83, 0.12, None, 12.6),
        (19.275, 4.025, "N-BAF10", 11.5),
        (40.77, 3.275, "N-SF15", 11.5),
        (12.75, 5.705, None, 9.0),
        (0.0, 4.5, None, 8.55),
        (-14.495, 1.18, "F5", 8.5),
        (40.77, 6.065, "N-SSK5", 10.0),
        (-20.385, 0.19, None, 10.0),
        (437.065, 3.22, "N-SF1", 10.0),
        (-39.73, 0.0, None, 10.0),
    ]
    return _lens("dgauss", rows, stop=5)


def cooke():
    """rayoptics' documentation Cooke triplet (f ≈ 50 mm, f/3.5; N-LAK9 / N-SF5), stop on the
    negative element's rear face."""
    rows = [
        (23.713, 4.831, "N-LAK9", 10.0),
        (7331.288, 5.86, None, 10.0),
        (-24.456, 0.975, "N-SF5", 5.0),
        (21.896, 4.822, None, 4.8),
        (86.759, 3.127, "N-LAK9", 8.0),
        (-20.4942, 41.2365, None, 8.0),
    ]
    return _lens("cooke", rows, stop=3)


def asphere():
    """An N-BK7 singlet with a conic, A4 and A6 on its front face, behind a stop 8 mm in front."""
    rows = [(0.0, 8.0, None, 6.0), (30.0, 6.0, "N-BK7", 9.0), (-150.0, 45.0, None, 9.0)]
    return _lens("asphere", rows, stop=0, aspheres={1: (-0.8, (-3e-6, 4e-9))})


#: name → (lens, full field angle in degrees)
LENSES = {"dgauss": (dgauss, 20.0), "cooke": (cooke, 20.0), "asphere": (asphere, 10.0)}
#: The pupil points (relative to the paraxial entrance pupil's radius): the meridional fan
#: (px = 0) and the skew rays of the {−1, −½, 0, ½, 1}² grid inside the unit circle.
PUPIL_POINTS = [
    (px, py) for px in (-1.0, -0.5, 0.0, 0.5, 1.0) for py in (-1.0, -0.5, 0.0, 0.5, 1.0) if px * px + py * py <= 1.0
]
FIELDS = (0.0, 0.7, 1.0)


def _field_rays(p, field_deg, pupil_scale=1.0):
    """Rays from an object at infinity, tilted by ``field_deg`` towards +y, aimed at each
    :data:`PUPIL_POINTS` of the paraxial entrance pupil (primary wavelength), starting on the
    plane z = −START_GAP_MM: (origins (N, 3), directions (N, 3))."""
    entrance, _ = paraxial.pupils(p, p.indices(PRIMARY_NM))
    r, z_ep = pupil_scale * entrance.diameter_mm / 2, entrance.position_z_mm
    th = math.radians(field_deg)
    d = np.array([0.0, math.sin(th), math.cos(th)])
    at_pupil = np.array([[px * r, py * r, z_ep] for px, py in PUPIL_POINTS])
    origins = at_pupil + ((-START_GAP_MM - z_ep) / d[2]) * d
    return origins, np.tile(d, (len(origins), 1))


def _image_z(p):
    """The paraxial rear focal plane at the primary wavelength (the image plane of the tests)."""
    return paraxial.cardinal_points(p, p.indices(PRIMARY_NM)).rear_focal_z_mm


def _lenssim_trace(p, wavelength_nm, origins, directions):
    """(hits (S, N, 3), image points (N, 3), alive (N,)): lenssim's trace, the stop opened fully
    (only the semi-diameters clip), the last ray carried on to the image plane."""
    path = []
    points, dirs, alive = trace_numpy(p, wavelength_nm, origins, directions, stop_radius=math.inf, path=path)
    hits = np.stack([np.stack(h, 1) for h in path])
    image = points + ((_image_z(p) - points[:, 2]) / dirs[:, 2])[:, None] * dirs
    return hits, image, alive


# ----------------------------------------------------------------------------- rayoptics reference
def _LenssimIndex(medium):
    """A model glass for rayoptics with lenssim's own n(λ) (the two-term Cauchy fit, which
    rayoptics does not have; the glass model itself is tested in test_media.py)."""
    from opticalglass.opticalmedium import ConstantIndex

    class LenssimIndex(ConstantIndex):
        def calc_rindex(self, wv_nm):
            return float(medium.index(float(wv_nm)))

        def rindex(self, wv_nm):
            return self.calc_rindex(wv_nm)

    return LenssimIndex(medium.n_d, medium.name)


def _rayoptics_model(p):
    """p in rayoptics: the object surface START_GAP_MM before the first vertex, the image surface
    at :func:`_image_z`; glasses by name and catalog (rayoptics reads them with opticalglass)."""
    pytest.importorskip("rayoptics")
    from rayoptics.elem.profiles import EvenPolynomial
    from rayoptics.optical.opticalmodel import OpticalModel
    from rayoptics.raytr.opticalspec import FieldSpec, PupilSpec, WvlSpec

    opm = OpticalModel()
    sm, osp = opm["seq_model"], opm["optical_spec"]
    osp["pupil"] = PupilSpec(osp, key=["object", "epd"], value=10.0)
    osp["fov"] = FieldSpec(osp, key=["object", "angle"], value=10.0, flds=[0.0, 1.0], is_relative=True)
    osp["wvls"] = WvlSpec([(w, 1.0) for w in WAVELENGTHS_NM], ref_wl=1)
    opm.radius_mode = True
    sm.gaps[0].thi = START_GAP_MM
    for s in p.surfaces:
        if s.medium.kind == "catalog":
            glass = [s.medium.name, s.medium.catalog]
        else:
            glass = [] if s.medium.kind == "air" else [_LenssimIndex(s.medium)]
        sm.add_surface([s.radius_mm, s.thickness_mm] + glass, sd=s.semi_diameter_mm)
        if s.conic or s.aspheric:
            sm.ifcs[sm.cur_surface].profile = EvenPolynomial(r=s.radius_mm, cc=s.conic, coefs=[0.0] + list(s.aspheric))
        if s.is_stop:
            sm.set_stop()
    sm.gaps[-1].thi = _image_z(p) - p.vertex_z_mm()[-1]
    opm.update_model()
    return opm


def _rayoptics_trace(opm, p, wavelength_nm, origins, directions):
    """(hits (S, N, 3) in the lens frame, image points (N, 3)): rayoptics' real-ray trace
    (rayoptics.raytr.trace.trace: Newton on the profile, here to eps = 1e-14 mm instead of its
    default 1e-12, vector Snell), no aperture checks; NaN rows for a ray it reports missed or
    totally reflected."""
    from rayoptics.raytr import trace as rt
    from rayoptics.raytr.traceerror import TraceError

    vertices = np.array(p.vertex_z_mm())
    count = len(p.surfaces)
    hits = np.full((count, len(origins), 3), np.nan)
    image = np.full((len(origins), 3), np.nan)
    for j, (o, d) in enumerate(zip(origins, directions, strict=True)):
        try:
            ray, _opl, _wvl = rt.trace(
                opm["seq_model"], np.array([o[0], o[1], 0.0]), np.array(d), wavelength_nm, eps=1e-14
            )
        except TraceError:
            continue
        for i in range(count):  # ray[0] is the object surface, ray[i + 1] surface i, ray[-1] the image
            hits[i, j] = np.asarray(ray[i + 1][0]) + (0.0, 0.0, vertices[i])
        image[j] = np.asarray(ray[-1][0]) + (0.0, 0.0, _image_z(p))
    return hits, image


def _compare_with_rayoptics(p, full_field_deg):
    """Trace 3 wavelengths × 3 fields × the pupil points in lenssim and in rayoptics; check per
    set that rayoptics traces the centre ray and every ray lenssim passes, and that lenssim
    passes a ray iff all of rayoptics' intercepts lie within the semi-diameters (rays within
    1e-9 mm of an edge left out). Returns (worst intercept difference, worst transverse-aberration
    difference, largest transverse aberration, rays passed, rays blocked), mm."""
    opm = _rayoptics_model(p)
    sd = np.array([s.semi_diameter_mm for s in p.surfaces])
    centre = PUPIL_POINTS.index((0.0, 0.0))
    worst_hit = worst_ta = largest_ta = 0.0
    passed = blocked = 0
    for wavelength in WAVELENGTHS_NM:
        for field in FIELDS:
            origins, directions = _field_rays(p, field * full_field_deg)
            ours_hits, ours_image, alive = _lenssim_trace(p, wavelength, origins, directions)
            ref_hits, ref_image = _rayoptics_trace(opm, p, wavelength, origins, directions)
            traced = np.isfinite(ref_image[:, 0])
            assert traced[centre] and not np.any(alive & ~traced)
            worst_hit = max(
                worst_hit,
                np.abs(ours_hits[:, traced] - ref_hits[:, traced]).max(),
                np.abs(ours_image[traced] - ref_image[traced]).max(),
            )
            ours_ta = ours_image[:, :2] - ours_image[centre, :2]
            ref_ta = ref_image[:, :2] - ref_image[centre, :2]
            worst_ta = max(worst_ta, np.abs(ours_ta[traced] - ref_ta[traced]).max())
            largest_ta = max(largest_ta, np.abs(ref_ta[alive]).max(initial=0.0))
            r_ref = np.hypot(ref_hits[..., 0], ref_hits[..., 1])
            inside = traced & np.all(r_ref <= sd[:, None], axis=0)
            clear = ~traced | (np.abs(r_ref - sd[:, None]).min(axis=0) > 1e-9)
            np.testing.assert_array_equal(alive[clear], inside[clear])
            passed, blocked = passed + int(alive.sum()), blocked + int((~alive).sum())
    return worst_hit, worst_ta, largest_ta, passed, blocked


@pytest.mark.parametrize("name", sorted(LENSES))
def test_real_rays_match_rayoptics(name):
    """Every surface intercept and the image-plane point of 3 wavelengths × 3 fields × 21 pupil
    points; the transverse aberration (image point minus that of the pupil's centre ray, at the
    d-line's paraxial focus); and the rays the semi-diameters pass, from rayoptics' intercepts."""
    make, full_field = LENSES[name]
    worst_hit, worst_ta, largest_ta, passed, blocked = _compare_with_rayoptics(make(), full_field)
    # measured (float64 round-off): intercepts ≤ 3.9e-14 mm (dgauss), 2.5e-14 (Cooke), 1.1e-14
    # (asphere; 8.1e-13 with rayoptics' default Newton eps); transverse aberrations ≤ 4.1e-14 mm
    assert worst_hit <= 2e-13, worst_hit
    assert worst_ta <= 2e-13, worst_ta
    assert largest_ta > 0.01  # mm: real aberrations are compared (measured 0.044 … 0.38 mm)
    # wide open the double Gauss (f/2; 78 of 189 pass) and the Cooke (f/3.9; 85) vignette, the asphere does not
    assert passed >= 70 and (blocked > 0) == (name != "asphere"), (passed, blocked)


def _shipped_lenses():
    return sorted(p.name for p in SHIPPED.glob("*.*") if p.suffix in (".toml", ".dat", ".zmx")) or ["(none)"]


@pytest.mark.parametrize("file", _shipped_lenses())
def test_shipped_lenses_match_rayoptics(file):
    """The same comparison for every lens in lenses/ as load_lens reads it, over the field of a
    36 × 24 mm frame (half-diagonal 21.6 mm; at most 38°); rayoptics evaluates the catalog
    glasses itself and lenssim's index for model glasses."""
    if file == "(none)":
        pytest.skip("no shipped lenses yet")
    from lenssim.lenssystem.readers import load_lens

    p = load_lens(SHIPPED / file)
    efl = paraxial.cardinal_points(p, p.indices(PRIMARY_NM)).efl_mm
    field = min(38.0, math.degrees(math.atan(21.6 / efl)))
    worst_hit, worst_ta, largest_ta, passed, blocked = _compare_with_rayoptics(p, field)
    # measured over the 8 files: intercepts ≤ 8.5e-14 mm (telephoto), transverse aberrations ≤ 5.7e-14 mm
    assert worst_hit <= 5e-13, worst_hit
    assert worst_ta <= 2e-13, worst_ta
    assert largest_ta > 1e-3 and passed >= 40, (largest_ta, passed)


# ----------------------------------------------------------------------------- spherical aberration
BK7 = "N-BK7"
PC_RADIUS_MM, PC_THICKNESS_MM, PC_SD_MM = 25.8, 5.3, 12.0


def _plano_convex(curved_first):
    """N-BK7, R = 25.8 mm, t = 5.3 mm, the stop on the first surface; ``curved_first``: the
    convex side towards the object (the orientation of least spherical aberration)."""
    g = media.glass(BK7, "Schott")
    if curved_first:
        s = (Surface(PC_RADIUS_MM, PC_THICKNESS_MM, g, PC_SD_MM, is_stop=True), Surface(0.0, 50.0, AIR, PC_SD_MM))
    else:
        s = (Surface(0.0, PC_THICKNESS_MM, g, PC_SD_MM, is_stop=True), Surface(-PC_RADIUS_MM, 50.0, AIR, PC_SD_MM))
    return Prescription("convex-plano" if curved_first else "plano-convex", s)


def _real_lsa(p, h):
    """Where lenssim's real ray parallel to the axis at height ``h`` meets the axis, minus the
    paraxial focus (mm; < 0: in front of it)."""
    points, dirs, alive = trace_numpy(p, PRIMARY_NM, [[h, 0.0, -1.0]], [[0.0, 0.0, 1.0]])
    assert alive[0]
    z = points[0, 2] - points[0, 0] * dirs[0, 2] / dirs[0, 0]
    return z - paraxial.cardinal_points(p, p.indices(PRIMARY_NM)).rear_focal_z_mm


def _seidel_lsa(p, h):
    """−S_I/(2n'u'²) for the marginal ray of height h at the stop (the first surface)."""
    n = p.indices(PRIMARY_NM)
    marginal = paraxial.marginal_ray(p, n, stop_semi_diameter_mm=h)
    chief = paraxial.chief_ray(p, n, field_slope=0.1)
    return seidel.longitudinal_spherical_mm(seidel.seidel_sums(p, n, marginal, chief).totals[0], marginal)


@pytest.mark.parametrize("curved_first", [True, False])
def test_plano_convex_spherical_aberration_follows_seidel(curved_first):
    """LSA(h) = a·h² + b·h⁴ + …: at small h the real rays give the third-order a·h², the
    relative excess (the fifth-order share b·h²/a) grows as h², and at f/2.2 it is several %."""
    p = _plano_convex(curved_first)
    heights = (0.125, 0.25, 0.5, 1.0, 2.0, 4.0)
    real = np.array([_real_lsa(p, h) for h in heights])
    third = np.array([_seidel_lsa(p, h) for h in heights])
    assert np.all(real < 0) and np.all(third < 0)  # undercorrected: the marginal focus lies in front
    np.testing.assert_allclose(third / np.square(heights), third[0] / heights[0] ** 2, rtol=1e-12)  # ∝ h²
    excess = real / third - 1
    # measured at h = 0.125 mm: 6.8e-6 (convex side first), 1.0e-5 (flat side first)
    assert abs(excess[0]) < 3e-5
    # the excess grows as h²: measured ratios per doubling 4.0002 … 4.075 (its own h⁴ share at 4 mm)
    np.testing.assert_allclose(excess[1:] / excess[:-1], 4.0, rtol=0.03)
    # departure at the full aperture (h = 11 mm, f/2.2): measured 5.9 % and 10.1 %
    wide = _real_lsa(p, 11.0) / _seidel_lsa(p, 11.0) - 1
    assert (0.05 < wide < 0.07) if curved_first else (0.09 < wide < 0.11)


def test_plano_convex_orientation_ratio_follows_the_thin_lens_shape_factor():
    """Object at infinity (conjugate factor C = −1), shape factor B = (c1+c2)/(c1−c2) = ±1:
    S_I ∝ (n/(n−1))² + (n+2)/(n(n−1)²)·B² + 4(n+1)/(n(n−1))·B·C + (3n+2)/n·C² (Welford 1986), the
    same f and u' in both orientations, so LSA(flat first)/LSA(curved first) = S_I(B=−1)/S_I(B=1)."""
    n = float(media.glass(BK7, "Schott").index(PRIMARY_NM))
    t0, t1 = (n / (n - 1)) ** 2, (n + 2) / (n * (n - 1) ** 2)
    t2, t3 = 4 * (n + 1) / (n * (n - 1)), (3 * n + 2) / n

    def thin(B, C=-1.0):
        return t0 + t1 * B * B + t2 * B * C + t3 * C * C

    expected = thin(-1.0) / thin(1.0)  # 3.93 for N-BK7
    h = 0.25
    real = _real_lsa(_plano_convex(False), h) / _real_lsa(_plano_convex(True), h)
    thick = _seidel_lsa(_plano_convex(False), h) / _seidel_lsa(_plano_convex(True), h)
    # measured: real 4.001 vs thin 3.929 (1.8 %, the 5.3 mm thickness); real vs the thick lens's
    # own S_I ratio 1.5e-5 (the fifth-order share at h = 0.25 mm)
    assert 3.5 < expected < 4.2
    assert real == pytest.approx(expected, rel=0.04)
    assert real == pytest.approx(thick, rel=1e-4)
    assert real > 3.5  # the convex side towards the object has ~4× less spherical aberration


# ----------------------------------------------------------------------------- focal shift with λ
#: N-BK7 Sellmeier coefficients from the Schott datasheet (B1, B2, B3, C1, C2, C3; C in µm²).
BK7_SELLMEIER = (1.03961212, 0.231792344, 1.01046945, 0.00600069867, 0.0200179144, 103.560653)


def _n_bk7(wavelength_nm):
    B1, B2, B3, C1, C2, C3 = BK7_SELLMEIER
    l2 = (wavelength_nm * 1e-3) ** 2
    return math.sqrt(1 + B1 * l2 / (l2 - C1) + B2 * l2 / (l2 - C2) + B3 * l2 / (l2 - C3))


@pytest.mark.parametrize("r1,r2,t", [(50.0, -50.0, 5.0), (PC_RADIUS_MM, 0.0, PC_THICKNESS_MM), (80.0, 200.0, 4.0)])
def test_focal_shift_across_wavelengths_follows_the_lensmaker(r1, r2, t):
    """EFL(λ), 450–700 nm, from lenssim's real rays (camera.efl_mm) and its paraxial cardinal
    points, vs the thick-lens lensmaker's equation 1/f = (n−1)(c1 − c2) + (n−1)²·t·c1·c2/n and
    BFL = f·(1 − (n−1)·t·c1/n), n(λ) from the datasheet's Sellmeier formula."""
    g = media.glass(BK7, "Schott")
    p = Prescription("singlet", (Surface(r1, t, g, 10.0, is_stop=True), Surface(r2, 50.0, AIR, 10.0)))
    c1, c2 = 1 / r1, (0.0 if r2 == 0 else 1 / r2)
    wavelengths = np.linspace(450.0, 700.0, 11)
    real, par, formula, bfl, bfl_formula = [], [], [], [], []
    for wl in wavelengths:
        n = _n_bk7(wl)
        f = 1 / ((n - 1) * (c1 - c2) + (n - 1) ** 2 * t * c1 * c2 / n)
        cp = paraxial.cardinal_points(p, p.indices(wl))
        real.append(camera.efl_mm(p, wl))
        par.append(cp.efl_mm)
        formula.append(f)
        bfl.append(cp.bfl_mm)
        bfl_formula.append(f * (1 - (n - 1) * t * c1 / n))
    real, par, formula = np.array(real), np.array(par), np.array(formula)
    # measured: paraxial ≤ 2.2e-16 relative, BFL ≤ 5.7e-14 mm (the Sellmeier written here equals the table's)
    np.testing.assert_allclose(par, formula, rtol=1e-13)
    np.testing.assert_allclose(bfl, bfl_formula, rtol=0, atol=3e-13)
    # measured: real-ray EFL ≤ 7.0e-8 relative, the O(h²) aberration of efl_mm's ray at h = 0.01 mm
    np.testing.assert_allclose(real, formula, rtol=2e-7)
    # the focal shift f(λ) − f(587.56 nm) (1.1 to 6.0 mm over 450–700 nm): measured ≤ 4.2e-8 mm
    # from the formula's, i.e. ≤ 1.6e-10 of f
    n_d = _n_bk7(PRIMARY_NM)
    f_d = 1 / ((n_d - 1) * (c1 - c2) + (n_d - 1) ** 2 * t * c1 * c2 / n_d)
    shift = real - camera.efl_mm(p, PRIMARY_NM)
    np.testing.assert_allclose(shift, formula - f_d, rtol=0, atol=1e-9 * abs(f_d))
    assert np.all(np.diff(shift) > 0) and shift[-1] - shift[0] > 1.0  # normal dispersion: blue focuses nearer


def test_thin_singlet_follows_the_thin_lensmaker():
    """t = 1 µm: 1/f = (n−1)(1/R1 − 1/R2) to the O(t) term (measured ≤ 3.4e-6 relative); the
    F–C focal shift f_C − f_F = f_d·(n_d − 1)(n_F − n_C)/((n_F − 1)(n_C − 1)), close to f_d/V_d
    (0.59 % apart for N-BK7, V_d = 64.17)."""
    g = media.glass(BK7, "Schott")
    p = Prescription("thin", (Surface(50.0, 1e-3, g, 10.0, is_stop=True), Surface(-50.0, 50.0, AIR, 10.0)))
    for wl in (450.0, 550.0, 650.0, 700.0):
        f = 1 / ((_n_bk7(wl) - 1) * (1 / 50.0 + 1 / 50.0))
        assert camera.efl_mm(p, wl) == pytest.approx(f, rel=1e-5)
    n_f, n_d, n_c = (_n_bk7(w) for w in WAVELENGTHS_NM)
    f_f, f_d, f_c = (camera.efl_mm(p, w) for w in WAVELENGTHS_NM)
    # measured: 2.2e-6 relative (the O(t) term)
    assert f_c - f_f == pytest.approx(f_d * (n_d - 1) * (n_f - n_c) / ((n_f - 1) * (n_c - 1)), rel=1e-5)
    assert f_c - f_f == pytest.approx(f_d / 64.17, rel=0.01)


# ----------------------------------------------------------------------------- the surfaces
def _sag_reference(surface, s):
    """The sag of the module docstring, written again: c·s/(1 + √(1 − (1+k)c²s)) + Σ A_{2i}·s^i."""
    c, k = surface.curvature_per_mm, surface.conic
    z = c * s / (1 + np.sqrt(1 - (1 + k) * c * c * s))
    for i, a in enumerate(surface.aspheric, start=2):
        z = z + a * s**i
    return z


def _strong_asphere():
    """A strongly aspheric front face (k = −2.5, A4 … A10) over a 12 mm semi-diameter: the sag
    departs from the conic by ~0.3 mm at the rim."""
    rows = [(0.0, 5.0, None, 10.0), (25.0, 7.0, "N-BK7", 12.0), (-80.0, 40.0, None, 12.0)]
    return _lens("strong", rows, stop=0, aspheres={1: (-2.5, (2e-5, -3e-8, 5e-11, -2e-14))})


@pytest.mark.parametrize("make", [asphere, _strong_asphere], ids=["asphere", "strong"])
def test_aspheric_hits_lie_on_the_surface(make):
    """Newton's hits satisfy z − z_vertex − sag(x² + y²) = 0 to < 1e-14 mm over the whole
    aperture (a 41 × 41 grid of parallel rays at 0° and 15°)."""
    p = make()
    index = next(i for i, s in enumerate(p.surfaces) if s.is_aspheric)
    surface, z_vertex = p.surfaces[index], p.vertex_z_mm()[index]
    grid = np.linspace(-1.0, 1.0, 41) * p.surfaces[0].semi_diameter_mm
    x, y = (a.ravel() for a in np.meshgrid(grid, grid))
    worst, count = 0.0, 0
    for field_deg in (0.0, 15.0):
        th = math.radians(field_deg)
        origins = np.column_stack([x, y - 1.0 * math.tan(th), np.full_like(x, -1.0)])
        directions = np.tile([0.0, math.sin(th), math.cos(th)], (len(x), 1))
        path = []
        _, _, alive = trace_numpy(p, PRIMARY_NM, origins, directions, path=path)
        hx, hy, hz = (v[alive] for v in path[index])
        residual = hz - z_vertex - _sag_reference(surface, hx * hx + hy * hy)
        worst, count = max(worst, float(np.abs(residual).max())), count + int(alive.sum())
    assert count > 1500
    # measured: 9.4e-16 mm (asphere), 8.9e-16 mm (strong): round-off, after NEWTON_STEPS = 6
    assert worst < 1e-14, worst


def test_dr_jit_float32_trace_matches_numpy_float64():
    """2000 random rays (fields to 20°, the whole entrance pupil) through the double Gauss in the
    float32 Dr.Jit (LLVM) kernel and in float64 numpy: the same rays pass (away from the edges:
    1e-4 mm) and every intercept agrees within float32 precision."""
    dr = pytest.importorskip("drjit")
    if not dr.has_backend(dr.JitBackend.LLVM):
        pytest.skip("Dr.Jit has no LLVM backend here")
    from drjit.llvm import Bool, Float

    from lenssim.lens.xp import dr_math

    p = dgauss()
    entrance, _ = paraxial.pupils(p, p.indices(PRIMARY_NM))
    rng = np.random.default_rng(7)
    count = 2000
    r = entrance.diameter_mm / 2 * np.sqrt(rng.random(count))
    phi, field = 2 * math.pi * rng.random(count), np.radians(20.0 * rng.random(count))
    directions = np.column_stack([np.zeros(count), np.sin(field), np.cos(field)])
    at_pupil = np.column_stack([r * np.cos(phi), r * np.sin(phi), np.full(count, entrance.position_z_mm)])
    origins = at_pupil + ((-START_GAP_MM - entrance.position_z_mm) / directions[:, 2])[:, None] * directions
    path64 = []
    _, dirs64, alive64 = trace_numpy(p, PRIMARY_NM, origins, directions, stop_radius=math.inf, path=path64)
    path32 = []
    o32 = tuple(Float(origins[:, i].astype(np.float32)) for i in range(3))
    d32 = tuple(Float(directions[:, i].astype(np.float32)) for i in range(3))
    _, (dx, dy, dz), alive32 = trace(
        dr_math("llvm"),
        trace_surfaces(p),
        o32,
        d32,
        p.indices(PRIMARY_NM),
        False,
        math.inf,
        0,
        0.0,
        dr.full(Bool, True, count),
        path32,
    )
    alive32 = np.array(alive32, bool)
    sd = np.array([s.semi_diameter_mm for s in p.surfaces])
    margin = np.abs(np.stack([np.hypot(h[0], h[1]) for h in path64]) - sd[:, None])
    clear = np.nanmin(margin, axis=0) > 1e-4
    np.testing.assert_array_equal(alive32[clear], alive64[clear])
    assert clear.sum() > 0.99 * count and 0.5 * count < alive64.sum() < 0.9 * count
    both = alive32 & alive64
    worst = max(
        float(np.abs(np.array(a32, np.float64) - a64)[both].max())
        for hit64, hit32 in zip(path64, path32, strict=True)
        for a64, a32 in zip(hit64, hit32, strict=True)
    )
    # measured: 9.5e-6 mm (z up to 32 mm: float32's ulp there is 3.8e-6 mm); 1467 of 2000 pass
    assert worst < 3e-5, worst
    d = np.column_stack([np.array(v, np.float64) for v in (dx, dy, dz)])
    # measured: 1.1e-6
    assert np.abs(d - dirs64)[both].max() < 5e-6


def test_a_reversed_ray_retraces_its_path():
    """Trace forward, then backward (backward=True, the pupil code's direction) from the last
    hit with the direction reversed: it returns through the same hits (measured ≤ 6.2e-15 mm)
    and leaves along the reversed incoming direction (≤ 1.1e-15)."""
    p = cooke()
    origins, directions = _field_rays(p, 14.0, pupil_scale=0.6)
    path = []
    points, dirs, alive = trace_numpy(p, PRIMARY_NM, origins, directions, stop_radius=math.inf, path=path)
    assert alive.all()
    back_path = []
    # start just behind the last surface so the first (backward) hit is the last surface itself
    start = points + 1e-3 * dirs
    b_points, b_dirs, b_alive = trace_numpy(
        p, PRIMARY_NM, start, -dirs, backward=True, stop_radius=math.inf, path=back_path
    )
    assert b_alive.all()
    for forward, backward in zip(path, reversed(back_path), strict=True):
        assert np.abs(np.stack(forward, 1) - np.stack(backward, 1)).max() < 5e-14
    unit = directions / np.linalg.norm(directions, axis=1, keepdims=True)
    assert np.abs(b_dirs + unit).max() < 1e-14


# ----------------------------------------------------------------------------- the ends of a ray
def test_total_internal_reflection_ends_the_ray():
    """A flat-fronted N-BK7 hemisphere-like lens (rear radius −10 mm): a ray parallel to the axis
    at height h meets the rear face at sin i = h/10, beyond the critical 1/n for h > 6.59 mm; rays
    just either side of that height live and die, as in rayoptics (which raises TraceTIRError)."""
    g = media.glass(BK7, "Schott")
    p = Prescription("tir", (Surface(0.0, 6.0, g, 9.5, is_stop=True), Surface(-10.0, 20.0, AIR, 9.5)))
    critical_h = 10.0 / float(g.index(PRIMARY_NM))
    heights = np.array([0.0, 3.0, critical_h - 1e-6, critical_h + 1e-6, 8.0, 9.0])
    origins = np.column_stack([heights, np.zeros_like(heights), np.full_like(heights, -1.0)])
    _, _, alive = trace_numpy(p, PRIMARY_NM, origins, np.tile([0.0, 0.0, 1.0], (len(heights), 1)))
    np.testing.assert_array_equal(alive, [True, True, True, False, False, False])
    pytest.importorskip("rayoptics")
    from rayoptics.raytr import trace as rt
    from rayoptics.raytr.traceerror import TraceTIRError

    opm = _rayoptics_model(p)
    for h, ok in zip(heights, alive, strict=True):
        if ok:
            rt.trace(opm["seq_model"], np.array([h, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]), PRIMARY_NM)
        else:
            with pytest.raises(TraceTIRError):
                rt.trace(opm["seq_model"], np.array([h, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]), PRIMARY_NM)


def test_a_semi_diameter_ends_the_ray():
    """A biconvex N-BK7 singlet whose rear face is clear to 6 mm only (the front to 10): an
    oblique ray whose hit on the rear face lies 1e-6 mm beyond 6 mm dies, one 1e-6 mm inside
    lives (the hit radius read from the trace's path; the start height found by bisection)."""
    g = media.glass(BK7, "Schott")
    p = Prescription("clipped", (Surface(40.0, 5.0, g, 10.0, is_stop=True), Surface(-40.0, 40.0, AIR, 6.0)))
    th = math.radians(8.0)
    d = np.array([0.0, math.sin(th), math.cos(th)])

    def rear_hit(y0):
        path = []
        _, _, alive = trace_numpy(p, PRIMARY_NM, [[0.0, y0, -1.0]], [d], path=path)
        return math.hypot(path[1][0][0], path[1][1][0]), bool(alive[0])

    lo, hi = 0.0, 9.0  # rear-face hit radius below / above 6 mm for these start heights
    assert rear_hit(lo)[0] < 6.0 < rear_hit(hi)[0]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if rear_hit(mid)[0] < 6.0 else (lo, mid)
    # the rear hit moves ~0.9 mm per mm of start height: ±2e-6 in y0 is ±~1.8e-6 mm at the rim
    inside, outside = rear_hit(lo - 2e-6), rear_hit(hi + 2e-6)
    assert inside[1] and 6.0 - 1e-5 < inside[0] < 6.0
    assert not outside[1] and 6.0 < outside[0] < 6.0 + 1e-5
    assert rear_hit(lo - 2e-6)[0] < p.surfaces[0].semi_diameter_mm  # the front face passes both


def _inside_polygon(x, y, circumradius, blades, rotation_rad):
    """Independent point-in-regular-polygon: inside every edge's half-plane (edges between the
    vertices at rotation + 2πj/blades)."""
    angles = rotation_rad + 2 * math.pi * np.arange(blades + 1) / blades
    vx, vy = circumradius * np.cos(angles), circumradius * np.sin(angles)
    inside = np.ones_like(x, bool)
    for j in range(blades):
        ex, ey = vx[j + 1] - vx[j], vy[j + 1] - vy[j]
        inside &= ex * (y - vy[j]) - ey * (x - vx[j]) >= 0  # counter-clockwise: the inside on the left
    return inside


@pytest.mark.parametrize("blades,rotation_deg", [(5, 0.0), (6, 17.0), (9, 11.0)])
def test_a_polygonal_stop_clips_at_the_polygon(blades, rotation_deg):
    """The double Gauss's stop (inside the lens) as an N-gon: rays through its plane live iff their
    hit there lies inside the polygon — at its vertices and edge midpoints ±1e-6 relative, and for
    400 random pupil points against an independent half-plane test."""
    p = dgauss()
    stop = p.stop_index
    rotation = math.radians(rotation_deg)
    radius = 4.0
    front = Prescription("front", p.surfaces[:stop])
    # aim rays at given stop points: trace from the stop backwards (object side) and reverse
    apothem = radius * math.cos(math.pi / blades)
    targets = []
    for j in range(blades):
        vertex = rotation + 2 * math.pi * j / blades
        for r, a in ((radius, vertex), (apothem, vertex + math.pi / blades)):
            for scale in (1 - 1e-6, 1 + 1e-6):
                targets.append((r * scale * math.cos(a), r * scale * math.sin(a)))
    rng = np.random.default_rng(5)
    rr, aa = radius * 1.05 * np.sqrt(rng.random(400)), 2 * math.pi * rng.random(400)
    targets += list(zip(rr * np.cos(aa), rr * np.sin(aa), strict=True))
    targets = np.array(targets)
    z_stop = p.vertex_z_mm()[stop]
    start = np.column_stack([targets, np.full(len(targets), z_stop)])
    toward_object = np.tile([0.0, 0.02, -1.0], (len(targets), 1))
    b_points, b_dirs, b_alive = trace_numpy(
        front, PRIMARY_NM, start, toward_object, backward=True, stop_radius=math.inf
    )
    assert b_alive.all()
    origins = b_points + 5.0 * b_dirs  # 5 mm further out in object space
    path = []
    _, _, alive = trace_numpy(
        p, PRIMARY_NM, origins, -b_dirs, stop_radius=radius, blades=blades, rotation_rad=rotation, path=path
    )
    x, y = path[stop][0], path[stop][1]
    np.testing.assert_allclose(np.column_stack([x, y]), targets, rtol=0, atol=1e-9)  # the aim is exact
    # all rays pass the semi-diameters with the stop opened: only the polygon decides
    _, _, open_alive = trace_numpy(p, PRIMARY_NM, origins, -b_dirs, stop_radius=math.inf)
    assert open_alive.all()
    expected = _inside_polygon(x, y, radius, blades, rotation)
    edges = 4 * blades
    np.testing.assert_array_equal(alive[:edges], np.tile([True, False], 2 * blades))
    np.testing.assert_array_equal(alive, expected)
    inside_circle = np.hypot(x, y) <= radius
    assert np.any(inside_circle & ~alive)  # the polygon, not the circumcircle, clips
