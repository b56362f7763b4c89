"""Radiometry: the camera equation and the photon conversion (stage 1 of the sensor).

Pure functions, SI units throughout:

- radiance ``L``            W·m⁻²·sr⁻¹ (per channel band in RGB variants), or photon radiance
                            photons·s⁻¹·m⁻²·sr⁻¹ (spectral variants, already weighted by QE·T_c)
- irradiance ``E``          W·m⁻² on the image plane (or photons·s⁻¹·m⁻²)
- pixel pitch               m; pixel area A = pitch² (m²)
- exposure time ``T``       s, > 0
- wavelength ``λ``          m

References
----------
- Camera equation, E = L·(π/4)·(D/z')²·cos⁴α: D. A. Forsyth & J. Ponce, *Computer Vision: A Modern
  Approach*, 2nd ed., §2.2 (radiometry of thin lenses); B. K. P. Horn, *Robot Vision* (1986), §2.3.
  The cos⁴α fall-off is applied by the lens pass (lenssim.lens vignetting), not here.
- Working f-number: a lens focused at magnification m has its image at z' = f·(1 + |m|), so
  (D/z')² = 1/(N²·(1 + |m|)²) and E = L·π / (4·N²·(1 + |m|)²); W. J. Smith, *Modern Optical
  Engineering*, 4th ed., §6.2 ("working f-number" N_w = N·(1 + |m|), pupil magnification 1).
  At infinity focus (m = 0) and for a pinhole (N = its distance / aperture diameter) this is the
  familiar E = L·π/(4N²).
- Photons per pixel, μp = A·E·T/(h·ν) = A·E·T·λ/(h·c): EMVA Standard 1288, Release 4.0 Linear
  (2021), §2.1, eq. (2). EMVA's A is the full pixel area; the fill factor is part of the measured
  quantum efficiency η (EMVA 1288 4.0 §2.1), which is why :func:`geometric_factor` multiplies it in.
"""

from __future__ import annotations

import numpy as np

#: Planck constant, J·s (exact, SI 2019).
PLANCK_H = 6.62607015e-34
#: Speed of light in vacuum, m/s (exact).
SPEED_OF_LIGHT_C = 299792458.0


def image_irradiance(radiance, f_number: float, magnification: float = 0.0):
    """Image-plane irradiance from scene radiance: E = L·π / (4·N²·(1 + |m|)²).

    Parameters
    ----------
    radiance : array_like or float
        Scene radiance, W·m⁻²·sr⁻¹ (or photon radiance; the function is linear). Any shape.
    f_number : float
        Lens f-number N = f/D (> 0). For a pinhole: image distance / pinhole diameter.
    magnification : float
        Lateral magnification m of a thin lens focused at finite distance (m = f/(z_f − f));
        0 for infinity focus or a pinhole (default). The sign is ignored.

    Returns
    -------
    Irradiance in W·m⁻² (same shape and float dtype as ``radiance``), without cos⁴α.
    """
    if not f_number > 0:
        raise ValueError(f"f_number must be > 0 (got {f_number})")
    factor = np.pi / (4.0 * f_number**2 * (1.0 + abs(magnification)) ** 2)
    return np.asarray(radiance) * np.float32(factor) if isinstance(radiance, np.ndarray) else radiance * factor


def photon_energy(wavelength_m):
    """Energy of one photon, h·c/λ, in J (``wavelength_m`` in m, > 0)."""
    return PLANCK_H * SPEED_OF_LIGHT_C / np.asarray(wavelength_m, dtype=np.float64)


def photons_per_pixel(irradiance, pixel_area_m2: float, exposure_s: float, wavelength_m: float):
    """Mean number of photons reaching one pixel: μp = A·E·T·λ/(h·c) (EMVA 1288 4.0 eq. 2).

    Parameters
    ----------
    irradiance : array_like  — W·m⁻² (monochromatic at ``wavelength_m``)
    pixel_area_m2 : float    — full pixel area A = pitch², m² (> 0)
    exposure_s : float       — exposure time T, s (> 0)
    wavelength_m : float     — λ, m (> 0)
    """
    if not exposure_s > 0:
        raise ValueError(f"exposure_s must be > 0 (got {exposure_s})")
    return np.asarray(irradiance) * (pixel_area_m2 * exposure_s * wavelength_m / (PLANCK_H * SPEED_OF_LIGHT_C))


def geometric_factor(
    f_number: float, magnification: float, pixel_area_m2: float, fill_factor: float, exposure_s: float
) -> float:
    """Étendue-times-time of one pixel: π/(4N²(1+|m|)²) · A · FF · T, in m²·sr·s.

    Multiplying a photon radiance (photons·s⁻¹·m⁻²·sr⁻¹) by this gives photons collected by the
    pixel's light-sensitive area; multiplying a spectral response integral gives electrons.
    """
    if not exposure_s > 0:
        raise ValueError(f"exposure_s must be > 0 (got {exposure_s})")
    return float(image_irradiance(1.0, f_number, magnification)) * pixel_area_m2 * fill_factor * exposure_s
