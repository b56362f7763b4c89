"""The frame stages a frame runs, in order: the built-in ones (:data:`BUILTIN`) and any a caller
registers (a test's, a plugin's). :func:`lenssim.frame.pipeline.render_frame` asks :func:`stages_for`
which of them a scene wants. The stage protocol is :mod:`lenssim.base.stage`; this module sits above
the stages it lists (they import only the protocol)."""

from __future__ import annotations

import contextlib

from lenssim.base.stage import Stage
from lenssim.diffraction.frame_stage import Diffraction
from lenssim.lens.stages import AxialChromatic, LensRays, LensWarp, MechanicalStop
from lenssim.sensor.frame_stage import SensorStage

#: The built-in stages, in the order they run (see :mod:`lenssim.base.stage` for what each does).
BUILTIN = (MechanicalStop, LensRays, Diffraction, LensWarp, AxialChromatic, SensorStage)
_REGISTRY: list = list(BUILTIN)


def _registry() -> list:
    return _REGISTRY


def registered_names() -> list[str]:
    """The registered stage names, in the order their stages are applied."""
    return [cls.name for cls in _registry()]


def register(cls, *, before: str | None = None):
    """Add the stage class ``cls`` to the registry: at the end, or just before the stage named
    ``before``. Its ``name`` must be new. Returns ``cls``."""
    reg = _registry()
    if not (isinstance(cls, type) and issubclass(cls, Stage)) or not cls.name:
        raise ValueError(f"{cls!r}: a stage is a Stage subclass with a name")
    if cls.name in registered_names():
        raise ValueError(f"a stage named {cls.name!r} is registered already")
    if before is None:
        reg.append(cls)
    else:
        names = registered_names()
        if before not in names:
            raise ValueError(f"no stage named {before!r} (registered: {', '.join(names)})")
        reg.insert(names.index(before), cls)
    return cls


def unregister(name: str) -> None:
    """Remove the stage class registered as ``name``."""
    names = registered_names()
    if name not in names:
        raise ValueError(f"no stage named {name!r}")
    del _registry()[names.index(name)]


@contextlib.contextmanager
def registered(cls, *, before: str | None = None):
    """``with registered(MyStage, before="sensor"):`` — registered for the block only."""
    register(cls, before=before)
    try:
        yield cls
    finally:
        unregister(cls.name)


def stages_for(scene, which="all") -> list[Stage]:
    """The stages ``scene`` asks for, in registry order (each class's :meth:`Stage.from_scene`):
    ``which`` = ``"all"`` of them, ``"none"``, or those of a list of registered names (a name not
    registered is a ValueError naming the registered ones)."""
    if which == "none":
        return []
    names = registered_names()
    if which != "all":
        if isinstance(which, str) or not all(isinstance(n, str) for n in which):
            raise ValueError(
                f"stages: 'all', 'none' or a list of stage names (registered: {', '.join(names)}), got {which!r}"
            )
        unknown = [n for n in which if n not in names]
        if unknown:
            raise ValueError(f"stages: no stage named {', '.join(map(repr, unknown))} (registered: {', '.join(names)})")
    out: list[Stage] = []
    for cls in list(_registry()):
        if which != "all" and cls.name not in which:
            continue
        stage = cls.from_scene(scene)
        if stage is not None:
            out.append(stage)
    return out
