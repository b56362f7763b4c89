"""The sensor as an ordered list of steps (its "stages", the sensor file's ``[stages]`` toggles): one
small object per physical effect, registered by name. A :class:`SensorStep` is a step inside the
one ``sensor`` frame stage (:mod:`lenssim.sensor.frame_stage`), not a frame stage (:class:`lenssim.base.stage.Stage`).

:func:`lenssim.sensor.pipeline.simulate` runs :data:`DEFAULT_ORDER` (or any list of registered names)
in order: each enabled stage's :meth:`SensorStep.apply` changes the frame's :class:`SensorState`; a stage
switched off (its ``[stages]`` toggle false, or nothing to do) runs :meth:`SensorStep.skip` instead, which
records what the frame holds without it. The order is the fixed physical order of a detector, grouped
as in Pyxel's detection pipeline (:data:`GROUPS`):

=============== ==================== ============ ==================================================
stage           group                toggle       effect (module)
=============== ==================== ============ ==================================================
radiometry      photon_collection    radiometry   étendue·time π/(4N²(1+|m|)²)·A·FF·T (radiometry);
                                                  off: the input is photons per pixel per channel
cfa             photon_collection    cfa          each pixel of a Bayer sensor sees one colour (cfa)
qe              charge_generation    qe           QE × filter per rendered band (qe); off: ideal
photoelectrons  charge_generation    —            mean photo-electrons: the three above applied in
                                                  one pass (one float32 matrix per CFA site)
prnu            charge_generation    prnu         photo-response non-uniformity, × (1 + p) (noise)
dark_current    charge_generation    dark_current + I_dark(T)·t (noise)
shot_noise      charge_generation    shot_noise   Poisson counts (noise; temporal stream TAG_SHOT)
full_well       charge_collection    full_well    clip at the full well, blooming (noise)
read_noise      charge_measurement   read_noise   + N(0, σ_read²) e⁻ (readout; stream TAG_READ)
dsnu            charge_measurement   dsnu         + fixed offset pattern, e⁻ (noise)
gain            charge_measurement   —            y = K·signal + black level, DN (readout)
row_col_noise   readout_electronics  row_col_noise + fixed row/column pattern, DN (readout)
adc             readout_electronics  —            clip to 0..2^bits − 1, round unless
                                                  ``[stages] quantisation = false`` (readout)
preview         data_processing      —            demosaic + colour + sRGB (preview), when asked for
=============== ==================== ============ ==================================================

Protocol (:class:`SensorStep`): ``name``, ``group``, ``toggle`` (the ``[stages]`` key or None), ``needs`` /
``makes`` (the :class:`SensorState` fields it reads / writes), ``enabled(state)``, ``apply(state, rng)``,
``skip(state)``. Arrays go in and out through the state: ``radiance`` (H, W, C) float32 input;
``energy_per_unit`` and ``response`` (the linear optical model); ``electrons`` (H, W[, K]) float32 e⁻,
the collected charge that becomes :attr:`SensorFrame.electrons`; ``signal_e`` the readout node (a copy
of the electrons that read noise and DSNU add to); ``analog_dn`` y in DN; ``dn`` the ADC codes;
``preview``. Each stage writes its own part of the truth into ``state.stats``.

Random numbers are never global: each stage gets the frame's :class:`FrameRandom` and draws from its
own stream — temporal noise from (seed, frame_index, stream tag, row block), fixed patterns from
(sensor seed, H, W, tag) — so inserting, removing or switching a stage leaves every other stage's
numbers unchanged. A new stage is a :class:`SensorStep` subclass put in :data:`REGISTRY` (:func:`register_step`)
and named in the list given to ``simulate(..., stages=[...])``; :func:`resolve` checks the list.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
from typing import TYPE_CHECKING

import numpy as np

from lenssim.base.errors import UserError
from lenssim.sensor import cfa as cfa_mod
from lenssim.sensor import noise, readout
from lenssim.sensor.blocks import for_row_blocks
from lenssim.sensor.preview import make_preview
from lenssim.sensor.radiometry import geometric_factor
from lenssim.sensor.response import photon_input_energy_j, response_for

if TYPE_CHECKING:
    from lenssim.sensor.config import SensorConfig

#: The detector's processing groups in physical order (after Pyxel's pipeline); a stage list must
#: visit them in this order.
GROUPS = (
    "photon_collection",
    "charge_generation",
    "charge_collection",
    "charge_measurement",
    "readout_electronics",
    "data_processing",
)


@dataclasses.dataclass(frozen=True)
class FrameRandom:
    """The random streams of one frame, handed to every stage.

    seed, frame_index  select the temporal noise (shot, read noise): :meth:`temporal`.
    sensor_seed        the sensor instance (``cfg.seed``): its fixed patterns, :meth:`pattern`.
    """

    seed: int
    frame_index: int
    sensor_seed: int

    def temporal(self, stream: int, block: int = 0) -> np.random.Generator:
        """The Generator of one row block of this frame's temporal stream ``stream`` (a tag)."""
        return noise.temporal_rng(self.seed, self.frame_index, stream, block)

    def pattern(self, kind: str, shape: tuple, a: float, b: float = 0.0) -> np.ndarray | None:
        """The sensor's read-only fixed pattern ``kind`` ("prnu" gain, "dsnu" e⁻, "rowcol" DN) for an
        image of ``shape`` (H, W); None for a zero row/column pattern."""
        return _pattern(kind, self.sensor_seed, tuple(shape), a, b)


@functools.lru_cache(maxsize=8)
def _pattern(kind: str, seed: int, shape: tuple, a: float, b: float = 0.0):
    p: np.ndarray | None
    if kind == "prnu":
        p = noise.prnu_gain(seed, shape, a)
    elif kind == "dsnu":
        p = noise.dsnu_offset(seed, shape, a)
    else:
        p = readout.row_column_pattern(seed, shape, a, b)
    if p is not None:
        p.setflags(write=False)
    return p


@dataclasses.dataclass
class SensorState:
    """One frame on its way through the stages (see the module docstring for the fields)."""

    cfg: SensorConfig
    optics: object  # lenssim.sensor.pipeline.Optics
    exposure_s: float
    radiance: np.ndarray  # (H, W, C) float32, ≥ 0, finite; stages must not write it
    want_preview: bool = True
    energy_per_unit: float | np.ndarray | None = None  # J (or m²·sr·s) per input unit: scalar or (1, C)
    response: np.ndarray | None = None  # (K, C) e⁻ per J (dimensionless if spectral)
    cfa_block: np.ndarray | None = None  # 2×2 colour indices when each site sees one colour
    electrons: np.ndarray | None = None
    signal_e: np.ndarray | None = None
    analog_dn: np.ndarray | None = None
    dn: np.ndarray | None = None
    preview: np.ndarray | None = None
    stats: dict = dataclasses.field(default_factory=dict)

    @property
    def shape(self) -> tuple[int, int]:
        return self.radiance.shape[:2]

    def readout_signal(self) -> np.ndarray:
        """The readout node's signal (e⁻) that readout stages add to: on first use a copy of the
        collected electrons, which stay untouched as the frame's ``electrons``."""
        if self.signal_e is None:
            assert self.electrons is not None  # readout stages need "electrons": resolve() checked it
            self.signal_e = self.electrons.copy()
        return self.signal_e


def _per_pixel(pattern: np.ndarray, like: np.ndarray) -> np.ndarray:
    """An (H, W) pattern broadcast over the colours of an (H, W, K) array."""
    return pattern if like.ndim == 2 else pattern[..., None]


def _in_place(op, a: np.ndarray, b) -> None:
    """``a = op(a, b)`` in place, in row bands on the sensor's thread pool; ``b`` a scalar or an array
    with ``a``'s rows (the same bytes as one whole-array operation)."""
    rowwise = isinstance(b, np.ndarray) and b.ndim == a.ndim and b.shape[0] == a.shape[0]
    for_row_blocks(a.shape[0], lambda _, r: op(a[r], b[r] if rowwise else b, out=a[r]), a.size)


class SensorStep:
    """One sensor effect. Subclasses set the class attributes and override :meth:`apply`."""

    name: str = ""
    group: str = ""
    toggle: str | None = None  # the sensor file's [stages] key that switches it; None: always on
    needs: tuple[str, ...] = ()  # SensorState fields that an earlier stage must have made
    makes: tuple[str, ...] = ()  # fields it makes (in apply and skip)

    def enabled(self, state: SensorState) -> bool:
        """Whether it acts on this frame (default: its toggle, true unless the sensor file says false)."""
        return self.toggle is None or state.cfg.stage(self.toggle)

    def apply(self, state: SensorState, rng: FrameRandom) -> None:
        raise NotImplementedError

    def skip(self, state: SensorState) -> None:
        """What the frame holds when the stage is off (default: nothing changes)."""

    def __repr__(self) -> str:
        return f"<sensor stage {self.name}>"


#: Registered stages by name.
REGISTRY: dict[str, SensorStep] = {}


def register_step(cls: type[SensorStep]) -> type[SensorStep]:
    """Class decorator: put one instance of ``cls`` in :data:`REGISTRY` under ``cls.name``."""
    if not cls.name or cls.group not in GROUPS:
        raise ValueError(f"stage {cls.__name__}: needs a name and a group in {GROUPS}")
    REGISTRY[cls.name] = cls()
    return cls


# --- photon collection and charge generation ------------------------------------------------------


@register_step
class Radiometry(SensorStep):
    """Camera equation: J per pixel per unit radiance, π/(4N²(1+|m|)²)·A·FF·T (m²·sr·s). Off: the
    input is photons per pixel per channel, each carrying hc/λ."""

    name, group, toggle, makes = "radiometry", "photon_collection", "radiometry", ("energy_per_unit",)

    def apply(self, state, rng):
        cfg, o = state.cfg, state.optics
        state.energy_per_unit = geometric_factor(
            o.f_number, o.magnification, cfg.pixel_area_m2, cfg.fill_factor, state.exposure_s
        )

    def skip(self, state):
        state.energy_per_unit = photon_input_energy_j(state.optics, state.radiance.shape[2])


@register_step
class ColourFilterArray(SensorStep):
    """A Bayer sensor's pixels each see one colour (its 2×2 pattern). Off, or monochrome: every
    pixel sees every colour of the response (a 3-chip camera when colour)."""

    name, group, toggle = "cfa", "photon_collection", "cfa"

    def enabled(self, state):
        return state.cfg.is_colour and super().enabled(state)

    def apply(self, state, rng):
        state.cfa_block = cfa_mod.pattern_block(state.cfg.cfa)


@register_step
class QuantumEfficiency(SensorStep):
    """QE(λ) × filter T_k(λ) integrated over each rendered band → (K, C) e⁻ per J. Off: the ideal
    detector (QE = 1, ideal filters)."""

    name, group, toggle, makes = "qe", "charge_generation", "qe", ("response",)

    def apply(self, state, rng):
        state.response = response_for(state.cfg, state.optics, state.radiance.shape[2], qe=True)

    def skip(self, state):
        state.response = response_for(state.cfg, state.optics, state.radiance.shape[2], qe=False)


@register_step
class Photoelectrons(SensorStep):
    """Mean photo-electrons per pixel: the response scaled by the energy per input unit, as float32,
    applied to the radiance — one row per CFA site, or all K colours. Stats: mean_photoelectrons_e."""

    name, group = "photoelectrons", "charge_generation"
    needs, makes = ("energy_per_unit", "response"), ("electrons",)

    def apply(self, state, rng):
        radiance = state.radiance
        h, w, c = radiance.shape
        mg = (state.response * state.energy_per_unit).astype(np.float32)
        if state.cfa_block is not None or mg.shape[0] == 1:
            e = np.empty((h, w), np.float32)
            for_row_blocks(h, lambda _, rows: self._band(radiance[rows], mg, state.cfa_block, e[rows]), e.size)
        else:
            e = (radiance.reshape(-1, c) @ mg.T).reshape(h, w, mg.shape[0])
        if not e.flags.writeable:
            e = e.copy()
        state.electrons = e
        state.stats["mean_photoelectrons_e"] = float(e.mean(dtype=np.float64))

    @staticmethod
    def _band(radiance, mg, block, out):
        """One band (starting on an even row) of the mean photo-electrons: Σ_j L_j·mg[k, j] in float32,
        the channels added in order, k the band pixel's CFA colour (or the one colour)."""
        c = radiance.shape[2]
        sites = [(dy, dx, block[dy, dx]) for dy in (0, 1) for dx in (0, 1)] if block is not None else [(0, 0, 0)]
        step = 2 if block is not None else 1
        for dy, dx, k in sites:
            sub, acc, row = radiance[dy::step, dx::step], out[dy::step, dx::step], mg[k]
            np.multiply(sub[..., 0], row[0], out=acc)
            for j in range(1, c):
                acc += sub[..., j] * row[j]


@register_step
class PRNU(SensorStep):
    """Photo-response non-uniformity: electrons × (1 + p), p the sensor's fixed pattern (std = PRNU)."""

    name, group, toggle, needs, makes = "prnu", "charge_generation", "prnu", ("electrons",), ("electrons",)

    def enabled(self, state):
        return super().enabled(state) and state.cfg.prnu > 0

    def apply(self, state, rng):
        g = rng.pattern("prnu", state.shape, state.cfg.prnu)
        _in_place(np.multiply, state.electrons, _per_pixel(g, state.electrons))


@register_step
class DarkCurrent(SensorStep):
    """Dark signal I_dark(T)·t e⁻ added to every pixel (its shot noise comes with the shot-noise
    stage). Stats: dark_signal_e (0 when off)."""

    name, group, toggle, needs, makes = (
        "dark_current",
        "charge_generation",
        "dark_current",
        ("electrons",),
        ("electrons",),
    )

    def apply(self, state, rng):
        dark_e = state.cfg.dark_current_at_temp() * state.exposure_s
        if dark_e:
            _in_place(np.add, state.electrons, np.float32(dark_e))
        state.stats["dark_signal_e"] = float(dark_e)

    def skip(self, state):
        state.stats["dark_signal_e"] = 0.0


@register_step
class ShotNoise(SensorStep):
    """Photon and dark-current shot noise: Poisson counts of the mean electrons (stream TAG_SHOT)."""

    name, group, toggle, needs, makes = "shot_noise", "charge_generation", "shot_noise", ("electrons",), ("electrons",)

    def apply(self, state, rng):
        state.electrons = noise.shot_noise(state.electrons, rng.seed, rng.frame_index, out=state.electrons)


@register_step
class FullWell(SensorStep):
    """Clip at the full-well capacity (with blooming along columns if configured). Stats:
    clipped_full_well_px and its fraction of all pixels (0 when off)."""

    name, group, toggle, needs, makes = "full_well", "charge_collection", "full_well", ("electrons",), ("electrons",)

    def apply(self, state, rng):
        state.electrons, n = noise.full_well(state.electrons, state.cfg.full_well_e, state.cfg.blooming, inplace=True)
        self._stats(state, n)

    def skip(self, state):
        self._stats(state, 0)

    @staticmethod
    def _stats(state, n):
        state.stats["clipped_full_well_px"] = n
        state.stats["clipped_full_well_fraction"] = n / int(state.electrons.size)


# --- charge measurement and readout -----------------------------------------------------------------


@register_step
class ReadNoise(SensorStep):
    """Temporal read noise N(0, σ_read²) e⁻ at the readout node (stream TAG_READ)."""

    name, group, toggle, needs, makes = "read_noise", "charge_measurement", "read_noise", ("electrons",), ("signal_e",)

    def enabled(self, state):
        return super().enabled(state) and state.cfg.read_noise_e > 0

    def apply(self, state, rng):
        if state.signal_e is None:  # the readout node: the electrons plus this noise, in one pass
            source, state.signal_e = state.electrons, np.empty_like(state.electrons)
        else:
            source = state.signal_e
        noise.add_gaussian(state.signal_e, source, state.cfg.read_noise_e, rng.seed, rng.frame_index, noise.TAG_READ)


@register_step
class DSNU(SensorStep):
    """Dark-signal non-uniformity: the sensor's fixed offset pattern (e⁻) at the readout node."""

    name, group, toggle, needs, makes = "dsnu", "charge_measurement", "dsnu", ("electrons",), ("signal_e",)

    def enabled(self, state):
        return super().enabled(state) and state.cfg.dsnu_e > 0

    def apply(self, state, rng):
        sig = state.readout_signal()
        _in_place(np.add, sig, _per_pixel(rng.pattern("dsnu", state.shape, state.cfg.dsnu_e), sig))


@register_step
class Gain(SensorStep):
    """Conversion gain and offset: y = K·signal + black level (DN, analog, float32)."""

    name, group, needs, makes = "gain", "charge_measurement", ("electrons",), ("analog_dn",)

    def apply(self, state, rng):
        own = state.signal_e  # the readout node's copy can become y; the electrons stay as they are
        sig = own if own is not None else state.electrons
        state.analog_dn = readout.to_dn(
            sig,
            state.cfg.gain_dn_per_e,
            state.cfg.black_level_dn,
            out=own if own is not None and own.dtype == np.float32 else None,
        )
        state.signal_e = None


@register_step
class RowColumnNoise(SensorStep):
    """Fixed row + column offset pattern (DN) of the readout electronics."""

    name, group, toggle, needs, makes = (
        "row_col_noise",
        "readout_electronics",
        "row_col_noise",
        ("analog_dn",),
        ("analog_dn",),
    )

    def apply(self, state, rng):
        pat = rng.pattern("rowcol", state.shape, state.cfg.row_noise_dn, state.cfg.col_noise_dn)
        if pat is not None:
            _in_place(np.add, state.analog_dn, _per_pixel(pat, state.analog_dn))


@register_step
class ADC(SensorStep):
    """Analog-to-digital conversion: clip to 0..2^bits − 1 and round to codes (uint16/uint32); with
    ``[stages] quantisation = false`` the clipped analog value stays (float32). Stats: the pixels
    clipped at the top code and at 0, and their fractions."""

    name, group, needs, makes = "adc", "readout_electronics", ("analog_dn",), ("dn",)

    def apply(self, state, rng):
        cfg, y = state.cfg, state.analog_dn
        state.analog_dn = None
        if cfg.bit_depth > 24:
            y = y.astype(np.float64)
        state.dn, n_high, n_low = readout.quantise(y, cfg.bit_depth, cfg.stage("quantisation"))
        npx = int(state.dn.size)
        state.stats.update(
            clipped_adc_high_px=n_high,
            clipped_adc_low_px=n_low,
            clipped_adc_high_fraction=n_high / npx,
            clipped_adc_low_fraction=n_low / npx,
        )


@register_step
class Preview(SensorStep):
    """The sRGB preview (demosaic, colour correction), when the caller asks for one."""

    name, group, needs, makes = "preview", "data_processing", ("dn",), ("preview",)

    def enabled(self, state):
        return state.want_preview

    def apply(self, state, rng):
        state.preview = make_preview(state.dn, state.cfg, state.optics, state.radiance.shape[2])


#: The built-in stages in physical order: what ``simulate`` runs by default.
DEFAULT_ORDER = (
    "radiometry",
    "cfa",
    "qe",
    "photoelectrons",
    "prnu",
    "dark_current",
    "shot_noise",
    "full_well",
    "read_noise",
    "dsnu",
    "gain",
    "row_col_noise",
    "adc",
    "preview",
)


def resolve(names=DEFAULT_ORDER, require: tuple[str, ...] = ("electrons", "dn")) -> list[SensorStep]:
    """The stages named (registered names or :class:`SensorStep` instances), checked: known names, each
    once, groups in :data:`GROUPS` order, each stage's ``needs`` made by an earlier one, and the
    ``require`` fields made at all. Errors are :class:`UserError` naming the stage."""
    stages, seen, made, last = [], set(), {"radiance"}, 0
    for item in names:
        st = item if isinstance(item, SensorStep) else REGISTRY.get(item)
        if st is None:
            near = difflib.get_close_matches(str(item), list(REGISTRY), n=1)
            hint = f"; did you mean {near[0]!r}?" if near else f"; registered: {', '.join(REGISTRY)}"
            raise UserError(f"sensor stage {item!r} is not registered{hint}")
        if st.name in seen:
            raise UserError(f"sensor stage {st.name!r} is listed twice")
        rank = GROUPS.index(st.group)
        if rank < last:
            raise UserError(
                f"sensor stage {st.name!r} ({st.group}) cannot come after a {GROUPS[last]} stage "
                f"(order: {', '.join(GROUPS)})"
            )
        missing = [f for f in st.needs if f not in made]
        if missing:
            raise UserError(f"sensor stage {st.name!r} needs {', '.join(missing)}, which no earlier stage makes")
        stages.append(st)
        seen.add(st.name)
        made.update(st.makes)
        last = rank
    for field in require:
        if field not in made:
            raise UserError(
                f"the sensor stages make no {field} (built-in: photoelectrons makes electrons, adc makes dn)"
            )
    return stages


def run(stages: list[SensorStep], state: SensorState, rng: FrameRandom) -> SensorState:
    """Run ``stages`` (from :func:`resolve`) in order on ``state``: apply if enabled, else skip."""
    for st in stages:
        if st.enabled(state):
            st.apply(state, rng)
        else:
            st.skip(state)
    return state
