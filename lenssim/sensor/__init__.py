"""The CCD/CMOS sensor: rendered radiance → the raw digital numbers a real camera writes.

Modules, one concept each, in the order the signal flows (each stage switchable, see config):

- :mod:`~lenssim.sensor.radiometry`  camera equation E = L·π/(4N²(1+|m|)²), photons per pixel
- :mod:`~lenssim.sensor.qe`          QE and colour-filter curves, band integrals, specfilm responses
- :mod:`~lenssim.sensor.noise`       charge: shot noise, dark current, PRNU, DSNU, full well, blooming
- :mod:`~lenssim.sensor.readout`     read noise, gain K, black level, row/column FPN, ADC
- :mod:`~lenssim.sensor.cfa`         Bayer patterns; :mod:`~lenssim.sensor.demosaic` for the preview
- :mod:`~lenssim.sensor.config`      sensor files / ``[sensor]`` tables → :class:`SensorConfig` (SI)
- :mod:`~lenssim.sensor.response`    the (K, C) response to the rendered channels (radiometry, QE, CFA)
- :mod:`~lenssim.sensor.stages`      one object per effect, registered by name, in physical order
- :mod:`~lenssim.sensor.pipeline`    :func:`simulate` (radiance, cfg, optics, T, seed) → :class:`SensorFrame`
- :mod:`~lenssim.sensor.preview`     demosaiced, colour-corrected sRGB preview
- :mod:`~lenssim.sensor.io`          raw PNG/TIFF (value = DN), EXR electrons, preview PNG, DNG, .json truth
- :mod:`~lenssim.sensor.ptc`, :mod:`~lenssim.sensor.emva`  EMVA 1288 photon-transfer data and analysis

Importing this package imports neither drjit nor mitsuba.
"""
