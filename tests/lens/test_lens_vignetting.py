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
    assert V.mechanical_factor(0.0, a, 0.03, 0.02) == pytest.approx(1.0)
    t_edge = (0.015 - a) / 0.02
    assert V.mechanical_factor(t_edge * 0.99, a, 0.03, 0.02) == pytest.approx(1.0)
    assert V.mechanical_factor(t_edge * 1.5, a, 0.03, 0.02) < 0.9
    assert V.mechanical_factor((0.015 + a) / 0.02 * 1.01, a, 0.03, 0.02) == 0.0
    # small stop: factor = stop area / aperture area on axis
    assert V.mechanical_factor(0.0, a, 0.01, 0.02) == pytest.approx(0.25)
    # finite object distance -> the stop's shadow grows and shifts by z/(z - d)
    f_inf = V.mechanical_factor(0.3, a, 0.03, 0.02)
    f_near = V.mechanical_factor(0.3, a, 0.03, 0.02, object_distance=0.5)
    assert f_near != pytest.approx(f_inf)


def test_cos4_and_pa():
    x, y = np.array([0.0, 0.3, 1.0]), np.array([0.0, 0.4, 0.0])
    th = np.arctan(np.hypot(x, y))
    np.testing.assert_allclose(V.cos4_from_normalized(x, y), np.cos(th) ** 4, rtol=1e-14)
    np.testing.assert_allclose(V.cos4_from_rays(np.stack([x, y, np.ones(3)], -1)), np.cos(th) ** 4, rtol=1e-14)
    assert V.pa_factor(1.0, -0.3, 0.1, -0.05) == pytest.approx(0.75)
