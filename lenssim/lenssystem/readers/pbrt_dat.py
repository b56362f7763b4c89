"""pbrt-v4 lens files (``.dat``, the ``realistic`` camera's ``lensfile``): one surface per line,
object side first,

    radius  thickness  index  aperture-diameter          (millimetres)

with ``#`` starting a comment. A radius of 0 is the aperture stop (a flat surface in air; its
diameter is the stop's largest opening). An index of 0 or 1 is air; any other index (> 1) is a
model glass of that n_d **without dispersion** (V_d = inf): pbrt's lens files carry one index per
glass, so a pbrt lens shows no chromatic aberration, in pbrt and in lenssim alike. Use the TOML
or Zemax format, which name real glasses, for colour. The semi-diameter is half the aperture
diameter. The leading comment lines, up to the first empty one (``#`` alone), become the
citation.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

from lenssim.base.errors import ConfigError, RangeError
from lenssim.lenssystem.media import AIR, model_glass
from lenssim.lenssystem.prescription import Prescription, Surface
from lenssim.lenssystem.readers._text import read_lens_text

COLUMNS = "radius thickness index aperture-diameter"


def read_pbrt_lens(path: str | os.PathLike, source: str | None = None) -> Prescription:
    """The prescription in the pbrt-v4 lens file ``path`` (``source``: the file as the user
    named it, for messages). Not yet validated (:func:`..validate.validate`)."""
    source = str(path) if source is None else source
    text = read_lens_text(path, source)
    surfaces, comments, heading = [], [], True
    for number, line in enumerate(text.splitlines(), start=1):
        data, hash_, comment = line.partition("#")
        if not data.strip():
            if hash_ and not comment.strip():
                heading = False  # an empty comment line ends the citation
            elif comment.strip() and heading:
                comments.append(comment.strip())
            continue
        heading = False
        where = f"line {number}"
        tokens = data.split()
        if len(tokens) != 4:
            raise ConfigError(source, where, f"expected 4 numbers ({COLUMNS}), got {len(tokens)}")
        values = []
        for name, token in zip(COLUMNS.split(), tokens, strict=True):
            try:
                value = float(token)
            except ValueError:
                raise ConfigError(source, where, f"{name}: {token!r} is not a number ({COLUMNS})") from None
            if not math.isfinite(value):
                raise RangeError(source, where, f"{name}: {token!r} is not a finite number")
            values.append(value)
        radius, thickness, index, diameter = values
        if index in (0.0, 1.0):
            medium = AIR
        elif index > 1.0:
            medium = model_glass(index)
        else:
            raise RangeError(source, where, f"index: {index:g} (0 or 1 for air, > 1 for a glass)")
        if radius == 0 and medium is not AIR:
            raise RangeError(
                source,
                where,
                f"index: {index:g} after the aperture stop (radius 0 is the stop, which is in air: index 0 or 1)",
            )
        if not diameter > 0:
            raise RangeError(source, where, f"aperture-diameter: {diameter:g} (must be > 0 mm)")
        surfaces.append(
            Surface(
                radius_mm=radius,
                thickness_mm=thickness,
                medium=medium,
                semi_diameter_mm=diameter / 2.0,
                is_stop=radius == 0,
                where=where,
            )
        )
    return Prescription(name=Path(path).stem, surfaces=tuple(surfaces), source=source, citation="; ".join(comments))
