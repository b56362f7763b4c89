"""Mitsuba's plugins: the trusted set, and loading each one from the installed package only.

Mitsuba turns a plugin type into a file name, ``plugins/<type>.so``, and resolves it with its
global file resolver, whose folders are, in order: the folder of the XML file being loaded
(while ``mi.load_file`` runs), the current working directory, then the mitsuba package. So,
measured with Mitsuba 3.9.1, each of these made Mitsuba ``dlopen`` a foreign shared library
(whose constructor runs before Mitsuba notices it is no plugin):

- a type with ``../``: ``<shape type="../../../../tmp/x/evil"/>`` is resolved from
  ``<package>/plugins/`` up to ``/tmp/x/evil.so`` (an absolute type is refused by Mitsuba);
- a valid type such as ``sphere`` next to a planted ``plugins/sphere.so`` in the XML's folder;
- a valid type in a scene given as a dict (no XML at all) with ``plugins/sphere.so`` planted in
  the current working directory.

Mitsuba keeps one module per plugin name for the process's lifetime and never resolves a
name again once loaded. :func:`preload` therefore loads every plugin shipped in the package's
``plugins`` folder, by name, while the file resolver holds that package folder only, then puts
the caller's resolver back (file look-ups of textures and meshes are unchanged). After it, no
shipped name can come from anywhere else, and :mod:`lenssim.scene.xml_guard` refuses every other
name. :func:`lenssim.rendering.engine.set_variant` calls it once per process (about 0.1 s for the 100
plugins of Mitsuba 3.9.1).
"""

from __future__ import annotations

import functools
import importlib.util
import re
import sys
from pathlib import Path

#: A plugin type Mitsuba resolves to a file of the plugins folder: nothing that walks paths.
PLUGIN_NAME_RE = re.compile(r"[a-z0-9_]+")
_SUFFIX = {"win32": ".dll", "darwin": ".dylib"}.get(sys.platform, ".so")
_LOADED: frozenset[str] | None = None


def package_folder() -> Path:
    """The installed ``mitsuba`` package's folder (found without importing it; once imported,
    ``mitsuba`` is an alias module whose file lies in the same folder)."""
    module = sys.modules.get("mitsuba")
    origin = getattr(module, "__file__", None)
    if origin is None:
        spec = importlib.util.find_spec("mitsuba")
        if spec is None or spec.origin is None:
            raise RuntimeError("the mitsuba package is not installed")
        origin = spec.origin
    return Path(origin).resolve().parent


def plugin_folder() -> Path:
    return package_folder() / "plugins"


@functools.cache
def plugin_names() -> frozenset[str]:
    """The names of the plugins shipped with the installed Mitsuba: the stems of the shared
    libraries in its ``plugins`` folder (listed, not loaded) that match :data:`PLUGIN_NAME_RE`."""
    folder = plugin_folder()
    return frozenset(
        p.name[: -len(_SUFFIX)]
        for p in folder.iterdir()
        if p.name.endswith(_SUFFIX) and p.is_file() and PLUGIN_NAME_RE.fullmatch(p.name[: -len(_SUFFIX)])
    )


def preload() -> frozenset[str]:
    """Load every shipped plugin from the package's own folder (once per process); returns the
    names that loaded. Needs ``mitsuba`` importable; any variant (or none) may be active."""
    global _LOADED
    if _LOADED is not None:
        return _LOADED
    import mitsuba as mi

    previous = mi.file_resolver()  # type: ignore[operator]  # mitsuba's stub: variant functions typed object
    pinned = mi.FileResolver()
    pinned.clear()
    pinned.append(str(package_folder()))
    manager = mi.PluginManager.instance()
    loaded = set()
    mi.set_file_resolver(pinned)  # type: ignore[operator]  # mitsuba's stub: variant functions typed object
    try:
        for name in sorted(plugin_names()):
            if manager.plugin_type(name) != mi.ObjectType.Unknown:
                loaded.add(name)
    finally:
        mi.set_file_resolver(previous)  # type: ignore[operator]  # mitsuba's stub: variant functions typed object
    _LOADED = frozenset(loaded)
    return _LOADED
