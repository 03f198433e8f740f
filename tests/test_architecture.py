"""The layout's rules, read from the source (no imports executed).

- No import cycle between the repository's modules. An edge is any import executed at
  run time, at module level or inside a function; ``if TYPE_CHECKING:`` imports are not
  edges. ``from pkg import sub`` where ``sub`` is a module is an edge to ``pkg.sub`` only
  (importing a submodule runs its package's ``__init__``, which is not a cycle unless that
  ``__init__`` imports back).
- A module that imports bpy (or mathutils, bmesh) at its top level lives in a ``blender/``
  package, so "this imports bpy" is visible from the tree (the add-on in ``blender_addon/``
  is Blender by definition).
- Modules ≤ 300 lines and functions ≤ 60 lines, except where a ``# size:`` comment in the
  module's first lines (or on the line above the function) says why.
- The repository stands alone: nothing in it points at a ``../shared/`` design brief.
"""

from __future__ import annotations

import ast
import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("mrgrid", "operators", "online_viewer", "blender_addon")
SOURCE_DIRS = (*PACKAGES, "scripts", "blend_templates")
BLENDER_MODULES = ("bpy", "bmesh", "mathutils")
MAX_MODULE_LINES = 300
MAX_FUNCTION_LINES = 60


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    return {_module_name(f): f for pkg in PACKAGES for f in sorted((ROOT / pkg).rglob("*.py"))}


def _runtime_imports(tree: ast.AST):
    """Import nodes outside ``if TYPE_CHECKING:`` blocks."""
    skip: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            skip |= {id(n) for stmt in node.body for n in ast.walk(stmt)}
    return [n for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom)) and id(n) not in skip]


def _targets(node, current: str, is_package: bool, modules: dict[str, Path]) -> list[str]:
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    if node.level:
        base = current.split(".")
        base = base[: len(base) - node.level + (1 if is_package else 0)]
        mod = ".".join(base + ([node.module] if node.module else []))
    else:
        mod = node.module
    subs = [f"{mod}.{a.name}" for a in node.names if f"{mod}.{a.name}" in modules]
    return subs if len(subs) == len(node.names) else [mod, *subs]


def import_graph() -> dict[str, set[str]]:
    modules = _modules()
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        deps = set()
        for node in _runtime_imports(tree):
            deps |= {t for t in _targets(node, name, path.name == "__init__.py", modules) if t in modules}
        graph[name] = deps - {name}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_no_import_cycles():
    graph = import_graph()
    assert len(graph) > 100 and graph["operators.bake.step"]
    assert not cycles(graph), "import cycles:\n" + "\n".join(" ↔ ".join(c) for c in cycles(graph))


def test_cycle_finder_finds_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_blender_modules_live_in_blender_packages():
    bad = []
    for name, path in _modules().items():
        if name.startswith("blender_addon"):
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        top = [n for n in tree.body if isinstance(n, (ast.Import, ast.ImportFrom))]
        names = [a.name for n in top if isinstance(n, ast.Import) for a in n.names]
        names += [n.module for n in top if isinstance(n, ast.ImportFrom) and n.module]
        if any(n.split(".")[0] in BLENDER_MODULES for n in names) and "blender" not in path.parts[:-1]:
            bad.append(str(path.relative_to(ROOT)))
    assert not bad, "modules importing bpy at the top outside a blender/ package: " + ", ".join(bad)


def _size_waived(lines: list[str], lineno: int) -> bool:
    return lineno >= 2 and lines[lineno - 2].strip().startswith("# size:")


def test_module_and_function_sizes():
    bad = []
    for d in SOURCE_DIRS:
        for path in sorted((ROOT / d).rglob("*.py")):
            text = path.read_text(encoding="utf-8")
            lines = text.splitlines()
            rel = path.relative_to(ROOT)
            if len(lines) > MAX_MODULE_LINES and not any(x.startswith("# size:") for x in lines[:40]):
                bad.append(f"{rel}: {len(lines)} lines")
            for node in ast.walk(ast.parse(text)):
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    first = min([node.lineno] + [dec.lineno for dec in node.decorator_list])
                    n = node.end_lineno - node.lineno + 1
                    if n > MAX_FUNCTION_LINES and not _size_waived(lines, first):
                        bad.append(f"{rel}:{node.lineno} {node.name}: {n} lines")
    assert not bad, "over the size limits (add a '# size:' comment saying why, or split):\n" + "\n".join(bad)


def test_repository_points_at_nothing_outside_it():
    try:
        files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    pattern = re.compile(r"\.\./shared|DESIGN\.md")
    bad = []
    for rel in files.split():
        if rel == "tests/test_architecture.py" or not rel.endswith((".py", ".md", ".toml", ".glsl", ".sh", ".txt")):
            continue
        path = ROOT / rel
        if path.is_file() and pattern.search(path.read_text(encoding="utf-8", errors="replace")):
            bad.append(rel)
    assert not bad, "files pointing outside the repository (../shared, DESIGN.md): " + ", ".join(bad)
