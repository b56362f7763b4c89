"""The diffraction stage against analytic references: the Airy pattern (at the pixel centres: the
render has box-integrated its pixels already, so the stage's kernel is the PSF alone), its first
zero 1.22 λN and the 83.8 % inside it, the circular pupil's MTF, the hexagon's
spikes following the blade rotation, and the edges (no mirror) (lenssim.diffraction)."""

import math
import types

import numpy as np
import pytest

from lenssim.diffraction import optics
from lenssim.diffraction import psf as P
from lenssim.diffraction.stage import DiffractionStage
from lenssim.scene.loader import from_dict

pytest.importorskip("scipy")

WAVELENGTHS_NM = (610.0, 550.0, 465.0)


def scene_dict(size=(96, 96), f_number=8.0, pitch_um=2.0, blades=0, rotation_deg=0.0, **diffraction):
    W, H = size
    return {
        "render": {"spp": 1, "seed": 1},
        "camera": {
            "model": "thinlens",
            "resolution": [W, H],
            "focal_length_mm": 50.0,
            "pixel_pitch_um": pitch_um,
            "f_number": f_number,
            "focus_distance_m": 1e6,
            "aperture_blades": blades,
            "aperture_rotation_deg": rotation_deg,
            "position": [0.0, 0.0, 0.0],
            "look_at": [0.0, 0.0, 1.0],
        },
        "objects": [{"type": "sphere", "position": [0.0, 0.0, 5.0], "radius": 0.01}],
        "lights": [{"type": "constant", "radiance": 1.0}],
        "lens": {"diffraction": {"model": "airy", "wavelengths_nm": list(WAVELENGTHS_NM), **diffraction}},
    }


def stage_and_ctx(raw):
    """The stage and a context whose request renders the frame alone (no margin: the image given
    is the frame, zero beyond it)."""
    from lenssim.base.stage import RenderRequest

    scene = from_dict(raw, source="<diffr>")
    stage = DiffractionStage.from_scene(scene)
    ctx = types.SimpleNamespace(
        scene=scene, camera=scene.camera, request=RenderRequest(camera=scene.camera, spp=1, seed=1)
    )
    return scene, stage, ctx


def delta(W, H, n=3):
    img = np.zeros((H, W, n), np.float32)
    img[H // 2, W // 2] = 1.0
    return img


def box_airy(W, H, lam, N, pitch, sub=12):
    """Reference: the Airy irradiance (optics.airy_irradiance) integrated over each pixel (sub² midpoint
    samples), as a fraction of its total energy 4(λN)²/π, for a point at pixel (W//2, H//2)."""
    off = (np.arange(sub) + 0.5) / sub - 0.5
    u = (np.arange(W) - W // 2)[None, :, None, None] + off[None, None, None, :]
    v = (np.arange(H) - H // 2)[:, None, None, None] + off[None, None, :, None]
    r = np.hypot(u, v) * pitch
    e = optics.airy_irradiance(r, lam, N).mean(axis=(2, 3)) * pitch * pitch
    return e / (4.0 * (lam * N) ** 2 / math.pi)


def test_delta_gives_the_airy_pattern_at_the_pixel_centres_per_channel():
    """λN ≥ 2 px (f/11 on 2 µm): the OTF ends inside the band, so the stage's kernel is exactly the
    Airy pattern sampled at the pixel centres (the band-limited PSF); its spectrum is the OTF alone."""
    W = H = 64
    scene, stage, ctx = stage_and_ctx(scene_dict((W, H), f_number=11.0, pitch_um=2.0))
    out = stage.apply(delta(W, H), ctx)
    N = stage.geometry.f_number
    z = stage.geometry.sensor_distance_m
    assert N == pytest.approx(z / (0.05 / 11.0))
    worst = 0.0
    for c, lam_nm in enumerate(WAVELENGTHS_NM):
        ref = box_airy(W, H, lam_nm * 1e-9, N, 2e-6, sub=1)
        err = np.abs(out[..., c] - ref).max() / ref.max()
        worst = max(worst, err)
        assert err < 5e-4, (c, err)  # measured 1.5e-4
    print("max |stage - Airy at the pixel centres| / peak:", worst)


@pytest.mark.parametrize("blades", [0, 6])
def test_the_frame_keeps_what_lands_in_it(blades):
    """No mirror: a frame given without a margin loses what the PSF carries past its edges (a bright
    corner, a point on an edge) and keeps the rest; an interior patch loses only the Airy tail."""
    W, H = 80, 60
    rng = np.random.default_rng(4)
    img = np.zeros((H, W, 3), np.float32)
    img[20:40, 30:50] = rng.random((20, 20, 3))  # an interior patch, 20 px from every edge
    _, stage, ctx = stage_and_ctx(scene_dict((W, H), f_number=11.0, pitch_um=1.5, blades=blades, rotation_deg=10.0))
    out = stage.apply(img, ctx)
    rel = np.abs(out.astype(np.float64).sum((0, 1)) / img.astype(np.float64).sum((0, 1)) - 1.0)
    print("interior flux change", blades, rel)
    # what the Airy tail carries past the four edges 20-40 px away: 2λN/(π³ d) per edge, λN ≈ 4 px: ≈ 1.5 %
    assert np.all(rel < 0.025)
    assert np.abs(out - img).max() > 0.1  # it did blur
    edge = np.zeros((H, W, 3), np.float32)
    edge[:3, :3] = 20.0  # a bright corner
    edge[H // 2, -1] = 50.0  # and a point on an edge
    lost = 1.0 - stage.apply(edge, ctx).astype(np.float64).sum((0, 1)) / edge.astype(np.float64).sum((0, 1))
    print("edge flux lost", blades, lost)
    assert np.all(lost > 0.1)  # about half of the edge point's light, 3/4 of the corner's, leaves


def test_first_zero_and_encircled_energy_per_channel():
    W = H = 128
    _, stage, ctx = stage_and_ctx(scene_dict((W, H), f_number=16.0, pitch_um=1.0))
    out = stage.apply(delta(W, H), ctx)
    truth = stage.truth(ctx)["diffraction"]
    N = stage.geometry.f_number
    for c, lam_nm in enumerate(WAVELENGTHS_NM):
        lam = lam_nm * 1e-9
        r0 = float(optics.airy_first_zero_radius(lam, N))
        ch = truth["channels"][c]
        assert ch["airy_first_zero_radius_m"] == pytest.approx(1.22 * lam * N, rel=2e-3)
        assert ch["first_zero_radius_m"] == pytest.approx(r0, rel=2e-3)
        assert ch["fwhm_m"] == pytest.approx(float(optics.airy_fwhm(lam, N)), rel=5e-3)
        assert ch["first_zero_radius_px"] == pytest.approx(r0 / 1e-6, rel=2e-3)
        # 83.8 % inside the first dark ring: the pixels whose centres lie inside it (the ring is dark,
        # so the pixel boundary costs little)
        v, u = np.mgrid[0:H, 0:W]
        inside = np.hypot(u - W // 2, v - H // 2) * 1e-6 < r0
        energy = float(out[..., c][inside].sum())
        print(f"{lam_nm} nm: r0 {r0 / 1e-6:.3f} px, encircled {energy:.4f}")
        assert energy == pytest.approx(optics.AIRY_ENERGY_IN_FIRST_ZERO, abs=2e-3)
        # the optical PSF sampled finely (the same OTF): 83.8 % within the measured first zero
        otf = stage.applied[0][c]
        psf, x = P.fine_psf(otf, 1.0 / otf.support / 24, 3 * r0)
        xx, yy = np.meshgrid(x, x)
        fine = float(psf[np.hypot(xx, yy) < r0].sum() * (x[1] - x[0]) ** 2)
        assert fine == pytest.approx(optics.AIRY_ENERGY_IN_FIRST_ZERO, abs=1.5e-3)


def test_mtf_of_the_stage_is_the_circular_pupils():
    W = H = 256
    _, stage, ctx = stage_and_ctx(scene_dict((W, H), f_number=11.0, pitch_um=1.0))
    out = stage.apply(delta(W, H), ctx)
    N = stage.geometry.f_number
    nu = np.fft.fftfreq(W, 1e-6)
    keep = (nu >= 0) & (nu < 0.5e6)
    for c, lam_nm in enumerate(WAVELENGTHS_NM):
        spec = np.abs(np.fft.fft2(np.fft.ifftshift(out[..., c].astype(np.float64))))[0]
        mtf = spec[keep]  # the render's pixel box is in the image already: the stage adds the OTF alone
        ref = optics.circular_mtf(nu[keep], lam_nm * 1e-9, N)
        err = np.abs(mtf - ref).max()
        # the frame holds the PSF out to 128 px only (no mirror): the tail beyond changes the spectrum by
        # at most its energy
        tail = 1.0 - float(out[..., c].sum(dtype=np.float64))
        print(f"{lam_nm} nm: max |MTF - circular_mtf| = {err:.2e}, tail beyond the frame {tail:.2e}")
        assert 0.0 < tail < 2e-2 and err < tail + 5e-4  # tail: about 2λN/(π² · 128 px) ≈ 1e-2
        assert ref.min() == 0.0 and ref.max() == 1.0  # cut-off 1/(λN) inside the band


@pytest.mark.parametrize("rotation_deg", [0.0, 10.0, 37.0])
def test_hexagon_has_six_spikes_that_follow_the_blade_rotation(rotation_deg):
    W = H = 160
    _, stage, ctx = stage_and_ctx(
        scene_dict(
            (W, H),
            f_number=16.0,
            pitch_um=1.0,
            blades=6,
            rotation_deg=rotation_deg,
            wavelengths_nm=[550.0, 550.0, 550.0],
        )
    )
    assert stage.geometry.aperture.blades == 6
    out = stage.apply(delta(W, H, 1), ctx)[..., 0].astype(np.float64)
    v, u = np.mgrid[0:H, 0:W]
    x, y = u - W // 2, v - H // 2  # camera frame: x right, y down
    r, theta = np.hypot(x, y), np.arctan2(y, x)
    ring = (r > 15) & (r < 60)
    w = out[ring] * r[ring] ** 3  # flatten the r⁻³ fall-off
    a6 = np.sum(w * np.exp(6j * theta[ring])) / w.sum()
    a4 = np.sum(w * np.exp(4j * theta[ring])) / w.sum()
    assert abs(a6) > 0.2 and abs(a6) > 5 * abs(a4)  # six spikes dominate
    # spikes along the edge normals: rotation + 30° + k·60°, so 6θ ≡ 6·rotation + 180°
    spike = math.degrees(np.angle(a6) / 6.0)
    expected = (rotation_deg + 30.0) % 60.0
    diff = (spike - expected + 30.0) % 60.0 - 30.0
    print(
        f"rotation {rotation_deg}: spikes at {spike % 60:.2f} + k*60 deg (expected {expected:.2f}), |a6| {abs(a6):.3f}"
    )
    assert abs(diff) < 1.5
    # and a histogram: the brightest 5° sector lies on a spike
    bins = np.mod(np.degrees(theta[ring]) - expected + 2.5, 60.0) // 5.0
    energy = np.bincount(bins.astype(int), w, minlength=12)
    assert int(np.argmax(energy)) == 0


def test_polygon_vertices_follow_the_ray_sampling_convention():
    verts = P.polygon_vertices(6, math.radians(10.0))
    assert math.degrees(math.atan2(verts[0, 1], verts[0, 0])) == pytest.approx(10.0)
    assert P.inside_polygon(0.99 * math.cos(math.radians(10)), 0.99 * math.sin(math.radians(10)), 6, math.radians(10))
    assert not P.inside_polygon(
        0.95 * math.cos(math.radians(40)), 0.95 * math.sin(math.radians(40)), 6, math.radians(10)
    )


def test_transfer_path_agrees_with_an_explicit_zero_padded_convolution():
    """The circle's and a polygon's OTF path equals the linear convolution of the image (zero beyond
    it) with the explicit PSF array, kept on the image's own pixels."""
    from scipy.signal import fftconvolve

    from lenssim.diffraction import convolve as C

    rng = np.random.default_rng(2)
    H, W = 40, 56
    img = rng.random((H, W, 1)).astype(np.float32)
    pitch = (2.2e-6, 2.2e-6)
    for aperture in (P.Aperture(), P.Aperture(6, 0.3)):
        otf = P.OTF(aperture, P.ChannelSpectrum((550e-9,), (1.0,)), 4.0)
        k = P.psf_array(otf, pitch, 120)
        ref = fftconvolve(img[..., 0], k / k.sum(), mode="same")
        shape = C.fft_shape(H, W, guard=(W, H))  # the periodic grid's wrap beyond the image's width
        out = C.convolve_transfer(img, [P.transfer_function(otf, *C.frequencies(shape, pitch), pitch)], shape)
        print(aperture, "transfer-kernel", np.abs(out[..., 0] - ref).max())
        # the explicit kernel stops at 120 px: the Airy tail beyond holds 2λN/(π²r) = 0.17 % of the energy,
        # which the transfer path keeps and the truncated (renormalised) kernel spreads as its core
        assert np.abs(out[..., 0] - ref).max() < 1e-3


@pytest.mark.parametrize("preset", ["nikon_d5100_cmos", "sony_icx285al"])
def test_sensor_bands_give_the_wavelengths_and_the_band_integral(preset):
    """With a [sensor] and no wavelengths_nm: each channel's band (R 600-700, G 500-600, B 400-500 nm)
    weighted by QE·T·λ; its PSF is the weighted mean of the monochromatic PSFs (checked against a
    direct sum of Airy patterns at the pixel centres, λN ≥ 2 px), and band_integrate = false uses the
    mean wavelength."""
    from lenssim.diffraction.stage import channel_spectra
    from lenssim.sensor.qe import DEFAULT_RGB_BANDS_M

    raw = scene_dict((64, 64), f_number=11.0, pitch_um=2.0)
    raw["lens"]["diffraction"].pop("wavelengths_nm")
    raw["sensor"] = {"preset": preset}
    scene, stage, ctx = stage_and_ctx(raw)
    sensor = scene.sensor
    spectra = channel_spectra(scene, scene.diffraction, 3)
    for c, spec in enumerate(spectra):
        lo, hi = DEFAULT_RGB_BANDS_M[c]
        assert spec.band_m == (lo, hi) and len(spec.wavelengths_m) == 21
        lam = np.linspace(lo, hi, 2001)
        filt = sensor.filters[c] if sensor.is_colour else None
        w = sensor.qe(lam) * (1.0 if filt is None else filt(lam)) * lam
        assert spec.mean_wavelength_m == pytest.approx(float((w * lam).sum() / w.sum()), rel=2e-4)
    out = stage.apply(delta(64, 64), ctx)
    truth = stage.truth(ctx)["diffraction"]
    N = stage.geometry.f_number
    for c, spec in enumerate(spectra):
        ref = sum(
            wi * box_airy(64, 64, li, N, 2e-6, sub=1)
            for wi, li in zip(spec.normalised_weights, spec.wavelengths_m, strict=True)
        )
        assert np.abs(out[..., c] - ref).max() / ref.max() < 2e-3
        ch = truth["channels"][c]
        assert ch["band_integrated"] and ch["wavelength_m"] == pytest.approx(spec.mean_wavelength_m)
    raw["lens"]["diffraction"]["band_integrate"] = False
    scene2 = from_dict(raw, source="<diffr>")
    mono = channel_spectra(scene2, scene2.diffraction, 3)
    assert [len(s.wavelengths_m) for s in mono] == [1, 1, 1]
    assert [s.wavelengths_m[0] for s in mono] == pytest.approx([s.mean_wavelength_m for s in spectra])


@pytest.mark.parametrize("lam_n_px, blades", [(0.5, 0), (2.0, 0), (6.0, 0), (2.0, 6)])
def test_coarse_transfer_grid_matches_the_exact_alias_sum(lam_n_px, blades):
    """A frame larger than the coarse grid gets T interpolated from it: the same image as the exact
    alias sum on every frequency of the frame (measured ≤ 7.4e-5 of the peak, at λN = 6 px)."""
    from lenssim.diffraction import convolve as C

    pitch, lam = (2e-6, 2e-6), 550e-9
    otf = P.OTF(P.Aperture(blades, 0.2), P.ChannelSpectrum((lam,), (1.0,)), lam_n_px * pitch[0] / lam)
    H, W = 420, 560
    img = np.zeros((H, W, 1), np.float32)
    img[H // 2, W // 2] = img[10, 20] = 1.0
    shape = C.fft_shape(H, W, guard=(64, 64))
    nx, ny = C.frequencies(shape, pitch)
    assert nx.size * ny.size > 2 * P.COARSE_NODES**2  # the coarse path
    whole = (0, 0) + shape
    a = C.convolve_transfer(img, [P.transfer_function(otf, nx, ny, pitch)], shape, crop=whole)
    b = C.convolve_transfer(img, [P.transfer_function_exact(otf, nx, ny, pitch)], shape, crop=whole)
    assert np.abs(a - b).max() / b.max() < 2e-4
    assert abs(float(a.sum()) - 2.0) < 1e-5  # the periodic grid keeps the flux
