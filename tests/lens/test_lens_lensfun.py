"""Lensfun's own code (lensfunpy, which wraps the Lensfun C++ library) as the reference for lenssim's
Lensfun models: distortion poly3 / ptlens, TCA poly3 and vignetting pa.

What Lensfun 0.3.4 does (libs/lensfun/modifier.cpp, mod-coord.cpp, mod-subpix.cpp, mod-color.cpp at
tag v0.3.4, the version lensfunpy 1.13-1.18 bundles): it measures the image between the centres of its
outer pixels, Width = W − 1 and Height = H − 1, centred at (Width/2, Height/2) plus the lens's
<center> offset times min(Width, Height)/2; r = 1 is min(Width, Height)/2 for distortion and TCA and
hypot(Width, Height)/2 for vignetting, each divided by the factor coordinate_correction =
sqrt(a_lens² + 1)/sqrt(a_img² + 1) · crop_lens/crop_camera (a = aspect ratios; the vignetting radius
is further divided by sqrt(a_lens² + 1)). The Hugin focal-length correction enters only the
geometry (projection) conversion, not these models.

lenssim uses Lensfun's convention for a camera matching the calibration (coordinate_correction = 1):
from the principal point in units of (min(W, H) − 1)/2 (distortion, TCA) and hypot(W − 1, H − 1)/2
(pa). Lensfun is given that camera here (:func:`_matched_settings`). The negative control is the
convention lenssim used before, min(W, H)/2 and hypot(W, H)/2 (Lensfun with the lens's aspect ratio
W/H and a crop ratio hypot(W − 1, H − 1)/hypot(W, H), :func:`_old_settings`): 1/min(W, H) apart in the
unit radius (0.5 % at 200 px; 0.24 px at the corner of a 300×200 frame for poly3 k1 = −0.05).

Lensfun computes in float32: the measured agreement is 3e-5 to 8e-5 px (distortion, TCA) and 2e-6
(pa factor) on frames up to 640 px; the tolerances are 2.5e-4 px and 6e-6. Lensfun 0.3.4's SSE code for
poly3/ptlens multiplies each coordinate by a neighbouring pixel's polynomial (fixed after 0.3.4,
Lensfun commits d0d5ca15 and 3424dfbe), so whole rows of 4 or more points are wrong by up to ~0.4 px:
the reference here is queried one point at a time, which runs the plain C code.
"""

import math

import numpy as np
import pytest

from lenssim.lens import chromatic as C
from lenssim.lens import distortion as D
from lenssim.lens import vignetting as V

lensfunpy = pytest.importorskip("lensfunpy")
if tuple(lensfunpy.lensfun_version[:3]) >= (0, 3, 95):  # pragma: no cover - not yet released in lensfunpy
    pytest.skip(
        "Lensfun >= 0.3.95 normalises by the focal length instead: these are 0.3.x's conventions",
        allow_module_level=True,
    )

FOCAL_MM, APERTURE, DISTANCE_M = 50.0, 2.8, 10.0
TCA = C.TCA(v=(1.0008, 1.0, 0.9993), c=(0.0002, 0.0, -0.0001), b=(-0.0003, 0.0, 0.0002))
PA = (-0.3, 0.12, -0.05)
SIZES = [(300, 200), (200, 300), (640, 480)]


def _lens(distortion_xml, aspect_ratio, centre=(0.0, 0.0)):
    """A one-lens Lensfun database (lens crop factor 1) with the given distortion and the TCA / pa above."""
    v, c, b = TCA.v, TCA.c, TCA.b
    xml = f"""<lensdatabase version="1">
<mount><name>TestMount</name></mount>
<camera><maker>Test</maker><model>Camera</model><mount>TestMount</mount><cropfactor>1</cropfactor></camera>
<lens><maker>Test</maker><model>Lens</model><mount>TestMount</mount><cropfactor>1</cropfactor>
<aspect-ratio>{aspect_ratio!r}</aspect-ratio><center x="{centre[0]!r}" y="{centre[1]!r}"/>
<calibration>{distortion_xml}
<tca model="poly3" focal="{FOCAL_MM}" vr="{v[0]}" vb="{v[2]}" cr="{c[0]}" cb="{c[2]}" br="{b[0]}" bb="{b[2]}"/>
<vignetting model="pa" focal="{FOCAL_MM}" aperture="{APERTURE}" distance="{DISTANCE_M}" k1="{PA[0]}" k2="{PA[1]}"
 k3="{PA[2]}"/>
</calibration></lens></lensdatabase>"""
    db = lensfunpy.Database(xml=xml, load_common=False, load_bundled=False)
    return db.find_lenses(db.find_cameras("Test", "Camera")[0])[0]


def _modifier(lens, crop, size, flags, reverse=False):
    m = lensfunpy.Modifier(lens, crop, *size)
    m.initialize(FOCAL_MM, APERTURE, DISTANCE_M, scale=1.0, pixel_format=np.float64, flags=flags, reverse=reverse)
    return m


def _old_settings(size):
    """Lensfun's aspect ratio and camera crop factor (lens crop 1) under which it uses lenssim's former
    convention (min(W, H)/2, hypot(W, H)/2): the negative control."""
    W, H = size
    return max(W, H) / min(W, H), math.hypot(W, H) / math.hypot(W - 1, H - 1)


def _matched_settings(size):
    """Lensfun's settings for a sensor matching the calibration (coordinate_correction = 1)."""
    W, H = size
    return (max(W, H) - 1) / (min(W, H) - 1), 1.0


def _points(size, n=300, seed=0):
    W, H = size
    rng = np.random.default_rng(seed)
    corners = [[0, 0], [W - 1, 0], [0, H - 1], [W - 1, H - 1]]
    return np.concatenate([rng.uniform(0, [W - 1, H - 1], (n, 2)), corners]).astype(np.float64)


def _K(size, centre=(0.0, 0.0), f=400.0):
    """K whose principal point is Lensfun's lens centre: image centre + offset × min(W − 1, H − 1)/2."""
    W, H = size
    half = 0.5 * (min(W, H) - 1)
    return np.array([[f, 0, (W - 1) / 2 + centre[0] * half], [0, f, (H - 1) / 2 + centre[1] * half], [0, 0, 1.0]])


def _lensfun_distorted(m, pts):
    return np.array([m.apply_geometry_distortion(x, y, 1, 1)[0, 0] for x, y in pts], np.float64)


def _lenssim_distorted(pts, K, size, dist):
    ideal = (pts - K[:2, 2]) / np.diag(K)[:2]
    return D.pixels_from_normalized(ideal, K, size, dist)


DISTORTIONS = [
    ("poly3", (-0.05,), 'k1="-0.05"'),
    ("poly3", (0.04,), 'k1="0.04"'),
    ("ptlens", (0.01, -0.04, 0.005), 'a="0.01" b="-0.04" c="0.005"'),
]


@pytest.mark.parametrize("size", SIZES)
@pytest.mark.parametrize("model, coeffs, attrs", DISTORTIONS)
@pytest.mark.parametrize("centre", [(0.0, 0.0), (0.03, -0.02)])
def test_distortion_matches_lensfun(size, model, coeffs, attrs, centre):
    xml = f'<distortion model="{model}" focal="{FOCAL_MM}" {attrs}/>'
    dist, pts, K = D.Distortion(model, coeffs), _points(size), _K(size, centre)
    aspect, crop = _matched_settings(size)  # a camera matching the calibration
    ref = _lensfun_distorted(_modifier(_lens(xml, aspect, centre), crop, size, lensfunpy.ModifyFlags.DISTORTION), pts)
    ours = _lenssim_distorted(pts, K, size, dist)
    assert np.abs(ours - ref).max() < 2.5e-4  # measured ≤ 8e-5 px (float32 in Lensfun)
    assert np.abs(ref - pts).max() > 3.0  # and the distortion is real
    # negative control: Lensfun under the former convention's settings is 1/min(W, H) apart
    aspect, crop = _old_settings(size)
    old = _lensfun_distorted(_modifier(_lens(xml, aspect, centre), crop, size, lensfunpy.ModifyFlags.DISTORTION), pts)
    assert np.abs(ours - old).max() > (0.1 if model == "poly3" else 0.03)  # measured 0.15-0.26 / 0.050-0.057 px


@pytest.mark.parametrize("size", SIZES)
def test_tca_matches_lensfun(size):
    dist_xml = f'<distortion model="poly3" focal="{FOCAL_MM}" k1="-0.05"/>'
    aspect, crop = _matched_settings(size)
    m = _modifier(_lens(dist_xml, aspect), crop, size, lensfunpy.ModifyFlags.TCA)
    pts, K = _points(size, seed=1), _K(size)
    ref = np.array([m.apply_subpixel_distortion(x, y, 1, 1)[0, 0] for x, y in pts], np.float64)  # (N, RGB, xy)
    assert np.abs(ref[:, 1] - pts).max() < 1e-4  # green is the reference channel (measured 3e-5 px)
    for ch in (0, 2):
        ours = C.tca_pixels(pts, K, size, TCA, ch)
        assert np.abs(ours - ref[:, ch]).max() < 2.5e-4  # measured ≤ 8e-5 px
        assert np.abs(ref[:, ch] - pts).max() > 0.05  # the channel really moves (0.064-0.175 px)


@pytest.mark.parametrize("size", SIZES)
def test_pa_vignetting_matches_lensfun(size):
    dist_xml = f'<distortion model="poly3" focal="{FOCAL_MM}" k1="-0.05"/>'
    W, H = size
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    ours = V.optical_factor(u, v, _K(size), size, PA)

    def lensfun_factor(settings):
        aspect, crop = settings
        img = np.ones((H, W, 3), np.float64)
        _modifier(
            _lens(dist_xml, aspect), crop, size, lensfunpy.ModifyFlags.VIGNETTING, reverse=True
        ).apply_color_modification(img)  # reverse: multiplies by the factor 1 + k1 r² + k2 r⁴ + k3 r⁶
        return img

    img = lensfun_factor(_matched_settings(size))
    assert np.abs(img - ours[..., None]).max() < 6e-6  # measured ≤ 1.8e-6
    assert img.min() < 0.78  # corner factor 0.77: the model is active
    # negative control: the former convention, hypot(W, H)/2
    assert np.abs(lensfun_factor(_old_settings(size)) - ours[..., None]).max() > 5e-4  # measured 7.4e-4 .. 1.6e-3
