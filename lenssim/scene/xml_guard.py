"""Check a Mitsuba XML scene (a scene file's ``base``) before Mitsuba reads it.

Mitsuba turns every ``type`` attribute into a shared library to ``dlopen``
(:mod:`lenssim.base.mitsuba_plugins`), so an XML file from elsewhere could make it run code.
:func:`check_xml` parses the file with defusedxml's expat reader (no DTD, hence no entity
expansion and no external entities) and refuses, naming ``file:line`` and the value:

- a ``type`` that is not the name of a plugin shipped in the installed Mitsuba's ``plugins``
  folder (``^[a-z0-9_]+$``, listed from the folder, not loaded);
- a ``type``, an ``<include filename>``, a ``<spectrum filename>`` or a
  ``<string name="filename">`` that uses ``$parameter`` substitution (its value is not known
  before Mitsuba substitutes it, so it cannot be checked);
- an ``<include>`` or a referenced file that cannot be opened (included files are checked the
  same way, recursively, at most :data:`MAX_INCLUDE_DEPTH` deep, no cycles);
- a DTD, malformed XML, or a file that is not UTF-8/ASCII-decodable by expat.

Relative file names are looked up as Mitsuba does: in the folder of the file that names
them, the base file's folder, then the folders of ``<path value>`` elements. Reading files
anywhere on disk is allowed; only code loading is refused.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable
from pathlib import Path
from typing import NoReturn
from xml.sax import SAXParseException
from xml.sax.handler import ContentHandler

from lenssim.base import mitsuba_plugins
from lenssim.base.errors import ConfigError

#: Deepest chain of ``<include>`` files followed (Mitsuba 3.9 stops at 15 too).
MAX_INCLUDE_DEPTH = 15


@dataclasses.dataclass
class XmlCheck:
    """What a checked XML scene uses: its files (base first, then includes) and plugin types."""

    files: list[Path]
    plugin_types: set[str]


@dataclasses.dataclass
class _Element:
    tag: str
    attrs: dict
    line: int


class _Collector(ContentHandler):
    """Every element with its attributes and the line it starts on."""

    def __init__(self):
        super().__init__()
        self.elements: list[_Element] = []
        self.locator = None

    def setDocumentLocator(self, locator):
        self.locator = locator

    def line(self) -> int:
        return self.locator.getLineNumber() if self.locator is not None else 0

    def startElement(self, name, attrs):
        self.elements.append(_Element(name, dict(attrs.items()), self.line()))


def _parse(path: Path, fail: Callable[[int | None, str], NoReturn]) -> list[_Element]:
    from defusedxml import DefusedXmlException
    from defusedxml.expatreader import create_parser

    parser = create_parser(forbid_dtd=True, forbid_entities=True, forbid_external=True)
    collector = _Collector()
    parser.setContentHandler(collector)
    try:
        with open(path, "rb") as fh:
            parser.parse(fh)
    except OSError as exc:
        fail(0, f"cannot read: {exc.strerror or exc}")
    except SAXParseException as exc:
        fail(exc.getLineNumber(), f"malformed XML: {exc.getMessage()}")
    except DefusedXmlException as exc:
        what = type(exc).__name__.replace("Forbidden", "")
        fail(
            collector.line(),
            f"a DTD or entity declaration is not allowed in a Mitsuba scene ({what}: no entity expansion)",
        )
    return collector.elements


def _opens(path: Path) -> bool:
    return path.is_file() and os.access(path, os.R_OK)


def _find(value: str, folders: list[Path]) -> Path | None:
    path = Path(os.path.expanduser(value))
    if path.is_absolute():
        return path if _opens(path) else None
    for folder in folders:
        if _opens(folder / path):
            return folder / path
    return None


def check_xml(
    path: str | os.PathLike, source: str, key: str = "base", allowed: frozenset[str] | None = None
) -> XmlCheck:
    """Check the XML scene ``path`` (named by ``key`` of the scene file ``source``) and the files
    it includes; raises :class:`ConfigError` (``source: key: file:line: ...``) on the first
    problem. ``allowed`` plugin names default to :func:`lenssim.base.mitsuba_plugins.plugin_names`."""

    allowed = mitsuba_plugins.plugin_names() if allowed is None else allowed
    base = Path(path).resolve()
    result = XmlCheck(files=[], plugin_types=set())
    resource_dirs: list[Path] = []

    def check_file(file: Path, chain: tuple[Path, ...]) -> None:
        def fail(line: int | None, message: str) -> NoReturn:
            where = f"{file}:{line}" if line else str(file)
            raise ConfigError(source, key, f"{where}: {message}")

        result.files.append(file)
        for el in _parse(file, fail):
            shown = f"<{el.tag}>"
            plugin = el.attrs.get("type")
            if plugin is not None:
                if "$" in plugin:
                    fail(
                        el.line,
                        f"{shown} type {plugin!r}: parameter substitution ($) is not allowed in a plugin "
                        "type (write the plugin name)",
                    )
                if not mitsuba_plugins.PLUGIN_NAME_RE.fullmatch(plugin) or plugin not in allowed:
                    fail(
                        el.line,
                        f"{shown} type {plugin!r} is not one of the {len(allowed)} plugins shipped with "
                        f"Mitsuba (in {mitsuba_plugins.plugin_folder()})",
                    )
                result.plugin_types.add(plugin)
            folders = [file.parent, base.parent, *resource_dirs]
            if el.tag == "path":
                folder = Path(os.path.expanduser(el.attrs.get("value", "")))
                folder = folder if folder.is_absolute() else file.parent / folder
                if "$" in el.attrs.get("value", "") or not folder.is_dir():
                    fail(el.line, f"<path> value {el.attrs.get('value', '')!r}: not a folder")
                resource_dirs.insert(0, folder)
            reference = None
            if el.tag in ("include", "spectrum") and "filename" in el.attrs:
                reference = el.attrs["filename"]
                shown = f"<{el.tag}> filename"
            elif el.tag == "string" and el.attrs.get("name") == "filename":
                reference = el.attrs.get("value", "")
                shown = '<string name="filename">'
            elif el.tag == "include":
                fail(el.line, "<include> needs a filename")
            if reference is None:
                continue
            if "$" in reference:
                fail(
                    el.line,
                    f"{shown} {reference!r}: parameter substitution ($) is not allowed in a file name (write the path)",
                )
            found = _find(reference, folders)
            if found is None:
                fail(
                    el.line,
                    f"{shown} {reference!r}: cannot be opened (looked in "
                    f"{', '.join(str(f) for f in dict.fromkeys(folders))})",
                )
            if el.tag == "include":
                found = found.resolve()
                if found in chain:
                    fail(el.line, f"<include> filename {reference!r} includes itself (via {found})")
                if len(chain) >= MAX_INCLUDE_DEPTH:
                    fail(el.line, f"<include> filename {reference!r}: includes nested deeper than {MAX_INCLUDE_DEPTH}")
                check_file(found, chain + (found,))

    check_file(base, (base,))
    return result
