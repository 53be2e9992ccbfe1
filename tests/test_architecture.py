"""The package's structure as test data (docs/architecture.md): no import circle, no import
inside a function body except of the optional dependencies, no module far over 500 lines, and no
module reaching into another module's private names.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "flexmodal"
OPTIONAL = ("slycot", "dask", "distributed", "pymor")
MAX_LINES = 550


def _module(path: Path) -> str:
    parts = list(path.relative_to(PKG.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module(p): p for p in sorted(PKG.rglob("*.py"))}


def _imports(path: Path):
    """(module imported, line, at top level?) for every flexmodal or optional import."""
    tree = ast.parse(path.read_text())
    top = set(map(id, tree.body))
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        else:
            continue
        yield names, node.lineno, id(node) in top


def _graph() -> dict:
    g = {}
    for mod, path in MODULES.items():
        deps = set()
        for names, _, _ in _imports(path):
            deps |= {n for n in names if n in MODULES and n != mod and not mod.startswith(n + ".")}
        g[mod] = deps
    return g


def test_no_import_circle():
    g, state, stack = _graph(), {}, []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for d in sorted(g[m]):
            if state.get(d) == 1:
                raise AssertionError("import circle: " + " -> ".join(stack[stack.index(d) :] + [d]))
            if d not in state:
                visit(d)
        stack.pop()
        state[m] = 2

    for m in sorted(g):
        if m not in state:
            visit(m)


def test_imports_at_module_level_only():
    late = [
        f"{MODULES[m].relative_to(PKG.parent)}:{line}"
        for m in MODULES
        for names, line, top in _imports(MODULES[m])
        if not top and not any(n.split(".")[0] in OPTIONAL for n in names) and not _in_type_check(MODULES[m], line)
    ]
    assert not late, late


def _in_type_check(path, line):
    return "TYPE_CHECKING" in path.read_text().splitlines()[max(0, line - 2)]


@pytest.mark.parametrize("mod", sorted(MODULES))
def test_module_size(mod):
    n = len(MODULES[mod].read_text().splitlines())
    assert n <= MAX_LINES, f"{mod}: {n} lines"


def test_no_private_names_across_modules():
    bad = []
    for mod, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("flexmodal"):
                bad += [
                    f"{mod}: {node.module}.{a.name}"
                    for a in node.names
                    if a.name.startswith("_") and a.name != "__version__"
                ]
    assert not bad, bad
