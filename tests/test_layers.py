"""The package's layers (README's Layout): every import of sph_core, at module level or
inside a function, goes to the same layer or one below it, and the module-level imports
have no circle."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "sph_core"

# rank of each top-level part of sph_core: a module may import its own rank and below
# ("api": the package's own __init__, which names the public Scene and drivers)
LAYERS = {
    "machine": 0,
    "data": 0,
    "sim": 1,
    "api": 1.5,
    "safeio": 1.5,
    "vtkio": 1.5,  # the --vtk writer: atomic folders through safeio
    "bench": 2,
    "study": 2,
    "peers": 3,
    "cli": 4,
    "__main__": 5,
}
# between layers of one rank: none may import the other
SEPARATE = {frozenset({"bench", "study"})}


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(path: Path, me: str | None = None) -> list[tuple[str, int, bool]]:
    """(imported sph_core module or name, line, at module level) of every import of the
    file ``path``, module ``me`` (by default the one its path names)."""
    tree = ast.parse(path.read_text())
    me = me or module_name(path)
    package = me if path.name == "__init__.py" else me.rpartition(".")[0]
    top = {id(n) for n in tree.body}
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1] + ([base] if base else []))
            names = [f"{base}.{a.name}" for a in node.names]
        else:
            continue
        out += [(n, node.lineno, id(node) in top) for n in names if n.split(".")[0] == "sph_core"]
    return out


def layer(name: str) -> str | None:
    if name == "sph_core":
        return "api"
    parts = name.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in LAYERS else None


FILES = sorted(PACKAGE.rglob("*.py"))


def test_every_module_has_a_layer():
    assert FILES
    assert [str(f) for f in FILES if layer(module_name(f)) is None] == []


def violations(path: Path, me: str | None = None) -> list[str]:
    me = me or module_name(path)
    mine = layer(me)
    wrong = []
    for name, line, _ in imports(path, me):
        theirs = layer(name)
        if mine is None or theirs is None:
            continue
        if LAYERS[theirs] > LAYERS[mine] or (theirs != mine and frozenset({mine, theirs}) in SEPARATE):
            wrong.append(f"{path.name}:{line} ({mine}) imports {name} ({theirs})")
    return wrong


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_imports_go_one_way(path):
    assert violations(path) == []


def test_no_import_circles():
    """The module-level import graph of sph_core is acyclic (a name imported from a
    module counts as an import of that module)."""
    modules = {module_name(f): f for f in FILES}

    def target(name):
        while name and name not in modules:
            name = name.rpartition(".")[0]
        return name

    graph = {m: {target(n) for n, _, top in imports(f) if top} - {m, ""} for m, f in modules.items()}
    # a package's own __init__ importing its submodules is the package's content, not a circle
    for m in graph:
        graph[m] = {t for t in graph[m] if not t.startswith(m + ".")}
    state, circles = {}, []

    def visit(m, stack):
        state[m] = "open"
        for t in sorted(graph[m]):
            if state.get(t) == "open":
                circles.append(" -> ".join(stack[stack.index(t) :] + [t]))
            elif t not in state:
                visit(t, stack + [t])
        state[m] = "done"

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
    assert circles == []


def test_the_check_finds_a_wrong_import(tmp_path):
    """The checker itself: an upward import inside a function, a relative one and one
    between the two separate layers of rank 2 are found; a downward one is not."""
    probe = tmp_path / "probe.py"
    probe.write_text(
        "from sph_core.machine import hardware\n"
        "from ..sim import physics\n"
        "def f():\n    from sph_core.study import sweep\n"
        "from sph_core.bench.protocol import run_protocol\n"
    )
    assert violations(probe, "sph_core.machine.probe") == [
        "probe.py:2 (machine) imports sph_core.sim.physics (sim)",
        "probe.py:5 (machine) imports sph_core.bench.protocol.run_protocol (bench)",
        "probe.py:4 (machine) imports sph_core.study.sweep (study)",
    ]
    assert violations(probe, "sph_core.study.probe") == [
        "probe.py:5 (study) imports sph_core.bench.protocol.run_protocol (bench)"
    ]


def test_no_branch_on_a_scene_name():
    """What the study does with a scene is its judge's (sph_core.study.judges), not a test
    of ``scene.name`` in the sweep, the peer study or the drivers."""
    allowed = {PACKAGE / "study" / "judges.py", PACKAGE / "sim" / "scenes.py"}
    found = []
    for path in FILES:
        if path in allowed:
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Compare):
                for side in (node.left, *node.comparators):
                    if isinstance(side, ast.Attribute) and side.attr == "name" and "scene" in ast.unparse(side.value):
                        found.append(f"{path.relative_to(ROOT)}:{node.lineno}: {ast.unparse(node)}")
    assert found == []
