"""Output formats, one module per kind of file: every file lenssim writes goes through here.

- :mod:`~lenssim.base.atomic`   temporary names, renamed when complete; frame sets; stale temporaries
- :mod:`~lenssim.base.exr`      OpenEXR float channels and camera header attributes
- :mod:`~lenssim.base.png`      the PNG encoder (8/16-bit grey or RGB)
- :mod:`~lenssim.base.srgb`     sRGB encoding of linear images (8-bit previews)
- :mod:`~lenssim.base.jsonfile` the JSON truth and indexes; the TOML writer
- :mod:`~lenssim.base.raw`      raw DN frames as PNG / TIFF
- :mod:`~lenssim.sensor.dng`      DNG 1.4 raw frames
- :mod:`~lenssim.formats.opencv_yaml` calibration datasets as OpenCV FileStorage YAML
- :mod:`~lenssim.formats.colmap`   calibration datasets as COLMAP text models
- :mod:`~lenssim.formats.kalibr`   hand-held calibration datasets as a Kalibr-like folder (images, IMU CSV, YAML)
"""
