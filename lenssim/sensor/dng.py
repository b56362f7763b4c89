"""A minimal DNG 1.4 of a raw frame (CFA mosaic or LinearRaw monochrome) through tifffile, with
black / white level, CFA pattern and a colour matrix, so raw developers (LibRaw, dcraw, RawTherapee,
darktable) open it."""

from __future__ import annotations

import numpy as np

from lenssim.base.atomic import atomic_path
from lenssim.base.errors import UserError
from lenssim.base.raw import check_dn
from lenssim.sensor.cfa import pattern_block
from lenssim.sensor.pipeline import Optics, response_for


def write_dng(
    path,
    dn: np.ndarray,
    cfg,
    colour_matrix: np.ndarray | None = None,
    exposure_s: float | None = None,
    f_number: float | None = None,
) -> None:
    """Minimal DNG 1.4 of a raw frame (CFA mosaic or monochrome), readable by dcraw-based developers.

    ``colour_matrix``: 3×3 XYZ(D65) → camera (DNG ColorMatrix1); default: the inverse of sRGB→XYZ
    times the sensor's own response, or the identity-like sRGB one when not given.
    """
    import tifffile

    dn = check_dn(dn, 16).astype(np.uint16)
    if dn.ndim != 2:
        raise UserError("DNG output needs a single-channel raw frame (turn the cfa stage on)")
    h, w = dn.shape
    srat = lambda v: [(int(round(x * 10000)), 10000) for x in np.ravel(v)]  # noqa: E731
    tags = [
        (50706, "B", 4, (1, 4, 0, 0), True),  # DNGVersion
        (50707, "B", 4, (1, 1, 0, 0), True),  # DNGBackwardVersion
        (50708, "s", 0, f"lenssim {cfg.name}", True),  # UniqueCameraModel
        (50714, "H", 1, (int(round(cfg.black_level_dn)),), True),  # BlackLevel
        (50717, "I", 1, (int(cfg.dn_max),), True),  # WhiteLevel
    ]
    if exposure_s:
        tags.append((33434, "2I", 1, (max(1, int(round(exposure_s * 1e6))), 1000000), True))  # ExposureTime
    if f_number:
        tags.append((33437, "2I", 1, (int(round(f_number * 100)), 100), True))  # FNumber
    if cfg.is_colour:
        if colour_matrix is None:
            # sRGB(D65) linear → XYZ, IEC 61966-2-1; camera ≈ response·(XYZ→sRGB)
            srgb_to_xyz = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]])

            m = response_for(cfg, Optics(1.0), 3)
            m = m / m.sum(axis=1).max()
            colour_matrix = m @ np.linalg.inv(srgb_to_xyz)
            colour_matrix = colour_matrix / colour_matrix[1].sum()
        tags += [
            (33421, "H", 2, (2, 2), True),  # CFARepeatPatternDim
            (33422, "B", 4, tuple(int(x) for x in pattern_block(cfg.cfa).ravel()), True),  # CFAPattern
            (50710, "B", 3, (0, 1, 2), True),  # CFAPlaneColor
            (50711, "H", 1, (1,), True),  # CFALayout: rectangular
            (50721, "2i", 9, [v for r in srat(colour_matrix) for v in r], True),  # ColorMatrix1 (SRATIONAL)
            (50778, "H", 1, (21,), True),  # CalibrationIlluminant1: D65
        ]
        photometric = 32803  # CFA
    else:
        photometric = 1  # written as BlackIsZero, then marked LinearRaw below
    with atomic_path(path) as tmp:
        tifffile.imwrite(
            tmp, dn, photometric=photometric, subfiletype=0, extratags=tags, software="lenssim", metadata=None
        )
        if not cfg.is_colour:
            # The DNG specification allows raw data only as CFA or LinearRaw (34892), and LibRaw
            # refuses a BlackIsZero one; tifffile writes LinearRaw only with 3 samples per pixel,
            # so the one-sample monochrome frame gets its tag rewritten in place.
            # tifffile takes "r+b" (it checks for {None, "r", "r+", "rb", "r+b"}); its annotation lists "r", "r+" only
            with tifffile.TiffFile(tmp, mode="r+b") as tif:  # type: ignore[arg-type]
                page = tif.pages[0]
                assert isinstance(page, tifffile.TiffPage)  # tifffile reads the first page as a TiffPage
                page.tags["PhotometricInterpretation"].overwrite(34892)
    return None
