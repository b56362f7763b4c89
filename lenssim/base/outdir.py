"""A command's output folder: created and tried before any work, tidied after a failure.

Every command that writes (render, batch, calib, dof, dolly, sensor ptc/flat) renders inside
``with prepared(folder):``. Before the work starts it

1. creates the folder (and missing parents): ``-o`` under a regular file, on a read-only
   file system or without permission fails here, not after a long render;
2. writes, fsyncs and removes a probe file: a full disk (no byte fits) fails here too;
3. removes stale lenssim temporary files (:func:`lenssim.base.atomic.remove_stale_temps`), e.g.
   those of a render killed in this folder.

Such failures are :class:`~lenssim.base.errors.OutputError` (``<folder>: <the system's reason>``,
exit status 1). When the block fails (bad input found during the work, a write refused), the
folders this call created are removed again if they are still empty, so a failed command
leaves nothing behind.
"""

from __future__ import annotations

import contextlib
import errno
import os
from collections.abc import Iterator
from pathlib import Path

from lenssim.base.atomic import remove_stale_temps, temp_prefix
from lenssim.base.errors import ConfigError, OutputError, UserError, output_error


@contextlib.contextmanager
def prepared(folder: str | os.PathLike) -> Iterator[Path]:
    """Create and probe ``folder``, clean its stale temporary files, yield it (see the module
    notes); on an exception remove the folders created here if they are empty, and re-raise."""
    folder = Path(folder)
    created = preflight(folder)
    try:
        yield folder
    except BaseException:
        remove_empty(created)
        raise


def preflight(folder: str | os.PathLike) -> list[Path]:
    """Steps 1-3 of the module notes without the tidying of :func:`prepared` (for a tool that
    writes its first files right away); returns the folders created. When the probe fails,
    what was created is removed again before the :class:`OutputError` is raised."""
    folder = Path(folder)
    created = create(folder)
    try:
        probe(folder)
    except BaseException:
        remove_empty(created)
        raise
    remove_stale_temps(folder)
    return created


def create(folder: Path) -> list[Path]:
    """Make ``folder`` and its missing parents; returns those made, outermost first."""
    if folder.exists() and not folder.is_dir():
        raise UserError(f"{folder}: exists and is not a folder")
    missing = []
    p = folder
    while not p.exists() and p != p.parent:
        missing.append(p)
        p = p.parent
    made = []
    try:
        if not p.is_dir():  # a regular file (or a link to one) above the folder
            raise NotADirectoryError(errno.ENOTDIR, os.strerror(errno.ENOTDIR))
        for d in reversed(missing):
            try:
                d.mkdir()
            except FileExistsError:
                if not d.is_dir():
                    raise NotADirectoryError(errno.ENOTDIR, os.strerror(errno.ENOTDIR)) from None
                continue  # made by someone else meanwhile: not ours to remove
            made.append(d)
    except OSError as exc:
        remove_empty(made)
        raise output_error(exc, folder) from None
    return made


def probe(folder: Path) -> None:
    """Write, fsync and remove a small file in ``folder``; raises :class:`OutputError`."""
    import tempfile

    try:
        fd, name = tempfile.mkstemp(prefix=temp_prefix() + "probe-", dir=folder)
    except OSError as exc:
        raise output_error(exc, folder) from None
    try:
        try:
            os.write(fd, b"lenssim: can this folder be written?\n")
            os.fsync(fd)
        finally:
            os.close(fd)
    except OSError as exc:
        raise output_error(exc, folder) from None
    finally:
        with contextlib.suppress(OSError):
            os.unlink(name)


def remove_empty(folders: list[Path]) -> None:
    """Remove ``folders`` (outermost first, as :func:`create` returns them) that are empty."""
    for d in reversed(folders):
        with contextlib.suppress(OSError):
            d.rmdir()


def input_files(scene) -> dict[str, Path]:
    """The files a validated scene reads, by the key that names them: ``""`` the scene file itself,
    ``base``, ``objects[i].file`` (meshes), ``...material.<k>.file`` (textures), ``lights[i].file``
    (environment maps), ``sensor.file`` and ``sensor.qe_curve`` / ``sensor.filter_curves.<c>``."""
    found: dict[str, Path] = {"": Path(scene.source)}
    if scene.base is not None:
        found["base"] = Path(scene.base)

    def walk(node, key):
        if isinstance(node, dict):
            for k, v in node.items():
                if k == "file" and isinstance(v, str):
                    found[f"{key}.file"] = Path(v)
                else:
                    walk(v, f"{key}.{k}")

    for kind, items in (("objects", scene.objects), ("lights", scene.lights)):
        for i, item in enumerate(items):
            walk(item, f"{kind}[{i}]")
    sensor = scene.sensor
    if sensor is not None:
        if getattr(sensor, "source", "") and sensor.source != scene.source:
            found["sensor.file"] = Path(sensor.source)
        # not strict: a mono sensor's filters are (None,), one entry against "RGB"
        curves = [("sensor.qe_curve", sensor.qe)] + [
            (f"sensor.filter_curves.{c}", f) for c, f in zip("RGB", sensor.filters, strict=False) if f is not None
        ]
        for key, curve in curves:
            if curve.source and Path(curve.source).is_absolute():
                found[key] = Path(curve.source)
    return found


def refuse_replacing_inputs(outputs, inputs: dict[str, Path], source: str) -> None:
    """Refuse (a :class:`~lenssim.base.errors.ConfigError` naming ``source`` and the input's key) when
    one of the ``outputs`` paths is one of the ``inputs`` files (links resolved): ``-o`` the scene's
    own folder with a texture named like an output (``<name>.png``) would overwrite that texture."""

    def real(p):
        try:
            return os.path.realpath(p)
        except (OSError, ValueError):
            return None

    taken = {real(p): key for key, p in inputs.items()}
    taken.pop(None, None)
    for out in outputs:
        out = Path(out)
        parent = real(out.parent)  # the output itself is renamed into place: a link there is replaced, not followed
        key = taken.get(os.path.join(parent, out.name)) if parent is not None else None
        if key is not None:
            where = f"{key}: " if key else ""
            raise ConfigError(
                source,
                key or None,
                f"{out} would be written over this input file "
                f"({where or 'the scene file'}); choose another -o or another name",
            )


__all__ = [
    "OutputError",
    "create",
    "input_files",
    "preflight",
    "prepared",
    "probe",
    "refuse_replacing_inputs",
    "remove_empty",
]
