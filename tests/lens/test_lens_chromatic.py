"""Chromatic aberration physics: dispersion fit, lensmaker, per-channel focus and blur."""

import numpy as np
import pytest

from lenssim.lens import chromatic as C


def test_cauchy_fit_reproduces_catalogue_and_bk7():
    n_d, V_d = 1.5168, 64.17  # Schott N-BK7
    nF, nC = C.refractive_index([C.LAMBDA_F, C.LAMBDA_C], n_d, V_d)
    assert C.refractive_index(C.LAMBDA_D, n_d, V_d) == pytest.approx(n_d, abs=1e-15)  # measured: exact
    assert (n_d - 1) / (nF - nC) == pytest.approx(V_d, rel=1e-12)
    # Schott N-BK7 catalogue (Sellmeier) at 486.13 / 656.27 / 546.07 nm: 1.52238 / 1.51432 / 1.51872
    n = C.refractive_index([486.13e-9, 656.27e-9, 546.07e-9], n_d, V_d)
    np.testing.assert_allclose(n, [1.52238, 1.51432, 1.51872], atol=2e-4)


def test_focal_length_lensmaker_and_order():
    f = C.focal_length(np.array(C.DEFAULT_WAVELENGTHS), 0.05, 1.5168, 64.17)
    assert f[0] > f[1] > f[2]  # blue focuses shortest in a positive singlet
    n = C.refractive_index(np.array(C.DEFAULT_WAVELENGTHS), 1.5168, 64.17)
    np.testing.assert_allclose(1 / f, (n - 1) / (0.5168 * 0.05), rtol=1e-15)  # measured 1.8e-16


def test_axial_channels_focus_and_coc():
    ch = C.axial_channels(0.05, 2.0, 2.8, 1.5168, 64.17)
    g = ch[1]
    assert g.focus_distance == pytest.approx(2.0, rel=2e-15)  # measured 3.3e-16
    assert len({c.sensor_distance for c in ch}) == 1
    # red focuses farther, blue nearer
    assert ch[0].focus_distance > 2.0 > ch[2].focus_distance
    D = 2 * g.aperture_radius
    # green target sharp; red/blue blur as the thin-lens CoC says (cross-check with DESIGN's formula
    # for a lens focused at its own z_f: c = (f/N)·f·|z − z_f| / (z·(z_f − f)))
    assert C.coc_diameter(2.0, g.focal_length, g.sensor_distance, D) == 0.0  # the same image distance twice
    for c in (ch[0], ch[2]):
        zf = c.focus_distance
        expect = D * c.focal_length * abs(2.0 - zf) / (2.0 * (zf - c.focal_length))
        assert C.coc_diameter(2.0, c.focal_length, c.sensor_distance, D) == pytest.approx(expect, rel=1e-13)  # 1.5e-14
        assert C.coc_diameter(2.0, c.focal_length, c.sensor_distance, D) > 1e-6  # > 1 µm: visible


def test_default_wavelengths_near_srgb_dominant_wavelengths():
    colour = pytest.importorskip("colour")
    cs = colour.RGB_COLOURSPACES["sRGB"]
    for xy, w in zip(cs.primaries, C.DEFAULT_WAVELENGTHS, strict=True):
        wl = float(colour.dominant_wavelength(xy, cs.whitepoint)[0])
        assert abs(wl - w * 1e9) <= 2.0


def test_tca_round_trip_and_model():
    K = np.array([[1000.0, 0, 639.5], [0, 1000.0, 479.5], [0, 0, 1]])
    tca = C.TCA(v=(1.0008, 1.0, 0.9993), c=(0.0002, 0, -0.0001), b=(-0.0003, 0, 0.0002))
    rng = np.random.default_rng(3)
    pg = rng.uniform([-0.5, -0.5], [1279.5, 959.5], (500, 2))
    for ch in (0, 2):
        pc = C.tca_pixels(pg, K, (1280, 960), tca, ch)
        d = (pg - K[:2, 2]) / 479.5  # Lensfun's unit radius: (min(W, H) − 1)/2
        r = np.linalg.norm(d, axis=1)
        v, c, b = tca.channel(ch)
        np.testing.assert_allclose(
            np.linalg.norm((pc - K[:2, 2]) / 479.5, axis=1), r * (v + c * r + b * r * r), rtol=1e-14
        )  # measured 2.5e-15
        assert np.abs(C.tca_pixels_inverse(pc, K, (1280, 960), tca, ch) - pg).max() < 1e-12  # measured 2.3e-13 px
