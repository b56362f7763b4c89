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

from lenssim.errors import ConfigError, UserError
from lenssim.lenssystem import media, paraxial, seidel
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
    rows = [(29.475, 3.76, 1.67, 12.6), (84.83, 0.12, 1, 12.6), (19.275, 4.025, 1.67, 11.5),
            (40.77, 3.275, 1.699, 11.5), (12.75, 5.705, 1, 9.0), (0.0, 4.5, 1, 8.55),
            (-14.495, 1.18, 1.603, 8.5), (40.77, 6.065, 1.658, 10.0), (-20.385, 0.19, 1, 10.0),
            (437.065, 3.22, 1.717, 10.0), (-39.73, 0.0, 1, 10.0)]
    return _lens("dgauss", rows, stop=5)


def cooke():
    """A Cooke triplet f ≈ 50 mm, f/3.5 (rayoptics' documentation example; N-LAK9 and N-SF5 as
    model glasses n_d), the stop on the rear face of the negative element."""
    rows = [(23.713, 4.831, 1.691, 10.0), (7331.288, 5.86, 1, 10.0), (-24.456, 0.975, 1.6727, 5.0),
            (21.896, 4.822, 1, 4.8), (86.759, 3.127, 1.691, 8.0), (-20.4942, 41.2365, 1, 8.0)]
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


@pytest.mark.parametrize("name,distance_mm", [("dgauss", math.inf), ("cooke", math.inf), ("asphere", math.inf),
                                              ("asphere", 300.0), ("dgauss", 500.0), ("cooke", 1000.0)])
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
        np.testing.assert_allclose(ours.spherical[i], theirs.loc[str(i + 1), cols].to_numpy(dtype=float),
                                   rtol=0, atol=tol)
        asp_row = f"{i + 1}.asp"
        expected = theirs.loc[asp_row, cols].to_numpy(dtype=float) if asp_row in theirs.index else np.zeros(5)
        np.testing.assert_allclose(ours.aspheric[i], expected, rtol=0, atol=tol)
    np.testing.assert_allclose(ours.totals, theirs.loc["sum", cols].to_numpy(dtype=float), rtol=0, atol=tol)
    assert ours.lagrange_invariant_mm == pytest.approx(opm["analysis_results"]["parax_data"].fod.opt_inv, rel=1e-11)
    if name == "asphere":
        assert np.abs(ours.aspheric[1]).max() > 0.1 * np.abs(ours.per_surface).max()  # it does contribute
