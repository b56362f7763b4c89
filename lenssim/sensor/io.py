"""A sensor frame's file set: raw PNG and TIFF (value = DN), the electrons EXR, the sRGB preview,
optionally a DNG, and the JSON with the sensor parameters and frame statistics. The formats are
:mod:`lenssim.formats`; the set is renamed into place together (:func:`lenssim.base.atomic.file_set`)."""

from __future__ import annotations

from pathlib import Path

from lenssim.base.atomic import file_set, write_text
from lenssim.base.exr import write_electrons_exr
from lenssim.base.png import write_png
from lenssim.base.raw import write_raw_png, write_raw_tiff
from lenssim.sensor.dng import write_dng


def write_frame(
    out_stem,
    frame,
    cfg,
    *,
    png: bool = True,
    tiff: bool = True,
    exr: bool = True,
    preview: bool = True,
    dng: bool = False,
    truth_extra: dict | None = None,
) -> dict:
    """Write one :class:`~lenssim.sensor.pipeline.SensorFrame` as ``<stem>_raw.png``, ``<stem>_raw.tiff``,
    ``<stem>_electrons.exr``, ``<stem>_preview.png``, optionally ``<stem>.dng``, and ``<stem>.json``
    (the sensor parameters and the frame statistics, incl. clipped-pixel counts). Returns the truth.

    The files are one set (:func:`lenssim.base.atomic.file_set`): renamed into place together when
    all are written, the JSON last; after a failure none of them is there under its final name."""

    with file_set():
        return _write_frame_files(Path(out_stem), frame, cfg, png, tiff, exr, preview, dng, truth_extra)


def _write_frame_files(stem: Path, frame, cfg, png, tiff, exr, preview, dng, truth_extra) -> dict:
    import json

    files = {}
    deep = frame.dn.dtype.kind in "ui" and frame.dn.dtype.itemsize > 2
    if png and frame.dn.dtype.kind in "ui" and not deep:
        files["raw_png"] = stem.name + "_raw.png"
        write_raw_png(stem.parent / files["raw_png"], frame.dn)
    if tiff and frame.dn.dtype.kind in "ui":
        files["raw_tiff"] = stem.name + "_raw.tiff"
        write_raw_tiff(stem.parent / files["raw_tiff"], frame.dn)
    if exr:
        files["electrons_exr"] = stem.name + "_electrons.exr"
        write_electrons_exr(stem.parent / files["electrons_exr"], frame.electrons)
    if preview and frame.preview is not None:
        files["preview_png"] = stem.name + "_preview.png"
        write_png(stem.parent / files["preview_png"], frame.preview)
    if dng and frame.dn.ndim == 2 and not deep:
        files["dng"] = stem.name + ".dng"
        write_dng(
            stem.parent / files["dng"],
            frame.dn,
            cfg,
            exposure_s=frame.stats.get("exposure_s"),
            f_number=frame.stats.get("f_number"),
        )
    truth = {
        "sensor": cfg.to_truth(),
        "frame": frame.stats,
        "files": files,
        "raw_encoding": "value = DN (no scaling); CFA pattern at pixel (0,0) as sensor.cfa",
    }
    if truth_extra:
        truth.update(truth_extra)
    write_text(stem.parent / (stem.name + ".json"), json.dumps(truth, indent=1))
    return truth
