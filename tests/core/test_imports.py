"""The package's import structure (issue 23): the command line's contract (import-linter, run by
.ci/run) covers every library module, and no two modules import each other, directly or through
others, counting function-local imports (grimp's graph)."""

import pkgutil
import tomllib
from pathlib import Path

import grimp

import lenssim

PYPROJECT = Path(__file__).resolve().parents[2] / "pyproject.toml"


def strongly_connected(graph) -> set:
    """The sets of two or more modules that import each other, directly or through others
    (Tarjan's algorithm over grimp's direct imports, iterative)."""
    index, low, on_stack, stack, out = {}, {}, set(), [], set()
    for root in sorted(graph.modules):
        if root in index:
            continue
        work = [(root, iter(sorted(graph.find_modules_directly_imported_by(root))))]
        index[root] = low[root] = len(index)
        stack.append(root), on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child), on_stack.add(child)
                    work.append((child, iter(sorted(graph.find_modules_directly_imported_by(child)))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = set()
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.add(member)
                    if member == node:
                        break
                if len(component) > 1:
                    out.add(frozenset(component))
    return out


def test_the_cycle_finder_finds_a_cycle():
    graph = grimp.ImportGraph()
    for name in ("a", "a.b", "a.c", "a.d"):
        graph.add_module(name)
    graph.add_import(importer="a.b", imported="a.c")
    graph.add_import(importer="a.c", imported="a.b")
    graph.add_import(importer="a.d", imported="a.b")
    assert strongly_connected(graph) == {frozenset({"a.b", "a.c"})}


def test_no_import_cycle():
    assert strongly_connected(grimp.build_graph("lenssim")) == set()


def test_the_version_is_the_projects():
    from lenssim._version import __version__

    assert __version__ == tomllib.loads(PYPROJECT.read_text())["project"]["version"] == lenssim.__version__


def test_only_the_entry_points_stand_at_the_top():
    """Everything else lives in a package whose name says its place in the pipeline (issue 23)."""
    top = {m.name for m in pkgutil.iter_modules(lenssim.__path__) if not m.ispkg}
    assert top == {"__main__", "_version", "cli"}


def test_the_layers_contract_names_every_package():
    """A new package must be placed in the layers (pyproject.toml), or import-linter would not check it."""
    contracts = tomllib.loads(PYPROJECT.read_text())["tool"]["importlinter"]["contracts"]
    (layers,) = [c for c in contracts if c["type"] == "layers"]
    layered = {name.strip() for layer in layers["layers"] for name in layer.split("|")}
    packages = {f"lenssim.{m.name}" for m in pkgutil.iter_modules(lenssim.__path__) if m.ispkg}
    assert layered == packages


def test_the_command_line_contract_lists_every_library_module():
    contracts = tomllib.loads(PYPROJECT.read_text())["tool"]["importlinter"]["contracts"]
    (forbidden,) = [c for c in contracts if c.get("forbidden_modules") == ["lenssim.commands"]]
    library = {f"lenssim.{m.name}" for m in pkgutil.iter_modules(lenssim.__path__)} - {
        "lenssim.commands",
        "lenssim.cli",
        "lenssim.__main__",
    }
    assert set(forbidden["source_modules"]) == library


def test_no_package_hides_the_api():
    """A subpackage named like an API function would replace it on import (``lenssim.render``
    the function, not a ``lenssim/render/`` package): after importing every module, the API is
    still the functions."""
    import importlib

    for info in pkgutil.walk_packages(lenssim.__path__, "lenssim."):
        if info.name != "lenssim.__main__":
            importlib.import_module(info.name)
    assert all(callable(getattr(lenssim, name)) for name in lenssim.__all__ if name != "__version__")
