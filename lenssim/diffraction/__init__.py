"""Diffraction: finite pinholes, Fraunhofer (Airy and polygon) and pupil-function PSFs, and the
frame stage that convolves the linear image with them (``[lens.diffraction]``).

Conventions (every module of this package): SI units (metres, wavelengths in metres) unless a
name says otherwise (``_px``, ``_nm``); image-plane coordinates in the camera frame (OpenCV: x
right, y down) on the sensor, so a PSF array's axis 0 is y (rows) and axis 1 is x (columns).
The analytic formulas every other module uses live once, in :mod:`lenssim.diffraction.optics`.
"""
