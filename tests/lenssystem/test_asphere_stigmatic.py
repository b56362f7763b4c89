"""The shipped hyperbolic plano-convex singlet (lenses/asphere-pcx-50.toml) against its design
law: a conic of k = −n² bends every ray parallel to the axis, at any height, through one point
(Hecht, *Optics*, 5th ed., §5.2.1), so the real trace must show no spherical aberration at the
d line, the third-order sum S_I (with its conic term) must vanish, and another wavelength must
show the aberration the changed index brings."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from lenssim.lenssystem import paraxial, seidel
from lenssim.lenssystem.readers import load_lens
from lenssim.lenssystem.trace import trace_numpy

LENS = Path(__file__).resolve().parents[2] / "lenses" / "asphere-pcx-50.toml"
D_LINE = 587.5618


def axis_crossings(prescription, wavelength, heights):
    origins = np.column_stack([heights, 0 * heights, np.full(len(heights), -1.0)])
    points, dirs, alive = trace_numpy(prescription, wavelength, origins, np.tile([0.0, 0, 1], (len(heights), 1)))
    assert alive.all()
    return points[:, 2] - points[:, 0] * dirs[:, 2] / dirs[:, 0]


def test_every_height_meets_at_the_focus_at_the_d_line():
    p = load_lens(LENS)
    heights = np.linspace(0.05, 10.5, 40)
    z = axis_crossings(p, D_LINE, heights)
    # the design: back focal distance f = 50 mm behind the rear vertex (at z = 6 mm)
    assert np.ptp(z) < 1e-12  # measured 5e-14 mm over 0.05–10.5 mm heights (float64 at 56 mm: 7e-15)
    assert z.mean() == pytest.approx(56.0, abs=1e-6)
    n = p.indices(D_LINE)
    marginal = paraxial.marginal_ray(p, n)
    sums = seidel.seidel_sums(p, n, marginal, paraxial.chief_ray(p, n, field_slope=0.1))
    assert abs(sums.totals[0]) < 1e-12 * abs(sums.spherical[0]).max() + 1e-15  # the conic cancels S_I
    assert abs(sums.spherical[0]).max() > 1e-3  # ... of a sphere that alone would be large


def test_another_wavelength_is_not_stigmatic():
    p = load_lens(LENS)
    heights = np.array([0.05, 10.0])
    spread = np.ptp(axis_crossings(p, 486.1327, heights))
    assert 0.03 < spread < 0.1  # spherochromatism at the F line: measured 0.062 mm
