"""Vignetting factors: cos⁴, pa, and the mechanical stop's circle–circle clipping."""

import numpy as np
import pytest

from lenssim.lens import vignetting as V


def test_circle_intersection_area_monte_carlo():
    rng = np.random.default_rng(0)
    pts = rng.uniform(-1, 1, (400000, 2))
    for r2, d in [(0.5, 0.3), (0.8, 1.2), (1.0, 0.0), (0.3, 0.2), (0.6, 1.7)]:
        inside = (np.hypot(*pts.T) < 1.0) & (np.hypot(pts[:, 0] - d, pts[:, 1]) < r2)
        mc = inside.mean() * 4.0
        assert float(V.circle_intersection_area(1.0, r2, d)) == pytest.approx(mc, abs=0.01)


def test_mechanical_factor_limits():
    a = 0.01
    # big stop: no clipping on axis; off axis it clips once the shift exceeds R_s − a
    assert V.mechanical_factor(0.0, a, 0.03, 0.02) == 1.0
    t_edge = (0.015 - a) / 0.02
    assert V.mechanical_factor(t_edge * 0.99, a, 0.03, 0.02) == 1.0
    assert V.mechanical_factor(t_edge * 1.5, a, 0.03, 0.02) < 0.9
    assert V.mechanical_factor((0.015 + a) / 0.02 * 1.01, a, 0.03, 0.02) == 0.0
    # small stop: factor = stop area / aperture area on axis
    assert V.mechanical_factor(0.0, a, 0.01, 0.02) == pytest.approx(0.25, rel=1e-15)
    # finite object distance -> the stop's shadow grows and shifts by z/(z - d): against rays traced from
    # the object point through the stop (measured |difference| <= 6.3e-6, the grid's own error)
    for t, z in ((0.3, 0.5), (0.45, 0.5), (0.6, 1.0), (0.3, 1e9)):
        f = V.mechanical_factor(t, a, 0.03, 0.02, object_distance=z)
        assert f == pytest.approx(_traced_fraction(t, a, 0.03, 0.02, z), abs=2e-5), (t, z)
    f_inf = V.mechanical_factor(0.3, a, 0.03, 0.02)
    f_near = V.mechanical_factor(0.3, a, 0.03, 0.02, object_distance=0.5)
    assert f_inf == pytest.approx(_traced_fraction(0.3, a, 0.03, 0.02, 1e9), abs=2e-5)
    assert f_near - f_inf == pytest.approx(0.0152557, abs=2e-7)  # 0.985148 vs 0.969892: less clipping up close


def _traced_fraction(tan_theta, aperture_radius, stop_diameter, stop_distance, z, n=2001):
    """Fraction of a uniform n×n grid of points on the lens aperture whose ray to the object point
    P = (−z·tanθ, 0, −z) (lens plane at 0, object and stop in front) crosses the stop plane −d inside
    the stop: the ray at a lens point L crosses it at L + (P − L)·d/z."""
    g = ((np.arange(n) + 0.5) / n * 2 - 1) * aperture_radius
    lx, ly = np.meshgrid(g, g, sparse=True)
    inside = lx * lx + ly * ly < aperture_radius**2
    sx = lx + (-z * tan_theta - lx) * (stop_distance / z)
    sy = ly * (1 - stop_distance / z)
    passed = inside & (sx * sx + sy * sy < (0.5 * stop_diameter) ** 2)
    return np.count_nonzero(passed) / np.count_nonzero(inside)


def test_cos4_and_pa():
    x, y = np.array([0.0, 0.3, 1.0]), np.array([0.0, 0.4, 0.0])
    th = np.arctan(np.hypot(x, y))
    np.testing.assert_allclose(V.cos4_from_normalized(x, y), np.cos(th) ** 4, rtol=1e-14)
    np.testing.assert_allclose(V.cos4_from_rays(np.stack([x, y, np.ones(3)], -1)), np.cos(th) ** 4, rtol=1e-14)
    assert V.pa_factor(1.0, -0.3, 0.1, -0.05) == pytest.approx(0.75, rel=1e-15)


def test_one_formula_for_numpy_and_drjit():
    """vignetting_factor (cos⁴ · pa · stop overlap) is one implementation: its float32 Dr.Jit run
    (what the warp and the ray-space sensor use) equals its float64 numpy run."""
    from drjit.llvm import Float

    from lenssim.lens.config import lens_from_dict
    from lenssim.lens.xp import dr_math

    lens = lens_from_dict(
        {
            "vignetting": {
                "natural": True,
                "optical": {"k1": -0.25, "k2": 0.05, "k3": -0.01},
                "mechanical": {"stop_diameter_mm": 24, "stop_distance_mm": 12},
            }
        }
    )
    K = np.array([[500.0, 0.0, 319.6], [0.0, 502.0, 240.3], [0.0, 0.0, 1.0]])
    rng = np.random.default_rng(5)
    u, v = rng.uniform(-0.5, 639.5, 2000), rng.uniform(-0.5, 479.5, 2000)
    x, y = (u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1]
    a = 0.05 / (2 * 2.8)
    ref = V.vignetting_factor(x, y, 1.0, u, v, K, (640, 480), lens, V.NP, a, 2.0)
    assert ref.min() < 0.5 and ref.max() > 0.95  # all three factors act
    got = V.vignetting_factor(Float(x), Float(y), 1.0, Float(u), Float(v), K, (640, 480), lens, dr_math(), a, 2.0)
    np.testing.assert_allclose(np.asarray(got, np.float64), ref, rtol=2e-5, atol=2e-6)
    # the overlap on its own, across the three regimes (inside, partial, apart)
    d = np.linspace(0.0, 2.0, 401)
    area = V.circle_intersection_area(1.0, 0.6, d)
    assert area[0] == pytest.approx(np.pi * 0.36, rel=1e-15) and area[-1] == 0.0
    np.testing.assert_allclose(np.asarray(V.circle_intersection_area(1.0, 0.6, Float(d), dr_math())), area, atol=2e-6)


def test_cos4_from_rays_is_zero_behind_the_lens_plane():
    rays = np.array([[0.3, 0.4, 1.0], [0.3, 0.4, -1.0], [1.0, 0.0, 0.0]])
    c = V.cos4_from_rays(rays)
    assert c[0] == pytest.approx((1 / 1.25) ** 2, rel=1e-15) and c[1] == 0.0 and c[2] == 0.0
    # the kernel form is even in z (a fisheye's ray-space weight beyond 90°)
    assert V.cos4_from_ray(0.3, 0.4, -1.0) == pytest.approx(c[0], rel=1e-15)
