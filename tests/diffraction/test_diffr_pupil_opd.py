"""The wavefront error of lenssim.diffraction.pupil against outside references.

- rayoptics 0.9.8 (optional): its OPD (``trace_with_opd``: Hopkins' reference-sphere method) of
  7 pupil rays × 3 fields on the three shipped lenses, an object 5 m in front of the lens.
  rayoptics's chief ray is re-aimed at the stop's centre to 1e-13 mm (its Newton stops at
  ~1e-7 mm, which tilts the reference by that much). rayoptics's sign is the opposite (OPL_chief −
  OPL). Its on-axis exit pupil is its paraxial one for the finite conjugate (mine: the paraxial
  exit pupil, which does not depend on the object), so the comparison uses rayoptics' centre E.
  rayoptics 0.9.8 also takes the other root's sign in the reference-sphere intersection
  (``wave_abr_full_calc_finite_pup``: √(F² + J/R) for √(F² − J/R)), which puts its sphere
  point up to 1e-6 mm off the sphere; with that sign corrected, from its own intermediate terms,
  the agreement is at round-off (1.6e-10 mm over 5 m paths).
- a stigmatic aspheric singlet (lenses/asphere-pcx-50.toml) on the axis: no wavefront error at
  focus; defocused by Δz, the exact OPD of a spherical wave against the shifted reference sphere.
- the plane-wave start (an object at infinity) is the limit of point sources (Richardson).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from lenssim.diffraction import pupil
from lenssim.lenssystem import camera
from lenssim.lenssystem.readers import load_lens

LENSES = Path(__file__).resolve().parents[2] / "lenses"
WL = 587.56
OBJECT_MM = 5000.0
#: lens file, f-number, field angles (deg)
CASES = [
    ("dgauss50.toml", 4.0, (0.0, 10.0, 18.0)),
    ("cooke-triplet.toml", 8.1, (0.0, 10.0, 18.0)),
    ("asphere-pcx-50.toml", 8.0, (0.0, 3.0, 6.0)),
]
PUPIL = [(0.0, 0.5), (0.0, 1.0), (0.0, -1.0), (0.7, 0.0), (0.5, 0.5), (-0.6, 0.6), (0.3, -0.8)]


def _lens(name, f_number, focus_m=None):
    p = load_lens(LENSES / name)
    return p, camera.focus_lens(p, (610.0, WL, 465.0), f_number, focus_m, 64, 48, (4e-6, 4e-6), (31.5, 23.5))


def _rayoptics_model(p, sensor_z, epd, fields_deg):
    pytest.importorskip("rayoptics")
    from opticalglass.opticalmedium import ConstantIndex
    from rayoptics.elem.profiles import EvenPolynomial
    from rayoptics.optical.opticalmodel import OpticalModel
    from rayoptics.raytr.opticalspec import FieldSpec, PupilSpec, WvlSpec

    def model_glass(medium):  # lenssim's own n(λ) for a model glass (rayoptics has no Cauchy fit)
        class LenssimIndex(ConstantIndex):
            def calc_rindex(self, wv_nm):
                return float(medium.index(float(wv_nm)))

            def rindex(self, wv_nm):
                return self.calc_rindex(wv_nm)

        return LenssimIndex(medium.n_d, medium.name)

    opm = OpticalModel()
    sm, osp = opm["seq_model"], opm["optical_spec"]
    top = max(fields_deg)
    osp["pupil"] = PupilSpec(osp, key=["object", "epd"], value=epd)
    osp["fov"] = FieldSpec(
        osp, key=["object", "angle"], value=top, flds=[f / top for f in fields_deg], is_relative=True
    )
    osp["wvls"] = WvlSpec([(WL, 1.0)], ref_wl=0)
    opm.radius_mode = True
    sm.gaps[0].thi = OBJECT_MM
    for s in p.surfaces:
        glass = (
            [s.medium.name, s.medium.catalog]
            if s.medium.kind == "catalog"
            else []
            if s.medium.kind == "air"
            else [model_glass(s.medium)]
        )
        sm.add_surface([s.radius_mm, s.thickness_mm] + glass, sd=s.semi_diameter_mm)
        if s.conic or s.aspheric:
            sm.ifcs[sm.cur_surface].profile = EvenPolynomial(r=s.radius_mm, cc=s.conic, coefs=[0.0] + list(s.aspheric))
        if s.is_stop:
            sm.set_stop()
    sm.gaps[-1].thi = sensor_z - p.vertex_z_mm()[-1]
    opm.update_model()
    return opm


def _aim_chief_ray(opm, fld, stop):
    """rayoptics' chief ray of ``fld`` aimed at the stop's centre to 1e-13 mm (secant steps on
    its own trace)."""
    from rayoptics.raytr import trace as rt

    fld.chief_ray = None
    rt.get_chief_ray_pkg(opm, fld, WL, 0.0)

    def height(y):
        fld.aim_info = np.array([0.0, y])
        return rt.trace_chief_ray(opm, fld, WL, 0.0)[0].ray[stop + 1][0][1]

    y = float(fld.aim_info[1])
    for _ in range(8):
        h = height(y)
        if abs(h) < 1e-13:
            break
        y -= h / ((height(y + 1e-6) - h) / 1e-6)
    fld.aim_info = np.array([0.0, y])
    fld.chief_ray = rt.trace_chief_ray(opm, fld, WL, 0.0)


def _rayoptics_opd_exact_sphere(fld, ray_pkg):
    """rayoptics' own OPD terms (Hopkins 1981, eqs. 3.12-3.13, its wave_abr_full_calc_finite_pup)
    with the reference sphere's root taken with the sign that lies on the sphere."""
    from rayoptics.elem.transform import transform_after_surface
    from rayoptics.optical import model_constants as mc
    from rayoptics.raytr.waveabr import eic_distance

    image_pt, ref_dir, radius, _ = fld.ref_sphere
    cr, cr_exp_seg = fld.chief_ray
    cr_ray, cr_op, _ = cr
    cr_exp_pt, _, cr_exp_dist, ifc, _, _ = cr_exp_seg
    ray, ray_op, _ = ray_pkg
    e1 = eic_distance((ray[1][mc.p], ray[0][mc.d]), (cr_ray[1][mc.p], cr_ray[0][mc.d]))
    ekp = eic_distance((ray[-2][mc.p], ray[-2][mc.d]), (cr_ray[-2][mc.p], cr_ray[-2][mc.d]))
    b4_pt, b4_dir = transform_after_surface(ifc, (ray[-2][mc.p], ray[-2][mc.d]))
    p_coord = b4_pt - (ekp - cr_exp_dist) * b4_dir - cr_exp_pt
    F = ref_dir.dot(b4_dir) - b4_dir.dot(p_coord) / radius
    J = p_coord.dot(p_coord) / radius - 2.0 * ref_dir.dot(p_coord)
    ep = J / (F + math.sqrt(F * F - J / radius))
    return -e1 - ray_op + ekp + cr_op - ep


@pytest.mark.parametrize("name,f_number,fields", CASES, ids=[c[0] for c in CASES])
def test_opd_matches_rayoptics(name, f_number, fields):
    p, lens = _lens(name, f_number)
    opm = _rayoptics_model(p, lens.sensor_z_mm, lens.efl_mm / f_number, fields)
    from rayoptics.raytr import trace as rt

    last_z = p.vertex_z_mm()[-1]
    worst_ro = worst_fixed = worst_e = largest = 0.0
    for k, field in enumerate(fields):
        fld = opm["optical_spec"]["fov"].fields[k]
        _aim_chief_ray(opm, fld, p.stop_index)
        for px, py in PUPIL:
            ray, op, _, opd = rt.trace_with_opd(opm, np.array([px, py]), fld, WL, 0.0, check_apertures=False)
            source = np.asarray(ray[0][0]) + (0.0, 0.0, -OBJECT_MM)
            ref = pupil.field_reference(lens, WL, point_mm=source)
            e_ro = np.asarray(fld.chief_ray[1][0]) + (0.0, 0.0, last_z)
            if field > 0:  # off the axis both take E where the real chief ray crosses the axis
                worst_e = max(worst_e, float(np.abs(e_ro - ref.exit_pupil_mm).max()))
            w = float(ref.with_exit_pupil(e_ro).opd_of_rays([source], [np.asarray(ray[0][1])])[0][0])
            worst_ro = max(worst_ro, abs(w + opd))
            worst_fixed = max(worst_fixed, abs(w + _rayoptics_opd_exact_sphere(fld, (ray, op, WL))))
            largest = max(largest, abs(w))
    print(
        f"{name}: |W - W_rayoptics| <= {worst_ro:.2e} mm, with the sphere root fixed {worst_fixed:.2e} mm, "
        f"E {worst_e:.2e} mm; largest |W| {largest:.3e} mm"
    )
    # measured: rayoptics as it is ≤ 7.9e-7 mm (1.3e-3 waves); with its sphere root fixed ≤ 1.6e-10 mm
    # (3e-7 waves: round-off over the 5 m paths); E ≤ 1.4e-11 mm; largest |W| 2.1e-3 … 4.9e-3 mm
    assert worst_ro < 2e-6
    assert worst_fixed < 5e-10
    assert worst_e < 1e-9
    assert largest > 1e-3  # real aberrations are compared


def test_stigmatic_asphere_on_axis_has_no_wavefront_error():
    _, lens = _lens("asphere-pcx-50.toml", 16.0)
    wf = pupil.wavefront(lens, 587.56, (0.0, 0.0))
    assert np.nanmax(np.abs(wf.opd_waves)) < 1e-6  # measured 8.6e-9 waves
    assert pupil.strehl_ratio(wf) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("dz_mm", [0.2, -0.35])
def test_defocus_is_the_exact_spherical_opd(dz_mm):
    """A stigmatic wave converging to Q, measured against the sphere about Q′ = Q + Δz·ẑ through
    E: W(X) = R − |X − Q| for the sphere point X (R = |Q − E|); and its W020 vs Δz·sin²U′/2
    (the defocus term of the aberration function, Born & Wolf §9.2)."""
    _, lens = _lens("asphere-pcx-50.toml", 16.0)
    q = np.array([0.0, 0.0, lens.sensor_z_mm])
    moved = dataclasses.replace(lens, sensor_z_mm=lens.sensor_z_mm + dz_mm)
    wf = pupil.wavefront(moved, 587.56, (0.0, 0.0))
    full = np.pad(wf.amplitude == 1.0, 1)
    # cells away from the pupil's edge (an edge cell's W is the mean of its 4 × 4 sub-rays)
    centre = full[1:-1, 1:-1] & full[:-2, 1:-1] & full[2:, 1:-1] & full[1:-1, :-2] & full[1:-1, 2:]
    x_xy = wf.u[centre] * wf.radius_mm
    x_z = wf.image_mm[2] - np.sqrt(wf.radius_mm**2 - np.sum(x_xy**2, axis=1))
    x = np.column_stack([x_xy, x_z])
    expected = np.linalg.norm(q - wf.exit_pupil_mm) - np.linalg.norm(x - q, axis=1)
    err = np.abs(wf.opd_mm[centre] - expected).max()
    assert err < 1e-10, err  # measured 1e-13 mm
    rho2 = np.sum((wf.u[centre] - wf.u_chief) ** 2, axis=1)
    sin_u2 = rho2.max()
    coef = np.polyfit(rho2 / sin_u2, wf.opd_mm[centre], 2)  # W ≈ W040 ρ⁴ + W020 ρ² + W000
    w020 = coef[1]
    # W = OPL − OPL_chief: a sensor moved away from the lens (Δz > 0) shortens the rim's path to the
    # reference sphere, W020 = −Δz·sin²U′/2, to O(Δz/R) (sin U′ is measured at Q′, not Q): measured
    # 0.37 % (Δz = 0.2 mm) and 0.64 % (−0.35 mm) for Δz/R = 0.37 %, 0.64 %
    assert w020 == pytest.approx(-dz_mm * sin_u2 / 2.0, rel=1.5 * abs(dz_mm) / wf.radius_mm)


def test_plane_wave_is_the_limit_of_far_points():
    _, lens = _lens("dgauss50.toml", 4.0)
    direction = np.array([0.0, math.sin(math.radians(12.0)), math.cos(math.radians(12.0))])
    ref_inf = pupil.field_reference(lens, WL, direction=direction)
    aims = ref_inf.aim_mm + np.array([[0.0, 5.0], [4.0, 0.0], [-3.0, -3.0], [2.0, -4.5]])
    w_inf = ref_inf.opd_of_aims(aims)[0]

    def at(distance):
        point = np.array([0.0, 0.0, lens.entrance_pupil_z_mm]) - direction * distance
        return pupil.field_reference(lens, WL, point_mm=point).opd_of_aims(aims)[0]

    d = 2e5
    extrapolated = 2.0 * at(2 * d) - at(d)  # W(d) = W_inf + c/d + O(1/d²)
    assert np.abs(w_inf).max() > 1e-4
    assert np.abs(extrapolated - w_inf).max() < 1e-9
