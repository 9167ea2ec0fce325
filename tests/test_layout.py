"""The layout's rules, read from the source: small modules, no private imports across
modules, imports that point one way and close no cycle."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("exms_gym", "dp_benchmark", "agents")
MAX_LINES = 500
# the direction of the layers: a package may import only those listed after it
MAY_IMPORT = {"exms_gym": {"exms_gym"}, "dp_benchmark": {"exms_gym", "dp_benchmark"},
              "agents": set(PACKAGES)}  # fmt: skip


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for f in sorted((ROOT / pkg).rglob("*.py")):
            parts = f.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out[name] = f
    return out


def _imports(name: str, file: Path) -> list[tuple[str, list[str], int]]:
    """(module, imported names, line) of every project import in ``file``, at any depth."""
    tree = ast.parse(file.read_text())
    is_pkg = file.name == "__init__.py"
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                found.append((a.name, [], node.lineno))
        elif isinstance(node, ast.ImportFrom):
            mod = node.module or ""
            if node.level:
                base = name.split(".")[: len(name.split(".")) - node.level + (1 if is_pkg else 0)]
                mod = ".".join([*base, mod] if mod else base)
            found.append((mod, [a.name for a in node.names], node.lineno))
    return [f for f in found if f[0].split(".")[0] in PACKAGES]


def test_no_module_is_longer_than_the_limit():
    long = {n: len(f.read_text().splitlines()) for n, f in _modules().items()}
    assert {n: c for n, c in long.items() if c > MAX_LINES} == {}


def test_no_private_name_is_imported_across_modules():
    bad = []
    for name, f in _modules().items():
        for mod, names, line in _imports(name, f):
            for n in names:
                if n.startswith("_") and not (n.startswith("__") and n.endswith("__")):
                    bad.append(f"{f.relative_to(ROOT)}:{line} imports {n} from {mod}")
    assert bad == []


def test_imports_point_one_way():
    bad = []
    for name, f in _modules().items():
        top = name.split(".")[0]
        for mod, _, line in _imports(name, f):
            if mod.split(".")[0] not in MAY_IMPORT[top]:
                bad.append(f"{f.relative_to(ROOT)}:{line} imports {mod}")
    assert bad == []


def test_no_import_cycle():
    mods = _modules()
    graph: dict[str, set[str]] = {}
    for name, f in mods.items():
        deps = set()
        for mod, names, _ in _imports(name, f):
            for target in [f"{mod}.{n}" for n in names] + [mod]:
                if target in mods and target != name:
                    deps.add(target)
                    break
        graph[name] = deps
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(n: str) -> None:
        state[n] = 1
        stack.append(n)
        for d in sorted(graph[n]):
            if state.get(d) == 1:
                cycle = stack[stack.index(d) :] + [d]
                pytest.fail("import cycle: " + " -> ".join(cycle))
            if d not in state:
                visit(d)
        stack.pop()
        state[n] = 2

    for n in sorted(graph):
        if n not in state:
            visit(n)
