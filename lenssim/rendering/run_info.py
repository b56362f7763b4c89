"""How a frame was rendered: the :class:`RunInfo` the renderer reports and the truth's ``render``
entry is made of (:func:`lenssim.frame.truth.build_truth`)."""

from __future__ import annotations

import dataclasses


@dataclasses.dataclass(frozen=True)
class RunInfo:
    """How the frame was rendered (the truth's ``render`` entry).

    variant: the Mitsuba variant; spp: samples per output pixel; seed: the sampler seed
    (0 .. 2³¹−1); sampler: the resolved sampler kind; samples_per_pixel_taken: what the sampler
    reported; n_channels: channels of the radiance image (names: :data:`lenssim.frame.truth.CHANNEL_NAMES`);
    wall_time_s: seconds, or None to leave it out (a batch keeps it in its manifest);
    timings_s: stage key → seconds (:mod:`lenssim.base.timings`), or None to leave it out (likewise);
    stages: the names of the frame stages that made the image, in order (None: left out);
    engine_log: the lines Mitsuba and Dr.Jit logged for the frame (:mod:`lenssim.rendering.engine_log`;
    None: left out, as in a batch, whose manifest keeps them).
    """

    variant: str
    spp: int
    seed: int
    sampler: str
    samples_per_pixel_taken: int
    n_channels: int
    mitsuba_version: str
    drjit_version: str
    wall_time_s: float | None = None
    timings_s: dict | None = None
    stages: tuple | None = None
    engine_log: tuple | None = None
