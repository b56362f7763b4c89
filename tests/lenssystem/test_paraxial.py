"""lenssim.lenssystem.paraxial and .seidel against outside references:

- an independent ray-transfer (ABCD) matrix computation in (y, u), written here: cardinal points,
  pupils as the conjugates of the stop, the image of a finite object;
- rayoptics 0.9.8 (a lens-design package; optional): first-order data and its third-order sums,
  surface by surface, for a double Gauss, a Cooke triplet and an aspheric singlet;
- the thick- and thin-lens formulas (Gullstrand; Welford's thin-lens Seidel sums);
- an exact meridional real-ray trace, written here: longitudinal spherical aberration at small
  apertures vs the third-order value from S_I, spherical and aspheric.

Tolerances are a few times the measured errors (stated next to each).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from lenssim.base.errors import ConfigError, UserError
from lenssim.lenssystem import media, paraxial, paraxial_ray, seidel
from lenssim.lenssystem.prescription import AIR, Prescription, Surface

WAVELENGTH_NM = 587.56


# ----------------------------------------------------------------------------- test lenses
def _lens(name, rows, stop, aspheres=None):
    """rows: (radius, thickness, n (1 = air), semi-diameter); ``stop``: the stop's row;
    aspheres: {row: (conic, (A4, …))}."""
    aspheres = aspheres or {}
    surfaces = []
    for i, (r, t, n, sd) in enumerate(rows):
        medium = AIR if n == 1 else media.model_glass(n)
        k, a = aspheres.get(i, (0.0, ()))
        surfaces.append(Surface(r, t, medium, sd, conic=k, aspheric=tuple(a), is_stop=(i == stop)))
    return Prescription(name, tuple(surfaces))


def dgauss():
    """pbrt-v4-scenes lenses/dgauss.50mm.dat (US 2,673,491 after Smith, *Modern Lens Design*,
    scaled to 50 mm); each index a model glass, the last thickness 0 as in the file."""
    rows = [
        (29.475, 3.76, 1.67, 12.6),
        (84.83, 0.12, 1, 12.6),
        (19.275, 4.025, 1.67, 11.5),
        (40.77, 3.275, 1.699, 11.5),
        (12.75, 5.705, 1, 9.0),
        (0.0, 4.5, 1, 8.55),
        (-14.495, 1.18, 1.603, 8.5),
        (40.77, 6.065, 1.658, 10.0),
        (-20.385, 0.19, 1, 10.0),
        (437.065, 3.22, 1.717, 10.0),
        (-39.73, 0.0, 1, 10.0),
    ]
    return _lens("dgauss", rows, stop=5)


def cooke():
    """A Cooke triplet f ≈ 50 mm, f/3.5 (rayoptics' documentation example; N-LAK9 and N-SF5 as
    model glasses n_d), the stop on the rear face of the negative element."""
    rows = [
        (23.713, 4.831, 1.691, 10.0),
        (7331.288, 5.86, 1, 10.0),
        (-24.456, 0.975, 1.6727, 5.0),
        (21.896, 4.822, 1, 4.8),
        (86.759, 3.127, 1.691, 8.0),
        (-20.4942, 41.2365, 1, 8.0),
    ]
    return _lens("cooke", rows, stop=3)


def asphere(stop_in_front=True):
    """An aspheric singlet (conic and A4 on the front face, A6 which must not enter third
    order), behind a separate stop 8 mm in front so that ȳ ≠ 0 at the asphere."""
    rows = [(30.0, 6.0, 1.5168, 9.0), (-150.0, 45.0, 1, 9.0)]
    aspheres = {0: (-0.8, (-3e-6, 4e-9))}
    if not stop_in_front:
        return _lens("asphere", rows, stop=0, aspheres=aspheres)
    return _lens("asphere", [(0.0, 8.0, 1, 6.0)] + rows, stop=0, aspheres={1: aspheres[0]})


LENSES = {"dgauss": dgauss, "cooke": cooke, "asphere": asphere}


def _n(p):
    return np.array(p.indices(WAVELENGTH_NM))


# ----------------------------------------------------------------------------- ABCD reference
def _refraction(c, n, n2):
    return np.array([[1.0, 0.0], [(n - n2) * c / n2, n / n2]])


def _transfer(t):
    return np.array([[1.0, t], [0.0, 1.0]])


def _abcd(p, start, stop):
    """The (y, u) matrix from just before surface ``start`` to just after surface ``stop − 1``,
    including the transfers between them (not after the last)."""
    n = _n(p)
    m = np.eye(2)
    for i in range(start, stop):
        s = p.surfaces[i]
        m = _refraction(s.curvature_per_mm, n[i], n[i + 1]) @ m
        if i + 1 < stop:
            m = _transfer(s.thickness_mm) @ m
    return m


def _abcd_reference(p, r_stop=None):
    n = _n(p)
    count, s = len(p.surfaces), p.stop_index
    z_last = sum(x.thickness_mm for x in p.surfaces[:-1])
    (A, _B), (C, D) = _abcd(p, 0, count)
    power = -n[-1] * C
    ref = {"efl": 1.0 / power, "bfl": -A / C, "front_focal_z": D / C}
    ref["rear_principal"] = z_last + ref["bfl"] - n[-1] / power
    ref["front_principal"] = ref["front_focal_z"] + n[0] / power
    r_stop = p.surfaces[s].semi_diameter_mm if r_stop is None else r_stop
    # entrance pupil: the object-space plane z_e imaged onto the stop's vertex plane by surfaces < s
    front = _transfer(p.surfaces[s - 1].thickness_mm) @ _abcd(p, 0, s) if s > 0 else np.eye(2)
    z_e = front[0, 1] / front[0, 0]
    ref["entrance"] = (z_e, 2 * r_stop / abs(front[0, 0]))
    # exit pupil: the stop's plane imaged by surfaces ≥ s into image space
    rear = _abcd(p, s, count)
    dz = -rear[0, 1] / rear[1, 1]
    ref["exit"] = (z_last + dz, 2 * r_stop * abs(rear[0, 0] + dz * rear[1, 0]))
    return ref


@pytest.mark.parametrize("name", sorted(LENSES))
def test_first_order_matches_an_abcd_matrix_computation(name):
    p = LENSES[name]()
    n = _n(p)
    ref = _abcd_reference(p)
    cp = paraxial.cardinal_points(p, n)
    entrance, exit_ = paraxial.pupils(p, n)
    # measured: ≤ 2.1e-14 mm on all three lenses (float64 round-off)
    tol = 1e-12
    assert cp.efl_mm == pytest.approx(ref["efl"], abs=tol)
    assert cp.bfl_mm == pytest.approx(ref["bfl"], abs=tol)
    assert cp.front_focal_z_mm == pytest.approx(ref["front_focal_z"], abs=tol)
    assert cp.ffl_mm == pytest.approx(-ref["front_focal_z"], abs=tol)
    assert cp.rear_principal_z_mm == pytest.approx(ref["rear_principal"], abs=tol)
    assert cp.front_principal_z_mm == pytest.approx(ref["front_principal"], abs=tol)
    assert entrance.position_z_mm == pytest.approx(ref["entrance"][0], abs=tol)
    assert entrance.diameter_mm == pytest.approx(ref["entrance"][1], abs=tol)
    assert exit_.position_z_mm == pytest.approx(ref["exit"][0], abs=tol)
    assert exit_.diameter_mm == pytest.approx(ref["exit"][1], abs=tol)


def test_dgauss_matches_the_design_notes():
    """DESIGN.md: rayoptics gives EFL 50.358 mm and BFL 36.106 mm for dgauss.50mm (model glasses)."""
    cp = paraxial.cardinal_points(dgauss(), _n(dgauss()))
    assert cp.efl_mm == pytest.approx(50.358, abs=5e-4)
    assert cp.bfl_mm == pytest.approx(36.106, abs=5e-4)


@pytest.mark.parametrize("distance_mm", [200.0, 1000.0, 5000.0])
def test_finite_conjugate_matches_abcd(distance_mm):
    p = dgauss()
    n = _n(p)
    (A, B), (C, D) = _abcd(p, 0, len(p.surfaces)) @ _transfer(distance_mm)
    # image at t behind the last vertex: B + t·D = 0; magnification A + t·C
    t = -B / D
    z_last = p.vertex_z_mm()[-1]
    conj = paraxial.conjugate(p, n, distance_mm)
    assert conj.image_z_mm == pytest.approx(z_last + t, abs=1e-10)
    assert conj.magnification == pytest.approx(A + t * C, abs=1e-12)
    assert paraxial.object_distance_for_image(p, n, conj.image_z_mm) == pytest.approx(distance_mm, rel=1e-11)
    # working f-number: the marginal ray's image-space slope
    r_stop = 5.0
    wf = paraxial.working_f_number(p, n, object_distance_mm=distance_mm, stop_semi_diameter_mm=r_stop)
    entrance, exit_ = paraxial.pupils(p, n, stop_semi_diameter_mm=r_stop)
    # independent: u' = (exit-pupil radius) / (image − exit pupil) in air
    u_image = (exit_.diameter_mm / 2) / (z_last + t - exit_.position_z_mm)
    assert wf == pytest.approx(1 / (2 * u_image), rel=1e-11)


# ----------------------------------------------------------------------------- rayoptics reference
def _rayoptics_model(p, epd_mm, field_deg, object_distance_mm=math.inf, image_gap_mm=None):
    pytest.importorskip("rayoptics")
    from rayoptics.elem.profiles import EvenPolynomial
    from rayoptics.optical.opticalmodel import OpticalModel
    from rayoptics.raytr.opticalspec import FieldSpec, PupilSpec, WvlSpec

    n = _n(p)
    opm = OpticalModel()
    sm, osp = opm["seq_model"], opm["optical_spec"]
    osp["pupil"] = PupilSpec(osp, key=["object", "epd"], value=epd_mm)
    osp["fov"] = FieldSpec(osp, key=["object", "angle"], value=field_deg, flds=[0.0, 1.0], is_relative=True)
    osp["wvls"] = WvlSpec([(WAVELENGTH_NM, 1.0)], ref_wl=0)
    opm.radius_mode = True
    sm.gaps[0].thi = 1e10 if math.isinf(object_distance_mm) else object_distance_mm
    for i, s in enumerate(p.surfaces):
        data = [s.radius_mm, s.thickness_mm] + ([float(n[i + 1])] if n[i + 1] != 1 else [])
        sm.add_surface(data, sd=s.semi_diameter_mm)
        if s.conic or s.aspheric:
            coefs = [0.0] + list(s.aspheric)
            sm.ifcs[sm.cur_surface].profile = EvenPolynomial(r=s.radius_mm, cc=s.conic, coefs=coefs)
        if s.is_stop:
            sm.set_stop()
    if image_gap_mm is not None:
        sm.gaps[-1].thi = image_gap_mm
    opm.update_model()
    return opm


@pytest.mark.parametrize("name", sorted(LENSES))
def test_first_order_matches_rayoptics(name):
    p = LENSES[name]()
    n = _n(p)
    ours = paraxial.cardinal_points(p, n)
    entrance, exit_ = paraxial.pupils(p, n)
    opm = _rayoptics_model(p, epd_mm=10.0, field_deg=10.0)
    fod = opm["analysis_results"]["parax_data"].fod
    # put rayoptics' image plane at its own paraxial image (object at 1e10 mm) so its exit-pupil distance is from
    # the last vertex, then read again
    opm = _rayoptics_model(p, epd_mm=10.0, field_deg=10.0, image_gap_mm=fod.img_dist)
    ax, pr, fod = opm["analysis_results"]["parax_data"]
    stop_row = p.stop_index + 1  # rayoptics' surface 0 is the object
    # rayoptics' pupil is given (EPD 10), ours follows from the stop's semi-diameter: scale by
    # the stop heights (first order is linear)
    scale = p.surfaces[p.stop_index].semi_diameter_mm / ax[stop_row][0]
    z_last = p.vertex_z_mm()[-1]
    # measured: ≤ 2.1e-14 mm (EFL, BFL, FFL, principal planes); pupils ≤ 6.8e-7 mm, which is
    # rayoptics' round-off: its chief ray starts at 1e10·tan θ mm (its stand-in for infinity)
    tol, tol_pupil = 1e-12, 3e-6
    assert ours.efl_mm == pytest.approx(fod.efl, abs=tol)
    assert ours.bfl_mm == pytest.approx(fod.bfl, abs=tol)
    assert ours.front_focal_z_mm == pytest.approx(fod.ffl, abs=tol)  # rayoptics: 1st vertex → F, signed
    assert ours.front_principal_z_mm == pytest.approx(fod.pp1, abs=tol)
    assert ours.rear_principal_z_mm == pytest.approx(z_last + fod.ppk, abs=tol)
    assert entrance.position_z_mm == pytest.approx(fod.enp_dist, abs=tol_pupil)
    assert entrance.diameter_mm == pytest.approx(2 * fod.enp_radius * scale, abs=tol_pupil)
    assert exit_.position_z_mm == pytest.approx(z_last + fod.exp_dist, abs=tol_pupil)
    assert exit_.diameter_mm == pytest.approx(2 * fod.exp_radius * scale, abs=tol_pupil)
    # rayoptics' f/# is the working one for its object at 1e10 mm: larger by ~EFL/1e10 relative
    # (measured 4e-9 to 5e-9)
    assert paraxial.f_number(p, n) == pytest.approx(fod.fno / scale, rel=2e-8)


def test_finite_conjugate_matches_rayoptics():
    p, distance = cooke(), 400.0
    n = _n(p)
    r_stop = 3.0
    entrance, _ = paraxial.pupils(p, n, stop_semi_diameter_mm=r_stop)
    opm = _rayoptics_model(p, epd_mm=entrance.diameter_mm, field_deg=5.0, object_distance_mm=distance)
    ax, _pr, fod = opm["analysis_results"]["parax_data"]
    assert ax[p.stop_index + 1][0] == pytest.approx(r_stop, rel=1e-12)
    conj = paraxial.conjugate(p, n, distance)
    assert conj.image_z_mm == pytest.approx(p.vertex_z_mm()[-1] + fod.img_dist, abs=1e-10)
    assert conj.magnification == pytest.approx(fod.m, rel=1e-10)
    wf = paraxial.working_f_number(p, n, object_distance_mm=distance, stop_semi_diameter_mm=r_stop)
    assert wf == pytest.approx(fod.fno, rel=1e-11)


@pytest.mark.parametrize(
    "name,distance_mm",
    [
        ("dgauss", math.inf),
        ("cooke", math.inf),
        ("asphere", math.inf),
        ("asphere", 300.0),
        ("dgauss", 500.0),
        ("cooke", 1000.0),
    ],
)
def test_seidel_sums_match_rayoptics_surface_by_surface(name, distance_mm):
    """rayoptics.parax.thirdorder.compute_third_order uses Welford's S_I … S_V (mm) with the
    same signs and normalisation as ours (marginal ray at the pupil's edge, chief ray at the
    field's edge, object-space slope tan θ); its aspheric rows ('<i>.asp') are our
    ``aspheric`` contributions. The mapping is therefore the identity, surface i ↔ row i+1."""
    pytest.importorskip("rayoptics")
    from rayoptics.parax.thirdorder import compute_third_order

    p = LENSES[name]()
    n = _n(p)
    field_deg = 14.0
    marginal = paraxial.marginal_ray(p, n, object_distance_mm=distance_mm)
    chief = paraxial.chief_ray(p, n, field_slope=math.tan(math.radians(field_deg)))
    ours = seidel.seidel_sums(p, n, marginal, chief)
    entrance, _ = paraxial.pupils(p, n)
    opm = _rayoptics_model(p, epd_mm=entrance.diameter_mm, field_deg=field_deg, object_distance_mm=distance_mm)
    theirs = compute_third_order(opm)
    cols = ["S-I", "S-II", "S-III", "S-IV", "S-V"]
    # measured, relative to the largest surface term: ≤ 1.4e-15 at finite conjugates; ≤ 9.4e-8 at
    # infinity, rayoptics' round-off (its object at 1e10 mm, chief ray from 1e10·tan θ mm)
    tol = np.abs(ours.per_surface).max() * (1e-6 if math.isinf(distance_mm) else 1e-13)
    for i in range(len(p.surfaces)):
        np.testing.assert_allclose(
            ours.spherical[i], theirs.loc[str(i + 1), cols].to_numpy(dtype=float), rtol=0, atol=tol
        )
        asp_row = f"{i + 1}.asp"
        expected = theirs.loc[asp_row, cols].to_numpy(dtype=float) if asp_row in theirs.index else np.zeros(5)
        np.testing.assert_allclose(ours.aspheric[i], expected, rtol=0, atol=tol)
    np.testing.assert_allclose(ours.totals, theirs.loc["sum", cols].to_numpy(dtype=float), rtol=0, atol=tol)
    assert ours.lagrange_invariant_mm == pytest.approx(opm["analysis_results"]["parax_data"].fod.opt_inv, rel=1e-11)
    if name == "asphere":
        assert np.abs(ours.aspheric[1]).max() > 0.1 * np.abs(ours.per_surface).max()  # it does contribute


def test_pupil_magnification_and_chief_ray_scale_match_abcd():
    p = dgauss()
    n = _n(p)
    ref = _abcd_reference(p)
    assert paraxial.pupil_magnification(p, n) == pytest.approx(ref["exit"][1] / ref["entrance"][1], rel=1e-12)
    # the chief ray of unit slope through the entrance pupil's centre, at the rear focal plane and
    # at a sensor 2 mm behind it (a focused K): y(0) = −z_e, u(0) = 1, then the (y, u) matrices
    M = _abcd(p, 0, len(p.surfaces))
    z_last = p.vertex_z_mm()[-1]
    for plane in (z_last + ref["bfl"], z_last + ref["bfl"] + 2.0):
        y, _u = _transfer(plane - z_last) @ M @ np.array([-ref["entrance"][0], 1.0])
        assert paraxial.chief_ray_scale_mm(p, n, plane) == pytest.approx(y, rel=1e-12)
    assert paraxial.chief_ray_scale_mm(p, n, z_last + ref["bfl"]) == pytest.approx(ref["efl"], rel=1e-12)


# ----------------------------------------------------------------------------- thick and thin lenses
def _singlet(r1, r2, t, n_glass=1.6, stop_sd=5.0):
    return Prescription(
        "singlet", (Surface(r1, t, media.model_glass(n_glass), stop_sd, is_stop=True), Surface(r2, 80.0, AIR, stop_sd))
    )


@pytest.mark.parametrize("r1,r2,t", [(50.0, -50.0, 6.0), (30.0, -200.0, 4.0), (-100.0, 25.0, 2.0), (40.0, 0.0, 5.0)])
def test_a_thick_singlet_follows_gullstrand(r1, r2, t):
    """φ = (n−1)(c1 − c2) + (n−1)²·t·c1·c2/n, BFL = f·(1 − (n−1)·t·c1/n), FFL = f·(1 + (n−1)·t·c2/n)."""
    nn = 1.6
    p = _singlet(r1, r2, t, nn)
    c1, c2 = 1 / r1, (0.0 if r2 == 0 else 1 / r2)
    phi = (nn - 1) * (c1 - c2) + (nn - 1) ** 2 * t * c1 * c2 / nn
    f = 1 / phi
    cp = paraxial.cardinal_points(p, _n(p))
    # measured: ≤ 7.1e-15 mm
    assert cp.efl_mm == pytest.approx(f, abs=1e-12)
    assert cp.bfl_mm == pytest.approx(f * (1 - (nn - 1) * t * c1 / nn), abs=1e-12)
    assert cp.ffl_mm == pytest.approx(f * (1 + (nn - 1) * t * c2 / nn), abs=1e-12)


@pytest.mark.parametrize("r1,r2", [(50.0, -50.0), (30.0, -200.0), (-100.0, 25.0), (40.0, 0.0)])
@pytest.mark.parametrize("distance_mm", [math.inf, 300.0, 120.0])
def test_a_thin_singlet_follows_the_lensmaker_and_thin_lens_seidel_formulas(r1, r2, distance_mm):
    """Thickness 1e-6 mm, stop at the lens, in air; K = (n−1)(c1 − c2), shape B = (c1+c2)/(c1−c2),
    conjugate C = (u + u')/(u − u') (marginal-ray slopes), y the marginal height (Welford 1986,
    the thin-lens Seidel sums):

        S_I  = y⁴K³/4·[(n/(n−1))² + (n+2)/(n(n−1)²)·B² + 4(n+1)/(n(n−1))·B·C + (3n+2)/n·C²]
        S_II = y²K²H/2·[(n+1)/(n(n−1))·B + (2n+1)/n·C]      (the sign goes with H's; ours, module doc)
        S_III = H²K,  S_IV = H²K/n,  S_V = 0
    """
    nn, t = 1.6, 1e-6
    p = _singlet(r1, r2, t, nn)
    n = _n(p)
    c1, c2 = 1 / r1, (0.0 if r2 == 0 else 1 / r2)
    K = (nn - 1) * (c1 - c2)
    cp = paraxial.cardinal_points(p, n)
    # measured: ≤ 3.8e-9 relative (the O(t) thickness term)
    assert cp.efl_mm == pytest.approx(1 / K, rel=2e-8)
    assert paraxial.petzval_radius_mm(p, n) == pytest.approx(-nn / K, rel=2e-8)

    marginal = paraxial.marginal_ray(p, n, object_distance_mm=distance_mm)
    chief = paraxial.chief_ray(p, n, field_slope=0.2)
    sums = seidel.seidel_sums(p, n, marginal, chief)
    H, y = sums.lagrange_invariant_mm, marginal.y_mm[0]
    u, u2 = marginal.u[0], marginal.u[-1]
    B, C = (c1 + c2) / (c1 - c2), (u + u2) / (u - u2)
    S1 = (
        y**4
        * K**3
        / 4
        * (
            (nn / (nn - 1)) ** 2
            + (nn + 2) / (nn * (nn - 1) ** 2) * B**2
            + 4 * (nn + 1) / (nn * (nn - 1)) * B * C
            + (3 * nn + 2) / nn * C**2
        )
    )
    S2 = y**2 * K**2 * H / 2 * ((nn + 1) / (nn * (nn - 1)) * B + (2 * nn + 1) / nn * C)
    expected = np.array([S1, S2, H**2 * K, H**2 * K / nn, 0.0])
    # measured: ≤ 5.2e-8 of the largest sum (the O(t) thickness terms)
    np.testing.assert_allclose(sums.totals, expected, rtol=0, atol=2e-7 * np.abs(expected).max())


# ----------------------------------------------------------------------------- real rays (exact, meridional)
def _sag(surface, y):
    """The sag (mm) and its slope dz/dy of ``surface`` at height ``y``."""
    c, k = surface.curvature_per_mm, surface.conic
    root = math.sqrt(1 - (1 + k) * c * c * y * y)
    z, dz = c * y * y / (1 + root), c * y / root
    for j, a in enumerate(surface.aspheric):
        power = 2 * j + 4
        z, dz = z + a * y**power, dz + power * a * y ** (power - 1)
    return z, dz


def _real_axis_crossing(p, h):
    """Trace the meridional ray parallel to the axis at height ``h`` exactly (Newton on each sag,
    Snell's law in vector form) and return where it meets the axis behind the lens (z, mm)."""
    n, vertices = _n(p), p.vertex_z_mm()
    Y, Z, d = h, -1.0, np.array([0.0, 1.0])
    for i, s in enumerate(p.surfaces):
        t = (vertices[i] - Z) / d[1]
        for _ in range(30):
            sag, slope = _sag(s, Y + t * d[0])
            t -= (Z + t * d[1] - vertices[i] - sag) / (d[1] - slope * d[0])
        Y, Z = Y + t * d[0], Z + t * d[1]
        normal = np.array([-_sag(s, Y)[1], 1.0])
        normal /= np.linalg.norm(normal)
        mu, cos_i = n[i] / n[i + 1], d @ normal
        d = mu * d + (math.sqrt(1 - mu * mu * (1 - cos_i**2)) - mu * cos_i) * normal
    return Z - Y * d[1] / d[0]


def _plano_convex(flat_first):
    g = media.model_glass(1.5168)
    if flat_first:
        return Prescription(
            "convex-plano", (Surface(0.0, 5.0, g, 10.0, is_stop=True), Surface(-25.84, 45.0, AIR, 10.0))
        )
    return Prescription("plano-convex", (Surface(25.84, 5.0, g, 10.0, is_stop=True), Surface(0.0, 45.0, AIR, 10.0)))


REAL_RAY_LENSES = {
    "plano-convex": lambda: _plano_convex(False),
    "convex-plano": lambda: _plano_convex(True),
    "asphere": asphere,
    "cooke": cooke,
    "dgauss": dgauss,
}


@pytest.mark.parametrize("name", sorted(REAL_RAY_LENSES))
def test_longitudinal_spherical_aberration_follows_seidel_at_small_apertures(name):
    """Real LSA(h) = a·h² + b·h⁴ + …; the third-order part is −S_I/(2n'u'²) with S_I ∝ h⁴, u' ∝ h.
    At h = 0.5 mm (entrance-pupil radius) the real LSA agrees to the fifth-order share, and the
    h² coefficient extrapolated from h and 2h (Richardson) agrees much closer."""
    p = REAL_RAY_LENSES[name]()
    n = _n(p)
    paraxial_focus = paraxial.cardinal_points(p, n).rear_focal_z_mm
    stop_per_pupil = abs(paraxial.trace(p, n, 1.0, 0.0).y_mm[p.stop_index])

    def third_order(h):
        marginal = paraxial.marginal_ray(p, n, stop_semi_diameter_mm=h * stop_per_pupil)
        chief = paraxial.chief_ray(p, n, field_slope=0.1)
        return seidel.longitudinal_spherical_mm(seidel.seidel_sums(p, n, marginal, chief).totals[0], marginal)

    h = 0.5
    real_h, real_2h = (_real_axis_crossing(p, x) - paraxial_focus for x in (h, 2 * h))
    predicted = third_order(h)
    assert predicted == pytest.approx(third_order(2 * h) / 4, rel=1e-12)  # ∝ h²
    # measured |real/predicted − 1|: 1.1e-4 (plano-convex) … 2.9e-3 (Cooke)
    assert real_h == pytest.approx(predicted, rel=1e-2)
    # measured: 6.5e-8 (asphere), 9.7e-8 and 2.5e-7 (the plano-convex pair), 2.8e-6 (double Gauss), 1.8e-5 (Cooke)
    assert (16 * real_h - real_2h) / 12 == pytest.approx(predicted, rel=1e-4)
    undercorrected = name in ("plano-convex", "convex-plano", "cooke", "dgauss")
    assert (predicted < 0) == undercorrected  # the asphere here is overcorrected


# ----------------------------------------------------------------------------- invariants and helpers
@pytest.mark.parametrize("name", sorted(LENSES))
def test_lagrange_invariant_and_petzval_sum(name):
    p = LENSES[name]()
    n = _n(p)
    marginal, chief = paraxial.marginal_ray(p, n, object_distance_mm=700.0), paraxial.chief_ray(p, n, field_slope=0.3)
    H = paraxial_ray.lagrange_invariant(marginal, chief)
    # H = n'·(ū'·y − u'·ȳ) after every surface
    after = chief.nu[1:] * marginal.y_mm - marginal.nu[1:] * chief.y_mm
    np.testing.assert_allclose(after, H, rtol=1e-12)
    sums = seidel.seidel_sums(p, n, marginal, chief)
    assert sums.totals[3] == pytest.approx(H**2 * paraxial.petzval_sum_per_mm(p, n), rel=1e-12)
    # image height −H/(n'u') at the paraxial image: the chief ray's height there
    image_z = paraxial.conjugate(p, n, 700.0).image_z_mm
    assert chief.height_at(image_z) == pytest.approx(-H / marginal.nu[-1], rel=1e-11)


def test_stop_semi_diameter_for_an_f_number():
    p = dgauss()
    n = _n(p)
    wide_open = paraxial.f_number(p, n)
    for N in (wide_open, 2.8, 8.0, 22.0):
        r = paraxial.stop_semi_diameter_for_f_number(p, n, N)
        assert paraxial.f_number(p, n, stop_semi_diameter_mm=r) == pytest.approx(N, rel=1e-12)
    with pytest.raises(
        ConfigError,
        match=r"scene.toml: camera.f_number: f/1.4 is faster than dgauss opens "
        r"\(allowed: >= 2.03",
    ):
        paraxial.stop_semi_diameter_for_f_number(p, n, 1.4, source="scene.toml")
    for bad in (0.0, -2.0, math.inf, math.nan):
        with pytest.raises(ConfigError, match="camera.f_number: must be a finite number > 0"):
            paraxial.stop_semi_diameter_for_f_number(p, n, bad)


def test_paraxial_summary_keys_and_values():
    p = dgauss()
    n = _n(p)
    r = paraxial.stop_semi_diameter_for_f_number(p, n, 4.0)
    out = paraxial.paraxial_summary(p, WAVELENGTH_NM, stop_semi_diameter_mm=r, object_distance_mm=1000.0)
    assert set(out) == {
        "efl_mm",
        "bfl_mm",
        "f_number",
        "working_f_number",
        "entrance_pupil",
        "exit_pupil",
        "principal_planes",
        "petzval_sum_per_mm",
        "seidel",
        "wavelength_nm",
    }
    assert set(out["entrance_pupil"]) == set(out["exit_pupil"]) == {"position_mm", "diameter_mm"}
    assert set(out["principal_planes"]) == {"front_mm", "rear_mm"}
    assert set(out["seidel"]) == {"S1", "S2", "S3", "S4", "S5", "field_angle_deg"}
    json.dumps(out, allow_nan=False)
    assert out["efl_mm"] == pytest.approx(50.358, abs=5e-4)
    assert out["f_number"] == pytest.approx(4.0, rel=1e-12)
    assert out["working_f_number"] == pytest.approx(
        paraxial.working_f_number(p, n, object_distance_mm=1000.0, stop_semi_diameter_mm=r), rel=1e-15
    )
    assert out["working_f_number"] > out["f_number"]  # closer than infinity: slower
    # the sensor at the paraxial image of the 1000 mm plane gives the same conjugate
    sensor = paraxial.conjugate(p, n, 1000.0).image_z_mm
    at_sensor = paraxial.paraxial_summary(p, WAVELENGTH_NM, stop_semi_diameter_mm=r, sensor_z_mm=sensor)
    assert at_sensor["working_f_number"] == pytest.approx(out["working_f_number"], rel=1e-10)
    for key in ("S1", "S2", "S3", "S4", "S5"):
        assert at_sensor["seidel"][key] == pytest.approx(out["seidel"][key], rel=1e-9, abs=1e-15)
    # the field given as an image height (a sensor half-diagonal, 21.6 mm) at that sensor
    by_height = paraxial.paraxial_summary(p, WAVELENGTH_NM, sensor_z_mm=sensor, image_height_mm=21.6)
    slope = math.tan(math.radians(by_height["seidel"]["field_angle_deg"]))
    assert slope * paraxial.chief_ray_scale_mm(p, n, sensor) == pytest.approx(21.6, rel=1e-12)
    # at infinity the working f-number is the f-number (in air)
    inf = paraxial.paraxial_summary(p, WAVELENGTH_NM)
    assert inf["working_f_number"] == pytest.approx(inf["f_number"], rel=1e-12)
    assert inf["seidel"]["field_angle_deg"] == 20.0


def test_an_image_space_telecentric_lens_has_its_exit_pupil_at_infinity():
    """The stop at the front focal point of a singlet: the chief ray leaves parallel to the axis."""
    g = media.model_glass(1.5)
    nn, t, c = 1.5, 4.0, 1 / 50.0
    f = 1 / ((nn - 1) * 2 * c - (nn - 1) ** 2 * t * c * c / nn)  # Gullstrand, c2 = −c
    ffl = f * (1 - (nn - 1) * t * c / nn)
    p = Prescription(
        "telecentric",
        (Surface(0.0, ffl, AIR, 2.0, is_stop=True), Surface(50.0, t, g, 10.0), Surface(-50.0, 50.0, AIR, 10.0)),
    )
    entrance, exit_ = paraxial.pupils(p, _n(p))
    assert entrance.position_z_mm == pytest.approx(0.0, abs=1e-12)
    assert exit_.position_z_mm == math.inf and exit_.diameter_mm == math.inf


def test_bad_input_is_one_user_error():
    p = dgauss()
    n = _n(p)
    for bad in (0.0, -10.0, math.nan):
        with pytest.raises(UserError, match="object distance must be > 0 mm"):
            paraxial.conjugate(p, n, bad)
    with pytest.raises(UserError, match="stop semi-diameter must be a finite number > 0"):
        paraxial.pupils(p, n, stop_semi_diameter_mm=-1.0)
    rear_focus = paraxial.cardinal_points(p, n).rear_focal_z_mm
    with pytest.raises(UserError, match="conjugate to no real object"):
        paraxial.paraxial_summary(p, WAVELENGTH_NM, sensor_z_mm=rear_focus - 1.0)
    # an afocal pair (f = 50 and f = −25 thin lenses 25 mm apart: a Galilean telescope)
    g = media.model_glass(1.5)
    afocal = Prescription(
        "galilean",
        (
            Surface(50.0, 1e-9, g, 5.0, is_stop=True),
            Surface(-50.0, 25.0, AIR, 5.0),
            Surface(-25.0, 1e-9, g, 5.0),
            Surface(25.0, 10.0, AIR, 5.0),
        ),
    )
    with pytest.raises(UserError, match="galilean: the lens is afocal"):
        paraxial.cardinal_points(afocal, _n(afocal))
    with pytest.raises(ValueError, match="indices: need 12"):
        paraxial.cardinal_points(p, n[:-1])
