"""Closed-form diffraction figures of an aberration-free system (one implementation each).

Every function takes SI units: wavelengths and lengths in metres, f-numbers dimensionless.
The f-number N is the *working* f-number, image distance / aperture diameter (z′ / D), which
for an object at infinity is the f-number f / D.

Sources: Born & Wolf, *Principles of Optics*, 7th ed., §8.5.2 (Airy pattern, first zero
at v = 3.8317, 83.8 % of the energy inside it), §9.5 (OTF of a circular pupil); Goodman,
*Introduction to Fourier Optics*, 3rd ed., §6.3 (diffraction-limited OTF); Rayleigh, "On
pin-hole photography", Phil. Mag. 31 (1891) 87–99 (optimum pinhole); Smith, *Modern Optical
Engineering*, 4th ed., §10 (combining geometric and diffraction blur in quadrature).
"""

from __future__ import annotations

import math

import numpy as np

#: First zero of J1(v): the Airy pattern's first dark ring is at v = π·r/(λN) = 3.8317...
J1_FIRST_ZERO = 3.831705970207512
#: 2·J1_FIRST_ZERO/π = 2.4393...: the Airy disk's diameter in units of λN (the "2.44 λN").
AIRY_DIAMETER_FACTOR = 2.0 * J1_FIRST_ZERO / math.pi
#: Fraction of the Airy pattern's energy inside its first dark ring, 1 − J0(v₁)² (Born & Wolf 8.5.2).
AIRY_ENERGY_IN_FIRST_ZERO = 0.8378
#: Rayleigh (1891): the sharpest pinhole has diameter ≈ 1.9·√(f·λ).
RAYLEIGH_PINHOLE_FACTOR = 1.9


def airy_first_zero_radius(wavelength_m, f_number):
    """Radius (m, on the sensor) of the Airy pattern's first dark ring: 1.22·λ·N.
    wavelength_m > 0, f_number > 0 (working f-number)."""
    return 0.5 * AIRY_DIAMETER_FACTOR * np.asarray(wavelength_m) * np.asarray(f_number)


def airy_diameter(wavelength_m, f_number):
    """Diameter (m) of the Airy disk to its first zero: 2.44·λ·N."""
    return AIRY_DIAMETER_FACTOR * np.asarray(wavelength_m) * np.asarray(f_number)


def airy_fwhm(wavelength_m, f_number):
    """Full width at half maximum (m) of the Airy pattern's irradiance: 1.029·λ·N
    (v = 1.6163 at half the peak of (2J1(v)/v)²)."""
    return 2.0 * 1.616339948310703 / math.pi * np.asarray(wavelength_m) * np.asarray(f_number)


def airy_irradiance(r_m, wavelength_m, f_number):
    """Airy pattern (2·J1(v)/v)², v = π·r/(λN), normalised to 1 at r = 0; r_m ≥ 0 (m)."""
    from scipy.special import j1

    v = np.pi * np.asarray(r_m, np.float64) / (np.asarray(wavelength_m) * np.asarray(f_number))
    v = np.where(v == 0.0, 1e-300, v)
    out = (2.0 * j1(v) / v) ** 2
    return np.where(np.asarray(r_m) == 0.0, 1.0, out)


def cutoff_frequency(wavelength_m, f_number):
    """Incoherent cut-off frequency (cycles/m on the sensor) of a circular pupil: 1/(λN)."""
    return 1.0 / (np.asarray(wavelength_m) * np.asarray(f_number))


def circular_mtf(frequency_per_m, wavelength_m, f_number):
    """Diffraction-limited MTF of a circular pupil (Goodman 6.3):
    (2/π)(φ − cos φ sin φ), φ = acos(ν/ν_c), ν_c = 1/(λN); 0 beyond the cut-off."""
    nu = np.abs(np.asarray(frequency_per_m, np.float64)) / cutoff_frequency(wavelength_m, f_number)
    nu = np.clip(nu, 0.0, 1.0)
    phi = np.arccos(nu)
    return (2.0 / np.pi) * (phi - np.cos(phi) * np.sin(phi))


def combined_blur(geometric_m, diffraction_m):
    """Total blur diameter (m) of a geometric blur and a diffraction blur added in quadrature,
    √(c² + d²) (Smith §10; the rule DOF calculators use)."""
    return np.hypot(geometric_m, diffraction_m)


def diffraction_limited_f_number(coc_m, wavelength_m):
    """The f-number at which the Airy diameter 2.44·λ·N equals the circle of confusion c:
    beyond it diffraction, not defocus or the pixel, sets the blur. c, λ in metres."""
    return np.asarray(coc_m) / (AIRY_DIAMETER_FACTOR * np.asarray(wavelength_m))


def rayleigh_pinhole_diameter(focal_length_m, wavelength_m):
    """Rayleigh's optimum pinhole diameter (m), 1.9·√(f·λ), f the pinhole-to-sensor distance."""
    return RAYLEIGH_PINHOLE_FACTOR * np.sqrt(np.asarray(focal_length_m) * np.asarray(wavelength_m))


def pinhole_geometric_blur(diameter_m, sensor_distance_m, object_distance_m):
    """Diameter (m, on the sensor) of a finite pinhole's geometric blur disk of a point at
    depth z: d·(1 + z′/z) (similar triangles through the opening); z = inf gives d."""
    z = np.asarray(object_distance_m, np.float64)
    return np.asarray(diameter_m) * (1.0 + np.asarray(sensor_distance_m) / z)
