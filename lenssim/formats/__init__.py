"""Output formats, one module per kind of file: every file lenssim writes goes through here.

- :mod:`~lenssim.formats.atomic`   temporary names, renamed when complete; frame sets; stale temporaries
- :mod:`~lenssim.formats.exr`      OpenEXR float channels and camera header attributes
- :mod:`~lenssim.formats.png`      the PNG encoder (8/16-bit grey or RGB)
- :mod:`~lenssim.formats.srgb`     sRGB encoding of linear images (8-bit previews)
- :mod:`~lenssim.formats.jsonfile` the JSON truth and indexes; the TOML writer
- :mod:`~lenssim.formats.raw`      raw DN frames as PNG / TIFF
- :mod:`~lenssim.formats.dng`      DNG 1.4 raw frames
- :mod:`~lenssim.formats.opencv_yaml` calibration datasets as OpenCV FileStorage YAML
- :mod:`~lenssim.formats.colmap`   calibration datasets as COLMAP text models
- :mod:`~lenssim.formats.kalibr`   hand-held calibration datasets as a Kalibr-like folder (images, IMU CSV, YAML)
"""
