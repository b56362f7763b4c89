"""The package's import structure (issue 23): the command line's contract (import-linter, run by
.ci/run) covers every library module, and the import cycles between modules, counted by grimp with
function-local imports, are only those still listed here to be taken apart (none may be added)."""

import pkgutil
import tomllib
from pathlib import Path

import grimp

import lenssim

PYPROJECT = Path(__file__).resolve().parents[2] / "pyproject.toml"

#: The import cycles (strongly connected modules) the package still has, each to be taken apart
#: (issue 23); a new one fails this test, and so does one taken apart but still listed.
KNOWN_CYCLES = {
    frozenset({"lenssim.lenssystem.catalog", "lenssim.lenssystem.media", "lenssim.lenssystem.prescription"}),
    frozenset({"lenssim.lenssystem.paraxial", "lenssim.lenssystem.seidel"}),
    frozenset({"lenssim.dof.pinhole", "lenssim.dof.study"}),
    frozenset({"lenssim.batch.sweep", "lenssim.calib.config", "lenssim.motion.config", "lenssim.motion.handheld",
               "lenssim.motion.trajectory", "lenssim.scene", "lenssim.scene_schema"}),
    frozenset({"lenssim", "lenssim.diffraction.fresnel_stage", "lenssim.diffraction.pupil_stage",
               "lenssim.diffraction.stage", "lenssim.lens.stages", "lenssim.pipeline", "lenssim.renderer",
               "lenssim.sensor_stage", "lenssim.stages", "lenssim.truth"}),
}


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


def test_no_new_import_cycle():
    found = strongly_connected(grimp.build_graph("lenssim"))
    assert found - KNOWN_CYCLES == set(), "new import cycles"
    assert KNOWN_CYCLES - found == set(), "cycles taken apart: remove them from KNOWN_CYCLES"


def test_the_command_line_contract_lists_every_library_module():
    contracts = tomllib.loads(PYPROJECT.read_text())["tool"]["importlinter"]["contracts"]
    (forbidden,) = [c for c in contracts if c["forbidden_modules"] == ["lenssim.commands"]]
    library = {f"lenssim.{m.name}" for m in pkgutil.iter_modules(lenssim.__path__)} - {
        "lenssim.commands", "lenssim.cli", "lenssim.__main__"}
    assert set(forbidden["source_modules"]) == library
