"""Real lens systems: prescriptions (surfaces, glasses), paraxial data, Seidel sums and the
real-ray trace that lenssim's Mitsuba sensor runs for ``camera.model = "lens"``.

Conventions (every module of this package):

- Lengths in millimetres (the unit lens prescriptions are written in); wavelengths in nm.
  Conversion to the camera's metres happens once, in :mod:`lenssim.lenssystem.camera`.
- The lens frame: z along the optical axis, in the direction light travels (object → sensor),
  z = 0 at the first surface's vertex; x, y the camera frame's x, y (OpenCV: x right, y down).
- A surface's radius is signed: > 0 when its centre of curvature lies on the sensor side
  (Zemax / Smith, *Modern Lens Design*), 0 for a flat surface.
"""
