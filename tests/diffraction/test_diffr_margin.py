"""The diffraction stage's rendered margin (lenssim.diffraction.margin, issue 22 §2): no mirror at the
frame's edges. A point near a corner keeps in the frame exactly the Airy energy the frame clips; a
uniform emitter wider than the frame stays uniform to the last pixel; the margin's width is the
straight edge's tail 2λN/(π³ d); a rolling shutter reads the frame's rows, not the margin's."""

import copy
import math
import types

import numpy as np
import pytest
from test_diffr_airy import scene_dict

from lenssim.base.stage import RenderRequest
from lenssim.diffraction import margin as M
from lenssim.diffraction import optics
from lenssim.diffraction import psf as P
from lenssim.scene.loader import from_dict

pytest.importorskip("scipy")

LAM = 550e-9


def airy_scene(W, H, f_number, pitch_um, **diffraction):
    """test_diffr_airy's thin lens at infinity focus, at 550 nm in every channel, with only the
    uniform sky in view."""
    raw = scene_dict((W, H), f_number, pitch_um, wavelengths_nm=[550.0, 550.0, 550.0], **diffraction)
    del raw["objects"]
    return raw


def planned(raw):
    """(stage, ctx) after the stage's plan: ctx.request renders the frame with its margin."""
    from lenssim.diffraction.stage import DiffractionStage

    scene = from_dict(copy.deepcopy(raw), source="<margin>")
    stage = DiffractionStage.from_scene(scene)
    ctx = types.SimpleNamespace(scene=scene, camera=scene.camera, request=RenderRequest(scene.camera, 1, 1))
    stage.plan(ctx.request, ctx)
    return stage, ctx


def airy_energy_in_box(x0, x1, y0, y1, lam, N, sub=6):
    """∫ of the Airy PSF (unit energy) over the pixels [x0, x1) × [y0, y1) (px, offsets from the
    point; 2 µm pixels), by sub² midpoint samples per pixel."""
    p = 2e-6
    off = (np.arange(sub) + 0.5) / sub - 0.5
    xs = (np.arange(x0, x1)[:, None] + off[None, :]).ravel()
    ys = (np.arange(y0, y1)[:, None] + off[None, :]).ravel()
    r = np.hypot(xs[None, :], ys[:, None]) * p
    return float(optics.airy_irradiance(r, lam, N).sum() * (p / sub) ** 2 / (4.0 * (lam * N) ** 2 / math.pi))


def test_the_circles_margin_is_645_lambda_n_and_its_tail_the_asymptote():
    otf = P.OTF(P.Aperture(), P.ChannelSpectrum((LAM,), (1.0,)), 8.0)
    section = M.Section(lambda nu: otf(nu, 0.0 * nu), otf.support)
    lam_n = LAM * 8.0
    d = M.margin_distance(section, 1e-4)
    print("margin for 1e-4:", d / lam_n, "λN")
    assert d / lam_n == pytest.approx(2.0 / (math.pi**3 * 1e-4), rel=2e-3)  # 645 λN
    for k in (20.0, 100.0):
        t = float(M.edge_energy(section, k * lam_n))
        assert t == pytest.approx(float(M.circle_edge_energy_asymptote(LAM, 8.0, k * lam_n)), rel=0.01)
    # at d = 0 the edge halves the pattern; the straight edge's tail against the Airy pattern itself,
    # integrated over the half-plane x > 12.5 px (25 µm ≈ 2.8 λN) by the box sum above, ±1200 px across
    t = float(M.edge_energy(section, 12.5 * 2e-6))
    assert float(M.edge_energy(section, 0.0)) == 0.5
    ref = airy_energy_in_box(13, 1200, -1200, 1200, LAM, 8.0, sub=2)
    print("edge tail at 12.5 px:", t, "Airy over the half-plane box:", ref)
    assert t == pytest.approx(ref, abs=1e-3)  # the box misses the tail beyond 1200 px: < 2λN/(π³·1200 px)


@pytest.mark.parametrize("u, v", [(64, 64), (5, 8)])
def test_a_point_keeps_in_the_frame_the_airy_energy_the_frame_clips(u, v):
    """128 × 128 frame, f/32, 2 µm pixels, 550 nm (λN = 8.8 px): a point at the centre keeps the Airy
    energy inside 60 px (1 − J0² − J1²; mirror edges gave +1.6 %), a point 5 px and 8 px from a corner
    keeps the energy the frame clips of its pattern (mirror edges: all of it), each within 1e-3."""
    from scipy.special import j0, j1

    W = H = 128
    stage, ctx = planned(airy_scene(W, H, 32.0, 2.0))
    mx, my = ctx.request.margin_px
    assert ctx.request.camera.width == W + 2 * mx and mx > 0
    img = np.zeros((H + 2 * my, W + 2 * mx, 3), np.float32)
    img[my + v, mx + u] = 1.0
    out = stage.apply(img, ctx)[..., 1].astype(np.float64)
    assert out.shape == (H, W)
    N = stage.geometry.f_number
    lam_n_px = LAM * N / 2e-6
    if u == 64:
        yy, xx = np.mgrid[0:H, 0:W]
        inside = np.hypot(xx - u, yy - v) <= 60.0
        x = math.pi * 60.0 / lam_n_px
        expected = 1.0 - j0(x) ** 2 - j1(x) ** 2
        got = float(out[inside].sum())
    else:
        # the stage's image of a point is the band-limited Airy pattern: its samples at the pixel centres
        expected = airy_energy_in_box(-u, W - u, -v, H - v, LAM, N, sub=1)
        got = float(out.sum())
    print(f"point at ({u}, {v}): frame keeps {got:.5f}, Airy energy clipped by the frame {expected:.5f}")
    assert abs(got - expected) < 1e-3
    assert expected < 0.99  # the frame clips it measurably: mirror edges kept 1


def uniform_scene(max_area):
    """A constant emitter around the camera (every pixel's radiance 1, the frame and far beyond),
    a 16 × 12 frame of 10 µm pixels at f/2 (λN = 0.11 px): the margin needs 645 λN = 71 px."""
    raw = airy_scene(16, 12, 2.0, 10.0, max_render_area=max_area)
    return from_dict(raw, source="<uniform>")


def test_a_uniform_emitter_wider_than_the_frame_stays_uniform_to_the_last_pixel():
    """Uncapped (max_render_area 200): every pixel within 3e-4 of the emitter's radiance (a corner
    misses 1e-4 beyond each of its two edges); capped at the default 4: an edge pixel misses at least
    the truth's energy_left_out."""
    from lenssim.frame.pipeline import render_frame

    full = render_frame(uniform_scene(200.0))
    m = full.truth["diffraction"]["margin"]
    print("uncapped margin", m["px"], "left out", m["energy_left_out"], "worst", np.abs(full.image - 1.0).max())
    assert not m["capped"] and m["px"][0] == pytest.approx(2.0 / (math.pi**3 * 1e-4) * LAM * 2.0 / 10e-6, abs=2)
    assert max(m["energy_left_out"]) <= 1e-4 * (1 + 1e-6)
    assert np.abs(full.image - 1.0).max() < 3e-4  # measured 2.3e-4 (a corner: 1e-4 beyond each of two edges)
    capped = render_frame(uniform_scene(4.0))
    c = capped.truth["diffraction"]["margin"]
    assert c["capped"] and c["rendered_size_px"][0] * c["rendered_size_px"][1] <= 4.2 * 16 * 12
    edge = 1.0 - float(capped.image[6, 0, 1])  # the middle of the left edge, 6 px from the top and bottom
    print("capped margin", c["px"], "left out", c["energy_left_out"], "edge pixel misses", edge)
    # at least the left side's tail, at most the three sides' nearby (measured 1.5e-3 for 1.03e-3 per side)
    assert c["energy_left_out"][0] < edge < 3.0 * c["energy_left_out"][0]


def test_a_rolling_shutter_reads_the_frames_rows_through_the_margin():
    """With a margin the camera rendered is larger; a rolling shutter still reads the frame's rows
    (the readout maps each rendered pixel onto the frame; margin pixels take the nearest row's time)."""
    raw = airy_scene(48, 36, 8.0, 2.0)
    raw["camera"]["motion"] = {"linear_velocity_m_s": [0.5, 0.0, 0.0]}
    raw["camera"]["shutter"] = {"type": "rolling", "exposure_ms": 5.0, "line_delay_us": 100.0}
    _, ctx = planned(raw)
    request, frame = ctx.request, ctx.camera
    assert request.margin_px[1] > 0 and request.camera.height == frame.height + 2 * request.margin_px[1]
    dist, K, size = request.readout
    assert dist is None and size == (frame.width, frame.height)  # None: no distortion between them
    np.testing.assert_array_equal(K, frame.K)
    assert request.frame.width == frame.width and np.array_equal(request.frame.K, frame.K)
    still = copy.deepcopy(raw)
    still["camera"].pop("shutter"), still["camera"].pop("motion")
    _, ctx_still = planned(still)
    assert ctx_still.request.readout is None  # a global shutter needs none
