"""lenssim.lenssystem.analysis (the numbers of ``lenssim lens plot``) against closed forms:

- the geometric MTF of a uniform line (|sinc|) and of a Gaussian line (exp(−2π²σ²ν²)), 1 at ν = 0,
  unchanged by a shift;
- the distortion of a lens symmetric about its stop, imaging at unit magnification: 0 by symmetry
  (and not 0 at infinity, the negative control);
- the relative illumination of a thin singlet with the stop at the lens: cos⁴θ;
- the longitudinal colour of a thick singlet at infinity: its back focal length from Gullstrand's
  formula with the glass's n(λ);
- the beam of the axial field fills the entrance pupil's area; the chief ray meets the stop's
  centre; the largest field is where the chief ray first meets a semi-diameter.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from lenssim.lenssystem import analysis, media, paraxial
from lenssim.lenssystem.prescription import AIR, Prescription, Surface
from lenssim.lenssystem.trace import trace_numpy


def _lens(rows, stop):
    """rows: (radius, thickness, medium or None for air, semi-diameter)."""
    return Prescription(
        "test", tuple(Surface(r, t, m or AIR, sd, is_stop=(i == stop)) for i, (r, t, m, sd) in enumerate(rows))
    )


GLASS = media.model_glass(1.6, 50.0)


def symmetric():
    """Two equal meniscus-free elements mirrored about a central stop."""
    return _lens(
        [
            (30.0, 4.0, GLASS, 9.0),
            (200.0, 5.0, None, 9.0),
            (0.0, 5.0, None, 5.0),
            (-200.0, 4.0, GLASS, 9.0),
            (-30.0, 0.0, None, 9.0),
        ],
        stop=2,
    )


# ----------------------------------------------------------------------------- MTF
def test_mtf_is_one_at_zero_and_shift_invariant():
    rng = np.random.default_rng(1)
    x = rng.normal(0.0, 0.01, 2000)
    nu = np.array([0.0, 5.0, 20.0, 80.0])
    m = analysis.geometric_mtf(x, nu)
    assert m[0] == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(analysis.geometric_mtf(x + 3.7, nu), m, atol=1e-9)
    assert np.all(np.diff(m) < 0)


def test_mtf_of_a_uniform_line_is_sinc():
    w = 0.05  # mm
    x = (np.arange(20000) + 0.5) / 20000 * w - w / 2
    nu = np.linspace(0.0, 100.0, 41)
    expected = np.abs(np.sinc(nu * w))  # numpy's sinc is sin(πx)/(πx)
    np.testing.assert_allclose(analysis.geometric_mtf(x, nu), expected, atol=3e-8)  # measured 5.9e-9


def test_mtf_of_a_gaussian_line():
    sigma = 0.004
    # deterministic Gaussian samples: the normal quantiles of a uniform lattice
    from statistics import NormalDist

    x = np.array([NormalDist(0.0, sigma).inv_cdf((i + 0.5) / 40000) for i in range(40000)])
    nu = np.linspace(0.0, 60.0, 13)
    np.testing.assert_allclose(
        analysis.geometric_mtf(x, nu), np.exp(-2 * math.pi**2 * sigma**2 * nu**2), atol=2e-5
    )  # measured 3.7e-6


# ----------------------------------------------------------------------------- distortion
def _unit_magnification_focus_m(p, lens_at_infinity):
    n = p.indices(lens_at_infinity.primary_nm)
    c = paraxial.cardinal_points(p, n)
    object_z = c.front_principal_z_mm - 2.0 * c.efl_mm
    return (lens_at_infinity.entrance_pupil_z_mm - object_z) * 1e-3


def test_symmetric_lens_at_unit_magnification_has_no_distortion():
    p = symmetric()
    far = analysis.setup(p, f_number=8.0)
    lens = analysis.setup(p, f_number=8.0, focus_m=_unit_magnification_focus_m(p, far))
    # the sensor sits at the object plane's mirror image about the stop (z = 9 mm)
    object_z = lens.entrance_pupil_z_mm - lens.focus_distance_mm
    assert lens.sensor_z_mm == pytest.approx(18.0 - object_z, abs=2e-6)  # measured 5.3e-7
    angles = [2.0, 6.0, 10.0, 14.0]
    d = analysis.distortion_percent(lens, angles)
    assert np.all(np.abs(d) < 1e-7), d  # measured <= 1.7e-8 % (the sensor's 5e-7 mm offset)
    # negative control: the same lens at infinity is not free of distortion
    assert np.abs(analysis.distortion_percent(far, angles)).max() > 0.1  # measured 0.27 %


def test_distortion_is_zero_on_axis_and_nan_where_the_chief_ray_is_blocked():
    lens = analysis.setup(symmetric(), f_number=8.0)
    d = analysis.distortion_percent(lens, [0.0, 80.0])
    assert d[0] == 0.0 and math.isnan(d[1])


# ----------------------------------------------------------------------------- relative illumination
def test_thin_singlet_with_the_stop_at_the_lens_follows_cos4():
    singlet = _lens([(80.0, 0.5, media.model_glass(1.5), 6.0), (-80.0, 0.0, None, 6.0)], stop=0)
    lens = analysis.setup(singlet, f_number=16.0)
    angles = np.array([0.0, 10.0, 20.0, 30.0])
    ri = analysis.relative_illumination(lens, angles, grid=512)
    assert ri[0] == 1.0
    np.testing.assert_allclose(ri, np.cos(np.radians(angles)) ** 4, rtol=0.01)  # measured <= 0.54 %


# ----------------------------------------------------------------------------- longitudinal colour
def test_longitudinal_colour_of_a_thick_singlet_is_gullstrands():
    bk7 = media.glass("N-BK7")
    r1, r2, t = 60.0, -90.0, 5.0
    singlet = _lens([(r1, t, bk7, 10.0), (r2, 0.0, None, 10.0)], stop=0)
    lens = analysis.setup(singlet)
    w = np.array([450.0, 500.0, 550.0, 600.0, 700.0])

    def bfl(wavelength):
        n = float(bk7.index(wavelength))
        c1, c2 = 1 / r1, 1 / r2
        phi = (n - 1) * (c1 - c2) + (n - 1) ** 2 * t * c1 * c2 / n
        return (1 - t * (n - 1) * c1 / n) / phi

    expected = np.array([bfl(x) - bfl(550.0) for x in w])
    np.testing.assert_allclose(analysis.longitudinal_colour_mm(lens, w), expected, atol=1e-9)
    assert expected[0] < -0.1 and expected[-1] > 0.1  # a positive crown singlet: blue focuses short


# ----------------------------------------------------------------------------- rays
@pytest.mark.parametrize("angle_deg, f_number", [(12.0, 4.0), (35.0, 8.0), (40.0, 8.0)])
def test_chief_ray_meets_the_stop_centre(angle_deg, f_number):
    """Re-traced through the front group, the chief ray of a field meets the stop's centre. At
    40° it crosses the front vertex plane 9.04 mm from the axis, outside the 9 mm rim, yet meets
    the curved front surface inside it (the aim's starting scan must reach that far)."""
    p = symmetric()
    lens = analysis.setup(p, f_number=f_number)
    b = analysis.chief_ray_offset_mm(lens, angle_deg)
    front = Prescription("front", p.surfaces[: p.stop_index + 1])
    o, d = analysis.object_rays(lens, angle_deg, [0.0], [b])
    points, _, alive = trace_numpy(front, lens.primary_nm, o, d, stop_radius=math.inf)
    assert alive[0] and abs(points[0, 1]) < 1e-9 and abs(points[0, 0]) < 1e-12


@pytest.mark.parametrize("focus_m", [None, 1.0])
def test_beam_centroid_agrees_with_lenssystem_spot(focus_m):
    """The flux-weighted centroid of a beam (a plain lattice) vs lenssim.lenssystem.spot's
    (a lattice with its edge cells refined), off the axis where the cat's eye shapes the spot."""
    from pathlib import Path

    from lenssim.lenssystem import spot
    from lenssim.lenssystem.readers import load_lens

    lens = analysis.setup(
        load_lens(Path(__file__).parents[2] / "lenses" / "dgauss50.toml"), f_number=2.8, focus_m=focus_m
    )
    points, directions = analysis.field_sources(lens, [20.0])
    theirs, _ = spot.spot_centroids(lens, lens.primary_nm, points, directions, grid=64)
    ours = analysis.beam(lens, 20.0, grid=256)
    assert np.array(ours.centroid_mm) == pytest.approx(theirs[0], abs=5e-5)  # measured 1.4e-5 mm


def test_axial_beam_fills_the_entrance_pupil():
    lens = analysis.setup(symmetric(), f_number=8.0)
    beam = analysis.beam(lens, 0.0, grid=200)
    area = len(beam.sensor_mm) * beam.cell_mm2
    r = analysis.entrance_pupil_radius_mm(lens)
    assert area == pytest.approx(math.pi * r * r, rel=0.005)  # measured 0.14 %
    # on axis the spot is round: centred on the chief ray, the same spread in x and y
    assert beam.chief_mm == pytest.approx((0.0, 0.0), abs=1e-12)
    assert np.std(beam.sensor_mm[:, 0]) == pytest.approx(np.std(beam.sensor_mm[:, 1]), rel=1e-6)


def test_max_field_is_where_the_chief_ray_meets_a_semi_diameter():
    lens = analysis.setup(symmetric(), f_number=8.0)
    full = analysis.max_field_deg(lens)
    assert 5.0 < full < 60.0
    assert analysis.chief_ray_image_mm(lens, full, apertures=True) is not None
    assert analysis.chief_ray_image_mm(lens, full + 0.02, apertures=True) is None
    assert analysis.chief_ray_image_mm(lens, full + 0.02, apertures=False) is not None
    # the full field: every traced wavelength's chief ray passes, 0.02° beyond one does not
    common = analysis.full_field_deg(lens)
    assert common <= full
    assert all(analysis.chief_ray_image_mm(lens, common, w, apertures=True) for w in lens.wavelengths_nm)
    assert not all(analysis.chief_ray_image_mm(lens, common + 0.02, w, apertures=True) for w in lens.wavelengths_nm)
    # a singlet behind its stop: no semi-diameter stops the chief ray, the default field is the cap
    singlet = _lens(
        [(0.0, 1.0, None, 5.0), (50.0, 5.0, media.model_glass(1.5, 60.0), 12.0), (-50.0, 45.0, None, 12.0)], stop=0
    )
    assert analysis.full_field_deg(analysis.setup(singlet)) == analysis.FIELD_CAP_DEG


def test_element_outlines_follow_the_sags():
    p = symmetric()
    outlines = analysis.element_outlines(p)
    assert len(outlines) == 2  # two glasses
    first = outlines[0]
    assert first[:, 0].min() == pytest.approx(0.0, abs=1e-12)  # the front vertex
    rim_sag = 30.0 - math.sqrt(30.0**2 - 9.0**2)
    assert first[:, 1].max() == pytest.approx(9.0) and first[1, 0] == pytest.approx(rim_sag)
