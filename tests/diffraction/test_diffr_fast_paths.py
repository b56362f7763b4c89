"""The stage's fast paths give the values of the plain ones: OTF.on_grid vs OTF.__call__ (circle,
polygon, band-integrated polygon), and the transfer convolution leaves its input image alone."""

import numpy as np
import pytest

from lenssim.diffraction import convolve as C
from lenssim.diffraction import psf as P


@pytest.mark.parametrize(
    "aperture, wavelengths, f_number, pitch",
    [
        (P.Aperture(), (465e-9,), 11.0, 18.75e-6),  # support far beyond the band
        (P.Aperture(), (550e-9,), 2.0, 0.4e-6),  # support inside the band: zeros beyond it
        (P.Aperture(7, 0.3), (465e-9,), 11.0, 18.75e-6),
        (P.Aperture(5, 0.1), (550e-9,), 2.0, 0.4e-6),
        (P.Aperture(7, 0.3), tuple(np.linspace(400e-9, 500e-9, 5)), 11.0, 4e-6),
    ],
)
def test_on_grid_equals_the_pointwise_otf(aperture, wavelengths, f_number, pitch):
    otf = P.OTF(aperture, P.ChannelSpectrum(wavelengths, (1.0,) * len(wavelengths)), f_number)
    for shape in (C.fft_shape(60, 84), C.fft_shape(60, 84, guard=(17, 9))):
        nu_x, nu_y = C.frequencies(shape, (pitch, 1.1 * pitch))
        ref = otf(nu_x[None, :], nu_y[:, None])
        got = otf.on_grid(nu_x, nu_y)
        assert got.dtype == np.float32 and got.shape == ref.shape
        assert np.abs(got - ref).max() < 3e-7
    if f_number == 2.0:
        assert (got == 0).any() and (ref == 0).any()  # the cut-off is inside this grid


@pytest.mark.parametrize("channels", [1, 3])
def test_transfer_convolutions_leave_the_input_alone(channels):
    rng = np.random.default_rng(3)
    img = rng.random((24, 32, channels)).astype(np.float32)
    keep = img.copy()
    otf = P.OTF(P.Aperture(6, 0.2), P.ChannelSpectrum((550e-9,), (1.0,)), 8.0)
    pitch = (3e-6, 3e-6)
    shape = C.fft_shape(24, 32, guard=(8, 8))
    spectrum = otf.on_grid(*C.frequencies(shape, pitch))
    out = C.convolve_transfer(img, [spectrum] * channels, shape)
    whole = C.convolve_transfer(img, [spectrum] * channels, shape, crop=(0, 0) + shape)
    assert np.array_equal(img, keep)
    assert out.shape == img.shape and out.dtype == np.float32
    assert whole.shape == shape + (channels,)
    assert np.array_equal(whole[:24, :32], out)  # the crop is a block of the grid
    assert abs(whole.sum(dtype=np.float64) / keep.sum(dtype=np.float64) - 1.0) < 1e-5  # the grid keeps the flux
    assert out.sum(dtype=np.float64) < keep.sum(dtype=np.float64)  # the frame does not: no mirror
    assert not np.allclose(out, keep, atol=1e-3)  # it did blur
